//! Navigation timing: A* over the seed's course (the worked example 0 → 8, with and without
//! its trace, and the whole goal list [8, 15, 11, 16]), one line-tracker step, and one mission
//! tick while following a line. All should be far below a 20 ms control tick.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{Criterion, criterion_group, criterion_main};
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::motion::LinePoints;
use hexapod_nav::{
    Course, Goal, Graph, LineTracker, LineTrackerConfig, LineView, Mission, MissionConfig,
    Perception, TapeEstimate,
};

fn nav(c: &mut Criterion) {
    let course = Course::seed();
    let graph = Graph::from_course(&course);

    c.bench_function("astar/seed_0_to_8", |b| {
        b.iter(|| black_box(&graph).plan(black_box(0), black_box(8)))
    });
    c.bench_function("astar/seed_0_to_8_traced", |b| {
        b.iter(|| black_box(&graph).plan_traced(black_box(0), black_box(8)))
    });
    c.bench_function("astar/seed_goal_list", |b| {
        b.iter(|| {
            let mut at = 0;
            let mut total = 0.0;
            for goal in [8, 15, 11, 16] {
                if let Ok(r) = black_box(&graph).plan(at, goal) {
                    total += r.length_m;
                }
                at = goal;
            }
            total
        })
    });
    c.bench_function("astar/seed_edge_goal_x", |b| {
        b.iter(|| black_box(&graph).plan_through_edge(black_box(0), black_box("X")))
    });

    let mut tracker = LineTracker::new(LineTrackerConfig::default()).expect("default gains");
    let (near, far) = (Vector2::new(0.18, 0.03), Vector2::new(0.46, -0.02));
    c.bench_function("line_tracker/step", |b| {
        b.iter(|| tracker.step(black_box(near), black_box(far), black_box(0.02)))
    });

    // The view's perception with a full trail (the tape fit) and a step on the tape.
    let mut view = LineView::new();
    for k in 0..40 {
        view.moved(Vector2::new(0.01, 0.0), 0.002);
        view.update(
            [
                Vector2::new(0.11, 0.01 + 0.0005 * k as f64),
                Vector2::new(0.5, 0.05),
            ],
            false,
        );
    }
    assert!(
        view.perception(Vector2::zeros(), 0.0)
            .line
            .and_then(|l| l.tape)
            .is_some()
    );
    c.bench_function("line_view/perception_with_trail", |b| {
        b.iter(|| black_box(&view).perception(black_box(Vector2::zeros()), 0.0))
    });
    let tape = TapeEstimate {
        offset_m: 0.01,
        heading_rad: 0.05,
        curvature_per_m: 1.0,
    };
    c.bench_function("line_tracker/step_on_tape", |b| {
        b.iter(|| tracker.step_on_tape(black_box(&tape), black_box(0.02)))
    });

    let mut mission = Mission::new(
        Arc::new(course),
        0,
        vec![Goal::Node(8)],
        MissionConfig::default(),
    )
    .expect("the seed's route");
    let p = Perception {
        line: Some(LinePoints {
            near,
            far,
            tape: None,
        }),
        crossroad: false,
        // No progress reported, so that the follow never ends however long the benchmark.
        moved: Vector2::zeros(),
        turned_rad: 0.0,
        line_end: None,
        floor_rgb: None,
        exits: Default::default(),
    };
    // Into the follow along A (12.1 m): every tick is then a line-tracking tick.
    for _ in 0..10 {
        mission.step(&p, 0.02);
    }
    assert!(
        matches!(
            mission.step(&p, 0.02).status,
            hexapod_nav::MissionStatus::Running { .. }
        ) && mission.motion_command().action == hexapod_nav::motion::MotionAction::FollowLine
    );
    c.bench_function("mission/step_following", |b| {
        b.iter(|| mission.step(black_box(&p), black_box(0.02)).gait)
    });
}

criterion_group!(benches, nav);
criterion_main!(benches);
