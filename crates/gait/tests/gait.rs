//! The gait crate against the seed's equations, the constraints and the servos' limits.

use hexapod_gait::constraints::{Constraints, LegGeometry, Reason, Solver, extremes};
use hexapod_gait::optimize::NelderMead;
use hexapod_gait::{GaitConfig, GaitError, Generator, Pattern, SwingProfile};
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_kinematics::{GaitCommand, LegId, Robot};
use proptest::prelude::*;

fn geometry() -> LegGeometry {
    let robot = Robot::seed();
    LegGeometry::new(
        &robot,
        robot.standing_height,
        GaitConfig::default_gait().constraints,
    )
}

fn cmd(v: f64, phi: f64, theta: f64) -> GaitCommand {
    GaitCommand {
        step_length: v,
        direction: phi,
        rotation: theta,
    }
}

#[test]
fn extremes_are_the_seeds_equations_with_rotation_to_the_left() {
    let g = geometry();
    for (v, phi, th) in [
        (0.06f64, 0.3f64, 0.2f64),
        (0.04, -1.2, -0.3),
        (0.0, 0.0, 0.4),
    ] {
        // Eqs. 17.11–17.12 verbatim, with the seed's θ (positive turns right).
        let ts: f64 = -th;
        let (c, s) = ((ts / 2.0).cos(), (ts / 2.0).sin());
        let ext = extremes(g.normal(), &cmd(v, phi, th));
        for (leg, n) in g.normal().iter().enumerate() {
            let aep = Vector2::new(
                c * n.x + s * n.y + v / 2.0 * (phi - ts / 2.0).cos(),
                -s * n.x + c * n.y + v / 2.0 * (phi - ts / 2.0).sin(),
            );
            let pep = Vector2::new(
                c * n.x - s * n.y - v / 2.0 * (ts / 2.0 + phi).cos(),
                s * n.x + c * n.y - v / 2.0 * (ts / 2.0 + phi).sin(),
            );
            assert!((ext[leg][0] - aep).norm() < 1e-12);
            assert!((ext[leg][1] - pep).norm() < 1e-12);
        }
    }
}

#[test]
fn patterns_keep_a_support_triangle_and_their_duty() {
    for p in [Pattern::TRIPOD, Pattern::RIPPLE, Pattern::WAVE] {
        p.validate().unwrap();
        let n = 6000;
        for leg in 0..6 {
            let stance = (0..n)
                .filter(|&k| !p.in_swing(leg, k as f64 / n as f64))
                .count();
            assert!((stance as f64 / n as f64 - p.duty).abs() < 1e-3);
        }
        for k in 0..n {
            let up = (0..6)
                .filter(|&l| p.in_swing(l, k as f64 / n as f64))
                .count();
            assert!(up <= 3);
        }
    }
    // Tripod: {L1, L3, R2} and {R1, R3, L2}.
    let t = Pattern::TRIPOD;
    let groups: Vec<bool> = LegId::ALL
        .iter()
        .map(|l| t.in_swing(l.index(), 0.1))
        .collect();
    assert_eq!(groups, vec![true, false, true, false, true, false]);
    let bad = Pattern {
        duty: 0.3,
        ..Pattern::TRIPOD
    };
    assert!(bad.validate().is_err());
}

#[test]
fn a_modest_command_is_granted_as_is() {
    let g = geometry();
    let l = g.resolve(&cmd(0.05, 0.0, 0.0), Solver::Closed).unwrap();
    assert!(!l.limited(), "{l:?}");
    assert_eq!(l.granted, cmd(0.05, 0.0, 0.0));
}

