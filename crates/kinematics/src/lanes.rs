//! Lane arithmetic: a number for each of several legs (or feet, or points), stored side by
//! side so that one operation on them is a short loop over consecutive memory, which the
//! compiler turns into SIMD instructions. The simulator builds vectors and matrices per leg
//! from these; the gait checks its twelve extreme positions in twelve lanes.
//!
//! The width is a parameter (six by default, one per leg): a long chain of vector algebra runs
//! faster on chunks of legs ([`Lanes::chunk`]) whose vectors fit the CPU's registers — two at a
//! time with 128-bit vectors, four and then two with 256-bit ones — than on six, whose
//! intermediates spill to memory.

// Lane loops index several arrays at once, the form the vectorizer handles best.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, Mul, Neg, Sub};

/// The default width: one lane per leg.
pub const N: usize = 6;

/// One value per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes<const W: usize = N>(pub [f64; W]);

impl<const W: usize> Default for Lanes<W> {
    #[inline(always)]
    fn default() -> Self {
        Lanes([0.0; W])
    }
}

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl<const W: usize> $trait for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $method(self, o: Lanes<W>) -> Lanes<W> {
                let mut r = [0.0; W];
                for i in 0..W {
                    r[i] = self.0[i] $op o.0[i];
                }
                Lanes(r)
            }
        }
    };
}
lanewise!(Add, add, +);
lanewise!(Sub, sub, -);
lanewise!(Mul, mul, *);

impl<const W: usize> Neg for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn neg(self) -> Lanes<W> {
        let mut r = self.0;
        for v in &mut r {
            *v = -*v;
        }
        Lanes(r)
    }
}

impl<const W: usize> Lanes<W> {
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Lanes([v; W])
    }

    /// Lanes `start .. start + C`.
    ///
    /// # Panics
    /// If `start + C` exceeds the width (a programming error: the chunks are fixed).
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Lanes<C> {
        let mut r = [0.0; C];
        r.copy_from_slice(&self.0[start..start + C]);
        Lanes(r)
    }

    /// Overwrite lanes `start .. start + C`.
    ///
    /// # Panics
    /// As [`Lanes::chunk`].
    #[inline(always)]
    pub fn set_chunk<const C: usize>(&mut self, start: usize, v: &Lanes<C>) {
        self.0[start..start + C].copy_from_slice(&v.0);
    }

    /// The sum over the legs.
    #[inline(always)]
    pub fn sum(&self) -> f64 {
        self.0.iter().sum()
    }

    /// Sine and cosine of each lane ([`crate::trig::sin_cos`]: within
    /// 2 ε · max(|value|, ¼) of the C library's, free of branches and calls).
    #[inline(always)]
    pub fn sin_cos(&self) -> (Lanes<W>, Lanes<W>) {
        let (sin, cos) = crate::trig::sin_cos(&self.0);
        (Lanes(sin), Lanes(cos))
    }
}

/// Lane-wise comparisons.
macro_rules! compare {
    ($method:ident, $op:tt, $doc:literal) => {
        impl<const W: usize> Lanes<W> {
            #[doc = $doc]
            #[inline(always)]
            pub fn $method(&self, o: &Lanes<W>) -> Mask<W> {
                let mut m = [0; W];
                for i in 0..W {
                    m[i] = u64::from(self.0[i] $op o.0[i]).wrapping_neg();
                }
                Mask(m)
            }
        }
    };
}
compare!(gt, >, "Lane-wise `self > o`.");
compare!(lt, <, "Lane-wise `self < o`.");
compare!(ge, >=, "Lane-wise `self >= o`.");
compare!(le, <=, "Lane-wise `self <= o`.");

impl<const W: usize> Lanes<W> {
    /// Lane-wise absolute value.
    #[inline(always)]
    pub fn abs(&self) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = self.0[i].abs();
        }
        Lanes(r)
    }

    /// Lane-wise quotient.
    #[inline(always)]
    pub fn div(&self, o: &Lanes<W>) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = self.0[i] / o.0[i];
        }
        Lanes(r)
    }

    /// Lane-wise square root.
    #[inline(always)]
    pub fn sqrt(&self) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = self.0[i].sqrt();
        }
        Lanes(r)
    }
}

/// A condition per lane, as all ones or all zeros (what vector comparisons give), so that a
/// choice between two lanes is a selection of bits rather than a branch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mask<const W: usize = N>(pub [u64; W]);

impl<const W: usize> Default for Mask<W> {
    #[inline(always)]
    fn default() -> Self {
        Mask([0; W])
    }
}

impl<const W: usize> Mask<W> {
    /// Where both hold.
    #[inline(always)]
    pub fn and(&self, o: &Mask<W>) -> Mask<W> {
        let mut m = [0; W];
        for i in 0..W {
            m[i] = self.0[i] & o.0[i];
        }
        Mask(m)
    }

    /// Where `self` does not hold.
    #[inline(always)]
    pub fn not(&self) -> Mask<W> {
        let mut m = [0; W];
        for i in 0..W {
            m[i] = !self.0[i];
        }
        Mask(m)
    }

    /// Where `self` holds and `o` does not.
    #[inline(always)]
    pub fn and_not(&self, o: &Mask<W>) -> Mask<W> {
        let mut m = [0; W];
        for i in 0..W {
            m[i] = self.0[i] & !o.0[i];
        }
        Mask(m)
    }

    /// `a` where the condition holds, `b` elsewhere.
    #[inline(always)]
    pub fn select(&self, a: &Lanes<W>, b: &Lanes<W>) -> Lanes<W> {
        let mut r = [0.0; W];
        for i in 0..W {
            r[i] = f64::from_bits((a.0[i].to_bits() & self.0[i]) | (b.0[i].to_bits() & !self.0[i]));
        }
        Lanes(r)
    }

    /// The condition per lane.
    #[inline(always)]
    pub fn to_bools(self) -> [bool; W] {
        let mut b = [false; W];
        for i in 0..W {
            b[i] = self.0[i] != 0;
        }
        b
    }
}
