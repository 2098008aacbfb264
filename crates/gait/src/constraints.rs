//! The extreme positions AEP and PEP (eqs. 17.11–17.12) and their constraints (ch. 18, App. C):
//! the reach annulus around each coxa joint, the leg domains that keep legs from colliding, and
//! the joint limits. Resolution in the seed's order: clamp the rotation to what the coxa can
//! turn, lower v, and when no v ≥ 0 fits, set v = 0 and lower θ.
//!
//! Sign convention: the command's rotation θ is positive to the left (counter-clockwise seen from
//! above). The seed's eqs. 17.11–17.12 rotate the AEP clockwise by θ/2, which turns the body
//! clockwise for positive θ; here AEP = R(θ/2)(NP + v/2 d) and PEP = R(−θ/2)(NP − v/2 d) with
//! d = (cos φ, sin φ), i.e. the seed's equations with θ → −θ.
//!
//! Two solvers: [`Solver::Closed`] takes every constraint boundary in closed form — the roots of
//! the quadratic in v of the reach constraint (App. C.3–C.6), the linear domain bounds in v
//! (C.9–C.10), and with v = 0 the angles where a rotated normal position meets a domain bound or
//! the annulus (C.11–C.14) — and returns the largest value, not above the request, at which every
//! constraint holds. [`Solver::Numeric`] bisects on the feasibility predicate from a scan. Both
//! also check the joint limits through the inverse kinematics, which has no closed form here.

use hexapod_kinematics::nalgebra::{Rotation2, Vector2, Vector3};

use crate::{rotation2, sin_cos};
use hexapod_kinematics::lanes::Lanes;
use hexapod_kinematics::{GaitCommand, LegId, Robot};
use serde::{Deserialize, Serialize};

/// Constraint parameters (§18; SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Constraints {
    /// Least horizontal distance from the coxa joint to the foot, m (App. E: 0.01).
    pub reach_min: f64,
    /// Largest horizontal distance from the coxa joint to the foot, m (App. E: 0.17).
    pub reach_max: f64,
    /// Leg domains (§18.2): the middle legs' feet within ±`domain_x`, the front legs' at
    /// x ≥ `domain_x`, the rear legs' at x ≤ −`domain_x`, m (0.095).
    pub domain_x: f64,
    /// Largest rotation per step, rad: the coxa's ±π/2 range bounds ±θ/2 (eqs. 18.8–18.9).
    pub rotation_max: f64,
    /// Largest step length, m.
    pub step_length_max: f64,
}

impl Default for Constraints {
    fn default() -> Self {
        Self {
            reach_min: 0.01,
            reach_max: 0.17,
            domain_x: 0.095,
            rotation_max: std::f64::consts::PI,
            step_length_max: 0.2,
        }
    }
}

/// Which extreme position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Extreme {
    Aep,
    Pep,
}

/// Why a command was limited.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Reason {
    /// The step length or rotation exceeded its configured maximum.
    Maximum,
    /// A foot would leave its reach annulus.
    Reach { leg: LegId, extreme: Extreme },
    /// A foot would leave its leg's domain.
    Domain { leg: LegId, extreme: Extreme },
    /// A joint would leave its limits.
    JointLimit { leg: LegId, extreme: Extreme },
}

/// What the constraint resolution did to a command.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Limits {
    pub requested: GaitCommand,
    pub granted: GaitCommand,
    /// Set when the step length was lowered, with the constraint that bound it.
    pub step_length: Option<Reason>,
    /// Set when the rotation was lowered.
    pub rotation: Option<Reason>,
}

impl Limits {
    pub fn limited(&self) -> bool {
        self.step_length.is_some() || self.rotation.is_some()
    }
}

/// Errors of constraint resolution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConstraintError {
    #[error("gait command is not finite: {0:?}")]
    NotFinite(GaitCommand),
    #[error(
        "the normal foot position of leg {leg} itself breaks the gait constraints ({reason:?}); \
         check the robot description and the constraint settings"
    )]
    StandingInfeasible { leg: LegId, reason: Reason },
}