#[test]
fn a_long_step_is_shortened_to_the_constraint_and_no_further() {
    let mut c = GaitConfig::default_gait().constraints;
    c.step_length_max = 1.0;
    let robot = Robot::seed();
    let g = LegGeometry::new(&robot, robot.standing_height, c);
    let l = g.resolve(&cmd(0.3, 0.0, 0.0), Solver::Closed).unwrap();
    let v = l.granted.step_length;
    assert!(v > 0.03 && v < 0.3, "{v}");
    assert!(matches!(
        l.step_length,
        Some(Reason::Reach { .. } | Reason::Domain { .. } | Reason::JointLimit { .. })
    ));
    assert!(g.violation(&l.granted).is_none());
    assert!(g.violation(&cmd(v + 1e-6, 0.0, 0.0)).is_some());
}

#[test]
fn a_turn_too_large_even_standing_lowers_theta() {
    let mut c = GaitConfig::default_gait().constraints;
    c.rotation_max = 3.0;
    let robot = Robot::seed();
    let g = LegGeometry::new(&robot, robot.standing_height, c);
    let l = g.resolve(&cmd(0.05, 0.0, 2.5), Solver::Closed).unwrap();
    assert_eq!(l.granted.step_length, 0.0);
    assert!(l.granted.rotation > 0.0 && l.granted.rotation < 2.5);
    assert!(l.rotation.is_some() && l.step_length.is_some());
    assert!(g.violation(&l.granted).is_none());
    assert!(
        g.violation(&cmd(0.0, 0.0, l.granted.rotation + 1e-6))
            .is_some()
    );
}

#[test]
fn bad_commands_are_errors() {
    let g = geometry();
    assert!(g.resolve(&cmd(f64::NAN, 0.0, 0.0), Solver::Closed).is_err());
    assert!(
        g.resolve(&cmd(0.1, f64::INFINITY, 0.0), Solver::Numeric)
            .is_err()
    );
    // A negative step walks the other way.
    let l = g.resolve(&cmd(-0.04, 0.0, 0.0), Solver::Closed).unwrap();
    assert!((l.granted.step_length - 0.04).abs() < 1e-12);
    assert!((l.granted.direction.abs() - std::f64::consts::PI).abs() < 1e-12);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]
    #[test]
    fn resolution_never_violates_and_never_lowers_more_than_needed(
        v in 0.0f64..0.25, phi in -3.2f64..3.2, theta in -0.6f64..0.6
    ) {
        let g = geometry();
        let want = cmd(v, phi, theta);
        let closed = g.resolve(&want, Solver::Closed).unwrap();
        let numeric = g.resolve(&want, Solver::Numeric).unwrap();
        for l in [&closed, &numeric] {
            let got = l.granted;
            prop_assert!(g.violation(&got).is_none(), "{:?} violates {:?}", got, g.violation(&got));
            prop_assert!(got.step_length <= want.step_length.min(0.12) + 1e-12);
            prop_assert!(got.rotation.abs() <= theta.abs() + 1e-12);
            // Bisection check: a hair more would break a constraint (unless nothing was lowered).
            if got.step_length < want.step_length.min(0.12) - 1e-6 && got.step_length > 0.0 {
                let more = GaitCommand { step_length: got.step_length + 1e-6, ..got };
                prop_assert!(g.violation(&more).is_some());
            }
            if got.rotation.abs() < theta.abs().min(0.5) - 1e-6 {
                let more = GaitCommand { rotation: got.rotation + got.rotation.signum().max(0.0).max(theta.signum()) * 1e-6, ..got };
                prop_assert!(g.violation(&more).is_some());
            }
        }
        // The closed forms and the numeric solver agree.
        prop_assert!((closed.granted.step_length - numeric.granted.step_length).abs() < 1e-6,
            "closed {:?} numeric {:?}", closed.granted, numeric.granted);
        prop_assert!((closed.granted.rotation - numeric.granted.rotation).abs() < 1e-6);
    }
}

