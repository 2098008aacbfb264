//! The controller both loops run, in simulation and on the real robot: detections → floor
//! points → mission → line tracker → gait → joint targets, with leg odometry carrying the floor
//! points between camera frames.
//!
//! Per control period the loop calls [`Controller::see`] when vision has a new result,
//! [`Controller::step`] for this period's joint targets, sends them, and after the period
//! [`Controller::observe`] with the joint angles the servos report (in simulation the measured
//! ones; on hardware without position feedback, the commanded ones).

use std::sync::Arc;

use anyhow::{Context, Result};
use hexapod_gait::{GaitConfig, GaitOutput, Generator};
use hexapod_kinematics::nalgebra::{Rotation2, Vector2};
use hexapod_kinematics::{JointAngles, Robot};
use hexapod_nav::mission::{Goal, MissionOutput};
use hexapod_nav::{Course, Mission, MissionConfig};

use crate::perception::{Projection, Tracker};

pub struct Controller {
    robot: Robot,
    mission: Mission,
    gait: Generator,
    tracker: Tracker,
    height: f64,
    measured: JointAngles,
    swinging: [bool; 6],
    moved: Vector2<f64>,
    turned: f64,
}

impl Controller {
    /// Plan the mission from `start` over `goals` on `course`; `step_length` is the tracker's
    /// stride (m per step); `projection` maps image points to the floor.
    pub fn new(
        robot: &Robot,
        course: Arc<Course>,
        gait: &GaitConfig,
        start: u32,
        goals: Vec<Goal>,
        step_length: f64,
        projection: Projection,
    ) -> Result<Self> {
        let mut cfg = MissionConfig::default();
        cfg.motion.tracker.step_length_m = step_length;
        cfg.motion.walk_step_length_m = step_length;
        let mission = Mission::new(course, start, goals, cfg).context("planning the mission")?;
        let generator = Generator::new(robot, gait).context("the gait generator")?;
        let measured = robot
            .standing_angles()
            .context("the robot cannot stand on its normal foot positions")?;
        Ok(Self {
            robot: robot.clone(),
            mission,
            gait: generator,
            tracker: Tracker::new(projection),
            height: gait.height_m.unwrap_or(robot.standing_height),
            measured,
            swinging: [false; 6],
            moved: Vector2::zeros(),
            turned: 0.0,
        })
    }

    /// The heading the mission starts with (along the first edge), rad.
    pub fn heading(&self) -> f64 {
        self.mission.localization().heading()
    }
    /// Body height while walking, m.
    pub fn height(&self) -> f64 {
        self.height
    }
    pub fn replans(&self) -> u32 {
        self.mission.replans()
    }

    /// A new detection: its goal points in input-image px and the crossroad flag.
    pub fn see(&mut self, goals_input: &[Vector2<f64>], crossroad: bool) {
        self.tracker.update(goals_input, crossroad, self.height);
    }

    /// This period's mission decision and gait output (its `joints` are the targets to send).
    pub fn step(&mut self, dt: f64) -> Result<(MissionOutput, &GaitOutput)> {
        let perception = self.tracker.perception(self.moved, self.turned);
        let out = self.mission.step(&perception, dt);
        let g = self.gait.step(&out.gait, dt).context("gait")?;
        self.swinging = g.swinging;
        Ok((out, g))
    }

    /// After the period: the joint angles now and which feet touch the ground (`None`: the
    /// ones the gait did not lift). Leg odometry: the feet on the ground stay put, so the body
    /// moved by the opposite of their mean motion, and turned by their rotation.
    pub fn observe(&mut self, measured: &JointAngles, contact: Option<&[bool; 6]>) {
        let before = self.robot.feet_in_body(&self.measured);
        let after = self.robot.feet_in_body(measured);
        let stance = |k: usize| !self.swinging[k] && contact.is_none_or(|c| c[k]);
        let (mut n, mut sum_b, mut sum_a) = (0.0, Vector2::zeros(), Vector2::zeros());
        for k in 0..6 {
            if stance(k) {
                sum_b += before[k].xy();
                sum_a += after[k].xy();
                n += 1.0;
            }
        }
        (self.moved, self.turned) = if n >= 3.0 {
            let (cb, ca) = (sum_b / n, sum_a / n);
            let (mut cross, mut dot) = (0.0, 0.0);
            for k in 0..6 {
                if stance(k) {
                    let (b, a) = (before[k].xy() - cb, after[k].xy() - ca);
                    cross += b.perp(&a);
                    dot += b.dot(&a);
                }
            }
            // Feet turned by −ψ in the body frame when the body turned by ψ.
            let psi = -cross.atan2(dot);
            (cb - Rotation2::new(psi) * ca, psi)
        } else {
            (Vector2::zeros(), 0.0)
        };
        self.tracker.moved(self.moved, self.turned);
        self.measured = *measured;
    }
}
