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

use nalgebra::Matrix3;

use hexapod_kinematics::{FrameMotion, LegModel};

use crate::lanes::{Lanes, Mat3s, N, Sym3s, Vec3s};
use crate::thesis::SpatialInertia;

/// How the long chains of the pass split the six legs: into chunks whose vectors fit the CPU's
/// sixteen vector registers (six legs at once spill theirs to memory at every operation). With
/// 128-bit vectors (SSE2, x86-64's baseline) a chunk is two legs, with 256-bit (AVX) four and
/// then two. The arithmetic is the same either way, so are the bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Chunks {
    Twos,
    // (Built by the AVX2 step only, which exists on x86-64.)
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    FourTwo,
}

/// Call the free function `$f::<C>(first leg, args…)` for each chunk.
macro_rules! chunked {
    ($chunks:expr, $f:ident, $($arg:expr),*) => {
        match $chunks {
            Chunks::Twos => {
                $f::<2>(0, $($arg),*);
                $f::<2>(2, $($arg),*);
                $f::<2>(4, $($arg),*);
            }
            Chunks::FourTwo => {
                $f::<4>(0, $($arg),*);
                $f::<2>(4, $($arg),*);
            }
        }
    };
}

/// The six legs' constants as the fused pass uses them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Legs {
    mount_rot: Mat3s,
    mount_pos: Vec3s,
    links: [LinkLanes; 3],
    foot_offset: Lanes,
    /// Each leg's mass, the sum over its links.
    leg_mass: Lanes,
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
    inertia: Sym3s,
}

/// The legs' kinematics at the current joint angles and rates, body frame: each link's joint
/// axis (the third column of body ← link), origin (on the joint axis), centre of mass and
/// inertia about it (body axes); the foot point and its velocity relative to the body.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LegsKinematics {
    axis: [Vec3s; 3],
    origin: [Vec3s; 3],
    pub com: [Vec3s; 3],
    pub inertia: [Sym3s; 3],
    pub foot: Vec3s,
    pub foot_velocity: Vec3s,
    /// Each leg's links summed: first moment `Σ m c`, inertia as mass points
    /// `Σ m (cᵀc 1 − c cᵀ)` and about the body origin (that plus `Σ I_c`).
    leg_moment: Vec3s,
    leg_points: Sym3s,
    leg_inertia: Sym3s,
}

/// What each leg does to the body and asks of its servos.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct LegsWrench {
    /// Joint torques the servos must produce, N·m, by joint.
    pub torques: [Lanes; 3],
    /// Force of the leg on the body and its moment about the body origin, body frame.
    pub force: Vec3s,
    pub torque: Vec3s,
    /// The links' rates of change of angular momentum about their centres of mass,
    /// `Σ I ω̇ + ω × I ω` over the leg, body frame.
    pub spin: Vec3s,
}

