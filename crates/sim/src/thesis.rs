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
//! # Speed
//! The legs' pass (module `legs`) is Newton–Euler in body coordinates fused with the forward
//! kinematics, run for the legs side by side in SIMD lanes, two at a time, or four and then two
//! in the step's AVX2 build (module `lanes`); the
//! contacts' stiffness and damping enter the solve as one lane-wise sum; the 6×6 system is
//! solved by block elimination on its 3×3 blocks (two cofactor inverses) rather than a
//! Cholesky factorization's six dependent square roots. No step allocates.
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

use nalgebra::{Matrix3, Matrix6, Quaternion, UnitQuaternion, Vector2, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use hexapod_kinematics::{
    BodyPose, FrameMotion, IkError, JointAngles, LegId, MassPoint, Robot, SupportPolygon, ZmpSums,
};

use crate::contact::{ContactParams, FeetContact};
use crate::lanes::{Lanes, Vec3s, by_joint};
use crate::legs::{Chunks, Legs, LegsKinematics, LegsWrench};
use crate::servo::{ServoParams, ServoStep};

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
    /// Position of the body origin, world frame, m.
    pub position: Vector3<f64>,
    /// World ← body rotation ([`SimState::pose`] gives it as yaw–pitch–roll).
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
    /// ZMP on the floor (None in free fall).
    pub zmp: Option<Vector2<f64>>,
}

impl SimState {
    /// At rest at `pose` with the given joint angles, at t = 0, before any contact.
    pub fn at_rest(pose: BodyPose, joints: JointAngles) -> Self {
        SimState {
            step: 0,
            time_s: 0.0,
            position: pose.position,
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
        }
    }

    /// The body's pose: position and yaw–pitch–roll, worked out from the orientation when read
    /// (most steps are never asked).
    pub fn pose(&self) -> BodyPose {
        let (roll, pitch, yaw) = self.orientation.euler_angles();
        BodyPose::new(self.position, yaw, pitch, roll)
    }

    /// The support polygon: the convex hull of the feet that touch the floor and push on it.
    pub fn support(&self) -> SupportPolygon {
        let mut contacts = [Vector2::zeros(); 6];
        let mut n = 0;
        for i in 0..6 {
            if self.in_contact[i] && self.foot_forces[i].z > 0.0 {
                contacts[n] = self.foot_positions[i].xy();
                n += 1;
            }
        }
        SupportPolygon::from_points(&contacts[..n])
    }

    /// The ZMP's signed stability margin in the support polygon (positive inside; None in free
    /// fall or without contact). Worked out when asked: a controller reads it once per control
    /// period, the simulator steps many times in one.
    pub fn stability_margin(&self) -> Option<f64> {
        self.zmp.and_then(|z| self.support().stability_margin(&z))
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
    /// The servos by joint (coxa, femur, tibia), the six legs side by side: angles, velocities
    /// and filtered loads.
    angle: [Lanes; 3],
    rate: [Lanes; 3],
    load: [Lanes; 3],
    /// The servos' parameters at the step.
    servo: ServoStep,
    /// The legs' kinematic and inertial constants and joint limits, as the step uses them.
    legs: Legs,
    /// Scratch of the legs' pass.
    kinematics: LegsKinematics,
    wrench: LegsWrench,
    limits: [(Lanes, Lanes); 3],
    total_mass: f64,
    /// The body's inertia about its origin (body axes).
    body_inertia_origin: Matrix3<f64>,
    /// The body's spatial inertia about the body origin ([`SpatialInertia::add`]'s terms for
    /// it, worked out once).
    body_spatial: SpatialInertia,
    feet: FeetContact,
    /// Proper acceleration `[a − g; ω̇]` of the body origin, body frame, of the last step.
    accel: Vector6<f64>,
    state: SimState,
}

/// The linear and angular halves of a spatial vector, and the vector from its halves (written
/// out: nalgebra's views copy element by element through an iterator that is not inlined).
#[inline(always)]
fn halves(v: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    )
}

