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
/// never meet a tie and agree with `atan2` everywhere. The sector then comes from a 16-entry
/// table on (horizontal, vertical, sign of Gx, sign of Gy): no branches.
#[inline]
pub fn direction(gx: i32, gy: i32) -> Direction {
    const TABLE: [u8; 16] = {
        let mut t = [0u8; 16];
        let mut code = 0;
        while code < 16 {
            let (horizontal, vertical) = (code & 1 != 0, code & 2 != 0);
            let (gx_neg, gy_neg) = (code & 4 != 0, code & 8 != 0);
            t[code] = if horizontal {
                if gx_neg { 4 } else { 0 }
            } else if vertical {
                if gy_neg { 6 } else { 2 }
            } else {
                match (gx_neg, gy_neg) {
                    (false, false) => 1,
                    (true, false) => 3,
                    (true, true) => 5,
                    (false, true) => 7,
                }
            };
            code += 1;
        }
        t
    };
    // |g| ≤ 2¹⁵ keeps the squares within u64; Sobel gives at most 1020.
    let (ax, ay) = (gx.unsigned_abs() as u64, gy.unsigned_abs() as u64);
    let two_ax2 = 2 * ax * ax;
    let horizontal = (ay + ax) * (ay + ax) <= two_ax2;
    let vertical = ay >= ax && (ay - ax) * (ay - ax) >= two_ax2;
    let code = horizontal as usize
        | (vertical as usize) << 1
        | ((gx < 0) as usize) << 2
        | ((gy < 0) as usize) << 3;
    TABLE[code]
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

/// Define a function whose body is compiled twice: for the baseline target and for AVX2, chosen
/// at run time (the check is cached by the standard library). The code is the same; the wider
/// vectors make the per-pixel stages about twice as fast where the CPU has them.
macro_rules! multiversion {
    ($(#[$m:meta])* pub fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block) => {
        $(#[$m])*
        #[allow(clippy::too_many_arguments)]
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[inline(always)]
            #[allow(clippy::too_many_arguments)]
            fn imp($($arg: $ty),*) $(-> $ret)? $body
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                #[allow(clippy::too_many_arguments)]
                fn avx2($($arg: $ty),*) $(-> $ret)? {
                    imp($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2, checked just above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            imp($($arg),*)
        }
    };
}

/// Extract the channel into `out` (w × h), optionally averaging 2 × 2 blocks (an odd last row or
/// column averages what there is, its samples counted twice). Returns the output size.
pub fn extract(
    rgb: &[u8],
    width: usize,
    height: usize,
    channel: Channel,
    downsample: bool,
    out: &mut Vec<u8>,
) -> (usize, usize) {
    match channel {
        #[cfg(target_arch = "x86_64")]
        Channel::Red
            if std::arch::is_x86_feature_detected!("ssse3") && rgb.len() >= 3 * width * height =>
        {
            // SAFETY: the CPU has SSSE3, checked just above, and `rgb` holds the frame.
            unsafe { red_ssse3::extract(rgb, width, height, downsample, out) }
        }
        Channel::Red => extract_with(rgb, width, height, downsample, out, |p| p[0] as u32),
        Channel::Luminance => extract_with(rgb, width, height, downsample, out, |p| {
            (77 * p[0] as u32 + 150 * p[1] as u32 + 29 * p[2] as u32) >> 8
        }),
    }
}

#[inline(always)]
fn extract_with(
    rgb: &[u8],
    width: usize,
    height: usize,
    downsample: bool,
    out: &mut Vec<u8>,
    value: impl Fn(&[u8]) -> u32,
) -> (usize, usize) {
    out.clear();
    if width == 0 || height == 0 {
        return (0, 0);
    }
    if !downsample {
        out.extend(rgb.chunks_exact(3).map(|p| value(p) as u8));
        return (width, height);
    }
    let (w, h) = (width.div_ceil(2), height.div_ceil(2));
    out.resize(w * h, 0);
    let row_bytes = 3 * width;
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        let (y0, y1) = (2 * y, (2 * y + 1).min(height - 1));
        let r0 = &rgb[y0 * row_bytes..(y0 + 1) * row_bytes];
        let r1 = &rgb[y1 * row_bytes..(y1 + 1) * row_bytes];
        let pairs = width / 2;
        for ((d, a), b) in dst
            .iter_mut()
            .zip(r0.chunks_exact(6))
            .zip(r1.chunks_exact(6))
        {
            let sum = value(a) + value(&a[3..]) + value(b) + value(&b[3..]);
            *d = ((sum + 2) >> 2) as u8;
        }
        if width % 2 == 1 {
            let (a, b) = (&r0[6 * pairs..], &r1[6 * pairs..]);
            dst[pairs] = ((2 * value(a) + 2 * value(b) + 2) / 4) as u8;
        }
    }
    (w, h)
}

/// The red channel with SSSE3 byte shuffles: 16 pixels (48 bytes) deinterleaved per step, and,
/// downsampling, their 2 × 2 sums by `pmaddubsw`; the same bytes as the scalar path.
#[cfg(target_arch = "x86_64")]
mod red_ssse3 {
    use std::arch::x86_64::*;

    /// The red bytes of 16 RGB pixels starting at `p` (48 bytes readable).
    #[inline]
    #[target_feature(enable = "ssse3")]
    unsafe fn reds(p: *const u8) -> __m128i {
        // SAFETY: the caller guarantees 48 readable bytes at `p`.
        unsafe {
            let (a, b, c) = (
                _mm_loadu_si128(p as *const __m128i),
                _mm_loadu_si128(p.add(16) as *const __m128i),
                _mm_loadu_si128(p.add(32) as *const __m128i),
            );
            let ma = _mm_setr_epi8(0, 3, 6, 9, 12, 15, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1);
            let mb = _mm_setr_epi8(-1, -1, -1, -1, -1, -1, 2, 5, 8, 11, 14, -1, -1, -1, -1, -1);
            let mc = _mm_setr_epi8(-1, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1, 1, 4, 7, 10, 13);
            _mm_or_si128(
                _mm_or_si128(_mm_shuffle_epi8(a, ma), _mm_shuffle_epi8(b, mb)),
                _mm_shuffle_epi8(c, mc),
            )
        }
    }

    /// SAFETY: the CPU must have SSSE3 and `rgb` must hold `3 * width * height` bytes.
    #[target_feature(enable = "ssse3")]
    pub(super) unsafe fn extract(
        rgb: &[u8],
        width: usize,
        height: usize,
        downsample: bool,
        out: &mut Vec<u8>,
    ) -> (usize, usize) {
        out.clear();
        if width == 0 || height == 0 {
            return (0, 0);
        }
        if !downsample {
            let n = width * height;
            out.resize(n, 0);
            let mut i = 0;
            while i + 16 <= n {
                // SAFETY: pixels i..i + 16 lie in `rgb` (3 n bytes), and 16 bytes of `out`.
                unsafe {
                    let r = reds(rgb.as_ptr().add(3 * i));
                    _mm_storeu_si128(out.as_mut_ptr().add(i) as *mut __m128i, r);
                }
                i += 16;
            }
            for (d, p) in out[i..].iter_mut().zip(rgb[3 * i..3 * n].chunks_exact(3)) {
                *d = p[0];
            }
            return (width, height);
        }
        let (w, h) = (width.div_ceil(2), height.div_ceil(2));
        out.resize(w * h, 0);
        let row_bytes = 3 * width;
        let pairs = width / 2;
        for y in 0..h {
            let (y0, y1) = (2 * y, (2 * y + 1).min(height - 1));
            let (r0, r1) = (
                &rgb[y0 * row_bytes..][..row_bytes],
                &rgb[y1 * row_bytes..][..row_bytes],
            );
            let dst = &mut out[y * w..(y + 1) * w];
            let mut x = 0;
            // SAFETY: the CPU has SSSE3 (this function's contract).
            let (ones, two) = (_mm_set1_epi8(1), _mm_set1_epi16(2));
            while 2 * x + 16 <= width {
                // SAFETY: pixels 2x..2x + 16 lie in both rows, and 8 bytes of `dst` from x.
                unsafe {
                    let s0 = _mm_maddubs_epi16(reds(r0.as_ptr().add(6 * x)), ones);
                    let s1 = _mm_maddubs_epi16(reds(r1.as_ptr().add(6 * x)), ones);
                    let s = _mm_srli_epi16(_mm_add_epi16(_mm_add_epi16(s0, s1), two), 2);
                    _mm_storel_epi64(
                        dst.as_mut_ptr().add(x) as *mut __m128i,
                        _mm_packus_epi16(s, s),
                    );
                }
                x += 8;
            }
            for x in x..pairs {
                let sum = r0[6 * x] as u32
                    + r0[6 * x + 3] as u32
                    + r1[6 * x] as u32
                    + r1[6 * x + 3] as u32;
                dst[x] = ((sum + 2) >> 2) as u8;
            }
            if width % 2 == 1 {
                let (a, b) = (r0[6 * pairs] as u32, r1[6 * pairs] as u32);
                dst[pairs] = ((2 * a + 2 * b + 2) / 4) as u8;
            }
        }
        (w, h)
    }
}

multiversion! {
/// 5 × 5 Gaussian with replicated borders, rounded to u8 (`(Σ w I + 79) / 159`). `row` is
/// scratch. Works in u16 (the largest sum, 159 × 255, fits), which vectorizes well.
pub fn gaussian(src: &[u8], w: usize, h: usize, out: &mut Vec<u8>, row: &mut Vec<u16>) {
    out.clear();
    out.resize(w * h, 0);
    if w == 0 || h == 0 {
        return;
    }
    // The kernel is symmetric in both axes: its rows r0 = r4 = (2 4 5 4 2) and r1 = r3 =
    // (4 9 12 9 4), and its columns likewise. Per output row, each source column gives the
    // three distinct column weightings of its five pixels (outer, inner and centre columns
    // of the kernel), and an output pixel is the sum of five of them:
    // outer[x − 2] + inner[x − 1] + centre[x] + inner[x + 1] + outer[x + 2].
    let pw = w + 4;
    row.clear();
    row.resize(3 * pw, 0);
    let line = |y: isize| {
        let y = y.clamp(0, h as isize - 1) as usize;
        &src[y * w..(y + 1) * w]
    };
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        let yi = y as isize;
        let (a, b, c, d, e) = (
            line(yi - 2),
            line(yi - 1),
            line(yi),
            line(yi + 1),
            line(yi + 2),
        );
        let (outer, rest) = row.split_at_mut(pw);
        let (inner, centre) = rest.split_at_mut(pw);
        let columns = outer[2..2 + w]
            .iter_mut()
            .zip(&mut inner[2..2 + w])
            .zip(&mut centre[2..2 + w]);
        for ((((((o, i), m), a), b), c), (d, e)) in
            columns.zip(a).zip(b).zip(c).zip(d.iter().zip(e))
        {
            let (ae, bd, c) = (*a as u16 + *e as u16, *b as u16 + *d as u16, *c as u16);
            *o = 2 * ae + 4 * bd + 5 * c;
            *i = 4 * ae + 9 * bd + 12 * c;
            *m = 5 * ae + 12 * bd + 15 * c;
        }
        for r in [&mut *outer, &mut *inner, &mut *centre] {
            let (first, last) = (r[2], r[w + 1]);
            r[0] = first;
            r[1] = first;
            r[w + 2] = last;
            r[w + 3] = last;
        }
        let (o0, i1, c2, i3, o4) = (
            &outer[..w],
            &inner[1..w + 1],
            &centre[2..w + 2],
            &inner[3..w + 3],
            &outer[4..w + 4],
        );
        for x in 0..w {
            let s = o0[x] + i1[x] + c2[x] + i3[x] + o4[x];
            dst[x] = ((s + 79) / 159) as u8;
        }
    }
}
}

multiversion! {
/// Sobel gradients (eqs. 12.2–12.4): `gx`, `gy` and the magnitude |Gx| + |Gy|, zero on the
/// one-pixel border. Returns the largest magnitude. `scratch` holds two rows.
pub fn sobel(
    src: &[u8],
    w: usize,
    h: usize,
    gx: &mut Vec<i16>,
    gy: &mut Vec<i16>,
    mag: &mut Vec<u16>,
    scratch: &mut Vec<i16>,
) -> u16 {
    // Every interior pixel is written below; only the border needs zeroing, and only a change
    // of size needs a resize.
    for v in [&mut *gx, &mut *gy] {
        v.resize(w * h, 0);
    }
    mag.resize(w * h, 0);
    if w < 3 || h < 3 {
        gx.fill(0);
        gy.fill(0);
        mag.fill(0);
        return 0;
    }
    for y in [0, h - 1] {
        gx[y * w..(y + 1) * w].fill(0);
        gy[y * w..(y + 1) * w].fill(0);
        mag[y * w..(y + 1) * w].fill(0);
    }
    for y in 1..h - 1 {
        for x in [y * w, y * w + w - 1] {
            gx[x] = 0;
            gy[x] = 0;
            mag[x] = 0;
        }
    }
    scratch.clear();
    scratch.resize(2 * w, 0);
    let (sum, diff) = scratch.split_at_mut(w);
    let mut max = 0;
    #[cfg(target_arch = "x86_64")]
    let avx2 = w >= 18 && std::arch::is_x86_feature_detected!("avx2");
    for y in 1..h - 1 {
        let (up, mid, down) = (
            &src[(y - 1) * w..y * w],
            &src[y * w..(y + 1) * w],
            &src[(y + 1) * w..(y + 2) * w],
        );
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            let row = y * w..(y + 1) * w;
            let out = (&mut gx[row.clone()], &mut gy[row.clone()], &mut mag[row]);
            // SAFETY: the CPU has AVX2 (checked above) and the rows are w ≥ 18 long.
            max = max.max(unsafe { sobel_avx2::row([up, mid, down], out) });
            continue;
        }
        // Column sums [1 2 1]ᵀ for Gx and differences [1 0 −1]ᵀ for Gy.
        for ((((s, d), u), m), l) in sum
            .iter_mut()
            .zip(diff.iter_mut())
            .zip(up)
            .zip(mid)
            .zip(down)
        {
            *s = *u as i16 + 2 * *m as i16 + *l as i16;
            *d = *u as i16 - *l as i16;
        }
        let n = w - 2;
        let row = y * w + 1..y * w + 1 + n;
        let (gxr, gyr, mr) = (&mut gx[row.clone()], &mut gy[row.clone()], &mut mag[row]);
        let (s0, s2) = (&sum[..n], &sum[2..]);
        let (d0, d1, d2) = (&diff[..n], &diff[1..n + 1], &diff[2..]);
        for x in 0..n {
            let a = s2[x] - s0[x];
            let b = d0[x] + 2 * d1[x] + d2[x];
            gxr[x] = a;
            gyr[x] = b;
            mr[x] = (a.unsigned_abs()) + (b.unsigned_abs());
        }
        max = max.max(mr.iter().copied().max().unwrap_or(0));
    }
    max
}
}

/// Sobel on one row in AVX2 16-bit lanes, sixteen pixels at a time; the last sixteen
/// overlap the previous block rather than leaving a scalar tail.
#[cfg(target_arch = "x86_64")]
mod sobel_avx2 {
    use std::arch::x86_64::*;

    /// Columns 1 .. w − 1 of the gradients and magnitude of row `mid`; returns its largest
    /// magnitude.
    ///
    /// SAFETY: the CPU must have AVX2. (The rows must be one length w ≥ 18: checked.)
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn row(
        [up, mid, down]: [&[u8]; 3],
        (gx, gy, mag): (&mut [i16], &mut [i16], &mut [u16]),
    ) -> u16 {
        let w = mid.len();
        assert!(w >= 18 && [up.len(), down.len(), gx.len(), gy.len(), mag.len()] == [w; 5]);
        // SAFETY: loads read 16 bytes from column x − 1 + dx ≤ w − 16 (x ≤ w − 17).
        let load = |r: &[u8], at: usize| unsafe {
            _mm256_cvtepu8_epi16(_mm_loadu_si128(r.as_ptr().add(at) as *const __m128i))
        };
        let mut best = _mm256_setzero_si256();
        let mut x = 1;
        loop {
            let (ul, uc, ur) = (load(up, x - 1), load(up, x), load(up, x + 1));
            let (ml, mr) = (load(mid, x - 1), load(mid, x + 1));
            let (dl, dc, dr) = (load(down, x - 1), load(down, x), load(down, x + 1));
            // Gx = column sums [1 2 1]ᵀ right minus left; Gy = row sums [1 2 1] above minus
            // below (eqs. 12.2–12.3).
            let right = _mm256_add_epi16(_mm256_add_epi16(ur, dr), _mm256_add_epi16(mr, mr));
            let left = _mm256_add_epi16(_mm256_add_epi16(ul, dl), _mm256_add_epi16(ml, ml));
            let above = _mm256_add_epi16(_mm256_add_epi16(ul, ur), _mm256_add_epi16(uc, uc));
            let below = _mm256_add_epi16(_mm256_add_epi16(dl, dr), _mm256_add_epi16(dc, dc));
            let (a, b) = (
                _mm256_sub_epi16(right, left),
                _mm256_sub_epi16(above, below),
            );
            let m = _mm256_add_epi16(_mm256_abs_epi16(a), _mm256_abs_epi16(b));
            best = _mm256_max_epu16(best, m);
            // SAFETY: 16 lanes from column x ≤ w − 17 lie in the rows of length w.
            unsafe {
                _mm256_storeu_si256(gx.as_mut_ptr().add(x) as *mut __m256i, a);
                _mm256_storeu_si256(gy.as_mut_ptr().add(x) as *mut __m256i, b);
                _mm256_storeu_si256(mag.as_mut_ptr().add(x) as *mut __m256i, m);
            }
            if x == w - 17 {
                break;
            }
            x = (x + 16).min(w - 17);
        }
        let mut lanes = [0u16; 16];
        // SAFETY: `lanes` holds 32 bytes.
        unsafe { _mm256_storeu_si256(lanes.as_mut_ptr() as *mut __m256i, best) };
        lanes.into_iter().max().unwrap_or(0)
    }
}

/// Non-maximum suppression and double threshold in one pass (§12.2.4–12.2.5): for each pixel
/// with a magnitude ≥ `low` the direction is looked up (into `dir`; other pixels keep 0), and
/// the pixel is kept if its magnitude is at least its neighbours' along the gradient (strictly
/// above the one behind, to keep one pixel of a plateau), then classed strong (≥ high) or weak.
/// The gradients are Sobel's (|Gx|, |Gy| ≤ 1020, as [`sobel`] gives them).
///
/// The two outermost rows and columns are never edges: Sobel is zero on the one-pixel border,
/// so every pixel next to it would pass the comparison and the frame's second row would fill
/// with a run of spurious maxima, and the replicated border of the Gaussian bends edges there.
/// Reference generation continues the edges onto the border instead.
#[allow(clippy::too_many_arguments)]
pub fn suppress(
    mag: &[u16],
    gx: &[i16],
    gy: &[i16],
    w: usize,
    h: usize,
    low: u16,
    high: u16,
    classes: &mut Vec<u8>,
    dir: &mut Vec<u8>,
) {
    classes.clear();
    classes.resize(w * h, NOT_EDGE);
    dir.clear();
    dir.resize(w * h, 0);
    if w < 5 || h < 5 {
        return;
    }
    let low = low.max(1);
    #[cfg(target_arch = "x86_64")]
    let avx2 = std::arch::is_x86_feature_detected!("avx2");
    for y in 2..h - 2 {
        let row = y * w..(y + 1) * w;
        let rows = Rows {
            up: &mag[(y - 1) * w..y * w],
            mid: &mag[row.clone()],
            down: &mag[(y + 1) * w..(y + 2) * w],
            gx: &gx[row.clone()],
            gy: &gy[row.clone()],
        };
        let (cr, dr) = (&mut classes[row.clone()], &mut dir[row]);
        let mut x = 2;
        while x < w - 2 {
            // Most pixels are below `low`: skip them sixteen at a time (a max reduction, which
            // vectorizes). With AVX2 the others run sixteen at a time too.
            let n = (w - 2 - x).min(16);
            if rows.mid[x..x + n].iter().fold(0u16, |a, &m| a.max(m)) >= low {
                #[cfg(target_arch = "x86_64")]
                if avx2 && n == 16 {
                    // SAFETY: the CPU has AVX2 (checked above), and x − 1 .. x + 17 lies in
                    // the rows (x + 16 ≤ w − 2).
                    unsafe { nms_avx2::block(&rows, x, low, high, &mut cr[x..], &mut dr[x..]) };
                    x += n;
                    continue;
                }
                for x in x..x + n {
                    (dr[x], cr[x]) = rows.pixel(x, low, high);
                }
            }
            x += n;
        }
    }
}

/// One row of [`suppress`]'s input and the rows above and below it.
struct Rows<'a> {
    up: &'a [u16],
    mid: &'a [u16],
    down: &'a [u16],
    gx: &'a [i16],
    gy: &'a [i16],
}

