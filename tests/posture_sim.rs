//! Body posture and the single-leg lift on the simulated robot: the dynamic ZMP (the seed's
//! model's, from the foot contact forces) stays inside the support while the body moves and a
//! leg is up, on both dynamic models.

use hexapod_gait::{BodyOffset, GaitConfig, Generator};
use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{BodyPose, GaitCommand, LegId, Robot};
use hexapod_sim::{Dynamics, RapierModel, RapierParams, SimParams, ThesisModel};

const DT: f64 = 0.02;

/// Settle, lift `leg` for `up_s`, lower it; the smallest ZMP margin, how long the foot was off
/// the ground and how high it rose (world z), and the final body height.
fn lift(model: &mut dyn Dynamics, leg: LegId, up_s: f64) -> (f64, f64, f64) {
    let robot = Robot::seed();
    let mut g = Generator::new(&robot, &GaitConfig::default_gait()).unwrap();
    let q0 = g.output().joints;
    model.run_for(&q0, 1.0).unwrap();
    let floor = model.state().foot_positions[0].z;
    g.lift_leg(Some(leg)).unwrap();
    let (mut margin, mut airborne, mut top) = (f64::INFINITY, 0.0, f64::NEG_INFINITY);
    let ticks = ((up_s + 6.0) / DT) as usize;
    for tick in 0..ticks {
        if tick as f64 * DT >= up_s {
            g.lift_leg(None).unwrap();
        }
        let q = g.step(&GaitCommand::STOP, DT).unwrap().joints;
        let s = model.run_for(&q, DT).unwrap();
        margin = margin.min(s.stability_margin().unwrap_or(f64::NEG_INFINITY));
        if !s.in_contact[leg.index()] {
            airborne += DT;
        }
        top = top.max(s.foot_positions[leg.index()].z - floor);
    }
    assert_eq!(g.output().lifted, None);
    (margin, airborne, top)
}

#[test]
fn a_lifted_leg_keeps_the_zmp_inside_the_other_five_feet_on_the_thesis_model() {
    let robot = Robot::seed();
    for leg in [LegId::L1, LegId::R2, LegId::R3] {
        let mut m = ThesisModel::new(
            robot.clone(),
            SimParams {
                dt_s: 0.002,
                ..SimParams::default()
            },
            robot.standing_pose(),
            robot.standing_angles().unwrap(),
        )
        .unwrap();
        let (margin, airborne, top) = lift(&mut m, leg, 3.0);
        assert!(margin > 0.0, "{leg}: ZMP margin fell to {margin} m");
        assert!(
            airborne > 2.0,
            "{leg}: foot off the ground {airborne} s only"
        );
        assert!(top > 0.04, "{leg}: foot rose {top} m only");
        let s = m.state();
        assert!(s.in_contact.iter().all(|c| *c), "{leg}: {:?}", s.in_contact);
    }
}

#[test]
fn a_lifted_leg_keeps_the_zmp_inside_the_other_five_feet_on_the_rapier_model() {
    let robot = Robot::seed();
    let params = RapierParams::default();
    let mut pose = robot.standing_pose();
    pose.position.z += params.foot_radius_m;
    let mut m = RapierModel::new(
        robot.clone(),
        params,
        &[],
        pose,
        robot.standing_angles().unwrap(),
    )
    .unwrap();
    let (margin, airborne, top) = lift(&mut m, LegId::L1, 3.0);
    assert!(margin > 0.0, "ZMP margin fell to {margin} m");
    assert!(airborne > 2.0, "foot off the ground {airborne} s only");
    assert!(top > 0.04, "foot rose {top} m only");
}

#[test]
fn a_body_tilt_on_the_thesis_model_tilts_the_body_and_leaves_the_feet_put() {
    let robot = Robot::seed();
    let mut m = ThesisModel::new(
        robot.clone(),
        SimParams {
            dt_s: 0.002,
            ..SimParams::default()
        },
        BodyPose::level_at(0.0, 0.0, robot.standing_height),
        robot.standing_angles().unwrap(),
    )
    .unwrap();
    let mut g = Generator::new(&robot, &GaitConfig::default_gait()).unwrap();
    m.run_for(&g.output().joints, 1.0).unwrap();
    let feet0 = m.state().foot_positions;
    let z0 = m.state().position.z;
    let want = BodyOffset::new(Vector3::new(0.0, 0.0, 0.02), 0.1, -0.08, 0.0);
    assert!(g.set_body(want).limit.is_none());
    for _ in 0..150 {
        let q = g.step(&GaitCommand::STOP, DT).unwrap().joints;
        m.run_for(&q, DT).unwrap();
    }
    let s = m.state();
    // The servos' steady-state error under load leaves a few mrad and millimetres.
    assert!((s.pose().roll - 0.1).abs() < 0.02, "roll {}", s.pose().roll);
    assert!(
        (s.pose().pitch + 0.08).abs() < 0.02,
        "pitch {}",
        s.pose().pitch
    );
    assert!(
        (s.position.z - z0 - 0.02).abs() < 0.005,
        "rose {} m",
        s.position.z - z0
    );
    for (k, (now, before)) in s.foot_positions.iter().zip(&feet0).enumerate() {
        let slip = (now.xy() - before.xy()).norm();
        assert!(slip < 0.01, "foot {k} slid {slip} m");
    }
}
