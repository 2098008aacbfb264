//! The six legs' inverse kinematics side by side: the closed form of [`LegModel::ik_leg`] for
//! its first candidate (foot outside the coxa axis, knee up — the walking workspace), computed
//! for all six feet at once in SIMD lanes, with the arctangents in the lanes too (Cephes' rational
//! approximation, within 2ε · max(|θ|, ¼) of the C library's) instead of one libm call per angle.
//!
//! The lanes are two legs wide with x86-64's baseline (SSE2, `wide`'s `f64x2`): three pairs.
//! Code built for AVX2 (`#[target_feature(enable = "avx2")]`) can run four legs and then two
//! in 256- and 128-bit AVX registers instead ([`SixLegs::solve_avx2`]). Every lane's operations
//! are the same either way, so are the bits.
//!
//! A leg whose first candidate is not a solution (out of reach, too close, outside a joint
//! limit, an angle needing a turn's wrap) is left to the scalar search, which also names what
//! is wrong; so where both succeed they return the same solution, to rounding.

use std::f64::consts::PI;
use std::ops::{Add, Div, Mul, Sub};

use nalgebra::Vector3;
use wide::f64x2;

use crate::leg::LegAngles;
use crate::model::{LIMIT_TOLERANCE_RAD, LegModel};

/// The lane operations the closed form needs. Comparisons give masks (every bit of a lane set
/// or clear) in the same type.
trait Simd:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self>
{
    /// Lanes.
    const N: usize;
    /// The lanes as numbers.
    type Arr: Copy;
    fn load(a: &Self::Arr) -> Self;
    fn gather(f: impl Fn(usize) -> f64) -> Self;
    fn store(self, out: &mut [f64; 4]);
    fn splat(v: f64) -> Self;
    /// The sign bit flipped.
    fn neg(self) -> Self;
    /// The sign bit cleared.
    fn abs(self) -> Self;
    fn sqrt(self) -> Self;
    /// `self > o ? self : o` (`o` is never NaN here).
    fn max(self, o: Self) -> Self;
    /// `self < o ? self : o` (`o` is never NaN here).
    fn min(self, o: Self) -> Self;
    fn gt(self, o: Self) -> Self;
    fn ge(self, o: Self) -> Self;
    fn lt(self, o: Self) -> Self;
    fn le(self, o: Self) -> Self;
    fn eq(self, o: Self) -> Self;
    fn finite(self) -> Self;
    /// Bitwise and (of masks, or of a mask and a number).
    fn and(self, o: Self) -> Self;
    /// `a` where the mask `self` is set, `b` elsewhere.
    fn select(self, a: Self, b: Self) -> Self;
    /// `a` where `self`'s sign bit is set (−0.0 included), `b` elsewhere.
    fn select_sign(self, a: Self, b: Self) -> Self;
    /// A bit per lane: set where the mask is.
    fn bitmask(self) -> u32;
}