#[test]
fn swing_profile_lands_softly_and_passes_its_knots() {
    let p = SwingProfile::default();
    assert_eq!(p.height(0.0), 0.0);
    assert_eq!(p.height(1.0), 0.0);
    let h = 1e-6;
    assert!(
        p.height(h).abs() < 1e-9 && p.height(1.0 - h).abs() < 1e-9,
        "zero slope at the ends"
    );
    let n = p.heights.len();
    for (k, &z) in p.heights.iter().enumerate() {
        assert!((p.height((k + 1) as f64 / (n + 1) as f64) - z).abs() < 1e-12);
    }
    let top = p.heights.iter().cloned().fold(0.0, f64::max);
    for k in 0..=1000 {
        let z = p.height(k as f64 / 1000.0);
        assert!((-1e-12..=top + 1e-12).contains(&z), "no overshoot: {z}");
    }
    assert!(SwingProfile { heights: vec![] }.validate().is_err());
    assert!(
        SwingProfile {
            heights: vec![0.02, -0.01]
        }
        .validate()
        .is_err()
    );
}

/// Joint-angle change per tick must stay within what the servos can do: ω_max = 7.1574 −
/// 8.2921 |τ| rad/s (SPEC §2) at a 0.2 N·m load, 5.50 rad/s.
const OMEGA_MAX: f64 = 7.1574 - 8.2921 * 0.2;

fn run(
    gait: &mut Generator,
    robot: &Robot,
    cmds: &[(GaitCommand, f64)],
    dt: f64,
) -> Vec<[Vector2<f64>; 6]> {
    let mut q_prev = robot.ik_body(&gait.output().feet).unwrap();
    let mut xy = Vec::new();
    for (c, dur) in cmds {
        for _ in 0..(dur / dt).round() as usize {
            let out = gait.step(c, dt).unwrap().clone();
            let q = robot
                .ik_body(&out.feet)
                .expect("every foot target is reachable");
            for l in 0..6 {
                for j in 0..3 {
                    let dq = (q[l][j] - q_prev[l][j]).abs();
                    assert!(
                        dq <= OMEGA_MAX * dt + 1e-9,
                        "leg {l} joint {j}: {dq} rad in one tick"
                    );
                }
            }
            q_prev = q;
            xy.push(out.feet.map(|f| f.xy()));
        }
    }
    xy
}

#[test]
fn walking_moves_the_stance_feet_back_at_the_commanded_speed() {
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let mut gait = Generator::new(&robot, &cfg).unwrap();
    let dt = 0.02;
    let v = 0.05;
    let xy = run(&mut gait, &robot, &[(cmd(v, 0.0, 0.0), 3.24)], dt);
    // In the third cycle, a stance foot moves back at v per stance phase (half a cycle).
    let speed = v / (0.5 * cfg.period_s);
    let out = gait.output().clone();
    let k = xy.len() - 1;
    let mut checked = 0;
    for (leg, (now, before)) in xy[k].iter().zip(&xy[k - 1]).enumerate() {
        // A foot well into its stance: on the ground, and it was a tick ago too.
        if !out.swinging[leg] && (out.feet[leg].z + robot.standing_height).abs() < 1e-12 {
            let vel = (now - before) / dt;
            if vel.norm() > 0.0 {
                assert!(
                    (vel.x + speed).abs() < 1e-9 && vel.y.abs() < 1e-9,
                    "leg {leg}: {vel}"
                );
                checked += 1;
            }
        }
    }
    assert!(checked >= 2, "{checked} stance feet checked");
}

#[test]
fn swing_clears_the_ground_by_the_profile() {
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let mut gait = Generator::new(&robot, &cfg).unwrap();
    let mut top: f64 = 0.0;
    for _ in 0..200 {
        let out = gait.step(&cmd(0.05, 0.0, 0.0), 0.005).unwrap();
        for f in &out.feet {
            top = top.max(f.z + robot.standing_height);
        }
    }
    let want = cfg.swing.heights.iter().cloned().fold(0.0, f64::max);
    assert!(
        (top - want).abs() < 0.002,
        "peak {top} m vs profile {want} m"
    );
}

