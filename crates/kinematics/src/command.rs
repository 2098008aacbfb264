//! The gait command: what navigation asks of the gait generator each tick (seed §17).

use serde::{Deserialize, Serialize};

/// Gait parameters of eqs. 17.11–17.12: step length, walking direction and body rotation per
/// step. A step is one stance phase: the AEP and PEP are `step_length` apart, so the body moves
/// `step_length` while a foot is on the ground (twice per cycle in a tripod gait). SI units;
/// angles counter-clockwise seen from above, 0 = body +x.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitCommand {
    /// v: distance the body travels per step, m (≥ 0).
    pub step_length: f64,
    /// φ: direction of travel in the body frame, rad.
    pub direction: f64,
    /// θ: body rotation per step, rad (positive turns left).
    pub rotation: f64,
}

impl GaitCommand {
    /// Stand still.
    pub const STOP: GaitCommand = GaitCommand {
        step_length: 0.0,
        direction: 0.0,
        rotation: 0.0,
    };

    /// Straight ahead with step length `v`.
    pub fn forward(v: f64) -> Self {
        Self {
            step_length: v,
            ..Self::STOP
        }
    }

    pub fn is_finite(&self) -> bool {
        self.step_length.is_finite() && self.direction.is_finite() && self.rotation.is_finite()
    }
}
