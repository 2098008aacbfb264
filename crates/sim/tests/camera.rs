//! The simulated camera against the seed's floor calibration (Table D.1, Table 15.1).

use hexapod_kinematics::nalgebra::{Matrix3x4, Vector3, Vector4};
use hexapod_sim::camera::{SEED_FLOOR_PAIRS, SEED_FLOOR_Z_M, seed_camera};

#[test]
fn fitted_camera_is_physical_and_reproduces_the_calibration() {
    let (cam, fit) = seed_camera().unwrap();
    // A CMUcam3-like lens: 352 px across some 40–70°.
    let hfov = 2.0 * (176.0 / cam.focal_px).atan();
    assert!(
        hfov > 40f64.to_radians() && hfov < 70f64.to_radians(),
        "hfov {}",
        hfov.to_degrees()
    );
    // Mounted above the floor, on the robot's front half, looking ahead and down.
    let p = cam.mount.translation.vector;
    assert!(
        p.z > SEED_FLOOR_Z_M + 0.05 && p.x > -0.05 && p.x < 0.25 && p.y.abs() < 0.05,
        "{p:?}"
    );
    let axis = cam.mount.rotation * Vector3::z();
    assert!(axis.x > 0.3 && axis.z < -0.3, "optical axis {axis:?}");
    // Reprojection error: the calibration's own noise (the seed's P̃ misses its floor points by
    // up to 1.29 cm, a few pixels here).
    assert!(fit.rms_px < 6.0 && fit.max_px < 12.0, "{fit:?}");
    for pr in SEED_FLOOR_PAIRS {
        let x = Vector3::new(pr.floor_m[0], pr.floor_m[1], SEED_FLOOR_Z_M);
        let uv = cam.project_body(&x).unwrap();
        let err = ((uv.x - pr.image_px[0]).powi(2) + (uv.y - pr.image_px[1]).powi(2)).sqrt();
        assert!(err <= fit.max_px + 1e-9);
        // And back: the floor point under the pixel.
        let back = cam.floor_point(uv.x, uv.y, SEED_FLOOR_Z_M).unwrap();
        assert!((back - x).norm() < 1e-9);
    }
}

#[test]
fn fitted_camera_agrees_with_the_seeds_projection_matrix_on_the_floor() {
    // P̃ (App. D) maps floor points in cm to calibration pixels; within its valid area (the dot
    // map) the physical camera puts them within a few pixels of it.
    #[rustfmt::skip]
    let p = Matrix3x4::new(
        6.8336, -17.7735, 3.0099, 138.6582,
        -5.7147, 1.2876, 2.7192, 395.7192,
        0.0347, 0.0080, 0.0226, 1.0000,
    );
    let (cam, fit) = seed_camera().unwrap();
    let mut worst = 0.0f64;
    for x_cm in [20.0, 25.0, 30.0, 35.0, 40.0, 45.0] {
        for y_cm in [-8.0, -4.0, 0.0, 4.0, 8.0] {
            let h = p * Vector4::new(x_cm, y_cm, -15.0, 1.0);
            let seed = (h.x / h.z, h.y / h.z);
            let uv = cam
                .project_body(&Vector3::new(x_cm / 100.0, y_cm / 100.0, SEED_FLOOR_Z_M))
                .unwrap();
            worst = worst.max(((uv.x - seed.0).powi(2) + (uv.y - seed.1).powi(2)).sqrt());
        }
    }
    assert!(worst < 3.0 * fit.max_px, "worst {worst} px vs fit {fit:?}");
    println!("largest difference from P̃ over the dot map: {worst:.2} px");
}

#[test]
fn downsampled_camera_keeps_square_pixels_and_the_footprint() {
    let (cam, _) = seed_camera().unwrap();
    let small = cam.scaled(0.5, 176, 143);
    // The same floor point lands at half the coordinates (pixel centres aligned).
    let x = Vector3::new(0.3, 0.05, SEED_FLOOR_Z_M);
    let (a, b) = (
        cam.project_body(&x).unwrap(),
        small.project_body(&x).unwrap(),
    );
    assert!(
        ((a.x + 0.5) * 0.5 - 0.5 - b.x).abs() < 1e-9
            && ((a.y + 0.5) * 0.5 - 0.5 - b.y).abs() < 1e-9
    );
    // The frame covers the whole dot map (18.6–47.8 m ahead, ±13.4 cm; SPEC §3: "roughly
    // 0.18–0.48 m ahead and ±0.13 m to the side").
    let near = small.floor_point(88.0, 142.0, SEED_FLOOR_Z_M).unwrap();
    let far = small.floor_point(88.0, 0.0, SEED_FLOOR_Z_M).unwrap();
    let side = small.floor_point(0.0, 71.0, SEED_FLOOR_Z_M).unwrap();
    assert!(near.x < 0.186 && near.x > 0.08, "{near:?}");
    assert!(far.x > 0.478 && far.x < 0.8, "{far:?}");
    assert!(side.y > 0.12 && side.y < 0.25, "{side:?}");
}
