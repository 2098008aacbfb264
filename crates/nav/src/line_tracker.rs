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
//!
//! # On the tape under the body
//!
//! The seed's errors are measured where the tape crosses the image's border. On a 0.5 m radius
//! curve that misleads both loops: P2 comes round the corner 0.3–0.6 m ahead, so the Ω loop
//! turns the body early; and with the body on the arc P1 lies κx₁²/2 inside it, so the D loop
//! steps inwards. The two loops settle with the body 0.033 m inside the curve (the seed's
//! scenario 30° off and 0.10 m beside, at 0.06 m strides), beyond the 0.02 m allowed.
//!
//! So once the robot has walked onto tape it saw, the loops steer by the tape under the body:
//! [`crate::LineView`] keeps the near goal points of the last frames, carried along with the
//! body's dead-reckoned motion (a trail from 0.15 m behind the body to where the tape enters the
//! view), and [`TapeEstimate::fit`] fits a parabola to it. [`LineTracker::step_on_tape`] then
//! uses the same two PI loops and gains, with Ω_error = −(the tape's direction abeam of the body
//! centre) and D_error = the tape's offset there, and adds to θ the rotation per step that walks
//! the tape's curvature at the commanded stride. On an arc with the body on it and along it,
//! both errors are zero and θ = v κ. Measured on the thesis model (`tests/line_tracking.rs`):
//! the 30°-off curve is held within 0.0074 m (was 0.033 m), and all four of the seed's
//! scenarios settle within 0.01 m and 2° after at most 2.02 m with at most 0.013 m overshoot,
//! at 0.06 m strides and 2 ms steps and, on the curve, at the main job's 0.05 m and 0.5 ms.
//! The trail needs 0.06 m of span, so the seed's law still steers when tracking starts, after a
//! crossroad (whose near goal may lie on any branch, so a crossroad in view clears the trail),
//! and whenever the trail is not one smooth tape (RMS residual above 4 mm, or curvature beyond
//! 3 /m: the course's sharpest curve is 2 /m).

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::{Matrix3, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::motion::LinePoints;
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

/// The tape under the body, from the floor points where the line entered the view over the
/// last steps (see [`crate::LineView`]): what the two loops steer by once the body has walked
/// onto a stretch of tape it has seen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TapeEstimate {
    /// Distance from the body centre to the tape, m, positive when the tape is to the left.
    pub offset_m: f64,
    /// The tape's direction abeam of the body centre against the body's x axis, rad (positive:
    /// the tape turns away to the left).
    pub heading_rad: f64,
    /// The tape's curvature there, 1/m (positive: it bends to the left).
    pub curvature_per_m: f64,
}

impl TapeEstimate {
    /// Least-squares fit of a parabola to tape points (body frame, m), in the frame of their
    /// chord from `points[0]` to the last point: y′ = a + b x′ + c x′². `None` when the points
    /// span less than `min_span_m` along the chord, stray from the parabola by more than
    /// `max_rms_m` (root mean square), bend more sharply than `max_curvature_per_m`, or the fit
    /// is not finite.
    pub fn fit(
        points: &[Vector2<f64>],
        min_span_m: f64,
        max_rms_m: f64,
        max_curvature_per_m: f64,
    ) -> Option<Self> {
        let (first, last) = (*points.first()?, *points.last()?);
        let chord = last - first;
        let span = chord.norm();
        if !(span >= min_span_m && span > 0.0) {
            return None;
        }
        let (cos, sin) = (chord.x / span, chord.y / span);
        let local = |p: &Vector2<f64>| Vector2::new(cos * p.x + sin * p.y, -sin * p.x + cos * p.y);
        // Normal equations in x′ about the body centre's x′ (= 0: the body is the origin).
        let mut m = Matrix3::zeros();
        let mut r = Vector3::zeros();
        for p in points {
            let q = local(p);
            let v = Vector3::new(1.0, q.x, q.x * q.x);
            m += v * v.transpose();
            r += v * q.y;
        }
        // A short trail says little of the curvature: a weak prior pulls c towards 0, as much
        // as one more point at x′ ≈ 0.06 m lying on the fitted line would (a 0.3 % pull on a
        // trail of 0.26 m).
        m[(2, 2)] += 1e-5;
        let [a, b, c] = m.lu().solve(&r)?.into();
        // Not one smooth tape (points of two branches, or dead reckoning gone wrong).
        let square_sum: f64 = points
            .iter()
            .map(|p| {
                let q = local(p);
                (q.y - a - b * q.x - c * q.x * q.x).powi(2)
            })
            .sum();
        if square_sum > points.len() as f64 * max_rms_m * max_rms_m {
            return None;
        }
        let slope = 1.0 + b * b;
        let e = TapeEstimate {
            offset_m: a / slope.sqrt(),
            heading_rad: sin.atan2(cos) + b.atan(),
            curvature_per_m: 2.0 * c / slope.powf(1.5),
        };
        let finite = [e.offset_m, e.heading_rad, e.curvature_per_m]
            .iter()
            .all(|v| v.is_finite());
        (finite && e.curvature_per_m.abs() <= max_curvature_per_m).then_some(e)
    }
}

