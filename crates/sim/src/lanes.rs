//! Six-lane arithmetic: a number, a vector or a 3×3 matrix for each of the six legs (or feet),
//! stored side by side so that one operation on them is a short loop over consecutive memory,
//! which the compiler turns into SIMD instructions.
//!
//! The width is a parameter (six by default): a long chain of vector algebra runs faster on
//! two legs at a time ([`Lanes::chunk`]), whose vectors fit the CPU's registers, than on six,
//! whose intermediates spill to memory.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

/// Lanes: one per leg.
pub(crate) const N: usize = 6;

/// One value per leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lanes<const W: usize = N>(pub [f64; W]);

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
        Lanes(self.0.map(|v| -v))
    }
}

impl<const W: usize> Lanes<W> {
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Lanes([v; W])
    }

    /// Lanes `start .. start + C`.
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Lanes<C> {
        Lanes(std::array::from_fn(|i| self.0[start + i]))
    }

    /// Overwrite lanes `start .. start + C`.
    #[inline(always)]
    pub fn set_chunk<const C: usize>(&mut self, start: usize, v: &Lanes<C>) {
        self.0[start..start + C].copy_from_slice(&v.0);
    }

    /// The sum over the legs.
    #[inline(always)]
    pub fn sum(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// A vector per leg, by component.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Vec3s<const W: usize = N> {
    pub x: Lanes<W>,
    pub y: Lanes<W>,
    pub z: Lanes<W>,
}

impl<const W: usize> Vec3s<W> {
    /// The same vector on every leg.
    #[inline(always)]
    pub fn splat(v: &Vector3<f64>) -> Self {
        Self {
            x: Lanes::splat(v.x),
            y: Lanes::splat(v.y),
            z: Lanes::splat(v.z),
        }
    }

    #[inline(always)]
    pub fn get(&self, l: usize) -> Vector3<f64> {
        Vector3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }

    #[inline(always)]
    pub fn set(&mut self, l: usize, v: &Vector3<f64>) {
        self.x.0[l] = v.x;
        self.y.0[l] = v.y;
        self.z.0[l] = v.z;
    }

    /// Lanes `start .. start + C`.
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Vec3s<C> {
        Vec3s {
            x: self.x.chunk(start),
            y: self.y.chunk(start),
            z: self.z.chunk(start),
        }
    }

    /// Overwrite lanes `start .. start + C`.
    #[inline(always)]
    pub fn set_chunk<const C: usize>(&mut self, start: usize, v: &Vec3s<C>) {
        self.x.set_chunk(start, &v.x);
        self.y.set_chunk(start, &v.y);
        self.z.set_chunk(start, &v.z);
    }

    #[inline(always)]
    pub fn cross(&self, o: &Vec3s<W>) -> Vec3s<W> {
        Vec3s {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline(always)]
    pub fn dot(&self, o: &Vec3s<W>) -> Lanes<W> {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each leg's vector turned by the same matrix `m`.
    #[inline(always)]
    pub fn rotated(&self, m: &Matrix3<f64>) -> Vec3s<W> {
        let s = |v: f64| Lanes::splat(v);
        Vec3s {
            x: self.x * s(m[(0, 0)]) + self.y * s(m[(0, 1)]) + self.z * s(m[(0, 2)]),
            y: self.x * s(m[(1, 0)]) + self.y * s(m[(1, 1)]) + self.z * s(m[(1, 2)]),
            z: self.x * s(m[(2, 0)]) + self.y * s(m[(2, 1)]) + self.z * s(m[(2, 2)]),
        }
    }

    /// Componentwise product.
    #[inline(always)]
    pub fn component_mul(&self, o: &Vec3s<W>) -> Vec3s<W> {
        Vec3s {
            x: self.x * o.x,
            y: self.y * o.y,
            z: self.z * o.z,
        }
    }

    /// The sum over the legs.
    #[inline(always)]
    pub fn sum(&self) -> Vector3<f64> {
        Vector3::new(self.x.sum(), self.y.sum(), self.z.sum())
    }
}

impl<const W: usize> Add for Vec3s<W> {
    type Output = Vec3s<W>;
    #[inline(always)]
    fn add(self, o: Vec3s<W>) -> Vec3s<W> {
        Vec3s {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<const W: usize> AddAssign for Vec3s<W> {
    #[inline(always)]
    fn add_assign(&mut self, o: Vec3s<W>) {
        *self = *self + o;
    }
}

impl<const W: usize> Sub for Vec3s<W> {
    type Output = Vec3s<W>;
    #[inline(always)]
    fn sub(self, o: Vec3s<W>) -> Vec3s<W> {
        Vec3s {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<const W: usize> Neg for Vec3s<W> {
    type Output = Vec3s<W>;
    #[inline(always)]
    fn neg(self) -> Vec3s<W> {
        Vec3s {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

/// Each leg's vector scaled by that leg's number.
impl<const W: usize> Mul<Lanes<W>> for Vec3s<W> {
    type Output = Vec3s<W>;
    #[inline(always)]
    fn mul(self, s: Lanes<W>) -> Vec3s<W> {
        Vec3s {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

/// A 3×3 matrix per leg, by column.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Mat3s<const W: usize = N>(pub [Vec3s<W>; 3]);

impl<const W: usize> Mat3s<W> {
    #[cfg(test)]
    pub fn get(&self, l: usize) -> Matrix3<f64> {
        let [a, b, c] = &self.0;
        Matrix3::from_columns(&[a.get(l), b.get(l), c.get(l)])
    }

    #[inline(always)]
    pub fn set(&mut self, l: usize, m: &Matrix3<f64>) {
        for j in 0..3 {
            self.0[j].set(l, &m.column(j).into_owned());
        }
    }

    /// Lanes `start .. start + C`.
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Mat3s<C> {
        Mat3s(self.0.each_ref().map(|c| c.chunk(start)))
    }

    /// Overwrite lanes `start .. start + C`.
    #[inline(always)]
    pub fn set_chunk<const C: usize>(&mut self, start: usize, m: &Mat3s<C>) {
        for (c, v) in self.0.iter_mut().zip(&m.0) {
            c.set_chunk(start, v);
        }
    }

    /// `M v`.
    #[inline(always)]
    pub fn mul_vec(&self, v: &Vec3s<W>) -> Vec3s<W> {
        self.0[0] * v.x + self.0[1] * v.y + self.0[2] * v.z
    }

    /// Row `i` as a vector.
    #[inline(always)]
    pub fn row(&self, i: usize) -> Vec3s<W> {
        let pick = |c: &Vec3s<W>| [c.x, c.y, c.z][i];
        Vec3s {
            x: pick(&self.0[0]),
            y: pick(&self.0[1]),
            z: pick(&self.0[2]),
        }
    }

    /// `A B Aᵀ` with `A = self`: a tensor `B` given in the columns' frame, in ours.
    #[inline(always)]
    pub fn similarity(&self, b: &Mat3s<W>) -> Mat3s<W> {
        // C = A B by columns, then column q of C Aᵀ is C times row q of A.
        let c = Mat3s([
            self.mul_vec(&b.0[0]),
            self.mul_vec(&b.0[1]),
            self.mul_vec(&b.0[2]),
        ]);
        Mat3s([
            c.mul_vec(&self.row(0)),
            c.mul_vec(&self.row(1)),
            c.mul_vec(&self.row(2)),
        ])
    }
}
