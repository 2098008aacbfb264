//! The seed's Canny edge detector (§12.2): channel extraction and optional 2× downsampling,
//! 5×5 integer Gaussian, Sobel, |Gx| + |Gy|, direction by lookup, non-maximum suppression and
//! double threshold in one pass, hysteresis with 8-connectivity.

use serde::{Deserialize, Serialize};

/// Which intensity the detector works on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Channel {
    /// The seed's choice (§12.2.2): black tape has the largest contrast in red on every floor.
    #[default]
    Red,
    /// Rec. 601 luma, (77 R + 150 G + 29 B) / 256.
    Luminance,
}

/// Double-threshold levels on |Gx| + |Gy| of the smoothed image (range 0–2040).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Thresholds {
    /// Fixed levels, as the seed uses on its evenly lit course.
    Fixed { low: u16, high: u16 },
    /// Fractions of the frame's largest gradient, so one setting works on white, grey and brown
    /// floors; a frame whose largest gradient is below `min_high` has no edges at all (a blank
    /// or uniformly dark frame gives "no line", not amplified noise).
    Relative { low: f32, high: f32, min_high: u16 },
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds::Relative {
            low: 0.15,
            high: 0.35,
            min_high: 120,
        }
    }
}

impl Thresholds {
    /// Check the levels are ordered and the fractions in range.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Thresholds::Fixed { low, high } if low > high => Err(format!(
                "thresholds: low ({low}) must not exceed high ({high})"
            )),
            Thresholds::Relative { low, high, .. }
                if !(0.0..=1.0).contains(&low) || !(0.0..=1.0).contains(&high) || low > high =>
            {
                Err(format!(
                    "relative thresholds must satisfy 0 ≤ low ≤ high ≤ 1, found low {low}, high {high}"
                ))
            }
            _ => Ok(()),
        }
    }

    /// The (low, high) levels for a frame whose largest gradient is `max_mag`.
    pub fn levels(&self, max_mag: u16) -> (u16, u16) {
        match *self {
            Thresholds::Fixed { low, high } => (low, high.max(1)),
            Thresholds::Relative {
                low,
                high,
                min_high,
            } => {
                let h = ((max_mag as f32 * high) as u16).max(min_high).max(1);
                let l = ((max_mag as f32 * low) as u16).min(h);
                (l, h)
            }
        }
    }
}

/// The seed's Gaussian (eq. 12.1), σ = 1.4. Its weights sum to 159 (the seed prints 1/115: see
/// the errata; dividing by 115 would brighten by 1.38× and saturate a white floor).
pub const GAUSSIAN_5X5: [[u32; 5]; 5] = [
    [2, 4, 5, 4, 2],
    [4, 9, 12, 9, 4],
    [5, 12, 15, 12, 5],
    [4, 9, 12, 9, 4],
    [2, 4, 5, 4, 2],
];
pub const GAUSSIAN_SUM: u32 = 159;

/// Quantized gradient direction, 0–7: 0 = +x (intensity rising to the right), counter-clockwise
/// in 45° steps with y pointing up the image (Sy of eq. 12.3 is positive for intensity rising
/// upwards).
pub type Direction = u8;

/// Direction sector of a gradient by the ratio and signs of its components (no atan):
/// |Gy| < tan 22.5° |Gx| is horizontal, |Gy| > tan 67.5° |Gx| vertical, else diagonal.
///
/// The tests are exact in integers: tan 22.5° = √2 − 1 and tan 67.5° = √2 + 1 are irrational, so
/// `ay ≤ (√2 − 1) ax` ⇔ `(ay + ax)² ≤ 2 ax²` and `ay ≥ (√2 + 1) ax` ⇔ `ay ≥ ax ∧ (ay − ax)² ≥ 2 ax²`
/// never meet a tie and agree with `atan2` everywhere.
#[inline]
pub fn direction(gx: i32, gy: i32) -> Direction {
    let (ax, ay) = (gx.unsigned_abs() as u64, gy.unsigned_abs() as u64);
    let two_ax2 = 2 * ax * ax;
    if (ay + ax) * (ay + ax) <= two_ax2 {
        if gx >= 0 { 0 } else { 4 }
    } else if ay >= ax && (ay - ax) * (ay - ax) >= two_ax2 {
        if gy >= 0 { 2 } else { 6 }
    } else {
        match (gx >= 0, gy >= 0) {
            (true, true) => 1,
            (false, true) => 3,
            (false, false) => 5,
            (true, false) => 7,
        }
    }
}

