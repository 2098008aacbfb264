//! The six legs' share of a thesis-model step, in body coordinates: forward kinematics, the
//! Newton–Euler pass and what the body's solve needs of the legs (their links' centres of mass
//! and inertias), fused so that each link's rotation is formed once and no vector is carried
//! from one link frame to the next.
//!
//! This is Newton–Euler in base coordinates — the recursion of Luh, Walker and Paul with every
//! quantity expressed in the body frame — rather than the seed's form (eqs. 7.15–7.23, each
//! quantity in its own link's frame, [`hexapod_kinematics::LegModel::newton_euler`]). The
//! physics is the same; the tests check that the two agree to rounding.
//!
//! The legs are data-parallel: every quantity is stored for the six legs side by side
//! ([`crate::lanes`]) and every operation works on all six at once.

use nalgebra::{Matrix3, Vector3};

use hexapod_kinematics::{FrameMotion, LegModel};

use crate::lanes::{Lanes, Mat3s, N, Vec3s};
use crate::thesis::SpatialInertia;

/// Legs computed side by side in the long chains of the pass: two, whose vectors fit the CPU's
/// registers (six spill theirs to memory at every operation).
const W: usize = 2;

/// The six legs' constants as the fused pass uses them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Legs {
    mount_rot: Mat3s,
    mount_pos: Vec3s,
    links: [LinkLanes; 3],
    foot_offset: Lanes,
}

#[derive(Debug, Clone, Copy, Default)]
struct LinkLanes {
    sin_alpha: Lanes,
    cos_alpha: Lanes,
    a: Lanes,
    d: Lanes,
    theta_offset: Lanes,
    mass: Lanes,
    /// Centre of mass and inertia about it, link frame.
    com: Vec3s,
    inertia: Mat3s,
}

/// The legs' kinematics at the current joint angles and rates, body frame: each link's joint
/// axis (the third column of body ← link), origin (on the joint axis), centre of mass and
/// inertia about it (body axes); the foot point and its velocity relative to the body.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LegsKinematics {
    axis: [Vec3s; 3],
    origin: [Vec3s; 3],
    pub com: [Vec3s; 3],
    pub inertia: [Mat3s; 3],
    pub foot: Vec3s,
    pub foot_velocity: Vec3s,
}

/// What each leg does to the body and asks of its servos.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LegsWrench {
    /// Joint torques the servos must produce, N·m, by joint.
    pub torques: [Lanes; 3],
    /// Force of the leg on the body and its moment about the body origin, body frame.
    pub force: Vec3s,
    pub torque: Vec3s,
    /// Proper acceleration (`a − g`) of each link's centre of mass, body frame.
    pub com_accel: [Vec3s; 3],
}

/// What the ZMP needs of the links, summed over them, body frame: `Σ m a`, `Σ m c aᵀ` and
/// `Σ m c cᵀ` (a the proper acceleration of the centre of mass c), the matrices by columns.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LinkMoments {
    pub mass_accel: Vector3<f64>,
    pub com_mass_accel: Matrix3<f64>,
    pub second_moment: Matrix3<f64>,
}

impl Legs {
    pub fn new(legs: &[LegModel; N]) -> Self {
        let mut out = Self {
            mount_rot: Mat3s::default(),
            mount_pos: Vec3s::default(),
            links: [LinkLanes::default(); 3],
            foot_offset: Lanes(legs.each_ref().map(|l| l.foot_offset)),
        };
        for (i, leg) in legs.iter().enumerate() {
            out.mount_rot.set(i, leg.mount.rotation.matrix());
            out.mount_pos.set(i, &leg.mount.translation.vector);
            for (c, l) in out.links.iter_mut().zip(&leg.links) {
                (c.sin_alpha.0[i], c.cos_alpha.0[i]) = l.alpha.sin_cos();
                c.a.0[i] = l.a;
                c.d.0[i] = l.d;
                c.theta_offset.0[i] = l.theta_offset;
                c.mass.0[i] = l.mass.mass;
                c.com.set(i, &l.mass.com);
                c.inertia.set(i, &l.mass.inertia);
            }
        }
        out
    }

    /// Masses of the links of one joint, per leg.
    #[cfg(test)]
    pub fn mass(&self, link: usize) -> &Lanes {
        &self.links[link].mass
    }

