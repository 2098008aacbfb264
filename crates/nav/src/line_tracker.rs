//! The line-tracking controller (seed ch. 20, Figs. 20.1–20.2): two PI loops from the line's
//! goal points on the floor to the gait parameters.
//!
//! Inputs, body frame, m: P1, the near goal point (where the line enters the camera's view
//! nearest the robot) and P2, the far goal point. Error signals (§20.1):
//!
//! * Ω_error: the angle from the robot's tip to P2, measured from the direction of P2 to the
//!   body's x axis, i.e. Ω_error = −atan2(y2, x2 − x_tip). The seed does not state the sign;
//!   this is the one with which its negative C_PΩ turns the robot towards P2 (θ is positive to
//!   the left).
//! * D_error: the lateral offset of P1, D_error = y1 (positive left), so that the positive C_ID
//!   walks the robot towards the line.
//!
//! Laws (eqs. 20.1, 20.2): θ = C_PΩ Ω_error + C_IΩ ∫Ω_error dt (rad per step),
//! φ = C_PD D_error + C_ID ∫D_error dt (rad); v stays at the nominal step length (§20.1: the
//! constraint solver changes v first, so v is no control signal).
//!
//! C_PD is garbled in the seed ("v16", eq. 20.5). It is tuned here to 3.0 rad/m on a kinematic
//! walking model (the one in `tests/line_tracker.rs`: 0.10 m per cycle, cycles of 0.42–1.5 s,
//! commands held for a whole step, vision at 11 Hz with 0–0.3 s latency, the camera's floor
//! footprint 0.18–0.48 m ahead and ±0.13 m wide). Every value from 2 to 5 meets the seed's
//! scenarios there (30° off and 0.10 m beside, and parallel 0.05 m beside: within 0.01 m and
//! 2° after at most 0.7 m, overshoot below 0.01 m); 0 to 1.6 converge too but more slowly and
//! with up to 0.02 m overshoot, 8 starts to overshoot again. 3.0 sits in the middle of the good
//! range; it walks 17° sideways at 0.10 m offset.
//!
//! Anti-windup: an integrator only integrates while its output is unsaturated or the error
//! drives the output back from its limit (conditional integration), and its contribution alone
//! is bounded by the output limit.

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Gains, limits and geometry of the line tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineTrackerConfig {
    /// C_PΩ, rad per step per rad (eq. 20.3).
    pub c_p_omega: f64,
    /// C_IΩ, rad per step per rad·s (eq. 20.4).
    pub c_i_omega: f64,
    /// C_PD, rad per m (eq. 20.5, tuned; see the module documentation).
    pub c_p_d: f64,
    /// C_ID, rad per m·s (eq. 20.6).
    pub c_i_d: f64,
    /// x of the robot's tip in the body frame, m (the point Ω_error is measured from).
    pub tip_x_m: f64,
    /// v: step length while tracking, m per gait cycle.
    pub step_length_m: f64,
    /// Limit of |θ|, rad per step.
    pub max_rotation_rad: f64,
    /// Limit of |φ|, rad.
    pub max_direction_rad: f64,
}

impl Default for LineTrackerConfig {
    /// The seed's gains (eqs. 20.3–20.6, C_PD tuned). v = 0.10 m per cycle is the seed's tripod
    /// walk (App. G.2.4). The limits keep the tripod's feet well inside their reach and domain
    /// constraints (§18) at that v: θ = 0.2 rad per step moves the front feet (0.19 m from the
    /// body centre) by 0.04 m, and φ = 0.6 rad (34°) keeps the stroke mostly fore–aft, so
    /// the constraint solver rarely has to lower v. Match them to the gait configuration in use.
    fn default() -> Self {
        Self {
            c_p_omega: -0.35,
            c_i_omega: -0.01,
            c_p_d: 3.0,
            c_i_d: 0.3,
            tip_x_m: 0.10,
            step_length_m: 0.10,
            max_rotation_rad: 0.2,
            max_direction_rad: 0.6,
        }
    }
}

/// A line-tracker configuration that cannot work.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("line tracker: `{key}`: expected {expected}, found {found}")]
pub struct TrackerConfigError {
    pub key: &'static str,
    pub expected: &'static str,
    pub found: f64,
}

impl LineTrackerConfig {
    pub fn validate(&self) -> Result<(), TrackerConfigError> {
        let finite = [
            ("c_p_omega", self.c_p_omega),
            ("c_i_omega", self.c_i_omega),
            ("c_p_d", self.c_p_d),
            ("c_i_d", self.c_i_d),
            ("tip_x_m", self.tip_x_m),
        ];
        for (key, v) in finite {
            if !v.is_finite() {
                return Err(TrackerConfigError {
                    key,
                    expected: "a finite number",
                    found: v,
                });
            }
        }
        let positive = [
            ("step_length_m", self.step_length_m),
            ("max_rotation_rad", self.max_rotation_rad),
            ("max_direction_rad", self.max_direction_rad),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TrackerConfigError {
                    key,
                    expected: "a finite value ≥ 0",
                    found: v,
                });
            }
        }
        if self.max_direction_rad > std::f64::consts::PI {
            return Err(TrackerConfigError {
                key: "max_direction_rad",
                expected: "at most π",
                found: self.max_direction_rad,
            });
        }
        Ok(())
    }
}

/// One PI loop with output limit and conditional-integration anti-windup.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Pi {
    integral: f64,
}

