//! Gait timing: one generator tick for six legs (constraint resolution, extreme positions, foot
//! targets, the joint-speed limiter's inverse kinematics), the constraint resolution alone, and
//! one evaluation of the trajectory optimizer's cost (a 4 s tripod walk on the thesis model at
//! 2 ms, as `hexapodd optimize-gait` runs it).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hexapod_gait::{GaitConfig, Generator, Solver};
use hexapod_kinematics::{GaitCommand, Robot};

fn gait(c: &mut Criterion) {
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let mut generator = Generator::new(&robot, &cfg).expect("gait");
    let mut k = 0u64;
    // A command that changes every tick, as the line tracker's does.
    let command = |k: u64| GaitCommand {
        step_length: 0.05 + 0.01 * ((k % 100) as f64 / 100.0),
        direction: 0.1 * ((k % 37) as f64 / 37.0 - 0.5),
        rotation: 0.05 * ((k % 23) as f64 / 23.0 - 0.5),
    };
    c.bench_function("gait/tick_six_legs", |b| {
        b.iter(|| {
            k += 1;
            black_box(generator.step(black_box(&command(k)), 0.02).expect("tick"));
        })
    });
    // Walking on under one command (a walk, a teleop stride): the resolution is reused.
    let mut steady = Generator::new(&robot, &cfg).expect("gait");
    let forward = GaitCommand::forward(0.05);
    for _ in 0..200 {
        steady.step(&forward, 0.02).expect("tick");
    }
    c.bench_function("gait/tick_six_legs_steady_command", |b| {
        b.iter(|| {
            black_box(steady.step(black_box(&forward), 0.02).expect("tick"));
        })
    });
    let geometry = generator.geometry().clone();
    c.bench_function("gait/resolve_feasible", |b| {
        b.iter(|| geometry.resolve(black_box(&command(7)), Solver::Closed))
    });
    let long = GaitCommand {
        step_length: 0.3,
        direction: 0.4,
        rotation: 0.3,
    };
    c.bench_function("gait/resolve_limited_closed", |b| {
        b.iter(|| geometry.resolve(black_box(&long), Solver::Closed))
    });
    c.bench_function("gait/resolve_limited_numeric", |b| {
        b.iter(|| geometry.resolve(black_box(&long), Solver::Numeric))
    });
}

/// One cost evaluation: settle 0.5 s, walk 4 s at 0.05 m per step, measure the seed's terms.
fn cost_evaluation(c: &mut Criterion) {
    use hexapod_sim::gait_optimization::{WalkSpec, measure};
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let walk = WalkSpec::default();
    let mut group = c.benchmark_group("gait");
    group.sample_size(20);
    group.bench_function("cost_evaluation_4s_walk", |b| {
        b.iter(|| black_box(measure(&robot, &cfg, &cfg.swing.heights, &walk).expect("walk")))
    });
    group.finish();
}

criterion_group!(benches, gait, cost_evaluation);
criterion_main!(benches);
