//! A small scene generator for the detector's tests: tape lines of known centreline drawn onto
//! a floor with anti-aliasing (4 × 4 supersampling), noise, scuffs and a specular highlight.
#![allow(dead_code)]

use nalgebra::Vector2;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

pub const WHITE: [u8; 3] = [225, 224, 218];
pub const GREY: [u8; 3] = [138, 138, 136];
pub const BROWN: [u8; 3] = [152, 102, 62];
pub const TAPE: [u8; 3] = [28, 28, 30];

/// A tape: its centreline as a polyline (input px) and half its width.
#[derive(Clone)]
pub struct Tape {
    pub points: Vec<Vector2<f64>>,
    pub half_width: f64,
}

impl Tape {
    /// A straight tape through `p` at angle `deg` (0 = along +x, image coordinates), long
    /// enough to cross any frame up to 1000 px.
    pub fn straight(p: Vector2<f64>, deg: f64, half_width: f64) -> Self {
        let d = Vector2::new(deg.to_radians().cos(), deg.to_radians().sin());
        Self {
            points: vec![p - d * 1500.0, p + d * 1500.0],
            half_width,
        }
    }

    /// An arc of radius `r` around `c` from angle `a0` to `a1` (deg).
    pub fn arc(c: Vector2<f64>, r: f64, a0: f64, a1: f64, half_width: f64) -> Self {
        let n = 400;
        let points = (0..=n)
            .map(|k| {
                let a = (a0 + (a1 - a0) * k as f64 / n as f64).to_radians();
                c + Vector2::new(a.cos(), a.sin()) * r
            })
            .collect();
        Self { points, half_width }
    }

    /// A tape from `a` to `b` that ends there (a dead end or a tee's stem).
    pub fn segment(a: Vector2<f64>, b: Vector2<f64>, half_width: f64) -> Self {
        Self {
            points: vec![a, b],
            half_width,
        }
    }
}

pub struct Scene {
    pub width: usize,
    pub height: usize,
    pub floor: [u8; 3],
    pub tapes: Vec<Tape>,
    pub noise: f64,
    pub scuffs: usize,
    /// Highlight on the tape: centre (input px), radius, peak brightness added.
    pub highlight: Option<(Vector2<f64>, f64, f64)>,
    pub seed: u64,
}

impl Scene {
    pub fn new(width: usize, height: usize, floor: [u8; 3]) -> Self {
        Self {
            width,
            height,
            floor,
            tapes: Vec::new(),
            noise: 0.0,
            scuffs: 0,
            highlight: None,
            seed: 1,
        }
    }

    pub fn tape(mut self, t: Tape) -> Self {
        self.tapes.push(t);
        self
    }

    pub fn realistic(mut self, seed: u64) -> Self {
        self.noise = 4.0;
        self.scuffs = 12;
        self.seed = seed;
        self
    }