impl Legs {
    pub fn new(legs: &[LegModel; N]) -> Self {
        let mut out = Self {
            mount_rot: Mat3s::default(),
            mount_pos: Vec3s::default(),
            links: [LinkLanes::default(); 3],
            foot_offset: Lanes(legs.each_ref().map(|l| l.foot_offset)),
            leg_mass: Lanes::default(),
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
        for c in &out.links {
            out.leg_mass = out.leg_mass + c.mass;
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
    #[inline(always)]
    pub fn kinematics(
        &self,
        chunks: Chunks,
        q: &[Lanes; 3],
        qd: &[Lanes; 3],
        out: &mut LegsKinematics,
    ) {
        chunked!(chunks, kinematics_chunk, self, q, qd, out);
    }
}

/// [`Legs::kinematics`] of legs `s .. s + C`.
#[inline(always)]
fn kinematics_chunk<const C: usize>(
    s: usize,
    legs: &Legs,
    q: &[Lanes; 3],
    qd: &[Lanes; 3],
    out: &mut LegsKinematics,
) {
    let l = &legs.links;
    let theta = |k: usize| q[k].chunk::<C>(s) + l[k].theta_offset.chunk(s);
    let rate: [Lanes<C>; 3] = [qd[0].chunk(s), qd[1].chunk(s), qd[2].chunk(s)];
    let (sin0, cos0) = theta(0).sin_cos();
    let (sin1, cos1) = theta(1).sin_cos();
    let (sin2, cos2) = theta(2).sin_cos();
    let (sin, cos) = ([sin0, sin1, sin2], [cos0, cos1, cos2]);
    let [mut c0, mut c1, mut c2] = legs.mount_rot.chunk::<C>(s).0;
    let mut origin = legs.mount_pos.chunk::<C>(s);
    let mut axes = [Vec3s::<C>::default(); 3];
    let mut origins = [Vec3s::<C>::default(); 3];
    let mut leg_moment = Vec3s::<C>::default();
    let mut leg_points = Sym3s::<C>::default();
    let mut leg_spin = Sym3s::<C>::default();
    for k in 0..3 {
        let c = &legs.links[k];
        let (cos_alpha, sin_alpha) = (c.cos_alpha.chunk(s), c.sin_alpha.chunk(s));
        let b1 = c1 * cos_alpha + c2 * sin_alpha;
        let z = c2 * cos_alpha - c1 * sin_alpha;
        origin += c0 * c.a.chunk(s) + z * c.d.chunk(s);
        let x = c0 * cos[k] + b1 * sin[k];
        let y = b1 * cos[k] - c0 * sin[k];
        let rot = Mat3s([x, y, z]);
        out.axis[k].set_chunk(s, &z);
        out.origin[k].set_chunk(s, &origin);
        let com = origin + rot.mul_vec(&c.com.chunk(s));
        let inertia = rot.similarity(&c.inertia.chunk(s));
        out.com[k].set_chunk(s, &com);
        out.inertia[k].set_chunk(s, &inertia);
        // The leg's sums for its inertia: m (cᵀc 1 − c cᵀ) is m (c_y² + c_z²) and so on on
        // the diagonal, −m c_y c_z and so on off it.
        let mc = com * c.mass.chunk(s);
        leg_moment += mc;
        let (xx, yy, zz) = (mc.x * com.x, mc.y * com.y, mc.z * com.z);
        leg_points.diag += Vec3s {
            x: yy + zz,
            y: xx + zz,
            z: xx + yy,
        };
        leg_points.off = leg_points.off
            - Vec3s {
                x: mc.y * com.z,
                y: mc.x * com.z,
                z: mc.x * com.y,
            };
        leg_spin += inertia;
        (axes[k], origins[k]) = (z, origin);
        (c0, c1, c2) = (x, y, z);
    }
    let foot = origin + c0 * legs.foot_offset.chunk(s);
    let mut foot_velocity = Vec3s::<C>::default();
    for k in 0..3 {
        foot_velocity += axes[k].cross(&(foot - origins[k])) * rate[k];
    }
    out.foot.set_chunk(s, &foot);
    out.foot_velocity.set_chunk(s, &foot_velocity);
    out.leg_moment.set_chunk(s, &leg_moment);
    out.leg_points.set_chunk(s, &leg_points);
    out.leg_inertia.set_chunk(s, &(leg_points + leg_spin));
}

impl LegsKinematics {
    /// Newton–Euler with the joint rates and accelerations `qd`, `qdd`, the body's motion
    /// `body` (body frame, proper acceleration of its origin) and the ground's force on each
    /// foot `foot_force` (body frame).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn dynamics(
        &self,
        chunks: Chunks,
        legs: &Legs,
        qd: &[Lanes; 3],
        qdd: &[Lanes; 3],
        body: &FrameMotion,
        foot_force: &Vec3s,
        out: &mut LegsWrench,
    ) {
        chunked!(
            chunks,
            dynamics_chunk,
            self,
            legs,
            qd,
            qdd,
            body,
            foot_force,
            out
        );
    }

    /// The links of all legs as one rigid body about the body origin; and the part of its
    /// rotational inertia that is the links' as mass points, `Σ m (cᵀc 1 − c cᵀ)`, by which the
    /// links' `Σ m c × a` changes with the body's angular acceleration (`Σ m c × (ω̇ × c)`).
    #[inline(always)]
    pub fn inertia(&self, legs: &Legs) -> (SpatialInertia, Matrix3<f64>) {
        // Each leg's sums over its links are the kinematics'; here the sums over the legs.
        let whole = SpatialInertia {
            mass: legs.leg_mass.sum(),
            moment: self.leg_moment.sum(),
            inertia: self.leg_inertia.sum(),
        };
        (whole, self.leg_points.sum())
    }
}

/// [`LegsKinematics::dynamics`] of legs `s .. s + C`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn dynamics_chunk<const C: usize>(
    s: usize,
    kin: &LegsKinematics,
    legs: &Legs,
    qd: &[Lanes; 3],
    qdd: &[Lanes; 3],
    body: &FrameMotion,
    foot_force: &Vec3s,
    out: &mut LegsWrench,
) {
    // Outward: angular velocity and acceleration of each link, acceleration of its origin
    // (fixed in the parent link) and of its centre of mass; the inertial force and moment.
    let mut omega = Vec3s::<C>::splat(&body.omega);
    let mut omega_dot = Vec3s::<C>::splat(&body.omega_dot);
    let mut accel = Vec3s::<C>::splat(&body.accel);
    let mut prev_origin = Vec3s::<C>::default();
    let mut force = [Vec3s::<C>::default(); 3];
    let mut moment = [Vec3s::<C>::default(); 3];
    for k in 0..3 {
        let rate = qd[k].chunk::<C>(s);
        let rate_dot = qdd[k].chunk::<C>(s);
        let origin = kin.origin[k].chunk::<C>(s);
        let axis = kin.axis[k].chunk::<C>(s);
        let p = origin - prev_origin;
        accel += omega_dot.cross(&p) + omega.cross(&omega.cross(&p));
        let spin = axis * rate;
        omega_dot += axis * rate_dot + omega.cross(&spin);
        omega += spin;
        let r = kin.com[k].chunk::<C>(s) - origin;
        let ac = accel + omega_dot.cross(&r) + omega.cross(&omega.cross(&r));
        force[k] = ac * legs.links[k].mass.chunk(s);
        let inertia = kin.inertia[k].chunk::<C>(s);
        moment[k] = inertia.mul_vec(&omega_dot) + omega.cross(&inertia.mul_vec(&omega));
        prev_origin = origin;
    }
    out.spin.set_chunk(s, &(moment[0] + moment[1] + moment[2]));
    // Inward: the force and moment (about the link origin) each link receives from its
    // parent; at the tip the foot pushes on the ground with −foot_force.
    let mut f_next = -foot_force.chunk::<C>(s);
    let mut n_next = Vec3s::<C>::default();
    let mut next_origin = kin.foot.chunk::<C>(s);
    for k in (0..3).rev() {
        let origin = kin.origin[k].chunk::<C>(s);
        let f = force[k] + f_next;
        let n = moment[k]
            + n_next
            + (kin.com[k].chunk::<C>(s) - origin).cross(&force[k])
            + (next_origin - origin).cross(&f_next);
        out.torques[k].set_chunk(s, &n.dot(&kin.axis[k].chunk::<C>(s)));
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
            let lanes = |a: &[[f64; 3]; 6]| crate::lanes::by_joint(|i, j| a[i][j]);
            let (qd_l, qdd_l) = (lanes(&qd), lanes(&qdd));
            let pass = |chunks| {
                let mut kin = LegsKinematics::default();
                legs.kinematics(chunks, &lanes(&q), &qd_l, &mut kin);
                let mut w = LegsWrench::default();
                kin.dynamics(chunks, &legs, &qd_l, &qdd_l, &body, &foot_force, &mut w);
                let inertia = kin.inertia(&legs);
                (kin, w, inertia)
            };
            let (kin, w, (whole, points)) = pass(Chunks::Twos);
            // Four and two legs at a time: the same operations, the same bits.
            let (kin4, w4, (whole4, points4)) = pass(Chunks::FourTwo);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            for k in 0..3 {
                assert_eq!(bits(&w.torques[k].0), bits(&w4.torques[k].0));
                assert_eq!(kin.com[k], kin4.com[k]);
                assert_eq!(kin.inertia[k], kin4.inertia[k]);
            }
            for (a, b) in [
                (w.force, w4.force),
                (w.torque, w4.torque),
                (w.spin, w4.spin),
            ] {
                assert_eq!(a, b);
                assert_eq!(bits(&a.x.0), bits(&b.x.0));
            }
            assert_eq!(
                (kin.foot, kin.foot_velocity),
                (kin4.foot, kin4.foot_velocity)
            );
            assert_eq!(
                bits(whole.inertia.as_slice()),
                bits(whole4.inertia.as_slice())
            );
            assert_eq!(bits(points.as_slice()), bits(points4.as_slice()));
            assert_eq!(whole.moment, whole4.moment);

            // A change of the body's angular acceleration moves the links' Σ m c × a by
            // the links' mass-point inertia times δ: the reference's accelerations at ω̇ and at ω̇ + δ.
            let delta = Vector3::new(3.0, -1.0 + t.cos(), 2.0);
            let turned = FrameMotion {
                omega_dot: body.omega_dot + delta,
                ..body
            };
            let mut moment_change = Vector3::zeros();
            for (n, leg) in robot.legs().iter().enumerate() {
                let motion = LegMotion {
                    q: q[n],
                    qd: qd[n],
                    qdd: qdd[n],
                };
                let f = foot_force.get(n);
                let (a, b) = (
                    robot.leg_dynamics(leg.id, &motion, &body, &f),
                    robot.leg_dynamics(leg.id, &motion, &turned, &f),
                );
                for j in 0..3 {
                    let da = b.link_com_accel[j] - a.link_com_accel[j];
                    moment_change += kin.com[j].get(n).cross(&da) * leg.links[j].mass.mass;
                }
            }
            let pm = points * delta;
            assert!(
                (pm - moment_change).norm() < 1e-12,
                "{pm} vs {moment_change}"
            );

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
                // The links as mass points: Σ m a and Σ m c × a from the reference's link
                // accelerations, against what the leg's wrench and spin give (Newton's and
                // Euler's laws for the whole leg).
                let (mut mass_accel, mut moment) = (Vector3::zeros(), Vector3::zeros());
                for j in 0..3 {
                    let (a, b) = (w.torques[j].0[n], reference.torques[j]);
                    assert!((a - b).abs() < 1e-12 * (1.0 + b.abs()), "{j}: {a} vs {b}");
                    let ma = reference.link_com_accel[j] * leg.links[j].mass.mass;
                    mass_accel += ma;
                    moment += kin.com[j].get(n).cross(&ma);
                }
                let m = leg.mount.translation.vector;
                assert!(close(&w.force.get(n), &reference.force_on_base, 1e-12));
                let torque = reference.torque_on_base + m.cross(&reference.force_on_base);
                assert!(close(&w.torque.get(n), &torque, 1e-12));
                let f = foot_force.get(n);
                assert!(close(&(f - w.force.get(n)), &mass_accel, 1e-12));
                let spun = kin.foot.get(n).cross(&f) - w.torque.get(n) - w.spin.get(n);
                assert!((spun - moment).norm() < 1e-12, "{spun} vs {moment}");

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
