//! The seed's dynamic model (ch. 7–8): 18 servos, Newton–Euler legs, spring–damper feet and a
//! free rigid body — made stable and fast.
//!
//! # Coupling of legs and body
//! The six legs (1.77 kg) outweigh the body (0.84 kg). Feeding the body the legs' mount forces
//! computed from the previous step's body acceleration (explicit coupling) is unstable: the
//! legs' inertial reaction to the body's own acceleration is then applied one step late, with a
//! gain above one. Here that reaction is folded into the body's equation instead. A leg's
//! Newton–Euler mount wrench is exactly affine in the body's proper acceleration
//! `x = [a − g; ω̇]` (body frame): `W(x) = W(x₀) − M_leg (x − x₀)`, where `M_leg` is the
//! spatial inertia of its three links about the body origin (the joint motion is prescribed by
//! the servo model). One Newton–Euler pass per leg at the previous acceleration `x₀` gives
//! `W(x₀)` and the joint torques; the body then solves the 6×6 system
//! `(M_body + Σ M_leg) x = Σ W(x₀) + Σ M_leg x₀ − bias` — the whole robot's inertia — so the
//! coupling is implicit and exact. (Joint torques, used for the servo speed limit and
//! reported, are those of `x₀`, one step old.)
//!
//! # Integrator
//! Linearly implicit Euler for the body: the contact forces' derivatives with respect to the
//! body twist (damping D) and position (stiffness K) enter the solve as
//! `(M + T D + T² K) ẍ = f − T K ν`, one Newton step of backward Euler, which keeps the stiff
//! foot springs (23 900 N/m) and the viscous friction (459 N·s/m: a time constant of 0.3 ms in
//! yaw) stable at the seed's T = 0.5 ms and well beyond. Then semi-implicit (symplectic)
//! updates: velocity first, position and orientation (unit quaternion, exponential map) from
//! the new velocity. The servos follow their own discrete model (eqs. 7.1–7.9, with θ updated from the new ω)
//! as the seed defines it.

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use hexapod_kinematics::{
    BodyPose, FrameMotion, IkError, JointAngles, LegId, LegMotion, MassPoint, Robot,
    SupportPolygon, zmp,
};

use crate::contact::{ContactParams, ContactPhase, FootContact};
use crate::servo::{ServoParams, ServoState};

/// Simulation parameters: step, gravity, servo and contact models.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimParams {
    /// Fixed step, s (the seed's 0.5 ms).
    pub dt_s: f64,
    pub gravity_m_s2: f64,
    /// Height of the flat floor, m.
    pub floor_z_m: f64,
    pub servo: ServoParams,
    pub contact: ContactParams,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt_s: 0.0005,
            gravity_m_s2: hexapod_kinematics::GRAVITY,
            floor_z_m: 0.0,
            servo: ServoParams::default(),
            contact: ContactParams::default(),
        }
    }
}

/// Why a simulation cannot start or cannot go on.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("simulation parameter `{key}`: expected {expected}, found {found}")]
    InvalidParameter {
        key: &'static str,
        expected: String,
        found: String,
    },
    #[error("the model is unstable at a step of {dt_s} s: {reason}")]
    Unstable { dt_s: f64, reason: String },
    #[error("joint target for leg {leg} is not a finite angle")]
    InvalidTarget { leg: LegId },
    #[error("simulation diverged at step {step} (t = {time_s:.4} s): {body}: {what}")]
    Diverged {
        step: u64,
        time_s: f64,
        body: String,
        what: String,
    },
    #[error("initial pose: {0}")]
    Initial(#[from] IkError),
}

