//! The gait generator: a command (v, φ, θ) in, six foot targets in the body frame out, at any
//! control rate.
//!
//! Each tick the command is resolved against the constraints, the extreme positions follow
//! from it, and each leg's phase in the pattern decides what its foot does:
//! - **stance**: the foot stays where it is on the ground while the body moves over it — all
//!   stance feet move together by the inverse of the body's commanded motion for the tick
//!   (v per stance phase along φ, θ per stance phase), so a command that changes mid-stance
//!   never makes the feet slide against each other;
//! - **swing**: from where it lifted off to the current AEP in x-y (a cubic Hermite whose end
//!   velocities match the stance feet's, so the foot lifts off and touches down at rest relative
//!   to the floor), and up by the swing profile.
//!
//! Every foot's displacement per tick is capped at `max_foot_speed × dt`, so no command change
//! (a reversal, a turn in place) can ask for a jump the servos cannot follow. A stop command
//! brings every foot back to its normal position over one cycle; then the generator stands still
//! until the next command.

use hexapod_kinematics::nalgebra::{Rotation2, Rotation3, Vector2, Vector3};
use hexapod_kinematics::{BodyPose, GaitCommand, JointAngles, LegId, Robot, SupportPolygon};
use serde::{Deserialize, Serialize};

use crate::constraints::{ConstraintError, Constraints, Extremes, LegGeometry, Limits, Solver};
use crate::pattern::{Pattern, PatternError};
use crate::posture::{BodyOffset, PostureConfig, PostureReport, Stance, scale_to_feasible, solve};
use crate::trajectory::{ProfileError, SwingCurve, SwingProfile, hermite};
use crate::{rotation2, sin_cos};

/// The built-in gait settings (`config/gait.toml`).
pub const DEFAULT_GAIT_TOML: &str = include_str!("../../../config/gait.toml");

/// A pattern by name (`tripod`, `ripple`, `wave`) or as a table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PatternSpec {
    Named(String),
    Table(Pattern),
}

/// Gait settings, SI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GaitConfig {
    pub pattern: PatternSpec,
    /// Duration of one full cycle of the pattern, s.
    pub period_s: f64,
    /// Body height above the ground while walking, m; the robot's standing height if absent.
    pub height_m: Option<f64>,
    /// Largest foot speed the generator asks for, m/s.
    pub max_foot_speed_m_s: f64,
    /// Largest joint speed the generator asks for, rad/s: the servos' loaded speed limit
    /// (SPEC §2: ω_max = 7.1574 − 8.2921 |τ| rad/s, 4.67 rad/s at 0.3 N·m).
    pub max_joint_speed_rad_s: f64,
    /// Largest change of the commanded stride velocity (v along φ, as a vector), m per step per
    /// second: starting, stopping and turning the stride ramp instead of jerking the body (a
    /// step change from standing sets the tripod rocking).
    pub max_step_change_m_per_s: f64,
    /// Largest change of the commanded rotation, rad per step per second.
    pub max_rotation_change_rad_per_s: f64,
    #[serde(default)]
    pub solver: Solver,
    pub swing: SwingProfile,
    #[serde(default)]
    pub constraints: Constraints,
    /// Body posture: rates, margins and the single-leg lift.
    #[serde(default)]
    pub posture: PostureConfig,
}

/// Gait errors.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaitError {
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{file}: `{key}`: {message}")]
    Invalid {
        file: String,
        key: String,
        message: String,
    },
    #[error(transparent)]
    Constraint(#[from] ConstraintError),
    #[error("control period must be finite and > 0 s, found {0}")]
    Period(f64),
    #[error("the normal foot positions are not reachable at the gait's height: {0}")]
    Standing(String),
    #[error("leg {leg} cannot be lifted: {why}")]
    Lift { leg: LegId, why: String },
}

impl GaitConfig {
    /// The built-in settings.
    pub fn default_gait() -> Self {
        Self::parse(DEFAULT_GAIT_TOML, "config/gait.toml")
            .expect("the built-in gait settings are valid")
    }

