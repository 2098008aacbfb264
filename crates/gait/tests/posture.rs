//! Body posture: planted feet stay planted (checked by forward kinematics), requests beyond the
//! limits are scaled back to the boundary and reported, the search is monotone, and a single
//! leg lifts with the centre of mass inside the other five feet's support.

use hexapod_gait::posture::{Stance, scale_to_feasible, solve};
use hexapod_gait::{BodyOffset, GaitConfig, Generator, Pattern};
use hexapod_kinematics::nalgebra::{Vector2, Vector3};
use hexapod_kinematics::{BodyPose, GaitCommand, LegId, Robot, SupportPolygon};
use proptest::prelude::*;

const DT: f64 = 0.02;

fn setup() -> (Robot, Generator) {
    let robot = Robot::seed();
    let g = Generator::new(&robot, &GaitConfig::default_gait()).unwrap();
    (robot, g)
}

fn neutral_feet(robot: &Robot) -> [Vector3<f64>; 6] {
    robot
        .normal_feet()
        .map(|p| Vector3::new(p.x, p.y, -robot.standing_height))
}

/// The feet of joint angles `q` with the body at `body`, in the neutral frame, by FK.
fn feet_by_fk(
    robot: &Robot,
    q: &hexapod_kinematics::JointAngles,
    body: &BodyOffset,
) -> [Vector3<f64>; 6] {
    robot.feet_in_body(q).map(|p| body.from_body(&p))
}

/// The static stability margin of the robot as the generator holds it: the centre of mass of
/// its joint angles and body offset over the feet that are down.
fn static_margin(robot: &Robot, g: &Generator) -> f64 {
    let o = g.output();
    let b = o.body;
    let pose = BodyPose::new(b.translation, b.yaw, b.pitch, b.roll);
    let com = robot.center_of_mass(&pose, &o.joints).xy();
    let feet = feet_by_fk(robot, &o.joints, &b);
    let down: Vec<Vector2<f64>> = (0..6)
        .filter(|&k| (feet[k].z + robot.standing_height).abs() < 1e-6)
        .map(|k| feet[k].xy())
        .collect();
    SupportPolygon::from_points(&down)
        .stability_margin(&com)
        .unwrap_or(f64::NEG_INFINITY)
}

#[test]
fn a_body_pose_over_planted_feet_keeps_every_foot_where_it_was() {
    let (robot, mut g) = setup();
    let planted = neutral_feet(&robot);
    let request = BodyOffset::new(Vector3::new(0.02, -0.015, 0.01), 0.08, -0.06, 0.12);
    let report = g.set_body(request);
    assert_eq!(report.granted, request, "{report:?}");
    assert!(report.limit.is_none());
    for tick in 0..200 {
        let o = g.step(&GaitCommand::STOP, DT).unwrap();
        // Every tick of the way there, not only at the end.
        for (k, f) in feet_by_fk(&robot, &o.joints, &o.body).iter().enumerate() {
            assert!((f - planted[k]).norm() < 1e-6, "tick {tick} leg {k}: {f:?}");
        }
    }
    let o = g.output();
    assert_eq!(o.body, request);
    assert!(o.standing);
    // The move took as long as the posture rates say: 0.12 rad at 0.5 rad/s ≥ 0.24 s.
    let (mut g2, mut ticks) = (setup().1, 0);
    g2.set_body(request);
    while g2.step(&GaitCommand::STOP, DT).unwrap().body != request {
        ticks += 1;
    }
    assert!(ticks as f64 * DT >= 0.12 / 0.5 - DT, "{ticks} ticks");
}

