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
/// Longer than a frame's 3 × 176 × 143 samples, so a frame never reuses one.
const NOISE_TABLE_LEN: usize = 1 << 17;
const SCUFF_CELL_M: f64 = 0.1;

/// Renders camera frames of a course; keeps its scratch buffers between frames.
#[derive(Debug, Clone)]
pub struct Renderer {
    pub camera: PinholeCamera,
    pub options: RenderOptions,
    /// Ray direction per pixel, camera frame.
    rays: Vec<Vector3<f64>>,
    /// Brightness factor per pixel and channel (vignetting) in 1/256, in the frame's byte order.
    shading: Vec<u16>,
    /// Sensor noise in whole 8-bit levels (standard-normal samples × `noise_std`, rounded); a
    /// frame reads `3 × width × height` of them in a row from a frame-dependent offset below
    /// [`NOISE_TABLE_LEN`]. The table's first samples are repeated past that length, so the read
    /// never wraps.
    noise_table: Vec<i16>,
    /// The options the tables were made for.
    made_for: (PinholeCamera, RenderOptions),
    /// The frame's colours before shading and noise, per channel, in the frame's byte order.
    base: Vec<u8>,
    /// Tape segments in the frame's footprint, with their bounds padded by half the width.
    segments: Vec<(Segment, Vector2<f64>, Vector2<f64>)>,
    /// Per entry of `segments`, an arc's end directions for [`arc_within`] (lines: unused).
    arc_ends: Vec<(Vector2<f64>, Vector2<f64>)>,
    /// Per entry of `segments`, a line's start, its vector and the inverse of its squared
    /// length (arcs: unused).
    line_params: Vec<(Vector2<f64>, Vector2<f64>, f64)>,
    /// The floor point and its material at every block corner, row by row (see `render`).
    corners: Vec<Option<(Vector2<f64>, Material)>>,
    regions: Vec<usize>,
    scuffs: Vec<Scuff>,
    /// Scuff lookup over the footprint: per 0.1 m cell, the scuffs that reach into it.
    scuff_cells: Vec<(u8, [u16; 4])>,
    scuff_origin: (i64, i64),
    scuff_dims: (i64, i64),
}

fn mix(c: [u8; 3], f: f64) -> [f64; 3] {
    [c[0] as f64 * f, c[1] as f64 * f, c[2] as f64 * f]
}

/// [`Segment::within`] for an arc without its `atan2`: the point's direction from the centre is
/// within the sweep when it lies between the end directions `ends` (turning the sweep's way);
/// outside it, the nearer end point decides.
fn arc_within(
    s: &Segment,
    ends: &(Vector2<f64>, Vector2<f64>),
    p: &Vector2<f64>,
    half_width: f64,
) -> bool {
    let Segment::Arc {
        center,
        radius,
        sweep,
        ..
    } = *s
    else {
        return false;
    };
    let d = p - center;
    let r2 = d.norm_squared();
    let (inner, outer) = ((radius - half_width).max(0.0), radius + half_width);
    if r2 < inner * inner || r2 > outer * outer {
        return false;
    }
    let sign = sweep.signum();
    let (a0, a1) = ends;
    let (c0, c1) = (sign * a0.perp(&d), sign * d.perp(a1));
    let inside = if sweep.abs() <= std::f64::consts::PI {
        c0 >= 0.0 && c1 >= 0.0
    } else {
        c0 >= 0.0 || c1 >= 0.0
    };
    if inside {
        return true;
    }
    let hw2 = half_width * half_width;
    (p - (center + a0 * radius)).norm_squared() <= hw2
        || (p - (center + a1 * radius)).norm_squared() <= hw2
}

