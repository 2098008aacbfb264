//! The simulated camera and the vision crate together: on the seed's course, the detector
//! finds the tape in rendered frames and the goal points, projected back onto the floor through
//! the camera's own projection matrix, lie on the tape.

use hexapod_kinematics::nalgebra::{Point3, Vector2};
use hexapod_kinematics::{ImageFrame, Robot};
use hexapod_nav::Course;
use hexapod_sim::scenarios::poses_on_tape;
use hexapod_sim::{RenderOptions, Renderer, seed_camera};
use hexapod_vision::calib::floor_plane;
use hexapod_vision::{Detector, DetectorConfig};

#[test]
fn goal_points_from_rendered_frames_lie_on_the_tape() {
    let robot = Robot::seed();
    let course = Course::seed();
    let (cam, _) = seed_camera().unwrap();
    let cam = cam.scaled(0.5, 176, 143);
    let projection = cam.projection();
    let mut renderer = Renderer::new(cam, RenderOptions::realistic());
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let poses = poses_on_tape(&course, robot.standing_height, 3, 0.03, 0.15);
    assert!(poses.len() > 40);
    let mut frame = ImageFrame::default();
    let (mut visible, mut seen, mut goals, mut worst) = (0, 0, 0, 0.0f64);
    let mut errors = Vec::new();
    for (i, pose) in poses.iter().enumerate() {
        renderer.render(&course, pose, 0.0, i as u64, &mut frame);
        let d = det.detect_frame(&frame).unwrap().clone();
        // Truth: at least 10 cm of tape in view, 5 px inside the frame.
        let here = Vector2::new(pose.position.x, pose.position.y);
        let mut in_view = 0;
        for (_, seg) in course.tape_segments() {
            if seg.distance_to(&here) > 0.8 {
                continue;
            }
            let n = (seg.length() / 0.005).ceil() as usize;
            for k in 0..=n {
                let p = seg.point_at(seg.length() * k as f64 / n as f64);
                let p = hexapod_kinematics::nalgebra::Vector3::new(p.x, p.y, 0.0);
                if let Some(uv) = renderer.project_world(pose, &p)
                    && uv.x >= 5.0
                    && uv.y >= 5.0
                    && uv.x <= 170.0
                    && uv.y <= 137.0
                {
                    in_view += 1;
                }
            }
        }
        if in_view >= 20 {
            visible += 1;
            if !d.no_line() {
                seen += 1;
            }
        }
        if let Ok(dir) = std::env::var("VISION_TEST_DUMP") {
            let dir = std::path::Path::new(&dir);
            let (ow, oh, px) = hexapod_vision::io::overlay(&det, 6);
            hexapod_vision::io::save_png(&dir.join(format!("sim_{i:03}.png")), ow, oh, &px)
                .unwrap();
            hexapod_vision::io::save_png(
                &dir.join(format!("sim_{i:03}_in.png")),
                frame.width,
                frame.height,
                &frame.rgb,
            )
            .unwrap();
            eprintln!("frame {i}: pose {:?} goals {:?}", pose.position, d.goals);
        }
        let plane = floor_plane(pose.position.z, 0.0, 0.0);
        for g in &d.goals_input {
            let q = projection.back_project(g, &plane).expect("floor point");
            let w = pose.transform() * Point3::from(q);
            let dist = course
                .tape_segments()
                .map(|(_, s)| s.distance_to(&Vector2::new(w.x, w.y)))
                .fold(f64::INFINITY, f64::min);
            goals += 1;
            if dist > 0.01 {
                eprintln!("frame {i}: goal {g:?} is {dist:.3} m off the tape");
            }
            worst = worst.max(dist);
            errors.push(dist);
        }
    }
    errors.sort_by(f64::total_cmp);
    let median = errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN);
    let within_1cm = errors.iter().filter(|&&e| e <= 0.01).count();
    eprintln!(
        "line found in {seen}/{visible} frames showing it ({} poses), {goals} goals, \
         distance to the tape: median {median:.4} m, {within_1cm} within 1 cm, worst {worst:.4} m",
        poses.len(),
    );
    assert!(visible > 40);
    assert_eq!(seen, visible, "every frame showing the tape finds it");
    assert!(median < 0.003, "median {median} m");
    assert!(
        within_1cm * 100 >= goals * 90,
        "{within_1cm}/{goals} within 1 cm"
    );
}
