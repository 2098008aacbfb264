//! The detector on generated frames of known truth: goal points where the tape leaves the image,
//! crossroads, and frames with no line.

mod common;

use common::{BROWN, GREY, Scene, Tape, WHITE};
use hexapod_vision::{Detector, DetectorConfig, Thresholds, VisionError};
use nalgebra::Vector2;
use proptest::prelude::*;

const W: usize = 176;
const H: usize = 143;

fn v(x: f64, y: f64) -> Vector2<f64> {
    Vector2::new(x, y)
}

/// Run the default detector (downsampled to 88 × 72) and check every goal is within `tol`
/// processed px of a distinct tape exit and every exit has a goal.
fn check(scene: &Scene, tol: f64) -> Vec<Vector2<f64>> {
    let rgb = scene.render();
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let d = det
        .detect(&rgb, scene.width, scene.height, 0.0)
        .unwrap()
        .clone();
    assert_eq!((d.width, d.height), (88, 72));
    if let Ok(dir) = std::env::var("VISION_TEST_DUMP") {
        // Overlays for looking at a failure: VISION_TEST_DUMP=/tmp/dump cargo test …
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let (ow, oh, px) = hexapod_vision::io::overlay(&det, 6);
        let path = std::path::Path::new(&dir).join(format!("overlay_{n:03}.png"));
        hexapod_vision::io::save_png(&path, ow, oh, &px).unwrap();
        hexapod_vision::io::save_png(
            &path.with_extension("input.png"),
            scene.width as u32,
            scene.height as u32,
            &rgb,
        )
        .unwrap();
        let mut map = String::new();
        for y in 0..d.height {
            for x in 0..d.width {
                let i = y * d.width + x;
                map.push(match det.edges()[i] {
                    0 => '.',
                    _ => (b'0' + det.directions()[i]) as char,
                });
            }
            map.push('\n');
        }
        std::fs::write(path.with_extension("txt"), map).unwrap();
        eprintln!("{}: goals {:?}", path.display(), d.goals);
    }
    let truth = scene.exits(2.0);
    assert_eq!(
        d.goals.len(),
        truth.len(),
        "goals {:?} vs exits {:?}",
        d.goals,
        truth
    );
    for t in &truth {
        let best = d
            .goals
            .iter()
            .map(|g| (g - t).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            best <= tol,
            "exit {t:?}: nearest goal {best:.2} px; goals {:?}",
            d.goals
        );
    }
    // Input-frame goals are the same points at twice the scale.
    for (g, gi) in d.goals.iter().zip(&d.goals_input) {
        assert!((g * 2.0 + Vector2::repeat(0.5) - gi).norm() < 1e-12);
    }
    d.goals
}

#[test]
fn straight_tape_on_every_floor() {
    for (i, floor) in [WHITE, GREY, BROWN].into_iter().enumerate() {
        let s = Scene::new(W, H, floor)
            .tape(Tape::straight(v(88.0, 71.0), 90.0, 5.0))
            .realistic(10 + i as u64);
        check(&s, 1.5);
    }
}

#[test]
fn tapes_at_angles() {
    for (k, (x, deg)) in [
        (88.0, 60.0),
        (70.0, 120.0),
        (100.0, 75.0),
        (60.0, 135.0),
        (88.0, 20.0),
    ]
    .into_iter()
    .enumerate()
    {
        for floor in [WHITE, GREY, BROWN] {
            let s = Scene::new(W, H, floor)
                .tape(Tape::straight(v(x, 71.0), deg, 5.0))
                .realistic(100 + k as u64);
            check(&s, 1.5);
        }
    }
}

#[test]
fn curved_tape() {
    // Entering at the bottom and bending out through the right side, and a gentle S.
    let s = Scene::new(W, H, WHITE)
        .tape(Tape::arc(v(220.0, 150.0), 120.0, 180.0, 280.0, 5.0))
        .realistic(3);
    check(&s, 1.5);
    let s = Scene::new(W, H, GREY)
        .tape(Tape::arc(v(-60.0, 60.0), 160.0, -40.0, 40.0, 5.0))
        .realistic(4);
    check(&s, 1.5);
}

#[test]
fn tape_near_the_image_edge() {
    for (x, floor) in [(14.0, WHITE), (162.0, GREY), (16.0, BROWN)] {
        let s = Scene::new(W, H, floor)
            .tape(Tape::straight(v(x, 71.0), 90.0, 4.5))
            .realistic(7);
        check(&s, 1.5);
    }
}

