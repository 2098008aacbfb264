//! `hexapodd plot LOG.mcap`: the course and the path the body took, from a log, as a PNG — the
//! floor regions in their materials, the tape, the nodes, the body's path (ground truth) and,
//! where the log has it, the path the mission believed it took (`/mission/estimate`).

use std::path::Path;

use anyhow::{Context, Result, bail};
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::Course;
use hexapod_nav::course::{Material, NodeKind};
use image::{Rgb, RgbImage};
use imageproc::drawing::{
    draw_antialiased_line_segment_mut, draw_filled_circle_mut, draw_hollow_circle_mut,
    draw_polygon_mut,
};
use imageproc::pixelops::interpolate;
use imageproc::point::Point;

use crate::log::RunConfig;

pub const TAPE: Rgb<u8> = Rgb([20, 20, 20]);
pub const PATH: Rgb<u8> = Rgb([220, 30, 30]);
pub const START: Rgb<u8> = Rgb([30, 160, 60]);
pub const END: Rgb<u8> = Rgb([40, 80, 220]);
/// The mission's estimate of the path.
pub const ESTIMATE: Rgb<u8> = Rgb([230, 150, 20]);
const NODE: Rgb<u8> = Rgb([90, 90, 200]);
const BACKGROUND: Rgb<u8> = Rgb([60, 60, 60]);

fn material_rgb(m: Material) -> Rgb<u8> {
    match m {
        Material::White => Rgb([245, 245, 240]),
        Material::Grey => Rgb([175, 175, 175]),
        Material::Brown => Rgb([150, 105, 70]),
    }
}

/// What was drawn.
#[derive(Debug, Clone)]
pub struct Plot {
    pub width: u32,
    pub height: u32,
    /// World x, y of the image's top-left corner, m, and the scale, px per m.
    pub origin: Vector2<f64>,
    pub px_per_m: f64,
    pub path_points: usize,
    /// Points of the estimated path drawn.
    pub estimate_points: usize,
    pub course: bool,
}

impl Plot {
    /// The pixel of a world point.
    pub fn pixel(&self, p: &Vector2<f64>) -> (f32, f32) {
        (
            ((p.x - self.origin.x) * self.px_per_m) as f32,
            ((self.origin.y - p.y) * self.px_per_m) as f32,
        )
    }
}

