//! Sine and cosine without the C library: a Cody–Waite reduction and fdlibm's polynomials,
//! free of branches and calls, for any number of values side by side (the simulator's legs in
//! vector lanes, the gait's few angles a tick). The C library's `sincos` (glibc's) saves and
//! restores the rounding mode around its work, which costs more than these polynomials.

/// Sine and cosine of each lane, within 2 ε · max(|value|, ¼) of the C library's (an
/// absolute bound: near a zero of sine or cosine away from the origin the relative error
/// grows, the reduction keeping π/2 to 2⁻⁸⁶ only), tested over ±20 rad; joint angles are
/// within a turn. The reduction is to [−π/4, π/4] by the nearest multiple k of π/2
/// (Cody–Waite: π/2 in two parts, the first with 33 significant bits so that k times it is
/// exact), fdlibm's minimax polynomials for sine and cosine there, and the quadrant k mod 4
/// applied by swapping and sign bits. Free of branches and calls, so the lanes are computed
/// side by side where the C library's `sincos` takes them one at a time.
#[allow(clippy::needless_range_loop)] // three arrays indexed together
#[inline(always)]
pub fn sin_cos<const W: usize>(x: &[f64; W]) -> ([f64; W], [f64; W]) {
    // 1.5 · 2⁵²: adding it rounds to an integer, which its low mantissa bits then hold.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    const PIO2_HI: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
    const PIO2_LO: f64 = 6.077_100_506_506_192e-11; // π/2 − PIO2_HI
    const S: [f64; 6] = [
        -1.666_666_666_666_663_2e-1,
        8.333_333_333_322_49e-3,
        -1.984_126_982_985_795e-4,
        2.755_731_370_707_006_8e-6,
        -2.505_076_025_340_686_3e-8,
        1.589_690_995_211_55e-10,
    ];
    #[allow(clippy::excessive_precision)] // fdlibm's digits, as it prints them
    const C: [f64; 6] = [
        4.166_666_666_666_660_2e-2,
        -1.388_888_888_887_411e-3,
        2.480_158_728_947_673e-5,
        -2.755_731_435_139_066_3e-7,
        2.087_572_321_298_175e-9,
        -1.135_964_755_778_819_5e-11,
    ];
    let mut sin = [0.0; W];
    let mut cos = [0.0; W];
    for i in 0..W {
        let x = x[i];
        let t = x * std::f64::consts::FRAC_2_PI + ROUND;
        let k = t - ROUND;
        let quadrant = t.to_bits();
        let r = (x - k * PIO2_HI) - k * PIO2_LO;
        let z = r * r;
        let ps = S[1] + z * (S[2] + z * (S[3] + z * (S[4] + z * S[5])));
        let s = r + z * r * (S[0] + z * ps);
        let pc = z * (C[0] + z * (C[1] + z * (C[2] + z * (C[3] + z * (C[4] + z * C[5])))));
        let c = 1.0 - (0.5 * z - z * pc);
        // x = r + k π/2: odd k swaps sine and cosine; the signs follow k mod 4.
        let swap = (quadrant & 1).wrapping_neg();
        let (s, c) = (s.to_bits(), c.to_bits());
        let (a, b) = ((s & !swap) | (c & swap), (c & !swap) | (s & swap));
        sin[i] = f64::from_bits(a ^ ((quadrant & 2) << 62));
        cos[i] = f64::from_bits(b ^ ((quadrant.wrapping_add(1) & 2) << 62));
    }
    (sin, cos)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(0.25)
    }

    proptest! {
        /// Against the C library's over joint angles and beyond, six lanes at once, and one
        /// value alone giving the same bits as in a lane.
        #[test]
        fn sin_cos_matches_the_c_library(x in prop::array::uniform6(-20.0f64..20.0)) {
            let (s, c) = sin_cos(&x);
            for (i, xi) in x.iter().enumerate() {
                let (rs, rc) = xi.sin_cos();
                prop_assert!(close(s[i], rs), "sin {}: {} vs {}", xi, s[i], rs);
                prop_assert!(close(c[i], rc), "cos {}: {} vs {}", xi, c[i], rc);
            }
            let ([s0], [c0]) = sin_cos(&[x[0]]);
            prop_assert_eq!((s0.to_bits(), c0.to_bits()), (s[0].to_bits(), c[0].to_bits()));
        }
    }

    /// Each quadrant and its boundaries, both signs.
    #[test]
    fn sin_cos_in_every_quadrant() {
        use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};
        for k in -8..=8 {
            let base = k as f64 * FRAC_PI_4;
            let x = [
                base,
                base + 1e-9,
                base - 1e-9,
                base + 0.3,
                base - 0.3,
                -base,
            ];
            let (s, c) = sin_cos(&x);
            for (i, xi) in x.iter().enumerate() {
                let (rs, rc) = xi.sin_cos();
                assert!(close(s[i], rs), "sin {xi}: {} vs {rs}", s[i]);
                assert!(close(c[i], rc), "cos {xi}: {} vs {rc}", c[i]);
            }
        }
        let (s, c) = sin_cos(&[0.0, FRAC_PI_2]);
        assert_eq!((s[0], c[0]), (0.0, 1.0));
        assert_eq!(s[1], 1.0);
    }
}