impl SimParams {
    /// Check the parameters against the robot: positive values, a stable servo model and a
    /// step that resolves the foot contact's natural period.
    pub fn validate(&self, robot: &Robot) -> Result<(), SimError> {
        let positive = |key: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SimError::InvalidParameter {
                    key,
                    expected: "a positive number".into(),
                    found: v.to_string(),
                })
            }
        };
        positive("dt_s", self.dt_s)?;
        positive("servo.b", self.servo.b)?;
        positive("servo.c", self.servo.c)?;
        positive("servo.speed_limit_rad_s", self.servo.speed_limit_rad_s)?;
        positive("contact.stiffness_n_m", self.contact.stiffness_n_m)?;
        positive("contact.damping_n_s_m", self.contact.damping_n_s_m)?;
        positive(
            "contact.viscous_friction_n_s_m",
            self.contact.viscous_friction_n_s_m,
        )?;
        positive(
            "contact.friction_coefficient",
            self.contact.friction_coefficient,
        )?;
        positive(
            "contact.stick_stiffness_n_m",
            self.contact.stick_stiffness_n_m,
        )?;
        if !(self.gravity_m_s2.is_finite() && self.gravity_m_s2 >= 0.0) {
            return Err(SimError::InvalidParameter {
                key: "gravity_m_s2",
                expected: "a non-negative number".into(),
                found: self.gravity_m_s2.to_string(),
            });
        }
        let rho = self.servo.spectral_radius(self.dt_s);
        if rho >= 1.0 {
            return Err(SimError::Unstable {
                dt_s: self.dt_s,
                reason: format!(
                    "the servo model (b = {}, c = {}) has spectral radius {rho:.3} ≥ 1",
                    self.servo.b, self.servo.c
                ),
            });
        }
        // The foot springs carry the robot: with a sixth of its mass on each, the contact's
        // natural frequency must be resolved (ω T < 1) for the implicit step to be accurate.
        let omega = (self.contact.stiffness_n_m / (robot.total_mass() / 6.0)).sqrt();
        if omega * self.dt_s >= 1.0 {
            return Err(SimError::Unstable {
                dt_s: self.dt_s,
                reason: format!(
                    "the foot contact's natural period {:.2} ms (k = {} N/m, {:.3} kg per foot) is not resolved; use a step below {:.2} ms",
                    2.0 * std::f64::consts::PI / omega * 1e3,
                    self.contact.stiffness_n_m,
                    robot.total_mass() / 6.0,
                    1e3 / omega
                ),
            });
        }
        Ok(())
    }
}

/// Everything the simulator reports after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimState {
    pub step: u64,
    pub time_s: f64,
    /// Body pose (position of the body origin, yaw–pitch–roll).
    pub pose: BodyPose,
    pub orientation: UnitQuaternion<f64>,
    /// Velocity of the body origin, world frame, m/s.
    pub velocity: Vector3<f64>,
    /// Angular velocity, body frame, rad/s.
    pub angular_velocity: Vector3<f64>,
    pub joint_angles: JointAngles,
    pub joint_velocities: JointAngles,
    /// Joint load torques from Newton–Euler, N·m.
    pub joint_torques: JointAngles,
    /// Foot positions (world) at the start of the step and the contact forces acting there.
    pub foot_positions: [Vector3<f64>; 6],
    pub foot_forces: [Vector3<f64>; 6],
    pub in_contact: [bool; 6],
    /// ZMP on the floor (None in free fall) and its signed stability margin (None without
    /// contact).
    pub zmp: Option<Vector2<f64>>,
    pub stability_margin: Option<f64>,
}

impl SimState {
    /// At rest at `pose` with the given joint angles, at t = 0, before any contact.
    pub fn at_rest(pose: BodyPose, joints: JointAngles) -> Self {
        SimState {
            step: 0,
            time_s: 0.0,
            pose,
            orientation: UnitQuaternion::from_rotation_matrix(&pose.rotation()),
            velocity: Vector3::zeros(),
            angular_velocity: Vector3::zeros(),
            joint_angles: joints,
            joint_velocities: [[0.0; 3]; 6],
            joint_torques: [[0.0; 3]; 6],
            foot_positions: [Vector3::zeros(); 6],
            foot_forces: [Vector3::zeros(); 6],
            in_contact: [false; 6],
            zmp: None,
            stability_margin: None,
        }
    }
}

