//! The line tracker closed around the simulator (SPEC §4, seed ch. 20): camera → vision → floor
//! points → the two PI loops → gait → thesis model, with the seed's two scenarios — start 30°
//! off the line and 0.10 m beside it, and parallel 0.05 m beside it — on a straight line and on
//! a 0.5 m radius curve.

use hexapod_gait::{GaitConfig, Generator};
use hexapod_kinematics::nalgebra::{Vector2, Vector3};
use hexapod_kinematics::{BodyPose, ImageFrame, Robot, RobotIo};
use hexapod_nav::{Course, LineTracker, LineTrackerConfig, LineView};
use hexapod_sim::{RenderOptions, Renderer, SimParams, SimulatedRobot, ThesisModel, seed_camera};
use hexapod_vision::calib::floor_plane;
use hexapod_vision::{Detector, DetectorConfig};

/// A course of one taped edge through `points` with 0.5 m corner fillets.
fn course(points: &[[f64; 2]]) -> Course {
    let (a, b) = (points[0], points[points.len() - 1]);
    let waypoints: Vec<String> = points[1..points.len() - 1]
        .iter()
        .map(|p| format!("[{}, {}]", p[0], p[1]))
        .collect();
    let length: f64 = points
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    let text = format!(
        r#"name = "track"
tape_width_m = 0.019
[[floor]]
name = "hall"
material = "white"
polygon = [[-2.0, -2.0], [9.0, -2.0], [9.0, 9.0], [-2.0, 9.0]]
[[nodes]]
id = 0
position = [{}, {}]
kind = "start"
[[nodes]]
id = 1
position = [{}, {}]
kind = "goal"
[[edges]]
name = "T"
from = 0
to = 1
length_m = {:.3}
kind = "line"
corner_radius_m = 0.5
waypoints = [{}]
"#,
        a[0],
        a[1],
        b[0],
        b[1],
        length,
        waypoints.join(", ")
    );
    Course::parse(&text, "track").unwrap()
}

struct Run {
    /// (distance travelled, signed lateral offset, heading error) per tick.
    trace: Vec<(f64, f64, f64)>,
}

/// The simulator's step and the tracker's stride of a run.
#[derive(Clone, Copy)]
struct Setup {
    dt_s: f64,
    step_length_m: f64,
}

/// A 2 ms step, 0.06 m strides.
const QUICK: Setup = Setup {
    dt_s: 0.002,
    step_length_m: 0.06,
};

/// The main job's 0.5 ms step and 0.05 m strides.
const MISSION: Setup = Setup {
    dt_s: 0.0005,
    step_length_m: 0.05,
};