impl Simd for f64x2 {
    const N: usize = 2;
    type Arr = [f64; 2];
    #[inline(always)]
    fn load(a: &[f64; 2]) -> Self {
        f64x2::from(*a)
    }
    #[inline(always)]
    fn gather(f: impl Fn(usize) -> f64) -> Self {
        f64x2::from([f(0), f(1)])
    }
    #[inline(always)]
    fn store(self, out: &mut [f64; 4]) {
        out[..2].copy_from_slice(&self.to_array());
    }
    #[inline(always)]
    fn splat(v: f64) -> Self {
        f64x2::splat(v)
    }
    #[inline(always)]
    fn neg(self) -> Self {
        -self
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64x2::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        f64x2::sqrt(self)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        f64x2::max(self, o)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        f64x2::min(self, o)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Self {
        self.simd_gt(o)
    }
    #[inline(always)]
    fn ge(self, o: Self) -> Self {
        self.simd_ge(o)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Self {
        self.simd_lt(o)
    }
    #[inline(always)]
    fn le(self, o: Self) -> Self {
        self.simd_le(o)
    }
    #[inline(always)]
    fn eq(self, o: Self) -> Self {
        self.simd_eq(o)
    }
    #[inline(always)]
    fn finite(self) -> Self {
        self.is_finite()
    }
    #[inline(always)]
    fn and(self, o: Self) -> Self {
        self & o
    }
    #[inline(always)]
    fn select(self, a: Self, b: Self) -> Self {
        f64x2::select(self, a, b)
    }
    #[inline(always)]
    fn select_sign(self, a: Self, b: Self) -> Self {
        self.is_sign_negative().select(a, b)
    }
    #[inline(always)]
    fn bitmask(self) -> u32 {
        self.to_bitmask()
    }
}

/// AVX lanes for code built for AVX2: four legs in a 256-bit register, two in a 128-bit one,
/// each operation one instruction or two with a constant (selections by `vblendvpd`, which
/// reads a lane's sign bit).
#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Sub};

    use super::Simd;

    /// Four lanes. Every operation is safe only where the CPU has AVX2: the types are private
    /// to this module, made only by `SixLegs::solve_avx2` and `SixLegs::solve_one_avx2`
    /// (`unsafe`, with that condition) and by a test after checking the CPU. (They are fast in
    /// a caller built for AVX2, where each operation inlines to an instruction or two.)
    #[derive(Clone, Copy)]
    pub(super) struct F4(__m256d);
    /// Two lanes, under the same condition.
    #[derive(Clone, Copy)]
    pub(super) struct F2(__m128d);

    /// The operations of `$t` by its intrinsics (the `_mm256_…` or `_mm_…` family).
    macro_rules! lanes {
        ($t:ident, $n:literal, $arr:ty,
         $add:ident, $sub:ident, $mul:ident, $div:ident, $loadu:ident, $storeu:ident,
         $set1:ident, $xor:ident, $and:ident, $sqrt:ident, $max:ident, $min:ident, $cmp:ident,
         $blendv:ident, $movemask:ident) => {
            impl Add for $t {
                type Output = $t;
                #[inline(always)]
                fn add(self, o: $t) -> $t {
                    // SAFETY (here and below): see the type's documentation.
                    $t(unsafe { $add(self.0, o.0) })
                }
            }
            impl Sub for $t {
                type Output = $t;
                #[inline(always)]
                fn sub(self, o: $t) -> $t {
                    $t(unsafe { $sub(self.0, o.0) })
                }
            }
            impl Mul for $t {
                type Output = $t;
                #[inline(always)]
                fn mul(self, o: $t) -> $t {
                    $t(unsafe { $mul(self.0, o.0) })
                }
            }
            impl Div for $t {
                type Output = $t;
                #[inline(always)]
                fn div(self, o: $t) -> $t {
                    $t(unsafe { $div(self.0, o.0) })
                }
            }
            impl $t {
                #[inline(always)]
                fn cmp<const P: i32>(self, o: $t) -> $t {
                    $t(unsafe { $cmp::<P>(self.0, o.0) })
                }
            }
            impl Simd for $t {
                const N: usize = $n;
                type Arr = $arr;
                #[inline(always)]
                fn load(a: &$arr) -> Self {
                    $t(unsafe { $loadu(a.as_ptr()) })
                }
                #[inline(always)]
                fn gather(f: impl Fn(usize) -> f64) -> Self {
                    Self::load(&std::array::from_fn(f))
                }
                #[inline(always)]
                fn store(self, out: &mut [f64; 4]) {
                    unsafe { $storeu(out.as_mut_ptr(), self.0) }
                }
                #[inline(always)]
                fn splat(v: f64) -> Self {
                    $t(unsafe { $set1(v) })
                }
                #[inline(always)]
                fn neg(self) -> Self {
                    $t(unsafe { $xor(self.0, $set1(-0.0)) })
                }
                #[inline(always)]
                fn abs(self) -> Self {
                    $t(unsafe { $and(self.0, $set1(f64::from_bits(i64::MAX as u64))) })
                }
                #[inline(always)]
                fn sqrt(self) -> Self {
                    $t(unsafe { $sqrt(self.0) })
                }
                #[inline(always)]
                fn max(self, o: Self) -> Self {
                    $t(unsafe { $max(self.0, o.0) })
                }
                #[inline(always)]
                fn min(self, o: Self) -> Self {
                    $t(unsafe { $min(self.0, o.0) })
                }
                #[inline(always)]
                fn gt(self, o: Self) -> Self {
                    self.cmp::<_CMP_GT_OQ>(o)
                }
                #[inline(always)]
                fn ge(self, o: Self) -> Self {
                    self.cmp::<_CMP_GE_OQ>(o)
                }
                #[inline(always)]
                fn lt(self, o: Self) -> Self {
                    self.cmp::<_CMP_LT_OQ>(o)
                }
                #[inline(always)]
                fn le(self, o: Self) -> Self {
                    self.cmp::<_CMP_LE_OQ>(o)
                }
                #[inline(always)]
                fn eq(self, o: Self) -> Self {
                    self.cmp::<_CMP_EQ_OQ>(o)
                }
                #[inline(always)]
                fn finite(self) -> Self {
                    self.abs().lt(Self::splat(f64::INFINITY))
                }
                #[inline(always)]
                fn and(self, o: Self) -> Self {
                    $t(unsafe { $and(self.0, o.0) })
                }
                #[inline(always)]
                fn select(self, a: Self, b: Self) -> Self {
                    $t(unsafe { $blendv(b.0, a.0, self.0) })
                }
                #[inline(always)]
                fn select_sign(self, a: Self, b: Self) -> Self {
                    $t(unsafe { $blendv(b.0, a.0, self.0) })
                }
                #[inline(always)]
                fn bitmask(self) -> u32 {
                    (unsafe { $movemask(self.0) }) as u32
                }
            }
        };
    }
    lanes!(
        F4,
        4,
        [f64; 4],
        _mm256_add_pd,
        _mm256_sub_pd,
        _mm256_mul_pd,
        _mm256_div_pd,
        _mm256_loadu_pd,
        _mm256_storeu_pd,
        _mm256_set1_pd,
        _mm256_xor_pd,
        _mm256_and_pd,
        _mm256_sqrt_pd,
        _mm256_max_pd,
        _mm256_min_pd,
        _mm256_cmp_pd,
        _mm256_blendv_pd,
        _mm256_movemask_pd
    );
    lanes!(
        F2,
        2,
        [f64; 2],
        _mm_add_pd,
        _mm_sub_pd,
        _mm_mul_pd,
        _mm_div_pd,
        _mm_loadu_pd,
        _mm_storeu_pd,
        _mm_set1_pd,
        _mm_xor_pd,
        _mm_and_pd,
        _mm_sqrt_pd,
        _mm_max_pd,
        _mm_min_pd,
        _mm_cmp_pd,
        _mm_blendv_pd,
        _mm_movemask_pd
    );
}

/// `atan2(y, x)` lane by lane, within 2ε · max(|θ|, ¼) of the C library's: Cephes' rational
/// approximation of the arctangent on [0, 0.66] after reducing to the first octant, as `wide`'s
/// `atan2` (after Agner Fog's vector class library), but with the octant's ratio and the
/// upper range's `(t − 1)/(t + 1)` formed as one division (of `min − max` and `min + max`,
/// exact differences) instead of two, and no infinities handled (the callers' lanes with a
/// non-finite input are discarded).
#[inline(always)]
fn atan2<V: Simd>(y: V, x: V) -> V {
    // Cephes' coefficients as published (more digits than a double holds).
    #[allow(clippy::excessive_precision)]
    const P: [f64; 5] = [
        -6.485021904942025371773E1,
        -1.228866684490136173410E2,
        -7.500855792314704667340E1,
        -1.615753718733365076637E1,
        -8.750608600031904122785E-1,
    ];
    #[allow(clippy::excessive_precision)]
    const Q: [f64; 5] = [
        1.945506571482613964425E2,
        4.853903996359136964868E2,
        4.328810604912902668951E2,
        1.650270098316988542046E2,
        2.485846490142306297962E1,
    ];
    let v = V::splat;
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.gt(ax);
    let (lo, hi) = (swap.select(ax, ay), swap.select(ay, ax));
    // t = lo / hi ∈ [0, 1]; above 0.66, atan t = π/4 + atan((t − 1)/(t + 1)).
    let upper = lo.ge(hi * v(0.66));
    let z = upper.select(lo - hi, lo) / upper.select(lo + hi, hi);
    let zz = z * z;
    let (z2, z4) = (zz * zz, (zz * zz) * (zz * zz));
    // P(zz) and the monic Q(zz), split for shorter dependency chains (as `wide` evaluates them).
    let p = (v(P[3]) * zz + v(P[2])) * z2 + (v(P[1]) * zz + v(P[0])) + v(P[4]) * z4;
    let q = z2 * (zz * v(Q[3]) + v(Q[2])) + (z4 * (v(Q[4]) + zz) + (zz * v(Q[1]) + v(Q[0])));
    let mut r = (p / q) * (z * zz) + z;
    r = r + upper.and(v(
        std::f64::consts::FRAC_PI_4 + 6.123_233_995_736_766E-17 * 0.5
    ));
    r = swap.select(v(std::f64::consts::FRAC_PI_2) - r, r);
    r = hi.eq(v(0.0)).select(v(0.0), r);
    r = x.select_sign(v(PI) - r, r);
    y.select_sign(r.neg(), r)
}

/// The constants of a group of legs (two: `[f64; 2]`, four: `[f64; 4]`) as the lanes use them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Group<A> {
    /// Leg frame {0} ← body: the mount's rotation transposed, and its origin.
    rot_t: [[A; 3]; 3],
    origin: [A; 3],
    planar: Planar<A>,
}

