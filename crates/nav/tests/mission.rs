//! The mission layers on event sequences: motion management (line lost and found, lost for
//! good, stop criteria), transfer management (the seed's 4 → 13 queue, default queues), goal
//! and path management, and whole missions with relocalization and re-planning.

use std::f64::consts::{FRAC_PI_2, PI};
use std::sync::Arc;

use hexapod_nav::transfer::{CROSSROAD_APPROACH_M, GOAL_CROSSROAD_EXIT_M, LINE_END_APPROACH_M};

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::{Rotation2, Vector2};
use hexapod_nav::mission::{
    GoalCommand, GoalEvents, GoalManager, MissionFailure, MissionOutput, PathCommand, PathEvents,
    PathManager, TransferCommand, TransferEvents, TransferManager,
};
use hexapod_nav::motion::{LinePoints, MotionAction, MotionFailure};
use hexapod_nav::{
    Course, Goal, Material, Mission, MissionConfig, MissionStatus, MotionCommand, MotionConfig,
    MotionManager, MotionStatus, Perception, StopCriterion, TapeEstimate, Traversal,
};

const DT: f64 = 0.02;
/// Gait cycle of the ideal walking model that turns gait commands into odometry, s.
const CYCLE_S: f64 = 0.5;

fn on_line() -> Option<LinePoints> {
    Some(LinePoints {
        near: Vector2::new(0.18, 0.0),
        far: Vector2::new(0.48, 0.0),
        tape: None,
    })
}

/// Odometry of one tick walking per `g`: v per cycle in direction φ, θ per step, two steps
/// per cycle.
fn odometry(g: &GaitCommand) -> (Vector2<f64>, f64) {
    let speed = g.step_length / CYCLE_S;
    (
        Vector2::new(g.direction.cos(), g.direction.sin()) * speed * DT,
        2.0 * g.rotation / CYCLE_S * DT,
    )
}

fn perception(line: Option<LinePoints>, crossroad: bool, g: &GaitCommand) -> Perception {
    let (moved, turned_rad) = odometry(g);
    Perception {
        line,
        crossroad,
        moved,
        turned_rad,
        line_end: None,
        floor_rgb: None,
        exits: Default::default(),
    }
}

fn motion() -> MotionManager {
    MotionManager::new(MotionConfig::default()).unwrap()
}

// ---------------------------------------------------------------------------------------
// Motion management

#[test]
fn a_shortened_stride_walks_the_same_curve() {
    // On a 1.5 /m curve the tracker's rotation per step is its stride × 1.5; turning shortens
    // the stride, and the rotation shrinks with it: the path's curvature stays the tape's.
    let mut m = motion();
    m.start(MotionCommand::new(MotionAction::FollowLine, None));
    let line = LinePoints {
        near: Vector2::new(0.18, 0.02),
        far: Vector2::new(0.45, 0.15),
        tape: Some(TapeEstimate {
            offset_m: 0.0,
            heading_rad: 0.0,
            curvature_per_m: 1.5,
        }),
    };
    let g = m
        .step(&perception(Some(line), false, &GaitCommand::STOP), DT)
        .gait;
    let full = MotionConfig::default().tracker.step_length_m;
    assert!(g.step_length < full, "{g:?}");
    assert!((g.rotation - 1.5 * g.step_length).abs() < 1e-12, "{g:?}");
    assert_eq!(g.direction, 0.0);
}

#[test]
fn line_lost_and_found_again() {
    let mut m = motion();
    m.start(MotionCommand::new(
        MotionAction::FollowLine,
        Some(StopCriterion::DistanceM(1.0)),
    ));
    let mut g = GaitCommand::STOP;
    let mut statuses = Vec::new();
    let mut backed = false;
    let mut forward = 0.0;
    for tick in 0..2000 {
        // The line vanishes for 0.1 s at 0.2 m (bridged), and for 0.8 s at 0.5 m (searched).
        let t = tick as f64 * DT;
        let line = if (1.0..1.1).contains(&t) || (2.5..3.3).contains(&t) {
            None
        } else {
            on_line()
        };
        let p = perception(line, false, &g);
        forward += p.moved.x;
        let out = m.step(&p, DT);
        g = out.gait;
        if out.status == MotionStatus::Recovering && g.step_length > 0.0 {
            // Walking back first.
            assert!((g.direction - PI).abs() < 1e-12);
            backed = true;
        }
        if statuses.last() != Some(&out.status) {
            statuses.push(out.status);
        }
        if out.status == MotionStatus::Done {
            break;
        }
    }
    // The short drop-out never left Running; the long one started one search, which the line
    // ended; then the distance criterion (forward, net of the walk back) ended the command.
    assert_eq!(
        statuses,
        [
            MotionStatus::Running,
            MotionStatus::Recovering,
            MotionStatus::Running,
            MotionStatus::Done
        ]
    );
    assert!(backed);
    assert!((forward - 1.0).abs() < 0.01, "{forward}");
    assert_eq!(g, GaitCommand::STOP);
}

#[test]
fn line_lost_for_good_ends_in_a_clean_stop_with_a_reason() {
    let cfg = MotionConfig::default();
    let mut m = MotionManager::new(cfg).unwrap();
    m.start(MotionCommand::new(
        MotionAction::FollowLine,
        Some(StopCriterion::Crossroad),
    ));
    let mut g = GaitCommand::STOP;
    let (mut heading, mut back, mut min_h, mut max_h) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut last = None;
    for tick in 0..5000 {
        // Line seen for 1 s, then never again.
        let line = if tick < 50 { on_line() } else { None };
        let p = perception(line, false, &g);
        heading += p.turned_rad;
        if p.moved.x < 0.0 {
            back -= p.moved.x;
        }
        min_h = min_h.min(heading);
        max_h = max_h.max(heading);
        let out = m.step(&p, DT);
        g = out.gait;
        if let MotionStatus::Failed(f) = out.status {
            last = Some((tick, f, out.gait));
            break;
        }
    }
    let (tick, failure, gait) = last.expect("the search ends");
    // Bounded: walked back 0.15 m, turned ±45° and back to the start heading, within ~10 s.
    assert!(tick < 500, "{tick}");
    assert!(matches!(failure, MotionFailure::LineLost { .. }));
    assert!(failure.to_string().contains("line was lost"));
    assert!((back - cfg.backtrack_m).abs() < 0.01, "{back}");
    let a = cfg.search_angle_rad;
    assert!(max_h <= a + 0.02 && max_h >= a - 0.03, "{max_h}");
    assert!(min_h >= -a - 0.02 && min_h <= -a + 0.03, "{min_h}");
    assert!(heading.abs() < 0.03, "{heading}");
    assert_eq!(gait, GaitCommand::STOP);
    // Stays stopped.
    let out = m.step(&perception(None, false, &g), DT);
    assert_eq!(out.gait, GaitCommand::STOP);
    assert!(matches!(out.status, MotionStatus::Failed(_)));
}

#[test]
fn line_lost_is_a_criterion_at_a_dead_end() {
    let mut m = motion();
    m.start(MotionCommand::new(
        MotionAction::FollowLine,
        Some(StopCriterion::LineLost),
    ));
    let mut g = GaitCommand::STOP;
    let mut done_at = None;
    for tick in 0..200 {
        let line = if tick < 40 { on_line() } else { None };
        let out = m.step(&perception(line, false, &g), DT);
        g = out.gait;
        assert_ne!(out.status, MotionStatus::Recovering);
        if out.status == MotionStatus::Done {
            done_at = Some(tick);
            break;
        }
    }
    // Lost once unseen for line_lost_s = 0.3 s.
    assert_eq!(done_at, Some(40 + 14));
}

#[test]
fn a_crossroad_never_seen_is_passed_at_the_bound_when_allowed() {
    for (done_at_bound, want_done) in [(true, true), (false, false)] {
        let mut m = motion();
        let mut cmd = MotionCommand::new(MotionAction::FollowLine, Some(StopCriterion::Crossroad));
        cmd.max_distance_m = Some(0.5);
        cmd.done_at_bound = done_at_bound;
        m.start(cmd);
        let mut g = GaitCommand::STOP;
        let mut end = None;
        for _ in 0..2000 {
            let out = m.step(&perception(on_line(), false, &g), DT);
            g = out.gait;
            if matches!(out.status, MotionStatus::Done | MotionStatus::Failed(_)) {
                end = Some(out.status);
                break;
            }
        }
        let end = end.expect("the bound ends the command");
        assert_eq!(end == MotionStatus::Done, want_done, "{end:?}");
        assert!(m.forward_m() >= 0.5 - 1e-9);
    }
}

#[test]
fn a_line_lost_before_the_minimum_distance_is_searched_for_not_taken_as_the_end() {
    let mut m = motion();
    let mut cmd = MotionCommand::new(MotionAction::FollowLine, Some(StopCriterion::LineLost));
    cmd.min_distance_m = Some(1.0);
    m.start(cmd);
    let mut g = GaitCommand::STOP;
    let mut statuses = Vec::new();
    for tick in 0..400 {
        // The line disappears after 0.2 m of travel and never comes back.
        let line = if m.forward_m() < 0.2 && tick < 200 {
            on_line()
        } else {
            None
        };
        let out = m.step(&perception(line, false, &g), DT);
        g = out.gait;
        statuses.push(out.status);
        if matches!(out.status, MotionStatus::Done | MotionStatus::Failed(_)) {
            break;
        }
    }
    assert!(
        statuses.contains(&MotionStatus::Recovering),
        "a search, not the edge's end"
    );
    assert!(!statuses.contains(&MotionStatus::Done));
}

#[test]
fn crossroad_criterion_ignores_the_crossroad_being_left() {
    let mut m = motion();
    m.start(MotionCommand::new(
        MotionAction::FollowLine,
        Some(StopCriterion::Crossroad),
    ));
    let mut g = GaitCommand::STOP;
    // In view for the first 0.5 s (the node just left), then clear, then a new one at 2 s.
    let mut done_at = None;
    for tick in 0..300 {
        let t = tick as f64 * DT;
        let crossroad = !(0.5..2.0).contains(&t);
        let out = m.step(&perception(on_line(), crossroad, &g), DT);
        g = out.gait;
        if out.status == MotionStatus::Done {
            done_at = Some(t);
            break;
        }
    }
    let t = done_at.unwrap();
    assert!((2.1..2.2).contains(&t), "{t}");
}