    pub fn render(&self) -> Vec<u8> {
        const SS: usize = 4;
        let (w, h) = (self.width, self.height);
        let mut rng = Pcg64::seed_from_u64(self.seed);
        // Tape coverage on the supersampled grid.
        let (sw, sh) = (w * SS, h * SS);
        let mut cover = vec![false; sw * sh];
        for t in &self.tapes {
            for s in t.points.windows(2) {
                let (a, b) = (s[0], s[1]);
                let lo = a.inf(&b) - Vector2::repeat(t.half_width + 1.0);
                let hi = a.sup(&b) + Vector2::repeat(t.half_width + 1.0);
                let x0 = ((lo.x + 0.5) * SS as f64).floor().max(0.0) as usize;
                let y0 = ((lo.y + 0.5) * SS as f64).floor().max(0.0) as usize;
                let x1 = (((hi.x + 0.5) * SS as f64).ceil().max(0.0) as usize).min(sw);
                let y1 = (((hi.y + 0.5) * SS as f64).ceil().max(0.0) as usize).min(sh);
                for sy in y0..y1 {
                    for sx in x0..x1 {
                        let p = Vector2::new(
                            (sx as f64 + 0.5) / SS as f64 - 0.5,
                            (sy as f64 + 0.5) / SS as f64 - 0.5,
                        );
                        if distance_to_segment(p, a, b) <= t.half_width {
                            cover[sy * sw + sx] = true;
                        }
                    }
                }
            }
        }
        // Scuffs: short faint strokes on the floor.
        let scuffs: Vec<(Vector2<f64>, Vector2<f64>, f64)> = (0..self.scuffs)
            .map(|_| {
                let a = Vector2::new(
                    rng.random::<f64>() * w as f64,
                    rng.random::<f64>() * h as f64,
                );
                let ang = rng.random::<f64>() * std::f64::consts::TAU;
                let len = 3.0 + rng.random::<f64>() * 12.0;
                (a, a + Vector2::new(ang.cos(), ang.sin()) * len, 0.85)
            })
            .collect();
        let normal = Normal::new(0.0, self.noise.max(1e-9)).unwrap();
        let mut rgb = vec![0u8; 3 * w * h];
        for y in 0..h {
            for x in 0..w {
                let mut n = 0;
                for sy in 0..SS {
                    for sx in 0..SS {
                        n += cover[(y * SS + sy) * sw + x * SS + sx] as usize;
                    }
                }
                let f = n as f64 / (SS * SS) as f64;
                let p = Vector2::new(x as f64, y as f64);
                let shade = if scuffs
                    .iter()
                    .any(|(a, b, _)| distance_to_segment(p, *a, *b) < 0.6)
                {
                    0.85
                } else {
                    1.0
                };
                let floor = self.floor.map(|c| c as f64 * shade);
                for k in 0..3 {
                    let mut tape = TAPE[k] as f64;
                    if let Some((c, r, peak)) = self.highlight {
                        let d = (p - c).norm() / r;
                        if d < 1.0 {
                            tape += peak * (1.0 - d * d);
                        }
                    }
                    let mut v = f * tape + (1.0 - f) * floor[k];
                    if self.noise > 0.0 {
                        v += normal.sample(&mut rng);
                    }
                    rgb[3 * (y * w + x) + k] = v.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
        rgb
    }

    /// Where the tapes' centrelines cross the pixel-centre rectangle of the frame processed at
    /// `scale` (2: downsampled), in processed px.
    pub fn exits(&self, scale: f64) -> Vec<Vector2<f64>> {
        let off = (scale - 1.0) / 2.0;
        let wf = ((self.width as f64 / scale).ceil() - 1.0).max(0.0);
        let hf = ((self.height as f64 / scale).ceil() - 1.0).max(0.0);
        let inside = |p: &Vector2<f64>| p.x >= 0.0 && p.y >= 0.0 && p.x <= wf && p.y <= hf;
        let mut out = Vec::new();
        for t in &self.tapes {
            let pts: Vec<Vector2<f64>> = t
                .points
                .iter()
                .map(|p| (p - Vector2::repeat(off)) / scale)
                .collect();
            // Densify to ≤ 0.5 px steps so a segment crossing the frame is seen entering it.
            let mut dense = Vec::new();
            for s in pts.windows(2) {
                let n = ((s[1] - s[0]).norm() / 0.5).ceil().max(1.0) as usize;
                dense.extend((0..n).map(|k| s[0] + (s[1] - s[0]) * (k as f64 / n as f64)));
            }
            dense.extend(pts.last());
            for s in dense.windows(2) {
                let (a, b) = (s[0], s[1]);
                if inside(&a) == inside(&b) {
                    continue;
                }
                // Bisect for the crossing.
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..60 {
                    let m = (lo + hi) / 2.0;
                    if inside(&(a + (b - a) * m)) == inside(&a) {
                        lo = m;
                    } else {
                        hi = m;
                    }
                }
                out.push(a + (b - a) * lo);
            }
        }
        out
    }
}

pub fn distance_to_segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + d * t)).norm()
}
