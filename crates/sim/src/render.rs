//! Rendering what the simulated camera sees of the course: floor colours, tape, and optional
//! sensor noise, vignetting, scuff marks and a specular highlight on the tape (seed Fig. 12.8).
//!
//! Each pixel's ray is intersected with the floor plane from the body's actual 6-DOF pose.
//! Only the tape segments and floor regions that fall inside the frame's floor footprint are
//! tested per pixel, and all buffers are reused: no allocation per frame after the first.

use hexapod_kinematics::nalgebra::{Point3, Vector2, Vector3};
use hexapod_kinematics::{BodyPose, ImageFrame};
use hexapod_nav::{Course, Material, Segment};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::camera::PinholeCamera;

/// Appearance and sensor effects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderOptions {
    pub white_rgb: [u8; 3],
    pub grey_rgb: [u8; 3],
    pub brown_rgb: [u8; 3],
    pub tape_rgb: [u8; 3],
    /// Seen above the horizon or beyond `max_range_m`.
    pub background_rgb: [u8; 3],
    pub max_range_m: f64,
    /// Standard deviation of per-channel Gaussian sensor noise, in 8-bit levels (0: off).
    pub noise_std: f64,
    /// Brightness lost at the frame's corners, 0–1 (0: off), falling off as r².
    pub vignetting: f64,
    /// Expected scuff marks per square metre of floor (0: off).
    pub scuffs_per_m2: f64,
    /// A specular highlight on the tape: image centre (fractions of width, height), radii
    /// (fractions), and the tape's brightness at its centre (0: off).
    pub highlight_center: [f64; 2],
    pub highlight_radius: [f64; 2],
    pub highlight_level: u8,
    /// Seed of the noise; a frame's noise depends on the seed and the frame's index only.
    pub seed: u64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            white_rgb: [225, 224, 218],
            grey_rgb: [138, 138, 136],
            brown_rgb: [152, 102, 62],
            tape_rgb: [28, 28, 30],
            background_rgb: [90, 90, 95],
            max_range_m: 4.0,
            noise_std: 0.0,
            vignetting: 0.0,
            scuffs_per_m2: 0.0,
            highlight_center: [0.5, 0.4],
            highlight_radius: [0.1, 0.06],
            highlight_level: 0,
            seed: 1,
        }
    }
}

impl RenderOptions {
    /// All of the seed's nuisances on (§3: "despite scuffs and highlights").
    pub fn realistic() -> Self {
        Self {
            noise_std: 4.0,
            vignetting: 0.25,
            scuffs_per_m2: 30.0,
            highlight_level: 175,
            ..Self::default()
        }
    }
}

/// A scuff: a short grey stroke on the floor.
#[derive(Debug, Clone, Copy)]
struct Scuff {
    a: Vector2<f64>,
    b: Vector2<f64>,
    half_width: f64,
    darkness: f64,
}

const MAX_SCUFFS: usize = 256;
const SCUFF_CELL_M: f64 = 0.1;

/// Renders camera frames of a course; keeps its scratch buffers between frames.
#[derive(Debug, Clone)]
pub struct Renderer {
    pub camera: PinholeCamera,
    pub options: RenderOptions,
    /// Ray direction per pixel, camera frame.
    rays: Vec<Vector3<f64>>,
    segments: Vec<Segment>,
    regions: Vec<usize>,
    scuffs: Vec<Scuff>,
}

fn mix(c: [u8; 3], f: f64) -> [f64; 3] {
    [c[0] as f64 * f, c[1] as f64 * f, c[2] as f64 * f]
}

