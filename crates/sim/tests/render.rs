//! The simulated camera's frames: tape where the projection puts it, floor colours, effects,
//! determinism.

use hexapod_kinematics::nalgebra::{Vector2, Vector3};
use hexapod_kinematics::{BodyPose, ImageFrame, Robot, RobotIo};
use hexapod_nav::{Course, Material, Segment};
use hexapod_sim::{RenderOptions, Renderer, SimParams, SimulatedRobot, ThesisModel, seed_camera};

fn renderer(options: RenderOptions) -> Renderer {
    let (cam, _) = seed_camera().unwrap();
    Renderer::new(cam.scaled(0.5, 176, 143), options)
}

/// A pose standing on the longest straight tape segment of the test course, looking along it,
/// with the segment and the distance along it.
fn on_straight_tape(course: &Course) -> (BodyPose, Vector2<f64>, Vector2<f64>) {
    let (a, b) = course
        .tape_segments()
        .filter_map(|(_, s)| match s {
            Segment::Line { a, b } => Some((*a, *b)),
            _ => None,
        })
        .max_by(|x, y| (x.1 - x.0).norm().total_cmp(&(y.1 - y.0).norm()))
        .unwrap();
    assert!((b - a).norm() > 1.0, "a straight stretch of at least 1 m");
    let dir = (b - a).normalize();
    let yaw = dir.y.atan2(dir.x);
    let pose = BodyPose::new(Vector3::new(a.x, a.y, 0.15), yaw, 0.0, 0.0);
    (pose, a, dir)
}