#[test]
fn an_unexpected_crossroad_does_not_end_a_distance_command() {
    let mut m = motion();
    m.start(MotionCommand::new(
        MotionAction::FollowLine,
        Some(StopCriterion::DistanceM(0.5)),
    ));
    let mut g = GaitCommand::STOP;
    let mut travelled = 0.0;
    loop {
        let p = perception(on_line(), true, &g);
        travelled += p.moved.x;
        let out = m.step(&p, DT);
        g = out.gait;
        if out.status == MotionStatus::Done {
            break;
        }
        assert_eq!(out.status, MotionStatus::Running);
    }
    assert!((travelled - 0.5).abs() < 0.01);
}

/// Stop on the line last seen, with nothing in view meanwhile: where the body ends (the
/// odometry summed, body frame at the start) and the last gait command.
fn stop_on_line(m: &mut MotionManager, mut g: GaitCommand) -> (Vector2<f64>, GaitCommand) {
    m.start(MotionCommand::new(MotionAction::StopOnLine, None));
    let mut at = Vector2::zeros();
    loop {
        let p = perception(None, false, &g);
        at += p.moved;
        let out = m.step(&p, DT);
        g = out.gait;
        if out.status == MotionStatus::Done {
            return (at, g);
        }
    }
}

#[test]
fn turn_walk_seek_and_stop_on_the_line() {
    let mut m = motion();
    // Turn 70° right.
    m.start(MotionCommand::new(
        MotionAction::Turn {
            angle_rad: -70f64.to_radians(),
        },
        None,
    ));
    let (mut g, mut turned) = (GaitCommand::STOP, 0.0);
    loop {
        let p = perception(None, false, &g);
        turned += p.turned_rad;
        let out = m.step(&p, DT);
        g = out.gait;
        assert!(g.rotation <= 0.0 && g.step_length == 0.0);
        if out.status == MotionStatus::Done {
            break;
        }
    }
    assert!((turned + 70f64.to_radians()).abs() < 0.03, "{turned}");

    // Seek the line for at most 0.5 m; it shows up after 0.3 m.
    let mut seek = MotionCommand::new(MotionAction::SeekLine, Some(StopCriterion::LineFound));
    seek.max_distance_m = Some(0.5);
    m.start(seek);
    let mut s = 0.0;
    let crossing = LinePoints {
        near: Vector2::new(0.25, -0.13),
        far: Vector2::new(0.35, 0.13),
        tape: None,
    };
    loop {
        let line = (s >= 0.3).then_some(crossing);
        let p = perception(line, false, &g);
        s += p.moved.x;
        let out = m.step(&p, DT);
        g = out.gait;
        if out.status == MotionStatus::Done {
            break;
        }
        assert_eq!(out.status, MotionStatus::Running);
    }
    assert!((0.3..0.36).contains(&s), "{s}");

    // Stop on it: the closest point of the line through P1, P2 to the body centre.
    let at;
    (at, g) = stop_on_line(&mut m, g);
    // Independent: distance from the origin to the line through the two points.
    let d = crossing.far - crossing.near;
    let dist = (crossing.near.x * d.y - crossing.near.y * d.x).abs() / d.norm();
    assert!((at.norm() - dist).abs() < 0.011, "{} vs {dist}", at.norm());
    let cross = (at - crossing.near).perp(&d).abs() / d.norm();
    assert!(cross < 0.011, "{cross}");

    // A seek that finds nothing within its bound fails.
    m.start(seek);
    let mut failure = None;
    for _ in 0..1000 {
        let out = m.step(&perception(None, false, &g), DT);
        g = out.gait;
        if let MotionStatus::Failed(f) = out.status {
            failure = Some(f);
            break;
        }
    }
    assert!(matches!(
        failure,
        Some(MotionFailure::BoundReached {
            criterion: Some(StopCriterion::LineFound),
            ..
        })
    ));
    // Stopping on a line with none in view fails at once.
    m.start(MotionCommand::new(MotionAction::StopOnLine, None));
    let out = m.step(&perception(None, false, &g), DT);
    assert_eq!(
        out.status,
        MotionStatus::Failed(MotionFailure::NoLineToStopOn)
    );
}

/// A seek that walks its distance without the line scans for it in place: a line 60° to the
/// right of the path (seen only when the robot faces within 20° of it) is found by turning, and
/// the command ends done, facing it. With no line anywhere, the scan turns ±90° and fails.
#[test]
fn a_seek_scans_for_a_line_beside_its_path() {
    let mut m = motion();
    let mut seek = MotionCommand::new(MotionAction::SeekLine, Some(StopCriterion::LineFound));
    seek.max_distance_m = Some(0.3);
    let beside = LinePoints {
        near: Vector2::new(0.25, 0.0),
        far: Vector2::new(0.45, 0.0),
        tape: None,
    };
    for (line_at, found) in [(Some(-60f64.to_radians()), true), (None, false)] {
        m.start(seek);
        let (mut g, mut yaw, mut walked) = (GaitCommand::STOP, 0.0f64, 0.0);
        let (mut most_left, mut most_right) = (0.0f64, 0.0f64);
        let status = loop {
            let visible = line_at.is_some_and(|a: f64| (yaw - a).abs() < 20f64.to_radians());
            let p = perception(visible.then_some(beside), false, &g);
            yaw += p.turned_rad;
            walked += p.moved.x;
            (most_left, most_right) = (most_left.max(yaw), most_right.min(yaw));
            let out = m.step(&p, DT);
            g = out.gait;
            if matches!(out.status, MotionStatus::Done | MotionStatus::Failed(_)) {
                break out.status;
            }
        };
        assert!((0.3..0.32).contains(&walked), "{walked}");
        if found {
            assert_eq!(status, MotionStatus::Done);
            assert!(
                (yaw + 60f64.to_radians()).abs() < 20f64.to_radians(),
                "{yaw}"
            );
        } else {
            assert!(matches!(
                status,
                MotionStatus::Failed(MotionFailure::BoundReached { .. })
            ));
            assert!(
                most_left > 1.5 && most_right < -1.5,
                "{most_left} {most_right}"
            );
            assert!(yaw.abs() < 0.05, "back to the original heading: {yaw}");
        }
    }
}

/// A dead end ahead: one goal point where the tape leaves the view at 0.45 m and its end at
/// 0.2 m. Stopping on the line walks to the tape's nearest point, its end, not to where it
/// leaves the view.
#[test]
fn stopping_on_a_dead_end_stops_at_its_end() {
    let mut m = motion();
    let tip = Vector2::new(0.45, 0.02);
    let end = Vector2::new(0.2, 0.01);
    let mut p = perception(
        Some(LinePoints {
            near: tip,
            far: tip,
            tape: None,
        }),
        false,
        &GaitCommand::STOP,
    );
    p.line_end = Some(end);
    m.step(&p, DT);
    let (at, _) = stop_on_line(&mut m, GaitCommand::STOP);
    // Independent: the end is the segment's point nearest the robot.
    assert!((at - end).norm() < 0.012, "{at:?}");
}

/// The stride is kept where the tripod stays statically stable: sideways steps (stopping on a
/// line beside the robot) within 0.03 m, and following a line that turns, shortened by half
/// the fraction of a radian each step turns — against the stable walks measured open loop on
/// the thesis model (0.05 m ahead, 0.03 m sideways, 0.045 m turning 0.2 rad).
#[test]
fn strides_stay_within_the_tripods_stable_walks() {
    let mut m = motion();
    // A line beside the robot, to its left: stop on it, stepping sideways.
    let beside = LinePoints {
        near: Vector2::new(0.0, 0.2),
        far: Vector2::new(0.3, 0.2),
        tape: None,
    };
    m.step(&perception(Some(beside), false, &GaitCommand::STOP), DT);
    m.start(MotionCommand::new(MotionAction::StopOnLine, None));
    let out = m.step(&perception(None, false, &GaitCommand::STOP), DT);
    assert!(
        (out.gait.direction - FRAC_PI_2).abs() < 1e-9,
        "{:?}",
        out.gait
    );
    assert!((out.gait.step_length - 0.03).abs() < 1e-9, "{:?}", out.gait);
    // A line bending away to the left: the tracker turns, the stride shortens with it.
    let mut m = motion();
    m.start(MotionCommand::new(MotionAction::FollowLine, None));
    let bend = LinePoints {
        near: Vector2::new(0.2, 0.0),
        far: Vector2::new(0.4, 0.2),
        tape: None,
    };
    let ahead = MotionConfig::default().walk_step_length_m;
    let mut g = GaitCommand::STOP;
    for _ in 0..200 {
        g = m.step(&perception(Some(bend), false, &g), DT).gait;
        let (s, c) = g.direction.sin_cos();
        let ellipse = 1.0 / ((c / ahead).powi(2) + (s / 0.03).powi(2)).sqrt();
        assert!(
            g.step_length <= ellipse * (1.0 - 0.5 * g.rotation.abs()) + 1e-12,
            "{g:?}"
        );
    }
    assert!(g.rotation > 0.1 && g.step_length < 0.96 * ahead, "{g:?}");
}

#[test]
fn invalid_perception_stops_without_panicking() {
    let mut m = motion();
    m.start(MotionCommand::new(MotionAction::WalkBlind, None));
    let mut p = perception(None, false, &GaitCommand::STOP);
    p.moved.x = f64::NAN;
    let out = m.step(&p, DT);
    assert_eq!(out.gait, GaitCommand::STOP);
    assert!(matches!(
        out.status,
        MotionStatus::Failed(MotionFailure::InvalidInput(_))
    ));
}

// ---------------------------------------------------------------------------------------
// Transfer management

fn traversal(c: &Course, edge: &str, from: u32, to: u32) -> Traversal {
    Traversal {
        edge: c.edge_index(edge).unwrap(),
        from: c.node_index(from).unwrap(),
        to: c.node_index(to).unwrap(),
    }
}

