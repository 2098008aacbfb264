//! Forward and inverse kinematics against the seed's geometry and its errata (SPEC §1).

use std::f64::consts::{FRAC_PI_2, PI};

use hexapod_kinematics::nalgebra::{Matrix3, Point3, Rotation3, Translation3, Vector3};
use hexapod_kinematics::{BodyPose, IkError, Joint, LegId, Robot, Transform, dh_transform};
use proptest::prelude::*;

fn robot() -> Robot {
    Robot::seed()
}

fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol
}

#[test]
fn zero_angles_give_the_same_stance_on_all_six_legs() {
    let r = robot();
    for l in LegId::ALL {
        let foot = r.leg(l).foot_in_leg(&[0.0; 3]);
        // Femur level, tibia vertical: out by coxa + femur, 1 cm to the side (d = −1 cm), down
        // by the tibia (SPEC §1: (9.3, 1.0, −14.5) cm for the front/rear legs).
        let coxa = if l.is_middle() { 0.054 } else { 0.038 };
        let expected = Vector3::new(coxa + 0.055, 0.01, -0.145);
        assert!(close(&foot, &expected, 1e-12), "{l}: {foot:?}");
    }
}

#[test]
fn erratum_middle_coxa_alpha_180_literally_puts_the_foot_above_the_mount() {
    // Table 5.3 taken literally: coxa α = 180°.
    let r = robot();
    let leg = r.leg(LegId::L2);
    let l = &leg.links;
    let t = dh_transform(PI, 0.0, 0.0, 0.0)
        * dh_transform(l[1].alpha, l[1].a, l[1].d, 0.0)
        * dh_transform(l[2].alpha, l[2].a, l[2].d, l[2].theta_offset);
    let foot = t * Point3::new(0.145, 0.0, 0.0);
    assert!(
        (foot.z - 0.145).abs() < 1e-12,
        "literal table: foot z = {}",
        foot.z
    );
    // The model's resolution (α = 0, sign of the servo handled as a servo direction): below.
    assert!((leg.foot_in_leg(&[0.0; 3]).z + 0.145).abs() < 1e-12);
    // The middle coxa keeps its 5.4 cm length.
    assert_eq!(l[1].a, 0.054);
}

#[test]
fn erratum_dh_matrix_is_craigs_modified_form() {
    // Compose RotX(α) TransX(a) RotZ(θ) TransZ(d) from primitives.
    for &(alpha, a, d, theta) in &[
        (0.0, 0.0, 0.0, 0.3),
        (FRAC_PI_2, 0.038, -0.01, -0.7),
        (PI, 0.055, 0.0, 1.2 + FRAC_PI_2),
        (0.4, 0.1, 0.2, -2.0),
    ] {
        let composed =
            Transform::from_parts(
                Translation3::identity(),
                Rotation3::from_axis_angle(&Vector3::x_axis(), alpha),
            ) * Transform::from_parts(Translation3::new(a, 0.0, 0.0), Rotation3::identity())
                * Transform::from_parts(
                    Translation3::identity(),
                    Rotation3::from_axis_angle(&Vector3::z_axis(), theta),
                )
                * Transform::from_parts(Translation3::new(0.0, 0.0, d), Rotation3::identity());
        let ours = dh_transform(alpha, a, d, theta);
        assert!((composed.to_homogeneous() - ours.to_homogeneous()).norm() < 1e-12);
        let r = ours.rotation.matrix();
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
    }
    // The seed's printed eq. 5.12 (rows 2–3 with cos α / sin α swapped and repeated) is not a
    // rotation at α = 90°.
    let (alpha, theta) = (FRAC_PI_2, 0.3_f64);
    let (sa, ca, st, ct) = (alpha.sin(), alpha.cos(), theta.sin(), theta.cos());
    #[rustfmt::skip]
    let printed = Matrix3::new(
        ct, -st, 0.0,
        st * ca, ct * sa, -sa,
        st * ca, ct * sa, ca,
    );
    assert!((printed.transpose() * printed - Matrix3::identity()).norm() > 0.5);
}

