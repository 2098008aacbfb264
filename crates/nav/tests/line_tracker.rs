//! The line tracker in closed loop with a kinematic walking model of the robot (written here,
//! independent of the controller): the body walks per the gait command — `step_length` per
//! gait cycle in the body direction φ, `rotation` per step, two steps per cycle (tripod) — and
//! a camera sees the floor 0.18–0.48 m ahead, ±0.13 m wide (SPEC §3); the goal points are
//! where the line crosses that footprint's boundary. The gait takes a new command only at a
//! step boundary, and the camera delivers 11 frames/s (seed Table 12.1) with a latency.
//!
//! The seed's scenarios (§20.2): 30° off and 0.10 m beside a straight line, and parallel
//! 0.05 m beside it; required: within 0.01 m and 2° within 3 m of travel, overshoot < 0.02 m.

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::{LineTracker, LineTrackerConfig};

#[derive(Clone, Copy)]
struct Model {
    /// Gait cycle, s.
    cycle_s: f64,
    /// Camera latency, s.
    latency_s: f64,
}

const FRAME_S: f64 = 1.0 / 11.0;
const TICK_S: f64 = 0.02;

/// Where the line y = 0 (world, running along +x) crosses the footprint, body frame of a robot
/// at (x, y, ψ): (near, far), or `None` when out of view.
fn view(x: f64, y: f64, psi: f64) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let (s, c) = psi.sin_cos();
    // A point of the line and its direction in the body frame.
    let p = Vector2::new(-x * c - y * s, x * s - y * c);
    let d = Vector2::new(c, -s);
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for (pi, di, a, b) in [(p.x, d.x, 0.18, 0.48), (p.y, d.y, -0.13, 0.13)] {
        if di.abs() < 1e-12 {
            if pi < a || pi > b {
                return None;
            }
        } else {
            let (t1, t2) = ((a - pi) / di, (b - pi) / di);
            lo = lo.max(t1.min(t2));
            hi = hi.min(t1.max(t2));
        }
    }
    if lo > hi {
        return None;
    }
    let (u, v) = (p + d * lo, p + d * hi);
    Some(if u.x <= v.x { (u, v) } else { (v, u) })
}

struct Run {
    /// Travel after which |y| ≤ 0.01 m and |ψ| ≤ 2° for good, m.
    settled_after_m: f64,
    /// Largest excursion to the far side of the line, m.
    overshoot_m: f64,
    final_y: f64,
    final_psi: f64,
}

fn run(model: Model, psi0: f64, y0: f64, travel_m: f64) -> Run {
    let mut tracker = LineTracker::new(LineTrackerConfig::default()).unwrap();
    let (mut x, mut y, mut psi) = (0.0, y0, psi0);
    let mut t = 0.0;
    let mut poses = vec![(t, x, y, psi)];
    let mut seen = view(x, y, psi).expect("line in view at the start");
    let (mut next_frame, mut next_step) = (0.0, 0.0);
    let mut held = GaitCommand::STOP;
    let mut travelled = 0.0;
    let mut trace = Vec::new();
    while travelled < travel_m {
        if t >= next_frame - 1e-9 {
            // The frame shows the pose of `latency_s` ago.
            let &(_, px, py, pp) = poses
                .iter()
                .rev()
                .find(|p| p.0 <= t - model.latency_s)
                .unwrap_or(&poses[0]);
            seen = view(px, py, pp).expect("the line stays in view");
            next_frame += FRAME_S;
        }
        let cmd = tracker.step(seen.0, seen.1, TICK_S);
        assert!(cmd.is_finite());
        if t >= next_step - 1e-9 {
            held = cmd;
            next_step += model.cycle_s / 2.0;
        }
        let speed = held.step_length / model.cycle_s;
        x += speed * (psi + held.direction).cos() * TICK_S;
        y += speed * (psi + held.direction).sin() * TICK_S;
        psi += 2.0 * held.rotation / model.cycle_s * TICK_S;
        travelled += speed * TICK_S;
        t += TICK_S;
        poses.push((t, x, y, psi));
        trace.push((travelled, y, psi));
    }
    let settled = trace
        .iter()
        .rposition(|&(_, y, psi)| y.abs() > 0.01 || psi.abs() > 2f64.to_radians())
        .map_or(0.0, |i| trace[i].0);
    let side = y0.signum();
    let overshoot = trace
        .iter()
        .map(|&(_, y, _)| (-side * y).max(0.0))
        .fold(0.0, f64::max);
    Run {
        settled_after_m: settled,
        overshoot_m: overshoot,
        final_y: y,
        final_psi: psi,
    }
}

const MODELS: [Model; 4] = [
    Model {
        cycle_s: 0.5,
        latency_s: 0.0,
    },
    Model {
        cycle_s: 0.5,
        latency_s: 0.2,
    },
    Model {
        cycle_s: 1.0,
        latency_s: 0.1,
    },
    Model {
        cycle_s: 0.42,
        latency_s: 0.1,
    },
];

fn check(psi0_deg: f64, y0: f64) {
    for m in MODELS {
        let r = run(m, psi0_deg.to_radians(), y0, 4.0);
        println!(
            "start {psi0_deg:+}° {y0:+.2} m, cycle {} s, latency {} s: settled after {:.2} m, overshoot {:.4} m, final {:+.5} m {:+.3}°",
            m.cycle_s,
            m.latency_s,
            r.settled_after_m,
            r.overshoot_m,
            r.final_y,
            r.final_psi.to_degrees()
        );
        assert!(
            r.settled_after_m < 3.0,
            "settled after {} m",
            r.settled_after_m
        );
        assert!(r.overshoot_m < 0.02, "overshoot {} m", r.overshoot_m);
        assert!(r.final_y.abs() < 0.005 && r.final_psi.abs() < 1f64.to_radians());
    }
}

/// 30° off, heading towards the line, 0.10 m beside it (on either side).
#[test]
fn converges_from_30_degrees_off_and_10_cm_beside() {
    check(30.0, -0.10);
    check(-30.0, 0.10);
}

/// Parallel, 0.05 m beside the line (either side).
#[test]
fn converges_from_5_cm_parallel() {
    check(0.0, 0.05);
    check(0.0, -0.05);
}

/// Already on the line: stays on it, commands stay zero.
#[test]
fn stays_on_the_line() {
    let r = run(MODELS[1], 0.0, 0.0, 3.0);
    assert!(r.final_y.abs() < 1e-12 && r.final_psi.abs() < 1e-12);
}
