//! Calibration and floor projection against the seed's numbers (Table 15.1, Table D.1) and
//! against synthetic cameras with known truth.

use hexapod_vision::calib::{
    CalibError, FloorMap, FloorPair, Homography, ProjectionMatrix, SEED_FLOOR_PAIRS,
    SEED_FLOOR_Z_M, floor_plane,
};
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, Vector2, Vector3};
use proptest::prelude::*;

/// Table 15.1: image point, true floor point (cm), the seed's back-projection (cm).
const TABLE_15_1: [([f64; 2], [f64; 2], [f64; 2]); 13] = [
    ([179.0, 102.0], [31.3, 0.0], [31.0346, -0.3017]),
    ([286.0, 137.0], [25.5, -8.4], [25.0801, -8.6430]),
    ([77.0, 72.0], [37.4, 10.7], [38.3527, 10.9873]),
    ([114.0, 102.0], [31.3, 5.8], [31.3429, 5.7875]),
    ([273.0, 67.0], [37.4, -9.5], [37.7493, -9.3715]),
    ([180.0, 63.0], [40.2, 0.0], [39.6237, -0.1325]),
    ([181.0, 35.0], [47.8, 0.0], [47.8714, -0.0041]),
    ([79.0, 149.0], [23.6, 7.0], [23.6029, 7.4844]),
    ([270.0, 197.0], [18.6, -5.9], [18.0399, -6.5703]),
    ([70.0, 52.0], [44.7, 13.4], [44.1419, 13.1720]),
    ([0.0, 189.0], [18.8, 12.6], [18.4903, 12.3704]),
    ([175.0, 159.0], [22.2, 0.0], [22.2236, -0.2861]),
    ([267.0, 44.0], [44.7, -10.4], [43.7537, -9.5359]),
];

fn seed_plane() -> nalgebra::Vector4<f64> {
    // The seed's A = [0 0 −10.82 −162.3] (cm) is z = −15 cm, i.e. height 0.15 m, level.
    floor_plane(-SEED_FLOOR_Z_M, 0.0, 0.0)
}

#[test]
fn table_d1_and_table_15_1_agree() {
    for (pair, (uv, truth, _)) in SEED_FLOOR_PAIRS.iter().zip(TABLE_15_1) {
        assert_eq!(pair.image_px, uv);
        for (m, cm) in pair.floor_m.iter().zip(truth) {
            assert!((m * 100.0 - cm).abs() < 1e-9);
        }
    }
}

#[test]
fn seed_projection_reproduces_table_15_1() {
    let p = ProjectionMatrix::seed();
    let plane = seed_plane();
    let (mut worst_seed, mut worst_truth, mut sum_truth) = (0.0f64, 0.0f64, 0.0);
    for (uv, truth, seed) in TABLE_15_1 {
        let q = p
            .back_project(&Vector2::new(uv[0], uv[1]), &plane)
            .expect("ray meets the floor");
        assert!((q.z - SEED_FLOOR_Z_M).abs() < 1e-12, "on the floor plane");
        let cm = Vector2::new(q.x, q.y) * 100.0;
        worst_seed = worst_seed.max((cm - Vector2::new(seed[0], seed[1])).norm());
        let e = (cm - Vector2::new(truth[0], truth[1])).norm();
        worst_truth = worst_truth.max(e);
        sum_truth += e;
    }
    assert!(
        worst_seed < 0.03,
        "seed's column within 0.03 cm: {worst_seed}"
    );
    assert!(
        worst_truth < 1.3,
        "true points within 1.3 cm: {worst_truth}"
    );
    assert!(sum_truth / 13.0 < 0.6);
}

#[test]
fn homography_fits_table_d1_better_than_the_seed() {
    let h = Homography::fit(&SEED_FLOOR_PAIRS).unwrap();
    let (mut worst, mut sum) = (0.0f64, 0.0);
    for pr in &SEED_FLOOR_PAIRS {
        let xy = h.to_floor(&Vector2::from(pr.image_px)).unwrap();
        let e = (xy - Vector2::from(pr.floor_m)).norm() * 100.0;
        worst = worst.max(e);
        sum += e;
    }
    assert!(worst < 0.9, "max {worst} cm");
    assert!(sum / 13.0 < 0.45, "mean {} cm", sum / 13.0);
    // Round trip through the inverse.
    let uv = Vector2::new(150.0, 120.0);
    let back = h.to_image(&h.to_floor(&uv).unwrap()).unwrap();
    assert!((back - uv).norm() < 1e-9);
}

