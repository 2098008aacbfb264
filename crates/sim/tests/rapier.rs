//! The rapier model held against the thesis model (App. G scenarios, servo step response, an
//! open-loop walk) and against physics, plus terrain.
//!
//! Where the two differ, and why:
//! - Rest height: the rapier foot is a ball of `foot_radius_m` around the foot point, and its
//!   contact is rigid (regularized) where the thesis foot sinks by weight share / k.
//! - Walking speed: the thesis servos are kinematic (they follow their law whatever the load);
//!   the rapier servos are torque-limited springs around that law, so loaded legs lag and the
//!   feet's Coulomb friction lets them creep: a few per cent slower.

use std::f64::consts::FRAC_PI_2;

use hexapod_kinematics::{BodyPose, GRAVITY, LegId, Robot};
use hexapod_nav::TerrainConfig;
use hexapod_sim::scenarios::{TripodScript, single_leg_step, walk_open_loop};
use hexapod_sim::{
    Dynamics, JointKind, RapierModel, RapierParams, SimError, SimParams, ThesisModel,
};

fn robot() -> Robot {
    Robot::seed()
}

/// 10 % → 90 % rise time of `samples` (time, value) going from `from` to `to`.
fn rise_time(samples: &[(f64, f64)], from: f64, to: f64) -> f64 {
    let at = |frac: f64| {
        samples
            .iter()
            .find(|(_, v)| (v - from) / (to - from) >= frac)
            .map(|(t, _)| *t)
            .expect("the response reaches the level")
    };
    at(0.9) - at(0.1)
}

#[test]
fn servo_step_response_rise_time_matches_the_thesis_model_within_10_percent() {
    let robot = robot();
    let q0 = robot.standing_angles().unwrap()[0];
    for (joint, step) in [(0usize, FRAC_PI_2 / 2.0), (1, 0.5), (2, 0.5)] {
        let mut target = q0;
        target[joint] += step;
        let p = RapierParams::default();
        let thesis: Vec<(f64, f64)> =
            single_leg_step(&robot, LegId::L1, &p.servo, q0, target, p.dt_s, 0.4)
                .iter()
                .map(|s| (s.time_s, s.angles[joint]))
                .collect();
        let mut sim = RapierModel::standing(robot.clone(), p, &[]).unwrap();
        sim.fix_body(true);
        let mut targets = sim.state().joint_angles;
        targets[0] = target;
        let mut rapier = Vec::new();
        for _ in 0..400 {
            let s = sim.step(&targets).unwrap();
            rapier.push((s.time_s, s.joint_angles[0][joint]));
        }
        let t_thesis = rise_time(&thesis, q0[joint], target[joint]);
        let t_rapier = rise_time(&rapier, q0[joint], target[joint]);
        assert!(
            (t_rapier - t_thesis).abs() < 0.10 * t_thesis,
            "joint {joint}: rise time thesis {t_thesis:.4} s, rapier {t_rapier:.4} s"
        );
        let end = rapier.last().unwrap().1;
        assert!(
            (end - target[joint]).abs() < 0.02 * step,
            "joint {joint} ends at {end}, target {}",
            target[joint]
        );
    }
}

#[test]
fn at_rest_the_feet_carry_the_weight_at_the_thesis_models_height() {
    let robot = robot();
    let mut thesis = ThesisModel::standing(robot.clone(), SimParams::default()).unwrap();
    let hold = thesis.state().joint_angles;
    let th = thesis.run_for(&hold, 1.0).unwrap().position.z;
    let p = RapierParams::default();
    let mut sim = RapierModel::standing(robot.clone(), p, &[]).unwrap();
    sim.run_for(&hold, 1.0).unwrap();
    let (mut z, mut fz, n) = (0.0, 0.0, 500);
    for _ in 0..n {
        let s = sim.step(&hold).unwrap();
        z += s.position.z / f64::from(n);
        fz += s.foot_forces.iter().map(|f| f.z).sum::<f64>() / f64::from(n);
    }
    let weight = robot.total_mass() * GRAVITY;
    assert!(
        (fz - weight).abs() < 0.01 * weight,
        "feet carry {fz} N of {weight} N"
    );
    // The ball's radius lifts the body; the rest is the two contact models' sinkage.
    let dz = z - p.foot_radius_m - th;
    assert!(dz.abs() < 0.002, "rest height differs by {dz} m");
    let s = sim.state();
    // Every foot is down on the floor. (With rigid contacts six feet over-determine the
    // load: after the tumble a diagonal pair may touch carrying nothing.)
    for (i, f) in s.foot_positions.iter().enumerate() {
        assert!((f.z - p.foot_radius_m).abs() < 0.002, "foot {i} at {f:?}");
    }
    assert!(s.in_contact.iter().filter(|&&c| c).count() >= 4);
    assert!(s.pose().roll.abs() < 0.01 && s.pose().pitch.abs() < 0.01);
    assert!(s.position.xy().norm() < 0.005, "creeps to {:?}", s.position);
    assert!(s.stability_margin().unwrap() > 0.1);
}