/// Draw `log` into `out` at `px_per_m`.
pub fn plot(log: &Path, out: &Path, px_per_m: f64) -> Result<Plot> {
    let shown = log.display().to_string();
    if !(px_per_m.is_finite() && px_per_m > 0.0 && px_per_m <= 2000.0) {
        bail!("--scale: expected 0 < px per m ≤ 2000, found {px_per_m}");
    }
    let bytes = std::fs::read(log).with_context(|| format!("{shown}: cannot read the log"))?;
    let messages = crate::replay::messages(&bytes)
        .map_err(|e| anyhow::anyhow!("{shown}: the log is damaged: {e}"))?;
    let mut course = None;
    let mut path: Vec<Vector2<f64>> = Vec::new();
    let mut estimate: Vec<Vector2<f64>> = Vec::new();
    for (topic, data) in &messages {
        match topic.as_str() {
            "/run/config" => {
                let c: RunConfig = serde_json::from_slice(data)
                    .map_err(|e| anyhow::anyhow!("{shown}: /run/config: {e}"))?;
                course = Some(Course::parse(&c.course_toml, "the log's course")?);
            }
            "/sim/truth" => {
                let v: serde_json::Value = serde_json::from_slice(data)
                    .map_err(|e| anyhow::anyhow!("{shown}: /sim/truth: {e}"))?;
                let p = &v["position"];
                if let (Some(x), Some(y)) = (p[0].as_f64(), p[1].as_f64()) {
                    path.push(Vector2::new(x, y));
                }
            }
            "/mission/estimate" => {
                let v: serde_json::Value = serde_json::from_slice(data)
                    .map_err(|e| anyhow::anyhow!("{shown}: /mission/estimate: {e}"))?;
                let p = &v["position"];
                if let (Some(x), Some(y)) = (p[0].as_f64(), p[1].as_f64()) {
                    estimate.push(Vector2::new(x, y));
                }
            }
            _ => {}
        }
    }
    if path.is_empty() && course.is_none() {
        bail!("{shown}: no /sim/truth and no /run/config: nothing to plot");
    }
    // Bounds: the floor and the path, with a margin.
    let (mut lo, mut hi) = (
        Vector2::repeat(f64::INFINITY),
        Vector2::repeat(f64::NEG_INFINITY),
    );
    for p in course
        .iter()
        .flat_map(|c| c.floor.iter().flat_map(|r| r.polygon.iter()))
        .chain(path.iter())
        .chain(estimate.iter())
    {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let margin = Vector2::repeat(0.2);
    let (lo, hi) = (lo - margin, hi + margin);
    let size = (hi - lo) * px_per_m;
    if !(size.x.is_finite() && size.y.is_finite()) || size.x * size.y > 64e6 {
        bail!(
            "{shown}: a {:.0} × {:.0} px image is too large; lower --scale",
            size.x,
            size.y
        );
    }
    let plot = Plot {
        width: (size.x - 1e-6).ceil().max(1.0) as u32,
        height: (size.y - 1e-6).ceil().max(1.0) as u32,
        origin: Vector2::new(lo.x, hi.y),
        px_per_m,
        path_points: path.len(),
        estimate_points: estimate.len(),
        course: course.is_some(),
    };
    let px = |p: &Vector2<f64>| plot.pixel(p);
    let mut img = RgbImage::from_pixel(plot.width, plot.height, BACKGROUND);
    if let Some(c) = &course {
        for r in &c.floor {
            let mut pts: Vec<Point<i32>> = r
                .polygon
                .iter()
                .map(|p| {
                    let (x, y) = px(p);
                    Point::new(x.round() as i32, y.round() as i32)
                })
                .collect();
            pts.dedup();
            if pts.len() > 2 && pts.first() == pts.last() {
                pts.pop();
            }
            if pts.len() > 2 {
                draw_polygon_mut(&mut img, &pts, material_rgb(r.material));
            }
        }
        let radius = ((c.tape_width / 2.0 * px_per_m).round() as i32).max(1);
        for (_, seg) in c.tape_segments() {
            let n = (seg.length() / 0.005).ceil().max(1.0) as usize;
            for k in 0..=n {
                let (x, y) = px(&seg.point_at(seg.length() * k as f64 / n as f64));
                draw_filled_circle_mut(&mut img, (x as i32, y as i32), radius, TAPE);
            }
        }
        for node in &c.nodes {
            let (x, y) = px(&node.position);
            let colour = if node.kind == NodeKind::Start {
                START
            } else {
                NODE
            };
            let r = (0.05 * px_per_m).round().max(3.0) as i32;
            draw_hollow_circle_mut(&mut img, (x as i32, y as i32), r, colour);
            draw_hollow_circle_mut(&mut img, (x as i32, y as i32), r + 1, colour);
        }
    }
    for (line, colour) in [(&estimate, ESTIMATE), (&path, PATH)] {
        for w in line.windows(2) {
            let (a, b) = (px(&w[0]), px(&w[1]));
            draw_antialiased_line_segment_mut(
                &mut img,
                (a.0 as i32, a.1 as i32),
                (b.0 as i32, b.1 as i32),
                colour,
                interpolate,
            );
        }
    }
    let r = (0.03 * px_per_m).round().max(2.0) as i32;
    if let (Some(a), Some(b)) = (path.first(), path.last()) {
        let (a, b) = (px(a), px(b));
        draw_filled_circle_mut(&mut img, (a.0 as i32, a.1 as i32), r, START);
        draw_filled_circle_mut(&mut img, (b.0 as i32, b.1 as i32), r, END);
    }
    img.save_with_format(out, image::ImageFormat::Png)
        .with_context(|| format!("{}: cannot write the image", out.display()))?;
    Ok(plot)
}