fn luminance(f: &ImageFrame, uv: &Vector2<f64>) -> f64 {
    let p = f.pixel(uv.x.round() as u32, uv.y.round() as u32);
    (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
}

#[test]
fn tape_appears_where_the_camera_projects_it() {
    let course = Course::test_course();
    let mut r = renderer(RenderOptions::default());
    let (pose, start, dir) = on_straight_tape(&course);
    let mut frame = ImageFrame::default();
    r.render(&course, &pose, 0.0, 0, &mut frame);
    assert_eq!((frame.width, frame.height), (176, 143));
    let normal = Vector2::new(-dir.y, dir.x);
    let mut checked = 0;
    for ahead in [0.22, 0.28, 0.34, 0.40] {
        let on = start + dir * ahead;
        let Some(uv) = r.project_world(&pose, &Vector3::new(on.x, on.y, 0.0)) else {
            continue;
        };
        if uv.x < 1.0 || uv.y < 1.0 || uv.x > 174.0 || uv.y > 141.0 {
            continue;
        }
        assert!(
            luminance(&frame, &uv) < 60.0,
            "tape {ahead} m ahead at {uv:?}"
        );
        for side in [-0.04, 0.04] {
            let off = on + normal * side;
            let uv = r
                .project_world(&pose, &Vector3::new(off.x, off.y, 0.0))
                .unwrap();
            assert!(
                luminance(&frame, &uv) > 100.0,
                "floor beside the tape at {uv:?}"
            );
        }
        checked += 1;
    }
    assert!(checked >= 3, "the tape ahead is in view");
}

#[test]
fn floor_materials_have_their_colours() {
    let course = Course::test_course();
    let mut r = renderer(RenderOptions::default());
    let mut frame = ImageFrame::default();
    // Looking at the south-east tiles from above their middle, away from tape: grey; and at the
    // hall's white floor near its west edge.
    for (x, y, yaw, want) in [
        (3.6, 0.2, 0.0, RenderOptions::default().grey_rgb),
        (1.5, 1.2, 0.0, RenderOptions::default().white_rgb),
    ] {
        let pose = BodyPose::new(Vector3::new(x, y, 0.15), yaw, 0.0, 0.0);
        r.render(&course, &pose, 0.0, 0, &mut frame);
        let centre = frame.pixel(88, 71);
        assert_eq!(centre, want, "at ({x}, {y})");
    }
}

#[test]
fn rendering_is_deterministic_for_a_seed() {
    let course = Course::test_course();
    let (pose, _, _) = on_straight_tape(&course);
    let mut a = renderer(RenderOptions::realistic());
    let mut b = renderer(RenderOptions::realistic());
    let (mut fa, mut fb) = (ImageFrame::default(), ImageFrame::default());
    a.render(&course, &pose, 0.0, 7, &mut fa);
    b.render(&course, &pose, 0.0, 7, &mut fb);
    assert_eq!(fa, fb);
    // Another frame index draws other noise; another seed too.
    b.render(&course, &pose, 0.0, 8, &mut fb);
    assert_ne!(fa.rgb, fb.rgb);
    let mut c = renderer(RenderOptions {
        seed: 2,
        ..RenderOptions::realistic()
    });
    c.render(&course, &pose, 0.0, 7, &mut fb);
    assert_ne!(fa.rgb, fb.rgb);
    // Noise is zero-mean with the configured spread: compare with the clean frame.
    let mut clean = renderer(RenderOptions {
        noise_std: 0.0,
        ..RenderOptions::realistic()
    });
    let mut fc = ImageFrame::default();
    clean.render(&course, &pose, 0.0, 7, &mut fc);
    let diffs: Vec<f64> = fa
        .rgb
        .iter()
        .zip(&fc.rgb)
        .filter(|(_, c)| **c > 20 && **c < 235)
        .map(|(a, c)| *a as f64 - *c as f64)
        .collect();
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    let std = (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / diffs.len() as f64).sqrt();
    assert!(
        mean.abs() < 0.2 && (std - 4.0).abs() < 0.3,
        "noise mean {mean}, std {std}"
    );
}

#[test]
fn effects_darken_corners_and_brighten_the_highlit_tape() {
    let course = Course::test_course();
    let (pose, _, _) = on_straight_tape(&course);
    let mut plain = renderer(RenderOptions::default());
    let mut vign = renderer(RenderOptions {
        vignetting: 0.25,
        ..RenderOptions::default()
    });
    let (mut fp, mut fv) = (ImageFrame::default(), ImageFrame::default());
    plain.render(&course, &pose, 0.0, 0, &mut fp);
    vign.render(&course, &pose, 0.0, 0, &mut fv);
    let corner = Vector2::new(0.0, 0.0);
    assert!(luminance(&fv, &corner) < 0.8 * luminance(&fp, &corner));
    // The highlight sits on the tape in the middle of the frame: tape pixels there are brighter.
    let mut hl = renderer(RenderOptions {
        highlight_level: 175,
        highlight_center: [0.5, 0.5],
        highlight_radius: [0.2, 0.2],
        ..RenderOptions::default()
    });
    let mut fh = ImageFrame::default();
    hl.render(&course, &pose, 0.0, 0, &mut fh);
    let dark_plain = fp.rgb.iter().filter(|&&v| v < 60).count();
    let dark_hl = fh.rgb.iter().filter(|&&v| v < 60).count();
    assert!(dark_hl < dark_plain, "{dark_hl} vs {dark_plain}");
    // Scuffs mark the white floor somewhere in a few frames' worth of floor.
    let mut sc = renderer(RenderOptions {
        scuffs_per_m2: 200.0,
        ..RenderOptions::default()
    });
    let mut fs = ImageFrame::default();
    sc.render(&course, &pose, 0.0, 0, &mut fs);
    assert_ne!(fs.rgb, fp.rgb);
}

#[test]
fn simulated_robot_delivers_frames_at_the_camera_rate() {
    let robot = Robot::seed();
    let course = Course::test_course();
    let (pose, _, _) = on_straight_tape(&course);
    let q = robot.standing_angles().unwrap();
    let model = ThesisModel::new(robot, SimParams::default(), pose, q).unwrap();
    let mut sim = SimulatedRobot::new(model, course, renderer(RenderOptions::default()));
    let mut frame = ImageFrame::default();
    let mut got = 0;
    for _ in 0..50 {
        sim.command(&q).unwrap();
        if sim.latest_frame(&mut frame).unwrap() {
            got += 1;
        }
    }
    // One second at 50 Hz with a 15 Hz camera: 15 or 16 frames, none twice.
    assert!((15..=16).contains(&got), "{got} frames");
    assert!((sim.time_s() - 1.0).abs() < 1e-9);
    assert!(
        !sim.latest_frame(&mut frame).unwrap(),
        "no new frame without a new period"
    );
}

/// Every pixel, anywhere in the frame, is tape exactly where its ray meets the floor on the
/// tape: checked against the camera's own back-projection for poses all over the seed course
/// (a footprint that missed part of the view once left the near rows without tape).
#[test]
fn every_pixel_is_tape_exactly_where_its_floor_point_is() {
    let course = Course::seed();
    let (cam, _) = seed_camera().unwrap();
    let cam = cam.scaled(0.5, 176, 143);
    let mut r = Renderer::new(cam, RenderOptions::default());
    let poses = hexapod_sim::scenarios::poses_on_tape(&course, 0.15, 2, 0.03, 0.2);
    let half = course.tape_width / 2.0;
    let mut frame = ImageFrame::default();
    let (mut tape_px, mut checked) = (0, 0);
    let mut floor_px = [0usize; 3];
    for (i, pose) in poses.iter().enumerate() {
        r.render(&course, pose, 0.0, i as u64, &mut frame);
        let here = Vector2::new(pose.position.x, pose.position.y);
        let near: Vec<&Segment> = course
            .tape_segments()
            .map(|(_, s)| s)
            .filter(|s| s.distance_to(&here) < 1.0)
            .collect();
        for v in 0..cam.height {
            for u in 0..cam.width {
                let Some(b) = cam.floor_point(u as f64, v as f64, -pose.position.z) else {
                    continue;
                };
                let w = pose.transform() * hexapod_kinematics::nalgebra::Point3::from(b);
                let d = near
                    .iter()
                    .map(|s| s.distance_to(&Vector2::new(w.x, w.y)))
                    .fold(f64::INFINITY, f64::min);
                let red = frame.pixel(u, v)[0];
                // Leave a 1 mm band at the tape's edge, where the pixel centre decides.
                if d < half - 0.001 {
                    assert!(
                        red < 60,
                        "pose {i} pixel ({u}, {v}) {d:.4} m from the tape: red {red}"
                    );
                    tape_px += 1;
                } else if d > half + 0.001 {
                    assert!(
                        red > 60,
                        "pose {i} pixel ({u}, {v}) off the tape: red {red}"
                    );
                    // Off the tape, the floor's own colour, unless within 1 mm of a region's
                    // boundary.
                    let p = Vector2::new(w.x, w.y);
                    let m = course.material_at(&p);
                    let clear = [(0.001, 0.0), (-0.001, 0.0), (0.0, 0.001), (0.0, -0.001)]
                        .iter()
                        .all(|&(dx, dy)| course.material_at(&(p + Vector2::new(dx, dy))) == m);
                    if clear {
                        let want = match m {
                            Material::White => RenderOptions::default().white_rgb,
                            Material::Grey => RenderOptions::default().grey_rgb,
                            Material::Brown => RenderOptions::default().brown_rgb,
                        };
                        assert_eq!(frame.pixel(u, v), want, "pose {i} pixel ({u}, {v}) {m:?}");
                        floor_px[m as usize] += 1;
                    }
                }
                checked += 1;
            }
        }
    }
    assert!(
        tape_px > 10_000 && checked > 500_000,
        "{tape_px} tape px of {checked}"
    );
    assert!(
        floor_px.iter().all(|&n| n > 1000),
        "floor px per material {floor_px:?}"
    );
}
