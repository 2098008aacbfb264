//! ZMP, support polygon and stability margin.

use hexapod_kinematics::nalgebra::{Vector2, Vector3};
use hexapod_kinematics::{BodyPose, GRAVITY, MassPoint, Robot, SupportPolygon, zmp};
use proptest::prelude::*;

fn at_rest(robot: &Robot, pose: &BodyPose, q: &hexapod_kinematics::JointAngles) -> Vec<MassPoint> {
    robot
        .mass_points(pose, q)
        .iter()
        .map(|&(mass, position)| MassPoint {
            mass,
            position,
            accel: Vector3::zeros(),
        })
        .collect()
}

#[test]
fn at_rest_the_zmp_is_the_projected_centre_of_mass() {
    let r = Robot::seed();
    let q = r.standing_angles().unwrap();
    for pose in [
        r.standing_pose(),
        BodyPose::new(Vector3::new(1.0, -2.0, 0.14), 0.7, 0.1, -0.05),
    ] {
        let z = zmp(&at_rest(&r, &pose, &q), GRAVITY, 0.0).unwrap();
        let com = r.center_of_mass(&pose, &q);
        assert!((z - com.xy()).norm() < 1e-12);
    }
    // 19 bodies: the body and 18 links.
    assert_eq!(r.mass_points(&r.standing_pose(), &q).len(), 19);
}

#[test]
fn standing_robot_is_statically_stable() {
    let r = Robot::seed();
    let q = r.standing_angles().unwrap();
    let pose = r.standing_pose();
    let feet: Vec<Vector2<f64>> = r.feet_in_world(&pose, &q).iter().map(|p| p.xy()).collect();
    let poly = SupportPolygon::from_points(&feet);
    assert_eq!(poly.vertices().len(), 6);
    let z = zmp(&at_rest(&r, &pose, &q), GRAVITY, 0.0).unwrap();
    let m = poly.stability_margin(&z).unwrap();
    // The hexagon's nearest edge (front or rear pair, at |x| = 0.163 m) is ~0.16 m from a
    // CoM near the middle.
    assert!(m > 0.14 && m < 0.17, "{m}");
}

#[test]
fn cart_table_zmp_moves_against_the_acceleration() {
    // A point mass at height h accelerating at a: ZMP = x − h a / g (the cart-table model).
    let h = 0.2;
    let a = 3.0;
    let p = MassPoint {
        mass: 2.0,
        position: Vector3::new(0.1, 0.0, h),
        accel: Vector3::new(a, 0.0, 0.0),
    };
    let z = zmp(&[p], GRAVITY, 0.0).unwrap();
    assert!((z.x - (0.1 - h * a / GRAVITY)).abs() < 1e-12);
    // On a floor raised by 0.05 m, only the height above it counts.
    let z = zmp(&[p], GRAVITY, 0.05).unwrap();
    assert!((z.x - (0.1 - 0.15 * a / GRAVITY)).abs() < 1e-12);
    // In free fall there is no ZMP.
    let falling = MassPoint {
        accel: Vector3::new(0.0, 0.0, -GRAVITY),
        ..p
    };
    assert!(zmp(&[falling], GRAVITY, 0.0).is_none());
}

#[test]
fn zmp_outside_the_tripod_gives_a_negative_margin() {
    // Tripod {L1, L3, R2} of the standing robot, and a hard forward deceleration that throws
    // the ZMP ahead of the front foot.
    let r = Robot::seed();
    let q = r.standing_angles().unwrap();
    let pose = r.standing_pose();
    let feet = r.feet_in_world(&pose, &q);
    let tri: Vec<Vector2<f64>> = [0usize, 2, 4].iter().map(|&i| feet[i].xy()).collect();
    let poly = SupportPolygon::from_points(&tri);
    assert_eq!(poly.vertices().len(), 3);
    let bodies: Vec<MassPoint> = at_rest(&r, &pose, &q)
        .into_iter()
        .map(|b| MassPoint {
            accel: Vector3::new(-15.0, 0.0, 0.0),
            ..b
        })
        .collect();
    let z = zmp(&bodies, GRAVITY, 0.0).unwrap();
    let m = poly.stability_margin(&z).unwrap();
    assert!(z.x > 0.17 && m < 0.0, "zmp {z:?} margin {m}");
}

#[test]
fn margins_of_simple_polygons() {
    let square = SupportPolygon::from_points(&[
        Vector2::new(0.0, 0.0),
        Vector2::new(1.0, 0.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(0.0, 1.0),
        Vector2::new(0.5, 0.5), // interior point: not a vertex
    ]);
    assert_eq!(square.vertices().len(), 4);
    assert!((square.stability_margin(&Vector2::new(0.5, 0.5)).unwrap() - 0.5).abs() < 1e-12);
    assert!((square.stability_margin(&Vector2::new(0.9, 0.5)).unwrap() - 0.1).abs() < 1e-12);
    assert!((square.stability_margin(&Vector2::new(2.0, 0.5)).unwrap() + 1.0).abs() < 1e-12);
    assert!((square.stability_margin(&Vector2::new(4.0, 5.0)).unwrap() + 5.0).abs() < 1e-12);
}

#[test]
fn degenerate_supports() {
    let p = Vector2::new(0.3, 0.4);
    let none = SupportPolygon::from_points(&[]);
    assert!(none.is_empty() && none.stability_margin(&p).is_none());
    let one = SupportPolygon::from_points(&[Vector2::zeros()]);
    assert!((one.stability_margin(&p).unwrap() + 0.5).abs() < 1e-12);
    let two = SupportPolygon::from_points(&[Vector2::new(-1.0, 0.0), Vector2::new(1.0, 0.0)]);
    assert_eq!(two.vertices().len(), 2);
    assert!((two.stability_margin(&p).unwrap() + 0.4).abs() < 1e-12);
    assert!(two.stability_margin(&Vector2::new(0.2, 0.0)).unwrap().abs() < 1e-12);
    // Coincident and collinear feet collapse to a point or a segment.
    let same = SupportPolygon::from_points(&[Vector2::zeros(), Vector2::zeros()]);
    assert_eq!(same.vertices().len(), 1);
    let line = SupportPolygon::from_points(&[
        Vector2::new(0.0, 0.0),
        Vector2::new(1.0, 1.0),
        Vector2::new(2.0, 2.0),
    ]);
    assert_eq!(line.vertices().len(), 2);
}

proptest! {
    /// The margin is the distance to the boundary: inside, a disc of that radius around the
    /// point touches no edge's outside; the hull contains every input point.
    #[test]
    fn hull_contains_its_points(pts in prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 3..=6)) {
        let pts: Vec<Vector2<f64>> = pts.into_iter().map(|(x, y)| Vector2::new(x, y)).collect();
        let poly = SupportPolygon::from_points(&pts);
        if poly.vertices().len() >= 3 {
            for p in &pts {
                prop_assert!(poly.stability_margin(p).unwrap() >= -1e-9);
            }
            // Counter-clockwise, convex.
            let v = poly.vertices();
            for i in 0..v.len() {
                let (a, b, c) = (v[i], v[(i + 1) % v.len()], v[(i + 2) % v.len()]);
                prop_assert!((b - a).perp(&(c - b)) > 0.0);
            }
        }
    }
}
