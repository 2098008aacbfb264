//! The real robot behind the controller's actuator/sensor interface: joint targets become one
//! SSC-32 group move per control period; frames come from a [`FrameSource`]; the clock is
//! monotonic.

use std::time::{Duration, Instant};

use hexapod_kinematics::{ImageFrame, JointAngles, RobotIo};

use crate::frames::FrameSource;
use crate::protocol::LinkBudget;
use crate::servos::Servos;
use crate::ssc32::{DriverError, Port, Ssc32};

/// The SSC-32 robot.
pub struct Ssc32Robot<P: Port> {
    board: Ssc32<P>,
    servos: Servos,
    camera: Option<Box<dyn FrameSource>>,
    start: Instant,
    pulses: [(u8, u16); 18],
    clamped_total: u64,
    last_clamped: usize,
    frames_sent: u64,
}

impl<P: Port> Ssc32Robot<P> {
    /// Check the link budget of the configured frame rate, and that the board answers `VER`.
    pub fn new(
        mut board: Ssc32<P>,
        servos: Servos,
        camera: Option<Box<dyn FrameSource>>,
    ) -> Result<(Self, String), DriverError> {
        let c = &servos.config;
        let budget = LinkBudget::worst_case(18, c.baud, c.frame_rate_hz, c.move_time_ms);
        if !budget.fits() {
            return Err(DriverError::Link(format!(
                "{budget}; use a higher baud rate or a lower frame rate"
            )));
        }
        let version = board.version()?;
        Ok((
            Self {
                board,
                servos,
                camera,
                start: Instant::now(),
                pulses: [(0, 1500); 18],
                clamped_total: 0,
                last_clamped: 0,
                frames_sent: 0,
            },
            version,
        ))
    }

    pub fn board(&mut self) -> &mut Ssc32<P> {
        &mut self.board
    }
    pub fn servos(&self) -> &Servos {
        &self.servos
    }
    /// Joint targets clamped to the servo limits, over the run and in the last frame.
    pub fn clamped(&self) -> (u64, usize) {
        (self.clamped_total, self.last_clamped)
    }
    pub fn frames_sent(&self) -> u64 {
        self.frames_sent
    }

    /// The servos' current joint angles from `QP` (10 µs resolution).
    pub fn read_joints(&mut self) -> Result<JointAngles, DriverError> {
        let channels = self.servos.channels();
        let mut us = [0u16; 18];
        self.board.pulses(&channels, &mut us)?;
        Ok(std::array::from_fn(|leg| {
            std::array::from_fn(|j| {
                self.servos
                    .angle(hexapod_kinematics::LegId::ALL[leg], j, us[3 * leg + j])
            })
        }))
    }

    /// Free every servo (they go limp).
    pub fn free_all(&mut self) -> Result<(), DriverError> {
        let channels = self.servos.channels();
        self.board.free(&channels)
    }

    /// Move to `q` over `time` with one timed group move (a soft start or a stand-down).
    pub fn move_slowly(&mut self, q: &JointAngles, time: Duration) -> Result<(), DriverError> {
        self.last_clamped = self.servos.pulses(q, &mut self.pulses);
        self.clamped_total += self.last_clamped as u64;
        self.board.resend_all();
        let ms = time.as_millis().min(u16::MAX as u128) as u16;
        self.board.move_servos(&self.pulses, Some(ms))?;
        Ok(())
    }
}

impl<P: Port> RobotIo for Ssc32Robot<P> {
    type Error = DriverError;

    fn command(&mut self, targets: &JointAngles) -> Result<(), DriverError> {
        self.last_clamped = self.servos.pulses(targets, &mut self.pulses);
        self.clamped_total += self.last_clamped as u64;
        self.board
            .move_servos(&self.pulses, self.servos.config.move_time_ms)?;
        self.frames_sent += 1;
        Ok(())
    }

    fn latest_frame(&mut self, frame: &mut ImageFrame) -> Result<bool, DriverError> {
        let now = self.time_s();
        match &mut self.camera {
            Some(cam) => cam
                .latest(frame, now)
                .map_err(|e| DriverError::Disconnected {
                    port: "camera".into(),
                    message: e.to_string(),
                }),
            None => Ok(false),
        }
    }

    fn time_s(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }
}
