//! The robot model: frames, forward and inverse kinematics (seed ch. 5–6).
//!
//! Frame chain (§5.1): world `G` ← body `P` ([`BodyPose`]) ← leg mount `{0}` (Table 5.1) ←
//! coxa `{1}` ← femur `{2}` ← tibia `{3}` (Craig's modified DH, Tables 5.2–5.3) ← foot (a point
//! on the tibia frame's x axis).

use std::f64::consts::PI;

use nalgebra::{IsometryMatrix3, Matrix3, Point3, Rotation3, Translation3, Vector3};

use crate::config::{ConfigError, RobotConfig, Validator, build_leg};
use crate::leg::{Joint, JointAngles, LegAngles, LegId};
use crate::six::SixLegs;

/// A rigid transform whose rotation is stored as a matrix (cheap to compose and to read).
pub type Transform = IsometryMatrix3<f64>;

/// Tolerance, in radians, by which an IK solution may exceed a joint limit through rounding
/// before it counts as out of range; within it the angle is clamped to the limit.
pub const LIMIT_TOLERANCE_RAD: f64 = 1e-9;

/// Mass, centre of mass and inertia about the centre of mass of one rigid part, in the part's
/// own frame (App. B).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    pub mass: f64,
    pub com: Vector3<f64>,
    pub inertia: Matrix3<f64>,
}

/// One link of a leg: its Craig modified-DH row, joint limits and mass properties.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// `α_{i-1}`, rad.
    pub alpha: f64,
    /// `a_{i-1}`, m.
    pub a: f64,
    /// `d_i`, m.
    pub d: f64,
    /// Added to the joint angle to give the DH `θ_i` (the tibia's +90°).
    pub theta_offset: f64,
    /// `(min, max)` of the joint angle, rad.
    pub limits: (f64, f64),
    pub mass: MassProperties,
}

/// Craig's modified Denavit–Hartenberg transform `{i-1} ← {i}`:
/// `RotX(α_{i-1}) · TransX(a_{i-1}) · RotZ(θ_i) · TransZ(d_i)`.
///
/// Erratum (eqs. 5.12–5.15): the seed prints rows 2–3 with `cos α` and `sin α` swapped and
/// repeated, which is not a rotation for most α; this is the textbook form (Craig, eq. 3.6).
pub fn dh_transform(alpha: f64, a: f64, d: f64, theta: f64) -> Transform {
    let (sa, ca) = alpha.sin_cos();
    dh_transform_sc(sa, ca, a, d, theta)
}

/// [`dh_transform`] with `sin α`, `cos α` given (they are constants of a link).
fn dh_transform_sc(sa: f64, ca: f64, a: f64, d: f64, theta: f64) -> Transform {
    let (st, ct) = theta.sin_cos();
    #[rustfmt::skip]
    let r = Matrix3::new(
        ct,      -st,      0.0,
        st * ca,  ct * ca, -sa,
        st * sa,  ct * sa,  ca,
    );
    Transform::from_parts(
        Translation3::new(a, -sa * d, ca * d),
        Rotation3::from_matrix_unchecked(r),
    )
}

/// Position and orientation of the body frame in the world.
///
/// Orientation is yaw–pitch–roll (Z-Y-X, intrinsic): `R = Rz(yaw) · Ry(pitch) · Rx(roll)`, so
/// yaw turns about the world's vertical axis. (Erratum: the seed's eqs. 5.7–5.10 call a rotation
/// about x "yaw"; this is the standard aerospace convention instead.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyPose {
    pub position: Vector3<f64>,
    pub yaw: f64,
    pub pitch: f64,
    pub roll: f64,
}

impl BodyPose {
    pub fn new(position: Vector3<f64>, yaw: f64, pitch: f64, roll: f64) -> Self {
        Self {
            position,
            yaw,
            pitch,
            roll,
        }
    }

    /// Level, at the given height above the world origin.
    pub fn level_at(x: f64, y: f64, z: f64) -> Self {
        Self::new(Vector3::new(x, y, z), 0.0, 0.0, 0.0)
    }

    /// Roll, pitch and yaw, rad (the order of a log's `rpy`).
    pub fn rpy(&self) -> [f64; 3] {
        [self.roll, self.pitch, self.yaw]
    }

    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(self.roll, self.pitch, self.yaw)
    }

    /// World ← body.
    pub fn transform(&self) -> Transform {
        Transform::from_parts(Translation3::from(self.position), self.rotation())
    }
}

