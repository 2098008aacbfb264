//! The seed's verification scenarios (App. G) as reusable building blocks: a single leg on a
//! fixed base (G.1) and the scripted open-loop tripod walk (G.2.4).
//!
//! The scripted walk is the seed's verification gait, not the project's gait generator (crate
//! `gait`): fixed tripods, straight strokes, a sine-shaped lift.

use nalgebra::Vector3;

use hexapod_kinematics::{FrameMotion, IkError, JointAngles, LegId, LegMotion, Robot};

use crate::servo::{ServoParams, ServoState};

/// One sample of a fixed-base single-leg run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegSample {
    pub time_s: f64,
    pub angles: [f64; 3],
    pub velocities: [f64; 3],
    /// Foot position in the leg frame {0}.
    pub foot: Vector3<f64>,
    pub foot_velocity: Vector3<f64>,
    pub torques: [f64; 3],
    /// Force the leg exerts on its base, {0}.
    pub base_force: Vector3<f64>,
}

/// App. G.1: one leg on a fixed, upright base in gravity, starting at `start` and commanded to
/// `target` at t = 0, servo model and Newton–Euler loads as in the full model. One sample per
/// step.
pub fn single_leg_step(
    robot: &Robot,
    leg: LegId,
    servo: &ServoParams,
    start: [f64; 3],
    target: [f64; 3],
    dt: f64,
    duration_s: f64,
) -> Vec<LegSample> {
    let model = robot.leg(leg);
    let mut servos = start.map(ServoState::at);
    let mut torques = [0.0; 3];
    let base = FrameMotion::upright_at_rest();
    let n = (duration_s / dt).round() as usize;
    let mut out = Vec::with_capacity(n);
    let servo = servo.at_step(dt);
    for k in 0..n {
        let q = servos.map(|s| s.angle);
        let qd = servos.map(|s| s.velocity);
        let mut qdd = [0.0; 3];
        for j in 0..3 {
            qdd[j] = servos[j].step(&servo, target[j], model.links[j].limits, torques[j]);
        }
        let d = model.newton_euler(&LegMotion { q, qd, qdd }, &base, &Vector3::zeros());
        torques = d.torques;
        out.push(LegSample {
            time_s: k as f64 * dt,
            angles: q,
            velocities: qd,
            foot: model.foot_in_leg(&q),
            foot_velocity: model.foot_velocity(&q, &qd),
            torques: d.torques,
            base_force: d.force_on_base,
        });
    }
    out
}

/// The two tripods of App. G.2.4: {L1, L3, R2} and {R1, R3, L2}.
pub const TRIPOD_A: [LegId; 3] = [LegId::L1, LegId::L3, LegId::R2];
pub const TRIPOD_B: [LegId; 3] = [LegId::R1, LegId::R3, LegId::L2];

/// App. G.2.4's scripted tripod walk, straight ahead.
///
/// `step_length_m` is the stroke, AEP − PEP: each tripod pushes the body that far during its
/// half-cycle stance, so the body advances `2 × step_length_m` per gait period. From standing, the first half cycle moves tripod A through the air from the normal position
/// to its front extreme (AEP) while tripod B pushes to its rear extreme (PEP); after that the
/// tripods alternate full strokes. Feet move in straight lines in x (body frame); the swing
/// lifts the foot by `lift_m` with a sine profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TripodScript {
    pub step_length_m: f64,
    pub period_s: f64,
    pub lift_m: f64,
}

impl Default for TripodScript {
    fn default() -> Self {
        Self {
            step_length_m: 0.05,
            period_s: 1.0,
            lift_m: 0.03,
        }
    }
}

impl TripodScript {
    /// Foot offsets from the normal position (x forward, z up) for a leg of tripod A (`a`) or
    /// B at time t.
    ///
    /// Stance: x falls linearly from +v/2 (AEP) to −v/2 (PEP) over half a cycle. Swing: a cubic
    /// Hermite from PEP to AEP whose end slopes equal the stance slope, so a foot lifts off and
    /// touches down at rest relative to the floor (no scuffing); the lift is
    /// `lift (1 − cos 2πs) / 2`, zero vertical speed at both ends. The start-up half cycle
    /// accelerates from rest the same way.
    fn offset(&self, a: bool, t: f64) -> (f64, f64) {
        let half = self.period_s / 2.0;
        let v = self.step_length_m;
        let lift = |s: f64| self.lift_m * (1.0 - (2.0 * std::f64::consts::PI * s).cos()) / 2.0;
        // Cubic Hermite on s ∈ [0, 1] with end values x0, x1 and end slopes m0, m1.
        let hermite = |s: f64, x0: f64, x1: f64, m0: f64, m1: f64| {
            let (s2, s3) = (s * s, s * s * s);
            (2.0 * s3 - 3.0 * s2 + 1.0) * x0
                + (s3 - 2.0 * s2 + s) * m0
                + (-2.0 * s3 + 3.0 * s2) * x1
                + (s3 - s2) * m1
        };
        if t < half {
            let s = t / half;
            return if a {
                (hermite(s, 0.0, v / 2.0, 0.0, -v), lift(s))
            } else {
                (-v / 2.0 * s * s, 0.0)
            };
        }
        // Steady cycle: phase 0–½ tripod A in stance (AEP → PEP), B in swing; ½–1 swapped.
        let phase = ((t - half) / self.period_s).fract();
        let (stance, s) = if phase < 0.5 {
            (a, phase * 2.0)
        } else {
            (!a, phase * 2.0 - 1.0)
        };
        if stance {
            (v / 2.0 - v * s, 0.0)
        } else {
            (hermite(s, -v / 2.0, v / 2.0, -v, -v), lift(s))
        }
    }