#[test]
fn full_dlt_refuses_the_seeds_coplanar_points() {
    let pairs: Vec<_> = SEED_FLOOR_PAIRS
        .iter()
        .map(|p| (p.image_px, [p.floor_m[0], p.floor_m[1], SEED_FLOOR_Z_M]))
        .collect();
    let err = ProjectionMatrix::dlt(&pairs).unwrap_err();
    assert_eq!(err, CalibError::Coplanar);
    assert!(err.to_string().contains("homography"), "{err}");
}

#[test]
fn too_few_and_collinear_points_are_errors() {
    let few: Vec<_> = SEED_FLOOR_PAIRS[..3].to_vec();
    let e = Homography::fit(&few).unwrap_err();
    assert!(matches!(
        e,
        CalibError::TooFewPoints {
            needed: 4,
            found: 3,
            ..
        }
    ));
    let line: Vec<FloorPair> = (0..6)
        .map(|i| FloorPair {
            image_px: [10.0 * i as f64, 5.0 + 3.0 * i as f64],
            floor_m: [0.2 + 0.01 * i as f64, 0.0],
        })
        .collect();
    assert_eq!(
        Homography::fit(&line).unwrap_err(),
        CalibError::Collinear { what: "floor" }
    );
    let five: Vec<_> = (0..5)
        .map(|i| ([i as f64, 2.0 * i as f64], [i as f64, 1.0, 2.0 * i as f64]))
        .collect();
    assert!(matches!(
        ProjectionMatrix::dlt(&five).unwrap_err(),
        CalibError::TooFewPoints { needed: 6, .. }
    ));
    let mut bad = SEED_FLOOR_PAIRS.to_vec();
    bad[4].floor_m[1] = f64::NAN;
    assert_eq!(
        Homography::fit(&bad).unwrap_err(),
        CalibError::NotFinite { index: 4 }
    );
}

/// A physical camera on the body's front, 0.1 m above the body origin, looking ahead and 35°
/// down: camera x = body −y, camera y = body −z rotated by the tilt.
fn synthetic_camera() -> (Matrix3<f64>, Isometry3<f64>) {
    let k = Matrix3::new(420.0, 0.0, 176.0, 0.0, 420.0, 144.0, 0.0, 0.0, 1.0);
    let forward = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ));
    let body_from_camera = Isometry3::from_parts(
        Translation3::new(0.12, 0.0, 0.1),
        (Rotation3::from_axis_angle(&Vector3::y_axis(), 35f64.to_radians()) * forward).into(),
    );
    (k, body_from_camera.inverse())
}

fn pinhole(k: &Matrix3<f64>, cam_from_body: &Isometry3<f64>, p: &Vector3<f64>) -> Vector2<f64> {
    let c = cam_from_body * Point3::from(*p);
    let x = k * c.coords;
    Vector2::new(x.x / x.z, x.y / x.z)
}

#[test]
fn full_dlt_recovers_a_known_camera() {
    let (k, cam) = synthetic_camera();
    // A box of points in front of the camera, on and off the floor.
    let mut pairs = Vec::new();
    for i in 0..4 {
        for j in 0..3 {
            for l in 0..3 {
                let p = Vector3::new(
                    0.25 + 0.08 * i as f64,
                    -0.1 + 0.1 * j as f64,
                    -0.15 + 0.07 * l as f64,
                );
                let uv = pinhole(&k, &cam, &p);
                pairs.push(([uv.x, uv.y], [p.x, p.y, p.z]));
            }
        }
    }
    let p = ProjectionMatrix::dlt(&pairs).unwrap();
    let truth = ProjectionMatrix::from_camera(&k, &cam.to_homogeneous());
    let rel = (p.0 - truth.0).norm() / truth.0.norm();
    assert!(rel < 1e-9, "matrix relative error {rel}");
    // And it projects new points like the camera.
    let q = Vector3::new(0.41, 0.07, -0.02);
    assert!((p.project(&q).unwrap() - pinhole(&k, &cam, &q)).norm() < 1e-7);
}

