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

use hexapod_kinematics::nalgebra::{Rotation2, Vector2, Vector3};
use hexapod_kinematics::{GaitCommand, JointAngles, LegId, Robot};
use serde::{Deserialize, Serialize};

use crate::constraints::{ConstraintError, Constraints, LegGeometry, Limits, Solver, extremes};
use crate::pattern::{Pattern, PatternError};
use crate::trajectory::{ProfileError, SwingProfile, hermite};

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
}

/// The gait generator's state.
#[derive(Debug, Clone)]
pub struct Generator {
    geometry: LegGeometry,
    pattern: Pattern,
    period: f64,
    swing: SwingProfile,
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
        Ok(Self {
            geometry,
            pattern,
            period: cfg.period_s,
            swing: cfg.swing.clone(),
            max_foot_speed: cfg.max_foot_speed_m_s,
            max_joint_speed: cfg.max_joint_speed_rad_s,
            max_step_change: cfg.max_step_change_m_per_s,
            max_rotation_change: cfg.max_rotation_change_rad_per_s,
            current: GaitCommand::STOP,
            solver: cfg.solver,
            phase: 0.0,
            lift: feet,
            lift_s: [0.0; 6],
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
        self.swing = swing;
        Ok(())
    }

    /// Advance by `dt` s under `cmd`.
    pub fn step(&mut self, cmd: &GaitCommand, dt: f64) -> Result<&GaitOutput, GaitError> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(GaitError::Period(dt));
        }
        if !cmd.is_finite() {
            return Err(ConstraintError::NotFinite(*cmd).into());
        }
        // Ramp the stride towards the request: its velocity vector and its rotation.
        let stride =
            |c: &GaitCommand| Vector2::new(c.direction.cos(), c.direction.sin()) * c.step_length;
        let (now, want) = (stride(&self.current), stride(cmd));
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
        let ramped = GaitCommand {
            step_length: next.norm(),
            // Keep the requested direction while the stride is (nearly) zero.
            direction: if next.norm() > 1e-9 {
                next.y.atan2(next.x)
            } else {
                cmd.direction
            },
            rotation,
        };
        let mut limits = self.geometry.resolve(&ramped, self.solver)?;
        limits.requested = *cmd;
        self.current = limits.granted;
        let g = limits.granted;
        let ext = extremes(self.geometry.normal(), &g);
        let height = self.geometry.height();
        let normal = *self.geometry.normal();
        let at_rest = g.step_length == 0.0 && g.rotation == 0.0;
        let o = &mut self.out;
        o.limits = limits;
        o.aep = ext.map(|e| e[0]);
        o.pep = ext.map(|e| e[1]);
        // Every foot on the ground at its normal position (a swing that has only just begun is
        // still on the ground): stand still, with no leg in the air, until the next command.
        let settled = o
            .feet
            .iter()
            .zip(&normal)
            .all(|(f, n)| (f.xy() - n).norm() < 1e-4 && (f.z + height).abs() < 1e-4);
        if at_rest && settled {
            o.standing = true;
            o.swinging = [false; 6];
            o.body_moved = Vector2::zeros();
            o.body_turned = 0.0;
            return Ok(&self.out);
        }
        o.standing = false;
        let beta = self.pattern.duty;
        let next = (self.phase + dt / self.period).rem_euclid(1.0);
        // The body's commanded motion this tick: v and θ per stance phase.
        let stance_s = beta * self.period;
        let d =
            Vector2::new(g.direction.cos(), g.direction.sin()) * (g.step_length * dt / stance_s);
        let turn = Rotation2::new(-g.rotation * dt / stance_s);
        o.body_moved = d;
        o.body_turned = g.rotation * dt / stance_s;
        let omega = g.rotation / stance_s;
        let max_move = self.max_foot_speed * dt;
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
                let lift_h = self.swing.height(s0) * (1.0 - u);
                let z = -height + (self.swing.height(s) - lift_h).max(0.0);
                Vector3::new(xy.x, xy.y, z)
            } else {
                let xy = turn * (foot.xy() - d);
                Vector3::new(xy.x, xy.y, -height)
            };
            // Cap the displacement: no jump the servos cannot follow, in Cartesian space and
            // then joint by joint (scaling the step back until every joint is within limit).
            let delta = target - foot;
            let n = delta.norm();
            let mut step = if n > max_move {
                delta * (max_move / n)
            } else {
                delta
            };
            let model = self.geometry.robot().leg(LegId::ALL[leg]);
            let q0 = o.joints[leg];
            let max_dq = self.max_joint_speed * dt;
            let mut solved = None;
            for _ in 0..8 {
                match model.ik_body(&(foot + step)) {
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
            o.swinging[leg] = swinging;
        }
        self.phase = next;
        o.phase = next;
        Ok(&self.out)
    }
}
