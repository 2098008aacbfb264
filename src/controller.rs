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
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_kinematics::{JointAngles, Robot};
use hexapod_nav::mission::{Goal, MissionOutput};
use hexapod_nav::{Course, LineView, Mission, MissionConfig};

use crate::perception::Projection;

pub struct Controller {
    robot: Robot,
    mission: Mission,
    gait: Generator,
    view: LineView,
    projection: Projection,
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
            view: LineView::new(),
            projection,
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
    /// Where the mission believes the body is.
    pub fn localization(&self) -> &hexapod_nav::mission::Localization {
        self.mission.localization()
    }
    /// Body height while walking, m.
    pub fn height(&self) -> f64 {
        self.height
    }
    pub fn replans(&self) -> u32 {
        self.mission.replans()
    }

    /// Whether the mission follows a line now (its motion command is line following).
    pub fn following_line(&self) -> bool {
        self.mission.motion_command().action == hexapod_nav::motion::MotionAction::FollowLine
    }

    /// The leg odometry's measured scale (map distance over the gait's).
    pub fn odometry_scale(&self) -> f64 {
        self.mission.odometry().scale()
    }

    /// A new detection: its goal points in input-image px, the crossroad flag and where the
    /// line ends in view, if it does (input-image px).
    pub fn see(
        &mut self,
        goals_input: &[Vector2<f64>],
        crossroad: bool,
        end: Option<Vector2<f64>>,
        floor_rgb: Option<[f64; 3]>,
    ) {
        self.view.set_floor(floor_rgb);
        let (projection, height) = (self.projection, self.height);
        self.view.update_with_end(
            goals_input
                .iter()
                .filter_map(|g| projection.floor_point(g, height)),
            crossroad,
            end.and_then(|e| projection.floor_point(&e, height)),
        );
    }

    /// This period's mission decision and gait output (its `joints` are the targets to send).
    pub fn step(&mut self, dt: f64) -> Result<(MissionOutput, &GaitOutput)> {
        let perception =
            self.view
                .perception_aimed(self.moved, self.turned, self.mission.far_point_aim_rad());
        let out = self.mission.step(&perception, dt);
        let g = self.gait.step(&out.gait, dt).context("gait")?;
        self.swinging = g.swinging;
        Ok((out, g))
    }

    /// After the period: the joint angles now and which feet touch the ground (`None`: the
    /// ones the gait did not lift). Leg odometry: the feet on the ground stay put, so the body
    /// moved by the opposite of their mean motion, and turned by their rotation.
    pub fn observe(&mut self, measured: &JointAngles, contact: Option<&[bool; 6]>) {
        let stance: [bool; 6] =
            std::array::from_fn(|k| !self.swinging[k] && contact.is_none_or(|c| c[k]));
        (self.moved, self.turned) = self
            .robot
            .leg_odometry(&self.measured, measured, &stance)
            .unwrap_or((Vector2::zeros(), 0.0));
        self.view.moved(self.moved, self.turned);
        self.measured = *measured;
    }
}
