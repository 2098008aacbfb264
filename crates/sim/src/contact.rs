//! Foot–floor contact (§7.3): a penalty spring–damper normal force and tangential friction,
//! as a two-state machine per foot (air / contact).

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::lanes::{Lanes, Mask, N, Vec3s};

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

/// The six feet's contact state side by side, for the thesis model's step: the same state
/// machine and forces as [`FootContact::update`] lane by lane (the same bits, tested), with
/// selections instead of branches and without a call and a packing of vectors per foot.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct FeetContact {
    in_contact: Mask,
    sliding: Mask,
    anchor_x: Lanes,
    anchor_y: Lanes,
}

/// The feet's contact forces and their derivatives, world axes ([`ContactForce`] side by side).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct FeetForce {
    pub force: Vec3s,
    pub stiffness: Vec3s,
    pub damping: Vec3s,
}

impl FeetContact {
    /// Whether each foot is in contact.
    #[inline(always)]
    pub fn in_contact(&self) -> [bool; N] {
        self.in_contact.to_bools()
    }

    /// Whether each foot slid during the last step.
    #[cfg(test)]
    pub fn sliding(&self) -> [bool; N] {
        self.sliding.to_bools()
    }

    /// [`FootContact::update`] for the six feet at world positions `p` and velocities `v`.
    #[inline(always)]
    pub fn update(
        &mut self,
        params: &ContactParams,
        p: &Vec3s,
        v: &Vec3s,
        floor_z: f64,
    ) -> FeetForce {
        let zero = Lanes::default();
        let s = Lanes::splat;
        let (k, c1) = (params.stiffness_n_m, params.damping_n_s_m);
        let depth = s(floor_z) - p.z;
        // In the air where the depth is at most zero (so a NaN depth touches, as for one foot).
        let touching = depth.le(&zero).not();
        let touchdown = touching.and_not(&self.in_contact);
        self.anchor_x = touchdown.select(&p.x, &self.anchor_x);
        self.anchor_y = touchdown.select(&p.y, &self.anchor_y);
        self.in_contact = touching;
        let raw = s(k) * depth - s(c1) * v.z;
        // The floor pushes, never pulls.
        let pushes = touching.and(&raw.gt(&zero));
        let mut out = FeetForce::default();
        out.force.z = pushes.select(&raw, &zero);
        out.stiffness.z = pushes.select(&s(k), &zero);
        out.damping.z = pushes.select(&s(c1), &zero);
        match params.friction {
            FrictionModel::Viscous => {
                let c2 = params.viscous_friction_n_s_m;
                out.force.x = touching.select(&(s(-c2) * v.x), &zero);
                out.force.y = touching.select(&(s(-c2) * v.y), &zero);
                out.damping.x = touching.select(&s(c2), &zero);
                out.damping.y = touching.select(&s(c2), &zero);
                self.sliding = Mask::default();
            }
            FrictionModel::StickSlip => {
                let (kt, ct) = (s(params.stick_stiffness_n_m), s(params.stick_damping_n_s_m));
                let fx = -(p.x - self.anchor_x) * kt - v.x * ct;
                let fy = -(p.y - self.anchor_y) * kt - v.y * ct;
                let cap = s(params.friction_coefficient) * out.force.z;
                let n = (fx * fx + fy * fy).sqrt();
                let slides = touching.and(&n.gt(&cap));
                // Sliding: the force on the cone, the anchor where the spring gives it.
                let scale = cap.div(&n);
                let moving = n.gt(&zero);
                let sx = moving.select(&(fx * scale), &fx);
                let sy = moving.select(&(fy * scale), &fy);
                let ax = p.x + (sx + v.x * ct).div(&kt);
                let ay = p.y + (sy + v.y * ct).div(&kt);
                self.anchor_x = slides.select(&ax, &self.anchor_x);
                self.anchor_y = slides.select(&ay, &self.anchor_y);
                let sticks = touching.and_not(&slides);
                out.force.x = slides.select(&sx, &sticks.select(&fx, &zero));
                out.force.y = slides.select(&sy, &sticks.select(&fy, &zero));
                out.stiffness.x = sticks.select(&kt, &zero);
                out.stiffness.y = sticks.select(&kt, &zero);
                out.damping.x = sticks.select(&ct, &zero);
                out.damping.y = sticks.select(&ct, &zero);
                self.sliding = slides;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn bits(v: &Vector3<f64>) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    proptest! {
        /// The six feet side by side against one foot at a time, over sequences of steps with
        /// feet in the air, touching down, sticking and sliding, with both friction laws.
        #[test]
        fn the_feet_side_by_side_are_each_foot(
            steps in prop::collection::vec(
                prop::array::uniform6((
                    -0.01f64..0.004, -0.02f64..0.02, -0.02f64..0.02,
                    -0.5f64..0.5, -0.5f64..0.5, -0.5f64..0.5,
                )),
                1..40,
            ),
            stick_slip in any::<bool>(),
            mu in prop_oneof![Just(0.0), 0.0f64..1.2],
            // Feet at rest, and a foot whose height is not a number.
            at_rest in any::<bool>(),
            nan_foot in prop::option::of(0usize..N),
            // Large moves slide, small ones stick.
            scale in prop_oneof![Just(1.0), Just(1e-3)],
        ) {
            let params = ContactParams {
                friction: if stick_slip { FrictionModel::StickSlip } else { FrictionModel::Viscous },
                friction_coefficient: mu,
                ..ContactParams::default()
            };
            let floor = 0.001;
            let mut one = [FootContact::default(); N];
            let mut six = FeetContact::default();
            for step in &steps {
                let (mut p, mut v) = (Vec3s::default(), Vec3s::default());
                for (i, &(z, x, y, vx, vy, vz)) in step.iter().enumerate() {
                    p.set(i, &Vector3::new(x * scale, y * scale, floor + z));
                    v.set(i, &Vector3::new(vx * scale, vy * scale, vz));
                    if at_rest && i % 2 == 0 {
                        v.set(i, &Vector3::zeros());
                    }
                }
                if let Some(i) = nan_foot {
                    p.z.0[i] = f64::NAN;
                }
                let got = six.update(&params, &p, &v, floor);
                for (i, foot) in one.iter_mut().enumerate() {
                    let want = foot.update(&params, &p.get(i), &v.get(i), floor);
                    prop_assert_eq!(bits(&got.force.get(i)), bits(&want.force));
                    prop_assert_eq!(bits(&got.stiffness.get(i)), bits(&want.stiffness));
                    prop_assert_eq!(bits(&got.damping.get(i)), bits(&want.damping));
                    prop_assert_eq!(six.in_contact()[i], foot.phase == ContactPhase::Contact);
                    prop_assert_eq!(six.sliding()[i], foot.sliding);
                    if foot.phase == ContactPhase::Contact {
                        prop_assert_eq!(six.anchor_x.0[i].to_bits(), foot.anchor.x.to_bits());
                        prop_assert_eq!(six.anchor_y.0[i].to_bits(), foot.anchor.y.to_bits());
                    }
                }
            }
        }
    }
}
