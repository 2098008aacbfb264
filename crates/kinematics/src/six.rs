//! The six legs' inverse kinematics side by side: the closed form of [`LegModel::ik_leg`] for
//! its first candidate (foot outside the coxa axis, knee up — the walking workspace), computed
//! for all six feet at once in SIMD lanes, with the arctangents in the lanes too (Cephes' rational
//! approximation, within 2ε · max(|θ|, ¼) of the C library's) instead of one libm call per angle.
//!
//! A leg whose first candidate is not a solution (out of reach, too close, outside a joint
//! limit, an angle needing a turn's wrap) is left to the scalar search, which also names what
//! is wrong; so where both succeed they return the same solution, to rounding.

use std::f64::consts::PI;

use nalgebra::Vector3;
use wide::f64x2;

use crate::leg::LegAngles;
use crate::model::{LIMIT_TOLERANCE_RAD, LegModel};

/// Two legs' values, side by side.
type Pair = [f64; 2];

/// `atan2(y, x)` lane by lane, within 2ε · max(|θ|, ¼) of the C library's: Cephes' rational
/// approximation of the arctangent on [0, 0.66] after reducing to the first octant, as `wide`'s
/// `atan2` (after Agner Fog's vector class library), but with the octant's ratio and the
/// upper range's `(t − 1)/(t + 1)` formed as one division (of `min − max` and `min + max`,
/// exact differences) instead of two, and no infinities handled (the callers' lanes with a
/// non-finite input are discarded).
#[inline(always)]
fn atan2(y: f64x2, x: f64x2) -> f64x2 {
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
    let v = |c: f64| f64x2::splat(c);
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay.simd_gt(ax);
    let (lo, hi) = (swap.select(ax, ay), swap.select(ay, ax));
    // t = lo / hi ∈ [0, 1]; above 0.66, atan t = π/4 + atan((t − 1)/(t + 1)).
    let upper = lo.simd_ge(hi * v(0.66));
    let z = upper.select(lo - hi, lo) / upper.select(lo + hi, hi);
    let zz = z * z;
    let (z2, z4) = (zz * zz, (zz * zz) * (zz * zz));
    // P(zz) and the monic Q(zz), split for shorter dependency chains (as `wide` evaluates them).
    let p = (v(P[3]) * zz + v(P[2])) * z2 + (v(P[1]) * zz + v(P[0])) + v(P[4]) * z4;
    let q = z2 * (zz * v(Q[3]) + v(Q[2])) + (z4 * (v(Q[4]) + zz) + (zz * v(Q[1]) + v(Q[0])));
    let mut r = (p / q) * (z * zz) + z;
    r += upper & v(std::f64::consts::FRAC_PI_4 + 6.123_233_995_736_766E-17 * 0.5);
    r = swap.select(v(std::f64::consts::FRAC_PI_2) - r, r);
    r = hi.simd_eq(f64x2::ZERO).select(f64x2::ZERO, r);
    r = x.is_sign_negative().select(v(PI) - r, r);
    y.is_sign_negative().select(-r, r)
}

/// The constants of two legs (2k, 2k + 1) as the lanes use them.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LegPair {
    /// Leg frame {0} ← body: the mount's rotation transposed, and its origin.
    rot_t: [[Pair; 3]; 3],
    origin: [Pair; 3],
    planar: Planar,
}

/// What the closed form needs of two legs: the leg plane's side offset, the femur's a, the
/// coxa's d, the tibia's a, the foot offset, and the joints' offsets and limits.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Planar {
    side: Pair,
    femur_a: Pair,
    coxa_d: Pair,
    l2: Pair,
    l3: Pair,
    theta_offset: [Pair; 3],
    lo: [Pair; 3],
    hi: [Pair; 3],
}

impl Planar {
    fn of(legs: [&LegModel; 2]) -> Self {
        let pair = |f: &dyn Fn(&LegModel) -> f64| -> Pair { [f(legs[0]), f(legs[1])] };
        let joint = |f: &dyn Fn(&LegModel, usize) -> f64| -> [Pair; 3] {
            std::array::from_fn(|j| pair(&|l| f(l, j)))
        };
        Planar {
            side: pair(&|l| l.links[2].d - l.links[1].d),
            femur_a: pair(&|l| l.links[1].a),
            coxa_d: pair(&|l| l.links[0].d),
            l2: pair(&|l| l.links[2].a),
            l3: pair(&|l| l.foot_offset),
            theta_offset: joint(&|l, j| l.links[j].theta_offset),
            lo: joint(&|l, j| l.links[j].limits.0),
            hi: joint(&|l, j| l.links[j].limits.1),
        }
    }