/// What the closed form needs of a group of legs: the leg plane's side offset, the femur's a,
/// the coxa's d, the tibia's a, the foot offset, and the joints' offsets and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Planar<A> {
    side: A,
    femur_a: A,
    coxa_d: A,
    l2: A,
    l3: A,
    theta_offset: [A; 3],
    lo: [A; 3],
    hi: [A; 3],
}

/// A value of each leg, side by side.
#[inline(always)]
fn by_leg<const W: usize>(legs: &[&LegModel; W], f: impl Fn(&LegModel) -> f64) -> [f64; W] {
    std::array::from_fn(|i| f(legs[i]))
}

impl<const W: usize> Planar<[f64; W]> {
    #[inline(always)]
    fn of(legs: &[&LegModel; W]) -> Self {
        let joint = |f: fn(&LegModel, usize) -> f64| -> [[f64; W]; 3] {
            std::array::from_fn(|j| by_leg(legs, |l| f(l, j)))
        };
        Planar {
            side: by_leg(legs, |l| l.links[2].d - l.links[1].d),
            femur_a: by_leg(legs, |l| l.links[1].a),
            coxa_d: by_leg(legs, |l| l.links[0].d),
            l2: by_leg(legs, |l| l.links[2].a),
            l3: by_leg(legs, |l| l.foot_offset),
            theta_offset: joint(|l, j| l.links[j].theta_offset),
            lo: joint(|l, j| l.links[j].limits.0),
            hi: joint(|l, j| l.links[j].limits.1),
        }
    }
}