    /// Parse and validate; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self, GaitError> {
        let cfg: GaitConfig = toml::from_str(text).map_err(|e| GaitError::Parse {
            file: file.to_owned(),
            message: hexapod_kinematics::config::describe_toml_error(text, &e),
        })?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    pub fn validate(&self, file: &str) -> Result<(), GaitError> {
        let invalid = |key: &str, message: String| GaitError::Invalid {
            file: file.to_owned(),
            key: key.to_owned(),
            message,
        };
        self.pattern()
            .map_err(|e: PatternError| invalid("pattern", e.to_string()))?;
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(invalid(
                "period_s",
                format!("expected a cycle period > 0 s, found {}", self.period_s),
            ));
        }
        if let Some(h) = self.height_m
            && !(h.is_finite() && h > 0.0)
        {
            return Err(invalid(
                "height_m",
                format!("expected a height > 0 m, found {h}"),
            ));
        }
        if !(self.max_joint_speed_rad_s.is_finite() && self.max_joint_speed_rad_s > 0.0) {
            return Err(invalid(
                "max_joint_speed_rad_s",
                format!(
                    "expected a speed > 0 rad/s, found {}",
                    self.max_joint_speed_rad_s
                ),
            ));
        }
        for (key, v) in [
            ("max_step_change_m_per_s", self.max_step_change_m_per_s),
            (
                "max_rotation_change_rad_per_s",
                self.max_rotation_change_rad_per_s,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(key, format!("expected a rate > 0, found {v}")));
            }
        }
        if !(self.max_foot_speed_m_s.is_finite() && self.max_foot_speed_m_s > 0.0) {
            return Err(invalid(
                "max_foot_speed_m_s",
                format!(
                    "expected a speed > 0 m/s, found {}",
                    self.max_foot_speed_m_s
                ),
            ));
        }
        self.swing
            .validate()
            .map_err(|e: ProfileError| invalid("swing.heights", e.to_string()))?;
        self.posture
            .validate()
            .map_err(|(key, message)| invalid(key, message))?;
        let c = &self.constraints;
        let checks = [
            ("constraints.reach_min", c.reach_min, c.reach_min >= 0.0),
            (
                "constraints.reach_max",
                c.reach_max,
                c.reach_max > c.reach_min,
            ),
            ("constraints.domain_x", c.domain_x, c.domain_x >= 0.0),
            (
                "constraints.rotation_max",
                c.rotation_max,
                c.rotation_max >= 0.0,
            ),
            (
                "constraints.step_length_max",
                c.step_length_max,
                c.step_length_max >= 0.0,
            ),
        ];
        for (key, value, ok) in checks {
            if !(value.is_finite() && ok) {
                return Err(invalid(key, format!("out of range: {value}")));
            }
        }
        Ok(())
    }

    /// The pattern table.
    pub fn pattern(&self) -> Result<Pattern, PatternError> {
        let p = match &self.pattern {
            PatternSpec::Named(n) => Pattern::named(n)?,
            PatternSpec::Table(p) => *p,
        };
        p.validate()?;
        Ok(p)
    }
}

/// One tick's output.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitOutput {
    /// Foot targets in the body frame, m (L1, L2, L3, R1, R2, R3).
    pub feet: [Vector3<f64>; 6],
    /// Which feet are in the air.
    pub swinging: [bool; 6],
    /// Phase in the pattern's cycle, [0, 1).
    pub phase: f64,
    /// The extreme positions of the granted command (x, y).
    pub aep: [Vector2<f64>; 6],
    pub pep: [Vector2<f64>; 6],
    /// What the constraints did to the command.
    pub limits: Limits,
    /// The joint angles of the foot targets (the generator solves them to keep the joints
    /// within their speed limit).
    pub joints: JointAngles,
    /// Feet held where they were this tick because their target was out of reach.
    pub held: [bool; 6],
    /// True while the generator stands still with every foot at its normal position.
    pub standing: bool,
    /// The body's commanded motion this tick (dead reckoning): displacement in the body frame
    /// at the start of the tick, m, and rotation, rad (positive left).
    pub body_moved: Vector2<f64>,
    pub body_turned: f64,
    /// The body offset the joints were solved for this tick (the feet are given in the neutral
    /// frame; the joints put them there with the body at this offset).
    pub body: BodyOffset,
    /// The posture request and what was granted of it.
    pub posture: PostureReport,
    /// The leg lifted by [`Generator::lift_leg`], while it is up or on its way.
    pub lifted: Option<LegId>,
}

/// A single-leg lift in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Lift {
    leg: LegId,
    /// The body offset that keeps the other five feet's margin (the request plus a shift).
    offset: BodyOffset,
    /// Where the lifted foot goes, neutral frame.
    raised: Vector3<f64>,
    lowering: bool,
}