#[test]
fn erratum_theta1_is_atan2_of_y_and_x() {
    let r = robot();
    let leg = r.leg(LegId::L1);
    // Targets all around the front of the leg and at several heights: θ1 does not depend on z
    // (eq. 6.19's atan(z/x) would) and follows the azimuth through all four sign cases of
    // (x, y) reachable within ±90°.
    for &az in &[-1.2_f64, -0.5, 0.0, 0.4, 1.3] {
        let mut th1: Option<f64> = None;
        for &z in &[-0.16, -0.12, -0.08] {
            let rho = 0.12;
            // Point on the leg's plane, which is 1 cm to the side of the coxa axis.
            let p = Vector3::new(
                rho * az.cos() - 0.01 * az.sin(),
                rho * az.sin() + 0.01 * az.cos(),
                z,
            );
            let q = leg.ik_leg(&p).expect("reachable");
            assert!((q[0] - az).abs() < 1e-12, "az {az} z {z}: θ1 {}", q[0]);
            if let Some(t) = th1 {
                assert!((t - q[0]).abs() < 1e-12);
            }
            th1 = Some(q[0]);
        }
    }
    // A target behind-left of the mount (x < 0, y > 0) is out of the coxa's ±90°, whichever way
    // atan would have folded it.
    assert!(matches!(
        leg.ik_leg(&Vector3::new(-0.1, 0.05, -0.12)),
        Err(IkError::JointLimit {
            joint: Joint::Coxa,
            ..
        })
    ));
}

#[test]
fn erratum_r2_is_on_the_right_side() {
    let r = robot();
    let m = r.leg(LegId::R2).mount.translation.vector;
    assert_eq!((m.x, m.y), (0.0, -0.0625));
    assert!(r.normal_foot(LegId::R2).y < -0.1);
}

#[test]
fn erratum_tibia_is_0_145_m() {
    let r = robot();
    for l in LegId::ALL {
        assert_eq!(r.leg(l).foot_offset, 0.145);
    }
}

#[test]
fn erratum_yaw_pitch_roll_convention() {
    // Yaw turns about the world vertical: body x → world y at +90°.
    let p = BodyPose::new(Vector3::zeros(), FRAC_PI_2, 0.0, 0.0);
    assert!(close(&(p.rotation() * Vector3::x()), &Vector3::y(), 1e-12));
    // Positive pitch lowers the nose (about body y), positive roll lowers the right side.
    let p = BodyPose::new(Vector3::zeros(), 0.0, 0.3, 0.0);
    assert!((p.rotation() * Vector3::x()).z < 0.0);
    let p = BodyPose::new(Vector3::zeros(), 0.0, 0.0, 0.3);
    assert!((p.rotation() * Vector3::y()).z > 0.0);
    // Z-Y-X order: R = Rz(yaw) Ry(pitch) Rx(roll).
    let (y, pi, ro) = (0.4, -0.2, 0.7);
    let expected = Rotation3::from_axis_angle(&Vector3::z_axis(), y)
        * Rotation3::from_axis_angle(&Vector3::y_axis(), pi)
        * Rotation3::from_axis_angle(&Vector3::x_axis(), ro);
    let got = BodyPose::new(Vector3::zeros(), y, pi, ro).rotation();
    assert!((expected.matrix() - got.matrix()).norm() < 1e-12);
}

#[test]
fn every_app_e_target_is_reachable() {
    // App. E: targets for the left middle leg in a body-aligned frame at its mount, cm.
    let r = robot();
    let leg = r.leg(LegId::L2);
    let mount = leg.mount.translation.vector;
    let mut targets = Vec::new();
    for x in (-8..=8).step_by(2) {
        targets.push((x as f64, 10.0, -16.0));
    }
    for y in 1..=16 {
        targets.push((0.0, y as f64, -16.0));
    }
    for z in -16..=-11 {
        targets.push((0.0, 10.0, z as f64));
    }
    for (x, y, z) in targets {
        let body = mount + Vector3::new(x, y, z) / 100.0;
        let q = leg
            .ik_body(&body)
            .unwrap_or_else(|e| panic!("App. E target ({x}, {y}, {z}) cm: {e}"));
        assert!(close(&leg.foot_in_body(&q), &body, 1e-9));
    }
}

#[test]
fn standing_pose_puts_feet_on_the_floor_at_their_normal_positions() {
    let r = robot();
    let q = r.standing_angles().unwrap();
    let feet = r.feet_in_world(&r.standing_pose(), &q);
    for l in LegId::ALL {
        assert!(feet[l.index()].z.abs() < 1e-12);
        assert!(close(
            &r.feet_in_body(&q)[l.index()],
            &r.normal_foot(l),
            1e-12
        ));
    }
}