impl<const W: usize> Group<[f64; W]> {
    fn of(legs: [&LegModel; W]) -> Self {
        Group {
            rot_t: std::array::from_fn(|r| {
                std::array::from_fn(|c| by_leg(&legs, |l| l.mount.rotation.matrix()[(c, r)]))
            }),
            origin: std::array::from_fn(|r| by_leg(&legs, |l| l.mount.translation.vector[r])),
            planar: Planar::of(&legs),
        }
    }
}

/// The group's first candidates for feet at (x, y, z) in their leg frames {0}: the angles by
/// joint, and a bit per leg that is set where they are a solution within the joint limits
/// (clamped onto a limit within [`LIMIT_TOLERANCE_RAD`], as [`LegModel::check_limits`] does).
#[inline(always)]
fn solve_planar<V: Simd>(c: &Planar<V::Arr>, x: V, y: V, z: V) -> (u32, [V; 3]) {
    let v = V::splat;
    let (one, zero) = (v(1.0), v(0.0));
    let e = V::load(&c.side);
    let r2 = x * x + y * y;
    let mut ok = r2
        .sqrt()
        .ge(e.abs() * v(1.0 - 1e-12))
        .and((x + y + z).finite());
    let rho = (r2 - e * e).max(zero).sqrt();
    let th1 = atan2(y * rho - x * e, x * rho + y * e);
    let (u, w) = (rho - V::load(&c.femur_a), z - V::load(&c.coxa_d));
    let (l2, l3) = (V::load(&c.l2), V::load(&c.l3));
    let ci = (u * u + w * w - l2 * l2 - l3 * l3) / (v(2.0) * l2 * l3);
    // Within rounding of full extension or full fold.
    let snap = ci.abs().gt(one).and(ci.abs().lt(v(1.0 + 1e-12)));
    let cos = snap.select(ci.gt(zero).select(one, one.neg()), ci);
    ok = ok.and(cos.abs().le(one));
    // θ3 = acos c = atan2(sin, c), the sine as √((1 − c)(1 + c)), exact near the ends;
    // the knee-up candidate has κ = −θ3 and θ2 = atan2(w b − u a, u b + w a).
    let sin = ((one - cos) * (one + cos)).max(zero).sqrt();
    let th3 = atan2(sin, cos);
    let (a, b) = ((l3 * sin).neg(), l2 + l3 * cos);
    let th2 = atan2(w * b - u * a, u * b + w * a);
    let q = [
        limit(c, 0, th1, &mut ok),
        limit(c, 1, th2, &mut ok),
        limit(c, 2, th3, &mut ok),
    ];
    (ok.bitmask(), q)
}