/// The seed's model of the whole robot.
#[derive(Debug, Clone)]
pub struct ThesisModel {
    robot: Robot,
    params: SimParams,
    position: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    velocity: Vector3<f64>,
    omega: Vector3<f64>,
    servos: [[ServoState; 3]; 6],
    feet: [FootContact; 6],
    torques: JointAngles,
    /// Proper acceleration `[a − g; ω̇]` of the body origin, body frame, of the last step.
    accel: Vector6<f64>,
    state: SimState,
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Spatial inertia of a set of rigid bodies about the frame origin, accumulated as total mass,
/// first moment `Σ m c` and rotational inertia about the origin `Σ (I_c + m (cᵀc 1 − c cᵀ))`.
#[derive(Debug, Clone, Copy)]
struct SpatialInertia {
    mass: f64,
    moment: Vector3<f64>,
    inertia: Matrix3<f64>,
}

impl SpatialInertia {
    fn zero() -> Self {
        Self {
            mass: 0.0,
            moment: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        }
    }

    /// Add a body of mass `m`, centre of mass `c` and inertia `ic` about it (frame axes).
    fn add(&mut self, m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) {
        self.mass += m;
        self.moment += c * m;
        let c2 = c.norm_squared();
        self.inertia += ic + (Matrix3::from_diagonal_element(c2) - c * c.transpose()) * m;
    }

    /// The 6×6 matrix mapping `[a; ω̇]` to `[F; τ]` (no velocity terms).
    fn matrix(&self) -> Matrix6<f64> {
        let hx = skew(&self.moment);
        let mut s = Matrix6::zeros();
        s.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&Matrix3::from_diagonal_element(self.mass));
        s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hx));
        s.fixed_view_mut::<3, 3>(3, 0).copy_from(&hx);
        s.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.inertia);
        s
    }
}

/// Adds `Jᵀ diag(d)_b J` for a point at `r` (body frame), where `diag(d)` is diagonal in world
/// axes and `rot` is world ← body: J maps the body twist to the point's velocity.
fn add_point_jacobian(
    acc: &mut Matrix6<f64>,
    r: &Vector3<f64>,
    d: &Vector3<f64>,
    rot: &Matrix3<f64>,
) {
    if d == &Vector3::zeros() {
        return;
    }
    let cb = rot.transpose() * Matrix3::from_diagonal(d) * rot;
    let rx = skew(r);
    // J = [I, −[r]×];  Jᵀ C J = [[C, −C[r]×], [[r]× C, −[r]× C [r]×]]
    let c_rx = cb * rx;
    acc.fixed_view_mut::<3, 3>(0, 0).add_assign(&cb);
    acc.fixed_view_mut::<3, 3>(0, 3).add_assign(&(-c_rx));
    acc.fixed_view_mut::<3, 3>(3, 0).add_assign(&(rx * cb));
    acc.fixed_view_mut::<3, 3>(3, 3).add_assign(&(-(rx * c_rx)));
}

use std::ops::AddAssign;

impl ThesisModel {
    /// A robot at `pose` with the given joint angles, at rest.
    pub fn new(
        robot: Robot,
        params: SimParams,
        pose: BodyPose,
        joints: JointAngles,
    ) -> Result<Self, SimError> {
        params.validate(&robot)?;
        for l in LegId::ALL {
            if joints[l.index()].iter().any(|a| !a.is_finite()) {
                return Err(SimError::InvalidTarget { leg: l });
            }
        }
        let servos = joints.map(|leg| leg.map(ServoState::at));
        let orientation = UnitQuaternion::from_rotation_matrix(&pose.rotation());
        let g = Vector3::new(0.0, 0.0, params.gravity_m_s2);
        let mut accel = Vector6::zeros();
        accel
            .fixed_rows_mut::<3>(0)
            .copy_from(&(orientation.inverse() * g));
        let mut m = Self {
            robot,
            params,
            position: pose.position,
            orientation,
            velocity: Vector3::zeros(),
            omega: Vector3::zeros(),
            servos,
            feet: [FootContact::default(); 6],
            torques: [[0.0; 3]; 6],
            accel,
            state: SimState::at_rest(pose, joints),
        };
        m.state.foot_positions = m.robot.feet_in_world(&pose, &joints);
        Ok(m)
    }