/// The gait generator's state.
#[derive(Debug, Clone)]
pub struct Generator {
    geometry: LegGeometry,
    pattern: Pattern,
    period: f64,
    swing: SwingCurve,
    max_foot_speed: f64,
    max_joint_speed: f64,
    max_step_change: f64,
    max_rotation_change: f64,
    /// The ramped command (what the stride does now).
    current: GaitCommand,
    solver: Solver,
    phase: f64,
    lift: [Vector3<f64>; 6],
    lift_s: [f64; 6],
    /// The swing profile's height at `lift_s`.
    lift_height: [f64; 6],
    posture: PostureConfig,
    /// The user's body offset request, and the feasible offset the body moves towards.
    body_request: BodyOffset,
    body_target: BodyOffset,
    leg_lift: Option<Lift>,
    pending_pattern: Option<Pattern>,
    /// The last resolution and its extreme positions, reused while the ramped command stays the
    /// same (steady walking).
    resolved: Option<(GaitCommand, Limits, Extremes)>,
    /// The last ramp (from the request, the current command and the tick to the ramped
    /// command) and the last stride heading and turn per tick, reused while their inputs stay
    /// the same: the sines, cosines and arctangent behind them are most of a steady tick's
    /// scalar work.
    ramp: Option<(GaitCommand, GaitCommand, f64, GaitCommand)>,
    motion_trig: Option<(f64, f64, Vector2<f64>, Rotation2<f64>)>,
    /// The last body offset's neutral → body turn (three sines and cosines) by its roll, pitch
    /// and yaw's bits, while they hold.
    to_body: Option<([u64; 3], Rotation3<f64>)>,
    out: GaitOutput,
}

impl Generator {
    /// A generator for `robot`, standing with every foot at its normal position.
    pub fn new(robot: &Robot, cfg: &GaitConfig) -> Result<Self, GaitError> {
        cfg.validate("gait settings")?;
        let pattern = cfg.pattern().map_err(|e| GaitError::Invalid {
            file: "gait settings".into(),
            key: "pattern".into(),
            message: e.to_string(),
        })?;
        let height = cfg.height_m.unwrap_or(robot.standing_height);
        let geometry = LegGeometry::new(robot, height, cfg.constraints);
        let normal = *geometry.normal();
        let feet = normal.map(|p| Vector3::new(p.x, p.y, -height));
        let limits = geometry.resolve(&GaitCommand::STOP, cfg.solver)?;
        let joints = robot
            .ik_body(&feet)
            .map_err(|e| GaitError::Standing(e.to_string()))?;
        let swing = SwingCurve::new(cfg.swing.clone());
        Ok(Self {
            geometry,
            pattern,
            period: cfg.period_s,
            lift_height: [swing.height(0.0); 6],
            swing,
            max_foot_speed: cfg.max_foot_speed_m_s,
            max_joint_speed: cfg.max_joint_speed_rad_s,
            max_step_change: cfg.max_step_change_m_per_s,
            max_rotation_change: cfg.max_rotation_change_rad_per_s,
            current: GaitCommand::STOP,
            solver: cfg.solver,
            phase: 0.0,
            lift: feet,
            lift_s: [0.0; 6],
            posture: cfg.posture,
            body_request: BodyOffset::ZERO,
            body_target: BodyOffset::ZERO,
            leg_lift: None,
            pending_pattern: None,
            resolved: None,
            ramp: None,
            motion_trig: None,
            to_body: None,
            out: GaitOutput {
                feet,
                swinging: [false; 6],
                phase: 0.0,
                aep: normal,
                pep: normal,
                limits,
                joints,
                held: [false; 6],
                standing: true,
                body_moved: Vector2::zeros(),
                body_turned: 0.0,
                body: BodyOffset::ZERO,
                posture: PostureReport::default(),
                lifted: None,
            },
        })
    }

    pub fn geometry(&self) -> &LegGeometry {
        &self.geometry
    }
    pub fn pattern(&self) -> &Pattern {
        &self.pattern
    }
    pub fn output(&self) -> &GaitOutput {
        &self.out
    }
    /// Duration of one cycle, s.
    pub fn period(&self) -> f64 {
        self.period
    }
    /// Replace the swing profile (the trajectory optimizer's knob).
    pub fn set_swing(&mut self, swing: SwingProfile) -> Result<(), ProfileError> {
        swing.validate()?;
        self.swing = SwingCurve::new(swing);
        self.lift_height = self.lift_s.map(|s| self.swing.height(s));
        Ok(())
    }

    /// The posture settings.
    pub fn posture(&self) -> &PostureConfig {
        &self.posture
    }