/// The two-PI-loop line tracker.
#[derive(Debug, Clone, PartialEq)]
pub struct LineTracker {
    cfg: LineTrackerConfig,
    omega: Pi,
    d: Pi,
    /// Curvature fed forward by the last step, 1/m.
    curvature: f64,
}

impl LineTracker {
    pub fn new(cfg: LineTrackerConfig) -> Result<Self, TrackerConfigError> {
        cfg.validate()?;
        Ok(Self {
            cfg,
            omega: Pi::default(),
            d: Pi::default(),
            curvature: 0.0,
        })
    }

    pub fn config(&self) -> &LineTrackerConfig {
        &self.cfg
    }

    /// Forget the integrators (when tracking starts anew).
    pub fn reset(&mut self) {
        self.omega = Pi::default();
        self.d = Pi::default();
        self.curvature = 0.0;
    }

    /// The error signals of §20.1 for a near point `near` (P1) and a far point `far` (P2).
    pub fn errors(&self, near: Vector2<f64>, far: Vector2<f64>) -> TrackingErrors {
        TrackingErrors {
            omega: -(far.y).atan2(far.x - self.cfg.tip_x_m),
            d: near.y,
        }
    }

    /// One control step on what the robot sees of the line: on the tape under the body
    /// ([`LineTracker::step_on_tape`]) once the view has a trail of it, else by the goal
    /// points ([`LineTracker::step`], the seed's law).
    pub fn track(&mut self, line: &LinePoints, dt: f64) -> GaitCommand {
        match &line.tape {
            Some(tape) => self.step_on_tape(tape, dt),
            None => self.step(line.near, line.far, dt),
        }
    }

    /// One control step on the tape under the body ([`TapeEstimate`]): Ω_error is the tape's
    /// direction there and D_error its offset, and θ carries the rotation per step that walks
    /// the tape's curvature at the commanded step length (feed-forward), so that on a curve
    /// neither loop needs an error to follow it. Non-finite inputs give [`GaitCommand::STOP`].
    pub fn step_on_tape(&mut self, tape: &TapeEstimate, dt: f64) -> GaitCommand {
        let finite = [tape.offset_m, tape.heading_rad, tape.curvature_per_m]
            .iter()
            .all(|v| v.is_finite());
        if !(finite && dt.is_finite() && dt >= 0.0) {
            return GaitCommand::STOP;
        }
        let c = &self.cfg;
        let omega = -tape.heading_rad;
        let feed = c.step_length_m * tape.curvature_per_m;
        let rotation = (feed
            + self
                .omega
                .step(c.c_p_omega, c.c_i_omega, c.max_rotation_rad, omega, dt))
        .clamp(-c.max_rotation_rad, c.max_rotation_rad);
        let direction = self
            .d
            .step(c.c_p_d, c.c_i_d, c.max_direction_rad, tape.offset_m, dt);
        self.curvature = tape.curvature_per_m;
        GaitCommand {
            step_length: c.step_length_m,
            direction,
            rotation,
        }
    }