#[test]
fn a_drop_from_a_quarter_metre_lands_and_settles_at_the_rest_height() {
    let robot = robot();
    let p = RapierParams::default();
    let q = robot.standing_angles().unwrap();
    let rest = robot.standing_height + p.foot_radius_m;
    let pose = BodyPose::level_at(0.0, 0.0, 0.25 + rest);
    let mut sim = RapierModel::new(robot.clone(), p, &[], pose, q).unwrap();
    let mut first = None;
    let mut last = None;
    for _ in 0..1500 {
        let s = *sim.step(&q).unwrap();
        if s.in_contact.iter().any(|&c| c) && first.is_none() {
            first = Some(s.time_s);
        }
        if s.in_contact.iter().all(|&c| c) && last.is_none() {
            last = Some(s.time_s);
        }
    }
    // Free fall from 0.25 m takes √(2 h / g) = 0.226 s.
    let t_fall = (2.0 * 0.25 / GRAVITY).sqrt();
    let first = first.expect("the feet touch down");
    assert!((first - t_fall).abs() < 0.01, "touch-down at {first} s");
    assert!(last.expect("all feet land") - first < 0.05);
    let s = sim.run_for(&q, 1.0).unwrap();
    assert!(s.velocity.norm() < 0.01, "still moving at {:?}", s.velocity);
    assert!(
        (s.position.z - rest).abs() < 0.01,
        "settles at {} m (rest {rest} m)",
        s.position.z
    );
    assert!(s.pose().roll.abs() < 0.02 && s.pose().pitch.abs() < 0.02);
}

#[test]
fn the_open_loop_tripod_walk_matches_the_thesis_models_speed() {
    let robot = robot();
    let script = TripodScript::default();
    let mut thesis = ThesisModel::standing(robot.clone(), SimParams::default()).unwrap();
    let t = walk_open_loop(&mut thesis, &script, 4, 0.02).unwrap();
    let mut sim = RapierModel::standing(robot, RapierParams::default(), &[]).unwrap();
    let r = walk_open_loop(&mut sim, &script, 4, 0.02).unwrap();
    assert!(
        (t.speed_m_s - script.speed_m_s()).abs() < 0.05 * script.speed_m_s(),
        "{t:?}"
    );
    assert!(
        (r.speed_m_s - t.speed_m_s).abs() < 0.10 * t.speed_m_s,
        "rapier {r:?}, thesis {t:?}"
    );
    assert!(r.lateral_max_m < 0.03, "{r:?}");
    assert!(r.yaw_max_rad < 0.05, "{r:?}");
    // The centre of pressure never leaves the support (it touches its edge when a tripod
    // hands over).
    assert!(r.margin_min_m.unwrap() > -1e-9, "{r:?}");
}

#[test]
fn same_inputs_give_the_same_bits() {
    let run = || {
        let robot = robot();
        let mut sim = RapierModel::standing(robot.clone(), RapierParams::default(), &[]).unwrap();
        let script = TripodScript::default();
        for k in 0..300 {
            let q = script.joints(&robot, k as f64 * 0.001).unwrap();
            sim.step(&q).unwrap();
        }
        *sim.state()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.position.x.to_bits(), b.position.x.to_bits());
    assert_eq!(a.pose().yaw.to_bits(), b.pose().yaw.to_bits());
    assert_eq!(
        a.joint_angles[3][1].to_bits(),
        b.joint_angles[3][1].to_bits()
    );
}

#[test]
fn bad_parameters_and_targets_are_errors_not_panics() {
    let robot = robot();
    for p in [
        RapierParams {
            dt_s: -1.0,
            ..RapierParams::default()
        },
        RapierParams {
            dt_s: 0.05,
            ..RapierParams::default()
        },
        RapierParams {
            substeps: 0,
            ..RapierParams::default()
        },
        RapierParams {
            friction_coefficient: f64::NAN,
            ..RapierParams::default()
        },
    ] {
        let e = RapierModel::standing(robot.clone(), p, &[]).unwrap_err();
        assert!(
            matches!(
                e,
                SimError::InvalidParameter { .. } | SimError::Unstable { .. }
            ),
            "{e}"
        );
    }
    let mut sim = RapierModel::standing(robot, RapierParams::default(), &[]).unwrap();
    let mut q = sim.state().joint_angles;
    q[2][1] = f64::NAN;
    assert!(matches!(
        sim.step(&q),
        Err(SimError::InvalidTarget { leg: LegId::L3 })
    ));
}