/// Constraint solver choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    #[default]
    Closed,
    Numeric,
}

/// The geometry the constraints need, per leg: normal position (x, y), coxa joint (x, y), the
/// domain bounds in x, and the stance height for the joint-limit check.
#[derive(Debug, Clone)]
pub struct LegGeometry {
    robot: Robot,
    normal: [Vector2<f64>; 6],
    coxa: [Vector2<f64>; 6],
    domain: [(f64, f64); 6],
    height: f64,
    c: Constraints,
    /// What the normal positions themselves break (checked once: every resolution needs it).
    standing: Option<Reason>,
    /// Per leg, the radius of a disk about the normal position that the joint limits allow at
    /// the stance height (see [`reachable_radius`]): a point inside it needs no inverse
    /// kinematics to pass the joint-limit check.
    reachable: [f64; 6],
    /// The same, lane by lane for the twelve extreme positions (leg-major: lane 2 leg + e, AEP
    /// then PEP), for [`LegGeometry::plainly_feasible`].
    points: PointLanes,
}

/// Per extreme position: its leg's coxa joint and normal position (x, y), the square of the
/// leg's [`reachable_radius`], and its domain's bounds widened by [`EPS`].
#[derive(Debug, Clone, Copy)]
struct PointLanes {
    coxa: [Lanes<12>; 2],
    normal: [Lanes<12>; 2],
    reachable2: Lanes<12>,
    lo: Lanes<12>,
    hi: Lanes<12>,
}

/// Feasibility slack: a boundary point counts as inside (m, or rad for angles).
const EPS: f64 = 1e-9;

/// The radius of a disk about `normal` (body frame x, y) in which the inverse kinematics of
/// leg `leg` succeeds at `height`: along 24 rays from the normal position the first point the
/// joint limits refuse within 5 cm is found (5 mm steps, then bisection to 5 µm), and the
/// nearest less a fifth is taken — between two rays 15° apart the boundary can come closer
/// than at either (by 0.9 % for a straight one). Zero if the normal position itself is
/// refused. 5 cm covers the strides a walk asks for (a 0.05 m stride puts the AEP and PEP
/// 2.5 cm from the normal position); beyond, the kinematics decide. The feasible region of a
/// leg at a fixed height is bounded by smooth curves (θ2 and θ3 depend on the distance from
/// the coxa axis alone, θ1 on the direction), so no narrow gap hides between steps.
fn reachable_radius(robot: &Robot, leg: usize, normal: &Vector2<f64>, height: f64) -> f64 {
    let model = robot.leg(LegId::ALL[leg]);
    let ok = |p: Vector2<f64>| model.ik_body(&Vector3::new(p.x, p.y, -height)).is_ok();
    if !ok(*normal) {
        return 0.0;
    }
    const RAYS: usize = 24;
    const STEP: f64 = 0.005;
    let mut nearest: f64 = 0.05;
    for k in 0..RAYS {
        let a = std::f64::consts::TAU * k as f64 / RAYS as f64;
        let u = Vector2::new(a.cos(), a.sin());
        let mut inside = 0.0;
        let mut s: f64 = STEP;
        loop {
            let s_probe = s.min(nearest);
            if !ok(normal + u * s_probe) {
                let mut outside = s_probe;
                for _ in 0..10 {
                    let mid = 0.5 * (inside + outside);
                    if ok(normal + u * mid) {
                        inside = mid;
                    } else {
                        outside = mid;
                    }
                }
                nearest = inside;
                break;
            }
            if s_probe >= nearest {
                break;
            }
            inside = s_probe;
            s += STEP;
        }
    }
    0.8 * nearest
}

/// Each leg's AEP and PEP (body frame x, y, m).
pub type Extremes = [[Vector2<f64>; 2]; 6];