/// Joint `j`'s angle from `th`, clamped onto its limits, and `ok` cleared where it is outside
/// them by more than [`LIMIT_TOLERANCE_RAD`] or outside (−π, π] (which would need the scalar
/// search's wrap).
#[inline(always)]
fn limit<V: Simd>(c: &Planar<V::Arr>, j: usize, th: V, ok: &mut V) -> V {
    let v = V::splat;
    let tol = v(LIMIT_TOLERANCE_RAD);
    let angle = th - V::load(&c.theta_offset[j]);
    let (lo, hi) = (V::load(&c.lo[j]), V::load(&c.hi[j]));
    *ok = ok
        .and(angle.gt(v(-PI)))
        .and(angle.le(v(PI)))
        .and(angle.ge(lo - tol))
        .and(angle.le(hi + tol));
    angle.max(lo).min(hi)
}

/// The legs' frames {0} ← body for the foot targets `x`, `y`, `z` (body frame): `Rᵀ (p − t)`,
/// in the order of [`LegModel::to_leg_frame`].
#[inline(always)]
fn to_leg_frames<V: Simd>(g: &Group<V::Arr>, x: V, y: V, z: V) -> [V; 3] {
    let d = [
        x - V::load(&g.origin[0]),
        y - V::load(&g.origin[1]),
        z - V::load(&g.origin[2]),
    ];
    let turn = |r: usize| {
        let m = &g.rot_t[r];
        V::load(&m[0]) * d[0] + V::load(&m[1]) * d[1] + V::load(&m[2]) * d[2]
    };
    [turn(0), turn(1), turn(2)]
}

/// The first candidates of the legs `s .. s + V::N` of group `g` for foot targets in the body
/// frame, into `out[s ..]`.
#[inline(always)]
fn solve_group<V: Simd>(
    g: &Group<V::Arr>,
    s: usize,
    targets: &[Vector3<f64>; 6],
    out: &mut [Option<LegAngles>; 6],
) {
    let part = |r: usize| V::gather(|i| targets[s + i][r]);
    let [x, y, z] = to_leg_frames(g, part(0), part(1), part(2));
    let (mask, q) = solve_planar(&g.planar, x, y, z);
    let mut lanes = [[0.0; 4]; 3];
    for j in 0..3 {
        q[j].store(&mut lanes[j]);
    }
    for l in 0..V::N {
        out[s + l] = (mask >> l & 1 == 1).then(|| [lanes[0][l], lanes[1][l], lanes[2][l]]);
    }
}