    /// Both legs' first candidates for feet at (x, y, z) in their leg frames {0}: the angles
    /// by joint, and a bit per leg that is set where they are a solution within the joint
    /// limits (clamped onto a limit within [`LIMIT_TOLERANCE_RAD`], as
    /// [`LegModel::check_limits`] does).
    #[inline(always)]
    fn solve(&self, x: f64x2, y: f64x2, z: f64x2) -> (u32, [Pair; 3]) {
        let c = self;
        let v = f64x2::from;
        let (one, zero) = (f64x2::ONE, f64x2::ZERO);
        let e = v(c.side);
        let r2 = x * x + y * y;
        let mut ok = r2.sqrt().simd_ge(e.abs() * v([1.0 - 1e-12; 2])) & (x + y + z).is_finite();
        let rho = (r2 - e * e).max(zero).sqrt();
        let th1 = atan2(y * rho - x * e, x * rho + y * e);
        let (u, w) = (rho - v(c.femur_a), z - v(c.coxa_d));
        let (l2, l3) = (v(c.l2), v(c.l3));
        let ci = (u * u + w * w - l2 * l2 - l3 * l3) / (v([2.0; 2]) * l2 * l3);
        // Within rounding of full extension or full fold.
        let snap = ci.abs().simd_gt(one) & ci.abs().simd_lt(v([1.0 + 1e-12; 2]));
        let cos = snap.select(ci.simd_gt(zero).select(one, -one), ci);
        ok &= cos.abs().simd_le(one);
        // θ3 = acos c = atan2(sin, c), the sine as √((1 − c)(1 + c)), exact near the ends;
        // the knee-up candidate has κ = −θ3 and θ2 = atan2(w b − u a, u b + w a).
        let sin = ((one - cos) * (one + cos)).max(zero).sqrt();
        let th3 = atan2(sin, cos);
        let (a, b) = (-(l3 * sin), l2 + l3 * cos);
        let th2 = atan2(w * b - u * a, u * b + w * a);
        let mut q = [[0.0; 2]; 3];
        for (j, th) in [th1, th2, th3].into_iter().enumerate() {
            let angle = th - v(c.theta_offset[j]);
            let (lo, hi) = (v(c.lo[j]), v(c.hi[j]));
            let tol = v([LIMIT_TOLERANCE_RAD; 2]);
            // An angle outside (−π, π] would need the scalar search's wrap.
            ok &= angle.simd_gt(v([-PI; 2]))
                & angle.simd_le(v([PI; 2]))
                & angle.simd_ge(lo - tol)
                & angle.simd_le(hi + tol);
            q[j] = angle.max(lo).min(hi).to_array();
        }
        (ok.to_bitmask(), q)
    }
}

/// One leg's first candidate for a foot at `p` in its leg frame {0}, the same arithmetic (and
/// bits) as the pairs': `None` where the leg needs the full search.
pub(crate) fn first_candidate(leg: &LegModel, p: &Vector3<f64>) -> Option<LegAngles> {
    let s = f64x2::splat;
    let (mask, q) = Planar::of([leg, leg]).solve(s(p.x), s(p.y), s(p.z));
    (mask & 1 == 1).then(|| [q[0][0], q[1][0], q[2][0]])
}

/// The six legs' constants for [`SixLegs::solve`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SixLegs {
    pairs: [LegPair; 3],
}

impl SixLegs {
    pub fn new(legs: &[LegModel; 6]) -> Self {
        let pairs = std::array::from_fn(|k| {
            let (a, b) = (&legs[2 * k], &legs[2 * k + 1]);
            let pair = |f: &dyn Fn(&LegModel) -> f64| -> Pair { [f(a), f(b)] };
            LegPair {
                rot_t: std::array::from_fn(|r| {
                    std::array::from_fn(|c| pair(&|l| l.mount.rotation.matrix()[(c, r)]))
                }),
                origin: std::array::from_fn(|r| pair(&|l| l.mount.translation.vector[r])),
                planar: Planar::of([a, b]),
            }
        });
        Self { pairs }
    }

    /// The first candidate of each leg for foot targets in the body frame: `Some` where it is
    /// a solution within the joint limits, `None` where the leg needs the full search.
    pub fn solve(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        self.solve_inline(targets)
    }

    /// [`SixLegs::solve`], inlined into its caller (the gait's tick, which is built for AVX2
    /// where the CPU has it).
    #[inline(always)]
    pub fn solve_inline(&self, targets: &[Vector3<f64>; 6]) -> [Option<LegAngles>; 6] {
        let mut out = [None; 6];
        for (k, c) in self.pairs.iter().enumerate() {
            let v = f64x2::from;
            let target = |r: usize| v([targets[2 * k][r], targets[2 * k + 1][r]]);
            let d = [0, 1, 2].map(|r| target(r) - v(c.origin[r]));
            let turn = |r: usize| {
                let m = &c.rot_t[r];
                v(m[0]) * d[0] + v(m[1]) * d[1] + v(m[2]) * d[2]
            };
            let (mask, q) = c.planar.solve(turn(0), turn(1), turn(2));
            for l in 0..2 {
                out[2 * k + l] = (mask >> l & 1 == 1).then(|| [q[0][l], q[1][l], q[2][l]]);
            }
        }
        out
    }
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
