//! The actuator/sensor interface the controller sees: the simulator and the hardware driver
//! both implement [`RobotIo`], so the controller cannot tell them apart.

use crate::leg::JointAngles;

/// An 8-bit RGB image, row-major, `3 × width × height` bytes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImageFrame {
    pub width: u32,
    pub height: u32,
    /// Capture time on the robot's clock, s.
    pub time_s: f64,
    pub rgb: Vec<u8>,
}

impl ImageFrame {
    /// A black frame of the given size.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            time_s: 0.0,
            rgb: vec![0; 3 * width as usize * height as usize],
        }
    }

    /// Resize in place (reallocates only when the frame grows).
    pub fn resize(&mut self, width: u32, height: u32) {
        self.width = width;
        self.height = height;
        self.rgb.resize(3 * width as usize * height as usize, 0);
    }

    /// The pixel at column `u`, row `v`.
    pub fn pixel(&self, u: u32, v: u32) -> [u8; 3] {
        let i = 3 * (v as usize * self.width as usize + u as usize);
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }
}

/// A robot as the control loop drives it: once per control period it sends the joint targets
/// and may pick up a camera frame.
pub trait RobotIo {
    type Error: std::error::Error + Send + Sync + 'static;

    /// Command the 18 joint targets (rad) for the next control period. A simulator integrates
    /// the period; hardware writes a servo frame and returns without waiting.
    fn command(&mut self, targets: &JointAngles) -> Result<(), Self::Error>;

    /// Copy the newest camera frame into `frame` if it is newer than `frame.time_s`; returns
    /// whether it did. Never blocks.
    fn latest_frame(&mut self, frame: &mut ImageFrame) -> Result<bool, Self::Error>;

    /// The robot's clock, s (simulated time, or a monotonic clock on hardware).
    fn time_s(&self) -> f64;
}
