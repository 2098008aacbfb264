//! Simulator speed as a real-time factor (simulated seconds per wall-clock second, one core):
//! the thesis model walking the scripted tripod gait at the seed's 0.5 ms step and at 2 ms.
//! The seed's Simulink model needed ~60 s per simulated second (App. G.3): a factor of 0.017.

use std::hint::black_box;
use std::time::Instant;

use hexapod_kinematics::Robot;
use hexapod_sim::scenarios::TripodScript;
use hexapod_sim::{SimParams, ThesisModel};

fn real_time_factor(dt: f64, sim_seconds: f64) -> f64 {
    let robot = Robot::seed();
    let script = TripodScript::default();
    let params = SimParams {
        dt_s: dt,
        ..SimParams::default()
    };
    // Joint targets precomputed at the 50 Hz control rate, so only the dynamics are timed.
    let control_dt = 0.02;
    let targets: Vec<_> = (0..(sim_seconds / control_dt).ceil() as usize + 1)
        .map(|k| {
            script
                .joints(&robot, k as f64 * control_dt)
                .expect("reachable")
        })
        .collect();
    let steps_per_tick = (control_dt / dt).round() as usize;
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let mut sim = ThesisModel::standing(robot.clone(), params).expect("valid");
        let start = Instant::now();
        for q in &targets[..targets.len() - 1] {
            for _ in 0..steps_per_tick {
                black_box(sim.step(q).expect("stable"));
            }
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    let simulated = (targets.len() - 1) as f64 * control_dt;
    simulated / best
}

fn main() {
    // `cargo test --benches` runs this in test mode: a smoke run only.
    let quick = std::env::args().any(|a| a == "--test");
    let seconds = if quick { 0.1 } else { 10.0 };
    for dt in [0.0005, 0.002] {
        let rtf = real_time_factor(dt, seconds);
        println!(
            "thesis model, tripod walk, dt = {:.1} ms: real-time factor {rtf:.0}× ({:.2} µs per step)",
            dt * 1e3,
            dt / rtf * 1e6
        );
    }
}
