//! Gait generation for the hexapod (seed ch. 16–19, App. C).
//!
//! - [`pattern`]: gait patterns as data (tripod, ripple, wave: swing starts and duty factor).
//! - [`constraints`]: the extreme positions AEP/PEP (eqs. 17.11–17.12) and their constraints
//!   (reach annulus, leg domains, joint limits), resolved in the seed's order — lower v, then θ —
//!   by closed forms or numerically, with a report of what was limited and why.
//! - [`trajectory`]: the swing height profile through N knots.
//! - [`generator`]: command in, six foot targets out, at any control rate.
//! - [`posture`]: the body's offset over planted feet, its computed limits, a single-leg lift.
//! - [`optimize`]: Nelder–Mead over the swing profile, with the cost as a closure so this crate
//!   does not depend on the simulator.

pub mod constraints;
pub mod generator;
pub mod optimize;
pub mod pattern;
pub mod posture;
pub mod trajectory;

pub use constraints::{Constraints, Extreme, LegGeometry, Limits, Reason, Solver};
pub use generator::{DEFAULT_GAIT_TOML, GaitConfig, GaitError, GaitOutput, Generator, PatternSpec};
pub use pattern::Pattern;
pub use posture::{BodyOffset, PostureConfig, PostureLimit, PostureReport};
pub use trajectory::SwingProfile;

pub(crate) use hexapod_kinematics::trig::sin_cos;

/// The plane rotation with sine `s` and cosine `c` (what `Rotation2::new` builds from the C
/// library's sine and cosine of its angle).
#[inline]
pub(crate) fn rotation2(s: f64, c: f64) -> hexapod_kinematics::nalgebra::Rotation2<f64> {
    use hexapod_kinematics::nalgebra::{Matrix2, Rotation2};
    Rotation2::from_matrix_unchecked(Matrix2::new(c, -s, s, c))
}