#[test]
fn narrow_far_tape() {
    let s = Scene::new(W, H, WHITE)
        .tape(Tape::straight(v(88.0, 71.0), 80.0, 3.5))
        .realistic(8);
    check(&s, 1.5);
}

#[test]
fn specular_highlight_on_the_tape() {
    for floor in [WHITE, GREY, BROWN] {
        let mut s = Scene::new(W, H, floor)
            .tape(Tape::straight(v(88.0, 71.0), 95.0, 5.5))
            .realistic(21);
        s.highlight = Some((v(88.0, 60.0), 6.0, 110.0));
        check(&s, 1.5);
    }
}

#[test]
fn crossroad_gives_at_least_three_goals() {
    let cross = Scene::new(W, H, WHITE)
        .tape(Tape::straight(v(88.0, 71.0), 90.0, 5.0))
        .tape(Tape::straight(v(88.0, 60.0), 0.0, 5.0))
        .realistic(30);
    let rgb = cross.render();
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let d = det.detect(&rgb, W, H, 0.0).unwrap();
    assert!(d.crossroad(), "{:?}", d.goals);
    assert_eq!(d.goals.len(), 4, "{:?}", d.goals);
    check(&cross, 1.5);
    // A tee: the line goes on ahead and branches right.
    let tee = Scene::new(W, H, GREY)
        .tape(Tape::straight(v(88.0, 71.0), 90.0, 5.0))
        .tape(Tape::segment(v(88.0, 55.0), v(400.0, 55.0), 5.0))
        .realistic(31);
    let goals = check(&tee, 1.5);
    assert_eq!(goals.len(), 3);
}

#[test]
fn dead_end_gives_one_goal() {
    let s = Scene::new(W, H, WHITE)
        .tape(Tape::segment(v(90.0, 300.0), v(90.0, 60.0), 5.0))
        .realistic(40);
    let goals = check(&s, 1.5);
    assert_eq!(goals.len(), 1);
    assert!(goals[0].y > 68.0, "the exit at the bottom: {goals:?}");
    // The tape ends at (90, 60) input px: (44.75, 29.75) processed.
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let d = det.detect(&s.render(), W, H, 0.0).unwrap();
    assert_eq!(d.line_ends.len(), 1, "{:?}", d.line_ends);
    let end = d.line_ends[0];
    assert!((end - v(44.75, 29.75)).norm() <= 1.5, "{end:?}");
    assert!((d.line_ends_input[0] - (end * 2.0 + Vector2::repeat(0.5))).norm() < 1e-12);
}

#[test]
fn a_line_through_the_frame_has_no_end() {
    for s in [
        Scene::new(W, H, WHITE).tape(Tape::straight(v(88.0, 71.0), 80.0, 5.0)),
        Scene::new(W, H, GREY).tape(Tape::arc(v(176.0, 143.0), 90.0, 180.0, 270.0, 5.0)),
    ] {
        let mut det = Detector::new(DetectorConfig::default()).unwrap();
        let d = det.detect(&s.realistic(7).render(), W, H, 0.0).unwrap();
        assert_eq!(d.goals.len(), 2, "{:?}", d.goals);
        assert!(d.line_ends.is_empty(), "{:?}", d.line_ends);
    }
}

#[test]
fn frames_without_a_line() {
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    for fill in [0u8, 255, 225, 138] {
        let rgb = vec![fill; 3 * W * H];
        let d = det.detect(&rgb, W, H, 0.0).unwrap();
        assert!(d.no_line(), "fill {fill}: {:?}", d.goals);
        assert!(!d.crossroad());
    }
    for floor in [WHITE, GREY, BROWN] {
        let s = Scene::new(W, H, floor).realistic(50);
        let d = det.detect(&s.render(), W, H, 0.0).unwrap();
        assert!(d.no_line(), "{:?}", d.goals);
    }
}

#[test]
fn a_grey_tile_on_white_is_not_a_line() {
    // The tile's edge is a strong gradient, but neither side is black.
    let mut rgb = Scene::new(W, H, WHITE).realistic(60).render();
    for y in 0..H {
        for x in 90..W {
            for k in 0..3 {
                rgb[3 * (y * W + x) + k] = common::GREY[k];
            }
        }
    }
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    assert!(det.detect(&rgb, W, H, 0.0).unwrap().no_line());
}

