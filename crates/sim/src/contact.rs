//! Foot–floor contact (§7.3): a penalty spring–damper normal force and tangential friction,
//! as a two-state machine per foot (air / contact).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// Tangential friction law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FrictionModel {
    /// The seed's viscous friction, `F_t = −c₂ v_t` (eq. 7.41). A foot under a steady
    /// sideways load creeps, which makes a walking robot yaw-wobble (App. G.3).
    #[default]
    Viscous,
    /// Stick–slip Coulomb friction: a planted foot is held to its touchdown point by a stiff
    /// spring–damper, capped at `μ F_n`; beyond the cap it slides, and the anchor follows.
    StickSlip,
}

/// Contact parameters (§7.3) and the friction option.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactParams {
    /// Normal stiffness k, N/m (eq. 7.31: 239 N/cm).
    pub stiffness_n_m: f64,
    /// Normal damping c₁, N·s/m (eq. 7.37, critical for the whole robot on one foot).
    pub damping_n_s_m: f64,
    /// Viscous tangential friction c₂ = c₃, N·s/m (eq. 7.50).
    pub viscous_friction_n_s_m: f64,
    pub friction: FrictionModel,
    /// Coulomb friction coefficient μ (stick–slip only; the seed gives none: 0.6, rubber-tipped
    /// feet on a painted floor).
    pub friction_coefficient: f64,
    /// Tangential stiffness of a sticking foot, N/m (stick–slip only).
    pub stick_stiffness_n_m: f64,
    /// Tangential damping of a sticking foot, N·s/m (stick–slip only).
    pub stick_damping_n_s_m: f64,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            stiffness_n_m: 23_900.0,
            damping_n_s_m: 241.33,
            viscous_friction_n_s_m: 459.0,
            friction: FrictionModel::Viscous,
            friction_coefficient: 0.6,
            stick_stiffness_n_m: 23_900.0,
            stick_damping_n_s_m: 241.33,
        }
    }
}

/// Whether a foot touches the floor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactPhase {
    #[default]
    Air,
    Contact,
}

/// Per-foot contact state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootContact {
    pub phase: ContactPhase,
    /// Stick–slip anchor on the floor (world x, y).
    pub anchor: Vector2<f64>,
    /// Sliding during the last step (stick–slip: the friction cone was saturated).
    pub sliding: bool,
}

/// The contact force and its derivatives with respect to the foot's world position and
/// velocity, diagonal in world axes (x, y, z), for the linearly implicit integrator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactForce {
    pub force: Vector3<f64>,
    /// −∂F/∂x (diagonal).
    pub stiffness: Vector3<f64>,
    /// −∂F/∂v (diagonal).
    pub damping: Vector3<f64>,
}

impl FootContact {
    /// Contact force on a foot at world position `p` with world velocity `v` over a flat
    /// floor at height `floor_z`; advances the state machine.
    pub fn update(
        &mut self,
        params: &ContactParams,
        p: &Vector3<f64>,
        v: &Vector3<f64>,
        floor_z: f64,
    ) -> ContactForce {
        let depth = floor_z - p.z;
        if depth <= 0.0 {
            self.phase = ContactPhase::Air;
            self.sliding = false;
            return ContactForce::default();
        }
        if self.phase == ContactPhase::Air {
            self.anchor = p.xy();
            self.phase = ContactPhase::Contact;
        }
        let k = params.stiffness_n_m;
        let c1 = params.damping_n_s_m;
        let raw = k * depth - c1 * v.z;
        // The floor pushes, never pulls.
        let (fz, kz, cz) = if raw > 0.0 {
            (raw, k, c1)
        } else {
            (0.0, 0.0, 0.0)
        };
        let mut out = ContactForce {
            force: Vector3::new(0.0, 0.0, fz),
            stiffness: Vector3::new(0.0, 0.0, kz),
            damping: Vector3::new(0.0, 0.0, cz),
        };
        match params.friction {
            FrictionModel::Viscous => {
                let c2 = params.viscous_friction_n_s_m;
                out.force.x = -c2 * v.x;
                out.force.y = -c2 * v.y;
                out.damping.x = c2;
                out.damping.y = c2;
                self.sliding = false;
            }
            FrictionModel::StickSlip => {
                let kt = params.stick_stiffness_n_m;
                let ct = params.stick_damping_n_s_m;
                let ft = -(p.xy() - self.anchor) * kt - v.xy() * ct;
                let cap = params.friction_coefficient * fz;
                let n = ft.norm();
                if n > cap {
                    // Slide: the force lies on the cone, the anchor moves so that the spring
                    // would give exactly that force.
                    let f = if n > 0.0 { ft * (cap / n) } else { ft };
                    self.anchor = p.xy() + (f + v.xy() * ct) / kt;
                    out.force.x = f.x;
                    out.force.y = f.y;
                    self.sliding = true;
                } else {
                    out.force.x = ft.x;
                    out.force.y = ft.y;
                    out.stiffness.x = kt;
                    out.stiffness.y = kt;
                    out.damping.x = ct;
                    out.damping.y = ct;
                    self.sliding = false;
                }
            }
        }
        out
    }
}
