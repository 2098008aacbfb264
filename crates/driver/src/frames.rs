//! Camera frames for the real robot: a directory of image files replayed at a rate, or a
//! CMUcam-style camera on a serial port.
//!
//! The serial protocol implemented (CMUcam2/3 "send frame", in its raw binary form): the host
//! sends `SF<cr>`; the camera answers `ACK<cr>` and then one frame: byte 1 (frame start), the
//! width and height in pixels as two bytes each (big-endian), then per row byte 2 followed by
//! `width` RGB triples, then byte 3 (frame end). Pixel values are 16–240 (the camera clips), so
//! the marker bytes 1–3 never occur inside the data. A frame that breaks this is an error, not
//! a picture.

use std::io;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use hexapod_kinematics::ImageFrame;

use crate::ssc32::{Port, read_again};

/// Frame-source errors.
#[derive(Debug, thiserror::Error)]
pub enum FrameError {
    #[error("{path}: {message}")]
    File { path: String, message: String },
    #[error("{0}: the directory has no image files")]
    Empty(String),
    #[error("camera link: {0}")]
    Io(#[from] io::Error),
    #[error("camera sent a malformed frame: {0}")]
    Malformed(String),
    #[error("camera did not answer `SF` within {0:?}")]
    Timeout(Duration),
}

/// Something that delivers camera frames.
pub trait FrameSource: Send {
    /// Copy the newest frame into `frame` if there is one newer than `frame.time_s`; `now_s` is
    /// the robot's clock. Never blocks for longer than the source's own timeout.
    fn latest(&mut self, frame: &mut ImageFrame, now_s: f64) -> Result<bool, FrameError>;
}

/// A directory of image files (PNG, JPEG, PPM), in name order, delivered at `rate_hz`; it loops.
pub struct DirectoryFrames {
    files: Vec<PathBuf>,
    period_s: f64,
    next: usize,
    next_due_s: f64,
}

impl DirectoryFrames {
    pub fn new(dir: &std::path::Path, rate_hz: f64) -> Result<Self, FrameError> {
        let err = |e: io::Error| FrameError::File {
            path: dir.display().to_string(),
            message: e.to_string(),
        };
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(err)?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.extension().and_then(|e| e.to_str()).is_some_and(|e| {
                    ["png", "jpg", "jpeg", "ppm", "pnm"].contains(&e.to_ascii_lowercase().as_str())
                })
            })
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(FrameError::Empty(dir.display().to_string()));
        }
        Ok(Self {
            files,
            period_s: 1.0 / rate_hz.max(1e-6),
            next: 0,
            next_due_s: 0.0,
        })
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }
    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for DirectoryFrames {
    fn latest(&mut self, frame: &mut ImageFrame, now_s: f64) -> Result<bool, FrameError> {
        if now_s < self.next_due_s {
            return Ok(false);
        }
        let path = &self.files[self.next % self.files.len()];
        let loaded = hexapod_vision::io::load_frame(path).map_err(|e| FrameError::File {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        *frame = ImageFrame {
            time_s: now_s,
            ..loaded
        };
        self.next += 1;
        self.next_due_s = now_s + self.period_s;
        Ok(true)
    }
}

/// A CMUcam-style camera on a byte stream (see the module documentation for the protocol).
pub struct SerialCamera<P: Port> {
    port: P,
    timeout: Duration,
    buf: Vec<u8>,
}

impl<P: Port> SerialCamera<P> {
    pub fn new(port: P, timeout: Duration) -> Self {
        Self {
            port,
            timeout,
            buf: Vec::new(),
        }
    }

    fn read_exact_timeout(&mut self, n: usize, deadline: Instant) -> Result<(), FrameError> {
        let start = self.buf.len();
        self.buf.resize(start + n, 0);
        let mut got = 0;
        while got < n {
            if Instant::now() >= deadline {
                return Err(FrameError::Timeout(self.timeout));
            }
            match self.port.read(&mut self.buf[start + got..]) {
                Ok(0) => return Err(FrameError::Io(io::ErrorKind::UnexpectedEof.into())),
                Ok(k) => got += k,
                Err(e) if read_again(&e) => {}
                Err(e) => return Err(FrameError::Io(e)),
            }
        }
        Ok(())
    }

    /// Grab one frame (blocks up to the timeout: run it on the vision thread).
    pub fn grab(&mut self, frame: &mut ImageFrame) -> Result<(), FrameError> {
        let deadline = Instant::now() + self.timeout;
        // Whatever is left of an earlier, broken frame is not this one.
        self.port.discard_input()?;
        self.port.write_all(b"SF\r")?;
        self.port.flush()?;
        self.buf.clear();
        self.read_exact_timeout(4, deadline)?;
        if &self.buf[..4] != b"ACK\r" {
            return Err(FrameError::Malformed(format!(
                "expected ACK, got {:?}",
                &self.buf[..4]
            )));
        }
        self.buf.clear();
        self.read_exact_timeout(5, deadline)?;
        if self.buf[0] != 1 {
            return Err(FrameError::Malformed(format!(
                "frame start byte {} is not 1",
                self.buf[0]
            )));
        }
        let w = u16::from_be_bytes([self.buf[1], self.buf[2]]) as usize;
        let h = u16::from_be_bytes([self.buf[3], self.buf[4]]) as usize;
        if w == 0 || h == 0 || w > 4096 || h > 4096 {
            return Err(FrameError::Malformed(format!("frame size {w}×{h}")));
        }
        frame.resize(w as u32, h as u32);
        for y in 0..h {
            self.buf.clear();
            self.read_exact_timeout(1 + 3 * w, deadline)?;
            if self.buf[0] != 2 {
                return Err(FrameError::Malformed(format!(
                    "row {y} starts with {} not 2",
                    self.buf[0]
                )));
            }
            if let Some(p) = self.buf[1..].iter().position(|&b| b <= 3) {
                return Err(FrameError::Malformed(format!(
                    "marker byte inside row {y} at {p}"
                )));
            }
            frame.rgb[3 * w * y..3 * w * (y + 1)].copy_from_slice(&self.buf[1..]);
        }
        self.buf.clear();
        self.read_exact_timeout(1, deadline)?;
        if self.buf[0] != 3 {
            return Err(FrameError::Malformed(format!(
                "frame end byte {} is not 3",
                self.buf[0]
            )));
        }
        Ok(())
    }
}

impl<P: Port> FrameSource for SerialCamera<P> {
    fn latest(&mut self, frame: &mut ImageFrame, now_s: f64) -> Result<bool, FrameError> {
        self.grab(frame)?;
        frame.time_s = now_s;
        Ok(true)
    }
}
