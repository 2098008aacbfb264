//! A strict parser of SSC-32 group moves, written independently of the driver's encoder.
#![allow(dead_code)]

/// Parse one group-move line strictly: `(#<ch>P<pw>[S<spd>])+[T<ms>]`.
/// A parsed line: the (channel, pulse) moves, the group time, the freed channels.
pub type Move = (Vec<(u8, u16)>, Option<u16>, Vec<u8>);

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