/// Pixel offset (dx, dy in image rows/columns, rows down) of the neighbour along a direction.
#[inline]
pub fn step(d: Direction) -> (i32, i32) {
    match d & 7 {
        0 => (1, 0),
        1 => (1, -1),
        2 => (0, -1),
        3 => (-1, -1),
        4 => (-1, 0),
        5 => (-1, 1),
        6 => (0, 1),
        _ => (1, 1),
    }
}

/// Edge classes of the non-maximum-suppression / double-threshold map.
pub const NOT_EDGE: u8 = 0;
pub const WEAK: u8 = 1;
pub const STRONG: u8 = 2;

/// Extract the channel into `out` (w × h), optionally averaging 2 × 2 blocks (an odd last row or
/// column averages what there is). Returns the output size.
pub fn extract(
    rgb: &[u8],
    width: usize,
    height: usize,
    channel: Channel,
    downsample: bool,
    out: &mut Vec<u8>,
) -> (usize, usize) {
    let value = |i: usize| -> u32 {
        match channel {
            Channel::Red => rgb[3 * i] as u32,
            Channel::Luminance => {
                (77 * rgb[3 * i] as u32 + 150 * rgb[3 * i + 1] as u32 + 29 * rgb[3 * i + 2] as u32)
                    >> 8
            }
        }
    };
    out.clear();
    if !downsample {
        out.extend((0..width * height).map(|i| value(i) as u8));
        return (width, height);
    }
    let (w, h) = (width.div_ceil(2), height.div_ceil(2));
    out.reserve(w * h);
    for y in 0..h {
        let (y0, y1) = (2 * y, (2 * y + 1).min(height - 1));
        for x in 0..w {
            let (x0, x1) = (2 * x, (2 * x + 1).min(width - 1));
            let mut sum = 0;
            let mut n = 0;
            for yy in [y0, y1] {
                for xx in [x0, x1] {
                    sum += value(yy * width + xx);
                    n += 1;
                }
            }
            // Duplicate samples at odd edges weigh twice; it is only the border row.
            out.push(((sum + n / 2) / n) as u8);
        }
    }
    (w, h)
}

/// 5 × 5 Gaussian with replicated borders, rounded to u8 (`(Σ w I + 79) / 159`).
pub fn gaussian(src: &[u8], w: usize, h: usize, out: &mut Vec<u8>, row: &mut Vec<u32>) {
    out.clear();
    out.resize(w * h, 0);
    if w == 0 || h == 0 {
        return;
    }
    // Vertical pass per output row: the kernel's rows are symmetric (r0 = r4, r1 = r3), so sum
    // the mirrored source rows first, then apply the three distinct horizontal kernels.
    let [k0, k1, k2] = [GAUSSIAN_5X5[0], GAUSSIAN_5X5[1], GAUSSIAN_5X5[2]];
    row.clear();
    row.resize(3 * (w + 4), 0);
    let clamp_y = |y: isize| y.clamp(0, h as isize - 1) as usize;
    for y in 0..h {
        let yi = y as isize;
        let rows = [
            clamp_y(yi - 2),
            clamp_y(yi - 1),
            y,
            clamp_y(yi + 1),
            clamp_y(yi + 2),
        ];
        let (outer, rest) = row.split_at_mut(w + 4);
        let (inner, centre) = rest.split_at_mut(w + 4);
        for xp in 0..w + 4 {
            let x = (xp as isize - 2).clamp(0, w as isize - 1) as usize;
            let px = |r: usize| src[rows[r] * w + x] as u32;
            outer[xp] = px(0) + px(4);
            inner[xp] = px(1) + px(3);
            centre[xp] = px(2);
        }
        let dst = &mut out[y * w..(y + 1) * w];
        for (x, d) in dst.iter_mut().enumerate() {
            let h5 = |r: &[u32], k: [u32; 5]| {
                k[0] * (r[x] + r[x + 4]) + k[1] * (r[x + 1] + r[x + 3]) + k[2] * r[x + 2]
            };
            let s = h5(outer, k0) + h5(inner, k1) + h5(centre, k2);
            *d = ((s + GAUSSIAN_SUM / 2) / GAUSSIAN_SUM) as u8;
        }
    }
}