    /// The robot standing level on its normal foot positions, feet touching the floor.
    pub fn standing(robot: Robot, params: SimParams) -> Result<Self, SimError> {
        let q = robot.standing_angles()?;
        let pose = BodyPose::level_at(0.0, 0.0, params.floor_z_m + robot.standing_height);
        Self::new(robot, params, pose, q)
    }

    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    pub fn params(&self) -> &SimParams {
        &self.params
    }

    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// Set the body's velocity (world frame) and angular velocity (body frame).
    pub fn set_velocity(&mut self, velocity: Vector3<f64>, angular_velocity: Vector3<f64>) {
        self.velocity = velocity;
        self.omega = angular_velocity;
        self.state.velocity = velocity;
        self.state.angular_velocity = angular_velocity;
    }

    /// Advance one step of `dt_s` with the given joint targets (rad).
    pub fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        for l in LegId::ALL {
            if targets[l.index()].iter().any(|a| !a.is_finite()) {
                return Err(SimError::InvalidTarget { leg: l });
            }
        }
        let dt = self.params.dt_s;
        let g = self.params.gravity_m_s2;
        let rot = *self.orientation.to_rotation_matrix().matrix();
        let rot_t = rot.transpose();
        let omega = self.omega;
        let base = FrameMotion {
            omega,
            omega_dot: self.accel.fixed_rows::<3>(3).into_owned(),
            accel: self.accel.fixed_rows::<3>(0).into_owned(),
        };

        let mut legs_inertia = SpatialInertia::zero();
        let mut damping = Matrix6::zeros();
        let mut stiffness = Matrix6::zeros();
        let mut wrench = Vector6::zeros();
        let mut link_com = [Vector3::zeros(); 18];
        let mut link_acc = [Vector3::zeros(); 18];
        let mut link_mass = [0.0; 18];
        let mut foot_positions = [Vector3::zeros(); 6];
        let mut foot_forces = [Vector3::zeros(); 6];
        let mut in_contact = [false; 6];

        for (i, leg) in self.robot.legs().iter().enumerate() {
            let q: [f64; 3] = std::array::from_fn(|j| self.servos[i][j].angle);
            let qd: [f64; 3] = std::array::from_fn(|j| self.servos[i][j].velocity);
            // Servo step k → k+1; the realised acceleration drives this step's dynamics.
            let mut qdd = [0.0; 3];
            for j in 0..3 {
                qdd[j] = self.servos[i][j].step(
                    &self.params.servo,
                    targets[i][j],
                    leg.links[j].limits,
                    self.torques[i][j],
                    dt,
                );
            }
            let transforms = leg.link_transforms(&q);
            let frames = leg.frames_from(&transforms);
            let mount_rot = leg.mount.rotation.matrix();
            let mount_pos = leg.mount.translation.vector;
            let foot_b = mount_pos + mount_rot * frames.foot;
            let foot_rel_v = mount_rot * leg.foot_velocity_from(&frames, &qd);
            let foot_w = self.position + rot * foot_b;
            let foot_v = self.velocity + rot * (omega.cross(&foot_b) + foot_rel_v);
            let cf = self.feet[i].update(
                &self.params.contact,
                &foot_w,
                &foot_v,
                self.params.floor_z_m,
            );
            foot_positions[i] = foot_w;
            foot_forces[i] = cf.force;
            in_contact[i] = self.feet[i].phase == ContactPhase::Contact;

            let d = self.robot.leg_dynamics_with(
                leg.id,
                &transforms,
                &LegMotion { q, qd, qdd },
                &base,
                &(rot_t * cf.force),
            );
            self.torques[i] = d.torques;
            let f = d.force_on_base;
            let tau = d.torque_on_base + mount_pos.cross(&f);
            wrench.fixed_rows_mut::<3>(0).add_assign(&f);
            wrench.fixed_rows_mut::<3>(3).add_assign(&tau);

            for k in 0..3 {
                let mp = &leg.links[k].mass;
                let r_bk = mount_rot * frames.links[k].rotation.matrix();
                let c_b = mount_pos
                    + mount_rot * (frames.links[k] * nalgebra::Point3::from(mp.com)).coords;
                legs_inertia.add(mp.mass, &c_b, &(r_bk * mp.inertia * r_bk.transpose()));
                link_com[3 * i + k] = c_b;
                link_acc[3 * i + k] = d.link_com_accel[k];
                link_mass[3 * i + k] = mp.mass;
            }
            add_point_jacobian(&mut damping, &foot_b, &cf.damping, &rot);
            add_point_jacobian(&mut stiffness, &foot_b, &cf.stiffness, &rot);
        }

