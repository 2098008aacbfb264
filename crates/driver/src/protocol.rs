//! The SSC-32 serial protocol (Lynxmotion SSC-32 / SSC-32U manuals): ASCII commands ended by a
//! carriage return.
//!
//! - Group move `#<ch>P<pw>[S<spd>]…[T<ms>]<cr>`: every listed servo moves at once; with `T`
//!   they all arrive together after `ms`. Servos whose pulse did not change since the last frame
//!   are omitted (an SSC-32 holds a servo's last pulse), except on the first frame and after
//!   [`Encoder::resend_all`].
//! - `#<ch>P0<cr>` stops the pulses to a servo (it goes limp: "free").
//! - `STOP <ch><cr>` halts a servo where it is; ESC (0x1B) cancels the command being received.
//! - Queries: `Q<cr>` → `+` (a move is in progress) or `.` (done); `QP <ch>…<cr>` → one byte
//!   per channel, the pulse width / 10 µs; `VER<cr>` → the firmware version ended by `<cr>`.

use std::fmt::Write as _;

/// Channels on an SSC-32.
pub const CHANNELS: usize = 32;
/// The board's accepted pulse range, µs.
pub const BOARD_MIN_US: u16 = 500;
pub const BOARD_MAX_US: u16 = 2500;
pub const CR: u8 = b'\r';
pub const ESC: u8 = 0x1B;

/// Errors in a reply from the board.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    #[error("no reply to `{query}` within the timeout ({got} of {expected} bytes)")]
    Timeout {
        query: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("garbage in the reply to `{query}`: byte 0x{byte:02X} at position {position}")]
    Garbage {
        query: &'static str,
        byte: u8,
        position: usize,
    },
    #[error("reply to `{query}` too short: {got} of {expected} bytes")]
    Short {
        query: &'static str,
        expected: usize,
        got: usize,
    },
}

/// Errors encoding a command.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("channel {0} does not exist (the SSC-32 has 0–31)")]
    Channel(u8),
    #[error("pulse {pulse} µs on channel {channel} is outside the board's 500–2500 µs")]
    Pulse { channel: u8, pulse: u16 },
}

/// Builds command lines; remembers the last pulse sent per channel to omit unchanged servos.
#[derive(Debug, Clone)]
pub struct Encoder {
    last: [Option<u16>; CHANNELS],
}

impl Default for Encoder {
    fn default() -> Self {
        Self {
            last: [None; CHANNELS],
        }
    }
}

impl Encoder {
    /// Forget what was sent: the next frame lists every servo (after a reconnect, or a `STOP`).
    pub fn resend_all(&mut self) {
        self.last = [None; CHANNELS];
    }

    /// A group move of `(channel, pulse µs)` with an optional per-servo speed (µs/s) and group
    /// time (ms). Appends to `out` (cleared first) and returns the number of servos listed: 0
    /// means nothing changed and nothing needs sending (`out` is then empty).
    pub fn group_move(
        &mut self,
        servos: &[(u8, u16)],
        speed: Option<u16>,
        time_ms: Option<u16>,
        out: &mut String,
    ) -> Result<usize, EncodeError> {
        out.clear();
        for &(ch, pw) in servos {
            if ch as usize >= CHANNELS {
                return Err(EncodeError::Channel(ch));
            }
            if !(BOARD_MIN_US..=BOARD_MAX_US).contains(&pw) {
                return Err(EncodeError::Pulse {
                    channel: ch,
                    pulse: pw,
                });
            }
        }
        let mut listed = 0;
        for &(ch, pw) in servos {
            if self.last[ch as usize] == Some(pw) {
                continue;
            }
            // Writing into a String cannot fail.
            let _ = write!(out, "#{ch}P{pw}");
            if let Some(s) = speed {
                let _ = write!(out, "S{s}");
            }
            self.last[ch as usize] = Some(pw);
            listed += 1;
        }
        if listed == 0 {
            out.clear();
            return Ok(0);
        }
        if let Some(t) = time_ms {
            let _ = write!(out, "T{t}");
        }
        out.push('\r');
        Ok(listed)
    }

    /// Stop the pulses to these servos (they go limp).
    pub fn free(&mut self, channels: &[u8], out: &mut String) -> Result<(), EncodeError> {
        out.clear();
        for &ch in channels {
            if ch as usize >= CHANNELS {
                return Err(EncodeError::Channel(ch));
            }
            let _ = write!(out, "#{ch}P0");
            self.last[ch as usize] = None;
        }
        out.push('\r');
        Ok(())
    }