/// One leg's first candidate for a foot at `p` in its leg frame {0}, the same arithmetic (and
/// bits) as the six legs': `None` where the leg needs the full search.
pub(crate) fn first_candidate(leg: &LegModel, p: &Vector3<f64>) -> Option<LegAngles> {
    let s = f64x2::splat;
    let (mask, q) = solve_planar(&Planar::of(&[leg, leg]), s(p.x), s(p.y), s(p.z));
    (mask & 1 == 1).then(|| q.map(|q| q.to_array()[0]))
}

/// The six legs' constants for [`SixLegs::solve`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SixLegs {
    /// Legs (0, 1), (2, 3), (4, 5).
    pairs: [Group<[f64; 2]>; 3],
    /// Legs 0 to 3, for AVX.
    #[cfg(target_arch = "x86_64")]
    quad: Group<[f64; 4]>,
}

impl SixLegs {
    pub fn new(legs: &[LegModel; 6]) -> Self {
        Self {
            pairs: std::array::from_fn(|k| Group::of([&legs[2 * k], &legs[2 * k + 1]])),
            #[cfg(target_arch = "x86_64")]
            quad: Group::of([&legs[0], &legs[1], &legs[2], &legs[3]]),
        }
    }

    /// The first candidate of each leg for foot targets in the body frame: `Some` where it is
    /// a solution within the joint limits, `None` where the leg needs the full search. Where
    /// the CPU has AVX2 the AVX lanes run ([`SixLegs::solve_avx2`]): the same bits.
    pub fn solve(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.solve_avx2_build(targets) };
        }
        self.solve_inline(targets)
    }

    /// [`SixLegs::solve_avx2`] in a function built for AVX2 (a caller without the feature
    /// calls it through `unsafe`, having checked the CPU).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2_build(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        // SAFETY: this function runs only where the CPU has AVX2 (its feature).
        unsafe { self.solve_avx2(targets) }
    }

    /// [`SixLegs::solve`] in the baseline lanes, inlined into its caller.
    #[inline(always)]
    pub fn solve_inline(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        let mut out = [None; 6];
        for (k, g) in self.pairs.iter().enumerate() {
            solve_group::<f64x2>(g, 2 * k, targets, &mut out);
        }
        out
    }

    /// [`SixLegs::solve`] in AVX lanes (legs 0–3 in 256 bits, 4–5 in 128), inlined into its
    /// caller.
    ///
    /// # Safety
    /// The CPU has AVX2 (`is_x86_feature_detected!("avx2")`). In a caller built for it
    /// (`#[target_feature(enable = "avx2")]`) each lane operation inlines to an instruction or
    /// two; elsewhere they stay calls (correct, but slow).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub unsafe fn solve_avx2(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        let mut out = [None; 6];
        solve_group::<avx::F4>(&self.quad, 0, targets, &mut out);
        solve_group::<avx::F2>(&self.pairs[2], 4, targets, &mut out);
        out
    }

    /// Leg `leg`'s first candidate for a foot target in the body frame: its lane of its pair
    /// (the same bits as in all six), inlined into its caller.
    #[inline(always)]
    pub fn solve_one(&self, leg: usize, target: &Vector3<f64>) -> Option<LegAngles> {
        one::<f64x2>(&self.pairs[leg / 2], leg % 2, target)
    }

    /// [`SixLegs::solve_one`] in AVX lanes.
    ///
    /// # Safety
    /// As for [`SixLegs::solve_avx2`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    pub unsafe fn solve_one_avx2(&self, leg: usize, target: &Vector3<f64>) -> Option<LegAngles> {
        one::<avx::F2>(&self.pairs[leg / 2], leg % 2, target)
    }
}