/// Sobel gradients (eqs. 12.2–12.4): magnitude |Gx| + |Gy| and quantized direction; zero on the
/// one-pixel border. Returns the largest magnitude.
pub fn sobel(src: &[u8], w: usize, h: usize, mag: &mut Vec<u16>, dir: &mut Vec<u8>) -> u16 {
    mag.clear();
    mag.resize(w * h, 0);
    dir.clear();
    dir.resize(w * h, 0);
    let mut max = 0;
    if w < 3 || h < 3 {
        return 0;
    }
    for y in 1..h - 1 {
        let (up, mid, down) = (
            &src[(y - 1) * w..y * w],
            &src[y * w..(y + 1) * w],
            &src[(y + 1) * w..(y + 2) * w],
        );
        for x in 1..w - 1 {
            let p = |r: &[u8], dx: usize| r[x + dx - 1] as i32;
            let gx =
                (p(up, 2) + 2 * p(mid, 2) + p(down, 2)) - (p(up, 0) + 2 * p(mid, 0) + p(down, 0));
            let gy =
                (p(up, 0) + 2 * p(up, 1) + p(up, 2)) - (p(down, 0) + 2 * p(down, 1) + p(down, 2));
            let m = (gx.abs() + gy.abs()) as u16;
            mag[y * w + x] = m;
            dir[y * w + x] = direction(gx, gy);
            max = max.max(m);
        }
    }
    max
}

/// Non-maximum suppression and double threshold in one pass (§12.2.4–12.2.5): a pixel is kept
/// if its magnitude is at least its neighbours' along the gradient (strictly above the one
/// behind, to keep one pixel of a plateau), then classed strong (≥ high) or weak (≥ low).
///
/// The two outermost rows and columns are never edges: Sobel is zero on the one-pixel border,
/// so every pixel next to it would pass the comparison and the frame's second row would fill
/// with a run of spurious maxima, and the replicated border of the Gaussian bends edges there.
/// Reference generation continues the edges onto the border instead.
pub fn suppress(
    mag: &[u16],
    dir: &[u8],
    w: usize,
    h: usize,
    low: u16,
    high: u16,
    out: &mut Vec<u8>,
) {
    out.clear();
    out.resize(w * h, NOT_EDGE);
    if w < 5 || h < 5 {
        return;
    }
    let low = low.max(1);
    for y in 2..h - 2 {
        for x in 2..w - 2 {
            let i = y * w + x;
            let m = mag[i];
            if m < low {
                continue;
            }
            let (dx, dy) = step(dir[i]);
            let ahead = mag[(y as i32 + dy) as usize * w + (x as i32 + dx) as usize];
            let behind = mag[(y as i32 - dy) as usize * w + (x as i32 - dx) as usize];
            if m >= ahead && m > behind {
                out[i] = if m >= high { STRONG } else { WEAK };
            }
        }
    }
}

/// Hysteresis (§12.2.6): strong pixels and the weak pixels 8-connected to them become edges
/// (1); everything else 0. `stack` is scratch.
pub fn hysteresis(classes: &[u8], w: usize, h: usize, edges: &mut Vec<u8>, stack: &mut Vec<u32>) {
    edges.clear();
    edges.resize(w * h, 0);
    stack.clear();
    for (i, &c) in classes.iter().enumerate() {
        if c == STRONG && edges[i] == 0 {
            edges[i] = 1;
            stack.push(i as u32);
            while let Some(j) = stack.pop() {
                let (x, y) = ((j as usize % w) as i32, (j as usize / w) as i32);
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx < 0 || ny < 0 || nx >= w as i32 || ny >= h as i32 {
                            continue;
                        }
                        let k = ny as usize * w + nx as usize;
                        if edges[k] == 0 && classes[k] != NOT_EDGE {
                            edges[k] = 1;
                            stack.push(k as u32);
                        }
                    }
                }
            }
        }
    }
}