/// Every frame of one leg for one set of joint angles, expressed in the leg's mount frame {0}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegFrames {
    /// `{0} ← {1}`, `{0} ← {2}`, `{0} ← {3}`.
    pub links: [Transform; 3],
    /// Foot position in {0}.
    pub foot: Vector3<f64>,
}

/// Why a foot target has no joint solution.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IkError {
    #[error("leg {leg}: foot target is not a finite point")]
    NonFinite { leg: LegId },
    #[error(
        "leg {leg}: foot target is {radius_m:.4} m from the coxa axis, closer than the leg's {min_m:.4} m side offset allows"
    )]
    TooClose {
        leg: LegId,
        radius_m: f64,
        min_m: f64,
    },
    #[error(
        "leg {leg}: foot target is {distance_m:.4} m from the femur joint, outside the reachable {min_m:.4}–{max_m:.4} m"
    )]
    OutOfReach {
        leg: LegId,
        distance_m: f64,
        min_m: f64,
        max_m: f64,
    },
    #[error(
        "leg {leg}: {joint} angle {angle_rad:.4} rad is outside its limits [{min_rad:.4}, {max_rad:.4}] rad"
    )]
    JointLimit {
        leg: LegId,
        joint: Joint,
        angle_rad: f64,
        min_rad: f64,
        max_rad: f64,
    },
}

/// Wrap an angle to (−π, π].
#[inline]
fn wrap(a: f64) -> f64 {
    if a > -PI && a <= PI { a } else { wrap_turns(a) }
}

/// [`wrap`] for an angle outside (−π, π], out of line: inlined, the compiler evaluates the
/// remainder (a software `fmod`) before it tests the range.
#[cold]
#[inline(never)]
fn wrap_turns(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// The kinematic and inertial model of one leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegModel {
    pub id: LegId,
    /// Body ← {0}: the mount position and its yaw about the body z axis (Table 5.1).
    pub mount: Transform,
    /// Coxa, femur, tibia.
    pub links: [Link; 3],
    /// Foot position on the tibia frame's x axis, m.
    pub foot_offset: f64,
    /// `(sin α, cos α)` of each link, cached by [`LegModel::new`].
    alpha_sin_cos: [(f64, f64); 3],
}

impl LegModel {
    pub fn new(
        id: LegId,
        mount_position: Vector3<f64>,
        mount_yaw: f64,
        links: [Link; 3],
        foot_offset: f64,
    ) -> Self {
        Self {
            id,
            mount: Transform::from_parts(
                Translation3::from(mount_position),
                Rotation3::from_axis_angle(&Vector3::z_axis(), mount_yaw),
            ),
            links,
            foot_offset,
            alpha_sin_cos: links.map(|l| l.alpha.sin_cos()),
        }
    }

    /// The foot position in the tibia frame {3}.
    pub fn foot_in_tibia(&self) -> Vector3<f64> {
        Vector3::new(self.foot_offset, 0.0, 0.0)
    }

    /// The three DH transforms `{i-1} ← {i}` for the given joint angles.
    pub fn link_transforms(&self, q: &LegAngles) -> [Transform; 3] {
        std::array::from_fn(|i| {
            let l = &self.links[i];
            let (sa, ca) = self.alpha_sin_cos[i];
            dh_transform_sc(sa, ca, l.a, l.d, q[i] + l.theta_offset)
        })
    }

    /// Forward kinematics of every frame, in {0}.
    pub fn frames(&self, q: &LegAngles) -> LegFrames {
        self.frames_from(&self.link_transforms(q))
    }

    /// Forward kinematics from precomputed [`LegModel::link_transforms`].
    pub fn frames_from(&self, t: &[Transform; 3]) -> LegFrames {
        let t01 = t[0];
        let t02 = t01 * t[1];
        let t03 = t02 * t[2];
        LegFrames {
            links: [t01, t02, t03],
            foot: (t03 * Point3::from(self.foot_in_tibia())).coords,
        }
    }

    /// Foot position in the leg frame {0}.
    pub fn foot_in_leg(&self, q: &LegAngles) -> Vector3<f64> {
        self.frames(q).foot
    }

    /// Foot velocity in {0} from the joint rates: `Σᵢ ẑᵢ × (p_foot − oᵢ) q̇ᵢ` (the geometric
    /// Jacobian of the foot applied to q̇).
    pub fn foot_velocity(&self, q: &LegAngles, qd: &[f64; 3]) -> Vector3<f64> {
        self.foot_velocity_from(&self.frames(q), qd)
    }