#[test]
fn the_impulse_joint_variant_stands() {
    let robot = robot();
    let p = RapierParams {
        joints: JointKind::Impulse,
        substeps: 4,
        ..RapierParams::default()
    };
    let mut sim = RapierModel::standing(robot.clone(), p, &[]).unwrap();
    let hold = sim.state().joint_angles;
    let s = sim.run_for(&hold, 0.5).unwrap();
    let fz: f64 = s.foot_forces.iter().map(|f| f.z).sum();
    let weight = robot.total_mass() * GRAVITY;
    assert!((fz - weight).abs() < 0.1 * weight, "{fz} N of {weight} N");
    assert!(s.position.z > 0.13);
}

#[test]
fn terrain_lifts_the_robot_where_it_stands() {
    // A 2 cm platform under the whole robot: it rests 2 cm higher than on the floor.
    let robot = robot();
    let terrain: Vec<TerrainConfig> = toml_terrain(
        r#"
        [[terrain]]
        kind = "block"
        center = [0.0, 0.0]
        size_m = [1.0, 1.0]
        height_m = 0.02
        "#,
    );
    let p = RapierParams::default();
    let q = robot.standing_angles().unwrap();
    let rest = robot.standing_height + p.foot_radius_m;
    let mut on_floor = RapierModel::standing(robot.clone(), p, &[]).unwrap();
    let z0 = on_floor.run_for(&q, 0.5).unwrap().position.z;
    let pose = BodyPose::level_at(0.0, 0.0, rest + 0.02);
    let mut on_block = RapierModel::new(robot, p, &terrain, pose, q).unwrap();
    let z1 = on_block.run_for(&q, 0.5).unwrap().position.z;
    assert!((z1 - z0 - 0.02).abs() < 0.001, "{z0} → {z1}");
}

fn toml_terrain(text: &str) -> Vec<TerrainConfig> {
    #[derive(serde::Deserialize)]
    struct T {
        terrain: Vec<TerrainConfig>,
    }
    let t: T = toml::from_str(text).unwrap();
    t.terrain
}

/// The scripted tripod walk from `x0` on the terrain track for `seconds`; returns the samples
/// (x, z, roll, pitch, margin) every 10 ms and the final state.
fn walk_on_terrain(x0: f64, seconds: f64) -> (Vec<[f64; 5]>, hexapod_sim::SimState) {
    let robot = robot();
    let course = hexapod_nav::Course::parse(
        include_str!("../../../config/terrain_course.toml"),
        "config/terrain_course.toml",
    )
    .unwrap();
    let p = RapierParams::default();
    let ground = hexapod_sim::terrain::height_at(&course.terrain, x0, 0.0);
    let pose = BodyPose::level_at(x0, 0.0, robot.standing_height + p.foot_radius_m + ground);
    let q = robot.standing_angles().unwrap();
    let mut sim = RapierModel::new(robot.clone(), p, &course.terrain, pose, q).unwrap();
    let script = TripodScript {
        step_length_m: 0.05,
        period_s: 1.0,
        lift_m: 0.04,
    };
    let mut targets = q;
    let mut out = Vec::new();
    let n = (seconds / p.dt_s).round() as usize;
    for k in 0..n {
        if k % 20 == 0 {
            targets = script.joints(&robot, k as f64 * p.dt_s).unwrap();
        }
        let s = sim.step(&targets).unwrap();
        if k % 10 == 0 {
            out.push([
                s.position.x,
                s.position.z,
                s.pose().roll,
                s.pose().pitch,
                s.stability_margin().unwrap_or(f64::NAN),
            ]);
        }
    }
    (out, *sim.state())
}

