//! The URDF, read back by an independent parser (urdf-rs) and its joint chain composed from
//! the file's own origins and axes, puts every foot where the model's FK does.

use hexapod_kinematics::nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use hexapod_kinematics::urdf::{FOOT_RADIUS_M, joint_name, link_name};
use hexapod_kinematics::{LegId, Robot};
use proptest::prelude::*;

fn pose(o: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(o.xyz[0], o.xyz[1], o.xyz[2]),
        UnitQuaternion::from_euler_angles(o.rpy[0], o.rpy[1], o.rpy[2]),
    )
}

fn parsed() -> urdf_rs::Robot {
    urdf_rs::read_from_string(&Robot::seed().to_urdf()).expect("valid URDF")
}

/// Body ← foot of `leg` at angles `q`, composed from the URDF alone.
fn urdf_foot(u: &urdf_rs::Robot, leg: LegId, q: [f64; 3]) -> Vector3<f64> {
    let mut t = Isometry3::identity();
    for (k, angle) in q.iter().enumerate() {
        let j = u
            .joints
            .iter()
            .find(|j| j.name == joint_name(leg, k))
            .expect("joint");
        let axis = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        t = t * pose(&j.origin) * UnitQuaternion::from_scaled_axis(axis.normalize() * *angle);
    }
    let tibia = u
        .links
        .iter()
        .find(|l| l.name == link_name(leg, 2))
        .expect("tibia");
    let foot = tibia
        .collision
        .iter()
        .find(|c| matches!(c.geometry, urdf_rs::Geometry::Sphere { .. }))
        .expect("foot sphere");
    (t * pose(&foot.origin)).translation.vector
}

#[test]
fn urdf_has_the_models_links_masses_and_limits() {
    let robot = Robot::seed();
    let u = parsed();
    assert_eq!(u.links.len(), 19);
    assert_eq!(u.joints.len(), 18);
    let mass: f64 = u.links.iter().map(|l| l.inertial.mass.value).sum();
    assert!((mass - robot.total_mass()).abs() < 1e-9);
    for leg in LegId::ALL {
        for k in 0..3 {
            let j = u
                .joints
                .iter()
                .find(|j| j.name == joint_name(leg, k))
                .unwrap();
            let (lo, hi) = robot.leg(leg).links[k].limits;
            assert_eq!((j.limit.lower, j.limit.upper), (lo, hi));
        }
        let tibia = u
            .links
            .iter()
            .find(|l| l.name == link_name(leg, 2))
            .unwrap();
        assert!(tibia.collision.iter().any(|c| matches!(
            c.geometry,
            urdf_rs::Geometry::Sphere { radius } if radius == FOOT_RADIUS_M
        )));
    }
}

#[test]
fn urdf_feet_at_standing_are_the_normal_feet() {
    let robot = Robot::seed();
    let u = parsed();
    let q = robot.standing_angles().unwrap();
    for leg in LegId::ALL {
        let f = urdf_foot(&u, leg, q[leg.index()]);
        assert!((f - robot.normal_foot(leg)).norm() < 1e-9, "{leg}: {f:?}");
    }
}

proptest! {
    #[test]
    fn urdf_chain_matches_fk(a in -1.0..1.0f64, b in -1.0..1.0f64, c in -1.0..1.0f64, l in 0usize..6) {
        let robot = Robot::seed();
        let u = parsed();
        let leg = LegId::ALL[l];
        let q = [a, b, c];
        let fk = robot.leg(leg).foot_in_body(&q);
        let f = urdf_foot(&u, leg, q);
        prop_assert!((f - fk).norm() < 1e-9, "{leg} {q:?}: urdf {f:?}, fk {fk:?}");
    }
}