    /// [`LegModel::foot_velocity`] from precomputed frames.
    pub fn foot_velocity_from(&self, fr: &LegFrames, qd: &[f64; 3]) -> Vector3<f64> {
        (0..3)
            .map(|i| {
                let z = fr.links[i].rotation.matrix().column(2).into_owned();
                z.cross(&(fr.foot - fr.links[i].translation.vector)) * qd[i]
            })
            .sum()
    }

    /// Foot position in the body frame.
    pub fn foot_in_body(&self, q: &LegAngles) -> Vector3<f64> {
        (self.mount * Point3::from(self.foot_in_leg(q))).coords
    }

    /// Lateral offset of the leg's plane from the coxa axis, in the coxa frame's y (−d₂ + d₃).
    fn side_offset(&self) -> f64 {
        self.links[2].d - self.links[1].d
    }

    /// Check joint angles against the limits (angles within [`LIMIT_TOLERANCE_RAD`] outside
    /// are clamped).
    pub fn check_limits(&self, q: &LegAngles) -> Result<LegAngles, IkError> {
        let mut out = *q;
        for j in Joint::ALL {
            let (lo, hi) = self.links[j.index()].limits;
            let a = q[j.index()];
            if !a.is_finite() || a < lo - LIMIT_TOLERANCE_RAD || a > hi + LIMIT_TOLERANCE_RAD {
                return Err(IkError::JointLimit {
                    leg: self.id,
                    joint: j,
                    angle_rad: a,
                    min_rad: lo,
                    max_rad: hi,
                });
            }
            out[j.index()] = a.clamp(lo, hi);
        }
        Ok(out)
    }

    /// Closed-form inverse kinematics from a foot target in the leg frame {0} (§6).
    ///
    /// θ1 comes from `atan2(y, x)` (erratum: eq. 6.19 prints `atan(z/x)`; eq. 6.6 and the
    /// geometry give `atan2(y, x)`), corrected for the leg plane's side offset (the femur's
    /// d = −0.01 m); θ2, θ3 from the planar femur–tibia triangle by the law of cosines
    /// (eqs. 6.11–6.21). Of the two knee solutions the one inside the tibia's limits is taken
    /// (for the seed's legs only the knee-up one is).
    pub fn ik_leg(&self, target: &Vector3<f64>) -> Result<LegAngles, IkError> {
        // The walking workspace's answer (foot outside the coxa axis, knee up, within the
        // limits), as the six-leg lanes work it out, bit for bit; the full search otherwise
        // (which also names a non-finite target).
        match crate::six::first_candidate(self, target) {
            Some(q) => Ok(q),
            None => self.ik_leg_search(target),
        }
    }