/// The six AEP and PEP points of a command.
#[inline(always)]
pub fn extremes(normal: &[Vector2<f64>; 6], cmd: &GaitCommand) -> Extremes {
    let ([sd, sa], [cd, ca]) = sin_cos(&[cmd.direction, cmd.rotation / 2.0]);
    let d = Vector2::new(cd, sd) * (cmd.step_length / 2.0);
    // The turn back is the turn forward inverted (sine odd, cosine even: the same bits as the
    // rotation by −θ/2 for one sine and cosine fewer).
    let ra = rotation2(sa, ca);
    let rp = ra.inverse();
    let mut ext = [[Vector2::zeros(); 2]; 6];
    for (e, n) in ext.iter_mut().zip(normal) {
        *e = [ra * (n + d), rp * (n - d)];
    }
    ext
}

impl LegGeometry {
    /// The geometry of `robot` walking with its body `height` m above the ground.
    pub fn new(robot: &Robot, height: f64, c: Constraints) -> Self {
        let normal = robot.normal_feet().map(|p| p.xy());
        let coxa = robot.legs().map(|l| l.mount.translation.vector.xy());
        let domain = LegId::ALL.map(|l| match l {
            LegId::L2 | LegId::R2 => (-c.domain_x, c.domain_x),
            LegId::L1 | LegId::R1 => (c.domain_x, f64::INFINITY),
            LegId::L3 | LegId::R3 => (f64::NEG_INFINITY, -c.domain_x),
        });
        let reachable: [f64; 6] =
            std::array::from_fn(|i| reachable_radius(robot, i, &normal[i], height));
        let by_point = |f: &dyn Fn(usize) -> f64| Lanes(std::array::from_fn(|k| f(k / 2)));
        let points = PointLanes {
            coxa: [by_point(&|i| coxa[i].x), by_point(&|i| coxa[i].y)],
            normal: [by_point(&|i| normal[i].x), by_point(&|i| normal[i].y)],
            reachable2: by_point(&|i| reachable[i].powi(2)),
            lo: by_point(&|i| domain[i].0 - EPS),
            hi: by_point(&|i| domain[i].1 + EPS),
        };
        let mut g = Self {
            robot: robot.clone(),
            normal,
            coxa,
            domain,
            height,
            c,
            standing: None,
            reachable,
            points,
        };
        g.standing = g.violation(&GaitCommand::STOP);
        g
    }

    pub fn normal(&self) -> &[Vector2<f64>; 6] {
        &self.normal
    }
    pub fn constraints(&self) -> &Constraints {
        &self.c
    }
    pub fn height(&self) -> f64 {
        self.height
    }
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// The first constraint a foot point breaks, if any.
    #[inline]
    fn point_violation(&self, leg: usize, p: &Vector2<f64>, extreme: Extreme) -> Option<Reason> {
        let id = LegId::ALL[leg];
        let r = (p - self.coxa[leg]).norm();
        if r < self.c.reach_min - EPS || r > self.c.reach_max + EPS {
            return Some(Reason::Reach { leg: id, extreme });
        }
        let (lo, hi) = self.domain[leg];
        if p.x < lo - EPS || p.x > hi + EPS {
            return Some(Reason::Domain { leg: id, extreme });
        }
        let target = Vector3::new(p.x, p.y, -self.height);
        let near = (p - self.normal[leg]).norm_squared() < self.reachable[leg].powi(2);
        if !near {
            // The search alone: a point beyond the limits, which the numeric solver probes
            // often, would pay for the lanes' closed form first and then for the search.
            let leg = self.robot.leg(id);
            if leg.ik_leg_search(&leg.to_leg_frame(&target)).is_err() {
                return Some(Reason::JointLimit { leg: id, extreme });
            }
        }
        None
    }

    /// The radius about leg `leg`'s normal position within which the joint limits are known to
    /// allow every foot point (24 rays from the normal position, bisected to the first refused
    /// point, less a fifth).
    pub fn reachable_radius(&self, leg: LegId) -> f64 {
        self.reachable[leg.index()]
    }

    /// The first constraint the command breaks, if any.
    pub fn violation(&self, cmd: &GaitCommand) -> Option<Reason> {
        self.violation_at(&extremes(&self.normal, cmd))
    }