#[test]
fn walks_up_the_9_degree_ramp_and_down_the_15_degree_ramp() {
    let (samples, end) = walk_on_terrain(0.6, 27.0);
    let rest = robot().standing_height + RapierParams::default().foot_radius_m;
    let plateau = 0.12671;
    let z_max = samples.iter().map(|s| s[1]).fold(0.0, f64::max);
    assert!(
        (z_max - (plateau + rest)).abs() < 0.01,
        "highest {z_max} m, plateau at {} m",
        plateau + rest
    );
    // The body pitches with the slopes: nose up 9° on the way up, down 15° on the way down.
    let up = samples.iter().map(|s| s[3]).fold(0.0, f64::min);
    let down = samples.iter().map(|s| s[3]).fold(0.0, f64::max);
    assert!((up + 9f64.to_radians()).abs() < 2f64.to_radians(), "{up}");
    assert!(
        (down - 15f64.to_radians()).abs() < 3f64.to_radians(),
        "{down}"
    );
    // Never slips back, never tips; the centre of pressure stays in the support.
    for w in samples.windows(100) {
        assert!(w[99][0] > w[0][0], "slips back near x = {}", w[0][0]);
    }
    assert!(samples.iter().all(|s| s[2].abs() < 0.1));
    assert!(samples.iter().all(|s| s[4].is_nan() || s[4] > -1e-9));
    assert!(end.position.x > 3.0, "ends at {:?}", end.position);
    assert!((end.position.z - rest).abs() < 0.005);
}

#[test]
fn climbs_a_2_cm_edge_and_crosses_the_hump_field() {
    let rest = robot().standing_height + RapierParams::default().foot_radius_m;
    let (samples, _) = walk_on_terrain(3.1, 7.0);
    // All six feet on the board (3.4–3.9 m) while the body is within 3.58–3.72 m.
    let on_board: Vec<_> = samples
        .iter()
        .filter(|s| (3.58..3.72).contains(&s[0]))
        .collect();
    assert!(on_board.len() > 50);
    for s in on_board {
        assert!((s[1] - rest - 0.02).abs() < 0.006, "{s:?}");
    }
    let (samples, end) = walk_on_terrain(4.1, 20.0);
    assert!(end.position.x > 5.6, "stuck at {:?}", end.position);
    assert!(
        samples.iter().all(|s| s[2].abs() < 0.3 && s[3].abs() < 0.3),
        "tips"
    );
    assert!(samples.iter().all(|s| s[4].is_nan() || s[4] > -1e-9));
}

/// App. G.1 on the rapier model: one step of `joint` on L1, body held fixed; the foot's world
/// position (the rapier bodies', not FK of the angles) relative to L1's mount, per step.
fn fixed_base_step(
    joint: usize,
    step: f64,
    seconds: f64,
) -> Vec<hexapod_kinematics::nalgebra::Vector3<f64>> {
    let robot = robot();
    let mut sim = RapierModel::standing(robot.clone(), RapierParams::default(), &[]).unwrap();
    sim.fix_body(true);
    let mut targets = sim.state().joint_angles;
    targets[0] = [0.0; 3];
    // Settle at zero angles first, then step.
    sim.run_for(&targets, 0.5).unwrap();
    targets[0][joint] = step;
    let leg = robot.leg(LegId::L1);
    let body = sim.state().pose().transform();
    let mount = body * leg.mount;
    let mut out = Vec::new();
    for _ in 0..(seconds / sim.dt_s()).round() as usize {
        let s = sim.step(&targets).unwrap();
        let p = mount.inverse_transform_point(&s.foot_positions[0].into());
        out.push(p.coords);
    }
    out
}

#[test]
fn coxa_step_moves_the_foot_on_a_circle_in_x_y() {
    let feet = fixed_base_step(0, FRAC_PI_2, 1.0);
    let first = feet[0];
    let r0 = first.xy().norm();
    for f in &feet {
        assert!((f.xy().norm() - r0).abs() < 1e-3, "{f:?}");
        assert!((f.z - first.z).abs() < 2e-3, "{f:?}");
    }
    // A quarter turn about the coxa axis.
    let last = feet.last().unwrap();
    let expected = hexapod_kinematics::nalgebra::Vector3::new(-first.y, first.x, first.z);
    assert!(
        (last - expected).norm() < 0.03 * r0,
        "{last:?} vs {expected:?}"
    );
}

#[test]
fn femur_step_moves_the_foot_in_the_leg_plane() {
    let feet = fixed_base_step(1, std::f64::consts::FRAC_PI_3, 1.0);
    let first = feet[0];
    for f in &feet {
        // The leg's plane at zero coxa angle is the x–z plane of {0}.
        assert!((f.y - first.y).abs() < 1e-3, "{f:?}");
    }
    assert!(feet.last().unwrap().z > first.z + 0.04, "the foot rises");
}

