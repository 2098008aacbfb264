//! Recursive Newton–Euler dynamics of one leg on a moving body (seed §7.2, eqs. 7.15–7.23;
//! Craig ch. 6.5).
//!
//! The leg is a three-link serial chain whose base, the mount frame {0}, moves with the body.
//! Gravity enters, as usual, as an upward acceleration of the base: the base acceleration
//! given here is the body's proper acceleration `a − g` expressed in {0}.

use nalgebra::{Matrix3, Vector3};

use crate::leg::{LegAngles, LegId};
use crate::model::{LegModel, Robot, Transform};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// Motion of a frame: angular velocity, angular acceleration and proper linear acceleration
/// (`a − g`) of its origin, all expressed in that frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameMotion {
    pub omega: Vector3<f64>,
    pub omega_dot: Vector3<f64>,
    pub accel: Vector3<f64>,
}

impl FrameMotion {
    /// A frame at rest in a gravity field `g` (world z up), whose orientation is `r_world`
    /// (world ← frame): proper acceleration `−Rᵀ g`.
    pub fn at_rest(r_world: &Matrix3<f64>, gravity: f64) -> Self {
        Self {
            omega: Vector3::zeros(),
            omega_dot: Vector3::zeros(),
            accel: r_world.transpose() * Vector3::new(0.0, 0.0, gravity),
        }
    }

    /// At rest, upright, standard gravity.
    pub fn upright_at_rest() -> Self {
        Self::at_rest(&Matrix3::identity(), GRAVITY)
    }

    /// The motion of a frame rigidly attached to this one at `transform` (this ← other).
    pub fn carried_to(&self, rotation: &Matrix3<f64>, offset: &Vector3<f64>) -> Self {
        let rt = rotation.transpose();
        let a =
            self.accel + self.omega_dot.cross(offset) + self.omega.cross(&self.omega.cross(offset));
        Self {
            omega: rt * self.omega,
            omega_dot: rt * self.omega_dot,
            accel: rt * a,
        }
    }
}

/// Joint positions, velocities and accelerations of one leg.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LegMotion {
    pub q: LegAngles,
    pub qd: [f64; 3],
    pub qdd: [f64; 3],
}

/// The result of one Newton–Euler pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegDynamics {
    /// Joint torques the servos must produce, N·m (coxa, femur, tibia).
    pub torques: [f64; 3],
    /// Force the leg exerts on the body at the mount, in the frame the base motion was given in.
    pub force_on_base: Vector3<f64>,
    /// Torque the leg exerts on the body about the mount origin, same frame.
    pub torque_on_base: Vector3<f64>,
    /// Proper acceleration (`a − g`) of each link's centre of mass, in the base frame.
    pub link_com_accel: [Vector3<f64>; 3],
}

impl LegModel {
    /// Newton–Euler inverse dynamics with the base motion and the external foot force (the
    /// ground's force on the foot) both in the mount frame {0}.
    pub fn newton_euler(
        &self,
        m: &LegMotion,
        base: &FrameMotion,
        foot_force: &Vector3<f64>,
    ) -> LegDynamics {
        self.newton_euler_with(&self.link_transforms(&m.q), m, base, foot_force)
    }

