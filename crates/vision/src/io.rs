//! Image files (PNG, JPEG, PPM through the `image` crate) and overlays of what the detector saw.

use std::path::Path;

use hexapod_kinematics::io::ImageFrame;
use nalgebra::Vector2;

use crate::{Detector, VisionError};

/// Read an image file into an RGB frame (any format the build supports: PNG, JPEG, PNM).
pub fn load_frame(path: &Path) -> Result<ImageFrame, VisionError> {
    let err = |message: String| VisionError::Image {
        path: path.display().to_string(),
        message,
    };
    let img = image::ImageReader::open(path)
        .map_err(|e| err(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| err(e.to_string()))?
        .decode()
        .map_err(|e| err(e.to_string()))?
        .to_rgb8();
    let (width, height) = img.dimensions();
    Ok(ImageFrame {
        width,
        height,
        time_s: 0.0,
        rgb: img.into_raw(),
    })
}

/// Write packed RGB as a PNG.
pub fn save_png(path: &Path, width: u32, height: u32, rgb: &[u8]) -> Result<(), VisionError> {
    image::save_buffer(path, rgb, width, height, image::ExtendedColorType::Rgb8).map_err(|e| {
        VisionError::Image {
            path: path.display().to_string(),
            message: e.to_string(),
        }
    })
}

/// An RGB picture of the detector's last frame at `zoom` × its processed size: the smoothed
/// intensity dimmed, kept edge pixels blue, dropped ones dark blue, segments green, chain ends
/// yellow, goal points red crosses. Returns (width, height, rgb).
pub fn overlay(det: &Detector, zoom: usize) -> (u32, u32, Vec<u8>) {
    let zoom = zoom.max(1);
    let (w, h) = det.size();
    let (zw, zh) = (w * zoom, h * zoom);
    let mut rgb = vec![0u8; 3 * zw * zh];
    let smooth = det.smoothed();
    let r = det.reference();
    let put = |x: i64, y: i64, c: [u8; 3], rgb: &mut Vec<u8>| {
        if x >= 0 && y >= 0 && (x as usize) < zw && (y as usize) < zh {
            let i = 3 * (y as usize * zw + x as usize);
            rgb[i..i + 3].copy_from_slice(&c);
        }
    };
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let v = smooth.get(i).copied().unwrap_or(0) / 2 + 40;
            let c = match r.labels.get(i) {
                Some(&l) if l != crate::reference::UNLABELLED => {
                    if r.clusters[l as usize].kept {
                        [40, 110, 255]
                    } else {
                        [30, 40, 120]
                    }
                }
                _ => [v, v, v],
            };
            for dy in 0..zoom {
                for dx in 0..zoom {
                    put((x * zoom + dx) as i64, (y * zoom + dy) as i64, c, &mut rgb);
                }
            }
        }
    }
    let to_px = |p: Vector2<f64>| {
        (
            ((p.x + 0.5) * zoom as f64) as i64,
            ((p.y + 0.5) * zoom as f64) as i64,
        )
    };
    let line = |a: Vector2<f64>, b: Vector2<f64>, c: [u8; 3], rgb: &mut Vec<u8>| {
        let n = ((b - a).norm() * zoom as f64).ceil().max(1.0) as usize;
        for k in 0..=n {
            let (x, y) = to_px(a + (b - a) * (k as f64 / n as f64));
            put(x, y, c, rgb);
        }
    };
    for s in &r.segments {
        line(s.a, s.b, [60, 220, 60], &mut rgb);
    }
    for c in r.chains.iter().filter(|c| c.kept) {
        for e in &r.chain_ends[c.ends.clone()] {
            let (x, y) = to_px(e.at);
            for d in -1..=1 {
                put(x + d, y, [255, 230, 0], &mut rgb);
                put(x, y + d, [255, 230, 0], &mut rgb);
            }
        }
    }
    for g in &r.goals {
        let (x, y) = to_px(*g);
        let arm = 2 * zoom as i64;
        for d in -arm..=arm {
            put(x + d, y, [255, 30, 30], &mut rgb);
            put(x, y + d, [255, 30, 30], &mut rgb);
        }
    }
    (zw as u32, zh as u32, rgb)
}