/// Walk the tracker from `start` for `seconds`.
fn track(course: &Course, start: BodyPose, seconds: f64, setup: Setup) -> Run {
    let robot = Robot::seed();
    let gait_cfg = GaitConfig::default_gait();
    let mut params = SimParams {
        dt_s: setup.dt_s,
        ..SimParams::default()
    };
    // Feet that grip: with the seed's viscous friction the loaded feet creep, the body yaws
    // ±7° with every step and the heading never settles within 2° (App. G.3's wobble, larger
    // under a tracker that steers every step).
    params.contact.friction = hexapod_sim::FrictionModel::StickSlip;
    let q0 = robot.standing_angles().unwrap();
    let model = ThesisModel::new(robot.clone(), params, start, q0).unwrap();
    let (cam, _) = seed_camera().unwrap();
    let cam = cam.scaled(0.5, 176, 143);
    let projection = cam.projection();
    let mut sim = SimulatedRobot::new(
        model,
        course.clone(),
        Renderer::new(cam, RenderOptions::realistic()),
    );
    let mut gait = Generator::new(&robot, &gait_cfg).unwrap();
    let mut tracker = LineTracker::new(LineTrackerConfig {
        step_length_m: setup.step_length_m,
        ..LineTrackerConfig::default()
    })
    .unwrap();
    let mut detector = Detector::new(DetectorConfig::default()).unwrap();
    let mut view = LineView::new();
    let mut frame = ImageFrame::default();
    let mut measured = q0;
    let (mut moved, mut turned) = (Vector2::zeros(), 0.0);
    let height = robot.standing_height;
    let dt = 0.02;
    let mut travelled = 0.0;
    let mut last = start.position.xy();
    let mut trace = Vec::new();
    for _ in 0..(seconds / dt) as usize {
        if sim.latest_frame(&mut frame).unwrap() {
            let d = detector.detect_frame(&frame).unwrap();
            let plane = floor_plane(height, 0.0, 0.0);
            view.update(
                d.goals_input
                    .iter()
                    .filter_map(|g| projection.back_project(g, &plane))
                    .map(|p| p.xy()),
                d.crossroad(),
            );
        }
        let cmd = match view.perception(moved, turned).line {
            Some(l) => tracker.track(&l, dt),
            None => hexapod_kinematics::GaitCommand::STOP,
        };
        let g = gait.step(&cmd, dt).unwrap();
        let swinging = g.swinging;
        sim.command(&g.joints).unwrap();
        let s = sim.state();
        let stance: [bool; 6] = std::array::from_fn(|k| !swinging[k] && s.in_contact[k]);
        (moved, turned) = robot
            .leg_odometry(&measured, &s.joint_angles, &stance)
            .unwrap_or((Vector2::zeros(), 0.0));
        view.moved(moved, turned);
        measured = s.joint_angles;
        // Ground truth: offset from the tape and heading against its tangent.
        let xy = s.position.xy();
        travelled += (xy - last).norm();
        last = xy;
        let (seg, dist) = course
            .tape_segments()
            .map(|(_, seg)| (seg, seg.distance_to(&xy)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        // Tangent and side by a small step along the nearest segment.
        let n = 400;
        let (k, _) = (0..=n)
            .map(|k| {
                (
                    k,
                    (seg.point_at(seg.length() * k as f64 / n as f64) - xy).norm(),
                )
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let s0 = seg.length() * k as f64 / n as f64;
        let (p, q) = (
            seg.point_at((s0 - 0.005).max(0.0)),
            seg.point_at((s0 + 0.005).min(seg.length())),
        );
        let t = (q - p).normalize();
        let side = t.perp(&(xy - seg.point_at(s0))).signum();
        let heading = t.y.atan2(t.x);
        let err = (s.pose().yaw - heading + std::f64::consts::PI)
            .rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        trace.push((travelled, side * dist, err));
    }
    Run { trace }
}

fn check(name: &str, run: &Run) {
    let trace = &run.trace;
    let initial = trace[0].1;
    // Overshoot: how far past the line on the other side, after first crossing it.
    let cross = trace
        .iter()
        .position(|t| t.1.signum() != initial.signum() && t.1.abs() > 1e-4);
    let overshoot = cross.map_or(0.0, |i| {
        trace[i..]
            .iter()
            .map(|t| -t.1 * initial.signum())
            .fold(0.0, f64::max)
    });
    // Settled: within 0.01 m and 2° from some point on, before 3 m of travel.
    let settled = trace
        .iter()
        .rposition(|t| t.1.abs() > 0.01 || t.2.abs() > 2f64.to_radians())
        .map_or(0.0, |i| trace[(i + 1).min(trace.len() - 1)].0);
    let end = trace.last().unwrap();
    eprintln!(
        "{name}: settled after {settled:.2} m of {:.2} m, overshoot {overshoot:.4} m, final offset {:.4} m, heading {:.2}°",
        end.0,
        end.1,
        end.2.to_degrees()
    );
    assert!(end.0 > 3.0, "{name}: walked only {:.2} m", end.0);
    assert!(
        settled < 3.0,
        "{name}: not within 0.01 m and 2° after 3 m (settled at {settled:.2} m)"
    );
    assert!(overshoot < 0.02, "{name}: overshoot {overshoot:.4} m");
}

#[test]
fn converges_from_30_degrees_off_and_10_cm_beside_a_straight_line() {
    let c = course(&[[0.0, 0.0], [8.0, 0.0]]);
    let start = BodyPose::new(Vector3::new(0.4, 0.10, 0.15), -30f64.to_radians(), 0.0, 0.0);
    check(
        "straight, 30° off, 0.10 m beside",
        &track(&c, start, 45.0, QUICK),
    );
}

#[test]
fn converges_from_5_cm_beside_a_straight_line() {
    let c = course(&[[0.0, 0.0], [8.0, 0.0]]);
    let start = BodyPose::new(Vector3::new(0.4, -0.05, 0.15), 0.0, 0.0, 0.0);
    check(
        "straight, parallel 0.05 m beside",
        &track(&c, start, 45.0, QUICK),
    );
}

/// A 0.5 m radius curve: 2 m straight, a right-angle corner rounded at the course's sharpest
/// radius (it begins at x = 1.5 m), 3 m straight. The robot starts 1.1 m before the curve:
/// it converges on the approach and must hold the line through the curve.
fn curve() -> Course {
    course(&[[0.0, 0.0], [2.0, 0.0], [2.0, 3.0]])
}

#[test]
fn converges_from_30_degrees_off_and_10_cm_beside_a_curve() {
    // Starting on the curve's approach, off the line, the tracker must settle and hold it
    // around the 0.5 m radius corner.
    let start = BodyPose::new(Vector3::new(0.4, -0.10, 0.15), 30f64.to_radians(), 0.0, 0.0);
    check(
        "curve, 30° off, 0.10 m beside",
        &track(&curve(), start, 45.0, QUICK),
    );
}

#[test]
fn converges_from_5_cm_beside_a_curve() {
    let start = BodyPose::new(Vector3::new(0.4, 0.05, 0.15), 0.0, 0.0, 0.0);
    check(
        "curve, parallel 0.05 m beside",
        &track(&curve(), start, 45.0, QUICK),
    );
}

/// Both curve scenarios again at the main job's simulator step and stride.
#[test]
fn holds_the_curve_at_the_missions_step_and_stride() {
    for (name, start) in [
        (
            "curve, 30° off, 0.10 m beside (0.5 ms, 0.05 m)",
            BodyPose::new(Vector3::new(0.4, -0.10, 0.15), 30f64.to_radians(), 0.0, 0.0),
        ),
        (
            "curve, parallel 0.05 m beside (0.5 ms, 0.05 m)",
            BodyPose::new(Vector3::new(0.4, 0.05, 0.15), 0.0, 0.0, 0.0),
        ),
    ] {
        check(name, &track(&curve(), start, 45.0, MISSION));
    }
}

/// The detector finds both goal points of the tape — where it enters the view and where it
/// leaves — from poses along the 0.5 m curve: on the tape and 1.5 cm to either side, facing
/// along it and 5° to either side. Where the tape leaves through a side of the frame, near a
/// corner, or under a highlight, its edges break into pieces; the frames counted are those in
/// which the tape's centre line (projected with the camera model) crosses the border twice.
#[test]
fn both_goal_points_are_seen_round_the_curve() {
    let c = curve();
    let (cam, _) = seed_camera().unwrap();
    let cam = cam.scaled(0.5, 176, 143);
    let mut renderer = Renderer::new(cam, RenderOptions::realistic());
    let mut detector = Detector::new(DetectorConfig::default()).unwrap();
    let tape = c.edges[0].tape.as_ref().unwrap();
    let mut frame = ImageFrame::default();
    let (mut frames, mut both) = (0u64, 0u64);
    // From 0.8 m before the corner to 0.3 m after it.
    for k in 0..=220 {
        let s = 0.7 + 0.005 * k as f64;
        let p = tape.point_at(s);
        let q = tape.point_at(s + 0.001);
        let heading = (q.y - p.y).atan2(q.x - p.x);
        let left = Vector2::new(-heading.sin(), heading.cos());
        for side in [-0.015, 0.0, 0.015] {
            for turn in [-5f64, 0.0, 5.0] {
                let at = p + left * side;
                let yaw = heading + turn.to_radians();
                let pose = BodyPose::new(Vector3::new(at.x, at.y, 0.15), yaw, 0.0, 0.0);
                let (cos, sin) = (yaw.cos(), yaw.sin());
                let mut crossings = 0;
                let mut was_in = false;
                for j in 0..=2000 {
                    let w = tape.point_at(tape.length() * j as f64 / 2000.0) - at;
                    let b = Vector3::new(cos * w.x + sin * w.y, -sin * w.x + cos * w.y, -0.15);
                    let is_in = renderer.camera.project_body(&b).is_some_and(|q| {
                        (0.0..=176.0).contains(&q.x) && (0.0..=143.0).contains(&q.y)
                    });
                    crossings += u32::from(j > 0 && is_in != was_in);
                    was_in = is_in;
                }
                if crossings != 2 {
                    continue;
                }
                renderer.render(&c, &pose, 0.0, frames, &mut frame);
                let d = detector.detect_frame(&frame).unwrap();
                frames += 1;
                both += u64::from(d.goals_input.len() == 2);
            }
        }
    }
    eprintln!("both goal points in {both} of {frames} frames");
    assert!(frames > 1900, "only {frames} frames");
    assert!(
        both * 100 >= frames * 90,
        "both goal points in only {both} of {frames} frames"
    );
}