/// `x.floor() as i64` without the libm call (the default x86-64 target has no `roundsd`).
fn fast_floor(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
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
        let (ccx, ccy) = (camera.width as f64 / 2.0, camera.height as f64 / 2.0);
        let corner2 = ccx * ccx + ccy * ccy;
        let shading = (0..camera.height)
            .flat_map(|v| (0..camera.width).map(move |u| (u, v)))
            .flat_map(|(u, v)| {
                let (dx, dy) = (u as f64 - ccx, v as f64 - ccy);
                let f = 1.0 - options.vignetting * (dx * dx + dy * dy) / corner2;
                [(f.clamp(0.0, 1.0) * 256.0).round() as u16; 3]
            })
            .collect();
        let mut rng = Pcg64Mcg::seed_from_u64(hash2(-7, -7, options.seed));
        let std = options.noise_std.clamp(0.0, 1000.0);
        let mut noise_table: Vec<i16> = (0..NOISE_TABLE_LEN)
            .map(|_| (rng.sample::<f64, _>(StandardNormal) * std).round() as i16)
            .collect();
        let samples = 3 * camera.width as usize * camera.height as usize;
        for i in 0..samples {
            noise_table.push(noise_table[i % NOISE_TABLE_LEN]);
        }
        Self {
            camera,
            options,
            rays,
            shading,
            noise_table,
            made_for: (camera, options),
            base: vec![0; samples],
            segments: Vec::new(),
            arc_ends: Vec::new(),
            line_params: Vec::new(),
            corners: Vec::new(),
            regions: Vec::new(),
            scuffs: Vec::with_capacity(MAX_SCUFFS),
            scuff_cells: Vec::new(),
            scuff_origin: (0, 0),
            scuff_dims: (0, 0),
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
        if self.made_for != (self.camera, self.options) {
            // The camera or the options were changed since: their rays and tables with them.
            *self = Self::new(self.camera, self.options);
        }
        let cam = &self.camera;
        let (w, h) = (cam.width, cam.height);
        out.resize(w, h);
        if w == 0 || h == 0 {
            return;
        }
        let world_cam = pose.transform() * cam.mount;
        let origin = world_cam.translation.vector;
        let rot = *world_cam.rotation.matrix();
        let o = &self.options;
        let range2 = o.max_range_m * o.max_range_m;
        let hit = |d: &Vector3<f64>| -> Option<Vector2<f64>> {
            let dw = rot * d;
            if dw.z >= -1e-12 {
                return None;
            }
            let t = (floor_z - origin.z) / dw.z;
            let p = origin + dw * t;
            ((p - origin).norm_squared() <= range2).then(|| p.xy())
        };

        // Floor footprint: the hits of the frame's border rays, or the range circle.
        let (mut lo, mut hi) = (
            Vector2::repeat(f64::INFINITY),
            Vector2::repeat(f64::NEG_INFINITY),
        );
        let mut any_miss = false;
        // Every fourth pixel along each side, and the last one (the corners).
        let along = |n: u32| (0..n).step_by(4).chain(std::iter::once(n - 1));
        let border = along(w)
            .flat_map(|u| [(u, 0), (u, h - 1)])
            .chain(along(h).flat_map(|v| [(0, v), (w - 1, v)]));
        for (u, v) in border {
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
        let half_tape = course.tape_width / 2.0;
        let halfv = Vector2::repeat(half_tape);
        self.segments.extend(
            course
                .tape_segments()
                .map(|(_, s)| *s)
                .filter(|s| overlaps(s.bounds()))
                .map(|s| {
                    let (a, b) = s.bounds();
                    (s, a - halfv, b + halfv)
                }),
        );
        self.arc_ends.clear();
        self.arc_ends
            .extend(self.segments.iter().map(|(s, _, _)| match *s {
                Segment::Arc { start, sweep, .. } => (
                    Vector2::new(start.cos(), start.sin()),
                    Vector2::new((start + sweep).cos(), (start + sweep).sin()),
                ),
                Segment::Line { .. } => (Vector2::zeros(), Vector2::zeros()),
            }));
        self.line_params.clear();
        self.line_params
            .extend(self.segments.iter().map(|(s, _, _)| match *s {
                Segment::Line { a, b } => {
                    let l2 = (b - a).norm_squared();
                    (a, b - a, if l2 > 0.0 { 1.0 / l2 } else { 0.0 })
                }
                Segment::Arc { .. } => (Vector2::zeros(), Vector2::zeros(), 0.0),
            }));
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
        self.scuff_cells.clear();
        self.scuff_dims = (0, 0);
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
            // A scuff is shorter than a cell, so it reaches at most the four cells its box
            // touches; each cell lists the scuffs reaching into it.
            self.scuff_origin = (x0, y0);
            self.scuff_dims = (x1 - x0, y1 - y0);
            self.scuff_cells.resize(
                (self.scuff_dims.0 * self.scuff_dims.1) as usize,
                (0, [0; 4]),
            );
            for (k, sc) in self.scuffs.iter().enumerate() {
                let lo = sc.a.inf(&sc.b) - Vector2::repeat(sc.half_width);
                let hi = sc.a.sup(&sc.b) + Vector2::repeat(sc.half_width);
                let cx0 = ((lo.x / SCUFF_CELL_M).floor() as i64).max(x0);
                let cx1 = ((hi.x / SCUFF_CELL_M).floor() as i64).min(x1 - 1);
                let cy0 = ((lo.y / SCUFF_CELL_M).floor() as i64).max(y0);
                let cy1 = ((hi.y / SCUFF_CELL_M).floor() as i64).min(y1 - 1);
                for cx in cx0..=cx1 {
                    for cy in cy0..=cy1 {
                        let cell = &mut self.scuff_cells
                            [((cy - y0) * self.scuff_dims.0 + (cx - x0)) as usize];
                        if (cell.0 as usize) < cell.1.len() {
                            cell.1[cell.0 as usize] = k as u16;
                            cell.0 += 1;
                        }
                    }
                }
            }
        }

        let h64 = hash2(frame_index as i64, -1, o.seed);
        let mask = NOISE_TABLE_LEN - 1;
        // Each frame reads the table sequentially (cache-friendly) from its own offset.
        let noise_at = (h64 as usize) & mask;
        let (hcx, hcy) = (
            o.highlight_center[0] * w as f64,
            o.highlight_center[1] * h as f64,
        );
        let (hrx, hry) = (
            o.highlight_radius[0] * w as f64,
            o.highlight_radius[1] * h as f64,
        );
        // Along a row the world ray is affine in u: step it instead of rotating every ray.
        let du = rot * Vector3::new(1.0 / cam.focal_px, 0.0, 0.0);
        let height = floor_z - origin.z;
        let floor_at = |dw: &Vector3<f64>| -> Option<Vector2<f64>> {
            if dw.z < -1e-12 {
                let off = dw * (height / dw.z);
                (off.norm_squared() <= range2).then(|| (origin + off).xy())
            } else {
                None
            }
        };
        let material_at = |p: &Vector2<f64>| -> Material {
            self.regions
                .iter()
                .rev()
                .map(|&i| &course.floor[i])
                .find(|r| r.contains(p))
                .map_or(Material::White, |r| r.material)
        };
        let colour = |m: Material| match m {
            Material::White => o.white_rgb,
            Material::Grey => o.grey_rgb,
            Material::Brown => o.brown_rgb,
        };
        // Blocks of pixels whose four corner rays see one material, with no region corner, tape
        // or scuff near them, are plain floor: a straight region boundary that crossed the
        // block would put its corners on different sides. Only the other blocks are shaded pixel
        // by pixel.
        //
        // A block's corners are its first pixel and the next block's (the frame's last pixel at
        // its right and bottom edges), so neighbouring blocks share them: the quadrilateral
        // they span holds the block.
        const BLOCK: u32 = 8;
        let (blocks_u, blocks_v) = (w.div_ceil(BLOCK), h.div_ceil(BLOCK));
        let stride = blocks_u as usize + 1;
        self.corners.clear();
        for i in 0..=blocks_v {
            let v = (i * BLOCK).min(h - 1);
            for j in 0..=blocks_u {
                let u = (j * BLOCK).min(w - 1);
                let p = floor_at(&(rot * self.rays[(v * w + u) as usize]));
                self.corners.push(p.map(|p| (p, material_at(&p))));
            }
        }
        for (i, bv) in (0..h).step_by(BLOCK as usize).enumerate() {
            for (j, bu) in (0..w).step_by(BLOCK as usize).enumerate() {
                let (u1, v1) = ((bu + BLOCK).min(w), (bv + BLOCK).min(h));
                let at = i * stride + j;
                let corners = [at, at + 1, at + stride, at + stride + 1].map(|k| self.corners[k]);
                // The tape segments that can reach into this block (all when the block's
                // footprint is unbounded or too many do), and its material when one covers it.
                let mut near = [0u16; 16];
                let mut n_near = usize::MAX;
                let mut block_material = None;
                // Whether a scuff can reach into the block (unknown: assume so).
                let mut scuffed = true;
                let plain = if corners.iter().all(Option::is_some) {
                    let pts = corners.map(|c| c.map_or_else(Vector2::zeros, |(p, _)| p));
                    let blo = pts
                        .iter()
                        .fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(p));
                    let bhi = pts
                        .iter()
                        .fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
                    let inside = |p: &Vector2<f64>| {
                        p.x >= blo.x && p.y >= blo.y && p.x <= bhi.x && p.y <= bhi.y
                    };
                    let centre = (pts[0] + pts[1] + pts[2] + pts[3]) / 4.0;
                    let radius = pts.iter().map(|p| (p - centre).norm()).fold(0.0, f64::max);
                    let m = corners[0].map_or(Material::White, |(_, m)| m);
                    let one_material = corners[1..].iter().all(|c| c.is_some_and(|(_, n)| n == m))
                        && !self
                            .regions
                            .iter()
                            .any(|&i| course.floor[i].polygon.iter().any(inside));
                    if one_material {
                        block_material = Some(m);
                    }
                    // Only the segments that come within the tape's half width of the disc
                    // around the block's corners (which holds the whole block) can colour it.
                    n_near = 0;
                    for (k, (seg, lo, hi)) in self.segments.iter().enumerate() {
                        if lo.x <= bhi.x
                            && lo.y <= bhi.y
                            && hi.x >= blo.x
                            && hi.y >= blo.y
                            && seg.distance_to(&centre) <= radius + half_tape
                        {
                            if n_near == near.len() {
                                n_near = usize::MAX;
                                break;
                            }
                            near[n_near] = k as u16;
                            n_near += 1;
                        }
                    }
                    scuffed = self.scuffs_reach(&blo, &bhi);
                    (one_material && n_near == 0 && !scuffed).then_some(m)
                } else {
                    None
                };
                if let Some(m) = plain {
                    // Plain floor: one colour (shaded and noised with the rest below).
                    let c = colour(m);
                    for v in bv..v1 {
                        let row = (v * w) as usize;
                        let span = 3 * (row + bu as usize)..3 * (row + u1 as usize);
                        for px in self.base[span].chunks_exact_mut(3) {
                            px.copy_from_slice(&c);
                        }
                    }
                    continue;
                }
                for v in bv..v1 {
                    let mut dw = rot * self.rays[(v * w + bu) as usize];
                    for u in bu..u1 {
                        let idx = (v * w + u) as usize;
                        let rgb = match floor_at(&dw) {
                            None => mix(o.background_rgb, 1.0),
                            Some(p) => {
                                let test = |k: usize| {
                                    let (s, lo, hi) = &self.segments[k];
                                    p.x >= lo.x
                                        && p.y >= lo.y
                                        && p.x <= hi.x
                                        && p.y <= hi.y
                                        && match s {
                                            Segment::Arc { .. } => {
                                                arc_within(s, &self.arc_ends[k], &p, half_tape)
                                            }
                                            Segment::Line { .. } => {
                                                let (a, ab, inv_l2) = &self.line_params[k];
                                                let t = ((p - a).dot(ab) * inv_l2).clamp(0.0, 1.0);
                                                (p - (a + ab * t)).norm_squared()
                                                    <= half_tape * half_tape
                                            }
                                        }
                                };
                                let on_tape = if n_near == usize::MAX {
                                    (0..self.segments.len()).any(test)
                                } else {
                                    near[..n_near].iter().any(|&k| test(k as usize))
                                };
                                if on_tape {
                                    let mut c = mix(o.tape_rgb, 1.0);
                                    if o.highlight_level > 0 && hrx > 0.0 && hry > 0.0 {
                                        let dx = (u as f64 - hcx) / hrx;
                                        let dy = (v as f64 - hcy) / hry;
                                        let r2 = dx * dx + dy * dy;
                                        if r2 < 1.0 {
                                            let k = (1.0 - r2) * (1.0 - r2);
                                            for ch in &mut c {
                                                *ch +=
                                                    (o.highlight_level as f64 - *ch).max(0.0) * k;
                                            }
                                        }
                                    }
                                    c
                                } else {
                                    let m = block_material.unwrap_or_else(|| material_at(&p));
                                    let shade = if scuffed { self.scuff_shade(&p) } else { 1.0 };
                                    mix(colour(m), shade)
                                }
                            }
                        };
                        dw += du;
                        for (dst, src) in self.base[3 * idx..3 * idx + 3].iter_mut().zip(rgb) {
                            // Saturating cast after +0.5: round half up, clamp to 0–255.
                            *dst = (src + 0.5) as u8;
                        }
                    }
                }
            }
        }

        // Shading and noise over the whole frame at once, in integers from contiguous buffers:
        // one multiply-add per byte.
        let samples = self.base.len();
        let noise = &self.noise_table[noise_at..noise_at + samples];
        for (((dst, &b), &f), &n) in out
            .rgb
            .iter_mut()
            .zip(&self.base)
            .zip(&self.shading)
            .zip(noise)
        {
            let shaded = ((b as u16 * f + 128) >> 8) as i16;
            *dst = shaded.saturating_add(n).clamp(0, 255) as u8;
        }
    }

    /// Whether a scuff's box reaches into the box from `lo` to `hi`, from the cells the box
    /// touches.
    fn scuffs_reach(&self, lo: &Vector2<f64>, hi: &Vector2<f64>) -> bool {
        let (dx, dy) = self.scuff_dims;
        if dx == 0 {
            return false;
        }
        let cell = |x: f64, o: i64, n: i64| (fast_floor(x / SCUFF_CELL_M) - o).clamp(0, n - 1);
        let (x0, x1) = (
            cell(lo.x, self.scuff_origin.0, dx),
            cell(hi.x, self.scuff_origin.0, dx),
        );
        let (y0, y1) = (
            cell(lo.y, self.scuff_origin.1, dy),
            cell(hi.y, self.scuff_origin.1, dy),
        );
        (y0..=y1).any(|cy| {
            (x0..=x1).any(|cx| {
                let (n, list) = &self.scuff_cells[(cy * dx + cx) as usize];
                list[..*n as usize].iter().any(|&k| {
                    let sc = &self.scuffs[k as usize];
                    let r = Vector2::repeat(sc.half_width);
                    let (slo, shi) = (sc.a.inf(&sc.b) - r, sc.a.sup(&sc.b) + r);
                    slo.x <= hi.x && slo.y <= hi.y && shi.x >= lo.x && shi.y >= lo.y
                })
            })
        })
    }

    /// Brightness factor of the floor at `p` from the scuffs in its cell.
    fn scuff_shade(&self, p: &Vector2<f64>) -> f64 {
        let (dx, dy) = self.scuff_dims;
        if dx == 0 {
            return 1.0;
        }
        let cx = fast_floor(p.x / SCUFF_CELL_M) - self.scuff_origin.0;
        let cy = fast_floor(p.y / SCUFF_CELL_M) - self.scuff_origin.1;
        if cx < 0 || cy < 0 || cx >= dx || cy >= dy {
            return 1.0;
        }
        let (n, list) = &self.scuff_cells[(cy * dx + cx) as usize];
        for &k in &list[..*n as usize] {
            let s = &self.scuffs[k as usize];
            // Outside the scuff's box grown by its half width, it is farther than that.
            let (lo, hi) = (s.a.inf(&s.b), s.a.sup(&s.b));
            let hw = s.half_width;
            if p.x < lo.x - hw || p.y < lo.y - hw || p.x > hi.x + hw || p.y > hi.y + hw {
                continue;
            }
            if (Segment::Line { a: s.a, b: s.b }).distance_to(p) <= hw {
                return 1.0 - s.darkness;
            }
        }
        1.0
    }

    /// Where a world floor point appears in the frame, px (for tests and overlays).
    pub fn project_world(&self, pose: &BodyPose, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let body = pose.transform().inverse() * Point3::from(*p);
        self.camera.project_body(&body.coords)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The renderer's arc test agrees with the course's own (`Segment::within`, by
        /// `atan2`) away from the last bits of the sweep's ends.
        #[test]
        fn arc_within_agrees_with_segment_within(
            start in -4.0f64..4.0,
            sweep in prop_oneof![-6.0f64..-0.1, 0.1f64..6.0],
            radius in 0.2f64..1.0,
            dr in -0.02f64..0.02,
            ang in -7.0f64..7.0,
        ) {
            // Points near the circle: inside and outside the tape's width, along and past
            // the ends.
            let r = radius + dr;
            let s = Segment::Arc { center: Vector2::new(0.3, -0.2), radius, start, sweep };
            let ends = (
                Vector2::new(start.cos(), start.sin()),
                Vector2::new((start + sweep).cos(), (start + sweep).sin()),
            );
            let p = Vector2::new(0.3, -0.2) + Vector2::new(ang.cos(), ang.sin()) * r;
            let hw = 0.0095;
            // Skip points within 1e-9 rad of an end direction (rounding decides there).
            let rel = ((ang - start) * sweep.signum()).rem_euclid(2.0 * std::f64::consts::PI);
            prop_assume!((rel - sweep.abs()).abs() > 1e-9 && rel > 1e-9);
            prop_assert_eq!(arc_within(&s, &ends, &p, hw), s.within(&p, hw));
        }
    }
}