    /// Whether every one of the extreme positions `ext` is plainly within every constraint:
    /// inside its annulus and its domain, and within the disk about its normal position where
    /// the joint limits are known to hold (no inverse kinematics needed). The twelve points are
    /// checked side by side, with the same arithmetic as [`LegGeometry::point_violation`]'s, so
    /// `true` is its `None` for each; `false` (something breaks, or is near enough to need the
    /// kinematics) leaves it to the one-by-one check, which names the first violation.
    #[inline(always)]
    fn plainly_feasible(&self, ext: &Extremes) -> bool {
        let c = &self.points;
        let (x, y) = (
            Lanes::<12>(std::array::from_fn(|k| ext[k / 2][k % 2].x)),
            Lanes::<12>(std::array::from_fn(|k| ext[k / 2][k % 2].y)),
        );
        let (dx, dy) = (x - c.coxa[0], y - c.coxa[1]);
        let r = (dx * dx + dy * dy).sqrt();
        let (nx, ny) = (x - c.normal[0], y - c.normal[1]);
        let ok = r
            .ge(&Lanes::splat(self.c.reach_min - EPS))
            .and(&r.le(&Lanes::splat(self.c.reach_max + EPS)))
            .and(&x.ge(&c.lo))
            .and(&x.le(&c.hi))
            .and(&(nx * nx + ny * ny).lt(&c.reachable2));
        ok.0.iter().all(|&m| m != 0)
    }

    /// The first constraint the extreme positions `ext` break, if any.
    #[inline(always)]
    fn violation_at(&self, ext: &Extremes) -> Option<Reason> {
        if self.plainly_feasible(ext) {
            return None;
        }
        self.violation_in_order(ext)
    }

    /// [`LegGeometry::violation_at`] point by point, in the legs' order, AEP before PEP.
    fn violation_in_order(&self, ext: &Extremes) -> Option<Reason> {
        for (leg, [a, p]) in ext.iter().enumerate() {
            if let Some(r) = self
                .point_violation(leg, a, Extreme::Aep)
                .or_else(|| self.point_violation(leg, p, Extreme::Pep))
            {
                return Some(r);
            }
        }
        None
    }

    /// Resolve a command against the constraints: the granted command and what was limited.
    pub fn resolve(&self, cmd: &GaitCommand, solver: Solver) -> Result<Limits, ConstraintError> {
        self.resolve_with_extremes(cmd, solver).map(|(l, _)| l)
    }

    /// [`LegGeometry::resolve`], with the granted command's extreme positions
    /// ([`extremes`]; a command that needs no limiting has had them worked out already).
    /// Inlined into the caller: a command that needs no limiting (the common case, which the
    /// gait's tick meets every time its command changes) is resolved in the caller's build.
    #[inline(always)]
    pub fn resolve_with_extremes(
        &self,
        cmd: &GaitCommand,
        solver: Solver,
    ) -> Result<(Limits, Extremes), ConstraintError> {
        if !cmd.is_finite() {
            return Err(ConstraintError::NotFinite(*cmd));
        }
        // A negative step length is the same walk in the opposite direction.
        let mut want = *cmd;
        if want.step_length < 0.0 {
            want.step_length = -want.step_length;
            want.direction += std::f64::consts::PI;
        }
        want.direction = wrap(want.direction);
        let mut limits = Limits {
            requested: *cmd,
            granted: want,
            step_length: None,
            rotation: None,
        };
        // Clamp to the maxima (the seed's "clamp angles").
        if want.rotation.abs() > self.c.rotation_max {
            want.rotation = want.rotation.signum() * self.c.rotation_max;
            limits.rotation = Some(Reason::Maximum);
        }
        if want.step_length > self.c.step_length_max {
            want.step_length = self.c.step_length_max;
            limits.step_length = Some(Reason::Maximum);
        }
        if let Some(reason) = self.standing {
            let leg = match reason {
                Reason::Reach { leg, .. } | Reason::Domain { leg, .. } => leg,
                Reason::JointLimit { leg, .. } => leg,
                Reason::Maximum => LegId::L1,
            };
            return Err(ConstraintError::StandingInfeasible { leg, reason });
        }
        let ext = extremes(&self.normal, &want);
        let Some(reason) = self.violation_at(&ext) else {
            limits.granted = want;
            return Ok((limits, ext));
        };
        Ok(self.lower(want, limits, reason, solver))
    }

