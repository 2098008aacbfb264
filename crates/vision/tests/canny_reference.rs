//! The detector's edge maps against a straightforward implementation of the same five Canny
//! steps written here independently: direct 5 × 5 convolution, Sobel by its 3 × 3 masks,
//! direction by `atan2` (the detector uses an integer lookup), non-maximum suppression and the
//! double threshold, and hysteresis as a fixed-point iteration (the detector uses a stack).

use hexapod_vision::canny::{self, Channel};
use hexapod_vision::{Detector, DetectorConfig, Thresholds};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

const G: [[i64; 5]; 5] = [
    [2, 4, 5, 4, 2],
    [4, 9, 12, 9, 4],
    [5, 12, 15, 12, 5],
    [4, 9, 12, 9, 4],
    [2, 4, 5, 4, 2],
];

fn at(img: &[u8], w: usize, h: usize, x: i64, y: i64) -> i64 {
    let x = x.clamp(0, w as i64 - 1) as usize;
    let y = y.clamp(0, h as i64 - 1) as usize;
    img[y * w + x] as i64
}

/// Steps 1–5 on a grey image; returns (smoothed, magnitude, direction, edges).
fn reference(
    img: &[u8],
    w: usize,
    h: usize,
    low: u16,
    high: u16,
) -> (Vec<u8>, Vec<u16>, Vec<u8>, Vec<u8>) {
    // 1. Gaussian, replicated borders, rounded.
    let mut smooth = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            let mut s = 0;
            for (j, row) in G.iter().enumerate() {
                for (i, k) in row.iter().enumerate() {
                    s += k * at(img, w, h, x as i64 + i as i64 - 2, y as i64 + j as i64 - 2);
                }
            }
            smooth[y * w + x] = ((s + 79) / 159) as u8;
        }
    }
    // 2. Sobel, zero on the border; Sy positive for intensity rising upwards.
    let sx = [[-1, 0, 1], [-2, 0, 2], [-1, 0, 1]];
    let sy = [[1, 2, 1], [0, 0, 0], [-1, -2, -1]];
    let mut mag = vec![0u16; w * h];
    let mut dir = vec![0u8; w * h];
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let (mut gx, mut gy) = (0i64, 0i64);
            for j in 0..3 {
                for i in 0..3 {
                    let p = smooth[(y + j - 1) * w + x + i - 1] as i64;
                    gx += sx[j][i] * p;
                    gy += sy[j][i] * p;
                }
            }
            mag[y * w + x] = (gx.abs() + gy.abs()) as u16;
            let deg = (gy as f64).atan2(gx as f64).to_degrees();
            dir[y * w + x] = ((deg / 45.0).round() as i64).rem_euclid(8) as u8;
        }
    }
    // 3–4. Non-maximum suppression along the gradient and the double threshold; the two
    // outermost rows and columns are not edges.
    let offsets = [
        (1, 0),
        (1, -1),
        (0, -1),
        (-1, -1),
        (-1, 0),
        (-1, 1),
        (0, 1),
        (1, 1),
    ];
    let mut class = vec![0u8; w * h];
    for y in 2..h.saturating_sub(2) {
        for x in 2..w.saturating_sub(2) {
            let i = y * w + x;
            let m = mag[i];
            if m < low.max(1) {
                continue;
            }
            let (dx, dy) = offsets[dir[i] as usize];
            let ahead = mag[(y as i64 + dy) as usize * w + (x as i64 + dx) as usize];
            let behind = mag[(y as i64 - dy) as usize * w + (x as i64 - dx) as usize];
            if m >= ahead && m > behind {
                class[i] = if m >= high { 2 } else { 1 };
            }
        }
    }
    // 5. Hysteresis: grow the strong pixels through 8-connected weak ones until nothing changes.
    let mut edges: Vec<u8> = class.iter().map(|&c| (c == 2) as u8).collect();
    loop {
        let mut changed = false;
        for y in 0..h {
            for x in 0..w {
                let i = y * w + x;
                if edges[i] == 1 || class[i] != 1 {
                    continue;
                }
                let near = (-1..=1).any(|dy: i64| {
                    (-1..=1).any(|dx: i64| {
                        let (nx, ny) = (x as i64 + dx, y as i64 + dy);
                        nx >= 0
                            && ny >= 0
                            && (nx as usize) < w
                            && (ny as usize) < h
                            && edges[ny as usize * w + nx as usize] == 1
                    })
                });
                if near {
                    edges[i] = 1;
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    (smooth, mag, dir, edges)
}

/// A random image with structure: blobs and bars of random intensity over noise.
fn random_image(rng: &mut Pcg64, w: usize, h: usize) -> Vec<u8> {
    let mut img: Vec<f64> = (0..w * h)
        .map(|_| 100.0 + 20.0 * rng.random::<f64>())
        .collect();
    for _ in 0..rng.random_range(1..8) {
        let (cx, cy) = (
            rng.random::<f64>() * w as f64,
            rng.random::<f64>() * h as f64,
        );
        let r = 2.0 + rng.random::<f64>() * 15.0;
        let v = rng.random::<f64>() * 255.0;
        let bar = rng.random::<bool>();
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let inside = if bar {
                    dx.abs() < r / 3.0
                } else {
                    dx * dx + dy * dy < r * r
                };
                if inside {
                    img[y * w + x] = v;
                }
            }
        }
    }
    img.iter().map(|&v| v.clamp(0.0, 255.0) as u8).collect()
}

fn grey_to_rgb(img: &[u8]) -> Vec<u8> {
    img.iter().flat_map(|&v| [v, 255 - v, v / 2]).collect()
}

fn compare(img: &[u8], w: usize, h: usize, low: u16, high: u16) {
    let cfg = DetectorConfig {
        channel: Channel::Red,
        downsample: false,
        thresholds: Thresholds::Fixed { low, high },
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(cfg).unwrap();
    det.detect(&grey_to_rgb(img), w, h, 0.0).unwrap();
    let (smooth, mag, dir, edges) = reference(img, w, h, low, high);
    assert_eq!(det.smoothed(), &smooth[..], "Gaussian");
    assert_eq!(det.magnitude(), &mag[..], "Sobel magnitude");
    // Directions are looked up inside the two-pixel frame where the magnitude reaches `low`.
    for y in 2..h.saturating_sub(2) {
        for x in 2..w.saturating_sub(2) {
            let i = y * w + x;
            if mag[i] >= low.max(1) {
                assert_eq!(det.directions()[i], dir[i], "direction at ({x}, {y})");
            }
        }
    }
    assert_eq!(det.edges(), &edges[..], "edge map");
}

#[test]
fn edge_maps_match_the_reference_on_random_images() {
    let mut rng = Pcg64::seed_from_u64(7);
    let mut edge_pixels = 0;
    for k in 0..24 {
        let (w, h) = (rng.random_range(5..90), rng.random_range(5..75));
        let img = random_image(&mut rng, w, h);
        let (low, high) = (rng.random_range(10..80), rng.random_range(80..300));
        compare(&img, w, h, low, high);
        if k == 0 {
            compare(&img, w, h, 0, 0);
        }
        edge_pixels += reference(&img, w, h, low, high)
            .3
            .iter()
            .filter(|&&e| e == 1)
            .count();
    }
    assert!(
        edge_pixels > 500,
        "the images have edges to compare: {edge_pixels}"
    );
}

#[test]
fn direction_lookup_agrees_with_atan2_everywhere() {
    for gx in -1020i32..=1020 {
        for gy in (-1020i32..=1020).step_by(7) {
            let deg = (gy as f64).atan2(gx as f64).to_degrees();
            let want = ((deg / 45.0).round() as i64).rem_euclid(8) as u8;
            assert_eq!(canny::direction(gx, gy), want, "({gx}, {gy})");
        }
    }
}

#[test]
fn downsampling_averages_blocks() {
    // 3 × 3 RGB → 2 × 2: full blocks average four pixels, the odd edge averages what is there.
    let red = [10u8, 20, 30, 40, 50, 60, 70, 80, 90];
    let rgb: Vec<u8> = red.iter().flat_map(|&r| [r, 0, 0]).collect();
    let mut out = Vec::new();
    let (w, h) = canny::extract(&rgb, 3, 3, Channel::Red, true, &mut out);
    assert_eq!((w, h), (2, 2));
    assert_eq!(out, vec![30, 45, 75, 90]);
    let (w, h) = canny::extract(&rgb, 3, 3, Channel::Luminance, false, &mut out);
    assert_eq!((w, h), (3, 3));
    assert_eq!(out[8], ((77 * 90) >> 8) as u8);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn edge_maps_match_on_any_image(seed in any::<u64>(), w in 1usize..40, h in 1usize..40,
                                    low in 0u16..200, span in 0u16..400) {
        let mut rng = Pcg64::seed_from_u64(seed);
        let img = random_image(&mut rng, w, h);
        compare(&img, w, h, low, low + span);
    }
}