    /// Forward kinematics of the links and the feet for joint angles `q` and rates `qd`.
    ///
    /// Each modified-DH step `RotX(α) TransX(a) RotZ(θ) TransZ(d)` is applied to the parent's
    /// columns directly: with `b₁ = cos α c₁ + sin α c₂` and `z = cos α c₂ − sin α c₁` the
    /// child's columns are `(cos θ c₀ + sin θ b₁, cos θ b₁ − sin θ c₀, z)` and its origin is
    /// the parent's plus `a c₀ + d z`.
    pub fn kinematics(&self, q: &[Lanes; 3], qd: &[Lanes; 3], out: &mut LegsKinematics) {
        // Legs s .. s + W at a time.
        for s in (0..N).step_by(W) {
            let theta: [Lanes<W>; 3] =
                std::array::from_fn(|k| q[k].chunk(s) + self.links[k].theta_offset.chunk(s));
            let rate: [Lanes<W>; 3] = std::array::from_fn(|k| qd[k].chunk(s));
            let (sin0, cos0) = theta[0].sin_cos();
            let (sin1, cos1) = theta[1].sin_cos();
            let (sin2, cos2) = theta[2].sin_cos();
            let (sin, cos) = ([sin0, sin1, sin2], [cos0, cos1, cos2]);
            let [mut c0, mut c1, mut c2] = self.mount_rot.chunk::<W>(s).0;
            let mut origin = self.mount_pos.chunk::<W>(s);
            let mut axes = [Vec3s::<W>::default(); 3];
            let mut origins = [Vec3s::<W>::default(); 3];
            for k in 0..3 {
                let c = &self.links[k];
                let (cos_alpha, sin_alpha) = (c.cos_alpha.chunk(s), c.sin_alpha.chunk(s));
                let b1 = c1 * cos_alpha + c2 * sin_alpha;
                let z = c2 * cos_alpha - c1 * sin_alpha;
                let x = c0 * cos[k] + b1 * sin[k];
                let y = b1 * cos[k] - c0 * sin[k];
                origin += c0 * c.a.chunk(s) + z * c.d.chunk(s);
                let rot = Mat3s([x, y, z]);
                out.axis[k].set_chunk(s, &z);
                out.origin[k].set_chunk(s, &origin);
                out.com[k].set_chunk(s, &(origin + rot.mul_vec(&c.com.chunk(s))));
                out.inertia[k].set_chunk(s, &rot.similarity(&c.inertia.chunk(s)));
                (axes[k], origins[k]) = (z, origin);
                (c0, c1, c2) = (x, y, z);
            }
            let foot = origin + c0 * self.foot_offset.chunk(s);
            let mut foot_velocity = Vec3s::<W>::default();
            for k in 0..3 {
                foot_velocity += axes[k].cross(&(foot - origins[k])) * rate[k];
            }
            out.foot.set_chunk(s, &foot);
            out.foot_velocity.set_chunk(s, &foot_velocity);
        }
    }
}

impl LegsKinematics {
    /// Newton–Euler with the joint rates and accelerations `qd`, `qdd`, the body's motion
    /// `body` (body frame, proper acceleration of its origin) and the ground's force on each
    /// foot `foot_force` (body frame).
    pub fn dynamics(
        &self,
        legs: &Legs,
        qd: &[Lanes; 3],
        qdd: &[Lanes; 3],
        body: &FrameMotion,
        foot_force: &Vec3s,
        out: &mut LegsWrench,
    ) {
        // Legs s .. s + W at a time.
        for s in (0..N).step_by(W) {
            // Outward: angular velocity and acceleration of each link, acceleration of its origin
            // (fixed in the parent link) and of its centre of mass; the inertial force and moment.
            let mut omega = Vec3s::<W>::splat(&body.omega);
            let mut omega_dot = Vec3s::<W>::splat(&body.omega_dot);
            let mut accel = Vec3s::<W>::splat(&body.accel);
            let mut prev_origin = Vec3s::<W>::default();
            let mut force = [Vec3s::<W>::default(); 3];
            let mut moment = [Vec3s::<W>::default(); 3];
            for k in 0..3 {
                let rate = qd[k].chunk::<W>(s);
                let rate_dot = qdd[k].chunk::<W>(s);
                let origin = self.origin[k].chunk::<W>(s);
                let axis = self.axis[k].chunk::<W>(s);
                let p = origin - prev_origin;
                accel += omega_dot.cross(&p) + omega.cross(&omega.cross(&p));
                let spin = axis * rate;
                omega_dot += axis * rate_dot + omega.cross(&spin);
                omega += spin;
                let r = self.com[k].chunk::<W>(s) - origin;
                let ac = accel + omega_dot.cross(&r) + omega.cross(&omega.cross(&r));
                out.com_accel[k].set_chunk(s, &ac);
                force[k] = ac * legs.links[k].mass.chunk(s);
                let inertia = self.inertia[k].chunk::<W>(s);
                moment[k] = inertia.mul_vec(&omega_dot) + omega.cross(&inertia.mul_vec(&omega));
                prev_origin = origin;
            }
            // Inward: the force and moment (about the link origin) each link receives from its
            // parent; at the tip the foot pushes on the ground with −foot_force.
            let mut f_next = -foot_force.chunk::<W>(s);
            let mut n_next = Vec3s::<W>::default();
            let mut next_origin = self.foot.chunk::<W>(s);
            for k in (0..3).rev() {
                let origin = self.origin[k].chunk::<W>(s);
                let f = force[k] + f_next;
                let n = moment[k]
                    + n_next
                    + (self.com[k].chunk::<W>(s) - origin).cross(&force[k])
                    + (next_origin - origin).cross(&f_next);
                out.torques[k].set_chunk(s, &n.dot(&self.axis[k].chunk::<W>(s)));
                f_next = f;
                n_next = n;
                next_origin = origin;
            }
            // The body gives the coxa f₁, n₁ at the coxa origin; the leg's action on the body is
            // their opposite, here about the body origin.
            out.force.set_chunk(s, &-f_next);
            out.torque
                .set_chunk(s, &-(n_next + next_origin.cross(&f_next)));
        }
    }