    /// The rest of [`LegGeometry::resolve_with_extremes`] for a command `want` that breaks a
    /// constraint (`reason`, the first): lower v, then θ.
    fn lower(
        &self,
        mut want: GaitCommand,
        mut limits: Limits,
        reason: Reason,
        solver: Solver,
    ) -> (Limits, Extremes) {
        // Lower v first (direction matters more than speed); when no v ≥ 0 fits, v = 0.
        if want.step_length > 0.0 {
            let v = match solver {
                Solver::Closed => self.largest_step(&want),
                Solver::Numeric => None,
            }
            .unwrap_or_else(|| {
                self.largest_numeric(&want, |c, v| c.step_length = v, want.step_length)
            });
            limits.step_length = Some(reason);
            want.step_length = v;
        }
        if let Some(reason) = self.violation(&want) {
            let sign = want.rotation.signum();
            let max = want.rotation.abs();
            let t = match solver {
                Solver::Closed => self.largest_rotation(&want),
                Solver::Numeric => None,
            }
            .unwrap_or_else(|| self.largest_numeric(&want, |c, t| c.rotation = sign * t, max));
            want.rotation = sign * t;
            limits.rotation = Some(reason);
        }
        limits.granted = want;
        (limits, extremes(&self.normal, &want))
    }

    /// Closed form: the largest v ≤ the command's at which every reach and domain constraint
    /// holds, checked against the joint limits too; `None` if that candidate breaks a joint
    /// limit (the numeric solver takes over).
    fn largest_step(&self, cmd: &GaitCommand) -> Option<f64> {
        let vmax = cmd.step_length;
        let d = Vector2::new(cmd.direction.cos(), cmd.direction.sin()) / 2.0;
        let ra = Rotation2::new(cmd.rotation / 2.0);
        let rp = ra.inverse();
        // Breakpoints: at most 6 legs × 2 extremes × (2 + 2 reach roots + 2 domain bounds).
        let mut cand = [0.0f64; 6 * 2 * 6 + 2];
        let mut n = 0;
        let push = |v: f64, cand: &mut [f64], n: &mut usize| {
            if v.is_finite() && v > 0.0 && v < vmax {
                cand[*n] = v;
                *n += 1;
            }
        };
        for leg in 0..6 {
            // Point(v) = p0 + v u.
            for (p0, u) in [
                (ra * self.normal[leg], ra * d),
                (rp * self.normal[leg], -(rp * d)),
            ] {
                let w = p0 - self.coxa[leg];
                let (a, b) = (u.norm_squared(), 2.0 * w.dot(&u));
                for r in [self.c.reach_min, self.c.reach_max] {
                    let cc = w.norm_squared() - r * r;
                    let disc = b * b - 4.0 * a * cc;
                    if a > 0.0 && disc >= 0.0 {
                        let s = disc.sqrt();
                        push((-b - s) / (2.0 * a), &mut cand, &mut n);
                        push((-b + s) / (2.0 * a), &mut cand, &mut n);
                    }
                }
                let (lo, hi) = self.domain[leg];
                if u.x != 0.0 {
                    push((lo - p0.x) / u.x, &mut cand, &mut n);
                    push((hi - p0.x) / u.x, &mut cand, &mut n);
                }
            }
        }
        push(0.0, &mut cand, &mut n);
        let cand = &mut cand[..n];
        cand.sort_unstable_by(|a, b| b.total_cmp(a));
        let ok = |v: f64| {
            self.violation(&GaitCommand {
                step_length: v,
                ..*cmd
            })
        };
        for &v in cand.iter().chain(std::iter::once(&0.0)) {
            match ok(v) {
                None => return Some(v),
                Some(Reason::JointLimit { .. }) => return None,
                Some(_) => {}
            }
        }
        Some(0.0)
    }