fn hash2(x: i64, y: i64, seed: u64) -> u64 {
    // SplitMix64 finaliser over the cell coordinates: a stable per-cell seed.
    let mut z = seed
        ^ (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Renderer {
    pub fn new(camera: PinholeCamera, options: RenderOptions) -> Self {
        let rays = (0..camera.height)
            .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
            .map(|(u, v)| camera.ray_camera(u as f64, v as f64))
            .collect();
        Self {
            camera,
            options,
            rays,
            segments: Vec::new(),
            regions: Vec::new(),
            scuffs: Vec::with_capacity(MAX_SCUFFS),
        }
    }

    /// Render the view from `pose` into `out` (resized to the camera's size). `frame_index`
    /// selects the noise; the same inputs give the same bytes.
    pub fn render(
        &mut self,
        course: &Course,
        pose: &BodyPose,
        floor_z: f64,
        frame_index: u64,
        out: &mut ImageFrame,
    ) {
        let cam = &self.camera;
        let (w, h) = (cam.width, cam.height);
        out.resize(w, h);
        let world_cam = pose.transform() * cam.mount;
        let origin = world_cam.translation.vector;
        let rot = *world_cam.rotation.matrix();
        let o = &self.options;
        let hit = |d: &Vector3<f64>| -> Option<Vector2<f64>> {
            let dw = rot * d;
            if dw.z >= -1e-12 {
                return None;
            }
            let t = (floor_z - origin.z) / dw.z;
            let p = origin + dw * t;
            ((p - origin).norm() <= o.max_range_m).then(|| p.xy())
        };

        // Floor footprint: the hits of the frame's border rays, or the range circle.
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        let mut any_miss = false;
        let border = (0..w)
            .flat_map(|u| [(u, 0), (u, h - 1)])
            .chain((0..h).flat_map(|v| [(0, v), (w - 1, v)]));
        for (u, v) in border.step_by(4) {
            match hit(&self.rays[(v * w + u) as usize]) {
                Some(p) => {
                    lo = lo.inf(&p);
                    hi = hi.sup(&p);
                }
                None => any_miss = true,
            }
        }
        if any_miss {
            let r = Vector2::repeat(o.max_range_m);
            lo = lo.inf(&(origin.xy() - r));
            hi = hi.sup(&(origin.xy() + r));
        }
        let pad = course.tape_width;
        lo -= Vector2::repeat(pad);
        hi += Vector2::repeat(pad);
        let overlaps = |(a, b): (Vector2<f64>, Vector2<f64>)| {
            a.x <= hi.x && a.y <= hi.y && b.x >= lo.x && b.y >= lo.y
        };
        self.segments.clear();
        self.segments.extend(
            course
                .tape_segments()
                .map(|(_, s)| *s)
                .filter(|s| overlaps(s.bounds())),
        );
        self.regions.clear();
        self.regions.extend(
            course
                .floor
                .iter()
                .enumerate()
                .filter(|(_, r)| overlaps(r.bounds))
                .map(|(i, _)| i),
        );
        self.scuffs.clear();
        if o.scuffs_per_m2 > 0.0 {
            let per_cell = o.scuffs_per_m2 * SCUFF_CELL_M * SCUFF_CELL_M;
            let (x0, x1) = (
                (lo.x / SCUFF_CELL_M).floor() as i64,
                (hi.x / SCUFF_CELL_M).ceil() as i64,
            );
            let (y0, y1) = (
                (lo.y / SCUFF_CELL_M).floor() as i64,
                (hi.y / SCUFF_CELL_M).ceil() as i64,
            );
            'cells: for cx in x0..x1 {
                for cy in y0..y1 {
                    let mut rng = Pcg64Mcg::seed_from_u64(hash2(cx, cy, o.seed));
                    if rng.random::<f64>() >= per_cell {
                        continue;
                    }
                    if self.scuffs.len() == MAX_SCUFFS {
                        break 'cells;
                    }
                    let c = Vector2::new(
                        (cx as f64 + rng.random::<f64>()) * SCUFF_CELL_M,
                        (cy as f64 + rng.random::<f64>()) * SCUFF_CELL_M,
                    );
                    let ang = rng.random::<f64>() * std::f64::consts::PI;
                    let len = 0.02 + 0.05 * rng.random::<f64>();
                    let d = Vector2::new(ang.cos(), ang.sin()) * (len / 2.0);
                    self.scuffs.push(Scuff {
                        a: c - d,
                        b: c + d,
                        half_width: 0.0015 + 0.002 * rng.random::<f64>(),
                        darkness: 0.15 + 0.25 * rng.random::<f64>(),
                    });
                }
            }
        }

        let half_tape = course.tape_width / 2.0;
        let mut noise = Pcg64Mcg::seed_from_u64(hash2(frame_index as i64, -1, o.seed));
        let (hcx, hcy) = (
            o.highlight_center[0] * w as f64,
            o.highlight_center[1] * h as f64,
        );
        let (hrx, hry) = (
            o.highlight_radius[0] * w as f64,
            o.highlight_radius[1] * h as f64,
        );
        let (ccx, ccy) = (w as f64 / 2.0, h as f64 / 2.0);
        let corner2 = ccx * ccx + ccy * ccy;
        for v in 0..h {
            for u in 0..w {
                let idx = (v * w + u) as usize;
                let mut rgb = match hit(&self.rays[idx]) {
                    None => mix(o.background_rgb, 1.0),
                    Some(p) => {
                        let on_tape = self.segments.iter().any(|s| s.distance_to(&p) <= half_tape);
                        if on_tape {
                            let mut c = mix(o.tape_rgb, 1.0);
                            if o.highlight_level > 0 && hrx > 0.0 && hry > 0.0 {
                                let (dx, dy) = ((u as f64 - hcx) / hrx, (v as f64 - hcy) / hry);
                                let r2 = dx * dx + dy * dy;
                                if r2 < 1.0 {
                                    let k = (1.0 - r2) * (1.0 - r2);
                                    for ch in &mut c {
                                        *ch += (o.highlight_level as f64 - *ch).max(0.0) * k;
                                    }
                                }
                            }
                            c
                        } else {
                            let material = self
                                .regions
                                .iter()
                                .rev()
                                .map(|&i| &course.floor[i])
                                .find(|r| r.contains(&p))
                                .map_or(Material::White, |r| r.material);
                            let base = match material {
                                Material::White => o.white_rgb,
                                Material::Grey => o.grey_rgb,
                                Material::Brown => o.brown_rgb,
                            };
                            let mut f = 1.0;
                            for s in &self.scuffs {
                                let seg = Segment::Line { a: s.a, b: s.b };
                                if seg.distance_to(&p) <= s.half_width {
                                    f = 1.0 - s.darkness;
                                    break;
                                }
                            }
                            mix(base, f)
                        }
                    }
                };
                if o.vignetting > 0.0 {
                    let (dx, dy) = (u as f64 - ccx, v as f64 - ccy);
                    let f = 1.0 - o.vignetting * (dx * dx + dy * dy) / corner2;
                    for ch in &mut rgb {
                        *ch *= f;
                    }
                }
                if o.noise_std > 0.0 {
                    for ch in &mut rgb {
                        let n: f64 = noise.sample(StandardNormal);
                        *ch += n * o.noise_std;
                    }
                }
                let px = &mut out.rgb[3 * idx..3 * idx + 3];
                for (dst, src) in px.iter_mut().zip(rgb) {
                    *dst = src.round().clamp(0.0, 255.0) as u8;
                }
            }
        }
    }

    /// Where a world floor point appears in the frame, px (for tests and overlays).
    pub fn project_world(&self, pose: &BodyPose, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let body = pose.transform().inverse() * Point3::from(*p);
        self.camera.project_body(&body.coords)
    }
}