    /// Request a body offset (neutral frame; applied on top of the gait while walking). The
    /// body moves there at the posture rates; a request beyond the reach, joint or stability
    /// limits of the feet as they are now is scaled back along its ray to the nearest feasible
    /// offset, which is what the report grants. While a leg is lifted the request waits until
    /// the leg is down again.
    pub fn set_body(&mut self, request: BodyOffset) -> PostureReport {
        self.body_request = request;
        if self.leg_lift.is_some() {
            self.out.posture.requested = request;
            return self.out.posture;
        }
        let report = self.feasible(&request);
        self.body_target = report.granted;
        self.out.posture = report;
        report
    }

    fn feasible(&self, request: &BodyOffset) -> PostureReport {
        let o = &self.out;
        let support: [bool; 6] = std::array::from_fn(|k| !o.swinging[k]);
        let stance = Stance {
            feet: &o.feet,
            support: o.standing.then_some(&support),
        };
        let robot = self.geometry.robot();
        match scale_to_feasible(robot, &stance, &BodyOffset::ZERO, request, &self.posture) {
            Some((granted, _, limit)) => PostureReport {
                requested: *request,
                granted,
                limit,
            },
            None => PostureReport {
                requested: *request,
                granted: o.body,
                limit: solve(robot, &stance, &BodyOffset::ZERO, &self.posture).err(),
            },
        }
    }

    /// Switch to another pattern; it takes effect the next time the robot stands with every
    /// foot at its normal position (at once when standing).
    pub fn set_pattern(&mut self, pattern: Pattern) -> Result<(), PatternError> {
        pattern.validate()?;
        self.pending_pattern = Some(pattern);
        Ok(())
    }

    /// Lift one leg (to wave, or to free a stuck foot) while standing, or lower it (`None`).
    /// First the body shifts over the other five feet so that the centre of mass is at least
    /// `posture.lift_margin_m` inside their support polygon with the leg up; then the foot
    /// rises by `posture.lift_height_m` (less when that is out of reach). Lowering reverses
    /// both. Walking commands wait until the leg is down.
    pub fn lift_leg(&mut self, leg: Option<LegId>) -> Result<(), GaitError> {
        let Some(leg) = leg else {
            if let Some(l) = &mut self.leg_lift {
                l.lowering = true;
            }
            return Ok(());
        };
        if let Some(l) = &mut self.leg_lift {
            if l.leg == leg {
                l.lowering = false;
                return Ok(());
            }
            return Err(GaitError::Lift {
                leg,
                why: format!("leg {} is lifted", l.leg),
            });
        }
        if !self.out.standing {
            return Err(GaitError::Lift {
                leg,
                why: "the robot is walking; stop first".into(),
            });
        }
        let (offset, raised) = self.plan_lift(leg)?;
        self.leg_lift = Some(Lift {
            leg,
            offset,
            raised,
            lowering: false,
        });
        self.body_target = offset;
        Ok(())
    }

    /// The body offset and raised foot of a lift of `leg` from standing.
    fn plan_lift(&self, leg: LegId) -> Result<(BodyOffset, Vector3<f64>), GaitError> {
        let robot = self.geometry.robot();
        let k = leg.index();
        let feet = self.out.feet;
        let others: [bool; 6] = std::array::from_fn(|i| i != k);
        let pts: Vec<Vector2<f64>> = (0..6).filter(|&i| i != k).map(|i| feet[i].xy()).collect();
        let polygon = SupportPolygon::from_points(&pts);
        let centre = pts.iter().sum::<Vector2<f64>>() / pts.len() as f64;
        let need = self.posture.lift_margin_m;
        let lift_cfg = PostureConfig {
            min_margin_m: need,
            ..self.posture
        };
        let mut last = String::from("no body shift found");
        for fraction in [1.0, 0.75, 0.5, 0.25] {
            let mut raised_feet = feet;
            raised_feet[k].z += fraction * self.posture.lift_height_m;
            let mut offset = self.body_request;
            for _ in 0..30 {
                let free = Stance {
                    feet: &raised_feet,
                    support: None,
                };
                let q = match solve(robot, &free, &offset, &self.posture) {
                    Ok(q) => q,
                    Err(e) => {
                        last = e.to_string();
                        break;
                    }
                };
                let pose = BodyPose::new(offset.translation, offset.yaw, offset.pitch, offset.roll);
                let com = robot.center_of_mass(&pose, &q).xy();
                let margin = polygon.stability_margin(&com).unwrap_or(f64::NEG_INFINITY);
                if margin >= need {
                    // The shifted body must also stand on all six, and the foot must rise.
                    let up = Stance {
                        feet: &raised_feet,
                        support: Some(&others),
                    };
                    let down = Stance {
                        feet: &feet,
                        support: Some(&[true; 6]),
                    };
                    match solve(robot, &down, &offset, &self.posture)
                        .and_then(|_| solve(robot, &up, &offset, &lift_cfg))
                    {
                        Ok(_) => return Ok((offset, raised_feet[k])),
                        Err(e) => {
                            last = e.to_string();
                            break;
                        }
                    }
                }
                // Shift the body towards the middle of the five feet by the shortfall (the
                // centre of mass follows the body less than one to one: iterate).
                let to_centre = centre - com;
                let dist = to_centre.norm();
                if dist < 1e-9 {
                    last = format!("the best margin over the other five feet is {margin:.4} m");
                    break;
                }
                let step = (need - margin + 0.002).min(dist);
                offset.translation.x += to_centre.x / dist * step;
                offset.translation.y += to_centre.y / dist * step;
            }
        }
        Err(GaitError::Lift { leg, why: last })
    }