    /// [`LegModel::ik_leg`] by the search over its four candidates alone, in the C library's
    /// arithmetic (its answer to rounding: the reference the lanes are tested against).
    pub fn ik_leg_search(&self, target: &Vector3<f64>) -> Result<LegAngles, IkError> {
        let leg = self.id;
        if !target.iter().all(|v| v.is_finite()) {
            return Err(IkError::NonFinite { leg });
        }
        let [coxa, femur, tibia] = &self.links;
        let e = self.side_offset();
        let r2 = target.x * target.x + target.y * target.y;
        // Rounding can take r a hair below |e| at the inner edge of the annulus.
        if r2.sqrt() < e.abs() * (1.0 - 1e-12) {
            return Err(IkError::TooClose {
                leg,
                radius_m: r2.sqrt(),
                min_m: e.abs(),
            });
        }
        let rho_abs = (r2 - e * e).max(0.0).sqrt();
        let (x, y) = (target.x, target.y);
        let l2 = tibia.a;
        let l3 = self.foot_offset;
        let (dmin, dmax) = ((l2 - l3).abs(), l2 + l3);

        // Four candidate solutions: the foot outside (ρ > 0) or inside (ρ < 0, under the body)
        // of the coxa axis, and knee up or down. The first within the joint limits wins; for the
        // seed's legs at most one is, except on the limits themselves.
        let mut first_err = None;
        for rho in [rho_abs, -rho_abs] {
            // θ1 = atan2(y, x) − atan2(e, ρ), as one atan2 of the difference angle's sine and
            // cosine (both scaled by r²).
            let th1 = (y * rho - x * e).atan2(x * rho + y * e);
            // Planar problem in the coxa frame: femur joint at (a_femur, d_coxa).
            let u = rho - femur.a;
            let w = target.z - coxa.d;
            let c = (u * u + w * w - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
            // Within rounding of full extension or full fold.
            let c = if c.abs() > 1.0 && c.abs() < 1.0 + 1e-12 {
                c.signum()
            } else {
                c
            };
            if !(-1.0..=1.0).contains(&c) {
                first_err.get_or_insert(IkError::OutOfReach {
                    leg,
                    distance_m: (u * u + w * w).sqrt(),
                    min_m: dmin,
                    max_m: dmax,
                });
                continue;
            }
            let acos = c.acos();
            // sin(acos c) without the round trip through the angle.
            let sin = (1.0 - c * c).max(0.0).sqrt();
            for (th3_dh, sin_kappa) in [(acos, -sin), (-acos, sin)] {
                // κ = −θ3 is the tibia's direction relative to the femur in the plane, cos κ = c;
                // θ2 = atan2(w, u) − atan2(l3 sin κ, l2 + l3 cos κ), as one atan2.
                let (a, b) = (l3 * sin_kappa, l2 + l3 * c);
                let th2_dh = (w * b - u * a).atan2(u * b + w * a);
                let q = [
                    wrap(th1 - coxa.theta_offset),
                    wrap(th2_dh - femur.theta_offset),
                    wrap(th3_dh - tibia.theta_offset),
                ];
                match self.check_limits(&q) {
                    Ok(q) => return Ok(q),
                    Err(err) => {
                        first_err.get_or_insert(err);
                    }
                }
            }
        }
        Err(first_err.unwrap_or(IkError::NonFinite { leg }))
    }

    /// Inverse kinematics from a foot target in the body frame.
    pub fn ik_body(&self, target: &Vector3<f64>) -> Result<LegAngles, IkError> {
        self.ik_leg(&self.to_leg_frame(target))
    }

    /// A body-frame point in the leg frame {0}: `Rᵀ (p − t)` for the mount's rotation R and
    /// origin t, in the order the six-leg lanes work it out (so the two give the same bits).
    #[inline]
    pub fn to_leg_frame(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (r, d) = (
            self.mount.rotation.matrix(),
            p - self.mount.translation.vector,
        );
        Vector3::from_fn(|i, _| r[(0, i)] * d.x + r[(1, i)] * d.y + r[(2, i)] * d.z)
    }
}

/// The whole robot: body, six legs, standing height and normal foot positions.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    pub name: String,
    /// Body origin height above the floor when standing, m.
    pub standing_height: f64,
    /// The body (incl. battery and electronics), in the body frame.
    pub body: MassProperties,
    legs: [LegModel; 6],
    /// Normal foot positions NP in the body frame, at `z = −standing_height`.
    normal_feet: [Vector3<f64>; 6],
    /// The legs' constants for the six-at-once inverse kinematics.
    six: SixLegs,
}

impl Robot {
    /// Validate a description and build the model; `file` names the source in errors.
    pub fn from_config(cfg: &RobotConfig, file: &str) -> Result<Self, ConfigError> {
        let v = Validator { file };
        let standing_height = v.positive(
            "standing_height_m",
            cfg.standing_height_m,
            "a positive height in m",
        )?;
        let body = v.mass_properties(
            "body",
            cfg.body.mass_kg,
            cfg.body.com_m,
            cfg.body.inertia_kg_m2,
        )?;
        let mut legs: [Option<(LegModel, [f64; 2])>; 6] = [None; 6];
        for (i, lc) in cfg.legs.iter().enumerate() {
            let (id, model, np) = build_leg(&v, i, lc, &cfg.leg_types)?;
            if legs[id.index()].is_some() {
                return Err(v.invalid(&format!("legs[{i}].id"), "each leg exactly once", id));
            }
            legs[id.index()] = Some((model, np));
        }
        let mut missing = LegId::ALL.iter().filter(|l| legs[l.index()].is_none());
        if let Some(l) = missing.next() {
            return Err(v.invalid(
                "legs",
                "all six legs L1, L2, L3, R1, R2, R3",
                format!("no entry for {l}"),
            ));
        }
        let legs: [(LegModel, [f64; 2]); 6] =
            std::array::from_fn(|i| legs[i].unwrap_or_else(|| unreachable!()));
        let robot = Robot {
            name: cfg.name.clone(),
            standing_height,
            body,
            legs: legs.map(|(m, _)| m),
            normal_feet: legs.map(|(_, np)| Vector3::new(np[0], np[1], -standing_height)),
            six: SixLegs::new(&legs.map(|(m, _)| m)),
        };
        for (i, lc) in cfg.legs.iter().enumerate() {
            if let Ok(id) = lc.id.parse::<LegId>() {
                let np = robot.normal_feet[id.index()];
                if let Err(e) = robot.leg(id).ik_body(&np) {
                    return Err(v.invalid(
                        &format!("legs[{i}].normal_foot_m"),
                        "a normal foot position the leg reaches at the standing height",
                        e,
                    ));
                }
            }
        }
        Ok(robot)
    }