#[inline(always)]
fn join(a: &Vector3<f64>, b: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Spatial inertia of a set of rigid bodies about the frame origin, accumulated as total mass,
/// first moment `Σ m c` and rotational inertia about the origin `Σ (I_c + m (cᵀc 1 − c cᵀ))`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SpatialInertia {
    pub mass: f64,
    pub moment: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

impl SpatialInertia {
    /// A body of mass `m`, centre of mass `c` and inertia `ic` about it (frame axes).
    fn of(m: f64, c: &Vector3<f64>, ic: &Matrix3<f64>) -> Self {
        let c2 = c.norm_squared();
        SpatialInertia {
            mass: m,
            moment: c * m,
            inertia: ic + (Matrix3::from_diagonal_element(c2) - c * c.transpose()) * m,
        }
    }

    /// Add the body `o` (about the same origin, in the same axes).
    #[inline(always)]
    fn add(&mut self, o: &SpatialInertia) {
        self.mass += o.mass;
        self.moment += o.moment;
        self.inertia += o.inertia;
    }

    /// `[F; τ]` for `x = [a; ω̇]`: `[m a − h × ω̇; h × a + I ω̇]`, the product with
    /// [`SpatialInertia::matrix`].
    #[inline(always)]
    fn apply(&self, x: &Vector6<f64>) -> Vector6<f64> {
        let (a, w) = halves(x);
        let f = a * self.mass - self.moment.cross(&w);
        let t = self.moment.cross(&a) + mul3v(&self.inertia, &w);
        join(&f, &t)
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

/// `UnitQuaternion::from_scaled_axis(v)` written out so that it inlines (nalgebra's is the
/// exponential of the pure quaternion v/2, whose scalar part's `exp(0) = 1` multiplies
/// through): the same operations, the same bits (tested).
#[inline(always)]
fn turn_by(v: &Vector3<f64>) -> UnitQuaternion<f64> {
    let h = v / 2.0;
    let nn = h.norm_squared();
    if nn <= f64::EPSILON * f64::EPSILON {
        return UnitQuaternion::identity();
    }
    let n = nn.sqrt();
    let (sin, cos) = n.sin_cos();
    UnitQuaternion::new_unchecked(Quaternion::from_parts(cos, h * (sin / n)))
}

/// `Σ Jᵀ C J` over the feet, body axes, where each foot's `C` is diagonal in world axes with
/// diagonal `d`, the feet are at `rho` from the body origin (world axes) and `rot` is
/// world ← body. In world axes J maps the body twist to the foot point's velocity,
/// `J = [I, −[ρ]×]`, so the sum is `[[Σ D, −T], [−Tᵀ, B]]` with `D = diag(d)`,
/// `T = Σ D [ρ]×` and `B = −Σ [ρ]× D [ρ]×`: fifteen sums over the feet (the rotation is the
/// same for all of them), each block then turned to body axes, `Rᵀ (·) R`.
#[inline(always)]
fn contact_jacobian(rho: &Vec3s, d: &Vec3s, rot: &Matrix3<f64>) -> Matrix6<f64> {
    let (x, y, z) = (rho.x, rho.y, rho.z);
    let dd = d.sum();
    // T: zero diagonal, [ρ]× = [[0, −z, y], [z, 0, −x], [−y, x, 0]] with row a scaled by d_a.
    let t = Matrix3::new(
        0.0,
        -(d.x * z).sum(),
        (d.x * y).sum(),
        (d.y * z).sum(),
        0.0,
        -(d.y * x).sum(),
        -(d.z * y).sum(),
        (d.z * x).sum(),
        0.0,
    );
    let (xx, yy, zz) = (x * x, y * y, z * z);
    let b01 = -(d.z * x * y).sum();
    let b02 = -(d.y * x * z).sum();
    let b12 = -(d.x * y * z).sum();
    let b = Matrix3::new(
        (d.y * zz + d.z * yy).sum(),
        b01,
        b02,
        b01,
        (d.x * zz + d.z * xx).sum(),
        b12,
        b02,
        b12,
        (d.x * yy + d.y * xx).sum(),
    );
    let rt = rot.transpose();
    // Rᵀ D R = Σₖ Dₖ uₖ uₖᵀ, uₖ the body-frame direction of world axis k (row k of R).
    let a11 = Matrix3::from_fn(|i, j| {
        dd.x * (rot[(0, i)] * rot[(0, j)])
            + dd.y * (rot[(1, i)] * rot[(1, j)])
            + dd.z * (rot[(2, i)] * rot[(2, j)])
    });
    let a12 = -mul3(&rt, &mul3(&t, rot));
    let a22 = mul3(&rt, &mul3(&b, rot));
    let mut out = Matrix6::zeros();
    for j in 0..3 {
        for i in 0..3 {
            out[(i, j)] = a11[(i, j)];
            out[(i, j + 3)] = a12[(i, j)];
            out[(j + 3, i)] = a12[(i, j)];
            out[(i + 3, j + 3)] = a22[(i, j)];
        }
    }
    out
}

/// Inverse of a symmetric 3×3 matrix if it is positive definite (Sylvester's criterion on
/// its leading minors), by cofactors.
#[inline(always)]
fn inverse_spd3(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let minor2 = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(0, 1)];
    let cof = Matrix3::new(
        m[(1, 1)] * m[(2, 2)] - m[(1, 2)] * m[(1, 2)],
        m[(0, 2)] * m[(1, 2)] - m[(0, 1)] * m[(2, 2)],
        m[(0, 1)] * m[(1, 2)] - m[(0, 2)] * m[(1, 1)],
        0.0,
        m[(0, 0)] * m[(2, 2)] - m[(0, 2)] * m[(0, 2)],
        m[(0, 1)] * m[(0, 2)] - m[(0, 0)] * m[(1, 2)],
        0.0,
        0.0,
        minor2,
    );
    let det = m[(0, 0)] * cof[(0, 0)] + m[(0, 1)] * cof[(0, 1)] + m[(0, 2)] * cof[(0, 2)];
    if !(m[(0, 0)] > 0.0 && minor2 > 0.0 && det > 0.0) {
        return None;
    }
    let inv = cof / det;
    Some(Matrix3::new(
        inv[(0, 0)],
        inv[(0, 1)],
        inv[(0, 2)],
        inv[(0, 1)],
        inv[(1, 1)],
        inv[(1, 2)],
        inv[(0, 2)],
        inv[(1, 2)],
        inv[(2, 2)],
    ))
}

/// `A B`, written out (nalgebra's product of 3×3 matrices is not inlined here).
#[inline(always)]
fn mul3(a: &Matrix3<f64>, b: &Matrix3<f64>) -> Matrix3<f64> {
    let mut m = Matrix3::zeros();
    for j in 0..3 {
        for i in 0..3 {
            m[(i, j)] = a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)];
        }
    }
    m
}

