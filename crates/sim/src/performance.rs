//! The seed's gait performance function (§19.1, eqs. 19.1–19.11), measured on a simulated walk.
//!
//! The walk itself is driven by a closure that returns each control period's joint targets
//! and which legs swing, so this crate does not depend on the gait generator; the composition
//! (generator + model + optimizer) lives in `hexapodd optimize-gait`.
//!
//! The terms, raw (before the weights k that normalize them to 1 on a reference walk):
//! - stability `∫ Ms dt`, `Ms = 10` while the ZMP margin is ≤ 0 (or no foot touches);
//! - clearance `∫ Σ max(0, 0.02 − cᵢ) dt` over the swinging feet, cᵢ the foot's height above
//!   the floor (eq. 19.4's cases are garbled in the seed; this is what its text describes: a
//!   penalty for every swing foot below the 2 cm the requirements ask);
//! - torques `∫ Σ |τᵢ| dt` over the 18 servos;
//! - displacement `sqrt(|v² − d²|)`, v the distance the gait commanded and d the distance the
//!   body moved (eq. 19.6 takes the root of a difference that can be negative);
//! - impact `Σ Fe²` over samples and feet, `Fe = Fz` above the threshold `m g / 3`, else 0;
//! - tangential `Σ (|Fx| + |Fy|)` over samples and feet;
//! - smoothness of the profile's knots, `Σ (Zᵢ − Zᵢ₋₁)²` from the ground through the knots back
//!   to the ground (eq. 19.10's plain sum telescopes to `Zₙ − Z₁`, which says nothing about
//!   smoothness; the squared differences are the usual roughness penalty).
//!
//! Sums over samples are taken at every simulator step, so a walk must be compared only with
//! walks at the same step size.

use hexapod_kinematics::nalgebra::Vector2;
use hexapod_kinematics::{GRAVITY, JointAngles};
use serde::Serialize;

use crate::model::Dynamics;
use crate::thesis::SimError;

/// Swing feet below this height are penalized, m (requirements, §3).
pub const CLEARANCE_MIN_M: f64 = 0.02;
/// The stability term's value while the ZMP is outside the support (eq. 19.2).
pub const UNSTABLE_PENALTY: f64 = 10.0;

/// The seven terms of the performance function.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Terms {
    pub stability: f64,
    pub tangential: f64,
    pub clearance: f64,
    pub torques: f64,
    pub displacement: f64,
    pub impact: f64,
    pub smoothness: f64,
}

impl Terms {
    /// The terms' names, in [`Terms::to_array`] order (the order of eqs. 19.21–19.27).
    pub const NAMES: [&'static str; 7] = [
        "stability",
        "tangential forces",
        "clearance",
        "torques",
        "displacement",
        "impact",
        "smoothness",
    ];

    pub fn to_array(&self) -> [f64; 7] {
        [
            self.stability,
            self.tangential,
            self.clearance,
            self.torques,
            self.displacement,
            self.impact,
            self.smoothness,
        ]
    }

    pub fn from_array(a: [f64; 7]) -> Self {
        Self {
            stability: a[0],
            tangential: a[1],
            clearance: a[2],
            torques: a[3],
            displacement: a[4],
            impact: a[5],
            smoothness: a[6],
        }
    }

    /// The weights that make every term of `reference` 1, except stability, whose weight is 1
    /// (§19.3): a reference walk is stable, so its stability term is 0. A zero reference term
    /// keeps the weight 1.
    pub fn weights_for(reference: &Terms) -> Terms {
        let mut k = reference
            .to_array()
            .map(|v| if v > 0.0 { 1.0 / v } else { 1.0 });
        k[0] = 1.0;
        Terms::from_array(k)
    }

    /// Term by term `self × k`.
    pub fn weighted(&self, k: &Terms) -> Terms {
        let (a, b) = (self.to_array(), k.to_array());
        Terms::from_array(std::array::from_fn(|i| a[i] * b[i]))
    }

    /// The sum of the terms (eq. 19.11).
    pub fn total(&self) -> f64 {
        self.to_array().iter().sum()
    }
}

