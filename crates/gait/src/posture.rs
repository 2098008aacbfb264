//! Body posture: moving the body over planted feet, and the limits of that motion.
//!
//! A [`BodyOffset`] places the body relative to the gait's *neutral frame*: the body frame the
//! gait generator plans in (centred over the feet at the walking height, level). A foot at `p`
//! in the neutral frame is at `Rᵀ (p − t)` in the offset body's frame, so the joint angles that
//! reach those points leave every foot where it was on the ground while the body translates by
//! `t` and turns by `R`.
//!
//! Limits are computed, not guessed. An offset is *feasible* for a set of feet when every foot
//! has an inverse-kinematics solution with every joint at least `joint_margin_rad` inside its
//! limits and, when some feet carry the robot, the centre of mass stays at least
//! `min_margin_m` inside their support polygon (the static ZMP). A request beyond that is
//! scaled back along its own ray from the neutral pose to the first infeasible point
//! ([`scale_to_feasible`]), found by marching in fixed absolute increments and bisecting: the
//! boundary depends on the ray's direction only, so a larger request never grants less.

use hexapod_kinematics::nalgebra::{Rotation3, Vector2, Vector3};
use hexapod_kinematics::{BodyPose, IkError, Joint, JointAngles, LegId, Robot, SupportPolygon};
use serde::{Deserialize, Serialize};

/// The body's pose relative to the neutral frame: translation (m) and roll, pitch, yaw (rad,
/// `R = Rz(yaw) · Ry(pitch) · Rx(roll)`, as [`BodyPose`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyOffset {
    pub translation: Vector3<f64>,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
}

impl BodyOffset {
    /// The neutral pose.
    pub const ZERO: BodyOffset = BodyOffset {
        translation: Vector3::new(0.0, 0.0, 0.0),
        roll: 0.0,
        pitch: 0.0,
        yaw: 0.0,
    };

    pub fn new(translation: Vector3<f64>, roll: f64, pitch: f64, yaw: f64) -> Self {
        Self {
            translation,
            roll,
            pitch,
            yaw,
        }
    }

    pub fn rotation(&self) -> Rotation3<f64> {
        Rotation3::from_euler_angles(self.roll, self.pitch, self.yaw)
    }

    /// A point of the neutral frame in the offset body's frame.
    pub fn to_body(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation().inverse() * (p - self.translation)
    }

    /// A point of the offset body's frame in the neutral frame.
    pub fn from_body(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation() * p + self.translation
    }

    /// Every component times `s`.
    pub fn scaled(&self, s: f64) -> Self {
        Self::new(
            self.translation * s,
            self.roll * s,
            self.pitch * s,
            self.yaw * s,
        )
    }

    /// `self + s (other − self)`, component by component.
    pub fn lerp(&self, other: &Self, s: f64) -> Self {
        Self::new(
            self.translation + (other.translation - self.translation) * s,
            self.roll + (other.roll - self.roll) * s,
            self.pitch + (other.pitch - self.pitch) * s,
            self.yaw + (other.yaw - self.yaw) * s,
        )
    }

    pub fn is_finite(&self) -> bool {
        self.translation.iter().all(|v| v.is_finite())
            && self.roll.is_finite()
            && self.pitch.is_finite()
            && self.yaw.is_finite()
    }

    /// Size in search increments: the larger of |t| / `POSE_STEP_M` and the largest angle /
    /// `POSE_STEP_RAD`.
    fn increments(&self) -> f64 {
        (self.translation.norm() / POSE_STEP_M)
            .max(self.roll.abs() / POSE_STEP_RAD)
            .max(self.pitch.abs() / POSE_STEP_RAD)
            .max(self.yaw.abs() / POSE_STEP_RAD)
    }

    /// Move towards `target` by at most `max_m` of translation and `max_rad` per angle.
    pub fn approach(&self, target: &Self, max_m: f64, max_rad: f64) -> Self {
        let dt = target.translation - self.translation;
        let n = dt.norm();
        let t = if n > max_m {
            self.translation + dt * (max_m / n)
        } else {
            target.translation
        };
        let a = |from: f64, to: f64| {
            if (to - from).abs() <= max_rad {
                to
            } else {
                from + (to - from).clamp(-max_rad, max_rad)
            }
        };
        Self::new(
            t,
            a(self.roll, target.roll),
            a(self.pitch, target.pitch),
            a(self.yaw, target.yaw),
        )
    }
}

