//! Simulator speed as a real-time factor (simulated seconds per wall-clock second, one core):
//! the thesis model walking the scripted tripod gait at the seed's 0.5 ms step and at 2 ms, and
//! the rapier model at its stable steps (multibody and impulse joints).
//! The seed's Simulink model needed ~60 s per simulated second (App. G.3): a factor of 0.017.

use std::hint::black_box;
use std::time::Instant;

use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{BodyPose, ImageFrame, Robot, RobotIo};
use hexapod_nav::Course;
use hexapod_sim::scenarios::TripodScript;
use hexapod_sim::{
    Dynamics, JointKind, RapierModel, RapierParams, RenderOptions, Renderer, SimParams,
    SimulatedRobot, ThesisModel, seed_camera,
};

/// The same walk through [`SimulatedRobot`]: 50 Hz control periods and the camera rendering
/// the seed's course at 15 Hz (176 × 143, all nuisances on), frames copied out as the control
/// loop would.
fn real_time_factor_with_camera(dt: f64, sim_seconds: f64) -> f64 {
    let robot = Robot::seed();
    let script = TripodScript::default();
    let params = SimParams {
        dt_s: dt,
        ..SimParams::default()
    };
    let (cam, _) = seed_camera().expect("camera fit");
    let course = Course::seed();
    // On edge A's tape near the start, heading along it.
    let start = BodyPose::new(Vector3::new(0.3, 0.0, robot.standing_height), 0.0, 0.0, 0.0);
    let control_dt = 0.02;
    let targets: Vec<_> = (0..(sim_seconds / control_dt).ceil() as usize)
        .map(|k| {
            script
                .joints(&robot, k as f64 * control_dt)
                .expect("reachable")
        })
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let q0 = robot.standing_angles().expect("standing");
        let model = ThesisModel::new(robot.clone(), params, start, q0).expect("valid");
        let renderer = Renderer::new(cam.scaled(0.5, 176, 143), RenderOptions::realistic());
        let mut sim = SimulatedRobot::new(model, course.clone(), renderer);
        let mut frame = ImageFrame::default();
        let begin = Instant::now();
        for q in &targets {
            sim.command(q).expect("stable");
            black_box(sim.latest_frame(&mut frame).expect("frame"));
        }
        best = best.min(begin.elapsed().as_secs_f64());
    }
    targets.len() as f64 * control_dt / best
}

/// The camera's renderer alone: frames of the seed's course (176 × 143, all nuisances on) from
/// poses every 5 cm along its tapes, looking along them; best of `runs` passes, µs per frame.
fn render_us_per_frame(runs: usize, max_frames: usize) -> (f64, usize) {
    let (cam, _) = seed_camera().expect("camera fit");
    let course = Course::seed();
    let height = Robot::seed().standing_height;
    let poses: Vec<BodyPose> = course
        .tape_segments()
        .flat_map(|(_, s)| {
            let n = (s.length() / 0.05) as usize;
            (0..n).map(move |k| {
                let (p, q) = (
                    s.point_at(k as f64 * 0.05),
                    s.point_at(k as f64 * 0.05 + 0.01),
                );
                let yaw = (q.y - p.y).atan2(q.x - p.x);
                BodyPose::new(Vector3::new(p.x, p.y, height), yaw, 0.0, 0.0)
            })
        })
        .take(max_frames)
        .collect();
    let mut renderer = Renderer::new(cam.scaled(0.5, 176, 143), RenderOptions::realistic());
    let mut frame = ImageFrame::default();
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let begin = Instant::now();
        for (i, pose) in poses.iter().enumerate() {
            renderer.render(&course, pose, 0.0, i as u64, &mut frame);
            black_box(&frame);
        }
        best = best.min(begin.elapsed().as_secs_f64());
    }
    (best / poses.len() as f64 * 1e6, poses.len())
}

/// Real-time factor of the scripted tripod walk on a model made by `make`, its targets
/// precomputed at the 50 Hz control rate so only the dynamics are timed; best of `runs`.
fn real_time_factor(make: &dyn Fn() -> Box<dyn Dynamics>, sim_seconds: f64, runs: usize) -> f64 {
    let robot = Robot::seed();
    let script = TripodScript::default();
    let control_dt = 0.02;
    let targets: Vec<_> = (0..(sim_seconds / control_dt).ceil() as usize + 1)
        .map(|k| {
            script
                .joints(&robot, k as f64 * control_dt)
                .expect("reachable")
        })
        .collect();
    let mut best = f64::INFINITY;
    for _ in 0..runs {
        let mut sim = make();
        let steps_per_tick = (control_dt / sim.dt_s()).round() as usize;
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

fn thesis(dt: f64) -> Box<dyn Dynamics> {
    let params = SimParams {
        dt_s: dt,
        ..SimParams::default()
    };
    Box::new(ThesisModel::standing(Robot::seed(), params).expect("valid"))
}

fn rapier(params: RapierParams) -> Box<dyn Dynamics> {
    Box::new(RapierModel::standing(Robot::seed(), params, &[]).expect("valid"))
}

fn main() {
    // `cargo test --benches` runs this in test mode: a smoke run only.
    let quick = std::env::args().any(|a| a == "--test");
    // Like criterion: a bare argument keeps only the groups whose name contains it
    // (`cargo bench --bench sim -- thesis`).
    let filter: Option<String> = std::env::args().skip(1).find(|a| !a.starts_with("--"));
    let wanted = |group: &str| filter.as_deref().is_none_or(|f| group.contains(f));
    let seconds = if quick { 0.1 } else { 10.0 };
    for dt in [0.0005, 0.002].into_iter().filter(|_| wanted("thesis")) {
        let rtf = real_time_factor(&|| thesis(dt), seconds, 5);
        println!(
            "thesis model, tripod walk, dt = {:.1} ms: real-time factor {rtf:.0}× ({:.2} µs per step)",
            dt * 1e3,
            dt / rtf * 1e6
        );
    }
    let rapier_seconds = if quick { 0.1 } else { 4.0 };
    for (name, params) in [
        (
            "multibody, dt = 1 ms, 1 substep (default)",
            RapierParams::default(),
        ),
        (
            "multibody, dt = 0.5 ms, 1 substep",
            RapierParams {
                dt_s: 0.0005,
                ..RapierParams::default()
            },
        ),
        (
            "impulse joints, dt = 1 ms, 4 substeps",
            RapierParams {
                joints: JointKind::Impulse,
                substeps: 4,
                ..RapierParams::default()
            },
        ),
    ]
    .into_iter()
    .filter(|_| wanted("rapier"))
    {
        let rtf = real_time_factor(&|| rapier(params), rapier_seconds, 2);
        println!("rapier model, tripod walk, {name}: real-time factor {rtf:.1}×");
    }
    if wanted("render") {
        let (us, n) =
            render_us_per_frame(if quick { 1 } else { 10 }, if quick { 5 } else { 10_000 });
        println!(
            "renderer, 176 × 143, all nuisances on: {us:.0} µs per frame (best of passes over {n} poses along the seed course's tapes)"
        );
    }
    for dt in [0.0005, 0.002].into_iter().filter(|_| wanted("camera")) {
        let rtf = real_time_factor_with_camera(dt, seconds);
        println!(
            "thesis model + camera at 15 Hz, dt = {:.1} ms: real-time factor {rtf:.0}×",
            dt * 1e3
        );
    }
}