    /// Closed form (C.11–C.14 and the annulus alike): the largest |θ| ≤ the command's, with its
    /// v, at which every reach and domain constraint holds.
    fn largest_rotation(&self, cmd: &GaitCommand) -> Option<f64> {
        let tmax = cmd.rotation.abs();
        if cmd.step_length != 0.0 {
            return None;
        }
        // With v = 0 the AEP is NP rotated by θ/2 and the PEP by −θ/2: every boundary is where
        // R(α) NP meets a line x = const or a circle about the coxa, α = ±θ/2.
        let mut cand = [0.0f64; 6 * 2 * 8 + 1];
        let mut n = 0;
        let push = |alpha: f64, cand: &mut [f64], n: &mut usize| {
            for a in [alpha, -alpha] {
                let t = 2.0 * wrap(a).abs();
                if t.is_finite() && t > 0.0 && t < tmax && *n < cand.len() {
                    cand[*n] = t;
                    *n += 1;
                }
            }
        };
        for leg in 0..6 {
            let np = self.normal[leg];
            let (rn, beta) = (np.norm(), np.y.atan2(np.x));
            // x(α) = |NP| cos(α + β) = bound.
            let (lo, hi) = self.domain[leg];
            for bound in [lo, hi] {
                if bound.is_finite() && bound.abs() <= rn {
                    let g = (bound / rn).acos();
                    push(g - beta, &mut cand, &mut n);
                    push(-g - beta, &mut cand, &mut n);
                }
            }
            // |R(α) NP − c|² = |NP|² + |c|² − 2 |c||NP| cos(α + β − γ) = r².
            let c = self.coxa[leg];
            let (rc, gamma) = (c.norm(), c.y.atan2(c.x));
            for r in [self.c.reach_min, self.c.reach_max] {
                let k = (rn * rn + rc * rc - r * r) / (2.0 * rn * rc);
                if rn > 0.0 && rc > 0.0 && k.abs() <= 1.0 {
                    let g = k.acos();
                    push(g - beta + gamma, &mut cand, &mut n);
                    push(-g - beta + gamma, &mut cand, &mut n);
                }
            }
        }
        let cand = &mut cand[..n];
        cand.sort_unstable_by(|a, b| b.total_cmp(a));
        let sign = cmd.rotation.signum();
        for &t in cand.iter() {
            match self.violation(&GaitCommand {
                rotation: sign * t,
                ..*cmd
            }) {
                None => return Some(t),
                Some(Reason::JointLimit { .. }) => return None,
                Some(_) => {}
            }
        }
        Some(0.0)
    }

    /// Numeric: the largest x ∈ [0, max] with the command feasible, by a scan from `max`
    /// downwards (64 steps) and bisection between the first feasible and the last infeasible.
    fn largest_numeric(
        &self,
        cmd: &GaitCommand,
        set: impl Fn(&mut GaitCommand, f64),
        max: f64,
    ) -> f64 {
        let feasible = |x: f64| {
            let mut c = *cmd;
            set(&mut c, x);
            self.violation(&c).is_none()
        };
        const SCAN: usize = 64;
        let mut bad = max;
        let mut good = None;
        for k in 1..=SCAN {
            let x = max * (1.0 - k as f64 / SCAN as f64);
            if feasible(x) {
                good = Some(x);
                break;
            }
            bad = x;
        }
        let Some(mut good) = good else { return 0.0 };
        for _ in 0..60 {
            let mid = 0.5 * (good + bad);
            if feasible(mid) {
                good = mid;
            } else {
                bad = mid;
            }
        }
        good
    }
}