#[test]
fn reversals_turns_and_stops_stay_within_the_servos() {
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let mut gait = Generator::new(&robot, &cfg).unwrap();
    let dt = 0.02;
    let plan = [
        (cmd(0.06, 0.0, 0.0), 1.3),
        (cmd(0.06, std::f64::consts::PI, 0.0), 1.1), // reversal mid-cycle
        (cmd(0.0, 0.0, 0.3), 1.25),                  // turn in place
        (cmd(0.04, 1.2, -0.2), 0.9),
        (GaitCommand::STOP, 4.0),
    ];
    let xy = run(&mut gait, &robot, &plan, dt);
    // Stopped: every foot back at its normal position, and the generator stands still.
    let out = gait.output();
    let off = out
        .feet
        .iter()
        .zip(gait.geometry().normal())
        .map(|(f, n)| (f.xy() - n).norm() + (f.z + robot.standing_height).abs())
        .fold(0.0, f64::max);
    assert!(
        out.standing,
        "not standing: feet up to {off} m off, swinging {:?}, held {:?}",
        out.swinging, out.held
    );
    for (f, n) in xy.last().unwrap().iter().zip(gait.geometry().normal()) {
        assert!((f - n).norm() < 1e-4, "{f} vs {n}");
    }
}

#[test]
fn positive_rotation_turns_left() {
    let robot = Robot::seed();
    let mut gait = Generator::new(&robot, &GaitConfig::default_gait()).unwrap();
    let dt = 0.01;
    for _ in 0..150 {
        gait.step(&cmd(0.0, 0.0, 0.3), dt).unwrap();
    }
    let before = gait.output().clone();
    let after = gait.step(&cmd(0.0, 0.0, 0.3), dt).unwrap();
    for leg in 0..6 {
        if !before.swinging[leg] && !after.swinging[leg] {
            // A foot on the ground turns clockwise in the body frame when the body turns left.
            let (a, b) = (before.feet[leg].xy(), after.feet[leg].xy());
            assert!(a.perp(&b) < 0.0, "leg {leg}");
        }
    }
}

