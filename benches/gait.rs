//! Gait timing: one generator tick for six legs (constraint resolution, extreme positions, foot
//! targets, the joint-speed limiter's inverse kinematics), and the constraint resolution alone.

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

criterion_group!(benches, gait);
criterion_main!(benches);
