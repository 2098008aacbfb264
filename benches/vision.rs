//! Vision timing per stage, as the seed's Table 12.1 reports it (79 ms per 88 × 72 frame on
//! the CMUcam3's 60 MHz ARM7), one core, median over frames of the simulated camera on the
//! seed's course.
//!
//! Sizes: 88 × 72 (the seed's: 176 × 143 frames downsampled, channel extraction and
//! downsampling timed as "extract"), 176 × 143 and 640 × 480 (full resolution, no
//! downsampling). `HEXAPOD_BENCH_FRAMES=DIR` also writes the frames as PNG for
//! `benches/vision_compare.py`.

use std::hint::black_box;
use std::time::Instant;

use hexapod_kinematics::{ImageFrame, Robot};
use hexapod_nav::Course;
use hexapod_sim::scenarios::poses_on_tape;
use hexapod_sim::{RenderOptions, Renderer, seed_camera};
use hexapod_vision::canny;
use hexapod_vision::{Detector, DetectorConfig};

const STAGES: [&str; 11] = [
    "extract",
    "gaussian",
    "sobel",
    "nms+thresh",
    "hysteresis",
    "clustering",
    "segments",
    "junctions",
    "chains",
    "goals",
    "total",
];
/// Table 12.1, normal time, ms (acquisition excluded; "edge tracking" is hysteresis; the
/// seed's "junctions" and "threads" are our junctions and chains; extraction is part of its
/// acquisition).
const SEED_MS: [Option<f64>; 11] = [
    None,
    Some(17.0),
    Some(12.0),
    Some(6.0),
    Some(1.0),
    Some(1.0),
    Some(2.0),
    Some(1.0),
    Some(1.0),
    Some(1.0),
    Some(39.0),
];

fn frames(width: u32, height: u32, count: usize) -> Vec<ImageFrame> {
    let (cam, _) = seed_camera().expect("camera fit");
    let cam = cam.scaled(width as f64 / 352.0, width, height);
    let mut r = Renderer::new(cam, RenderOptions::realistic());
    let course = Course::seed();
    let poses = poses_on_tape(&course, Robot::seed().standing_height, 2, 0.03, 0.15);
    let step = (poses.len() / count).max(1);
    poses
        .iter()
        .step_by(step)
        .take(count)
        .enumerate()
        .map(|(i, p)| {
            let mut f = ImageFrame::default();
            r.render(&course, p, 0.0, i as u64, &mut f);
            f
        })
        .collect()
}

/// Median per-frame time of each stage, µs. Each stage is repeated `reps` times on the same
/// input (every stage recomputes its output from its input, so repeats are identical).
fn stage_times(frames: &[ImageFrame], downsample: bool, reps: usize) -> ([f64; 11], usize) {
    let cfg = DetectorConfig {
        downsample,
        ..DetectorConfig::default()
    };
    let p = cfg.reference;
    let mut det = Detector::new(cfg).expect("config");
    let mut samples: Vec<[f64; 11]> = Vec::new();
    let mut with_line = 0;
    // Buffers for the stage-by-stage run.
    let (mut gray, mut smooth, mut row) = (Vec::new(), Vec::new(), Vec::new());
    let (mut mag, mut dir, mut class, mut edges, mut stack) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut gx, mut gy, mut sobel_rows) = (Vec::new(), Vec::new(), Vec::new());
    let mut reference = hexapod_vision::Reference::default();
    for round in 0..3 {
        for f in frames {
            let (fw, fh) = (f.width as usize, f.height as usize);
            let mut t = [0.0; 11];
            let time = |k: usize, t: &mut [f64; 11], mut run: Box<dyn FnMut() + '_>| {
                let start = Instant::now();
                for _ in 0..reps {
                    run();
                }
                t[k] = start.elapsed().as_secs_f64() * 1e6 / reps as f64;
            };
            let mut size = (0, 0);
            time(
                0,
                &mut t,
                Box::new(|| {
                    size = canny::extract(&f.rgb, fw, fh, cfg.channel, downsample, &mut gray)
                }),
            );
            let (w, h) = size;
            time(
                1,
                &mut t,
                Box::new(|| canny::gaussian(&gray, w, h, &mut smooth, &mut row)),
            );
            let mut max = 0;
            time(
                2,
                &mut t,
                Box::new(|| {
                    max = canny::sobel(&smooth, w, h, &mut gx, &mut gy, &mut mag, &mut sobel_rows)
                }),
            );
            let (low, high) = cfg.thresholds.levels(max);
            time(
                3,
                &mut t,
                Box::new(|| canny::suppress(&mag, &gx, &gy, w, h, low, high, &mut class, &mut dir)),
            );
            time(
                4,
                &mut t,
                Box::new(|| canny::hysteresis(&class, w, h, &mut edges, &mut stack)),
            );
            let scale = w as f64 / 88.0;
            let min_px = (p.min_cluster_px * scale).round() as usize;
            time(
                5,
                &mut t,
                Box::new(|| reference.cluster(&edges, &dir, w, h, min_px)),
            );
            time(
                6,
                &mut t,
                Box::new(|| reference.segment(&smooth, w, h, &p, scale)),
            );
            time(
                7,
                &mut t,
                Box::new(|| reference.junctions(p.junction_px * scale, w)),
            );
            time(
                8,
                &mut t,
                Box::new(|| reference.chain(p.min_chain_span_px * scale)),
            );
            time(
                9,
                &mut t,
                Box::new(|| reference.goals(w, h, p.border_px * scale, p.max_pair_px * scale)),
            );
            let mut found = false;
            time(
                10,
                &mut t,
                Box::new(|| {
                    found = !black_box(det.detect_frame(f).expect("frame")).no_line();
                }),
            );
            if round == 2 {
                samples.push(t);
                with_line += found as usize;
            }
        }
    }
    let mut med = [0.0; 11];
    for (k, m) in med.iter_mut().enumerate() {
        let mut v: Vec<f64> = samples.iter().map(|s| s[k]).collect();
        v.sort_by(f64::total_cmp);
        *m = v[v.len() / 2];
    }
    (med, with_line)
}