    /// Standing: every foot to its normal position (the lifted one to its raised point once
    /// the body is over the other five), the body towards its target; the joints solved for
    /// both and held to the joint speed limit.
    fn stand(&mut self, next_body: BodyOffset, dt: f64) {
        let height = self.geometry.height();
        let normal = *self.geometry.normal();
        let robot = self.geometry.robot();
        let max_move = self.max_foot_speed * dt;
        let max_dq = self.max_joint_speed * dt;
        let o = &mut self.out;
        o.body_moved = Vector2::zeros();
        o.body_turned = 0.0;
        let ground = |k: usize| Vector3::new(normal[k].x, normal[k].y, -height);
        let reached = |a: &BodyOffset, b: &BodyOffset| {
            (a.translation - b.translation).norm() < 1e-6
                && (a.roll - b.roll).abs() < 1e-6
                && (a.pitch - b.pitch).abs() < 1e-6
                && (a.yaw - b.yaw).abs() < 1e-6
        };
        let mut feet = o.feet;
        for (k, foot) in feet.iter_mut().enumerate() {
            let target = match &self.leg_lift {
                Some(l) if l.leg.index() == k && !l.lowering && reached(&o.body, &l.offset) => {
                    l.raised
                }
                _ => ground(k),
            };
            let d = target - *foot;
            *foot += if d.norm() > max_move {
                d * (max_move / d.norm())
            } else {
                d
            };
        }
        let support: [bool; 6] = std::array::from_fn(|k| (feet[k] - ground(k)).norm() < 1e-4);
        let solve_at = |feet: &[Vector3<f64>; 6], body: &BodyOffset| {
            let stance = Stance {
                feet,
                support: Some(&support),
            };
            solve(robot, &stance, body, &self.posture)
        };
        let mut body = next_body;
        let mut solved = solve_at(&feet, &body).or_else(|_| {
            body = o.body;
            solve_at(&feet, &body)
        });
        if let Ok(q) = solved {
            let worst = (0..6)
                .flat_map(|k| (0..3).map(move |j| (k, j)))
                .map(|(k, j)| (q[k][j] - o.joints[k][j]).abs())
                .fold(0.0, f64::max);
            if worst > max_dq {
                // Joint motion is locally linear in the pose change: scale it down.
                let f = 0.98 * max_dq / worst;
                body = o.body.lerp(&body, f);
                for (k, foot) in feet.iter_mut().enumerate() {
                    *foot = o.feet[k] + (*foot - o.feet[k]) * f;
                }
                solved = solve_at(&feet, &body);
            }
        }
        match solved {
            Ok(q) => {
                o.feet = feet;
                o.joints = q;
                o.body = body;
                o.held = [false; 6];
            }
            Err(_) => o.held = [true; 6],
        }
        o.swinging = std::array::from_fn(|k| !support[k]);
        o.lifted = self.leg_lift.map(|l| l.leg);
        if let Some(l) = self.leg_lift
            && l.lowering
            && (o.feet[l.leg.index()] - ground(l.leg.index())).norm() < 1e-9
        {
            // Down: the body returns to the user's request.
            self.leg_lift = None;
            o.lifted = None;
            let report = self.feasible(&self.body_request);
            self.body_target = report.granted;
            self.out.posture = report;
        }
        let o = &mut self.out;
        o.standing = self.leg_lift.is_none()
            && o.feet
                .iter()
                .enumerate()
                .all(|(k, f)| (f - ground(k)).norm() < 1e-4);
        if o.standing
            && let Some(p) = self.pending_pattern.take()
        {
            self.pattern = p;
            self.phase = 0.0;
            o.phase = 0.0;
        }
    }