#[test]
fn wrong_buffer_size_is_an_error() {
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    let err = det.detect(&[0; 10], 4, 4, 0.0).unwrap_err();
    assert!(matches!(
        err,
        VisionError::FrameSize {
            expected: 48,
            found: 10,
            ..
        }
    ));
    assert!(err.to_string().contains("4×4"));
    let bad = DetectorConfig {
        thresholds: Thresholds::Fixed { low: 90, high: 30 },
        ..DetectorConfig::default()
    };
    assert!(matches!(Detector::new(bad), Err(VisionError::Config(_))));
}

#[test]
fn full_resolution_and_luminance() {
    // Without downsampling, at 176 × 143, on luminance.
    let s = Scene::new(W, H, GREY)
        .tape(Tape::straight(v(80.0, 71.0), 70.0, 5.0))
        .realistic(70);
    let cfg = DetectorConfig {
        downsample: false,
        channel: hexapod_vision::Channel::Luminance,
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(cfg).unwrap();
    let d = det.detect(&s.render(), W, H, 0.0).unwrap();
    let truth = s.exits(1.0);
    assert_eq!(d.goals.len(), 2, "{:?}", d.goals);
    for t in truth {
        let best = d
            .goals
            .iter()
            .map(|g| (g - t).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(best <= 3.0, "{best}");
    }
}

#[test]
fn no_allocation_growth_after_warm_up() {
    // The buffers' capacity settles: a second run over the same frames does not grow them.
    let frames: Vec<Vec<u8>> = (0..4)
        .map(|k| {
            Scene::new(W, H, WHITE)
                .tape(Tape::straight(
                    v(60.0 + 20.0 * k as f64, 71.0),
                    80.0 + 5.0 * k as f64,
                    5.0,
                ))
                .realistic(k)
                .render()
        })
        .collect();
    let mut det = Detector::new(DetectorConfig::default()).unwrap();
    for f in &frames {
        det.detect(f, W, H, 0.0).unwrap();
    }
    let before = det.capacity_bytes();
    for f in &frames {
        det.detect(f, W, H, 0.0).unwrap();
    }
    assert_eq!(det.capacity_bytes(), before);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn any_frame_any_size_never_panics(
        w in 0usize..40, h in 0usize..40, seed in any::<u64>(), downsample in any::<bool>()
    ) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let rgb: Vec<u8> = (0..3 * w * h).map(|_| rng.random()).collect();
        let cfg = DetectorConfig { downsample, ..DetectorConfig::default() };
        let mut det = Detector::new(cfg).unwrap();
        let d = det.detect(&rgb, w, h, 0.0).unwrap();
        for g in &d.goals {
            prop_assert!(g.x.is_finite() && g.y.is_finite());
            prop_assert!(g.x >= 0.0 && g.y >= 0.0);
            prop_assert!(g.x <= d.width as f64 && g.y <= d.height as f64);
        }
    }
}

/// The floor's colour ahead: the mean of the frame's bottom third without the tape, whatever
/// the tape's share of it; none where the view is nearly all tape.
#[test]
fn the_floor_colour_leaves_the_tape_out() {
    let (w, h) = (176usize, 143usize);
    let frame = |floor: [u8; 3], tape_cols: std::ops::Range<usize>| {
        let mut rgb = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let c = if tape_cols.contains(&x) {
                    [28, 28, 30]
                } else {
                    floor
                };
                rgb[3 * (y * w + x)..3 * (y * w + x) + 3].copy_from_slice(&c);
            }
        }
        rgb
    };
    for floor in [[225u8, 224, 218], [138, 138, 136], [152, 102, 62]] {
        for tape in [80..96, 40..120] {
            let c = hexapod_vision::floor_colour(&frame(floor, tape.clone()), w, h).unwrap();
            for k in 0..3 {
                assert!(
                    (c[k] - floor[k] as f64).abs() < 1e-9,
                    "{c:?} against {floor:?}"
                );
            }
        }
    }
    assert_eq!(
        hexapod_vision::floor_colour(&frame([225, 224, 218], 0..170), w, h),
        None
    );
    // Bad input is no colour, not a panic.
    assert_eq!(hexapod_vision::floor_colour(&[0u8; 5], w, h), None);
}