/// The search's absolute increments along a ray: 2 mm of translation, 0.01 rad of rotation.
pub const POSE_STEP_M: f64 = 0.002;
pub const POSE_STEP_RAD: f64 = 0.01;

/// Posture settings (the `[posture]` table of the gait settings), SI.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PostureConfig {
    /// Largest body translation speed, m/s.
    pub max_speed_m_s: f64,
    /// Largest body rotation speed per angle, rad/s.
    pub max_rate_rad_s: f64,
    /// Every joint stays this far inside its limits, rad.
    pub joint_margin_rad: f64,
    /// With all feet down, the centre of mass stays this far inside the support polygon, m.
    pub min_margin_m: f64,
    /// A single-leg lift: how far the foot rises, m, and the stability margin over the other
    /// five feet it keeps, m.
    pub lift_height_m: f64,
    pub lift_margin_m: f64,
}

impl Default for PostureConfig {
    fn default() -> Self {
        Self {
            max_speed_m_s: 0.05,
            max_rate_rad_s: 0.5,
            joint_margin_rad: 0.05,
            min_margin_m: 0.02,
            lift_height_m: 0.06,
            lift_margin_m: 0.03,
        }
    }
}

impl PostureConfig {
    /// Check every number; `Err((key, message))`.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let positive = [
            ("posture.max_speed_m_s", self.max_speed_m_s),
            ("posture.max_rate_rad_s", self.max_rate_rad_s),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((key, format!("expected a rate > 0, found {v}")));
            }
        }
        let non_negative = [
            ("posture.joint_margin_rad", self.joint_margin_rad),
            ("posture.min_margin_m", self.min_margin_m),
            ("posture.lift_height_m", self.lift_height_m),
            ("posture.lift_margin_m", self.lift_margin_m),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err((key, format!("expected a value ≥ 0, found {v}")));
            }
        }
        Ok(())
    }
}

/// Why an offset is not feasible.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PostureLimit {
    #[error("{0}")]
    Reach(IkError),
    #[error("leg {leg}: joint {joint} at {angle_rad:.3} rad is within the margin of its limit")]
    JointMargin {
        leg: LegId,
        joint: Joint,
        angle_rad: f64,
    },
    #[error(
        "the centre of mass would be {margin_m:.4} m inside the support polygon (< {min_m:.4} m)"
    )]
    Stability { margin_m: f64, min_m: f64 },
    #[error("the requested offset is not finite")]
    NotFinite,
}

/// What the posture layer did with a request.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PostureReport {
    pub requested: BodyOffset,
    /// The feasible offset the body moves to (equal to `requested` unless limited).
    pub granted: BodyOffset,
    /// Why the request was scaled back, if it was.
    pub limit: Option<PostureLimit>,
}

/// The feet (neutral frame) and which of them carry the robot.
#[derive(Debug, Clone, Copy)]
pub struct Stance<'a> {
    pub feet: &'a [Vector3<f64>; 6],
    /// Feet on the ground for the stability check; `None`: no stability check (walking).
    pub support: Option<&'a [bool; 6]>,
}