/// Wrap an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * std::f64::consts::PI);
    if w > std::f64::consts::PI {
        w - 2.0 * std::f64::consts::PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// The side-by-side check passes only extreme positions that the one-by-one check
        /// passes too: over commands from a standstill to far beyond the reach, at heights
        /// from low to high.
        #[test]
        fn the_side_by_side_check_agrees_with_the_one_by_one(
            v in 0.0f64..0.08,
            phi in -4.0f64..4.0,
            theta in -0.4f64..0.4,
            height in 0.12f64..0.17,
            domain_x in 0.0f64..0.15,
            reach in (0.0f64..0.12, 0.1f64..0.2),
        ) {
            // Bounds that bind near the normal positions too (the seed's do not: there the
            // joint limits' disk is inside them).
            let c = Constraints {
                domain_x,
                reach_min: reach.0,
                reach_max: reach.1,
                ..Constraints::default()
            };
            let g = LegGeometry::new(&Robot::seed(), height, c);
            let cmd = GaitCommand { step_length: v, direction: phi, rotation: theta };
            let ext = extremes(g.normal(), &cmd);
            if g.plainly_feasible(&ext) {
                prop_assert_eq!(g.violation_in_order(&ext), None);
            }
        }
    }

    #[test]
    fn the_side_by_side_check_passes_a_walking_stride() {
        let g = LegGeometry::new(
            &Robot::seed(),
            Robot::seed().standing_height,
            Constraints::default(),
        );
        let ext = extremes(g.normal(), &GaitCommand::forward(0.05));
        assert!(g.plainly_feasible(&ext));
        assert_eq!(g.violation_in_order(&ext), None);
        // Most of the strides a walk asks for pass side by side (so the proptest above
        // compares something): every direction, lengths to 5 cm, turns to ±0.2 rad.
        let mut plain = 0;
        for k in 0..400 {
            let t = k as f64;
            let cmd = GaitCommand {
                step_length: 0.05 * (t * 0.37).fract(),
                direction: std::f64::consts::TAU * (t * 0.61).fract(),
                rotation: 0.4 * ((t * 0.29).fract() - 0.5),
            };
            let ext = extremes(g.normal(), &cmd);
            if g.plainly_feasible(&ext) {
                plain += 1;
                assert_eq!(g.violation_in_order(&ext), None, "{cmd:?}");
            }
        }
        assert!(plain > 200, "{plain} of 400 strides passed side by side");
        let far = extremes(g.normal(), &GaitCommand::forward(0.3));
        assert!(!g.plainly_feasible(&far));
        assert!(g.violation_in_order(&far).is_some());
        // Just outside a domain, within the joint limits' disk: a middle foot 5 mm past
        // x = 0.02, a front one 12 mm short of x = 0.15.
        for domain_x in [0.02, 0.15] {
            let c = Constraints {
                domain_x,
                ..Constraints::default()
            };
            let g = LegGeometry::new(&Robot::seed(), Robot::seed().standing_height, c);
            assert!(!g.plainly_feasible(&ext), "domain {domain_x}");
            assert!(
                matches!(g.violation_in_order(&ext), Some(Reason::Domain { .. })),
                "domain {domain_x}"
            );
        }
    }

    /// The proptest's bounds, swept in a fixed sequence: the side-by-side check passes a fair
    /// share of the cases (so the proptest compares something) and refuses others, and every
    /// case it passes the one-by-one check passes too.
    #[test]
    fn the_side_by_side_check_passes_often_under_binding_bounds() {
        let robot = Robot::seed();
        let (mut plain, n) = (0, 600);
        for k in 0..n {
            let u = |a: f64| (k as f64 * a).fract();
            let c = Constraints {
                domain_x: 0.15 * u(0.618_034),
                reach_min: 0.12 * u(0.414_214),
                reach_max: 0.1 + 0.1 * u(0.732_051),
                ..Constraints::default()
            };
            let g = LegGeometry::new(&robot, 0.12 + 0.05 * u(0.236_068), c);
            let cmd = GaitCommand {
                step_length: 0.08 * u(0.302_776),
                direction: 8.0 * (u(0.645_751) - 0.5),
                rotation: 0.8 * (u(0.162_278) - 0.5),
            };
            let ext = extremes(g.normal(), &cmd);
            if g.plainly_feasible(&ext) {
                plain += 1;
                assert_eq!(g.violation_in_order(&ext), None, "{c:?} {cmd:?}");
            }
        }
        assert!(
            plain * 10 >= n && plain < n,
            "{plain} of {n} passed side by side"
        );
    }
}
