//! Bad parameters, bad targets and a diverging state give clear errors, never a panic or NaN.

use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{Robot, RobotConfig};
use hexapod_sim::{SimError, SimParams, ThesisModel};

#[test]
fn non_positive_step_is_rejected() {
    let p = SimParams {
        dt_s: 0.0,
        ..SimParams::default()
    };
    let err = ThesisModel::standing(Robot::seed(), p).unwrap_err();
    assert!(
        matches!(err, SimError::InvalidParameter { key: "dt_s", .. }),
        "{err}"
    );
}

#[test]
fn unstable_servo_gains_are_rejected() {
    let mut p = SimParams::default();
    p.servo.b = 5000.0; // b T = 2.5: the velocity loop's discrete pole leaves the unit circle
    let err = ThesisModel::standing(Robot::seed(), p).unwrap_err();
    assert!(matches!(err, SimError::Unstable { .. }), "{err}");
    assert!(err.to_string().contains("servo"), "{err}");
}

#[test]
fn a_step_that_does_not_resolve_the_contact_is_rejected() {
    let p = SimParams {
        dt_s: 0.005,
        ..SimParams::default()
    };
    let err = ThesisModel::standing(Robot::seed(), p).unwrap_err();
    assert!(err.to_string().contains("natural period"), "{err}");
}

#[test]
fn a_robot_too_light_for_the_step_is_rejected() {
    // A robot of a few grams on the seed's foot springs rings faster than a 2 ms step resolves.
    let mut cfg = RobotConfig::default_robot();
    cfg.body.mass_kg = 0.002;
    cfg.body.inertia_kg_m2 = [[1e-7, 0.0, 0.0], [0.0, 1e-7, 0.0], [0.0, 0.0, 1e-7]];
    for t in cfg.leg_types.values_mut() {
        for l in [&mut t.coxa, &mut t.femur, &mut t.tibia] {
            l.mass_kg = 0.001;
        }
    }
    let robot = Robot::from_config(&cfg, "light.toml").unwrap();
    let p = SimParams {
        dt_s: 0.002,
        ..SimParams::default()
    };
    let err = ThesisModel::standing(robot, p).unwrap_err();
    assert!(matches!(err, SimError::Unstable { .. }), "{err}");
}

#[test]
fn nan_targets_are_rejected_and_lose_nothing() {
    let mut sim = ThesisModel::standing(Robot::seed(), SimParams::default()).unwrap();
    let mut q = sim.state().joint_angles;
    sim.step(&q).unwrap();
    let before = *sim.state();
    q[4][1] = f64::NAN;
    let err = sim.step(&q).unwrap_err();
    assert!(err.to_string().contains("R2"), "{err}");
    assert_eq!(*sim.state(), before, "a rejected step changes nothing");
}

#[test]
fn divergence_is_reported_with_step_and_body() {
    let mut sim = ThesisModel::standing(Robot::seed(), SimParams::default()).unwrap();
    let q = sim.state().joint_angles;
    sim.run(&q, 0.01).unwrap();
    sim.set_velocity(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.0, 0.0, 1e4));
    match sim.step(&q) {
        Err(SimError::Diverged {
            step, body, what, ..
        }) => {
            assert_eq!(step, 21);
            assert_eq!(body, "body");
            assert!(what.contains("energy"), "{what}");
        }
        other => panic!("expected divergence, got {other:?}"),
    }
}