impl Pi {
    fn step(&mut self, kp: f64, ki: f64, limit: f64, error: f64, dt: f64) -> f64 {
        let candidate = self.integral + error * dt;
        let unsaturated = kp * error + ki * candidate;
        // Integrate unless the output is at its limit and the error pushes it further out.
        if unsaturated.abs() <= limit || unsaturated * ki * error < 0.0 {
            self.integral = candidate;
        }
        if ki != 0.0 {
            let bound = limit / ki.abs();
            self.integral = self.integral.clamp(-bound, bound);
        }
        (kp * error + ki * self.integral).clamp(-limit, limit)
    }
}

/// The line tracker's error signals for a pair of goal points.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingErrors {
    /// Ω_error, rad.
    pub omega: f64,
    /// D_error, m.
    pub d: f64,
}

/// The two-PI-loop line tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct LineTracker {
    cfg: LineTrackerConfig,
    omega: Pi,
    d: Pi,
}

impl LineTracker {
    pub fn new(cfg: LineTrackerConfig) -> Result<Self, TrackerConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            omega: Pi::default(),
            d: Pi::default(),
        })
    }

    pub fn config(&self) -> &LineTrackerConfig {
        &self.cfg
    }

    /// Forget the integrators (when tracking starts anew).
    pub fn reset(&mut self) {
        self.omega = Pi::default();
        self.d = Pi::default();
    }

    /// The error signals of §20.1 for a near point `near` (P1) and a far point `far` (P2).
    pub fn errors(&self, near: Vector2<f64>, far: Vector2<f64>) -> TrackingErrors {
        TrackingErrors {
            omega: -(far.y).atan2(far.x - self.cfg.tip_x_m),
            d: near.y,
        }
    }

    /// One control step: goal points in the body frame (m), `dt` since the last step (s).
    /// Non-finite inputs or a negative `dt` give [`GaitCommand::STOP`] and leave the
    /// integrators as they were.
    pub fn step(&mut self, near: Vector2<f64>, far: Vector2<f64>, dt: f64) -> GaitCommand {
        let finite = near.iter().chain(far.iter()).all(|v| v.is_finite());
        if !(finite && dt.is_finite() && dt >= 0.0) {
            return GaitCommand::STOP;
        }
        let e = self.errors(near, far);
        let c = &self.cfg;
        let rotation = self
            .omega
            .step(c.c_p_omega, c.c_i_omega, c.max_rotation_rad, e.omega, dt);
        let direction = self.d.step(c.c_p_d, c.c_i_d, c.max_direction_rad, e.d, dt);
        GaitCommand {
            step_length: c.step_length_m,
            direction,
            rotation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tracker() -> LineTracker {
        LineTracker::new(LineTrackerConfig::default()).unwrap()
    }

    #[test]
    fn on_the_line_walks_straight() {
        let mut t = tracker();
        let c = t.step(Vector2::new(0.18, 0.0), Vector2::new(0.48, 0.0), 0.02);
        assert_eq!(c, GaitCommand::forward(0.10));
    }

    #[test]
    fn turns_and_steps_towards_the_line() {
        // Line to the left: P1 and P2 at positive y. θ > 0 (left) and φ > 0 (left).
        let mut t = tracker();
        let c = t.step(Vector2::new(0.18, 0.05), Vector2::new(0.48, 0.08), 0.02);
        assert!(c.rotation > 0.0 && c.direction > 0.0, "{c:?}");
        // θ proportional part: −0.35 · (−atan2(0.08, 0.38)) (the integral adds −0.01·Ω·dt).
        let omega = -(0.08f64).atan2(0.38);
        let expected = -0.35 * omega - 0.01 * omega * 0.02;
        assert!((c.rotation - expected).abs() < 1e-12);
        let expected_phi = 3.0 * 0.05 + 0.3 * 0.05 * 0.02;
        assert!((c.direction - expected_phi).abs() < 1e-12);
    }

    #[test]
    fn outputs_are_limited_and_integrators_do_not_wind_up() {
        let mut t = tracker();
        // Far off to the right for 20 s: both outputs saturate.
        let (near, far) = (Vector2::new(0.18, -0.3), Vector2::new(0.2, -0.5));
        for _ in 0..1000 {
            let c = t.step(near, far, 0.02);
            assert!(c.rotation.abs() <= 0.2 + 1e-12 && c.direction.abs() <= 0.6 + 1e-12);
        }
        // Back on the line: the outputs leave the limits at once (no stored wind-up).
        let c = t.step(Vector2::new(0.18, 0.0), Vector2::new(0.48, 0.0), 0.02);
        assert!(c.rotation.abs() < 0.05 && c.direction.abs() < 0.05, "{c:?}");
    }

    #[test]
    fn bad_inputs_stop_without_panicking() {
        let mut t = tracker();
        let nan = Vector2::new(f64::NAN, 0.0);
        assert_eq!(t.step(nan, Vector2::new(0.4, 0.0), 0.02), GaitCommand::STOP);
        assert_eq!(
            t.step(Vector2::new(0.2, 0.0), Vector2::new(0.4, 0.0), -1.0),
            GaitCommand::STOP
        );
        let bad = LineTrackerConfig {
            max_rotation_rad: -1.0,
            ..Default::default()
        };
        assert_eq!(LineTracker::new(bad).unwrap_err().key, "max_rotation_rad");
    }
}