impl Rows<'_> {
    /// Direction (0 below `low`) and class of the pixel in column `x`.
    #[inline]
    fn pixel(&self, x: usize, low: u16, high: u16) -> (u8, u8) {
        let m = self.mid[x];
        if m < low {
            return (0, NOT_EDGE);
        }
        let d = direction(self.gx[x] as i32, self.gy[x] as i32);
        let (dx, dy) = step(d);
        let along = |dx: i32, dy: i32| {
            let r = match dy {
                -1 => self.up,
                0 => self.mid,
                _ => self.down,
            };
            r[(x as isize + dx as isize) as usize]
        };
        let (ahead, behind) = (along(dx, dy), along(-dx, -dy));
        let class = if m >= ahead && m > behind {
            if m >= high { STRONG } else { WEAK }
        } else {
            NOT_EDGE
        };
        (d, class)
    }
}

/// [`suppress`] on sixteen pixels at a time, branch-free in AVX2 16-bit lanes.
#[cfg(target_arch = "x86_64")]
mod nms_avx2 {
    use super::Rows;
    use std::arch::x86_64::*;

    /// `a ≥ b`, unsigned, as a lane mask.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn ge(a: __m256i, b: __m256i) -> __m256i {
        _mm256_cmpeq_epi16(_mm256_max_epu16(a, b), a)
    }

    /// The lane mask of `ay t − ax² < k`, the products exact in 32 bits (`pmaddwd` on the
    /// pairs (ay, ax) × (t, −ax)), packed back to the inputs' 16-bit lane order.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn quadratic_below(ay: __m256i, ax: __m256i, t: __m256i, k: i32) -> __m256i {
        let nax = _mm256_sub_epi16(_mm256_setzero_si256(), ax);
        let (vlo, vhi) = (_mm256_unpacklo_epi16(ay, ax), _mm256_unpackhi_epi16(ay, ax));
        let (mlo, mhi) = (_mm256_unpacklo_epi16(t, nax), _mm256_unpackhi_epi16(t, nax));
        let k = _mm256_set1_epi32(k);
        let lo = _mm256_cmpgt_epi32(k, _mm256_madd_epi16(vlo, mlo));
        let hi = _mm256_cmpgt_epi32(k, _mm256_madd_epi16(vhi, mhi));
        _mm256_packs_epi32(lo, hi)
    }

    /// Directions and classes of pixels `x .. x + 16` of the row into `dirs[..16]` and
    /// `classes[..16]`, as [`Rows::pixel`] gives them.
    ///
    /// SAFETY: the CPU must have AVX2. (Columns `x − 1 .. x + 17` must lie in the rows and
    /// the outputs hold 16 bytes; both are checked.)
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn block(
        rows: &Rows,
        x: usize,
        low: u16,
        high: u16,
        classes: &mut [u8],
        dirs: &mut [u8],
    ) {
        assert!(x >= 1 && x + 17 <= rows.mid.len() && classes.len() >= 16 && dirs.len() >= 16);
        assert!(rows.up.len() == rows.mid.len() && rows.down.len() == rows.mid.len());
        assert!(rows.gx.len() == rows.mid.len() && rows.gy.len() == rows.mid.len());
        // SAFETY: every load reads 16 lanes from column x − 1, x or x + 1 of a row of the
        // checked length.
        let load = |r: &[u16], x: usize| unsafe {
            _mm256_loadu_si256(r.as_ptr().add(x) as *const __m256i)
        };
        let (m, right, left) = (
            load(rows.mid, x),
            load(rows.mid, x + 1),
            load(rows.mid, x - 1),
        );
        let (up, up_right, up_left) =
            (load(rows.up, x), load(rows.up, x + 1), load(rows.up, x - 1));
        let (down, down_right, down_left) = (
            load(rows.down, x),
            load(rows.down, x + 1),
            load(rows.down, x - 1),
        );
        // SAFETY: as above.
        let (gx, gy) = unsafe {
            (
                _mm256_loadu_si256(rows.gx.as_ptr().add(x) as *const __m256i),
                _mm256_loadu_si256(rows.gy.as_ptr().add(x) as *const __m256i),
            )
        };
        let zero = _mm256_setzero_si256();
        let (ax, ay) = (_mm256_abs_epi16(gx), _mm256_abs_epi16(gy));
        let two_ax = _mm256_add_epi16(ax, ax);
        // `direction`'s tests: (ay + ax)² ≤ 2 ax² ⇔ ay (ay + 2 ax) − ax² < 1, and
        // (ay − ax)² ≥ 2 ax² ⇔ ay (ay − 2 ax) − ax² ≥ 0, which implies ay ≥ ax.
        let horizontal = quadratic_below(ay, ax, _mm256_add_epi16(ay, two_ax), 1);
        let not_vertical = quadratic_below(ay, ax, _mm256_sub_epi16(ay, two_ax), 0);
        let (gxn, gyn) = (_mm256_cmpgt_epi16(zero, gx), _mm256_cmpgt_epi16(zero, gy));
        let (two, four) = (_mm256_set1_epi16(2), _mm256_set1_epi16(4));
        let four_gyn = _mm256_and_si256(four, gyn);
        // Diagonals 1, 3, 5, 7 by the signs; vertical 2 or 6; horizontal 0 or 4.
        let diagonal = _mm256_add_epi16(
            _mm256_add_epi16(_mm256_set1_epi16(1), four_gyn),
            _mm256_and_si256(two, _mm256_xor_si256(gxn, gyn)),
        );
        let d = _mm256_blendv_epi8(_mm256_add_epi16(two, four_gyn), diagonal, not_vertical);
        let d = _mm256_blendv_epi8(d, _mm256_and_si256(four, gxn), horizontal);
        // The neighbour along the direction's axis (`step`: 0 right, 1 up-right, 2 up,
        // 3 up-left) and the one opposite it; directions 4–7 swap the two.
        let axis = _mm256_and_si256(d, _mm256_set1_epi16(3));
        let is = |k: i16| _mm256_cmpeq_epi16(axis, _mm256_set1_epi16(k));
        let (a0, a1, a2, a3) = (is(0), is(1), is(2), is(3));
        let pick = |p0, p1, p2, p3| {
            _mm256_or_si256(
                _mm256_or_si256(_mm256_and_si256(a0, p0), _mm256_and_si256(a1, p1)),
                _mm256_or_si256(_mm256_and_si256(a2, p2), _mm256_and_si256(a3, p3)),
            )
        };
        let plus = pick(right, up_right, up, up_left);
        let minus = pick(left, down_left, down, down_right);
        let flip = _mm256_cmpeq_epi16(_mm256_and_si256(d, four), four);
        let ahead = _mm256_blendv_epi8(plus, minus, flip);
        let behind = _mm256_blendv_epi8(minus, plus, flip);
        let above = ge(m, _mm256_set1_epi16(low as i16));
        let strong = ge(m, _mm256_set1_epi16(high as i16));
        let keep = _mm256_andnot_si256(ge(behind, m), _mm256_and_si256(above, ge(m, ahead)));
        let one = _mm256_set1_epi16(1);
        let class = _mm256_add_epi16(
            _mm256_and_si256(keep, one),
            _mm256_and_si256(_mm256_and_si256(keep, strong), one),
        );
        let dir = _mm256_and_si256(above, d);
        let bytes = |v: __m256i| {
            _mm_packus_epi16(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1))
        };
        // SAFETY: both outputs hold 16 bytes (checked above).
        unsafe {
            _mm_storeu_si128(classes.as_mut_ptr() as *mut __m128i, bytes(class));
            _mm_storeu_si128(dirs.as_mut_ptr() as *mut __m128i, bytes(dir));
        }
    }
}