/// Run a transfer to its end, every motion command completing at once.
fn queue_of(tm: &mut TransferManager, t: Traversal, heading: f64) -> Vec<MotionCommand> {
    let mut out = Vec::new();
    let mut status = MotionStatus::Idle;
    for _ in 0..20 {
        let cmd = tm.step(
            &TransferEvents {
                traversal: Some(t),
                heading_rad: heading,
                motion: status,
            },
            DT,
        );
        match cmd {
            TransferCommand::Start { command, .. } => {
                out.push(command);
                status = MotionStatus::Done;
            }
            TransferCommand::EdgeDone => return out,
            other => panic!("{other:?}"),
        }
    }
    panic!("the queue did not end");
}

#[test]
fn the_seeds_4_to_13_queue() {
    let c = Arc::new(Course::seed());
    let mut tm = TransferManager::new(c.clone());
    let y = traversal(&c, "Y", 4, 13);
    // Arriving at 4 along D.
    let d = c.edge_index("D").unwrap();
    let heading = c.arrival_heading(d, c.node_index(4).unwrap()).unwrap();
    let q = queue_of(&mut tm, y, heading);
    let f = c.edge_index("F").unwrap();
    let face_f = c.departure_heading(f, c.node_index(4).unwrap()).unwrap();
    // F leaves 4 at 225° (the course file's reconstruction).
    assert!(
        (face_f.to_degrees() + 135.0).abs() < 1.0,
        "{}",
        face_f.to_degrees()
    );
    let want_turn = hexapod_nav::course::wrap_angle(face_f - heading);
    let kinds: Vec<MotionAction> = q.iter().map(|m| m.action).collect();
    assert_eq!(
        kinds,
        [
            MotionAction::Turn {
                angle_rad: want_turn
            },
            MotionAction::FollowLine,
            MotionAction::Turn {
                angle_rad: -1.22173
            },
            MotionAction::WalkBlind,
            MotionAction::SeekLine,
            MotionAction::StopOnLine,
        ]
    );
    assert_eq!(q[1].until, Some(StopCriterion::DistanceM(0.5)));
    assert_eq!(q[3].until, Some(StopCriterion::DistanceM(0.5)));
    assert_eq!(q[4].until, Some(StopCriterion::LineFound));
    assert_eq!(q[4].max_distance_m, Some(0.5));
}

#[test]
fn arriving_along_a_tape_that_runs_on_through_the_node_needs_no_turn() {
    // Node 3 of the seed course: C (from 1) and D meet there in line.
    let c = Arc::new(Course::seed());
    let n3 = c.node_index(3).unwrap();
    let ce = c.edge_index("C").unwrap();
    let on = (0..c.edges.len())
        .find(|&e| e != ce && c.edges[e].tape.is_some() && c.departure_heading(e, n3).is_some())
        .expect("the other tape at node 3");
    let other = if c.edges[on].from == n3 {
        c.edges[on].to
    } else {
        c.edges[on].from
    };
    let onward = Traversal {
        edge: on,
        from: n3,
        to: other,
    };
    // The heading estimate lags 0.4 rad behind the tape.
    let heading = c.departure_heading(on, n3).unwrap() + 0.4;
    let mut tm = TransferManager::new(c.clone());
    queue_of(&mut tm, traversal(&c, "C", 1, 3), PI);
    tm.arrived();
    let q = queue_of(&mut tm, onward, heading);
    assert_eq!(q[0].action, MotionAction::Turn { angle_rad: 0.0 });
    // Not having arrived along C (a re-plan, the mission's start), the turn is the estimate's.
    tm.reset();
    let q = queue_of(&mut tm, onward, heading);
    assert!(
        matches!(q[0].action, MotionAction::Turn { angle_rad } if (angle_rad + 0.4).abs() < 1e-9)
    );
    // Turning back along the tape it came by is a turn, arrived or not.
    let mut tm = TransferManager::new(c.clone());
    queue_of(&mut tm, traversal(&c, "C", 1, 3), PI);
    tm.arrived();
    let back = c.arrival_heading(ce, n3).unwrap();
    let q = queue_of(&mut tm, traversal(&c, "C", 3, 1), back);
    assert!(matches!(q[0].action, MotionAction::Turn { angle_rad } if angle_rad.abs() > 3.0));
}

#[test]
fn default_queues_follow_the_line_to_what_the_end_node_shows() {
    let c = Arc::new(Course::seed());
    let mut tm = TransferManager::new(c.clone());
    // B: 1 → 2, a crossroad: follow until a crossroad, then the approach.
    let q = queue_of(&mut tm, traversal(&c, "B", 1, 2), FRAC_PI_2);
    assert_eq!(q.len(), 3);
    assert_eq!(q[1].action, MotionAction::FollowLine);
    assert_eq!(q[1].until, Some(StopCriterion::Crossroad));
    assert_eq!(
        q[2].until,
        Some(StopCriterion::DistanceM(CROSSROAD_APPROACH_M))
    );
    // G: 3 → 14, a dead end: follow until the line ends.
    let q = queue_of(&mut tm, traversal(&c, "G", 3, 14), PI);
    assert_eq!(q[1].until, Some(StopCriterion::LineLost));
    // … then onto the node, whose line's end left the view at the footprint's near edge.
    assert_eq!(q[2].action, MotionAction::WalkBlind);
    assert_eq!(
        q[2].until,
        Some(StopCriterion::DistanceM(LINE_END_APPROACH_M))
    );
    // C: 1 → 3, two tapes meet in line at 3: follow the edge's length.
    let q = queue_of(&mut tm, traversal(&c, "C", 1, 3), PI);
    assert_eq!(q[1].until, Some(StopCriterion::DistanceM(2.3)));
    // T (off the line) 4 → 14: walk blind, seek the line near 14, stop on it.
    let q = queue_of(&mut tm, traversal(&c, "T", 4, 14), -FRAC_PI_2);
    let kinds: Vec<MotionAction> = q.iter().skip(1).map(|m| m.action).collect();
    assert_eq!(
        kinds,
        [
            MotionAction::WalkBlind,
            MotionAction::SeekLine,
            MotionAction::StopOnLine
        ]
    );
    // Facing the edge already: the turn is (close to) zero.
    assert!(matches!(q[0].action, MotionAction::Turn { angle_rad } if angle_rad.abs() < 1e-9));
}

#[test]
fn bad_command_queues_are_refused_with_the_key() {
    use hexapod_kinematics::ConfigError;
    let base = hexapod_nav::course::TEST_COURSE_TOML;
    let key = |extra: &str| match Course::parse(&format!("{base}\n{extra}"), "test_course.toml") {
        Err(ConfigError::Invalid { key, .. }) => key,
        other => panic!("{other:?}"),
    };
    // The last edge of the test course is g (4 → 0, index 6).
    assert_eq!(
        key("[[edges.commands]]\naction = \"follow_line\"\n"),
        "edges[6].commands[0].until"
    );
    assert_eq!(
        key("[[edges.commands]]\naction = \"turn_to_edge\"\nedge = \"b\"\n"),
        "edges[6].commands[0].edge"
    );
    assert_eq!(
        key("[[edges.commands]]\naction = \"turn_to_edge\"\nedge = \"zz\"\n"),
        "edges[6].commands[0].edge"
    );
    assert_eq!(
        key("[[edges.commands]]\naction = \"walk_blind\"\nuntil = { distance_m = -1.0 }\n"),
        "edges[6].commands[0].until"
    );
    assert_eq!(
        key("[[edges.commands]]\naction = \"turn\"\n"),
        "edges[6].commands[0].angle_rad"
    );
    assert_eq!(
        key("[[edges.commands]]\naction = \"turn\"\nangle_rad = 1.0\nuntil = \"crossroad\"\n"),
        "edges[6].commands[0].until"
    );
    // A queue that is fine, for both directions.
    let ok = "[[edges.commands]]\naction = \"turn_to_edge\"\nedge = \"f\"\n\
              [[edges.commands]]\naction = \"walk_blind\"\nuntil = { time_s = 2.0 }\n\
              [[edges.reverse_commands]]\naction = \"seek_line\"\nmax_distance_m = 3.0\n";
    let c = Course::parse(&format!("{base}\n{ok}"), "test_course.toml").unwrap();
    assert_eq!(c.edges[6].commands.len(), 2);
    assert_eq!(
        c.edges[6].reverse_commands[0].until,
        Some(StopCriterion::LineFound)
    );
}

// ---------------------------------------------------------------------------------------
// Goal and path management

#[test]
fn goals_in_the_given_order_and_the_last_ends_the_run() {
    let mut g = GoalManager::new(vec![
        Goal::Node(8),
        Goal::Node(15),
        Goal::Node(11),
        Goal::Node(16),
    ]);
    let mut seen = Vec::new();
    let mut cmd = g.step(&GoalEvents::default(), DT);
    while let GoalCommand::Pursue { index } = cmd {
        seen.push(index);
        assert_eq!(
            g.step(&GoalEvents::default(), DT),
            cmd,
            "holds until reached"
        );
        cmd = g.step(&GoalEvents { reached: true }, DT);
    }
    assert_eq!(seen, [0, 1, 2, 3]);
    assert_eq!(
        g.step(&GoalEvents { reached: true }, DT),
        GoalCommand::Finished
    );
}