#[test]
fn gait_settings_errors_name_the_key() {
    let text = hexapod_gait::DEFAULT_GAIT_TOML.replace("period_s = 1.0", "period_s = -1.0");
    match GaitConfig::parse(&text, "gait.toml") {
        Err(GaitError::Invalid { file, key, .. }) => {
            assert_eq!(file, "gait.toml");
            assert_eq!(key, "period_s");
        }
        other => panic!("{other:?}"),
    }
    let text =
        hexapod_gait::DEFAULT_GAIT_TOML.replace("pattern = \"tripod\"", "pattern = \"gallop\"");
    let e = GaitConfig::parse(&text, "gait.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("pattern") && e.contains("gallop"), "{e}");
    let e = GaitConfig::parse("period_s = [", "gait.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("gait.toml"), "{e}");
    let custom = hexapod_gait::DEFAULT_GAIT_TOML.replace(
        "pattern = \"tripod\"",
        "pattern = { duty = 0.75, swing_start = [0.0, 0.25, 0.5, 0.5, 0.75, 0.0] }",
    );
    let cfg = GaitConfig::parse(&custom, "gait.toml").unwrap();
    assert_eq!(cfg.pattern().unwrap().duty, 0.75);
}

proptest! {
    #[test]
    fn gait_settings_parser_never_panics(s in "\\PC{0,200}") {
        let _ = GaitConfig::parse(&s, "fuzz.toml");
    }
}

#[test]
fn nelder_mead_finds_known_minima() {
    let rosen = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
    let nm = NelderMead {
        initial_step: 0.1,
        max_evals: 5000,
        ..NelderMead::default()
    };
    let m = nm.minimize(rosen, &[-1.2, 1.0]);
    assert!(
        (m.x[0] - 1.0).abs() < 1e-4 && (m.x[1] - 1.0).abs() < 1e-4,
        "{m:?}"
    );
    let bowl = |x: &[f64]| {
        x.iter()
            .enumerate()
            .map(|(i, v)| (i as f64 + 1.0) * (v - 0.1 * i as f64).powi(2))
            .sum::<f64>()
    };
    let m = nm.minimize(bowl, &[0.5; 5]);
    for (i, v) in m.x.iter().enumerate() {
        assert!((v - 0.1 * i as f64).abs() < 1e-4, "{m:?}");
    }
    // A non-finite cost is rejected, not followed.
    let m = nm.minimize(
        |x: &[f64]| {
            if x[0] < 0.0 {
                f64::NAN
            } else {
                (x[0] - 1.0).powi(2)
            }
        },
        &[0.5],
    );
    assert!((m.x[0] - 1.0).abs() < 1e-4);
}

#[test]
fn batched_nelder_mead_takes_the_sequential_steps() {
    let rosen = |x: &[f64]| (1.0 - x[0]).powi(2) + 100.0 * (x[1] - x[0] * x[0]).powi(2);
    let nm = NelderMead {
        initial_step: 0.1,
        max_evals: 5000,
        ..NelderMead::default()
    };
    let seq = nm.minimize(rosen, &[-1.2, 1.0]);
    for speculate in [1, 2, 4] {
        let mut batches = 0;
        let m = nm.minimize_batch(
            |xs: &[Vec<f64>], out: &mut Vec<f64>| {
                batches += 1;
                out.extend(xs.iter().map(|x| rosen(x)));
            },
            &[-1.2, 1.0],
            speculate,
        );
        // The same path: the same minimum to the bit, in as many iterations.
        assert_eq!(
            (m.x.clone(), m.f, m.iterations),
            (seq.x.clone(), seq.f, seq.iterations)
        );
        assert!((m.x[0] - 1.0).abs() < 1e-4 && (m.x[1] - 1.0).abs() < 1e-4);
        if speculate == 1 {
            assert_eq!(m.evals, seq.evals);
        } else {
            // More points evaluated, in fewer rounds.
            assert!(
                m.evals > seq.evals && batches < seq.evals,
                "{m:?} in {batches} batches"
            );
        }
    }
}

#[test]
fn constraints_default_matches_the_seed() {
    let c = Constraints::default();
    assert_eq!((c.reach_min, c.reach_max, c.domain_x), (0.01, 0.17, 0.095));
}

proptest! {
    /// The joint-limit shortcut: every point of a leg's reachable disk is one the inverse
    /// kinematics reaches at the stance height.
    #[test]
    fn the_reachable_disks_hold_only_reachable_points(
        leg in 0usize..6, r in 0.0f64..1.0, a in 0.0f64..std::f64::consts::TAU,
        height in prop::sample::select(vec![1.0, 0.7, 1.2]),
    ) {
        // At the stance height and at others: at 1.2 times it the joint limits come within
        // 2–2.5 cm of the normal positions.
        let robot = Robot::seed();
        let g = LegGeometry::new(
            &robot,
            height * robot.standing_height,
            GaitConfig::default_gait().constraints,
        );
        let id = LegId::ALL[leg];
        let radius = g.reachable_radius(id);
        let p = g.normal()[leg] + Vector2::new(a.cos(), a.sin()) * (r.sqrt() * radius);
        let target = hexapod_kinematics::nalgebra::Vector3::new(p.x, p.y, -g.height());
        prop_assert!(g.robot().leg(id).ik_body(&target).is_ok(), "{id} at {p:?} ({radius} m disk)");
    }
}

#[test]
fn the_reachable_disks_cover_a_stride() {
    // Wide enough that a stride of the default gait (0.05 m, AEP and PEP 2.5 cm from the
    // normal position) needs no inverse kinematics to pass the joint limits.
    let g = geometry();
    for id in LegId::ALL {
        let r = g.reachable_radius(id);
        assert!(r > 0.03, "{id}: {r} m");
    }
}