        // The legs' inertia enters with their reaction at the old acceleration.
        let legs_reaction = legs_inertia.matrix() * self.accel;
        let body = &self.robot.body;
        let mut whole = legs_inertia;
        whole.add(body.mass, &body.com, &body.inertia);
        let mass = whole.matrix();
        let c = body.com;
        let i_o = body.inertia - skew(&c) * skew(&c) * body.mass;
        let mut bias = Vector6::zeros();
        bias.fixed_rows_mut::<3>(0)
            .copy_from(&(omega.cross(&omega.cross(&c)) * body.mass));
        bias.fixed_rows_mut::<3>(3)
            .copy_from(&omega.cross(&(i_o * omega)));
        let mut gravity = Vector6::zeros();
        gravity
            .fixed_rows_mut::<3>(0)
            .copy_from(&(rot_t * Vector3::new(0.0, 0.0, -g)));
        let mut twist = Vector6::zeros();
        twist
            .fixed_rows_mut::<3>(0)
            .copy_from(&(rot_t * self.velocity));
        twist.fixed_rows_mut::<3>(3).copy_from(&omega);

        // True acceleration x (body axes): (M + T D + T² K) x = f_p + M G − T K ν.
        let rhs = wrench + legs_reaction - bias + mass * gravity - stiffness * twist * dt;
        let lhs = mass + damping * dt + stiffness * (dt * dt);
        let x = lhs.cholesky().map(|ch| ch.solve(&rhs)).ok_or_else(|| {
            self.diverged_at(
                self.state.step + 1,
                "body",
                "the mass matrix is not positive definite",
            )
        })?;
        let new_accel = x - gravity;
        let delta = new_accel - self.accel;
        self.accel = new_accel;

        // Integrate the body: velocity first, then pose from the new velocity.
        let lin = x.fixed_rows::<3>(0).into_owned();
        let ang = x.fixed_rows::<3>(3).into_owned();
        self.velocity += rot * lin * dt;
        self.omega += ang * dt;
        self.position += self.velocity * dt;
        self.orientation *= UnitQuaternion::from_scaled_axis(self.omega * dt);
        self.orientation.renormalize();