#[test]
fn a_request_beyond_reach_is_scaled_back_to_the_boundary_and_reported() {
    let (robot, mut g) = setup();
    // 12 cm sideways: the far feet cannot follow.
    let request = BodyOffset::new(Vector3::new(0.0, 0.12, 0.0), 0.0, 0.0, 0.0);
    let report = g.set_body(request);
    assert!(report.limit.is_some(), "{report:?}");
    let s = report.granted.translation.y / request.translation.y;
    assert!(s > 0.1 && s < 1.0, "granted {:?}", report.granted);
    assert!(
        report.granted.translation.xz().norm() < 1e-12,
        "off the ray"
    );
    // The boundary: the granted offset is feasible, 0.1 mm further is not.
    let feet = neutral_feet(&robot);
    let support = [true; 6];
    let stance = Stance {
        feet: &feet,
        support: Some(&support),
    };
    let cfg = *g.posture();
    assert!(solve(&robot, &stance, &report.granted, &cfg).is_ok());
    let beyond = BodyOffset::new(
        report.granted.translation + Vector3::new(0.0, 1e-4, 0.0),
        0.0,
        0.0,
        0.0,
    );
    assert!(solve(&robot, &stance, &beyond, &cfg).is_err());
    // What is sent is the granted pose, never the request.
    for _ in 0..300 {
        let o = g.step(&GaitCommand::STOP, DT).unwrap();
        assert!(o.body.translation.y <= report.granted.translation.y + 1e-12);
        for (k, f) in feet_by_fk(&robot, &o.joints, &o.body).iter().enumerate() {
            assert!((f - feet[k]).norm() < 1e-6);
        }
    }
    assert_eq!(g.output().body, report.granted);
    // A request the body cannot hold statically either: pitched far down, the rear feet lift.
    let sit = BodyOffset::new(Vector3::new(0.0, 0.0, -0.3), 0.0, 0.0, 0.0);
    let r = g.set_body(sit);
    assert!(r.limit.is_some());
    assert!(r.granted.translation.z < 0.0 && r.granted.translation.z > -0.3);
}

#[test]
fn a_non_finite_request_grants_nothing() {
    let (_, mut g) = setup();
    let r = g.set_body(BodyOffset::new(
        Vector3::new(f64::NAN, 0.0, 0.0),
        0.0,
        0.0,
        0.0,
    ));
    assert_eq!(r.granted, BodyOffset::ZERO);
    assert!(r.limit.is_some());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    /// Along any ray, a larger request never grants a smaller offset, every grant is on the
    /// ray and feasible, and a grant short of its request stops where the larger one does.
    #[test]
    fn the_feasible_pose_search_is_monotone(
        t in prop::array::uniform3(-0.12f64..0.12),
        r in prop::array::uniform3(-0.6f64..0.6),
        a in 0.05f64..1.0,
        b in 0.05f64..1.0,
    ) {
        let robot = Robot::seed();
        let cfg = GaitConfig::default_gait().posture;
        let feet = neutral_feet(&robot);
        let support = [true; 6];
        let stance = Stance { feet: &feet, support: Some(&support) };
        let dir = BodyOffset::new(Vector3::from(t), r[0], r[1], r[2]);
        let (lo, hi) = if a < b { (a, b) } else { (b, a) };
        let grant = |s: f64| scale_to_feasible(&robot, &stance, &BodyOffset::ZERO, &dir.scaled(s), &cfg)
            .unwrap();
        let (g_lo, q_lo, why_lo) = grant(lo);
        let (g_hi, _, why_hi) = grant(hi);
        // Scale of each grant along `dir` (the largest component fixes it).
        let along = |g: &BodyOffset| {
            let comps = [dir.translation.x, dir.translation.y, dir.translation.z, dir.roll, dir.pitch, dir.yaw];
            let vals = [g.translation.x, g.translation.y, g.translation.z, g.roll, g.pitch, g.yaw];
            let i = (0..6).max_by(|&i, &j| comps[i].abs().total_cmp(&comps[j].abs())).unwrap();
            let s = vals[i] / comps[i];
            for j in 0..6 {
                prop_assert!((vals[j] - s * comps[j]).abs() < 1e-9, "off the ray");
            }
            Ok(s)
        };
        let (s_lo, s_hi) = (along(&g_lo)?, along(&g_hi)?);
        prop_assert!(s_lo <= s_hi + 1e-9, "grant({lo}) = {s_lo} > grant({hi}) = {s_hi}");
        prop_assert!(s_lo <= lo + 1e-12 && s_hi <= hi + 1e-12);
        prop_assert!(solve(&robot, &stance, &g_lo, &cfg).is_ok());
        prop_assert_eq!(solve(&robot, &stance, &g_lo, &cfg).unwrap(), q_lo);
        if why_lo.is_some() {
            // Limited below `lo`: `hi` is limited at the same boundary.
            prop_assert!(why_hi.is_some());
            prop_assert!((s_lo - s_hi).abs() < 1e-6, "{s_lo} vs {s_hi}");
        } else {
            prop_assert!((s_lo - lo).abs() < 1e-12);
        }
    }
}

