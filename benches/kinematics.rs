//! Kinematics and dynamics timing: inverse kinematics of all six legs, forward kinematics, and
//! Newton–Euler passes (one leg, and all six as the simulator runs them every step).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{FrameMotion, LegId, LegMotion, Robot};

fn kinematics(c: &mut Criterion) {
    let robot = Robot::seed();
    let q = robot.standing_angles().expect("standing pose");
    // Targets a few cm off the normal positions, as in the middle of a step.
    let targets: [Vector3<f64>; 6] =
        std::array::from_fn(|i| robot.normal_feet()[i] + Vector3::new(0.02, -0.01, 0.015));

    c.bench_function("ik/six_legs_body_frame", |b| {
        b.iter(|| black_box(&robot).ik_body(black_box(&targets)))
    });
    c.bench_function("fk/six_feet_body_frame", |b| {
        b.iter(|| black_box(&robot).feet_in_body(black_box(&q)))
    });

    let motion = LegMotion {
        q: q[0],
        qd: [0.5, -1.2, 2.0],
        qdd: [10.0, -30.0, 25.0],
    };
    let body = FrameMotion {
        omega: Vector3::new(0.01, -0.02, 0.3),
        omega_dot: Vector3::new(0.1, 0.2, -0.5),
        accel: Vector3::new(0.2, -0.1, 9.81),
    };
    let foot = Vector3::new(0.5, -0.3, 8.0);
    c.bench_function("newton_euler/one_leg", |b| {
        b.iter(|| {
            black_box(&robot).leg_dynamics(
                LegId::L1,
                black_box(&motion),
                black_box(&body),
                black_box(&foot),
            )
        })
    });
    c.bench_function("newton_euler/six_legs", |b| {
        b.iter(|| {
            LegId::ALL.map(|l| {
                black_box(&robot).leg_dynamics(l, black_box(&motion), black_box(&body), &foot)
            })
        })
    });
}

criterion_group!(benches, kinematics);
criterion_main!(benches);
