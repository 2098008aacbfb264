//! The simulated robot as the controller sees it: a dynamic model (the thesis model by default,
//! or the rapier model) stepped through each control period, and the camera rendering the
//! course at its own frame rate.

use std::time::{Duration, Instant};

use hexapod_kinematics::{ImageFrame, JointAngles, RobotIo};
use hexapod_nav::Course;

use crate::model::Dynamics;
use crate::render::Renderer;
use crate::thesis::{SimError, SimState, ThesisModel};

/// The simulator behind [`RobotIo`].
#[derive(Debug, Clone)]
pub struct SimulatedRobot<M: Dynamics = ThesisModel> {
    pub model: M,
    pub course: Course,
    pub renderer: Renderer,
    /// Control period, s (50 Hz servo frames by default).
    pub control_period_s: f64,
    /// Camera frame period, s (15 Hz by default).
    pub frame_period_s: f64,
    frame: ImageFrame,
    frame_index: u64,
    next_frame_s: f64,
    /// Wall time spent stepping the dynamics and rendering the camera, so far.
    pub dynamics_time: Duration,
    pub render_time: Duration,
}

impl<M: Dynamics> SimulatedRobot<M> {
    pub fn new(model: M, course: Course, renderer: Renderer) -> Self {
        Self {
            model,
            course,
            renderer,
            control_period_s: 0.02,
            frame_period_s: 1.0 / 15.0,
            frame: ImageFrame::default(),
            frame_index: 0,
            next_frame_s: 0.0,
            dynamics_time: Duration::ZERO,
            render_time: Duration::ZERO,
        }
    }

    pub fn state(&self) -> &SimState {
        self.model.state()
    }

    /// Frames rendered so far.
    pub fn frames_rendered(&self) -> u64 {
        self.frame_index
    }

    fn render_due(&mut self) {
        let t = self.model.state().time_s;
        if t + 1e-12 >= self.next_frame_s {
            let started = Instant::now();
            let s = *self.model.state();
            let floor = self.model.floor_z_m();
            self.renderer.render(
                &self.course,
                &s.pose(),
                floor,
                self.frame_index,
                &mut self.frame,
            );
            self.frame.time_s = t;
            self.frame_index += 1;
            self.next_frame_s += self.frame_period_s;
            self.render_time += started.elapsed();
        }
    }
}

impl<M: Dynamics> RobotIo for SimulatedRobot<M> {
    type Error = SimError;

    fn command(&mut self, targets: &JointAngles) -> Result<(), SimError> {
        self.render_due();
        let steps = (self.control_period_s / self.model.dt_s()).round().max(1.0) as u64;
        let started = Instant::now();
        for _ in 0..steps {
            self.model.step(targets)?;
        }
        self.dynamics_time += started.elapsed();
        self.render_due();
        Ok(())
    }

    fn latest_frame(&mut self, frame: &mut ImageFrame) -> Result<bool, SimError> {
        if self.frame_index == 0
            || self.frame.time_s <= frame.time_s && frame.rgb.len() == self.frame.rgb.len()
        {
            return Ok(false);
        }
        frame.resize(self.frame.width, self.frame.height);
        frame.rgb.copy_from_slice(&self.frame.rgb);
        frame.time_s = self.frame.time_s;
        Ok(true)
    }

    fn time_s(&self) -> f64 {
        self.model.state().time_s
    }
}