#[test]
fn back_projection_follows_roll_and_pitch() {
    let (k, cam_from_body) = synthetic_camera();
    let p = ProjectionMatrix::from_camera(&k, &cam_from_body.to_homogeneous());
    let height = 0.13;
    for (roll, pitch) in [(0.0, 0.0), (0.05, -0.03), (-0.08, 0.1), (0.02, 0.15)] {
        // Body pose in the world (z up, floor z = 0); a floor point ahead of the robot.
        let body = Isometry3::from_parts(
            Translation3::new(1.0, 2.0, height),
            Rotation3::from_euler_angles(roll, pitch, 0.7).into(),
        );
        for (fx, fy) in [(0.3, 0.0), (0.25, 0.1), (0.4, -0.12)] {
            let ahead = body * Point3::new(fx, fy, 0.0);
            let world = Point3::new(ahead.x, ahead.y, 0.0);
            let in_body = body.inverse() * world;
            let uv = pinhole(&k, &cam_from_body, &in_body.coords);
            let map = FloorMap::Camera(p);
            let q = map.to_floor(&uv, height, roll, pitch).unwrap();
            assert!(
                (q - in_body.coords).norm() < 1e-9,
                "roll {roll} pitch {pitch}: {q} vs {}",
                in_body.coords
            );
            // Ignoring the attitude misplaces it when tilted.
            if roll != 0.0 || pitch != 0.0 {
                let level = map.to_floor(&uv, height, 0.0, 0.0).unwrap();
                assert!((level - in_body.coords).norm() > 1e-4);
            }
        }
    }
}

#[test]
fn image_scale_moves_pixel_centres() {
    let (k, cam) = synthetic_camera();
    let p = ProjectionMatrix::from_camera(&k, &cam.to_homogeneous());
    let half = p.for_image_scale(0.5);
    let q = Vector3::new(0.3, 0.05, -0.13);
    let (a, b) = (p.project(&q).unwrap(), half.project(&q).unwrap());
    assert!((b - ((a + Vector2::repeat(0.5)) * 0.5 - Vector2::repeat(0.5))).norm() < 1e-9);
    let h = Homography::fit(&SEED_FLOOR_PAIRS).unwrap();
    let h2 = h.for_image_scale(0.5);
    let uv = Vector2::new(100.0, 80.0);
    let uv2 = (uv + Vector2::repeat(0.5)) * 0.5 - Vector2::repeat(0.5);
    assert!((h.to_floor(&uv).unwrap() - h2.to_floor(&uv2).unwrap()).norm() < 1e-12);
}

#[test]
fn a_ray_parallel_to_the_floor_has_no_floor_point() {
    let (k, cam) = synthetic_camera();
    let p = ProjectionMatrix::from_camera(&k, &cam.to_homogeneous());
    // The horizon: project a far point at camera height, straight ahead.
    let horizon = p.project(&Vector3::new(1e9, 0.0, 0.1)).unwrap();
    let plane = floor_plane(0.13, 0.0, 0.0);
    let q = p.back_project(&horizon, &plane);
    assert!(q.is_none() || q.unwrap().norm() > 1e5);
}

proptest! {
    #[test]
    fn calibration_never_panics(raw in proptest::collection::vec(
        (-1e4f64..1e4, -1e4f64..1e4, -10f64..10.0, -10f64..10.0, -10f64..10.0), 0..16)) {
        let dlt: Vec<_> = raw.iter().map(|&(u, v, x, y, z)| ([u, v], [x, y, z])).collect();
        if let Ok(p) = ProjectionMatrix::dlt(&dlt) {
            prop_assert!(p.0.iter().all(|v| v.is_finite()));
        }
        let floor: Vec<_> = raw.iter().map(|&(u, v, x, y, _)| FloorPair {
            image_px: [u, v], floor_m: [x, y] }).collect();
        if let Ok(h) = Homography::fit(&floor) {
            prop_assert!(h.0.iter().all(|v| v.is_finite()));
            let _ = h.to_floor(&Vector2::new(1.0, 2.0));
        }
    }
}