    /// Halt these servos where they are.
    pub fn stop(&mut self, channels: &[u8], out: &mut String) -> Result<(), EncodeError> {
        out.clear();
        for &ch in channels {
            if ch as usize >= CHANNELS {
                return Err(EncodeError::Channel(ch));
            }
            let _ = write!(out, "STOP {ch}\r");
            self.last[ch as usize] = None;
        }
        Ok(())
    }
}

/// The query for the pulses of `channels`: `QP a QP b …<cr>`.
pub fn query_pulses(channels: &[u8], out: &mut String) {
    out.clear();
    for (i, ch) in channels.iter().enumerate() {
        if i > 0 {
            out.push(' ');
        }
        let _ = write!(out, "QP {ch}");
    }
    out.push('\r');
}

/// Parse the reply to `Q`: `+` moving, `.` done.
pub fn parse_moving(reply: &[u8]) -> Result<bool, ReplyError> {
    match reply.first() {
        None => Err(ReplyError::Short {
            query: "Q",
            expected: 1,
            got: 0,
        }),
        Some(b'+') => Ok(true),
        Some(b'.') => Ok(false),
        Some(&byte) => Err(ReplyError::Garbage {
            query: "Q",
            byte,
            position: 0,
        }),
    }
}

/// Parse the reply to `QP` for `out.len()` channels: one byte each, pulse / 10 µs, which must be
/// within the board's range (a byte outside 50–250 is garbage).
pub fn parse_pulses(reply: &[u8], out: &mut [u16]) -> Result<(), ReplyError> {
    if reply.len() < out.len() {
        return Err(ReplyError::Short {
            query: "QP",
            expected: out.len(),
            got: reply.len(),
        });
    }
    for (position, (o, &byte)) in out.iter_mut().zip(reply).enumerate() {
        let pw = byte as u16 * 10;
        if !(BOARD_MIN_US..=BOARD_MAX_US).contains(&pw) {
            return Err(ReplyError::Garbage {
                query: "QP",
                byte,
                position,
            });
        }
        *o = pw;
    }
    Ok(())
}

/// Parse the reply to `VER`: printable ASCII ended by `<cr>`; returns the text.
pub fn parse_version(reply: &[u8]) -> Result<&str, ReplyError> {
    let Some(end) = reply.iter().position(|&b| b == CR) else {
        return Err(ReplyError::Short {
            query: "VER",
            expected: reply.len() + 1,
            got: reply.len(),
        });
    };
    let text = &reply[..end];
    if let Some(position) = text.iter().position(|b| !(0x20..0x7F).contains(b)) {
        return Err(ReplyError::Garbage {
            query: "VER",
            byte: text[position],
            position,
        });
    }
    if text.is_empty() {
        return Err(ReplyError::Short {
            query: "VER",
            expected: 2,
            got: 1,
        });
    }
    // Printable ASCII is valid UTF-8.
    std::str::from_utf8(text).map_err(|_| ReplyError::Garbage {
        query: "VER",
        byte: text[0],
        position: 0,
    })
}

/// The link budget of a servo frame (8N1: 10 bits per byte).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkBudget {
    pub baud: u32,
    pub bytes: usize,
    /// Time on the wire, s.
    pub wire_s: f64,
    /// Fraction of the control period the frame occupies.
    pub utilization: f64,
}

impl LinkBudget {
    /// The worst case: every one of `servos` listed with 4-digit pulses on 2-digit channels,
    /// plus the group time, at `rate_hz`.
    pub fn worst_case(servos: usize, baud: u32, rate_hz: f64, time_ms: Option<u16>) -> Self {
        // "#16P1500" is 8 bytes; "T20" 3; the carriage return 1.
        let t = time_ms.map_or(0, |t| 1 + t.to_string().len());
        let bytes = servos * 8 + t + 1;
        let wire_s = bytes as f64 * 10.0 / baud as f64;
        Self {
            baud,
            bytes,
            wire_s,
            utilization: wire_s * rate_hz,
        }
    }

    pub fn fits(&self) -> bool {
        self.utilization <= 1.0
    }
}

impl std::fmt::Display for LinkBudget {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} bytes per frame take {:.1} ms at {} baud: {:.0} % of the control period",
            self.bytes,
            self.wire_s * 1e3,
            self.baud,
            self.utilization * 100.0
        )
    }
}