    /// The stride ramped from the current command towards `cmd` over a tick of `dt`: its
    /// velocity vector and its rotation, each by at most its rate of change.
    fn ramped(&self, cmd: &GaitCommand, dt: f64) -> GaitCommand {
        let ([s0, s1], [c0, c1]) = sin_cos(&[self.current.direction, cmd.direction]);
        let now = Vector2::new(c0, s0) * self.current.step_length;
        let want = Vector2::new(c1, s1) * cmd.step_length;
        let delta = want - now;
        let max = self.max_step_change * dt;
        let next = if delta.norm() > max {
            now + delta * (max / delta.norm())
        } else {
            want
        };
        let max_turn = self.max_rotation_change * dt;
        let rotation = self.current.rotation
            + (cmd.rotation - self.current.rotation).clamp(-max_turn, max_turn);
        GaitCommand {
            step_length: next.norm(),
            // Keep the requested direction while the stride is (nearly) zero.
            direction: if next.norm() > 1e-9 {
                next.y.atan2(next.x)
            } else {
                cmd.direction
            },
            rotation,
        }
    }

    /// Advance by `dt` s under `cmd`.
    ///
    /// On a CPU with AVX2 the tick runs a build of itself for that instruction set (the same
    /// operations in every lane, so the same bits: tested).
    pub fn step(&mut self, cmd: &GaitCommand, dt: f64) -> Result<&GaitOutput, GaitError> {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.step_avx2(cmd, dt) };
        }
        // SAFETY: `AVX2` is false: no condition.
        unsafe { self.step_with::<false>(cmd, dt) }
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn step_avx2(&mut self, cmd: &GaitCommand, dt: f64) -> Result<&GaitOutput, GaitError> {
        // SAFETY: this build runs only where the CPU has AVX2 (its `target_feature`).
        unsafe { self.step_with::<true>(cmd, dt) }
    }

    /// The tick; with `AVX2` the six-leg inverse kinematics runs in AVX registers (fast only
    /// from [`Generator::step_avx2`], built for AVX2).
    ///
    /// # Safety
    /// With `AVX2` set, the CPU has AVX2; with it clear, none.
    #[inline(always)]
    unsafe fn step_with<const AVX2: bool>(
        &mut self,
        cmd: &GaitCommand,
        dt: f64,
    ) -> Result<&GaitOutput, GaitError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(GaitError::Period(dt));
        }
        if !cmd.is_finite() {
            return Err(ConstraintError::NotFinite(*cmd).into());
        }
        let requested = *cmd;
        // A lifted leg: walking waits until it is down.
        let cmd = if self.leg_lift.is_some() {
            &GaitCommand::STOP
        } else {
            cmd
        };
        let next_body = self.out.body.approach(
            &self.body_target,
            self.posture.max_speed_m_s * dt,
            self.posture.max_rate_rad_s * dt,
        );
        let ramped = match self.ramp {
            Some((c, now, t, r)) if c == *cmd && now == self.current && t == dt => r,
            _ => {
                let r = self.ramped(cmd, dt);
                self.ramp = Some((*cmd, self.current, dt, r));
                r
            }
        };
        let (mut limits, ext) = match self.resolved {
            Some((c, l, ext)) if c == ramped => (l, ext),
            _ => {
                let (l, ext) = self.geometry.resolve_with_extremes(&ramped, self.solver)?;
                self.resolved = Some((ramped, l, ext));
                (l, ext)
            }
        };
        limits.requested = requested;
        self.current = limits.granted;
        let g = limits.granted;
        let height = self.geometry.height();
        let normal = *self.geometry.normal();
        let at_rest = g.step_length == 0.0 && g.rotation == 0.0;
        let o = &mut self.out;
        o.limits = limits;
        for (leg, [aep, pep]) in ext.iter().enumerate() {
            o.aep[leg] = *aep;
            o.pep[leg] = *pep;
        }
        // Every foot on the ground at its normal position (a swing that has only just begun is
        // still on the ground): stand still, with no leg in the air, until the next command.
        let settled = o
            .feet
            .iter()
            .zip(&normal)
            .all(|(f, n)| (f.xy() - n).norm() < 1e-4 && (f.z + height).abs() < 1e-4);
        if (at_rest && settled) || self.leg_lift.is_some() {
            if self.leg_lift.is_none() && next_body == o.body && self.pending_pattern.is_none() {
                o.standing = true;
                o.swinging = [false; 6];
                o.body_moved = Vector2::zeros();
                o.body_turned = 0.0;
                return Ok(&self.out);
            }
            self.stand(next_body, dt);
            return Ok(&self.out);
        }
        o.standing = false;
        // Walking: the body offset moves on while the feet it is solved for stay reachable.
        let robot = self.geometry.robot();
        let free = Stance {
            feet: &o.feet,
            support: None,
        };
        // (An unchanged offset needs no check: a foot it cannot reach is held below.)
        if next_body != o.body {
            if solve(robot, &free, &next_body, &self.posture).is_ok() {
                o.body = next_body;
            } else if solve(robot, &free, &o.body, &self.posture).is_err() {
                o.body = scale_to_feasible(robot, &free, &BodyOffset::ZERO, &o.body, &self.posture)
                    .map_or(BodyOffset::ZERO, |(b, _, _)| b);
            }
        }
        let body = o.body;
        let angles = [body.roll, body.pitch, body.yaw].map(f64::to_bits);
        let to_body = match self.to_body {
            Some((a, r)) if a == angles => r,
            _ => {
                let r = body.rotation().inverse();
                self.to_body = Some((angles, r));
                r
            }
        };
        let beta = self.pattern.duty;
        let next = crate::pattern::fraction(self.phase + dt / self.period);
        // The body's commanded motion this tick: v and θ per stance phase.
        let stance_s = beta * self.period;
        let turn_angle = -g.rotation * dt / stance_s;
        let (heading, turn) = match self.motion_trig {
            Some((phi, a, h, r)) if phi == g.direction && a == turn_angle => (h, r),
            _ => {
                let ([sh, st], [ch, ct]) = sin_cos(&[g.direction, turn_angle]);
                let h = Vector2::new(ch, sh);
                let r = rotation2(st, ct);
                self.motion_trig = Some((g.direction, turn_angle, h, r));
                (h, r)
            }
        };
        let d = heading * (g.step_length * dt / stance_s);
        o.body_moved = d;
        o.body_turned = g.rotation * dt / stance_s;
        let omega = g.rotation / stance_s;
        let max_move = self.max_foot_speed * dt;
        // Each leg's target, the step towards it capped in Cartesian space, then the six
        // first tries of the inverse kinematics at once.
        let mut steps = [Vector3::zeros(); 6];
        let mut swings = [false; 6];
        for leg in 0..6 {
            let p = self.pattern.leg_phase(leg, next);
            let foot = o.feet[leg];
            // Stopping: a foot already down at its normal position does not step in place.
            let home = (foot.xy() - normal[leg]).norm() < 1e-4 && (foot.z + height).abs() < 1e-4;
            let swinging = p >= beta && !(at_rest && home && !o.swinging[leg]);
            let target = if swinging {
                let s = (p - beta) / (1.0 - beta);
                if !o.swinging[leg] {
                    self.lift[leg] = foot;
                    self.lift_s[leg] = s;
                    self.lift_height[leg] = self.swing.height(s);
                }
                // Progress from where this swing began (mid-swing at start-up included).
                let s0 = self.lift_s[leg];
                let u = if s0 < 1.0 {
                    ((s - s0) / (1.0 - s0)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let lift = self.lift[leg].xy();
                // A cubic Hermite from lift-off to the AEP whose end tangents are the stance
                // feet's velocity: the foot leaves and meets the ground at rest relative to the
                // floor, so it neither shoves nor scuffs.
                let t_swing = (1.0 - beta) * self.period * (1.0 - s0);
                let ground =
                    |p: Vector2<f64>| (-d / dt - Vector2::new(-p.y, p.x) * omega) * t_swing;
                let xy = hermite(u, lift, ext[leg][0], ground(lift), ground(ext[leg][0]));
                // A swing that began mid-profile (at start-up) began on the ground: fade the
                // difference out over the swing.
                let lift_h = self.lift_height[leg] * (1.0 - u);
                let z = -height + (self.swing.height(s) - lift_h).max(0.0);
                Vector3::new(xy.x, xy.y, z)
            } else {
                let xy = turn * (foot.xy() - d);
                Vector3::new(xy.x, xy.y, -height)
            };
            let delta = target - foot;
            let n = delta.norm();
            steps[leg] = if n > max_move {
                delta * (max_move / n)
            } else {
                delta
            };
            swings[leg] = swinging;
        }
        let tries: [Vector3<f64>; 6] =
            std::array::from_fn(|leg| to_body * (o.feet[leg] + steps[leg] - body.translation));
        #[cfg(target_arch = "x86_64")]
        let first = if AVX2 {
            // SAFETY: with `AVX2` the CPU has AVX2 (this function's condition).
            unsafe { robot.ik_body_first_avx2(&tries) }
        } else {
            robot.ik_body_first(&tries)
        };
        #[cfg(not(target_arch = "x86_64"))]
        let first = robot.ik_body_first(&tries);
        for leg in 0..6 {
            let foot = o.feet[leg];
            let mut step = steps[leg];
            // No jump the servos cannot follow, joint by joint: the step is scaled back until
            // every joint is within its limit.
            let id = LegId::ALL[leg];
            let model = robot.leg(id);
            let q0 = o.joints[leg];
            let max_dq = self.max_joint_speed * dt;
            let mut solved = None;
            for attempt in 0..8 {
                // The lanes' answer (the six legs' first tries at once, a retry in its leg's
                // lane alone), the full search where they have none.
                let (target, lanes) = if attempt == 0 {
                    (tries[leg], first[leg])
                } else {
                    let target = to_body * (foot + step - body.translation);
                    #[cfg(target_arch = "x86_64")]
                    let lanes = if AVX2 {
                        // SAFETY: as for the six above.
                        unsafe { robot.ik_body_first_one_avx2(id, &target) }
                    } else {
                        robot.ik_body_first_one(id, &target)
                    };
                    #[cfg(not(target_arch = "x86_64"))]
                    let lanes = robot.ik_body_first_one(id, &target);
                    (target, lanes)
                };
                let ik = match lanes {
                    Some(q) => Ok(q),
                    None => model.ik_leg_search(&model.to_leg_frame(&target)),
                };
                match ik {
                    Ok(q) => {
                        let worst = (0..3).map(|j| (q[j] - q0[j]).abs()).fold(0.0, f64::max);
                        if worst <= max_dq * (1.0 + 1e-9) {
                            solved = Some(q);
                            break;
                        }
                        // Joint motion is locally linear in the foot step: scale it down.
                        step *= 0.98 * max_dq / worst;
                    }
                    Err(_) => step *= 0.5,
                }
            }
            match solved {
                Some(q) => {
                    o.feet[leg] = foot + step;
                    o.joints[leg] = q;
                    o.held[leg] = false;
                }
                None => o.held[leg] = true,
            }
            o.swinging[leg] = swings[leg];
        }
        self.phase = next;
        o.phase = next;
        Ok(&self.out)
    }
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;

    /// The AVX2 build of the tick and the baseline build give the same output (Debug prints
    /// each number's shortest round-trip digits, so equal text is equal bits), under a command
    /// that changes every tick, turns, reverses and stops.
    #[test]
    fn both_builds_of_the_tick_give_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("this CPU has no AVX2: only the baseline build of the tick runs here");
            return;
        }
        let robot = Robot::seed();
        let cfg = GaitConfig::default_gait();
        let mut a = Generator::new(&robot, &cfg).unwrap();
        let mut b = Generator::new(&robot, &cfg).unwrap();
        for k in 0..1500 {
            let t = k as f64 * 0.02;
            // The body leans and shifts now and then (the posture's turn and its reuse).
            if k % 300 == 100 {
                let lean = BodyOffset {
                    translation: Vector3::new(0.01, -0.005, 0.005),
                    roll: 0.05,
                    pitch: -0.04,
                    yaw: 0.03,
                };
                let request = if k % 600 == 100 {
                    lean
                } else {
                    BodyOffset::ZERO
                };
                a.set_body(request);
                b.set_body(request);
            }
            let cmd = if k % 500 > 450 {
                GaitCommand::STOP
            } else {
                GaitCommand {
                    step_length: 0.06 * (0.3 * t).sin(),
                    direction: 0.8 * (0.11 * t).cos(),
                    rotation: 0.08 * (0.07 * t).sin(),
                }
            };
            // SAFETY: `AVX2` is false: no condition.
            let oa = format!("{:?}", unsafe { a.step_with::<false>(&cmd, 0.02) }.unwrap());
            // SAFETY: the CPU has AVX2, checked above.
            let ob = format!("{:?}", unsafe { b.step_avx2(&cmd, 0.02) }.unwrap());
            assert_eq!(oa, ob, "tick {k}");
        }
    }
}