    /// [`LegModel::newton_euler`] with the link transforms of `m.q` precomputed.
    pub fn newton_euler_with(
        &self,
        t: &[Transform; 3],
        m: &LegMotion,
        base: &FrameMotion,
        foot_force: &Vector3<f64>,
    ) -> LegDynamics {
        let z = Vector3::z();
        // Outward recursion (eqs. 7.15–7.20): each quantity in its own link frame.
        let mut omega = base.omega;
        let mut omega_dot = base.omega_dot;
        let mut accel = base.accel;
        let mut force = [Vector3::zeros(); 3];
        let mut moment = [Vector3::zeros(); 3];
        let mut rot_to_base = Matrix3::identity(); // {0} ← {i}
        let mut com_accel = [Vector3::zeros(); 3];
        for i in 0..3 {
            let r = t[i].rotation.matrix(); // {i-1} ← {i}
            let p = t[i].translation.vector; // origin of {i} in {i-1}
            let rt = r.transpose();
            let a_i = rt * (omega_dot.cross(&p) + omega.cross(&omega.cross(&p)) + accel);
            let w_prev = rt * omega;
            let w_i = w_prev + z * m.qd[i];
            let wd_i = rt * omega_dot + w_prev.cross(&(z * m.qd[i])) + z * m.qdd[i];
            let mp = &self.links[i].mass;
            let ac = wd_i.cross(&mp.com) + w_i.cross(&w_i.cross(&mp.com)) + a_i;
            force[i] = ac * mp.mass;
            moment[i] = mp.inertia * wd_i + w_i.cross(&(mp.inertia * w_i));
            rot_to_base *= r;
            com_accel[i] = rot_to_base * ac;
            omega = w_i;
            omega_dot = wd_i;
            accel = a_i;
        }
        // Inward recursion (eqs. 7.21–7.23). f_{i+1}: force link i exerts on link i+1; at the
        // tip, the foot pushes on the ground with −foot_force.
        // The tip frame is the foot point with the tibia frame's axes; a point contact
        // carries no moment.
        let mut f_next = -(rot_to_base.transpose() * foot_force);
        let mut n_next = Vector3::zeros();
        let mut r_next = Matrix3::identity(); // {i} ← {i+1}
        let mut p_next = self.foot_in_tibia(); // origin of {i+1} in {i}
        let mut torques = [0.0; 3];
        for i in (0..3).rev() {
            let f_i = r_next * f_next + force[i];
            let n_i = moment[i]
                + r_next * n_next
                + self.links[i].mass.com.cross(&force[i])
                + p_next.cross(&(r_next * f_next));
            torques[i] = n_i.dot(&z);
            f_next = f_i;
            n_next = n_i;
            r_next = *t[i].rotation.matrix();
            p_next = t[i].translation.vector;
        }
        // f_1, n_1 act on the coxa from the body; express in {0}, move to the mount origin,
        // and negate for the leg's action on the body.
        let f0 = r_next * f_next;
        let n0 = r_next * n_next + p_next.cross(&f0);
        LegDynamics {
            torques,
            force_on_base: -f0,
            torque_on_base: -n0,
            link_com_accel: com_accel,
        }
    }
}

/// Motion of the body frame, expressed in the body frame: angular velocity, angular
/// acceleration and proper acceleration `a − g` of the body origin.
pub type BodyMotion = FrameMotion;

impl Robot {
    /// Newton–Euler for one leg on the moving body. `body` and `foot_force` are in the body
    /// frame; the returned force on the body is in the body frame, and the torque is about the
    /// leg's mount point.
    pub fn leg_dynamics(
        &self,
        leg: LegId,
        motion: &LegMotion,
        body: &BodyMotion,
        foot_force_body: &Vector3<f64>,
    ) -> LegDynamics {
        let t = self.leg(leg).link_transforms(&motion.q);
        self.leg_dynamics_with(leg, &t, motion, body, foot_force_body)
    }

    /// [`Robot::leg_dynamics`] with the leg's link transforms of `motion.q` precomputed.
    pub fn leg_dynamics_with(
        &self,
        leg: LegId,
        t: &[Transform; 3],
        motion: &LegMotion,
        body: &BodyMotion,
        foot_force_body: &Vector3<f64>,
    ) -> LegDynamics {
        let l = self.leg(leg);
        let r = l.mount.rotation.matrix();
        let base = body.carried_to(r, &l.mount.translation.vector);
        let mut d = l.newton_euler_with(t, motion, &base, &(r.transpose() * foot_force_body));
        d.force_on_base = r * d.force_on_base;
        d.torque_on_base = r * d.torque_on_base;
        for a in &mut d.link_com_accel {
            *a = r * *a;
        }
        d
    }
}
