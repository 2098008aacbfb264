//! Hardware drivers for the hexapod (seed §4.2, §12.1):
//!
//! - [`protocol`]: the Lynxmotion SSC-32 command encoder (group moves omitting unchanged servos,
//!   free, stop, cancel), the query replies' parsers, and the link budget of a frame rate.
//! - [`servos`]: per-servo calibration (channel, direction, centre, µs per radian, limits) as
//!   configuration; angles to pulses with clamping reported.
//! - [`ssc32`]: the board over a real serial port (`serialport`) or any byte stream, with
//!   timeouts and typed faults.
//! - [`robot`]: the board behind the controller's actuator/sensor interface.
//! - [`frames`]: camera frames from image directories or a CMUcam-style serial camera.
//! - [`emulator`]: an SSC-32 emulator on a pseudo-terminal, for tests and bench-less trials.

pub mod emulator;
pub mod frames;
pub mod protocol;
pub mod robot;
pub mod servos;
pub mod ssc32;

pub use frames::{DirectoryFrames, FrameError, FrameSource, SerialCamera};
pub use protocol::{Encoder, LinkBudget, ReplyError};
pub use robot::Ssc32Robot;
pub use servos::{DEFAULT_SERVOS_TOML, ServoConfig, Servos};
pub use ssc32::{DriverError, Port, Ssc32, open_port};
