//! The hexapod's robot model: its description, frames, kinematics, leg dynamics and stability.
//!
//! This is the base crate of the workspace. It owns
//! - the shared value types: [`LegId`], [`Joint`], joint angles, [`BodyPose`];
//! - the robot description ([`RobotConfig`], TOML) and its validation, with the seed's robot
//!   embedded ([`Robot::seed`]);
//! - forward kinematics of every frame (world ← body ← mount ← coxa ← femur ← tibia ← foot,
//!   Craig's modified DH) and closed-form inverse kinematics per leg (seed ch. 5–6);
//! - recursive Newton–Euler dynamics of a leg on the moving body (seed §7.2);
//! - the zero-moment point, support polygon and stability margin (seed §9);
//! - the actuator/sensor interface [`RobotIo`] that the simulator and the driver implement.
//!
//! It does not own servo, contact or body integration (crate `sim`), gait generation (`gait`)
//! or hardware I/O (`driver`). Units are SI throughout.
//!
//! ```
//! use hexapod_kinematics::{LegId, Robot};
//!
//! let robot = Robot::seed();
//! let q = robot.standing_angles()?;
//! let foot = robot.leg(LegId::L1).foot_in_body(&q[LegId::L1.index()]);
//! assert!((foot - robot.normal_foot(LegId::L1)).norm() < 1e-9);
//! # Ok::<(), hexapod_kinematics::IkError>(())
//! ```

pub mod command;
pub mod config;
pub mod dynamics;
pub mod io;
pub mod lanes;
pub mod leg;
pub mod model;
mod six;
pub mod trig;
pub mod urdf;
pub mod zmp;

pub use command::GaitCommand;
pub use config::{ConfigError, DEFAULT_ROBOT_TOML, RobotConfig, load_robot};
pub use dynamics::{BodyMotion, FrameMotion, GRAVITY, LegDynamics, LegMotion};
pub use io::{ImageFrame, RobotIo};
pub use leg::{Joint, JointAngles, LegAngles, LegId, UnknownLeg};
pub use model::{
    BodyPose, IkError, LegFrames, LegModel, Link, MassProperties, Robot, Transform, dh_transform,
};
pub use nalgebra;
pub use zmp::{MassPoint, SupportPolygon, ZmpSums, zmp};
