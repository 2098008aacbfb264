//! The SSC-32 over a byte stream: a real serial port (`serialport`), or anything `Read + Write`.
//!
//! Writes never wait for the board (a frame is a few hundred µs of kernel buffer); queries wait
//! for their reply at most the configured timeout and fail with a typed error otherwise.

use std::io::{self, Read, Write};
use std::time::{Duration, Instant};

use crate::protocol::{self, EncodeError, Encoder, ReplyError};

/// A byte stream to the board.
pub trait Port: Read + Write + Send {
    /// Drop whatever the board sent that nobody asked for (before a query).
    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Port for Box<dyn serialport::SerialPort> {
    fn discard_input(&mut self) -> io::Result<()> {
        self.clear(serialport::ClearBuffer::Input)
            .map_err(io::Error::from)
    }
}

/// A read that returned no data yet (the port's own timeout, or a signal): try again until the
/// caller's deadline.
pub(crate) fn read_again(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

/// Driver errors; each says what happened and on which port.
#[derive(Debug, thiserror::Error)]
pub enum DriverError {
    #[error("{port}: cannot open the serial port: {message}")]
    Open { port: String, message: String },
    #[error("{port}: the serial link failed ({message}); is the board still connected?")]
    Disconnected { port: String, message: String },
    #[error("{port}: {source}")]
    Reply {
        port: String,
        #[source]
        source: ReplyError,
    },
    #[error("{port}: the device answered `VER` with {reply:?}, not an SSC-32 version")]
    NotAnSsc32 { port: String, reply: String },
    #[error(transparent)]
    Encode(#[from] EncodeError),
    #[error("the servo frames do not fit the serial link: {0}")]
    Link(String),
}

impl DriverError {
    /// A fault of the link (as opposed to a programming or configuration error): the caller
    /// holds the robot and reconnects.
    pub fn is_link_fault(&self) -> bool {
        matches!(
            self,
            DriverError::Disconnected { .. }
                | DriverError::Reply { .. }
                | DriverError::Open { .. }
                | DriverError::NotAnSsc32 { .. }
        )
    }
}

/// Open a serial port at `baud`, 8N1, with `timeout` for reads and writes.
pub fn open_port(
    path: &str,
    baud: u32,
    timeout: Duration,
) -> Result<Box<dyn serialport::SerialPort>, DriverError> {
    serialport::new(path, baud)
        .data_bits(serialport::DataBits::Eight)
        .parity(serialport::Parity::None)
        .stop_bits(serialport::StopBits::One)
        .flow_control(serialport::FlowControl::None)
        .timeout(timeout)
        .open()
        .map_err(|e| DriverError::Open {
            port: path.to_owned(),
            message: e.to_string(),
        })
}

/// An SSC-32 on a port.
pub struct Ssc32<P: Port> {
    port: P,
    name: String,
    encoder: Encoder,
    line: String,
    reply: [u8; 64],
    timeout: Duration,
    bytes_sent: u64,
}

impl<P: Port> Ssc32<P> {
    /// `name` identifies the port in errors; queries wait at most `timeout`.
    pub fn new(port: P, name: &str, timeout: Duration) -> Self {
        Self {
            port,
            name: name.to_owned(),
            encoder: Encoder::default(),
            line: String::with_capacity(256),
            reply: [0; 64],
            timeout,
            bytes_sent: 0,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn bytes_sent(&self) -> u64 {
        self.bytes_sent
    }
    pub fn into_port(self) -> P {
        self.port
    }

    fn link_error(&self, e: io::Error) -> DriverError {
        DriverError::Disconnected {
            port: self.name.clone(),
            message: e.to_string(),
        }
    }

    fn write_line(&mut self) -> Result<(), DriverError> {
        let r = self
            .port
            .write_all(self.line.as_bytes())
            .and_then(|_| self.port.flush());
        match r {
            Ok(()) => {
                self.bytes_sent += self.line.len() as u64;
                Ok(())
            }
            Err(e) => {
                // The board may have missed part of a line: list everything next time.
                self.encoder.resend_all();
                Err(self.link_error(e))
            }
        }
    }

    /// Send a group move (unchanged servos omitted); returns how many servos were listed.
    pub fn move_servos(
        &mut self,
        servos: &[(u8, u16)],
        time_ms: Option<u16>,
    ) -> Result<usize, DriverError> {
        let n = self
            .encoder
            .group_move(servos, None, time_ms, &mut self.line)?;
        if n > 0 {
            self.write_line()?;
        }
        Ok(n)
    }

    /// Make the next frame list every servo.
    pub fn resend_all(&mut self) {
        self.encoder.resend_all();
    }

    /// Stop the pulses to these servos (limp).
    pub fn free(&mut self, channels: &[u8]) -> Result<(), DriverError> {
        self.encoder.free(channels, &mut self.line)?;
        self.write_line()
    }

    /// Halt these servos where they are.
    pub fn stop(&mut self, channels: &[u8]) -> Result<(), DriverError> {
        self.encoder.stop(channels, &mut self.line)?;
        self.write_line()
    }

    /// Cancel a partly received command (ESC).
    pub fn cancel(&mut self) -> Result<(), DriverError> {
        self.line.clear();
        self.line.push(protocol::ESC as char);
        self.write_line()
    }

    /// Read until `done(bytes so far)` or the timeout; returns the number of bytes read.
    fn read_reply(
        &mut self,
        query: &'static str,
        expected: usize,
        done: impl Fn(&[u8]) -> bool,
    ) -> Result<usize, DriverError> {
        let deadline = Instant::now() + self.timeout;
        let mut n = 0;
        while !done(&self.reply[..n]) {
            if n == self.reply.len() || Instant::now() >= deadline {
                return Err(DriverError::Reply {
                    port: self.name.clone(),
                    source: ReplyError::Timeout {
                        query,
                        expected,
                        got: n,
                    },
                });
            }
            match self.port.read(&mut self.reply[n..]) {
                Ok(0) => {
                    return Err(self.link_error(io::Error::new(
                        io::ErrorKind::UnexpectedEof,
                        "the port closed",
                    )));
                }
                Ok(k) => n += k,
                Err(e) if read_again(&e) => {}
                Err(e) => return Err(self.link_error(e)),
            }
        }
        Ok(n)
    }

    fn query(&mut self, text: &str) -> Result<(), DriverError> {
        self.port
            .discard_input()
            .map_err(|e| DriverError::Disconnected {
                port: self.name.clone(),
                message: e.to_string(),
            })?;
        self.line.clear();
        self.line.push_str(text);
        self.write_line()
    }

    fn reply_error(&self, source: ReplyError) -> DriverError {
        DriverError::Reply {
            port: self.name.clone(),
            source,
        }
    }

    /// `VER`: the firmware version; an answer that is not an SSC-32 version is an error.
    pub fn version(&mut self) -> Result<String, DriverError> {
        self.query("VER\r")?;
        let n = self.read_reply("VER", 2, |b| b.contains(&protocol::CR))?;
        let text = protocol::parse_version(&self.reply[..n])
            .map_err(|e| self.reply_error(e))?
            .to_owned();
        if !text.to_ascii_uppercase().contains("SSC32")
            && !text.to_ascii_uppercase().contains("SSC-32")
        {
            return Err(DriverError::NotAnSsc32 {
                port: self.name.clone(),
                reply: text,
            });
        }
        Ok(text)
    }

    /// `Q`: whether a move is in progress.
    pub fn moving(&mut self) -> Result<bool, DriverError> {
        self.query("Q\r")?;
        let n = self.read_reply("Q", 1, |b| !b.is_empty())?;
        protocol::parse_moving(&self.reply[..n]).map_err(|e| self.reply_error(e))
    }

    /// `QP`: the current pulses of `channels` (µs, 10 µs resolution) into `out`.
    pub fn pulses(&mut self, channels: &[u8], out: &mut [u16]) -> Result<(), DriverError> {
        let k = channels.len().min(out.len()).min(self.reply.len());
        let mut q = String::new();
        protocol::query_pulses(&channels[..k], &mut q);
        self.query(&q)?;
        let n = self.read_reply("QP", k, |b| b.len() >= k)?;
        protocol::parse_pulses(&self.reply[..n], &mut out[..k]).map_err(|e| self.reply_error(e))
    }
}