#[test]
fn unreachable_targets_are_typed_errors() {
    let r = robot();
    let leg = r.leg(LegId::R3);
    let far = leg.mount * Point3::new(0.5, 0.0, -0.1);
    assert!(matches!(
        leg.ik_body(&far.coords),
        Err(IkError::OutOfReach { leg: LegId::R3, .. })
    ));
    let on_axis = Vector3::new(0.0, 0.0, -0.1);
    assert!(matches!(
        leg.ik_leg(&on_axis),
        Err(IkError::TooClose { .. })
    ));
    assert!(matches!(
        leg.ik_leg(&Vector3::new(f64::NAN, 0.0, 0.0)),
        Err(IkError::NonFinite { .. })
    ));
    let msg = leg.ik_body(&far.coords).unwrap_err().to_string();
    assert!(msg.starts_with("leg R3:"), "{msg}");
}

fn leg_strategy() -> impl Strategy<Value = LegId> {
    prop::sample::select(LegId::ALL.to_vec())
}

/// Joint angles inside the limits, kept 1e-3 rad away from them and from the tibia's
/// straight/folded singularities so that the inverse is unique and well conditioned.
fn angles_strategy() -> impl Strategy<Value = [f64; 3]> {
    let m = FRAC_PI_2 - 1e-3;
    (-m..m, -m..m, -m..m)
        .prop_map(|(a, b, c)| [a, b, c])
        .prop_filter("well conditioned", |q| {
            (q[2].abs() - FRAC_PI_2).abs() > 1e-2
        })
}