/// `A v`, written out.
#[inline(always)]
fn mul3v(a: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        a[(0, 0)] * v.x + a[(0, 1)] * v.y + a[(0, 2)] * v.z,
        a[(1, 0)] * v.x + a[(1, 1)] * v.y + a[(1, 2)] * v.z,
        a[(2, 0)] * v.x + a[(2, 1)] * v.y + a[(2, 2)] * v.z,
    )
}

/// Solve `A x = b` for a symmetric positive-definite 6×6 `A` (lower triangle read) by block
/// elimination on its 3×3 blocks: `A₁₁` and the Schur complement `S = A₂₂ − A₂₁ A₁₁⁻¹ A₁₂`,
/// both inverted by cofactors. `A` is positive definite exactly when both are (Sylvester's
/// criterion), so `None` when it is not. Two divisions and short dependency chains, where a
/// Cholesky factorization needs six dependent square roots and divisions.
#[inline(always)]
fn solve_spd6(a: &Matrix6<f64>, b: &Vector6<f64>) -> Option<Vector6<f64>> {
    let block = |r: usize, c: usize| Matrix3::from_fn(|i, j| a[(r + i, c + j)]);
    let (a11, a21, a22) = (block(0, 0), block(3, 0), block(3, 3));
    let i11 = inverse_spd3(&a11)?;
    let k = mul3(&a21, &i11);
    let s = a22 - mul3(&k, &a21.transpose());
    let is = inverse_spd3(&s)?;
    let (b1, b2) = halves(b);
    let x2 = is * (b2 - k * b1);
    let x1 = i11 * (b1 - a21.transpose() * x2);
    Some(Vector6::new(x1.x, x1.y, x1.z, x2.x, x2.y, x2.z))
}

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
        let angle = by_joint(|i, j| joints[i][j]);
        let orientation = UnitQuaternion::from_rotation_matrix(&pose.rotation());
        let g = Vector3::new(0.0, 0.0, params.gravity_m_s2);
        let mut accel = Vector6::zeros();
        accel
            .fixed_rows_mut::<3>(0)
            .copy_from(&(orientation.inverse() * g));
        let legs = Legs::new(robot.legs());
        let links = |i: usize, j: usize| robot.legs()[i].links[j].limits;
        let (lo, hi) = (
            by_joint(|i, j| links(i, j).0),
            by_joint(|i, j| links(i, j).1),
        );
        let limits = [0, 1, 2].map(|j| (lo[j], hi[j]));
        let total_mass = robot.total_mass();
        let b = &robot.body;
        let body_inertia_origin = b.inertia - skew(&b.com) * skew(&b.com) * b.mass;
        let body_spatial = SpatialInertia::of(b.mass, &b.com, &b.inertia);
        let mut m = Self {
            robot,
            params,
            position: pose.position,
            orientation,
            velocity: Vector3::zeros(),
            omega: Vector3::zeros(),
            angle,
            rate: [Lanes::default(); 3],
            load: [Lanes::default(); 3],
            servo: params.servo.at_step(params.dt_s),
            legs,
            kinematics: LegsKinematics::default(),
            wrench: LegsWrench::default(),
            limits,
            total_mass,
            body_inertia_origin,
            body_spatial,
            feet: FeetContact::default(),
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
    ///
    /// On a CPU with AVX2 the step runs a build of itself for 256-bit vectors (the legs four
    /// and two at a time instead of two, two and two); the arithmetic is the same, so are the
    /// bits (tested): on a machine, either build replays a log exactly.
    pub fn step(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.step_avx2(targets) };
        }
        self.step_with(Chunks::Twos, targets)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2(&mut self, targets: &JointAngles) -> Result<&SimState, SimError> {
        self.step_with(Chunks::FourTwo, targets)
    }

    #[inline(always)]
    fn step_with(&mut self, chunks: Chunks, targets: &JointAngles) -> Result<&SimState, SimError> {
        for l in LegId::ALL {
            if targets[l.index()].iter().any(|a| !a.is_finite()) {
                return Err(SimError::InvalidTarget { leg: l });
            }
        }
        let dt = self.params.dt_s;
        let g = self.params.gravity_m_s2;
        let rot = *self.orientation.to_rotation_matrix().matrix();
        let rot_t = rot.transpose();
        let position0 = self.position;
        let omega = self.omega;
        let base = FrameMotion {
            omega,
            omega_dot: halves(&self.accel).1,
            accel: halves(&self.accel).0,
        };

        let body_v = rot_t * self.velocity;

        // The kinematics of the angles and rates at k; then the servo step k → k+1, whose
        // realised acceleration drives this step's dynamics.
        let kin = &mut self.kinematics;
        self.legs.kinematics(chunks, &self.angle, &self.rate, kin);
        let qd = self.rate;
        let mut qdd = [Lanes::default(); 3];
        for (j, qdd) in qdd.iter_mut().enumerate() {
            let mut reference = Lanes::default();
            for (r, t) in reference.0.iter_mut().zip(targets) {
                *r = t[j];
            }
            let (lo, hi) = &self.limits[j];
            *qdd = self.servo.step_lanes(
                &mut self.angle[j],
                &mut self.rate[j],
                &mut self.load[j],
                &reference,
                (lo, hi),
                &self.wrench.torques[j],
            );
        }

        // The feet: world position and velocity (the body's motion carries the foot point,
        // the joints move it), contact forces, and the contacts' derivatives for the solve.
        let foot_b = kin.foot;
        let carried = Vec3s::splat(&body_v) + Vec3s::splat(&omega).cross(&foot_b);
        let rho = foot_b.rotated(&rot);
        let foot_w = Vec3s::splat(&self.position) + rho;
        let foot_v = (carried + kin.foot_velocity).rotated(&rot);
        let floor = self.params.floor_z_m;
        let contact = self
            .feet
            .update(&self.params.contact, &foot_w, &foot_v, floor);
        let foot_forces_b = contact.force.rotated(&rot_t);
        let implicit_diag =
            contact.damping * Lanes::splat(dt) + contact.stiffness * Lanes::splat(dt * dt);
        let stiffness_diag = contact.stiffness * Lanes::splat(dt);
        // (T D + T² K) and T K J ν in body axes: the springs' force for the body-carried foot
        // velocity.
        let implicit = contact_jacobian(&rho, &implicit_diag, &rot);
        let spring = carried
            .rotated(&rot)
            .component_mul(&stiffness_diag)
            .rotated(&rot_t);
        let stiffness_twist = join(&spring.sum(), &foot_b.cross(&spring).sum());

        let d = &mut self.wrench;
        kin.dynamics(chunks, &self.legs, &qd, &qdd, &base, &foot_forces_b, d);
        let (legs_inertia, legs_points) = kin.inertia(&self.legs);
        let wrench = join(&d.force.sum(), &d.torque.sum());

        // The legs' inertia enters with their reaction at the old acceleration.
        let legs_reaction = legs_inertia.apply(&self.accel);
        let body = &self.robot.body;
        let mut whole = legs_inertia;
        whole.add(&self.body_spatial);
        let c = body.com;
        let i_o = &self.body_inertia_origin;
        let bias = join(
            &(omega.cross(&omega.cross(&c)) * body.mass),
            &omega.cross(&mul3v(i_o, &omega)),
        );
        let gravity = join(
            &mul3v(&rot_t, &Vector3::new(0.0, 0.0, -g)),
            &Vector3::zeros(),
        );

        // True acceleration x (body axes): (M + T D + T² K) x = f_p + M G − T K ν.
        let rhs = wrench + legs_reaction - bias + whole.apply(&gravity) - stiffness_twist;
        let lhs = whole.matrix() + implicit;
        let x = solve_spd6(&lhs, &rhs).ok_or_else(|| {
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
        let (lin, ang) = halves(&x);
        self.velocity += rot * lin * dt;
        self.omega += ang * dt;
        self.position += self.velocity * dt;
        self.orientation *= turn_by(&(self.omega * dt));
        self.orientation.renormalize();

        // Report.
        let step = self.state.step + 1;
        let time_s = step as f64 * dt;
        let grav_w = Vector3::new(0.0, 0.0, -g);
        let (d_lin, d_ang) = halves(&delta);
        // The ZMP of the body and the 18 links: the body as a mass point at its world position
        // with its world acceleration, the links through their sums below.
        let (a_p, w_dot) = halves(&new_accel);
        let floor = self.params.floor_z_m;
        let mut sums = ZmpSums::default();
        sums.add(
            &MassPoint {
                mass: body.mass,
                position: position0 + rot * c,
                accel: rot * (a_p + w_dot.cross(&c) + omega.cross(&omega.cross(&c))) + grav_w,
            },
            g,
            floor,
        );
        // The links as mass points (SPEC §9's form): with p = P + R c and the proper acceleration
        // R a′, Σ m x (z̈ + g) − Σ m (z − floor) ẍ = Pₓ (R A)_z − h (R A)ₓ − (R L)_y for A = Σ m a′ and
        // L = Σ m c × a′, and likewise for y. Each leg's Newton and Euler laws give them from its
        // wrench: Σ m a = F_foot − F_leg→body, Σ m c × a = r_foot × F_foot − τ_leg→body − Σ (I ω̇ +
        // ω × I ω). Those accelerations were found at the old body acceleration; the change
        // adds δa + δω̇ × c to each, hence the terms in the links' mass, first moment and inertia
        // as mass points.
        let w = &self.wrench;
        let moment = legs_inertia.moment;
        let a_sum =
            (foot_forces_b - w.force).sum() + d_lin * legs_inertia.mass + d_ang.cross(&moment);
        let l_sum = (foot_b.cross(&foot_forces_b) - w.torque - w.spin).sum()
            + moment.cross(&d_lin)
            + legs_points * d_ang;
        let (a_w, l_w) = (rot * a_sum, rot * l_sum);
        let h = position0.z - floor;
        sums.moment_x += position0.x * a_w.z - h * a_w.x - l_w.y;
        sums.moment_y += position0.y * a_w.z - h * a_w.y + l_w.x;
        sums.load += a_w.z;
        sums.mass += legs_inertia.mass;
        let zmp_point = sums.point(g);

        // The state in place (it is large for a copy per step).
        let st = &mut self.state;
        st.step = step;
        st.time_s = time_s;
        st.position = self.position;
        st.orientation = self.orientation;
        st.velocity = self.velocity;
        st.angular_velocity = self.omega;
        for i in 0..6 {
            for j in 0..3 {
                st.joint_angles[i][j] = self.angle[j].0[i];
                st.joint_velocities[i][j] = self.rate[j].0[i];
                st.joint_torques[i][j] = self.wrench.torques[j].0[i];
            }
        }
        for i in 0..6 {
            st.foot_positions[i] = foot_w.get(i);
            st.foot_forces[i] = contact.force.get(i);
        }
        st.in_contact = self.feet.in_contact();
        st.zmp = zmp_point;
        if !self.plainly_sound() {
            self.check_divergence()?;
        }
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

    /// The body's kinetic energy as the divergence check bounds it, and the bound: a 2.6 kg
    /// robot has no business with more than ~100 J (≈ 9 m/s).
    #[inline(always)]
    fn energy_and_limit(&self) -> (f64, f64) {
        let s = &self.state;
        let w = &s.angular_velocity;
        let energy = 0.5 * self.total_mass * s.velocity.norm_squared()
            + 0.5 * w.dot(&mul3v(&self.robot.body.inertia, w));
        (energy, 40.0 * self.total_mass)
    }

    /// Whether the step is plainly sound, which is what [`Self::check_divergence`] finds
    /// nothing wrong with (not conversely, at the bounds' last bit): every value finite (by its
    /// exponent bits, a reduction without branches), the energy and every foot's force within
    /// bounds.
    #[inline(always)]
    fn plainly_sound(&self) -> bool {
        const EXPONENT: u64 = 0x7FF0_0000_0000_0000;
        let s = &self.state;
        let mut worst = 0u64;
        let mut scan = |v: &[f64]| {
            for x in v {
                worst = worst.max(x.to_bits() & EXPONENT);
            }
        };
        scan(s.position.as_slice());
        scan(s.velocity.as_slice());
        scan(s.angular_velocity.as_slice());
        for t in &self.wrench.torques {
            scan(&t.0);
        }
        let mut force2 = 0.0f64;
        for f in &s.foot_forces {
            scan(f.as_slice());
            force2 = force2.max(f.norm_squared());
        }
        let (energy, limit) = self.energy_and_limit();
        // |f| ≤ 10⁴ N exactly when |f|² ≤ 10⁸ (a square root is monotone, 10⁴ exact).
        worst != EXPONENT && force2 <= 1e8 && energy <= limit
    }

    fn check_divergence(&self) -> Result<(), SimError> {
        let s = &self.state;
        let diverged = |body: &str, what: &str| self.diverged_at(s.step, body, what);
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !finite3(&s.position) || !finite3(&s.velocity) || !finite3(&s.angular_velocity) {
            return Err(diverged("body", "position or velocity is not finite"));
        }
        let (energy, limit) = self.energy_and_limit();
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

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_kinematics::LegMotion;
    use nalgebra::Point3;
    use proptest::prelude::*;

    proptest! {
        /// The written-out turn is nalgebra's `from_scaled_axis`, to the bit: body rates
        /// times a step, down to nothing (the identity below ε).
        #[test]
        fn the_turn_is_nalgebras_scaled_axis(
            v in prop::array::uniform3(-1.0f64..1.0),
            scale in prop::sample::select(vec![1.0, 1e-3, 1e-8, 1e-16, 1e-17, 0.0]),
        ) {
            let v = Vector3::from(v) * scale;
            let ours = turn_by(&v);
            let theirs = UnitQuaternion::from_scaled_axis(v);
            prop_assert_eq!(
                ours.coords.map(f64::to_bits),
                theirs.coords.map(f64::to_bits)
            );
        }
    }

    /// At the identity's threshold (|v/2|² = ε² exactly, and the next number up) and at
    /// non-finite rates, the written-out turn is nalgebra's too.
    #[test]
    fn the_turn_is_nalgebras_at_the_threshold() {
        let e = 2.0 * f64::EPSILON;
        for v in [
            Vector3::new(e, 0.0, 0.0),
            Vector3::new(f64::from_bits(e.to_bits() + 1), 0.0, 0.0),
            Vector3::new(f64::from_bits(e.to_bits() - 1), 0.0, 0.0),
            Vector3::new(f64::NAN, 0.0, 0.0),
            Vector3::new(0.0, f64::INFINITY, 0.0),
        ] {
            let ours = turn_by(&v).coords.map(f64::to_bits);
            let theirs = UnitQuaternion::from_scaled_axis(v).coords.map(f64::to_bits);
            assert_eq!(ours, theirs, "{v:?}");
        }
    }

    /// The AVX2 build of the step (legs four and two at a time) and the baseline build (two at
    /// a time) give the same bits over a walk with both friction models.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn both_builds_of_the_step_give_the_same_bits() {
        use crate::contact::FrictionModel;
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("this CPU has no AVX2: only the baseline build of the step runs here");
            return;
        }
        let robot = Robot::seed();
        let script = crate::scenarios::TripodScript::default();
        for friction in [FrictionModel::Viscous, FrictionModel::StickSlip] {
            let mut params = SimParams::default();
            params.contact.friction = friction;
            let pose = BodyPose::new(
                Vector3::new(0.0, 0.0, robot.standing_height + 0.01),
                0.5,
                0.04,
                -0.03,
            );
            let q0 = robot.standing_angles().unwrap();
            let mut a = ThesisModel::new(robot.clone(), params, pose, q0).unwrap();
            let mut b = a.clone();
            let bits = |s: &SimState| {
                let mut v = vec![s.position, s.velocity, s.angular_velocity];
                v.extend(s.foot_forces);
                v.extend(s.foot_positions);
                let mut out: Vec<u64> = v
                    .iter()
                    .flat_map(|x| x.iter().map(|c| c.to_bits()))
                    .collect();
                out.extend(s.orientation.coords.iter().map(|c| c.to_bits()));
                for l in 0..6 {
                    for j in 0..3 {
                        out.push(s.joint_angles[l][j].to_bits());
                        out.push(s.joint_velocities[l][j].to_bits());
                        out.push(s.joint_torques[l][j].to_bits());
                    }
                }
                let zmp = s.zmp.unwrap_or_default();
                out.extend([zmp.x.to_bits(), zmp.y.to_bits()]);
                out
            };
            for k in 0..3000 {
                let targets = script.joints(&robot, k as f64 * a.params.dt_s).unwrap();
                let sa = bits(a.step_with(Chunks::Twos, &targets).unwrap());
                // SAFETY: the CPU has AVX2, checked above.
                let sb = bits(unsafe { b.step_avx2(&targets) }.unwrap());
                assert_eq!(sa, sb, "step {k}, {friction:?}");
            }
            assert!(a.state.position.x > 0.02, "it walked: {}", a.state.position);
        }
    }

    /// The step's ZMP against SPEC §9's sum over the 19 bodies as mass points, each link's
    /// acceleration from the seed's own Newton–Euler pass at the step's final body acceleration
    /// (so the correction for the solve's change of acceleration is checked too), over a yawed,
    /// tilted tripod walk.
    #[test]
    fn the_zmp_is_the_nineteen_mass_points_zmp() {
        let robot = Robot::seed();
        let script = crate::scenarios::TripodScript::default();
        let params = SimParams::default();
        let (dt, g) = (params.dt_s, params.gravity_m_s2);
        let q0 = robot.standing_angles().unwrap();
        let pose = BodyPose::new(
            Vector3::new(0.0, 0.0, robot.standing_height),
            2.0,
            0.03,
            -0.02,
        );
        let mut sim = ThesisModel::new(robot.clone(), params, pose, q0).unwrap();
        let mut checked = 0;
        for k in 0..3000 {
            let targets = script.joints(&robot, k as f64 * dt).unwrap();
            let (q, qd) = (sim.angle, sim.rate);
            let (p0, rot, omega) = (
                sim.position,
                *sim.orientation.to_rotation_matrix().matrix(),
                sim.omega,
            );
            let s = *sim.step(&targets).unwrap();
            // (Past the first landing, when the feet carry the robot.)
            if k < 400 || k % 37 != 0 {
                continue;
            }
            let a_p = sim.accel.fixed_rows::<3>(0).into_owned();
            let w_dot = sim.accel.fixed_rows::<3>(3).into_owned();
            let grav = Vector3::new(0.0, 0.0, -g);
            let mut sums = ZmpSums::default();
            let b = &robot.body;
            sums.add(
                &MassPoint {
                    mass: b.mass,
                    position: p0 + rot * b.com,
                    accel: rot * (a_p + w_dot.cross(&b.com) + omega.cross(&omega.cross(&b.com)))
                        + grav,
                },
                g,
                0.0,
            );
            let body = FrameMotion {
                omega,
                omega_dot: w_dot,
                accel: a_p,
            };
            for (n, leg) in robot.legs().iter().enumerate() {
                let motion = LegMotion {
                    q: [q[0].0[n], q[1].0[n], q[2].0[n]],
                    qd: [qd[0].0[n], qd[1].0[n], qd[2].0[n]],
                    qdd: std::array::from_fn(|j| (sim.rate[j].0[n] - qd[j].0[n]) / dt),
                };
                let d = robot.leg_dynamics(leg.id, &motion, &body, &Vector3::zeros());
                let frames = leg.frames(&motion.q);
                for j in 0..3 {
                    let m = &leg.links[j].mass;
                    let c = (leg.mount * (frames.links[j] * Point3::from(m.com))).coords;
                    sums.add(
                        &MassPoint {
                            mass: m.mass,
                            position: p0 + rot * c,
                            accel: rot * d.link_com_accel[j] + grav,
                        },
                        g,
                        0.0,
                    );
                }
            }
            let (want, got) = (sums.point(g).unwrap(), s.zmp.unwrap());
            assert!((want - got).norm() < 1e-10, "step {k}: {got} vs {want}");
            checked += 1;
        }
        assert!(checked > 60);
    }

    /// `Σ Jᵀ C J` against the product of explicit matrices, foot by foot in body axes.
    #[test]
    fn the_contact_jacobian_is_the_sum_of_the_feet_products() {
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for _ in 0..200 {
            let rot = *UnitQuaternion::from_scaled_axis(Vector3::new(next(), next(), next()) * 2.0)
                .to_rotation_matrix()
                .matrix();
            let (mut r, mut d) = (Vec3s::default(), Vec3s::default());
            for i in 0..6 {
                r.set(i, &(Vector3::new(next(), next(), next()) * 0.2));
                // Feet in the air have no stiffness; some touch with a sticking foot's values.
                let dz = if next() > -0.3 { 12.0 + next() } else { 0.0 };
                d.set(i, &Vector3::new(0.23 * (next() + 1.0), 0.23, dz));
            }
            let mut want = Matrix6::zeros();
            for i in 0..6 {
                let mut j = nalgebra::Matrix3x6::zeros();
                j.fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&Matrix3::identity());
                j.fixed_view_mut::<3, 3>(0, 3).copy_from(&-skew(&r.get(i)));
                let c = rot.transpose() * Matrix3::from_diagonal(&d.get(i)) * rot;
                want += j.transpose() * c * j;
            }
            let rho = r.rotated(&rot);
            let got = contact_jacobian(&rho, &d, &rot);
            let err = (got - want).norm();
            assert!(err < 1e-13 * want.norm(), "{err}: {got} vs {want}");
        }
    }

    proptest! {
        /// The block solve against nalgebra's Cholesky on random SPD matrices scaled like the
        /// body's (kg against kg·m²), and rejection of indefinite ones.
        #[test]
        fn block_solve_matches_cholesky(
            entries in prop::collection::vec(-1.0f64..1.0, 36),
            rhs in prop::collection::vec(-10.0f64..10.0, 6),
            shift in -0.5f64..2.0,
        ) {
            let g = Matrix6::from_iterator(entries);
            let scale = Matrix6::from_diagonal(&Vector6::new(1.6, 1.6, 1.6, 0.06, 0.06, 0.06));
            let a = scale * (g * g.transpose() + Matrix6::identity() * shift) * scale;
            let b = Vector6::from_iterator(rhs);
            match (a.cholesky(), solve_spd6(&a, &b)) {
                (Some(ch), Some(x)) => {
                    let reference = ch.solve(&b);
                    let cond = a.norm() * a.try_inverse().unwrap().norm();
                    let err = (x - reference).norm() / reference.norm().max(1e-300);
                    prop_assert!(err < 1e-13 * cond.max(1.0), "{err} (cond {cond})");
                }
                (None, None) => {}
                (ch, x) => prop_assert!(
                    false,
                    "Cholesky {} but the block solve {}",
                    if ch.is_some() { "succeeds" } else { "fails" },
                    if x.is_some() { "succeeds" } else { "fails" }
                ),
            }
        }
    }
}