    /// Commanded body speed, m/s: one stroke per half period.
    pub fn speed_m_s(&self) -> f64 {
        2.0 * self.step_length_m / self.period_s
    }

    /// Body-frame foot targets at time t.
    pub fn feet(&self, robot: &Robot, t: f64) -> [Vector3<f64>; 6] {
        std::array::from_fn(|i| {
            let leg = LegId::ALL[i];
            let (dx, dz) = self.offset(TRIPOD_A.contains(&leg), t);
            robot.normal_foot(leg) + Vector3::new(dx, 0.0, dz)
        })
    }

    /// Joint targets at time t.
    pub fn joints(&self, robot: &Robot, t: f64) -> Result<JointAngles, IkError> {
        robot.ik_body(&self.feet(robot, t))
    }
}

/// Body poses standing on the course's tapes, heading along them: `per_edge` poses spread
/// along each taped edge (away from its ends), alternately offset sideways by ±`offset` m and
/// turned by ±`yaw` rad, so the camera sees the tape ahead at varied angles. Deterministic.
pub fn poses_on_tape(
    course: &hexapod_nav::Course,
    height: f64,
    per_edge: usize,
    offset: f64,
    yaw: f64,
) -> Vec<hexapod_kinematics::BodyPose> {
    let mut out = Vec::new();
    for edge in &course.edges {
        let Some(tape) = &edge.tape else { continue };
        let len = tape.length();
        for k in 0..per_edge {
            let s = len * (k as f64 + 0.5) / per_edge as f64;
            let (p, q) = (tape.point_at(s), tape.point_at((s + 0.01).min(len)));
            let d = q - p;
            if d.norm() < 1e-6 {
                continue;
            }
            let heading = d.y.atan2(d.x);
            let sign = if (out.len() % 2) == 0 { 1.0 } else { -1.0 };
            let side = nalgebra::Vector2::new(-d.y, d.x).normalize() * offset * sign;
            out.push(hexapod_kinematics::BodyPose::new(
                Vector3::new(p.x + side.x, p.y + side.y, height),
                heading - yaw * sign,
                0.0,
                0.0,
            ));
        }
    }
    out
}

/// What an open-loop scripted walk did: average speed along x, the largest lateral offset and
/// yaw, and the smallest stability margin over the measured cycles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkReport {
    pub speed_m_s: f64,
    pub lateral_max_m: f64,
    pub yaw_max_rad: f64,
    pub margin_min_m: Option<f64>,
}

/// Walk `script` on any model with its targets sampled every `control_period_s` (held in
/// between, as a servo frame is): half a second standing plus the start-up cycle, then
/// `cycles` measured cycles.
pub fn walk_open_loop(
    sim: &mut dyn crate::Dynamics,
    script: &TripodScript,
    cycles: usize,
    control_period_s: f64,
) -> Result<WalkReport, crate::SimError> {
    let robot = sim.robot().clone();
    let dt = sim.dt_s();
    let per_tick = (control_period_s / dt).round().max(1.0) as usize;
    let ticks = |t: f64| (t / (per_tick as f64 * dt)).round() as usize;
    let warm = ticks(0.5 + script.period_s);
    let measured = ticks(cycles as f64 * script.period_s);
    let mut targets = script.joints(&robot, 0.0)?;
    let mut origin = *sim.state();
    let (mut lateral, mut yaw, mut margin) = (0.0f64, 0.0f64, None::<f64>);
    for tick in 0..warm + measured {
        let t = (tick * per_tick) as f64 * dt;
        // A target the leg cannot reach keeps the last one (the script stays in reach).
        if let Ok(q) = script.joints(&robot, t) {
            targets = q;
        }
        if tick == warm {
            origin = *sim.state();
        }
        for _ in 0..per_tick {
            let s = sim.step(&targets)?;
            if tick >= warm {
                lateral = lateral.max((s.position.y - origin.position.y).abs());
                yaw = yaw.max((s.pose().yaw - origin.pose().yaw).abs());
                if let Some(m) = s.stability_margin() {
                    margin = Some(margin.map_or(m, |v: f64| v.min(m)));
                }
            }
        }
    }
    let s = sim.state();
    Ok(WalkReport {
        speed_m_s: (s.position.x - origin.position.x) / (s.time_s - origin.time_s),
        lateral_max_m: lateral,
        yaw_max_rad: yaw,
        margin_min_m: margin,
    })
}
