//! The simulator's per-leg vectors and matrices, built on the lanes of
//! [`hexapod_kinematics::lanes`]: a vector or a 3×3 matrix for each of the six legs (or feet),
//! by component, so that one operation on them is a few short loops over consecutive memory.

// Lane loops index several arrays at once, the form the vectorizer handles best.
#![allow(clippy::needless_range_loop)]

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

use nalgebra::{Matrix3, Vector3};

pub(crate) use hexapod_kinematics::lanes::{Lanes, Mask, N};

/// Three lanes by joint (coxa, femur, tibia) from a value per leg and joint.
pub(crate) fn by_joint(f: impl Fn(usize, usize) -> f64) -> [Lanes; 3] {
    std::array::from_fn(|j| Lanes(std::array::from_fn(|i| f(i, j))))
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
    #[inline(always)]
    pub fn set(&mut self, l: usize, m: &Matrix3<f64>) {
        for j in 0..3 {
            self.0[j].set(l, &m.column(j).into_owned());
        }
    }

    /// Lanes `start .. start + C`.
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Mat3s<C> {
        let [x, y, z] = &self.0;
        Mat3s([x.chunk(start), y.chunk(start), z.chunk(start)])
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

    /// `A B Aᵀ` with `A = self`: a symmetric tensor `B` given in the columns' frame, in ours.
    #[inline(always)]
    pub fn similarity(&self, b: &Sym3s<W>) -> Sym3s<W> {
        // C = A B by columns, then entry (i, j) of C Aᵀ is row i of C dotted with row j of A,
        // for the six entries on and above the diagonal only.
        let c = Mat3s([
            self.mul_vec(&b.column(0)),
            self.mul_vec(&b.column(1)),
            self.mul_vec(&b.column(2)),
        ]);
        let (c0, c1, c2) = (c.row(0), c.row(1), c.row(2));
        let (a0, a1, a2) = (self.row(0), self.row(1), self.row(2));
        Sym3s {
            diag: Vec3s {
                x: c0.dot(&a0),
                y: c1.dot(&a1),
                z: c2.dot(&a2),
            },
            off: Vec3s {
                x: c1.dot(&a2),
                y: c0.dot(&a2),
                z: c0.dot(&a1),
            },
        }
    }
}

/// A symmetric 3×3 matrix per leg: its diagonal (xx, yy, zz) and the entries off it
/// (yz, xz, xy).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct Sym3s<const W: usize = N> {
    pub diag: Vec3s<W>,
    pub off: Vec3s<W>,
}

impl<const W: usize> Sym3s<W> {
    #[cfg(test)]
    pub fn get(&self, l: usize) -> Matrix3<f64> {
        let (d, o) = (self.diag.get(l), self.off.get(l));
        Matrix3::new(d.x, o.z, o.y, o.z, d.y, o.x, o.y, o.x, d.z)
    }

    /// From the entries on and above the diagonal of `m`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, m: &Matrix3<f64>) {
        self.diag
            .set(l, &Vector3::new(m[(0, 0)], m[(1, 1)], m[(2, 2)]));
        self.off
            .set(l, &Vector3::new(m[(1, 2)], m[(0, 2)], m[(0, 1)]));
    }

    /// Lanes `start .. start + C`.
    #[inline(always)]
    pub fn chunk<const C: usize>(&self, start: usize) -> Sym3s<C> {
        Sym3s {
            diag: self.diag.chunk(start),
            off: self.off.chunk(start),
        }
    }

    /// Overwrite lanes `start .. start + C`.
    #[inline(always)]
    pub fn set_chunk<const C: usize>(&mut self, start: usize, m: &Sym3s<C>) {
        self.diag.set_chunk(start, &m.diag);
        self.off.set_chunk(start, &m.off);
    }

    /// Column `j`.
    #[inline(always)]
    pub fn column(&self, j: usize) -> Vec3s<W> {
        let (d, o) = (&self.diag, &self.off);
        match j {
            0 => Vec3s {
                x: d.x,
                y: o.z,
                z: o.y,
            },
            1 => Vec3s {
                x: o.z,
                y: d.y,
                z: o.x,
            },
            _ => Vec3s {
                x: o.y,
                y: o.x,
                z: d.z,
            },
        }
    }

    /// `M v`.
    #[inline(always)]
    pub fn mul_vec(&self, v: &Vec3s<W>) -> Vec3s<W> {
        let (d, o) = (&self.diag, &self.off);
        Vec3s {
            x: d.x * v.x + o.z * v.y + o.y * v.z,
            y: o.z * v.x + d.y * v.y + o.x * v.z,
            z: o.y * v.x + o.x * v.y + d.z * v.z,
        }
    }

    /// The sum over the legs, as a matrix.
    #[inline(always)]
    pub fn sum(&self) -> Matrix3<f64> {
        let (d, o) = (self.diag.sum(), self.off.sum());
        Matrix3::new(d.x, o.z, o.y, o.z, d.y, o.x, o.y, o.x, d.z)
    }
}

impl<const W: usize> Add for Sym3s<W> {
    type Output = Sym3s<W>;
    #[inline(always)]
    fn add(self, o: Sym3s<W>) -> Sym3s<W> {
        Sym3s {
            diag: self.diag + o.diag,
            off: self.off + o.off,
        }
    }
}

impl<const W: usize> AddAssign for Sym3s<W> {
    #[inline(always)]
    fn add_assign(&mut self, o: Sym3s<W>) {
        *self = *self + o;
    }
}