#[test]
fn path_management_walks_the_route_and_replans() {
    let c = Course::seed();
    let mut pm = PathManager::new(&c);
    let goal = Goal::Node(8);
    let idx = |id| c.node_index(id).unwrap();
    let mut ev = PathEvents {
        goal: Some((0, &goal)),
        node: idx(0),
        edge_done: false,
        relocalized: false,
    };
    let mut names = Vec::new();
    loop {
        match pm.step(&ev, DT) {
            PathCommand::Traverse(t) => {
                names.push(c.edges[t.edge].name.clone());
                ev.node = t.to;
                ev.edge_done = true;
            }
            PathCommand::GoalReached => break,
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(names, ["A", "B", "D", "Y", "X"]);
    // Relocalized at 6 on the way to 8: a new plan from 6 (J? no: 6 → 7 → 8 by M, H).
    let mut pm = PathManager::new(&c);
    ev.node = idx(4);
    ev.edge_done = false;
    assert!(matches!(pm.step(&ev, DT), PathCommand::Traverse(_)));
    ev.node = idx(6);
    ev.relocalized = true;
    let PathCommand::Traverse(t) = pm.step(&ev, DT) else {
        panic!()
    };
    assert_eq!(c.nodes[t.from].id, 6);
    assert_eq!(pm.route().unwrap().nodes, [6, 7, 8]);
    assert_eq!(pm.replans(), 1);
    // An unreachable goal is a failure, not a panic.
    let up = Goal::Node(0);
    let ev = PathEvents {
        goal: Some((1, &up)),
        node: idx(4),
        edge_done: false,
        relocalized: false,
    };
    assert!(matches!(pm.step(&ev, DT), PathCommand::Failed(_)));
    // Edge goals.
    let e = Goal::Edge("X".into());
    let ev = PathEvents {
        goal: Some((2, &e)),
        node: idx(0),
        edge_done: false,
        relocalized: false,
    };
    assert!(matches!(pm.step(&ev, DT), PathCommand::Traverse(_)));
    assert_eq!(pm.route().unwrap().nodes, [0, 1, 2, 4, 13, 8]);
}

// ---------------------------------------------------------------------------------------
// Whole missions on the test course, with a scripted view

/// What the script shows at path odometer `s` (forward metres walked since the start).
struct View {
    line: bool,
    crossroad: bool,
    /// Extra rotation the robot makes per metre walked (the line bending, a wrong branch),
    /// rad/m.
    extra_turn: f64,
}

fn run_mission(
    mission: &mut Mission,
    mut view: impl FnMut(f64) -> View,
    max_ticks: usize,
) -> (MissionStatus, f64) {
    let mut g = GaitCommand::STOP;
    let mut s = 0.0;
    for _ in 0..max_ticks {
        let v = view(s);
        let (moved, turned) = odometry(&g);
        s += moved.x;
        let p = Perception {
            line: if v.line { on_line() } else { None },
            crossroad: v.crossroad,
            moved,
            turned_rad: turned + v.extra_turn * moved.x,
            line_end: None,
            floor_rgb: None,
            exits: Default::default(),
        };
        let out = mission.step(&p, DT);
        g = out.gait;
        if matches!(
            out.status,
            MissionStatus::Finished | MissionStatus::Stopped(_)
        ) {
            assert_eq!(out.gait, GaitCommand::STOP);
            return (out.status, s);
        }
    }
    panic!("the mission did not end within {max_ticks} ticks");
}

/// The scripted views show the line straight ahead all the way: the body never turns through
/// the tapes' bends, so bend matching (which would rightly take that for another line) is off;
/// nor do they show what lies beyond a goal, so goals on a line are claimed where the distance
/// says (no walk on to a fix and back, no refusal after a long dead reckoning).
fn scripted() -> MissionConfig {
    MissionConfig {
        bend_matching: false,
        detour_min_m: None,
        claim_max_along_m: None,
        ..MissionConfig::default()
    }
}

fn test_mission(goals: Vec<Goal>) -> Mission {
    Mission::new(Arc::new(Course::test_course()), 0, goals, scripted()).unwrap()
}

/// A goal on a line 2.39 m of dead reckoning from the last fix (the tee 1), whose tape beyond
/// reaches the next crossroad only after 2.29 m. With claims allowed 1.5 m from a fix before
/// the odometry's scale is measured, and about 2 m once edge a has measured it: no fix to come
/// back from within that, so the mission stops there, lost, rather than claim the goal.
#[test]
fn a_goal_too_far_from_any_fix_is_not_claimed() {
    let cfg = MissionConfig {
        bend_matching: false,
        claim_max_along_m: Some(1.5),
        ..MissionConfig::default()
    };
    let mut m = Mission::new(Arc::new(Course::test_course()), 0, vec![Goal::Node(3)], cfg).unwrap();
    let (status, s) = run_mission(
        &mut m,
        |s| View {
            line: true,
            crossroad: (1.99 - 0.45..1.99).contains(&s),
            extra_turn: 0.0,
        },
        10_000,
    );
    match status {
        MissionStatus::Stopped(MissionFailure::Lost(why)) => {
            assert!(why.contains("not claimed"), "{why}")
        }
        other => panic!("{other:?}"),
    }
    assert!((4.0..4.5).contains(&s), "stopped {s} m along");
}

/// Route 0 → 3 on the test course: a (1.99 m, to the tee 1), then b (2.39 m, to the goal 3,
/// where two tapes meet in line).
#[test]
fn mission_reaches_its_goal_by_crossroad_and_distance() {
    let mut m = test_mission(vec![Goal::Node(3)]);
    assert_eq!(m.route().unwrap().nodes, [0, 1, 3]);
    // The tee 1 is seen from 0.45 m before it until the robot stands on it.
    let (status, s) = run_mission(
        &mut m,
        |s| View {
            line: true,
            crossroad: (1.99 - 0.45..1.99).contains(&s),
            extra_turn: 0.0,
        },
        10_000,
    );
    assert_eq!(status, MissionStatus::Finished);
    assert_eq!(m.localization().node(), m.course().node_index(3).unwrap());
    assert_eq!((m.relocalizations(), m.replans()), (0, 0));
    // Seen at 1.54 m + 0.15 s of confirmation (0.03 m), the approach, then 2.39 m.
    assert!(
        (s - (1.54 + 0.03 + CROSSROAD_APPROACH_M + 2.39)).abs() < 0.03,
        "{s}"
    );
}

/// The tee's branches come and go from the view while the robot crosses it: a crossroad seen
/// again during the approach or just after it is the same crossroad, not a new fix, so there
/// is no second approach and no re-plan.
#[test]
fn a_flickering_crossroad_is_one_sighting() {
    let mut m = test_mission(vec![Goal::Node(3)]);
    let (status, s) = run_mission(
        &mut m,
        |s| View {
            line: true,
            crossroad: (1.54..1.75).contains(&s)
                || (1.80..1.95).contains(&s)
                || (2.05..2.3).contains(&s),
            extra_turn: 0.0,
        },
        10_000,
    );
    assert_eq!(status, MissionStatus::Finished);
    assert_eq!((m.relocalizations(), m.replans()), (0, 0));
    assert!(
        (s - (1.54 + 0.03 + CROSSROAD_APPROACH_M + 2.39)).abs() < 0.03,
        "{s}"
    );
}

/// On the seed course the crossroads 6 and 7 are 0.8 m apart (edge M, 0.884 m of tape). Leaving
/// 6, the robot sees 6's branches again as it turns onto M: 7 lies within the match radius of
/// where the camera looks, but 6 is nearer, so this is 6 seen again — no fix at 7 and no end of
/// the edge — and 7 is reached when it comes into view.
#[test]
fn the_crossroad_just_left_seen_again_is_not_the_next_one() {
    let course = Arc::new(Course::seed());
    let mut m = Mission::new(course, 6, vec![Goal::Node(7)], scripted()).unwrap();
    assert_eq!(m.course().edges[m.route().unwrap().edges[0].edge].name, "M");
    // 6's branches: out of view for the first 0.3 s, then in view for 0.4 s (a few cm).
    let mut tick = 0;
    let (status, s) = run_mission(
        &mut m,
        |s| {
            tick += 1;
            View {
                line: true,
                crossroad: (15..35).contains(&tick) || (0.884 - 0.45..0.884).contains(&s),
                extra_turn: 0.0,
            }
        },
        10_000,
    );
    assert_eq!(status, MissionStatus::Finished);
    assert_eq!((m.relocalizations(), m.replans()), (0, 0));
    // 7, the goal, seen from 0.434 m until the body is on it, 0.884 m: the approach goes on
    // until the crossroad has left the view, then the goal's exit distance.
    assert!((s - (0.884 + GOAL_CROSSROAD_EXIT_M)).abs() < 0.03, "{s}");
}

/// Stopped on the line X at the dead end 13 of the seed course, the line in view fixes the
/// heading that dead reckoning got wrong by 0.2 rad, facing along X or against it; a line
/// further off the estimate than the match angle, or too short a chord, fixes nothing.
#[test]
fn the_line_in_view_at_a_node_fixes_the_heading() {
    use hexapod_nav::mission::line_heading;
    let c = Course::seed();
    let node = c.node_index(13).unwrap();
    let (start, end) = (Vector2::new(1.6, 5.8), Vector2::new(1.7, 7.3));
    let along = (end - start).normalize();
    let on_x = |s: f64| start + along * s;
    // What the camera sees from `pos` facing `psi`: two points of X, body frame.
    let seen = |pos: Vector2<f64>, psi: f64, s0: f64, s1: f64| {
        let body = |p: Vector2<f64>| {
            let (sin, cos) = psi.sin_cos();
            let d = p - pos;
            Vector2::new(cos * d.x + sin * d.y, -sin * d.x + cos * d.y)
        };
        LinePoints {
            near: body(on_x(s0)),
            far: body(on_x(s1)),
            tape: None,
        }
    };
    let pos = Vector2::new(1.59, 5.69);
    let psi = 64.6f64.to_radians();
    let l = seen(pos, psi, 0.25, 0.55);
    let fixed = line_heading(&c, node, l, start, psi + 0.2).unwrap();
    assert!((fixed - psi).abs() < 1e-9, "{fixed} against {psi}");
    // Facing south, back along X from its far end.
    let pos = Vector2::new(1.72, 6.9);
    let psi = -100f64.to_radians();
    let l = seen(pos, psi, 0.6, 0.3);
    let fixed = line_heading(&c, node, l, pos, psi - 0.2);
    assert!(fixed.is_some_and(|h| (h - psi).abs() < 1e-9), "{fixed:?}");
    assert_eq!(line_heading(&c, node, l, pos, psi - 0.8), None);
    let short = seen(pos, psi, 0.35, 0.3);
    assert_eq!(line_heading(&c, node, short, pos, psi), None);
}

/// At the tee 1 the robot takes the chord e east instead of b north, sees the cross 2 where
/// no crossroad was expected, snaps to node 2 and re-plans 2 → 3 along c.
#[test]
fn wrong_branch_relocalizes_and_replans() {
    let mut m = test_mission(vec![Goal::Node(3)]);
    let at_tee = 1.54 + 0.03 + CROSSROAD_APPROACH_M;
    let (status, s) = run_mission(
        &mut m,
        |s| {
            // After the tee, the line tracker follows e, which bends the robot 90° right
            // over its first 0.3 m; node 2 is 2.7 m further.
            let on_e = s > at_tee && s < at_tee + 0.3;
            View {
                line: true,
                crossroad: (1.99 - 0.45..1.99).contains(&s)
                    || (at_tee + 2.7 - 0.45..at_tee + 2.7).contains(&s),
                // A quarter turn over 0.3 m.
                extra_turn: if on_e { -FRAC_PI_2 / 0.3 } else { 0.0 },
            }
        },
        20_000,
    );
    assert_eq!(status, MissionStatus::Finished);
    assert_eq!(m.relocalizations(), 1);
    assert_eq!(m.replans(), 1);
    assert_eq!(m.route().unwrap().nodes, [2, 3]);
    let c = m.course();
    assert_eq!(c.edges[m.route().unwrap().edges[0].edge].name, "c");
    // 2.7 m on e to the cross, then c (2.29 m, the goal by distance).
    assert!(s > at_tee + 2.7 + 2.0, "{s}");
}

/// A course of one tape: 2 m east from the start, a quarter turn left of 0.5 m radius, 3 m
/// north to a dead end (4.785 m of tape; the corner's middle at 1.893 m).
const ONE_BEND: &str = r#"
name = "one bend"
tape_width_m = 0.019
[[floor]]
name = "hall"
material = "white"
polygon = [[-1.0, -1.0], [4.0, -1.0], [4.0, 4.0], [-1.0, 4.0]]
[[nodes]]
id = 0
position = [0.0, 0.0]
kind = "start"
[[nodes]]
id = 1
position = [2.0, 3.0]
kind = "dead_end"
[[edges]]
name = "a"
from = 0
to = 1
length_m = 4.79
kind = "line"
waypoints = [[2.0, 0.0]]
corner_radius_m = 0.5
"#;

/// Walk the first edge's tape of `course` with the body turning through its corners (the
/// gait's rotation `rotation_scale` of the body's) and the gait's distance 12 % short of the
/// body's, the line straight ahead in view; per tick, `each` gets the body's distance along
/// the tape, the mission and its output, and ends the walk by returning `false`. Panics if
/// the walk does not end within 20 000 ticks.
fn walk_first_tape(
    course: Arc<Course>,
    goal: Goal,
    cfg: MissionConfig,
    rotation_scale: f64,
    mut each: impl FnMut(f64, &Mission, &MissionOutput) -> bool,
) {
    let mut m = Mission::new(course.clone(), 0, vec![goal], cfg).unwrap();
    let a = course.edges[0].tape.clone().unwrap();
    let heading = |s: f64| {
        let d = a.direction_at(s.min(a.length()));
        d.y.atan2(d.x)
    };
    let mut g = GaitCommand::STOP;
    let mut s = 0.0f64;
    for _ in 0..20_000 {
        let (moved, rotated) = odometry(&g);
        let turn = hexapod_nav::course::wrap_angle(heading(s + moved.x) - heading(s));
        s += moved.x;
        let p = Perception {
            line: on_line(),
            crossroad: false,
            moved: moved * 0.88,
            turned_rad: rotated + rotation_scale * turn,
            line_end: None,
            floor_rgb: None,
            exits: Default::default(),
        };
        let out = m.step(&p, DT);
        g = out.gait;
        if !each(s, &m, &out) {
            return;
        }
    }
    panic!("the walk did not end: {s} m along");
}

/// The one-bend tape walked as [`walk_first_tape`] does: per tick from 4.0 m to 4.5 m along
/// (the corner's window has closed by then: it widens with the distance since the last fix),
/// the body's distance along the tape and the estimate's error.
fn along_tape_errors(cfg: MissionConfig, rotation_scale: f64) -> Vec<(f64, f64)> {
    let course = Arc::new(Course::parse(ONE_BEND, "one bend").unwrap());
    let a = course.edges[0].tape.clone().unwrap();
    let mut out = Vec::new();
    walk_first_tape(course, Goal::Node(1), cfg, rotation_scale, |s, m, _| {
        if s > 4.0 {
            let (est, _) = a.project(&m.localization().position());
            out.push((s, (est - s).abs()));
        }
        s < 4.5
    });
    out
}

/// The leg odometry 12 % short: after the corner, bend matching takes the estimate back to the
/// body at the corner's middle, whether the gait's rotation is the body's, half of it or 1.6
/// times it, so the error is the odometry's since that middle only; without it, since the start.
#[test]
fn bend_matching_fixes_the_distance_along_the_tape() {
    let middle = 1.5 + 0.125 * std::f64::consts::PI;
    for k in [1.0, 0.5, 1.6] {
        for (s, e) in along_tape_errors(MissionConfig::default(), k) {
            assert!(
                e <= 0.12 * (s - middle) + 0.03,
                "rotation × {k}: {e} m at {s} m"
            );
        }
    }
    for (s, e) in along_tape_errors(scripted(), 1.0) {
        assert!(
            e >= 0.12 * s - 0.03,
            "without bend matching: {e} m at {s} m"
        );
    }
}

/// A corner 0.8 m before a goal where two tapes meet in line (nothing to see there): the
/// tape's first straight is 1.5 m, its corner a quarter turn of 0.5 m radius.
const BEND_THEN_GOAL: &str = r#"
name = "a bend, then a goal"
tape_width_m = 0.019
[[floor]]
name = "hall"
material = "white"
polygon = [[-1.0, -1.0], [4.0, -1.0], [4.0, 4.0], [-1.0, 4.0]]
[[nodes]]
id = 0
position = [0.0, 0.0]
kind = "start"
[[nodes]]
id = 1
position = [2.0, 1.3]
kind = "goal"
[[nodes]]
id = 2
position = [2.0, 2.3]
kind = "dead_end"
[[edges]]
name = "a"
from = 0
to = 1
length_m = 3.085
kind = "line"
waypoints = [[2.0, 0.0]]
corner_radius_m = 0.5
[[edges]]
name = "b"
from = 1
to = 2
length_m = 1.0
kind = "line"
"#;

/// The leg odometry 12 % short, and a goal 0.8 m past a corner that is 2.3 m from the last
/// fix: the corner's window, as wide as the dead reckoning's error may be, would close only
/// beyond the goal. It closes before the body can have reached the goal, so the goal is
/// claimed on the corner's fix (within 0.15 m of the body), not on the dead reckoning.
#[test]
fn a_bend_just_before_a_goal_fixes_the_estimate_before_the_goal_is_claimed() {
    let course = Arc::new(Course::parse(BEND_THEN_GOAL, "bend, goal").unwrap());
    let cfg = MissionConfig {
        detour_min_m: None,
        claim_max_along_m: None,
        ..MissionConfig::default()
    };
    let len = course.edges[0].tape.as_ref().unwrap().length();
    let mut claimed = None;
    walk_first_tape(course, Goal::Node(1), cfg, 1.0, |s, _, out| {
        match &out.status {
            MissionStatus::Finished => {
                claimed = Some(s - len);
                false
            }
            MissionStatus::Stopped(why) => panic!("stopped: {why:?}"),
            _ => true,
        }
    });
    let past = claimed.unwrap();
    assert!(past.abs() < 0.15, "claimed {past} m past the goal");
}

/// A body that turns on the spot until it faces across its tape (as it does circling at a
/// crossroad), the line in view turning against it as its own tape would, does not follow the
/// tape any more: its place is unconfirmed. (Before, the view's angle folded at a quarter turn
/// — a tape seen either way along is the same tape — the track went on, and a goal was
/// claimed on the wrong branch.)
#[test]
fn a_body_facing_across_its_tape_does_not_follow_it() {
    let course = Arc::new(Course::parse(ONE_BEND, "one bend").unwrap());
    let mut m = Mission::new(course, 0, vec![Goal::Node(1)], MissionConfig::default()).unwrap();
    let (mut s, mut body) = (0.0f64, 0.0f64);
    let mut facing = Vec::new();
    while body < 2.0 {
        let (moved, turned) = if s < 0.3 {
            (Vector2::new(0.002, 0.0), 0.0)
        } else {
            (Vector2::new(0.0005, 0.0), 0.01)
        };
        s += moved.x;
        body += turned;
        m.step(&turned_view(Rotation2::new(-body), moved, turned), DT);
        if m.unconfirmed().is_some() {
            facing.push(body);
        }
    }
    let first = facing.first().copied();
    assert!(
        m.unconfirmed()
            .is_some_and(|w| w.contains("did not turn as the tape")),
        "{:?}",
        m.unconfirmed()
    );
    assert!(
        first.is_some_and(|b| b > 1.0),
        "off the tape at {first:?} rad"
    );
}

/// A blind walk east onto a dead end whose tape goes on east, in line with the walk.
const BLIND_IN_LINE: &str = r#"
name = "blind, in line"
tape_width_m = 0.019
[[floor]]
name = "hall"
material = "white"
polygon = [[-1.0, -1.0], [4.0, -1.0], [4.0, 1.0], [-1.0, 1.0]]
[[nodes]]
id = 0
position = [0.0, 0.0]
kind = "start"
[[nodes]]
id = 1
position = [2.0, 0.0]
kind = "dead_end"
[[nodes]]
id = 2
position = [3.0, 0.0]
kind = "dead_end"
[[edges]]
name = "walk"
from = 0
to = 1
length_m = 2.0
kind = "off_line"
[[edges]]
name = "t"
from = 1
to = 2
length_m = 1.0
kind = "line"
"#;

/// The blind walk first sees its dead end's tape 0.25 m past the end (it passed beside the
/// end, out of the camera's narrow view), and stops on it with no end in view, the dead
/// reckoning right. Within the blind arrival's tolerance (0.49 m after 2.25 m), but beyond the
/// node's capture radius along the tape: the robot turns back along the tape for its end
/// rather than claim the dead end where it stands.
#[test]
fn a_blind_walk_stopped_on_its_tape_past_the_end_goes_back_for_it() {
    let course = Arc::new(Course::parse(BLIND_IN_LINE, "blind, in line").unwrap());
    let mut m = Mission::new(course, 0, vec![Goal::Node(1)], MissionConfig::default()).unwrap();
    let mut g = GaitCommand::STOP;
    let mut x = 0.0f64;
    let mut turned = 0.0f64;
    for _ in 0..20_000 {
        let (moved, rotated) = odometry(&g);
        x += moved.x;
        turned += rotated;
        let line = (x >= 2.25).then(|| LinePoints {
            near: Vector2::new(0.18, 0.0),
            far: Vector2::new(0.48, 0.0),
            tape: None,
        });
        let out = m.step(&perception(line, false, &g), DT);
        g = out.gait;
        assert!(
            !matches!(out.status, MissionStatus::Finished),
            "the dead end was claimed {:.2} m past it",
            x - 2.0
        );
        if turned.abs() > 1.0 {
            // Turning back along the tape.
            return;
        }
    }
    panic!("the robot did not turn back: at {x} m");
}

/// The straight line ahead of the body as [`on_line`] has it, turned in the view by `view`,
/// with one tick's odometry.
fn turned_view(view: Rotation2<f64>, moved: Vector2<f64>, turned_rad: f64) -> Perception {
    Perception {
        line: Some(LinePoints {
            near: view * Vector2::new(0.18, 0.0),
            far: view * Vector2::new(0.48, 0.0),
            tape: None,
        }),
        crossroad: false,
        moved,
        turned_rad,
        line_end: None,
        floor_rgb: None,
        exits: Default::default(),
    }
}

/// On the one-bend tape's first straight, the body turns away from the tape by `offset(s)`
/// (rad, positive left) `s` m along, besides the gait's own turns, and the gait measures it
/// all exactly. With `line_turns` the line in view turns against the body, as the tape does
/// when the body weaves on it; without, it stays dead ahead, as another line that the body
/// follows does. Walk to 1.3 m and return the largest heading error against the body's from
/// 0.3 m to 0.9 m and the reason the place is unconfirmed, if any.
fn turning_away(offset: impl Fn(f64) -> f64, line_turns: bool) -> (f64, Option<String>) {
    let course = Arc::new(Course::parse(ONE_BEND, "one bend").unwrap());
    let mut m = Mission::new(course, 0, vec![Goal::Node(1)], MissionConfig::default()).unwrap();
    let mut g = GaitCommand::STOP;
    let (mut s, mut body, mut worst) = (0.0f64, 0.0f64, 0.0f64);
    while s < 1.3 {
        let (moved, rotated) = odometry(&g);
        let turn = rotated + offset(s + moved.x) - offset(s);
        s += moved.x;
        body += turn;
        let view = if line_turns {
            Rotation2::new(-body)
        } else {
            Rotation2::identity()
        };
        let p = turned_view(view, moved, turn);
        g = m.step(&p, DT).gait;
        if (0.3..0.9).contains(&s) && line_turns {
            let err = hexapod_nav::course::wrap_angle(m.localization().heading() - body);
            worst = worst.max(err.abs());
        }
    }
    (worst, m.unconfirmed().map(str::to_string))
}

/// While the view shows a crossroad, the line's far point may lie on any of its branches: a
/// far point on a branch 37° to the left, for 0.3 m of walking straight along the tape, does
/// not turn the heading estimate. (Taken for the tape's direction, it turned the estimate by
/// 37° just before a randomized robot's crossroad sighting, which then put the body 0.24 m
/// off.)
#[test]
fn a_far_point_on_a_crossroads_branch_does_not_turn_the_heading() {
    let course = Arc::new(Course::parse(ONE_BEND, "one bend").unwrap());
    let mut m = Mission::new(course, 0, vec![Goal::Node(1)], MissionConfig::default()).unwrap();
    let (mut s, mut worst) = (0.0f64, 0.0f64);
    while s < 1.0 {
        let moved = Vector2::new(0.002, 0.0);
        s += moved.x;
        let branch = (0.4..0.7).contains(&s);
        let mut p = turned_view(Rotation2::identity(), moved, 0.0);
        if branch {
            p.crossroad = true;
            p.line = Some(LinePoints {
                near: Vector2::new(0.18, 0.0),
                far: Vector2::new(0.18, 0.0) + Rotation2::new(0.65) * Vector2::new(0.3, 0.0),
                tape: None,
            });
        }
        m.step(&p, DT);
        worst = worst.max(m.localization().heading().abs());
    }
    assert!(worst < 0.05, "heading off by {worst} rad");
}

/// A body that weaves on the tape by half a radian and more either way, as it does after a
/// turn onto a line, is still on it: the line in view turns against the body, and the
/// heading follows the body's. (Taking the body's heading for the tape's, the weave alone
/// once read as another line.) A body that turns a quarter turn while the line in view stays
/// ahead follows another line, and the place is unconfirmed.
#[test]
fn a_body_weaving_on_the_tape_is_on_it_and_one_turning_with_its_line_is_not() {
    let weave = |s: f64| {
        if (0.3..0.9).contains(&s) {
            0.9 * (std::f64::consts::TAU * (s - 0.3) / 0.6).sin()
        } else {
            0.0
        }
    };
    let (worst, unconfirmed) = turning_away(weave, true);
    assert_eq!(unconfirmed, None);
    assert!(worst < 0.05, "heading off by {worst} rad");
    let away = |s: f64| (FRAC_PI_2 * (s - 0.3) / 0.3).clamp(0.0, FRAC_PI_2);
    let (_, unconfirmed) = turning_away(away, false);
    assert!(
        unconfirmed
            .as_deref()
            .is_some_and(|w| w.contains("did not turn as the tape")),
        "{unconfirmed:?}"
    );
}

/// Leaving the one-bend tape's dead end with the heading estimate 0.9 rad off (the leg
/// odometry's turning errs most in the turns onto a line's end and back), the body truly
/// along the tape: the line in view crosses the tape by the estimate's error, and there, where
/// the dead end's one tape is the only line, it fixes the heading rather than read as another
/// line.
#[test]
fn leaving_a_dead_end_the_line_in_view_fixes_the_heading() {
    let course = Arc::new(Course::parse(ONE_BEND, "one bend").unwrap());
    let cfg = MissionConfig {
        initial_heading_rad: Some(-FRAC_PI_2 + 0.9),
        ..MissionConfig::default()
    };
    let mut m = Mission::new(course, 1, vec![Goal::Node(0)], cfg).unwrap();
    let mut g = GaitCommand::STOP;
    // The body's true turn from the tape's direction.
    let (mut s, mut body) = (0.0, 0.0);
    while s < 0.6 {
        let (moved, rotated) = odometry(&g);
        s += moved.x;
        body += rotated;
        let view = Rotation2::new(-body);
        let p = turned_view(view, moved, rotated);
        g = m.step(&p, DT).gait;
    }
    assert_eq!(m.unconfirmed(), None);
    let err = hexapod_nav::course::wrap_angle(m.localization().heading() + FRAC_PI_2 - body);
    assert!(err.abs() < 0.05, "heading off by {err} rad");
}

/// The one-bend tape with a grey tile across its first straight, 0.6–1.1 m along.
fn one_bend_with_a_tile() -> Course {
    let tile = r#"
[[floor]]
name = "tile"
material = "grey"
polygon = [[0.6, -0.5], [1.1, -0.5], [1.1, 0.5], [0.6, 0.5]]
"#;
    let text = ONE_BEND.replacen("[[nodes]]", &format!("{tile}\n[[nodes]]"), 1);
    Course::parse(&text, "one bend, a tile").unwrap()
}

/// The boundaries a tape crosses: the tile's two edges across the tape, each where the map
/// has it; none where a region's edge runs along the tape.
#[test]
fn floor_boundaries_are_where_the_tape_crosses_a_region() {
    use hexapod_nav::mission::floor_boundaries;
    let c = one_bend_with_a_tile();
    let b = floor_boundaries(&c, c.edges[0].tape.as_ref().unwrap());
    assert_eq!(b.len(), 2, "{b:?}");
    assert!(
        (b[0].at_m - 0.6).abs() < 0.01 && (b[1].at_m - 1.1).abs() < 0.01,
        "{b:?}"
    );
    assert_eq!((b[0].from, b[0].to), (Material::White, Material::Grey));
    assert_eq!((b[1].from, b[1].to), (Material::Grey, Material::White));
    // A brown strip whose edge lies along the first 0.5 m of tape (y = 0): no fix there.
    let strip = r#"
[[floor]]
name = "strip"
material = "brown"
polygon = [[-0.5, 0.0], [0.5, 0.0], [0.5, 0.4], [-0.5, 0.4]]
"#;
    let text = ONE_BEND.replacen("[[nodes]]", &format!("{strip}\n[[nodes]]"), 1);
    let c = Course::parse(&text, "strip").unwrap();
    let b = floor_boundaries(&c, c.edges[0].tape.as_ref().unwrap());
    assert!(b.iter().all(|b| b.at_m > 0.6), "{b:?}");
}

/// The leg odometry 12 % short on the one-bend tape with its grey tile, bend matching off: the
/// camera's floor colour (what the map has 0.15 m ahead of the body) turns grey and back, and
/// each change is a fix, so past the tile the error is the odometry's since its far edge (and
/// the fix's few centimetres); without the floor's colour, since the start.
#[test]
fn a_floor_boundary_crossed_fixes_the_distance_along_the_tape() {
    let course = Arc::new(one_bend_with_a_tile());
    let tape = course.edges[0].tape.clone().unwrap();
    let colours = hexapod_nav::mission::FloorColours::default();
    let run = |floor: bool| {
        let mut m = Mission::new(course.clone(), 0, vec![Goal::Node(1)], scripted()).unwrap();
        let mut g = GaitCommand::STOP;
        let mut s = 0.0f64;
        let mut out = Vec::new();
        for _ in 0..20_000 {
            let (moved, rotated) = odometry(&g);
            s += moved.x;
            let seen = course.material_at(&tape.point_at(s + 0.15));
            let p = Perception {
                line: on_line(),
                crossroad: false,
                moved: moved * 0.88,
                turned_rad: rotated,
                line_end: None,
                floor_rgb: floor.then_some(match seen {
                    Material::White => colours.white,
                    Material::Grey => colours.grey,
                    Material::Brown => colours.brown,
                }),
                exits: Default::default(),
            };
            g = m.step(&p, DT).gait;
            if s > 1.15 {
                let (est, _) = tape.project(&m.localization().position());
                out.push((s, (est - s).abs()));
            }
            if s >= 1.45 {
                return (out, m.floor_fixes());
            }
        }
        panic!("the walk did not reach 1.45 m");
    };
    let (errors, fixes) = run(true);
    assert_eq!(fixes, 2);
    for (s, e) in errors {
        // The odometry's error since the far edge, and the fix's own: the change is seen at a
        // tick and confirmed 0.2 s later, both by the short odometry.
        assert!(e <= 0.12 * (s - 1.1) + 0.04, "{e} m at {s} m");
    }
    let (errors, fixes) = run(false);
    assert_eq!(fixes, 0);
    for (s, e) in errors {
        assert!(e >= 0.12 * s - 0.03, "without the floor: {e} m at {s} m");
    }
}

/// Following a curved line, the gait's rotation falls short of the body's (feet slip in
/// turns): here by 60 %, and its distance by 10 %. Run the route 0 → 3 (edge a, with its
/// quarter-turn corner, then b) and return the largest heading error on edge a and the
/// relocalizations.
fn under_rotating_walk(cfg: MissionConfig) -> (f64, u32, MissionStatus) {
    let course = Course::test_course();
    let mut m = Mission::new(Arc::new(Course::test_course()), 0, vec![Goal::Node(3)], cfg).unwrap();
    let route = m.route().unwrap().clone();
    let a = course.edges[route.edges[0].edge].tape.clone().unwrap();
    let a_len = a.length();
    let heading = |s: f64| {
        let d = a.direction_at(s.min(a_len));
        d.y.atan2(d.x)
    };
    let mut g = GaitCommand::STOP;
    let (mut s, mut worst) = (0.0f64, 0.0f64);
    for _ in 0..20_000 {
        let (moved, rotated) = odometry(&g);
        let turn = hexapod_nav::course::wrap_angle(heading(s + moved.x) - heading(s));
        s += moved.x;
        let p = Perception {
            line: on_line(),
            crossroad: (a_len - 0.45..a_len).contains(&s),
            moved: moved * 0.9,
            // The gait's own turns in place, and 40 % of the line's bending.
            turned_rad: rotated + 0.4 * turn,
            line_end: None,
            floor_rgb: None,
            exits: Default::default(),
        };
        let out = m.step(&p, DT);
        g = out.gait;
        if m.motion_command().action == MotionAction::FollowLine && s < a_len - 0.45 {
            let h = hexapod_nav::course::wrap_angle(m.localization().heading() - heading(s));
            worst = worst.max(h.abs());
        }
        if matches!(
            out.status,
            MissionStatus::Finished | MissionStatus::Stopped(_)
        ) {
            return (worst, m.relocalizations(), out.status);
        }
    }
    panic!("the mission did not end");
}

/// Dead reckoning along the followed tape keeps the heading near the tape's under a gait that
/// under-rotates, and the tee is the expected node; integrating the gait's rotation alone
/// (map matching disabled: any discrepancy drops the track) ends a quarter turn 0.9 rad off.
/// Map-matched, the heading error is what the 10 % distance error makes of the corner: the
/// estimate up to 8 cm behind on a 0.5 m radius, 0.28 rad at most.
#[test]
fn dead_reckoning_follows_the_tape_when_the_gait_under_rotates() {
    let (worst, relocalizations, status) = under_rotating_walk(scripted());
    assert_eq!(status, MissionStatus::Finished);
    assert!(worst < 0.3, "heading off by {worst} rad");
    assert_eq!(relocalizations, 0);
    let (worst_dr, _, _) = under_rotating_walk(MissionConfig {
        tape_heading_tolerance_rad: -1.0,
        ..scripted()
    });
    assert!(worst_dr > 0.8, "gait-only heading off by {worst_dr} rad");
    assert!(worst_dr > 3.0 * worst);
}

#[test]
fn mission_stops_with_a_reason_when_the_line_is_lost_for_good() {
    let mut m = test_mission(vec![Goal::Node(3)]);
    // The line disappears at 1.0 m and is not seen again (e.g. the camera fails).
    let mut gone = false;
    let (status, s) = run_mission(
        &mut m,
        |s| {
            gone |= s >= 1.0;
            View {
                line: !gone,
                crossroad: false,
                extra_turn: 0.0,
            }
        },
        10_000,
    );
    match status {
        MissionStatus::Stopped(MissionFailure::Motion {
            edge,
            index,
            failure: MotionFailure::LineLost { .. },
        }) => {
            assert_eq!(edge, "a");
            assert_eq!(index, 1);
        }
        other => panic!("{other:?}"),
    }
    assert!(s < 1.2, "{s}");
}

/// A line that ends (the robot sees it again each time it walks back) is searched at most
/// `max_recoveries` times.
#[test]
fn mission_stops_after_repeated_searches() {
    let mut m = test_mission(vec![Goal::Node(3)]);
    let (status, _) = run_mission(
        &mut m,
        |s| View {
            line: s < 1.0,
            crossroad: false,
            extra_turn: 0.0,
        },
        20_000,
    );
    assert!(
        matches!(
            status,
            MissionStatus::Stopped(MissionFailure::Motion {
                failure: MotionFailure::TooManyRecoveries(3),
                ..
            })
        ),
        "{status:?}"
    );
}

#[test]
fn the_last_goal_ends_the_run() {
    // Goals 1 then 3: the robot passes the tee as goal 1, then walks on to 3.
    let mut m = test_mission(vec![Goal::Node(1), Goal::Node(3)]);
    let (status, _) = run_mission(
        &mut m,
        |s| View {
            line: true,
            crossroad: (1.99 - 0.45..1.99).contains(&s),
            extra_turn: 0.0,
        },
        10_000,
    );
    assert_eq!(status, MissionStatus::Finished);
    // Finished missions stand still.
    let out = m.step(&Perception::default(), DT);
    assert_eq!(out.gait, GaitCommand::STOP);
    assert_eq!(out.status, MissionStatus::Finished);
}

#[test]
fn missions_refuse_unknown_or_unreachable_goals() {
    let c = Arc::new(Course::seed());
    let err =
        Mission::new(c.clone(), 0, vec![Goal::Node(42)], MissionConfig::default()).unwrap_err();
    assert!(err.to_string().contains("42"), "{err}");
    assert!(matches!(
        Mission::new(c.clone(), 4, vec![Goal::Node(0)], MissionConfig::default()),
        Err(MissionFailure::Plan { .. })
    ));
    assert!(matches!(
        Mission::new(c, 77, vec![Goal::Node(8)], MissionConfig::default()),
        Err(MissionFailure::UnknownStart(77))
    ));
}

/// Leaving node 15 on O, the branch K leaves 33° to the left of it: the tracker's far point is
/// looked for half that to the right while the robot crosses the junction, and straight ahead
/// again beyond it. Angles from the course file (an independent computation of the two
/// tapes' departure directions).
#[test]
fn leaving_a_junction_the_far_point_leans_away_from_the_neighbouring_branch() {
    let c = Arc::new(Course::seed());
    let mut m = Mission::new(
        c.clone(),
        15,
        vec![Goal::Node(16)],
        MissionConfig::default(),
    )
    .unwrap();
    let dir = |from: [f64; 2], to: [f64; 2]| (to[1] - from[1]).atan2(to[0] - from[0]);
    let o = dir([1.9, 9.7], [-0.5, 8.37]);
    let k = dir([1.9, 9.7], [1.13, 8.25]);
    let expected = -((k - o) / 2.0).min(0.3);
    assert!(expected < -0.25, "{expected}");
    let mut g = GaitCommand::STOP;
    let mut aims = Vec::new();
    for _ in 0..2000 {
        let out = m.step(&perception(on_line(), false, &g), DT);
        g = out.gait;
        if m.motion_command().action == MotionAction::FollowLine {
            aims.push(m.far_point_aim_rad());
        }
        if aims.len() > 500 {
            break;
        }
    }
    assert!(
        (aims[0] - expected).abs() < 1e-9,
        "{} vs {expected}",
        aims[0]
    );
    assert_eq!(*aims.last().unwrap(), 0.0, "beyond the junction");
}

/// The floor seen against the map: at the start of the test course the camera sees the white
/// hall (the gain is measured there, under a dim light); a brown floor, which the test course
/// has nowhere, is a contradiction once it has lasted 1.5 s: the mission stops, lost, and
/// claims nothing. The hall's white under the same light never is.
#[test]
fn a_floor_the_map_has_nowhere_near_stops_the_mission_lost() {
    let dim = |c: [f64; 3]| c.map(|v| 0.8 * v);
    let white = dim([225.0, 224.0, 218.0]);
    let brown = dim([152.0, 102.0, 62.0]);
    let run = |later: [f64; 3]| {
        let mut m = test_mission(vec![Goal::Node(3)]);
        let mut g = GaitCommand::STOP;
        for tick in 0..200 {
            let p = Perception {
                floor_rgb: Some(if tick < 40 { white } else { later }),
                ..perception(on_line(), false, &g)
            };
            let out = m.step(&p, DT);
            g = out.gait;
            if let MissionStatus::Stopped(f) = out.status {
                return Some((tick, f));
            }
        }
        None
    };
    match run(brown) {
        Some((tick, MissionFailure::Lost(why))) => {
            assert!(why.contains("brown"), "{why}");
            // 1.5 s of contradiction at 50 Hz after the 40 white ticks.
            assert!((40 + 74..=40 + 76).contains(&tick), "{tick}");
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(run(white), None);
}

/// A crossroad seen ahead: branches leave the junction `j` (body frame) in the map's
/// directions, turned by `rotation` (the heading estimate's error); each exit lies `reach` m
/// out along its branch (0.15–0.3 m: the view's border). The junction found from the exits,
/// the map's (unturned) directions and a prediction up to 4 cm off is `j`, for a four-way
/// cross and for a tee seen up its stem or along its bar.
mod junction {
    use super::*;
    use hexapod_nav::mission::{junction_and_turn_of, junction_of};
    use proptest::prelude::*;

    fn unit(a: f64) -> Vector2<f64> {
        Vector2::new(a.cos(), a.sin())
    }

    proptest! {
        #[test]
        fn the_junction_is_where_the_branches_cross(
            x in 0.15f64..0.45, y in -0.1f64..0.1, rotation in -0.2f64..0.2,
            along in -0.3f64..0.3, shape in 0usize..3,
            reach in proptest::collection::vec(0.15f64..0.3, 4),
            dx in -0.04f64..0.04, dy in -0.04f64..0.04,
        ) {
            let j = Vector2::new(x, y);
            let quarter = std::f64::consts::FRAC_PI_2;
            // The map's branch directions at the node, body frame (by the heading estimate).
            let angles: Vec<f64> = match shape {
                0 => vec![0.0, quarter, 2.0 * quarter, 3.0 * quarter],
                1 => vec![quarter, 2.0 * quarter, 3.0 * quarter], // a tee up its stem
                _ => vec![0.0, quarter, 2.0 * quarter],           // a tee along its bar
            };
            let branches: Vec<Vector2<f64>> = angles.iter().map(|a| unit(a + along)).collect();
            let exits: Vec<Vector2<f64>> = angles
                .iter()
                .zip(&reach)
                .map(|(a, r)| j + unit(a + along + rotation) * *r)
                .collect();
            // Where the dead reckoning puts it: a few centimetres off.
            let predicted = j + Vector2::new(dx, dy);
            let found = junction_of(&exits, &branches, predicted);
            prop_assert!(found.is_some(), "no junction from {exits:?}");
            let err = (found.unwrap() - j).norm();
            prop_assert!(err < 1e-9, "{err} m off");
            // Every shape has a tape through the junction: the view's rotation is measured.
            let turn = junction_and_turn_of(&exits, &branches, predicted).and_then(|(_, t)| t);
            prop_assert!(turn.is_some_and(|t| (t - rotation).abs() < 1e-9), "turn {turn:?}");
        }
    }

    proptest! {
        /// The tape through the crossroad kinked at the node (a jittered grid's nodes are
        /// off their neighbours' line by several degrees): the junction and the view's
        /// rotation are still found. Taking the two exits for one straight line put the
        /// junction centimetres off, and the third exit off its branch's line refuted it.
        #[test]
        fn a_tape_kinked_at_the_crossroad_still_fixes_the_junction(
            x in 0.25f64..0.45, y in -0.1f64..0.1, rotation in -0.2f64..0.2,
            kink in prop_oneof![-0.25f64..-0.1, 0.1f64..0.25], shape in 0usize..3,
            reach in proptest::collection::vec(0.15f64..0.3, 4),
            dx in -0.04f64..0.04, dy in -0.04f64..0.04,
        ) {
            let j = Vector2::new(x, y);
            let quarter = std::f64::consts::FRAC_PI_2;
            // The first branch of each shape is kinked off the line of its opposite.
            let angles: Vec<f64> = match shape {
                0 => vec![kink, quarter, 2.0 * quarter, 3.0 * quarter],
                1 => vec![quarter + kink, 2.0 * quarter, 3.0 * quarter],
                _ => vec![kink, quarter, 2.0 * quarter],
            };
            let branches: Vec<Vector2<f64>> = angles.iter().map(|a| unit(*a)).collect();
            let exits: Vec<Vector2<f64>> = angles
                .iter()
                .zip(&reach)
                .map(|(a, r)| j + unit(a + rotation) * *r)
                .collect();
            let predicted = j + Vector2::new(dx, dy);
            let found = junction_and_turn_of(&exits, &branches, predicted);
            prop_assert!(found.is_some(), "no junction from {exits:?}");
            let (found, turn) = found.unwrap();
            prop_assert!((found - j).norm() < 0.005, "{} m off", (found - j).norm());
            prop_assert!(turn.is_some_and(|t| (t - rotation).abs() < 0.01), "turn {turn:?}");
        }
    }

    /// Exits seen from a four-way cross with the heading estimate 10° left of the body's and the
    /// prediction 9 cm off (as a randomized robot saw them walking onto one): an exit matched
    /// first in the order seen took the branch of another that lies along it better, and the
    /// junction came out 9 cm to the side. Matched nearest-first, it is within 2 cm of where
    /// the branches cross, and the view's rotation is the heading's error.
    #[test]
    fn exits_are_matched_nearest_first() {
        let h = 0.17;
        let branches: Vec<Vector2<f64>> = [0.0, FRAC_PI_2, PI, -FRAC_PI_2]
            .iter()
            .map(|a| unit(a - h))
            .collect();
        // The cross at (0.20, -0.02), its tapes turned by the view's −0.1 rad.
        let j = Vector2::new(0.2, -0.02);
        let exits: Vec<Vector2<f64>> = [
            (-0.1, 0.42),
            (-PI / 2.0 - 0.1, 0.1),
            (FRAC_PI_2 - 0.1, 0.15),
            (PI - 0.1, 0.09),
        ]
        .iter()
        .map(|(a, r)| j + unit(*a) * *r)
        .collect();
        let predicted = Vector2::new(0.293, -0.073);
        let (found, turn) = junction_and_turn_of(&exits, &branches, predicted).expect("a junction");
        assert!((found - j).norm() < 0.02, "{found:?}");
        let turn = turn.expect("a tape through it");
        assert!((turn - (h - 0.1)).abs() < 0.02, "turn {turn}");
    }

    /// Exits that the map's crossroad does not explain give no junction: a cross whose two tapes
    /// the view would turn differently, or a single exit.
    #[test]
    fn exits_off_the_map_give_none() {
        let j = Vector2::new(0.3, 0.0);
        let branches = [unit(0.0), unit(FRAC_PI_2), unit(PI), unit(-FRAC_PI_2)];
        let mut exits: Vec<Vector2<f64>> = branches.iter().map(|d| j + d * 0.2).collect();
        assert!(junction_of(&exits, &branches, j).is_some());
        exits[1].x += 0.08; // the left branch's exit 8 cm off its line
        assert_eq!(junction_of(&exits, &branches, j), None);
        // One exit alone fixes no point.
        assert_eq!(junction_of(&exits[..1], &branches, j), None);
        // Nor do the two places where one straight tape crosses the view, past the crossroad:
        // matched to two branches, they would put a junction wherever the body is.
        let past = Vector2::new(-0.2, 0.05);
        let tape = [Vector2::new(0.2, 0.05), Vector2::new(0.45, 0.05)];
        assert_eq!(junction_of(&tape, &branches, past), None);
    }
}

/// A blind walk onto a dead end whose tape leaves it across the walk aims down that tape, so
/// that it crosses the tape whichever side it drifts to, then follows the tape back to its end;
/// one whose tape leaves along the walk keeps the default queue.
#[test]
fn a_blind_walk_aims_down_a_dead_end_tape_across_it() {
    use hexapod_nav::transfer::{
        Action, BLIND_AIM_FRACTION, BLIND_AIM_M, SEEK_EARLY_FRACTION, SEEK_MARGIN_M,
        blind_across_queue,
    };
    // From (0, 0) east to the dead end (1.5, 0), whose tape runs north, straight for 3 m: aimed
    // 0.4 m + 0.35 × 1.5 m down it.
    let q = blind_across_queue([0.0, 0.0], [1.5, 0.0], [0.0, 1.0], 3.0).unwrap();
    let down = BLIND_AIM_M + BLIND_AIM_FRACTION * 1.5;
    match q[0].action {
        Action::TurnTo { heading_rad } => assert!((heading_rad - down.atan2(1.5)).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    let walk = 1.5f64.hypot(down);
    let blind = walk - SEEK_MARGIN_M - SEEK_EARLY_FRACTION * walk;
    match q[1].until {
        Some(StopCriterion::DistanceM(d)) => assert!((d - blind).abs() < 1e-12, "{d} {blind}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(q[2].action, Action::SeekLine);
    // Its tape bends 0.6 m from the end: aimed 0.3 m down it, short of the bend; and never less
    // than 0.4 m.
    for (straight, want) in [(0.6, 0.3), (0.5, BLIND_AIM_M)] {
        let want = want.max(BLIND_AIM_M);
        let q = blind_across_queue([0.0, 0.0], [1.5, 0.0], [0.0, 1.0], straight).unwrap();
        match q[0].action {
            Action::TurnTo { heading_rad } => {
                assert!((heading_rad - want.atan2(1.5)).abs() < 1e-12, "{straight}")
            }
            other => panic!("{other:?}"),
        }
    }
    assert_eq!(q[3].action, Action::StopOnLine);
    // Then facing south, down the tape to its end, and onto the node.
    match q[4].action {
        Action::TurnTo { heading_rad } => assert!((heading_rad + FRAC_PI_2).abs() < 1e-12),
        other => panic!("{other:?}"),
    }
    assert_eq!(q[5].until, Some(StopCriterion::LineLost));
    assert_eq!(
        q[6].until,
        Some(StopCriterion::DistanceM(LINE_END_APPROACH_M))
    );
    // A tape leaving the dead end straight on (or back towards the walk): the default queue.
    assert!(blind_across_queue([0.0, 0.0], [1.5, 0.0], [1.0, 0.1], 3.0).is_none());
    assert!(blind_across_queue([0.0, 0.0], [1.5, 0.0], [-1.0, 0.2], 3.0).is_none());
    assert!(blind_across_queue([0.0, 0.0], [0.0, 0.0], [0.0, 1.0], 3.0).is_none());
}