/// Joint angles for `offset` over `stance`, or why it is infeasible.
pub fn solve(
    robot: &Robot,
    stance: &Stance,
    offset: &BodyOffset,
    cfg: &PostureConfig,
) -> Result<JointAngles, PostureLimit> {
    if !offset.is_finite() {
        return Err(PostureLimit::NotFinite);
    }
    let mut q = [[0.0; 3]; 6];
    for leg in LegId::ALL {
        let k = leg.index();
        let model = robot.leg(leg);
        let qk = model
            .ik_body(&offset.to_body(&stance.feet[k]))
            .map_err(PostureLimit::Reach)?;
        for joint in Joint::ALL {
            let (lo, hi) = model.links[joint.index()].limits;
            let m = cfg.joint_margin_rad.min(0.5 * (hi - lo));
            let a = qk[joint.index()];
            if a < lo + m || a > hi - m {
                return Err(PostureLimit::JointMargin {
                    leg,
                    joint,
                    angle_rad: a,
                });
            }
        }
        q[k] = qk;
    }
    if let Some(support) = stance.support {
        let mut pts = [Vector2::zeros(); 6];
        let mut n = 0;
        for (foot, _) in stance.feet.iter().zip(support).filter(|(_, down)| **down) {
            pts[n] = foot.xy();
            n += 1;
        }
        let polygon = SupportPolygon::from_points(&pts[..n]);
        let pose = BodyPose::new(offset.translation, offset.yaw, offset.pitch, offset.roll);
        let com = robot.center_of_mass(&pose, &q).xy();
        let margin = polygon.stability_margin(&com).unwrap_or(f64::NEG_INFINITY);
        if margin < cfg.min_margin_m {
            return Err(PostureLimit::Stability {
                margin_m: margin,
                min_m: cfg.min_margin_m,
            });
        }
    }
    Ok(q)
}

/// The feasible offset nearest `request` along the ray from `from` (feasible, usually the
/// neutral pose) to it, with its joint angles and, when scaled back, why: the first boundary
/// the body meets moving along the ray, so a request that is feasible itself but lies beyond an
/// infeasible stretch of the ray is scaled back too. `None` when `from` itself is infeasible.
pub fn scale_to_feasible(
    robot: &Robot,
    stance: &Stance,
    from: &BodyOffset,
    request: &BodyOffset,
    cfg: &PostureConfig,
) -> Option<(BodyOffset, JointAngles, Option<PostureLimit>)> {
    let mut q_ok = solve(robot, stance, from, cfg).ok()?;
    if !request.is_finite() {
        return Some((*from, q_ok, Some(PostureLimit::NotFinite)));
    }
    let size = BodyOffset::new(
        request.translation - from.translation,
        request.roll - from.roll,
        request.pitch - from.pitch,
        request.yaw - from.yaw,
    )
    .increments();
    // March in whole increments (the same points for every request along this ray) to the
    // first infeasible one, then bisect between it and the last feasible one.
    let (mut lo, mut hi) = (0.0, 1.0);
    let mut why = None;
    let mut k = 1.0;
    while k < size {
        let s = k / size;
        match solve(robot, stance, &from.lerp(request, s), cfg) {
            Ok(q) => {
                lo = s;
                q_ok = q;
            }
            Err(e) => {
                hi = s;
                why = Some(e);
                break;
            }
        }
        k += 1.0;
    }
    if why.is_none() {
        match solve(robot, stance, request, cfg) {
            Ok(q) => return Some((*request, q, None)),
            Err(e) => why = Some(e),
        }
    }
    for _ in 0..40 {
        if (hi - lo) * size < 1e-9 {
            break;
        }
        let mid = 0.5 * (lo + hi);
        match solve(robot, stance, &from.lerp(request, mid), cfg) {
            Ok(q) => {
                lo = mid;
                q_ok = q;
            }
            Err(e) => {
                hi = mid;
                why = Some(e);
            }
        }
    }
    Some((from.lerp(request, lo), q_ok, why))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn to_body_and_from_body_are_inverse() {
        let o = BodyOffset::new(Vector3::new(0.01, -0.02, 0.015), 0.1, -0.2, 0.3);
        let p = Vector3::new(0.16, 0.12, -0.15);
        assert!((o.from_body(&o.to_body(&p)) - p).norm() < 1e-15);
    }

    #[test]
    fn approach_caps_translation_and_each_angle() {
        let a = BodyOffset::ZERO;
        let b = BodyOffset::new(Vector3::new(0.3, 0.4, 0.0), 1.0, -1.0, 0.01);
        let c = a.approach(&b, 0.05, 0.1);
        assert!((c.translation.norm() - 0.05).abs() < 1e-12);
        assert_eq!((c.roll, c.pitch, c.yaw), (0.1, -0.1, 0.01));
    }
}