proptest! {
    // About a third of the random joint angles put the foot under the body, where
    // `ik_of_fk_is_identity` does not apply and rejects the case: allow for that many rejects
    // (the default of 1024 fails one run in about forty).
    #![proptest_config(ProptestConfig {
        cases: 2000,
        max_global_rejects: 20_000,
        ..ProptestConfig::default()
    })]

    #[test]
    fn fk_of_ik_is_identity(leg in leg_strategy(), q in angles_strategy()) {
        let r = robot();
        let model = r.leg(leg);
        let target = model.foot_in_leg(&q);
        let q2 = model.ik_leg(&target).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert!((model.foot_in_leg(&q2) - target).norm() < 1e-9);
    }

    /// Where the foot is outside the coxa axis (the whole walking workspace) the solution is
    /// unique; with the foot under the body a second coxa angle ~π away may reach the same
    /// point, and the IK prefers the foot-outside configuration.
    #[test]
    fn ik_of_fk_is_identity(leg in leg_strategy(), q in angles_strategy()) {
        let r = robot();
        let model = r.leg(leg);
        let fr = model.frames(&q);
        let in_coxa = fr.links[0].inverse() * Point3::from(fr.foot);
        prop_assume!(in_coxa.x > 1e-3);
        let q2 = model.ik_leg(&model.foot_in_leg(&q)).map_err(|e| TestCaseError::fail(e.to_string()))?;
        for j in 0..3 {
            prop_assert!((q2[j] - q[j]).abs() < 1e-6, "joint {}: {} vs {}", j, q2[j], q[j]);
        }
    }

    #[test]
    fn ik_in_body_and_world_frames(
        leg in leg_strategy(), q in angles_strategy(),
        x in -1.0..1.0f64, y in -1.0..1.0f64, z in 0.0..0.3f64,
        yaw in -PI..PI, pitch in -0.5..0.5f64, roll in -0.5..0.5f64,
    ) {
        let r = robot();
        let pose = BodyPose::new(Vector3::new(x, y, z), yaw, pitch, roll);
        let model = r.leg(leg);
        let world = pose.transform() * Point3::from(model.foot_in_body(&q));
        let q2 = r.ik_world(&pose, leg, &world.coords).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let back = pose.transform() * Point3::from(model.foot_in_body(&q2));
        prop_assert!((back - world).norm() < 1e-9);
    }

    #[test]
    fn ik_never_returns_nan_or_out_of_limits(
        leg in leg_strategy(), x in -0.4..0.4f64, y in -0.4..0.4f64, z in -0.4..0.4f64,
    ) {
        let r = robot();
        let model = r.leg(leg);
        let target = Vector3::new(x, y, z);
        match model.ik_leg(&target) {
            Ok(q) => {
                for j in Joint::ALL {
                    let (lo, hi) = model.links[j.index()].limits;
                    prop_assert!(q[j.index()].is_finite() && lo <= q[j.index()] && q[j.index()] <= hi);
                }
                prop_assert!((model.foot_in_leg(&q) - target).norm() < 1e-9);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}

proptest! {
    #[test]
    fn foot_velocity_is_the_derivative_of_fk(
        leg in leg_strategy(), q in angles_strategy(), qd in prop::array::uniform3(-5.0..5.0f64),
    ) {
        let r = robot();
        let model = r.leg(leg);
        let h = 1e-6;
        let at = |t: f64| model.foot_in_leg(&std::array::from_fn(|i| q[i] + t * qd[i]));
        let fd = (at(h) - at(-h)) / (2.0 * h);
        prop_assert!((model.foot_velocity(&q, &qd) - fd).norm() < 1e-7 * (1.0 + fd.norm()));
    }
}

#[test]
fn leg_odometry_recovers_a_known_body_motion() {
    use hexapod_kinematics::nalgebra::{Rotation2, Vector2};
    let robot = Robot::seed();
    let before = robot.standing_angles().unwrap();
    let feet = robot.feet_in_body(&before);
    for (d, psi) in [
        (Vector2::new(0.01, 0.0), 0.0),
        (Vector2::new(0.004, -0.003), 0.02),
        (Vector2::zeros(), -0.03),
    ] {
        // Feet fixed on the floor, seen from the moved body: R(−ψ)(p − d).
        let r = Rotation2::new(-psi);
        let after_feet = feet.map(|p| {
            let xy = r * (p.xy() - d);
            hexapod_kinematics::nalgebra::Vector3::new(xy.x, xy.y, p.z)
        });
        let after = robot.ik_body(&after_feet).unwrap();
        let (got_d, got_psi) = robot
            .leg_odometry(&before, &after, &[true, false, true, false, true, false])
            .unwrap();
        assert!((got_d - d).norm() < 1e-9, "{got_d} vs {d}");
        assert!((got_psi - psi).abs() < 1e-9);
    }
    assert!(
        robot
            .leg_odometry(&before, &before, &[true, true, false, false, false, false])
            .is_none()
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    /// The six-at-once inverse kinematics against each leg's search over its candidates (in
    /// the C library's arithmetic), for foot targets around the normal positions out to well
    /// beyond the reach (so that some legs fail): the same legs solve, to the same angles within
    /// 1e-12 rad, and the others fail with the same error.
    #[test]
    fn six_legs_at_once_agree_with_each_leg(
        offsets in prop::array::uniform6((-0.15..0.15f64, -0.15..0.15f64, -0.12..0.12f64)),
    ) {
        let r = robot();
        let feet: [Vector3<f64>; 6] = std::array::from_fn(|i| {
            let (x, y, z) = offsets[i];
            r.normal_feet()[i] + Vector3::new(x, y, z)
        });
        let each = r.ik_body_each(&feet);
        let first = r.ik_body_first(&feet);
        for (i, l) in LegId::ALL.iter().enumerate() {
            let leg = r.leg(*l);
            // Where the lanes answer, a leg alone answers the same, to the bit, and so does its
            // lane alone and `ik_body_each` (an AVX2 build where the CPU has one; where its lanes
            // refuse a leg it searches, so the two builds' lanes are compared bit for bit, refusals
            // included, in the `six` module's tests).
            let bits = |q: Option<[f64; 3]>| q.map(|q| q.map(f64::to_bits));
            prop_assert_eq!(bits(first[i]), bits(r.ik_body_first_one(*l, &feet[i])), "{}", l);
            if let Some(q) = first[i] {
                let alone = leg.ik_body(&feet[i]).unwrap();
                prop_assert_eq!(q.map(f64::to_bits), alone.map(f64::to_bits), "{}", l);
                prop_assert_eq!(bits(Some(q)), bits(each[i].as_ref().ok().copied()), "{}", l);
            }
            let search = leg.ik_leg_search(&leg.to_leg_frame(&feet[i]));
            match (&each[i], search) {
                (Ok(a), Ok(b)) => {
                    for j in 0..3 {
                        prop_assert!((a[j] - b[j]).abs() < 1e-12, "{l} joint {j}: {} vs {}", a[j], b[j]);
                    }
                }
                (Err(a), Err(b)) => prop_assert_eq!(a, &b),
                (a, b) => prop_assert!(false, "{l}: {a:?} vs {b:?}"),
            }
        }
    }
}

/// The six-at-once solution of the standing feet is the standing pose, and a non-finite target
/// fails only its own leg.
#[test]
fn six_legs_at_once_standing_and_bad_targets() {
    let r = robot();
    let q = r.ik_body(r.normal_feet()).unwrap();
    for (fk, np) in r.feet_in_body(&q).iter().zip(r.normal_feet()) {
        assert!(close(fk, np, 1e-12));
    }
    let mut feet = *r.normal_feet();
    feet[2].x = f64::NAN;
    let each = r.ik_body_each(&feet);
    assert!(each[2].is_err());
    assert!(each.iter().enumerate().all(|(i, e)| i == 2 || e.is_ok()));
}