    /// The links' moments for the ZMP, from their centres of mass and the accelerations of the
    /// last [`LegsKinematics::dynamics`].
    pub fn link_moments(&self, legs: &Legs, wrench: &LegsWrench) -> LinkMoments {
        let mut mass_accel = Vec3s::<N>::default();
        let mut com_mass_accel = Mat3s::<N>::default();
        let mut second_moment = Mat3s::<N>::default();
        for s in (0..N).step_by(W) {
            let mass: [Lanes<W>; 3] = std::array::from_fn(|k| legs.links[k].mass.chunk(s));
            let com: [Vec3s<W>; 3] = std::array::from_fn(|k| self.com[k].chunk(s));
            let ma =
                std::array::from_fn::<_, 3, _>(|k| wrench.com_accel[k].chunk::<W>(s) * mass[k]);
            mass_accel.set_chunk(s, &(ma[0] + ma[1] + ma[2]));
            // Column by column, so that only two columns' sums are live at a time.
            for j in 0..3 {
                let pick = |v: &Vec3s<W>| [v.x, v.y, v.z][j];
                let (mut cma, mut cc) = (Vec3s::<W>::default(), Vec3s::<W>::default());
                for k in 0..3 {
                    cma += com[k] * pick(&ma[k]);
                    cc += com[k] * (pick(&com[k]) * mass[k]);
                }
                com_mass_accel.0[j].set_chunk(s, &cma);
                second_moment.0[j].set_chunk(s, &cc);
            }
        }
        let columns =
            |m: &Mat3s| Matrix3::from_columns(&[m.0[0].sum(), m.0[1].sum(), m.0[2].sum()]);
        LinkMoments {
            mass_accel: mass_accel.sum(),
            com_mass_accel: columns(&com_mass_accel),
            second_moment: columns(&second_moment),
        }
    }