        // Report.
        let step = self.state.step + 1;
        let time_s = step as f64 * dt;
        let (roll, pitch, yaw) = self.orientation.euler_angles();
        let grav_w = Vector3::new(0.0, 0.0, -g);
        let d_lin = delta.fixed_rows::<3>(0).into_owned();
        let d_ang = delta.fixed_rows::<3>(3).into_owned();
        let mut bodies = [MassPoint {
            mass: 0.0,
            position: Vector3::zeros(),
            accel: Vector3::zeros(),
        }; 19];
        let a_p = new_accel.fixed_rows::<3>(0).into_owned();
        let w_dot = new_accel.fixed_rows::<3>(3).into_owned();
        bodies[0] = MassPoint {
            mass: body.mass,
            position: self.state.pose.position + self.state.orientation * c,
            accel: rot * (a_p + w_dot.cross(&c) + omega.cross(&omega.cross(&c))) + grav_w,
        };
        for k in 0..18 {
            let acc_b = link_acc[k] + d_lin + d_ang.cross(&link_com[k]);
            bodies[k + 1] = MassPoint {
                mass: link_mass[k],
                position: self.state.pose.position + self.state.orientation * link_com[k],
                accel: rot * acc_b + grav_w,
            };
        }
        let zmp_point = zmp(&bodies, g, self.params.floor_z_m);
        let mut contacts = [Vector2::zeros(); 6];
        let mut n = 0;
        for i in 0..6 {
            if in_contact[i] && foot_forces[i].z > 0.0 {
                contacts[n] = foot_positions[i].xy();
                n += 1;
            }
        }
        let support = SupportPolygon::from_points(&contacts[..n]);
        let margin = zmp_point.and_then(|z| support.stability_margin(&z));

        self.state = SimState {
            step,
            time_s,
            pose: BodyPose::new(self.position, yaw, pitch, roll),
            orientation: self.orientation,
            velocity: self.velocity,
            angular_velocity: self.omega,
            joint_angles: self.servos.map(|l| l.map(|s| s.angle)),
            joint_velocities: self.servos.map(|l| l.map(|s| s.velocity)),
            joint_torques: self.torques,
            foot_positions,
            foot_forces,
            in_contact,
            zmp: zmp_point,
            stability_margin: margin,
        };
        self.check_divergence()?;
        Ok(&self.state)
    }

    /// Run with constant targets for `duration_s`.
    pub fn run(&mut self, targets: &JointAngles, duration_s: f64) -> Result<&SimState, SimError> {
        let n = (duration_s / self.params.dt_s).round() as u64;
        for _ in 0..n {
            self.step(targets)?;
        }
        Ok(&self.state)
    }

    /// A divergence at step `step`.
    fn diverged_at(&self, step: u64, body: &str, what: &str) -> SimError {
        SimError::Diverged {
            step,
            time_s: step as f64 * self.params.dt_s,
            body: body.to_owned(),
            what: what.to_owned(),
        }
    }

    fn check_divergence(&self) -> Result<(), SimError> {
        let s = &self.state;
        let diverged = |body: &str, what: &str| self.diverged_at(s.step, body, what);
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !finite3(&s.pose.position) || !finite3(&s.velocity) || !finite3(&s.angular_velocity) {
            return Err(diverged("body", "position or velocity is not finite"));
        }
        let body = &self.robot.body;
        let energy = 0.5 * self.robot.total_mass() * s.velocity.norm_squared()
            + 0.5 * s.angular_velocity.dot(&(body.inertia * s.angular_velocity));
        // A 2.6 kg robot has no business with more than ~100 J of kinetic energy (≈ 9 m/s).
        let limit = 40.0 * self.robot.total_mass();
        if energy > limit {
            return Err(diverged(
                "body",
                &format!("kinetic energy {energy:.1} J exceeds {limit:.0} J (energy blow-up)"),
            ));
        }
        for l in LegId::ALL {
            let f = &s.foot_forces[l.index()];
            if !finite3(f) || f.norm() > 1e4 {
                return Err(diverged(
                    &format!("foot {l}"),
                    &format!("contact force {f:?} N"),
                ));
            }
            if s.joint_torques[l.index()].iter().any(|t| !t.is_finite()) {
                return Err(diverged(&format!("leg {l}"), "joint torque is not finite"));
            }
        }
        Ok(())
    }
}
