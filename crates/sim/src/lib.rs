//! Simulation of the hexapod and its world (seed ch. 7–8, App. G).
//!
//! This crate owns the seed's dynamic model ([`ThesisModel`]: discrete servo model, spring–damper
//! foot contact, free rigid body coupled to the legs' Newton–Euler dynamics), and will own the
//! rapier3d rigid-body model behind the same actuator/sensor interface, the course world and the
//! simulated camera.
//!
//! ```
//! use hexapod_kinematics::Robot;
//! use hexapod_sim::{SimParams, ThesisModel};
//!
//! let mut sim = ThesisModel::standing(Robot::seed(), SimParams::default())?;
//! let hold = sim.state().joint_angles;
//! let s = sim.run(&hold, 0.5)?;
//! // Resting on six springs: the body sinks by about a sixth of the weight over k.
//! assert!((s.pose.position.z - 0.15).abs() < 1e-3);
//! # Ok::<(), hexapod_sim::SimError>(())
//! ```

pub mod contact;
pub mod scenarios;
pub mod servo;
pub mod thesis;

pub use contact::{ContactParams, ContactPhase, FootContact, FrictionModel};
pub use servo::{ServoParams, ServoState};
pub use thesis::{SimError, SimParams, SimState, ThesisModel};