multiversion! {
/// Hysteresis (§12.2.6): strong pixels and the weak pixels 8-connected to them become edges
/// (1); everything else 0. `stack` is scratch. Classes are zero within two pixels of the
/// border (see [`suppress`]), so neighbours need no bounds checks.
pub fn hysteresis(classes: &[u8], w: usize, h: usize, edges: &mut Vec<u8>, stack: &mut Vec<u32>) {
    edges.clear();
    edges.resize(w * h, 0);
    stack.clear();
    if w < 5 || h < 5 {
        return;
    }
    let n8 = neighbours(w);
    // Skip words of eight pixels without a strong one (classes are 0, 1 or 2: bit 1 is strong).
    const STRONG_BITS: u64 = 0x0202_0202_0202_0202;
    for (block, chunk) in classes.chunks(8).enumerate() {
        let word = match <[u8; 8]>::try_from(chunk) {
            Ok(b) => u64::from_ne_bytes(b),
            Err(_) => chunk.iter().fold(0u64, |a, &c| a | c as u64),
        };
        if word & STRONG_BITS == 0 {
            continue;
        }
        for (k, &c) in chunk.iter().enumerate() {
            let i = block * 8 + k;
            if c != STRONG || edges[i] != 0 {
                continue;
            }
            edges[i] = 1;
            stack.push(i as u32);
            while let Some(j) = stack.pop() {
                for o in n8 {
                    // Most neighbours of an edge are no candidates (suppression thins edges to
                    // one pixel): test the class first.
                    let k = (j as isize + o) as usize;
                    if classes[k] != NOT_EDGE && edges[k] == 0 {
                        edges[k] = 1;
                        stack.push(k as u32);
                    }
                }
            }
        }
    }
}
}