/// Lane `l` of pair `g`'s first candidates, for the foot `target` (in both lanes).
#[inline(always)]
fn one<V: Simd<Arr = [f64; 2]>>(
    g: &Group<[f64; 2]>,
    l: usize,
    target: &Vector3<f64>,
) -> Option<LegAngles> {
    let s = V::splat;
    let [x, y, z] = to_leg_frames(g, s(target.x), s(target.y), s(target.z));
    let (mask, q) = solve_planar(&g.planar, x, y, z);
    let mut lanes = [[0.0; 4]; 3];
    for j in 0..3 {
        q[j].store(&mut lanes[j]);
    }
    (mask >> l & 1 == 1).then(|| [lanes[0][l], lanes[1][l], lanes[2][l]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Robot;
    use proptest::prelude::*;

    proptest! {
        /// The lanes' arctangent against the C library's, at random angles in every quadrant
        /// (the axes and the octant edges are the next test's).
        #[test]
        fn atan2_matches_the_c_library(
            r in prop::array::uniform2(1e-3f64..10.0),
            angle in prop::array::uniform2(-4.0f64..4.0),
        ) {
            let (y, x) = (
                [r[0] * angle[0].sin(), r[1] * angle[1].sin()],
                [r[0] * angle[0].cos(), r[1] * angle[1].cos()],
            );
            let got = atan2(f64x2::from(y), f64x2::from(x)).to_array();
            for l in 0..2 {
                let want = y[l].atan2(x[l]);
                prop_assert!((got[l] - want).abs() <= 2.0 * f64::EPSILON * want.abs().max(0.25),
                    "atan2({}, {}): {} vs {}", y[l], x[l], got[l], want);
            }
        }
    }

    /// Pseudo-random numbers in [lo, hi) (xorshift), for the AVX tests.
    #[cfg(target_arch = "x86_64")]
    fn uniform(seed: &mut u64, lo: f64, hi: f64) -> f64 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        lo + (*seed >> 11) as f64 / (1u64 << 53) as f64 * (hi - lo)
    }

    /// The AVX lanes' arctangent, four and two lanes wide, gives the baseline lanes' bits: at
    /// every pair of the axes' and octant edges' values (±0, ±1, ±0.66, a subnormal-free tiny
    /// value, ±∞ excluded: the callers discard them) and at random points in every quadrant.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_arctangent_gives_the_baseline_bits() {
        #[target_feature(enable = "avx2")]
        fn wide(y: [f64; 4], x: [f64; 4]) -> ([f64; 4], [f64; 4]) {
            let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
            atan2(avx::F4::load(&y), avx::F4::load(&x)).store(&mut a);
            let two = atan2(avx::F2::load(&[y[0], y[1]]), avx::F2::load(&[x[0], x[1]]));
            two.store(&mut b);
            (a, b)
        }
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let edges = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.66,
            -0.66,
            1e-300,
            3.0,
            -2.0,
            0.659_999_999_999_999_9,
        ];
        let mut pairs: Vec<(f64, f64)> = edges
            .iter()
            .flat_map(|&y| edges.iter().map(move |&x| (y, x)))
            .collect();
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..4000 {
            pairs.push((uniform(&mut seed, -4.0, 4.0), uniform(&mut seed, -4.0, 4.0)));
        }
        for chunk in pairs.chunks(4) {
            let at = |k: usize| chunk[k.min(chunk.len() - 1)];
            let (y, x) = ([0, 1, 2, 3].map(|k| at(k).0), [0, 1, 2, 3].map(|k| at(k).1));
            // SAFETY: the CPU has AVX2, checked above.
            let (four, two) = unsafe { wide(y, x) };
            for l in 0..4 {
                let base = atan2(f64x2::splat(y[l]), f64x2::splat(x[l])).to_array()[0];
                let what = format!("atan2({}, {})", y[l], x[l]);
                assert_eq!(four[l].to_bits(), base.to_bits(), "{what}");
                if l < 2 {
                    assert_eq!(two[l].to_bits(), base.to_bits(), "{what}");
                }
            }
        }
    }

    /// The six legs in AVX lanes (four and two) and each leg's retry in its AVX pair give the
    /// baseline lanes' answers to the bit — which legs answer, and their angles — for feet
    /// around the normal positions out to well beyond the reach (so that some lanes are
    /// refused: out of reach, too close, outside a joint limit), and at non-finite targets.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_avx_lanes_give_the_baseline_answers() {
        #[target_feature(enable = "avx2")]
        fn wide(six: &SixLegs, feet: &[Vector3<f64>; 6]) -> [[Option<LegAngles>; 6]; 2] {
            // SAFETY: this function runs only where the CPU has AVX2 (its feature).
            unsafe {
                [
                    six.solve_avx2(feet),
                    std::array::from_fn(|l| six.solve_one_avx2(l, &feet[l])),
                ]
            }
        }
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let r = Robot::seed();
        let six = SixLegs::new(r.legs());
        let bits = |q: &[Option<LegAngles>; 6]| q.map(|q| q.map(|a| a.map(f64::to_bits)));
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let (mut solved, mut refused) = (0, 0);
        for case in 0..3000 {
            let spread = if case % 3 == 0 { 0.15 } else { 0.04 };
            let mut feet: [Vector3<f64>; 6] = std::array::from_fn(|i| {
                let mut d = || uniform(&mut seed, -spread, spread);
                r.normal_feet()[i] + Vector3::new(d(), d(), d())
            });
            if case % 97 == 0 {
                feet[case % 6].x = f64::NAN;
                feet[(case + 1) % 6].y = f64::INFINITY;
            }
            let base = six.solve_inline(&feet);
            let one: [Option<LegAngles>; 6] = std::array::from_fn(|l| six.solve_one(l, &feet[l]));
            // SAFETY: the CPU has AVX2, checked above.
            let [avx, avx_one] = unsafe { wide(&six, &feet) };
            assert_eq!(bits(&avx), bits(&base), "feet {feet:?}");
            assert_eq!(bits(&avx_one), bits(&base), "feet {feet:?}");
            assert_eq!(bits(&one), bits(&base), "feet {feet:?}");
            solved += base.iter().filter(|q| q.is_some()).count();
            refused += base.iter().filter(|q| q.is_none()).count();
        }
        // Both kinds of lane were compared, many times.
        assert!(
            solved > 5000 && refused > 1000,
            "{solved} solved, {refused} refused"
        );
    }

    #[test]
    fn atan2_on_the_axes_and_at_the_octant_edges() {
        let cases = [
            (0.0, 1.0),
            (0.0, -1.0),
            (-0.0, -1.0),
            (1.0, 0.0),
            (-1.0, 0.0),
            (0.0, 0.0),
            (1.0, 1.0),
            (-1.0, 1.0),
            (0.66, 1.0),
            (1.0, 0.66),
            (0.659_999_999_999_999_9, 1.0),
            (-3.0, -2.0),
        ];
        for (y, x) in cases {
            let got = atan2(f64x2::splat(y), f64x2::splat(x)).to_array()[0];
            let want = f64::atan2(y, x);
            assert!(
                (got - want).abs() <= 2.0 * f64::EPSILON * want.abs().max(0.25),
                "atan2({y}, {x}): {got} vs {want}"
            );
        }
    }

    /// Around the normal positions, within a stride, every leg's first candidate is a solution
    /// (the lanes answer, not the scalar search), and it is the search's to 1e-12 rad.
    #[test]
    fn the_lanes_solve_the_walking_workspace() {
        let r = Robot::seed();
        for (dx, dy, dz) in [(0.0, 0.0, 0.0), (0.03, -0.01, 0.02), (-0.025, 0.02, -0.01)] {
            let feet = r.normal_feet().map(|p| p + Vector3::new(dx, dy, dz));
            let q = SixLegs::new(r.legs()).solve(&feet);
            for (i, q) in q.iter().enumerate() {
                let q = q.unwrap_or_else(|| panic!("leg {i} at ({dx}, {dy}, {dz}) fell back"));
                let leg = &r.legs()[i];
                let scalar = leg.ik_leg_search(&leg.to_leg_frame(&feet[i])).unwrap();
                for j in 0..3 {
                    assert!((q[j] - scalar[j]).abs() < 1e-12, "leg {i} joint {j}");
                }
            }
        }
    }
}