/// The smoothness of a swing profile's knot heights above the ground (m): the squared
/// differences from the ground through the knots back to the ground.
pub fn smoothness(heights: &[f64]) -> f64 {
    let mut prev = 0.0;
    let mut sum = 0.0;
    for h in heights.iter().chain(std::iter::once(&0.0)) {
        sum += (h - prev) * (h - prev);
        prev = *h;
    }
    sum
}

/// One control period of a walk, as the gait asks it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaitTick {
    pub joints: JointAngles,
    /// Legs in their return (swing) stroke.
    pub swinging: [bool; 6],
    /// The body's commanded motion this period, m (body frame).
    pub moved: Vector2<f64>,
}

/// Why a walk could not be measured.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WalkError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error("gait: {0}")]
    Gait(String),
    #[error("the simulation diverged at t = {0:.3} s")]
    Diverged(f64),
}

/// A measured walk: the raw terms (smoothness 0: it belongs to the profile, not the walk) and
/// what the body did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct WalkMeasure {
    pub terms: Terms,
    /// Smallest ZMP margin over the walk, m.
    pub zmp_margin_min_m: f64,
    /// Distance commanded and distance moved, m.
    pub commanded_m: f64,
    pub moved_m: f64,
}

/// Walk `ticks` control periods of `period_s` under `gait`, measuring the terms at every
/// simulator step.
pub fn measure_walk<M: Dynamics + ?Sized>(
    model: &mut M,
    period_s: f64,
    ticks: usize,
    mut gait: impl FnMut() -> Result<GaitTick, String>,
) -> Result<WalkMeasure, WalkError> {
    let dt = model.dt_s();
    let steps = (period_s / dt).round().max(1.0) as usize;
    let threshold = model.robot().total_mass() * GRAVITY / 3.0;
    let start = model.state().position.xy();
    let mut t = Terms::default();
    let mut commanded = Vector2::zeros();
    let mut margin_min = f64::INFINITY;
    for _ in 0..ticks {
        let g = gait().map_err(WalkError::Gait)?;
        commanded += g.moved;
        for _ in 0..steps {
            let floor = model.floor_z_m();
            let s = model.step(&g.joints)?;
            let margin = s.stability_margin().unwrap_or(f64::NEG_INFINITY);
            margin_min = margin_min.min(margin);
            if margin <= 0.0 {
                t.stability += UNSTABLE_PENALTY * dt;
            }
            for k in 0..6 {
                if g.swinging[k] {
                    let c = s.foot_positions[k].z - floor;
                    t.clearance += (CLEARANCE_MIN_M - c).max(0.0) * dt;
                }
                let f = s.foot_forces[k];
                if f.z > threshold {
                    t.impact += f.z * f.z;
                }
                t.tangential += f.x.abs() + f.y.abs();
            }
            t.torques += s
                .joint_torques
                .iter()
                .flatten()
                .map(|v| v.abs())
                .sum::<f64>()
                * dt;
            if !s.position.iter().all(|v| v.is_finite()) {
                return Err(WalkError::Diverged(s.time_s));
            }
        }
    }
    let moved = (model.state().position.xy() - start).norm();
    let v = commanded.norm();
    t.displacement = (v * v - moved * moved).abs().sqrt();
    Ok(WalkMeasure {
        terms: t,
        zmp_margin_min_m: margin_min,
        commanded_m: v,
        moved_m: moved,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_normalize_the_reference_to_one_except_stability() {
        let r = Terms::from_array([0.0, 2.0, 0.5, 4.0, 0.25, 0.0, 8.0]);
        let k = Terms::weights_for(&r);
        assert_eq!(
            r.weighted(&k).to_array(),
            [0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 1.0]
        );
        assert_eq!(k.stability, 1.0);
        assert_eq!(k.impact, 1.0);
    }

    #[test]
    fn smoothness_of_a_flat_profile_is_its_two_ramps() {
        assert!((smoothness(&[0.02; 5]) - 2.0 * 0.02f64.powi(2)).abs() < 1e-15);
        assert_eq!(smoothness(&[]), 0.0);
    }
}