/// Pixel-index offsets of the 8 neighbours in a frame `w` wide.
pub fn neighbours(w: usize) -> [isize; 8] {
    let w = w as isize;
    [-w - 1, -w, -w + 1, -1, 1, w - 1, w, w + 1]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// The suppression's sixteen-lane path gives the per-pixel path's directions and
        /// classes, on gradients of every direction and magnitudes with plateaus (few distinct
        /// values) or without.
        #[test]
        fn vector_suppression_matches_the_pixel_path(
            w in 5usize..60, h in 5usize..9, seed in any::<u64>(), levels in 2u16..2041,
            low in 0u16..300, span in 0u16..600,
        ) {
            let mut x = seed | 1;
            let mut next = || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            let n = w * h;
            let mag: Vec<u16> = (0..n).map(|_| (next() % levels as u64) as u16).collect();
            let gx: Vec<i16> = (0..n).map(|_| (next() % 2041) as i16 - 1020).collect();
            let gy: Vec<i16> = (0..n).map(|_| (next() % 2041) as i16 - 1020).collect();
            let high = low.saturating_add(span);
            let (mut classes, mut dir) = (Vec::new(), Vec::new());
            suppress(&mag, &gx, &gy, w, h, low, high, &mut classes, &mut dir);
            for y in 0..h {
                for x in 0..w {
                    let i = y * w + x;
                    let expected = if (2..h - 2).contains(&y) && (2..w - 2).contains(&x) {
                        let rows = Rows {
                            up: &mag[i - x - w..i - x],
                            mid: &mag[i - x..i - x + w],
                            down: &mag[i - x + w..i - x + 2 * w],
                            gx: &gx[i - x..i - x + w],
                            gy: &gy[i - x..i - x + w],
                        };
                        rows.pixel(x, low.max(1), high)
                    } else {
                        (0, NOT_EDGE)
                    };
                    prop_assert_eq!((dir[i], classes[i]), expected, "pixel ({}, {})", x, y);
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// The red channel's fast path gives the scalar path's bytes, with and without
        /// downsampling, on frames of any size (odd widths and heights, rows shorter than one
        /// 16-pixel step).
        #[test]
        fn red_extraction_matches_the_scalar_path(
            w in 1usize..70, h in 1usize..9, seed in any::<u64>(), downsample in any::<bool>()
        ) {
            let mut x = seed | 1;
            let rgb: Vec<u8> = (0..3 * w * h)
                .map(|_| {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    x as u8
                })
                .collect();
            let (mut fast, mut slow) = (Vec::new(), Vec::new());
            let b = extract_with(&rgb, w, h, downsample, &mut slow, |p| p[0] as u32);
            let a = extract(&rgb, w, h, Channel::Red, downsample, &mut fast);
            prop_assert_eq!(a, b);
            prop_assert_eq!(&fast, &slow);
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("ssse3") {
                // SAFETY: SSSE3 is present and `rgb` holds the frame.
                let a = unsafe { red_ssse3::extract(&rgb, w, h, downsample, &mut fast) };
                prop_assert_eq!(a, b);
                prop_assert_eq!(&fast, &slow);
            }
        }
    }
}