    /// The curvature the last step fed forward into θ, 1/m (0 after [`LineTracker::step`]):
    /// a caller that shortens the step keeps the path's curvature by scaling this part of θ.
    pub fn curvature_feed_forward(&self) -> f64 {
        self.curvature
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
        self.curvature = 0.0;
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

    /// Points of a tape that passes the body centre at `offset` (m, positive left) heading
    /// `heading` (rad) and bends with `curvature` (1/m), from 0.15 m behind the body to the
    /// near edge of the view: an arc (or a line), sampled every 5 mm of arc length.
    fn tape_points(offset: f64, heading: f64, curvature: f64) -> Vec<Vector2<f64>> {
        let (t, n) = (
            Vector2::new(heading.cos(), heading.sin()),
            Vector2::new(-heading.sin(), heading.cos()),
        );
        let abeam = n * offset;
        (0..=52)
            .map(|k| {
                let s = -0.15 + 0.005 * k as f64;
                if curvature == 0.0 {
                    abeam + t * s
                } else {
                    let (r, a) = (1.0 / curvature, s * curvature);
                    abeam + t * (r * a.sin()) + n * (r * (1.0 - a.cos()))
                }
            })
            .collect()
    }

    #[test]
    fn the_tape_fit_recovers_offset_heading_and_curvature() {
        for (offset, heading, curvature) in [
            (0.0, 0.0, 0.0),
            (0.03, -0.2, 0.0),
            (-0.02, 0.1, 2.0),
            (0.01, 0.3, -2.0),
            (0.0, 0.0, 1.0),
        ] {
            let e = TapeEstimate::fit(&tape_points(offset, heading, curvature), 0.06, 0.004, 3.0)
                .expect("a fit");
            // The circle's own offset and heading at the body (its point nearest the body centre
            // is the one abeam, where it runs along `heading`).
            assert!((e.offset_m - offset).abs() < 5e-4, "{e:?} for {offset}");
            assert!(
                (e.heading_rad - heading).abs() < 5e-3,
                "{e:?} for {heading}"
            );
            assert!(
                (e.curvature_per_m - curvature).abs() < 0.05,
                "{e:?} for {curvature}"
            );
        }
    }

    #[test]
    fn the_tape_fit_refuses_what_is_not_one_smooth_tape() {
        // Too short a span.
        let short = &tape_points(0.0, 0.0, 0.0)[..10];
        assert!(TapeEstimate::fit(short, 0.06, 0.004, 3.0).is_none());
        // Two branches: straight, then 40° to the left from the body on.
        let mut branches = tape_points(0.0, 0.0, 0.0);
        for p in branches.iter_mut().filter(|p| p.x > 0.0) {
            *p = Vector2::new(
                p.x * 40f64.to_radians().cos(),
                p.x * 40f64.to_radians().sin(),
            );
        }
        assert!(TapeEstimate::fit(&branches, 0.06, 0.004, 3.0).is_none());
        // Sharper than the course's sharpest curve.
        assert!(TapeEstimate::fit(&tape_points(0.0, 0.0, 5.0), 0.06, 0.004, 3.0).is_none());
        assert!(TapeEstimate::fit(&[], 0.06, 0.004, 3.0).is_none());
    }

    #[test]
    fn on_the_tape_the_tracker_walks_its_curvature() {
        let mut t = tracker();
        let v = t.config().step_length_m;
        // On a 1/m curve, on the tape and along it: the rotation per step that walks the curve,
        // no sideways step.
        let on = TapeEstimate {
            offset_m: 0.0,
            heading_rad: 0.0,
            curvature_per_m: 1.0,
        };
        let c = t.step_on_tape(&on, 0.02);
        assert_eq!(c.rotation, v * 1.0);
        assert_eq!(c.direction, 0.0);
        assert_eq!(c.step_length, v);
        assert_eq!(t.curvature_feed_forward(), 1.0);
        // Tape turning away to the left and lying to the left: turn left and step left.
        let mut t = tracker();
        let off = TapeEstimate {
            offset_m: 0.02,
            heading_rad: 0.1,
            curvature_per_m: 0.0,
        };
        let c = t.step_on_tape(&off, 0.02);
        let expected = 0.35 * 0.1 + 0.01 * 0.1 * 0.02;
        assert!((c.rotation - expected).abs() < 1e-12, "{c:?}");
        assert!((c.direction - (3.0 * 0.02 + 0.3 * 0.02 * 0.02)).abs() < 1e-12);
        // The seed's law feeds nothing forward.
        t.step(Vector2::new(0.18, 0.0), Vector2::new(0.48, 0.0), 0.02);
        assert_eq!(t.curvature_feed_forward(), 0.0);
        // Non-finite estimates stop.
        let bad = TapeEstimate {
            curvature_per_m: f64::NAN,
            ..on
        };
        assert_eq!(t.step_on_tape(&bad, 0.02), GaitCommand::STOP);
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
