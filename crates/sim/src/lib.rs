//! Simulation of the hexapod and its world (seed ch. 7–8, App. G).
//!
//! This crate owns
//! - the seed's dynamic model ([`ThesisModel`]: discrete servo model, spring–damper foot
//!   contact, free rigid body coupled to the legs' Newton–Euler dynamics) and its App. G
//!   scenarios ([`scenarios`]);
//! - the simulated camera: a physical pinhole fitted to the seed's floor calibration
//!   ([`camera`]) and a renderer of the course as it sees it ([`render`]);
//! - [`SimulatedRobot`], the simulator behind the controller's [`RobotIo`] interface;
//! - the ground truth's [`judge`] of a mission's claims, and the randomized plant of
//!   [`world`] (friction, masses, servos, camera mounting, lighting, tape).
//!
//! The course itself (floor, nodes, edges, tape) is described by `hexapod_nav::course`. The
//! rapier3d rigid-body model will join behind the same interface.
//!
//! [`RobotIo`]: hexapod_kinematics::RobotIo
//!
//! ```
//! use hexapod_kinematics::Robot;
//! use hexapod_sim::{SimParams, ThesisModel};
//!
//! let mut sim = ThesisModel::standing(Robot::seed(), SimParams::default())?;
//! let hold = sim.state().joint_angles;
//! let s = sim.run(&hold, 0.5)?;
//! // Resting on six springs: the body sinks by about a sixth of the weight over k.
//! assert!((s.position.z - 0.15).abs() < 1e-3);
//! # Ok::<(), hexapod_sim::SimError>(())
//! ```

pub mod camera;
pub mod contact;
pub mod gait_optimization;
pub mod judge;
mod lanes;
mod legs;
pub mod model;
pub mod performance;
pub mod rapier;
pub mod render;
pub mod robot;
pub mod scenarios;
pub mod servo;
pub mod terrain;
pub mod thesis;
pub mod world;

pub use camera::{PinholeCamera, seed_camera};
pub use contact::{ContactParams, ContactPhase, FootContact, FrictionModel};
pub use judge::{GoalVerdict, Judge, Verdict};
pub use model::{AnyModel, Dynamics, ModelKind};
pub use rapier::{JointKind, RapierModel, RapierParams};
pub use render::{RenderOptions, Renderer};
pub use robot::SimulatedRobot;
pub use servo::{ServoParams, ServoState, ServoStep};
pub use thesis::{SimError, SimParams, SimState, ThesisModel};
pub use world::{WorldDraw, WorldRanges};
