//! An SSC-32 emulator on a pseudo-terminal: a real tty device (`/dev/pts/N`) that the driver
//! opens with `serialport` exactly as it opens `/dev/ttyUSB0`. It parses every byte it receives
//! strictly (malformed lines are recorded, not guessed at), keeps the pulses it was sent, answers
//! `Q`, `QP` and `VER`, and can be switched to misbehave: stay silent, answer garbage, or be
//! unplugged. For tests, and for trying `hexapodd --serial` without a board.

use std::fs::File;
use std::io::{Read, Write};
use std::os::fd::OwnedFd;
use std::sync::{Arc, Mutex};
use std::thread;

/// A parsed line: the (channel, pulse) moves, the group time, the freed channels.
pub type Move = (Vec<(u8, u16)>, Option<u16>, Vec<u8>);

/// Parse one group-move line (without its carriage return) strictly:
/// `(#<ch>P<pw>[S<spd>])+[T<ms>]`, pulses 500–2500 µs or 0 (free), channels 0–31. Written
/// independently of the driver's encoder, so that tests check one against the other.
pub fn parse_move(line: &str) -> Result<Move, String> {
    let b = line.as_bytes();
    let mut i = 0;
    let number = |i: &mut usize| -> Result<u32, String> {
        let s = *i;
        while *i < b.len() && b[*i].is_ascii_digit() {
            *i += 1;
        }
        line[s..*i]
            .parse()
            .map_err(|_| format!("number expected at {s} in {line:?}"))
    };
    let (mut moves, mut freed, mut time) = (Vec::new(), Vec::new(), None);
    while i < b.len() {
        match b[i] {
            b'#' => {
                i += 1;
                let ch = number(&mut i)?;
                if i >= b.len() || b[i] != b'P' {
                    return Err(format!("P expected after channel in {line:?}"));
                }
                i += 1;
                let pw = number(&mut i)?;
                if i < b.len() && b[i] == b'S' {
                    i += 1;
                    number(&mut i)?;
                }
                if ch > 31 {
                    return Err(format!("channel {ch}"));
                }
                if pw == 0 {
                    freed.push(ch as u8);
                } else if !(500..=2500).contains(&pw) {
                    return Err(format!("pulse {pw}"));
                } else {
                    moves.push((ch as u8, pw as u16));
                }
            }
            b'T' if time.is_none() && i > 0 => {
                i += 1;
                time = Some(number(&mut i)? as u16);
                if i != b.len() {
                    return Err(format!("T must end the line: {line:?}"));
                }
            }
            c => return Err(format!("unexpected {:?} in {line:?}", c as char)),
        }
    }
    if moves.is_empty() && freed.is_empty() {
        return Err(format!("empty move {line:?}"));
    }
    Ok((moves, time, freed))
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Answer,
    Silent,
    Garbage,
    /// The USB cable is pulled: the emulator closes its end at the next byte.
    Unplugged,
}

/// A received group move and its time.
pub type Frame = (Vec<(u8, u16)>, Option<u16>);

#[derive(Debug, Default)]
pub struct Board {
    pub pulses: [u16; 32],
    pub frames: Vec<Frame>,
    pub freed: Vec<u8>,
    pub stopped: Vec<u8>,
    pub malformed: Vec<String>,
    pub queries: Vec<String>,
}

/// Run the emulator on the master side until the link closes.
fn emulate(mut master: File, board: Arc<Mutex<Board>>, mode: Arc<Mutex<Mode>>) {
    let mut line = Vec::new();
    let mut buf = [0u8; 512];
    loop {
        let n = match master.read(&mut buf) {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        if mode.lock().is_ok_and(|m| *m == Mode::Unplugged) {
            return;
        }
        for &byte in &buf[..n] {
            match byte {
                0x1B => line.clear(),
                b'\r' => {
                    let text = String::from_utf8_lossy(&line).into_owned();
                    line.clear();
                    let m = mode.lock().map_or(Mode::Answer, |m| *m);
                    let mut reply: Vec<u8> = Vec::new();
                    let Ok(mut b) = board.lock() else { return };
                    if text == "VER" {
                        b.queries.push(text.clone());
                        reply.extend_from_slice(b"SSC32-V2.50USB\r");
                    } else if text == "Q" {
                        b.queries.push(text.clone());
                        reply.push(b'.');
                    } else if text.starts_with("QP") {
                        b.queries.push(text.clone());
                        for tok in text.split("QP").skip(1) {
                            match tok.trim().parse::<usize>() {
                                Ok(ch) if ch < 32 => reply.push((b.pulses[ch] / 10) as u8),
                                _ => b.malformed.push(text.clone()),
                            }
                        }
                    } else if let Some(ch) = text.strip_prefix("STOP ") {
                        match ch.parse::<u8>() {
                            Ok(c) => b.stopped.push(c),
                            Err(_) => b.malformed.push(text.clone()),
                        }
                    } else {
                        match parse_move(&text) {
                            Ok((moves, time, freed)) => {
                                for &(ch, pw) in &moves {
                                    b.pulses[ch as usize] = pw;
                                }
                                b.freed.extend(freed);
                                if !moves.is_empty() {
                                    b.frames.push((moves, time));
                                }
                            }
                            Err(e) => b.malformed.push(e),
                        }
                    }
                    drop(b);
                    match m {
                        Mode::Answer if !reply.is_empty() => {
                            let _ = master.write_all(&reply);
                        }
                        Mode::Garbage if !reply.is_empty() => {
                            let _ = master.write_all(&[0x07, 0xFF, 0x00, b'x', b'\r']);
                        }
                        _ => {}
                    }
                }
                _ => line.push(byte),
            }
        }
    }
}

/// A running emulator: the tty path to open, the board's state, and the behaviour switch.
pub struct Emulator {
    pub path: String,
    pub board: Arc<Mutex<Board>>,
    pub mode: Arc<Mutex<Mode>>,
    _slave: OwnedFd,
}

/// Open a pseudo-terminal and run the emulator on its master side.
pub fn spawn() -> std::io::Result<Emulator> {
    let pty = nix::pty::openpty(None, None).map_err(std::io::Error::from)?;
    let path = nix::unistd::ttyname(&pty.slave)
        .map_err(std::io::Error::from)?
        .display()
        .to_string();
    let board = Arc::new(Mutex::new(Board {
        pulses: [1500; 32],
        ..Board::default()
    }));
    let mode = Arc::new(Mutex::new(Mode::Answer));
    let master = File::from(pty.master);
    let (b, m) = (board.clone(), mode.clone());
    thread::spawn(move || emulate(master, b, m));
    Ok(Emulator {
        path,
        board,
        mode,
        _slave: pty.slave,
    })
}