fn main() {
    let count = 24;
    let sizes = [
        ("88×72", 176, 143, true, 400),
        ("176×143", 176, 143, false, 200),
        ("640×480", 640, 480, false, 20),
    ];
    let mut columns = Vec::new();
    for (name, w, h, downsample, reps) in sizes {
        let fs = frames(w, h, count);
        if let Ok(dir) = std::env::var("HEXAPOD_BENCH_FRAMES") {
            let dir = std::path::Path::new(&dir);
            std::fs::create_dir_all(dir).expect("frame directory");
            for (i, f) in fs.iter().enumerate() {
                let path = dir.join(format!("{w}x{h}_{i:02}.png"));
                hexapod_vision::io::save_png(&path, f.width, f.height, &f.rgb).expect("png");
            }
        }
        let (t, found) = stage_times(&fs, downsample, reps);
        println!("{name}: line found in {found}/{} frames", fs.len());
        columns.push((name, t));
    }
    println!();
    println!(
        "{:<12} {:>10} {:>10} {:>9} {:>11} {:>11}",
        "stage (µs)", columns[0].0, "seed", "× seed", columns[1].0, columns[2].0
    );
    for (k, stage) in STAGES.iter().enumerate() {
        let (a, b, c) = (columns[0].1[k], columns[1].1[k], columns[2].1[k]);
        let (seed, ratio) = match SEED_MS[k] {
            Some(ms) => (
                format!("{:.0}", ms * 1000.0),
                format!("{:.0}", ms * 1000.0 / a),
            ),
            None => ("–".into(), "–".into()),
        };
        println!("{stage:<12} {a:>10.2} {seed:>10} {ratio:>9} {b:>11.2} {c:>11.2}");
    }
    if let Ok(path) = std::env::var("HEXAPOD_BENCH_JSON") {
        // Edge detection alone (Gaussian, Sobel, NMS, hysteresis) and the whole pipeline, µs.
        let entries: Vec<String> = columns
            .iter()
            .zip(sizes)
            .map(|((name, t), (_, w, h, downsample, _))| {
                format!(
                    "\"{name}\": {{\"input\": \"{w}x{h}\", \"downsample\": {downsample}, \
                     \"edges_us\": {:.3}, \"total_us\": {:.3}}}",
                    t[1] + t[2] + t[3] + t[4],
                    t[10]
                )
            })
            .collect();
        std::fs::write(&path, format!("{{{}}}\n", entries.join(", "))).expect("write json");
    }
    println!(
        "\nSeed total: 79 ms per frame incl. 40 ms acquisition (Table 12.1); \
         the 39 ms of processing is the comparison for \"total\"."
    );
}