#[test]
fn a_rolled_drop_lands_on_the_low_side_first_then_settles_level() {
    let robot = robot();
    let p = RapierParams::default();
    let q = robot.standing_angles().unwrap();
    // Positive roll lowers the right side.
    let pose = BodyPose::new(
        hexapod_kinematics::nalgebra::Vector3::new(0.0, 0.0, 0.25),
        0.0,
        0.0,
        std::f64::consts::FRAC_PI_6,
    );
    let mut sim = RapierModel::new(robot, p, &[], pose, q).unwrap();
    let mut touch = [f64::NAN; 6];
    let mut settled = Vec::new();
    for k in 0..2500 {
        let s = sim.step(&q).unwrap();
        if k >= 2000 {
            settled.push(s.position);
        }
        for (t, &c) in touch.iter_mut().zip(&s.in_contact) {
            if t.is_nan() && c {
                *t = s.time_s;
            }
        }
    }
    let first = |legs: [LegId; 3]| {
        legs.iter()
            .map(|l| touch[l.index()])
            .fold(f64::INFINITY, f64::min)
    };
    let right = first([LegId::R1, LegId::R2, LegId::R3]);
    let left = first([LegId::L1, LegId::L2, LegId::L3]);
    assert!(left > right + 0.05, "right {right} s, left {left} s");
    let s = sim.state();
    // Every foot is down on the floor. (With rigid contacts six feet over-determine the
    // load: after the tumble a diagonal pair may touch carrying nothing.)
    for (i, f) in s.foot_positions.iter().enumerate() {
        assert!((f.z - p.foot_radius_m).abs() < 0.002, "foot {i} at {f:?}");
    }
    assert!(s.in_contact.iter().filter(|&&c| c).count() >= 4);
    assert!(
        s.pose().roll.abs() < 0.02 && s.pose().pitch.abs() < 0.02,
        "{:?}",
        s.pose()
    );
    // At rest: over the last half second the body moves under 2.5 mm and its height varies by
    // under 2 mm (the contacts' load shuffling).
    let (a, b) = (settled[0], settled[settled.len() - 1]);
    assert!((b - a).norm() < 0.0025, "{a:?} → {b:?}");
    let (lo, hi) = settled
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
            (l.min(p.z), h.max(p.z))
        });
    assert!(hi - lo < 0.002, "height {lo}..{hi}");
}

#[test]
fn extending_one_leg_lifts_that_side() {
    let robot = robot();
    let mut sim = RapierModel::standing(robot.clone(), RapierParams::default(), &[]).unwrap();
    let q0 = sim.state().joint_angles;
    sim.run_for(&q0, 0.2).unwrap();
    // App. G.2.3: the left middle leg pushes its foot 2 cm down.
    let mut feet = *robot.normal_feet();
    feet[LegId::L2.index()].z -= 0.02;
    let q1 = robot.ik_body(&feet).unwrap();
    let s = *sim.run_for(&q1, 1.0).unwrap();
    let l2 = robot.normal_foot(LegId::L2);
    let pivot_y = robot.normal_foot(LegId::R2).y;
    let geometric = (0.02 / (l2.y - pivot_y)).atan();
    assert!(
        s.pose().roll > 0.5 * geometric && s.pose().roll < 2.0 * geometric,
        "roll {} vs {geometric}",
        s.pose().roll
    );
    assert!(!s.in_contact[LegId::L1.index()] && !s.in_contact[LegId::L3.index()]);
    assert!(s.foot_forces[LegId::L2.index()].z > 0.3 * robot.total_mass() * GRAVITY);
    assert!(s.stability_margin().unwrap() > 0.0);
}

#[test]
fn a_robot_on_a_stair_tread_rests_at_the_treads_height() {
    // Two 1 m treads of 0.11 m going down from 0.22 m: the first tread's top is at 0.11 m, the
    // second at the floor (left out).
    let terrain = toml_terrain(
        r#"
        [[terrain]]
        kind = "steps"
        start = [-0.5, 0.0]
        heading_rad = 0.0
        width_m = 1.0
        count = 2
        run_m = 1.0
        rise_m = -0.11
        base_z_m = 0.22
        "#,
    );
    assert!((hexapod_sim::terrain::height_at(&terrain, 0.0, 0.0) - 0.11).abs() < 1e-12);
    assert_eq!(hexapod_sim::terrain::height_at(&terrain, 1.0, 0.0), 0.0);
    let robot = robot();
    let p = RapierParams::default();
    let q = robot.standing_angles().unwrap();
    let rest = robot.standing_height + p.foot_radius_m;
    let pose = BodyPose::level_at(0.0, 0.0, 0.11 + rest);
    let mut sim = RapierModel::new(robot, p, &terrain, pose, q).unwrap();
    let s = sim.run_for(&q, 0.5).unwrap();
    assert!(
        (s.position.z - 0.11 - rest).abs() < 0.002,
        "{}",
        s.position.z
    );
}