#[test]
fn walking_with_a_body_offset_solves_the_joints_for_the_offset_body() {
    let (robot, mut g) = setup();
    let tilt = BodyOffset::new(Vector3::new(0.0, 0.0, 0.01), 0.0, 0.08, 0.0);
    assert!(g.set_body(tilt).limit.is_none());
    let mut reached = false;
    for tick in 0..400 {
        let o = g.step(&GaitCommand::forward(0.05), DT).unwrap();
        reached |= o.body == tilt;
        // Joints solved for the generator's feet with the body at its offset.
        for (k, f) in feet_by_fk(&robot, &o.joints, &o.body).iter().enumerate() {
            if !o.held[k] {
                assert!((f - o.feet[k]).norm() < 1e-6, "tick {tick} leg {k}");
            }
        }
    }
    assert!(reached);
    assert!(!g.output().standing);
}

#[test]
fn every_leg_lifts_and_lowers_with_the_centre_of_mass_over_the_other_five() {
    for leg in LegId::ALL {
        let (robot, mut g) = setup();
        let height = robot.standing_height;
        g.lift_leg(Some(leg)).unwrap();
        let (mut top, mut worst) = (f64::NEG_INFINITY, f64::INFINITY);
        for _ in 0..250 {
            let o = g.step(&GaitCommand::forward(0.05), DT).unwrap();
            assert_eq!(o.lifted, Some(leg));
            // Walking waits while the leg is up.
            assert_eq!(o.limits.granted.step_length, 0.0);
            let f = feet_by_fk(&robot, &o.joints, &o.body)[leg.index()];
            top = top.max(f.z + height);
            worst = worst.min(static_margin(&robot, &g));
        }
        let cfg = g.posture();
        assert!(
            top > 0.9 * cfg.lift_height_m,
            "{leg}: foot rose {top} m only"
        );
        assert!(worst > 0.0, "{leg}: static margin fell to {worst} m");
        // While up, the margin over the other five is the lift margin.
        assert!(static_margin(&robot, &g) >= cfg.lift_margin_m - 1e-6);
        g.lift_leg(None).unwrap();
        for _ in 0..300 {
            g.step(&GaitCommand::STOP, DT).unwrap();
            worst = worst.min(static_margin(&robot, &g));
        }
        assert!(worst > 0.0, "{leg}: static margin fell to {worst} m");
        let o = g.output();
        assert_eq!(o.lifted, None);
        assert!(o.standing);
        assert_eq!(o.body, BodyOffset::ZERO);
        let feet = neutral_feet(&robot);
        for (k, f) in feet_by_fk(&robot, &o.joints, &o.body).iter().enumerate() {
            assert!((f - feet[k]).norm() < 1e-6);
        }
        // And it walks again.
        for _ in 0..100 {
            g.step(&GaitCommand::forward(0.05), DT).unwrap();
        }
        assert!(g.output().limits.granted.step_length > 0.0);
    }
}

#[test]
fn a_lift_while_walking_is_refused() {
    let (_, mut g) = setup();
    for _ in 0..50 {
        g.step(&GaitCommand::forward(0.05), DT).unwrap();
    }
    let e = g.lift_leg(Some(LegId::L1)).unwrap_err();
    assert!(e.to_string().contains("walking"), "{e}");
}

#[test]
fn a_pattern_switch_waits_until_the_robot_stands() {
    let (_, mut g) = setup();
    for _ in 0..50 {
        g.step(&GaitCommand::forward(0.05), DT).unwrap();
    }
    let wave = Pattern::named("wave").unwrap();
    g.set_pattern(wave).unwrap();
    assert_ne!(*g.pattern(), wave);
    let mut t = 0;
    while !g.step(&GaitCommand::STOP, DT).unwrap().standing {
        t += 1;
        assert!(t < 1000, "never stood");
    }
    assert_eq!(*g.pattern(), wave);
}

#[test]
fn bad_posture_settings_name_the_key() {
    let text =
        hexapod_gait::DEFAULT_GAIT_TOML.replace("max_speed_m_s = 0.05", "max_speed_m_s = -1.0");
    let e = GaitConfig::parse(&text, "gait.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("posture.max_speed_m_s"), "{e}");
    let text = hexapod_gait::DEFAULT_GAIT_TOML.replace("lift_height_m", "lift_hieght_m");
    let e = GaitConfig::parse(&text, "gait.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("lift_hieght_m"), "{e}");
    // The section is optional: without it, the defaults.
    let start = hexapod_gait::DEFAULT_GAIT_TOML.find("[posture]").unwrap();
    let cfg = GaitConfig::parse(&hexapod_gait::DEFAULT_GAIT_TOML[..start], "gait.toml").unwrap();
    assert_eq!(cfg.posture, GaitConfig::default_gait().posture);
}