    /// The seed's robot, from the embedded description.
    pub fn seed() -> Self {
        Robot::from_config(
            &RobotConfig::default_robot(),
            crate::config::DEFAULT_ROBOT_NAME,
        )
        .unwrap_or_else(|e| panic!("embedded robot description is invalid: {e}"))
    }

    pub fn leg(&self, id: LegId) -> &LegModel {
        &self.legs[id.index()]
    }

    pub fn legs(&self) -> &[LegModel; 6] {
        &self.legs
    }

    /// The leg's normal foot position NP in the body frame (§17.1), at standing height.
    pub fn normal_foot(&self, id: LegId) -> Vector3<f64> {
        self.normal_feet[id.index()]
    }

    pub fn normal_feet(&self) -> &[Vector3<f64>; 6] {
        &self.normal_feet
    }

    /// Level, standing at the world origin.
    pub fn standing_pose(&self) -> BodyPose {
        BodyPose::level_at(0.0, 0.0, self.standing_height)
    }

    /// Joint angles that put every foot at its normal position.
    pub fn standing_angles(&self) -> Result<JointAngles, IkError> {
        self.ik_body(&self.normal_feet)
    }

    /// Inverse kinematics for all six feet, targets in the body frame.
    pub fn ik_body(&self, feet: &[Vector3<f64>; 6]) -> Result<JointAngles, IkError> {
        let mut q = [[0.0; 3]; 6];
        for (q, r) in q.iter_mut().zip(self.ik_body_each(feet)) {
            *q = r?;
        }
        Ok(q)
    }

    /// Inverse kinematics of each leg for foot targets in the body frame, the six side by
    /// side ([`LegModel::ik_body`]'s solution to rounding where it has one, its error where
    /// not).
    pub fn ik_body_each(&self, feet: &[Vector3<f64>; 6]) -> [Result<LegAngles, IkError>; 6] {
        let first = self.six.solve(feet);
        std::array::from_fn(|i| match first[i] {
            Some(q) => Ok(q),
            None => self.legs[i].ik_body(&feet[i]),
        })
    }

    /// Inverse kinematics of each leg for foot targets in the body frame where the six-at-once
    /// lanes answer (the walking workspace: [`LegModel::ik_body`]'s solution to rounding), `None`
    /// for a leg that needs the full search ([`LegModel::ik_body`], which names the error).
    #[inline]
    pub fn ik_body_first(&self, feet: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        self.six.solve_inline(feet)
    }

    /// [`Robot::ik_body_first`] for one leg (its lane of its pair of legs, the same bits),
    /// inlined into the caller.
    #[inline(always)]
    pub fn ik_body_first_one(&self, leg: LegId, foot: &Vector3<f64>) -> Option<LegAngles> {
        self.six.solve_one(leg.index(), foot)
    }