    /// The links of all legs as one rigid body about the body origin.
    pub fn inertia(&self, legs: &Legs) -> SpatialInertia {
        // Each leg's sum over its links, then the sum over the legs.
        let mut mass = Lanes::<N>::default();
        let mut moment = Vec3s::<N>::default();
        let mut inertia = Mat3s::<N>::default();
        for s in (0..N).step_by(W) {
            let mut leg_mass = Lanes::<W>::default();
            let mut leg_moment = Vec3s::<W>::default();
            let mut leg_inertia = Mat3s::<W>::default();
            for k in 0..3 {
                let m = legs.links[k].mass.chunk::<W>(s);
                let c = self.com[k].chunk::<W>(s);
                let c2 = c.dot(&c);
                leg_mass = leg_mass + m;
                leg_moment += c * m;
                // I_c + m (cᵀc 1 − c cᵀ), column by column.
                let link = self.inertia[k].chunk::<W>(s);
                let zero = Lanes::<W>::default();
                let units = [
                    Vec3s {
                        x: c2,
                        y: zero,
                        z: zero,
                    },
                    Vec3s {
                        x: zero,
                        y: c2,
                        z: zero,
                    },
                    Vec3s {
                        x: zero,
                        y: zero,
                        z: c2,
                    },
                ];
                for (j, (unit, cj)) in units.into_iter().zip([c.x, c.y, c.z]).enumerate() {
                    leg_inertia.0[j] += link.0[j] + (unit - c * cj) * m;
                }
            }
            mass.set_chunk(s, &leg_mass);
            moment.set_chunk(s, &leg_moment);
            inertia.set_chunk(s, &leg_inertia);
        }
        SpatialInertia {
            mass: mass.sum(),
            moment: moment.sum(),
            inertia: Matrix3::from_columns(&[
                inertia.0[0].sum(),
                inertia.0[1].sum(),
                inertia.0[2].sum(),
            ]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_kinematics::nalgebra::{Point3, Vector3};
    use hexapod_kinematics::{LegId, LegMotion, Robot};

    fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
        (a - b).norm() <= tol * (1.0 + b.norm())
    }

    /// The fused body-frame pass against the seed's link-frame Newton–Euler and forward
    /// kinematics, over varied joint states, body motions and foot forces.
    #[test]
    fn agrees_with_the_link_frame_newton_euler() {
        let robot = Robot::seed();
        let q0 = robot.standing_angles().unwrap();
        let legs = Legs::new(robot.legs());
        for s in 0..20 {
            let t = s as f64;
            let wave = |n: usize, j: usize, f: f64, p: f64| (f * t + p * (j + 3 * n) as f64).sin();
            let q: [[f64; 3]; 6] = std::array::from_fn(|n| {
                std::array::from_fn(|j| q0[n][j] + 0.3 * wave(n, j, 0.7, 1.0))
            });
            let qd: [[f64; 3]; 6] =
                std::array::from_fn(|n| std::array::from_fn(|j| 4.0 * wave(n, j, 1.3, 2.0)));
            let qdd: [[f64; 3]; 6] =
                std::array::from_fn(|n| std::array::from_fn(|j| 300.0 * wave(n, j, 0.4, -1.0)));
            let body = FrameMotion {
                omega: Vector3::new(0.5 * t.sin(), -0.3, 0.2 * t.cos()),
                omega_dot: Vector3::new(8.0, -3.0 * t.cos(), 5.0),
                accel: Vector3::new(1.0, -2.0 * t.sin(), 9.81 + 0.5),
            };
            let mut foot_force = Vec3s::default();
            for n in 0..6 {
                let f = Vector3::new(0.7 * (t + n as f64).cos(), -1.1, 6.0 + t.sin());
                foot_force.set(n, &f);
            }
            let mut kin = LegsKinematics::default();
            let lanes = |a: &[[f64; 3]; 6]| crate::lanes::by_joint(|i, j| a[i][j]);
            legs.kinematics(&lanes(&q), &lanes(&qd), &mut kin);
            let mut w = LegsWrench::default();
            let (qd_l, qdd_l) = (lanes(&qd), lanes(&qdd));
            kin.dynamics(&legs, &qd_l, &qdd_l, &body, &foot_force, &mut w);

            for (n, leg) in robot.legs().iter().enumerate() {
                let reference = robot.leg_dynamics(
                    leg.id,
                    &LegMotion {
                        q: q[n],
                        qd: qd[n],
                        qdd: qdd[n],
                    },
                    &body,
                    &foot_force.get(n),
                );
                for j in 0..3 {
                    let (a, b) = (w.torques[j].0[n], reference.torques[j]);
                    assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{j}: {a} vs {b}");
                    let acc = &reference.link_com_accel[j];
                    assert!(close(&w.com_accel[j].get(n), acc, 1e-12));
                }
                let m = leg.mount.translation.vector;
                assert!(close(&w.force.get(n), &reference.force_on_base, 1e-12));
                let torque = reference.torque_on_base + m.cross(&reference.force_on_base);
                assert!(close(&w.torque.get(n), &torque, 1e-12));

                let frames = leg.frames(&q[n]);
                assert!(close(&kin.foot.get(n), &leg.foot_in_body(&q[n]), 1e-14));
                let rot = leg.mount.rotation.matrix();
                let v = rot * leg.foot_velocity(&q[n], &qd[n]);
                assert!(close(&kin.foot_velocity.get(n), &v, 1e-13));
                for k in 0..3 {
                    let mp = &leg.links[k].mass;
                    let com = leg.mount * (frames.links[k] * Point3::from(mp.com));
                    assert!(close(&kin.com[k].get(n), &com.coords, 1e-14));
                    let r = rot * frames.links[k].rotation.matrix();
                    let inertia = r * mp.inertia * r.transpose();
                    let err = (kin.inertia[k].get(n) - inertia).norm();
                    assert!(err < 1e-14, "{}: {err}", LegId::ALL[n]);
                    assert_eq!(legs.mass(k).0[n], mp.mass);
                }
            }
        }
    }
}
