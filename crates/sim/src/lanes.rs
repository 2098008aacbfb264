//! Six-lane arithmetic: a number, a vector or a 3×3 matrix for each of the six legs (or feet),
//! stored side by side so that one operation on them is a short loop over consecutive memory,
//! which the compiler turns into SIMD instructions.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

/// Lanes: one per leg.
pub(crate) const N: usize = 6;

/// One value per leg.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Lanes(pub [f64; N]);

macro_rules! lanewise {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $method(self, o: Lanes) -> Lanes {
                let mut r = [0.0; N];
                for i in 0..N {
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

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        Lanes(self.0.map(|v| -v))
    }
}

impl Lanes {
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        Lanes([v; N])
    }

    /// The sum over the legs.
    #[inline(always)]
    pub fn sum(&self) -> f64 {
        self.0.iter().sum()
    }
}

/// A vector per leg, by component.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Vec3s {
    pub x: Lanes,
    pub y: Lanes,
    pub z: Lanes,
}

impl Vec3s {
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

    #[inline(always)]
    pub fn cross(&self, o: &Vec3s) -> Vec3s {
        Vec3s {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    #[inline(always)]
    pub fn dot(&self, o: &Vec3s) -> Lanes {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// Each leg's vector turned by the same matrix `m`.
    #[inline(always)]
    pub fn rotated(&self, m: &Matrix3<f64>) -> Vec3s {
        let s = |v: f64| Lanes::splat(v);
        Vec3s {
            x: self.x * s(m[(0, 0)]) + self.y * s(m[(0, 1)]) + self.z * s(m[(0, 2)]),
            y: self.x * s(m[(1, 0)]) + self.y * s(m[(1, 1)]) + self.z * s(m[(1, 2)]),
            z: self.x * s(m[(2, 0)]) + self.y * s(m[(2, 1)]) + self.z * s(m[(2, 2)]),
        }
    }

    /// Componentwise product.
    #[inline(always)]
    pub fn component_mul(&self, o: &Vec3s) -> Vec3s {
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

impl Add for Vec3s {
    type Output = Vec3s;
    #[inline(always)]
    fn add(self, o: Vec3s) -> Vec3s {
        Vec3s {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl AddAssign for Vec3s {
    #[inline(always)]
    fn add_assign(&mut self, o: Vec3s) {
        *self = *self + o;
    }
}

impl Sub for Vec3s {
    type Output = Vec3s;
    #[inline(always)]
    fn sub(self, o: Vec3s) -> Vec3s {
        Vec3s {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl Neg for Vec3s {
    type Output = Vec3s;
    #[inline(always)]
    fn neg(self) -> Vec3s {
        Vec3s {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

/// Each leg's vector scaled by that leg's number.
impl Mul<Lanes> for Vec3s {
    type Output = Vec3s;
    #[inline(always)]
    fn mul(self, s: Lanes) -> Vec3s {
        Vec3s {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

/// A 3×3 matrix per leg, by column.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Mat3s(pub [Vec3s; 3]);

impl Mat3s {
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

    /// `M v`.
    #[inline(always)]
    pub fn mul_vec(&self, v: &Vec3s) -> Vec3s {
        self.0[0] * v.x + self.0[1] * v.y + self.0[2] * v.z
    }

    /// Row `i` as a vector.
    #[inline(always)]
    pub fn row(&self, i: usize) -> Vec3s {
        let pick = |c: &Vec3s| [c.x, c.y, c.z][i];
        Vec3s {
            x: pick(&self.0[0]),
            y: pick(&self.0[1]),
            z: pick(&self.0[2]),
        }
    }

    /// `A B Aᵀ` with `A = self`: a tensor `B` given in the columns' frame, in ours.
    #[inline(always)]
    pub fn similarity(&self, b: &Mat3s) -> Mat3s {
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