    /// [`Robot::ik_body_first`] in AVX registers (four legs, then two), inlined into the
    /// caller: the same bits.
    ///
    /// # Safety
    /// The CPU has AVX2 (`is_x86_feature_detected!("avx2")`). For speed the caller is built for
    /// it (`#[target_feature(enable = "avx2")]`), so that the lanes' operations inline.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub unsafe fn ik_body_first_avx2(&self, feet: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        // SAFETY: the caller's condition.
        unsafe { self.six.solve_avx2(feet) }
    }

    /// [`Robot::ik_body_first_one`] in AVX registers: the same bits.
    ///
    /// # Safety
    /// As for [`Robot::ik_body_first_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub unsafe fn ik_body_first_one_avx2(
        &self,
        leg: LegId,
        foot: &Vector3<f64>,
    ) -> Option<LegAngles> {
        // SAFETY: the caller's condition.
        unsafe { self.six.solve_one_avx2(leg.index(), foot) }
    }

    /// Inverse kinematics for one foot target given in the world frame.
    pub fn ik_world(
        &self,
        pose: &BodyPose,
        leg: LegId,
        target: &Vector3<f64>,
    ) -> Result<LegAngles, IkError> {
        let body = pose.transform().inverse() * Point3::from(*target);
        self.leg(leg).ik_body(&body.coords)
    }

    /// Foot positions in the body frame.
    pub fn feet_in_body(&self, q: &JointAngles) -> [Vector3<f64>; 6] {
        std::array::from_fn(|i| self.legs[i].foot_in_body(&q[i]))
    }

    /// Foot positions in the world frame.
    /// Leg odometry: the body's motion between two sets of joint angles, from the feet that
    /// stayed on the ground (`stance`). Those feet do not move on the floor, so the body moved by
    /// the opposite of their mean motion and turned by the rotation that best (least squares,
    /// 2-D Procrustes) carries them from before to after. Returns the displacement in the body
    /// frame at `before` (m) and the turn (rad, positive left); `None` with fewer than three
    /// stance feet.
    pub fn leg_odometry(
        &self,
        before: &JointAngles,
        after: &JointAngles,
        stance: &[bool; 6],
    ) -> Option<(nalgebra::Vector2<f64>, f64)> {
        let (b, a) = (self.feet_in_body(before), self.feet_in_body(after));
        let (mut n, mut sum_b, mut sum_a) =
            (0.0, nalgebra::Vector2::zeros(), nalgebra::Vector2::zeros());
        for k in 0..6 {
            if stance[k] {
                sum_b += b[k].xy();
                sum_a += a[k].xy();
                n += 1.0;
            }
        }
        if n < 3.0 {
            return None;
        }
        let (cb, ca) = (sum_b / n, sum_a / n);
        let (mut cross, mut dot) = (0.0, 0.0);
        for k in 0..6 {
            if stance[k] {
                let (pb, pa) = (b[k].xy() - cb, a[k].xy() - ca);
                cross += pb.perp(&pa);
                dot += pb.dot(&pa);
            }
        }
        // The feet turned by −ψ in the body frame when the body turned by ψ.
        let psi = -cross.atan2(dot);
        Some((cb - nalgebra::Rotation2::new(psi) * ca, psi))
    }

    pub fn feet_in_world(&self, pose: &BodyPose, q: &JointAngles) -> [Vector3<f64>; 6] {
        let t = pose.transform();
        self.feet_in_body(q).map(|p| (t * Point3::from(p)).coords)
    }

    /// Total mass of body and legs, kg.
    /// Half extents (x, y) of the body plate, m: the box over the leg mounts (at least 2 cm).
    pub fn body_half_extent(&self) -> (f64, f64) {
        self.legs
            .iter()
            .fold((0.02_f64, 0.02_f64), |(hx, hy), leg| {
                (
                    hx.max(leg.mount.translation.x.abs()),
                    hy.max(leg.mount.translation.y.abs()),
                )
            })
    }

    pub fn total_mass(&self) -> f64 {
        self.body.mass
            + self
                .legs
                .iter()
                .flat_map(|l| l.links.iter())
                .map(|l| l.mass.mass)
                .sum::<f64>()
    }

    /// Mass and world position of the centre of mass of all 19 bodies: the body first, then
    /// coxa, femur, tibia of each leg in [`LegId::ALL`] order.
    pub fn mass_points(&self, pose: &BodyPose, q: &JointAngles) -> [(f64, Vector3<f64>); 19] {
        let wb = pose.transform();
        let mut out = [(0.0, Vector3::zeros()); 19];
        out[0] = (self.body.mass, (wb * Point3::from(self.body.com)).coords);
        for (i, leg) in self.legs.iter().enumerate() {
            let fr = leg.frames(&q[i]);
            for k in 0..3 {
                let p = wb * leg.mount * fr.links[k] * Point3::from(leg.links[k].mass.com);
                out[1 + 3 * i + k] = (leg.links[k].mass.mass, p.coords);
            }
        }
        out
    }

    /// Centre of mass of the whole robot in the world frame.
    pub fn center_of_mass(&self, pose: &BodyPose, q: &JointAngles) -> Vector3<f64> {
        let pts = self.mass_points(pose, q);
        let m: f64 = pts.iter().map(|p| p.0).sum();
        pts.iter().map(|(mi, p)| p * *mi).sum::<Vector3<f64>>() / m
    }
}
