//! Camera calibration and floor projection (seed ch. 15, App. D), SI units (world points in m,
//! image points in px of the calibration image).
//!
//! - [`ProjectionMatrix::dlt`]: the full 3 × 4 pinhole matrix P̃ by linear least squares with
//!   P̃₃₄ = 1 (11 unknowns, eqs. D.4–D.7) from ≥ 6 pairs **not all on one plane**.
//! - [`Homography::fit`]: a floor-only calibration, the plane-to-plane map image → floor with
//!   h₃₃ = 1 (8 unknowns) from ≥ 4 floor pairs, no three… all on one line.
//! - [`ProjectionMatrix::back_project`]: the ground-plane back-projection of eq. 15.16 — the
//!   3 × 3 system B [x y z]ᵀ = −B₄ of the two image equations and the floor plane — and
//!   [`floor_plane`], that plane in the body frame under the body's roll and pitch.
//!
//! The seed's 13 calibration points (Table D.1) all lie on the floor, so they cannot determine
//! a full P̃ (the z column is a multiple of the constant column): [`ProjectionMatrix::dlt`]
//! refuses them and names the homography instead.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Rotation3, Vector2, Vector3, Vector4};

/// Calibration errors; each names what would work instead.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibError {
    #[error("{method} needs at least {needed} point pairs, found {found}")]
    TooFewPoints {
        method: &'static str,
        needed: usize,
        found: usize,
    },
    #[error(
        "the world points all lie on one plane, which cannot determine a full 3×4 projection \
         matrix (its columns become dependent); use a floor homography (Homography::fit) for \
         points on the floor, or add points off the plane"
    )]
    Coplanar,
    #[error("the {what} points all lie on one line; spread the calibration points over the floor")]
    Collinear { what: &'static str },
    #[error("point pair {index} is not finite")]
    NotFinite { index: usize },
    #[error(
        "the calibration system is degenerate (rank-deficient); the points do not constrain {method}"
    )]
    Degenerate { method: &'static str },
}

/// One floor calibration pair: where the calibration image shows a floor point (px) and the
/// point's (x, y) in the body frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorPair {
    pub image_px: [f64; 2],
    pub floor_m: [f64; 2],
}

const fn pair(u: f64, v: f64, x_cm: f64, y_cm: f64) -> FloorPair {
    FloorPair {
        image_px: [u, v],
        floor_m: [x_cm / 100.0, y_cm / 100.0],
    }
}

/// Table D.1: the dot map's 13 imaged points (point 12 was not imaged), floor at z = −0.15 m.
pub const SEED_FLOOR_PAIRS: [FloorPair; 13] = [
    pair(179.0, 102.0, 31.3, 0.0),
    pair(286.0, 137.0, 25.5, -8.4),
    pair(77.0, 72.0, 37.4, 10.7),
    pair(114.0, 102.0, 31.3, 5.8),
    pair(273.0, 67.0, 37.4, -9.5),
    pair(180.0, 63.0, 40.2, 0.0),
    pair(181.0, 35.0, 47.8, 0.0),
    pair(79.0, 149.0, 23.6, 7.0),
    pair(270.0, 197.0, 18.6, -5.9),
    pair(70.0, 52.0, 44.7, 13.4),
    pair(0.0, 189.0, 18.8, 12.6),
    pair(175.0, 159.0, 22.2, 0.0),
    pair(267.0, 44.0, 44.7, -10.4),
];

/// Height of the calibration floor in the body frame, m (A = [0 0 −10.82 −162.3] → −15 cm).
pub const SEED_FLOOR_Z_M: f64 = -0.15;
/// The calibration image size, px (CMUcam3 full resolution).
pub const SEED_CALIBRATION_SIZE: (u32, u32) = (352, 288);

/// The floor plane `A · [x y z 1]ᵀ = 0` in the body frame when the body stands `height` m above
/// a level floor with roll and pitch (rad, the kinematics' Z-Y-X convention; yaw does not move
/// the plane). Level: `[0 0 1 height]`, i.e. z = −height.
pub fn floor_plane(height: f64, roll: f64, pitch: f64) -> Vector4<f64> {
    // World z = 0 and p_world = R p_body + t with t_z = height: (Rᵀ e_z) · p_body + height = 0.
    let r = Rotation3::from_euler_angles(roll, pitch, 0.0);
    let n = r.transpose() * Vector3::z();
    Vector4::new(n.x, n.y, n.z, height)
}

/// Solve the least-squares problem `a x ≈ b` with column scaling and SVD; `None` if `a` is
/// rank-deficient (relative singular value below 1e-10).
fn least_squares(mut a: DMatrix<f64>, b: DVector<f64>) -> Option<DVector<f64>> {
    let scales: Vec<f64> = a
        .column_iter()
        .map(|c| {
            let n = c.norm();
            if n > 0.0 { n } else { 1.0 }
        })
        .collect();
    for (mut c, s) in a.column_iter_mut().zip(&scales) {
        c /= *s;
    }
    let svd = a.svd(true, true);
    let (max, min) = svd
        .singular_values
        .iter()
        .fold((0.0f64, f64::INFINITY), |(mx, mn), &s| {
            (mx.max(s), mn.min(s))
        });
    if max.is_nan() || max <= 0.0 || min / max < 1e-10 {
        return None;
    }
    let mut x = svd.solve(&b, 0.0).ok()?;
    for (xi, s) in x.iter_mut().zip(&scales) {
        *xi /= *s;
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Ratio of the smallest to the largest spread of centred points (0: degenerate), by SVD of
/// their `dim × n` matrix.
fn flatness(points: &[Vec<f64>], dim: usize) -> f64 {
    let n = points.len();
    let mean: Vec<f64> = (0..dim)
        .map(|k| points.iter().map(|p| p[k]).sum::<f64>() / n as f64)
        .collect();
    let m = DMatrix::from_fn(dim, n, |k, i| points[i][k] - mean[k]);
    let s = m.singular_values();
    let max = s.max();
    if max > 0.0 { s.min() / max } else { 0.0 }
}

/// A 3 × 4 pinhole projection `[x₁ x₂ x₃]ᵀ = P̃ [x y z 1]ᵀ`, u = x₁/x₃, v = x₂/x₃, with world
/// points in m (body frame) and image points in px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionMatrix(pub Matrix3x4<f64>);

impl ProjectionMatrix {
    /// The seed's P̃ (§15, world coordinates in cm), converted to m: columns 1–3 × 100.
    pub fn seed() -> Self {
        #[rustfmt::skip]
        let cm = Matrix3x4::new(
            6.8336, -17.7735, 3.0099, 138.6582,
            -5.7147, 1.2876, 2.7192, 395.7192,
            0.0347, 0.0080, 0.0226, 1.0000,
        );
        Self::from_cm(cm)
    }

    /// A P̃ whose world coordinates are cm, as m.
    pub fn from_cm(cm: Matrix3x4<f64>) -> Self {
        let mut m = cm;
        for c in 0..3 {
            m.column_mut(c).scale_mut(100.0);
        }
        Self(m)
    }

    /// DLT (eqs. D.4–D.7): least squares for the 11 unknowns with P̃₃₄ = 1 from
    /// (image px, world m) pairs. Needs ≥ 6 pairs not all on one plane.
    pub fn dlt(pairs: &[([f64; 2], [f64; 3])]) -> Result<Self, CalibError> {
        const METHOD: &str = "a full DLT (11 unknowns)";
        if pairs.len() < 6 {
            return Err(CalibError::TooFewPoints {
                method: METHOD,
                needed: 6,
                found: pairs.len(),
            });
        }
        for (index, (uv, p)) in pairs.iter().enumerate() {
            if !uv.iter().chain(p).all(|v| v.is_finite()) {
                return Err(CalibError::NotFinite { index });
            }
        }
        let world: Vec<Vec<f64>> = pairs.iter().map(|(_, p)| p.to_vec()).collect();
        if flatness(&world, 3) < 1e-6 {
            return Err(CalibError::Coplanar);
        }
        let n = pairs.len();
        let mut a = DMatrix::zeros(2 * n, 11);
        let mut b = DVector::zeros(2 * n);
        for (i, ([u, v], [x, y, z])) in pairs.iter().enumerate() {
            let (r, s) = (2 * i, 2 * i + 1);
            for (k, w) in [*x, *y, *z, 1.0].into_iter().enumerate() {
                a[(r, k)] = w;
                a[(s, 4 + k)] = w;
            }
            for (k, w) in [*x, *y, *z].into_iter().enumerate() {
                a[(r, 8 + k)] = -u * w;
                a[(s, 8 + k)] = -v * w;
            }
            b[r] = *u;
            b[s] = *v;
        }
        let p = least_squares(a, b).ok_or(CalibError::Degenerate { method: METHOD })?;
        #[rustfmt::skip]
        let m = Matrix3x4::new(
            p[0], p[1], p[2], p[3],
            p[4], p[5], p[6], p[7],
            p[8], p[9], p[10], 1.0,
        );
        Ok(Self(m))
    }

    /// A physical camera `K [R | t]` with `world_to_camera` the homogeneous 4 × 4 transform
    /// (e.g. `isometry.to_homogeneous()`), normalized to P̃₃₄ = 1.
    pub fn from_camera(k: &Matrix3<f64>, world_to_camera: &nalgebra::Matrix4<f64>) -> Self {
        let rt: Matrix3x4<f64> = world_to_camera.fixed_view::<3, 4>(0, 0).into_owned();
        Self(k * rt).normalized()
    }

    /// Scaled so that P̃₃₄ = 1 (unchanged if P̃₃₄ is 0).
    pub fn normalized(self) -> Self {
        let s = self.0[(2, 3)];
        if s != 0.0 { Self(self.0 / s) } else { self }
    }

    /// The same camera for images resampled by `scale` (0.5: 352 × 288 → 176 × 144), with
    /// pixel centres at integers: u' = (u + ½) s − ½.
    pub fn for_image_scale(&self, scale: f64) -> Self {
        let o = (scale - 1.0) / 2.0;
        let s = Matrix3::new(scale, 0.0, o, 0.0, scale, o, 0.0, 0.0, 1.0);
        Self(s * self.0)
    }

    /// Image point of a world point; `None` where x₃ = 0 (the point is at infinity).
    pub fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let x = self.0 * p.push(1.0);
        (x.z.abs() > 1e-12).then(|| Vector2::new(x.x / x.z, x.y / x.z))
    }

    /// Eq. 15.16: the point on the plane `plane · [x y z 1]ᵀ = 0` that images at `uv`, from
    /// B = [P̃₁ − u P̃₃; P̃₂ − v P̃₃; A], B [x y z]ᵀ = −B₄. `None` if the ray is parallel to the
    /// plane (the system is singular).
    pub fn back_project(&self, uv: &Vector2<f64>, plane: &Vector4<f64>) -> Option<Vector3<f64>> {
        let p = &self.0;
        let r1 = p.row(0) - p.row(2) * uv.x;
        let r2 = p.row(1) - p.row(2) * uv.y;
        let b = Matrix3::new(
            r1[0], r1[1], r1[2], r2[0], r2[1], r2[2], plane[0], plane[1], plane[2],
        );
        let rhs = -Vector3::new(r1[3], r2[3], plane[3]);
        // Relative singularity test: scale-free in each row.
        let norms: f64 = b.row_iter().map(|r| r.norm()).product();
        let det = b.determinant();
        if norms.is_nan() || norms <= 0.0 || (det / norms).abs() < 1e-12 {
            return None;
        }
        let x = b.lu().solve(&rhs)?;
        x.iter().all(|v| v.is_finite()).then_some(x)
    }
}

/// A floor-only calibration: the plane-to-plane map from image px to floor (x, y) m,
/// `[x y 1]ᵀ ~ G [u v 1]ᵀ` with g₃₃ = 1. Valid for the floor plane it was calibrated on (the
/// body level at its calibration height); it does not follow roll and pitch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

impl Homography {
    /// Least squares for the 8 unknowns from ≥ 4 pairs, not all on one line.
    pub fn fit(pairs: &[FloorPair]) -> Result<Self, CalibError> {
        const METHOD: &str = "a floor homography (8 unknowns)";
        if pairs.len() < 4 {
            return Err(CalibError::TooFewPoints {
                method: METHOD,
                needed: 4,
                found: pairs.len(),
            });
        }
        for (index, p) in pairs.iter().enumerate() {
            if !p.image_px.iter().chain(&p.floor_m).all(|v| v.is_finite()) {
                return Err(CalibError::NotFinite { index });
            }
        }
        let floor: Vec<Vec<f64>> = pairs.iter().map(|p| p.floor_m.to_vec()).collect();
        let image: Vec<Vec<f64>> = pairs.iter().map(|p| p.image_px.to_vec()).collect();
        if flatness(&floor, 2) < 1e-6 {
            return Err(CalibError::Collinear { what: "floor" });
        }
        if flatness(&image, 2) < 1e-6 {
            return Err(CalibError::Collinear { what: "image" });
        }
        let n = pairs.len();
        let mut a = DMatrix::zeros(2 * n, 8);
        let mut b = DVector::zeros(2 * n);
        for (i, p) in pairs.iter().enumerate() {
            let ([u, v], [x, y]) = (p.image_px, p.floor_m);
            let (r, s) = (2 * i, 2 * i + 1);
            a[(r, 0)] = u;
            a[(r, 1)] = v;
            a[(r, 2)] = 1.0;
            a[(s, 3)] = u;
            a[(s, 4)] = v;
            a[(s, 5)] = 1.0;
            a[(r, 6)] = -x * u;
            a[(r, 7)] = -x * v;
            a[(s, 6)] = -y * u;
            a[(s, 7)] = -y * v;
            b[r] = x;
            b[s] = y;
        }
        let g = least_squares(a, b).ok_or(CalibError::Degenerate { method: METHOD })?;
        Ok(Self(Matrix3::new(
            g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], 1.0,
        )))
    }

    /// The floor point (x, y) m imaged at `uv`; `None` on the horizon line.
    pub fn to_floor(&self, uv: &Vector2<f64>) -> Option<Vector2<f64>> {
        let x = self.0 * Vector3::new(uv.x, uv.y, 1.0);
        (x.z.abs() > 1e-12).then(|| Vector2::new(x.x / x.z, x.y / x.z))
    }

    /// Where the floor point (x, y) m images; `None` if the homography is singular or the point
    /// is on the line imaged at infinity.
    pub fn to_image(&self, xy: &Vector2<f64>) -> Option<Vector2<f64>> {
        let inv = self.0.try_inverse()?;
        let x = inv * Vector3::new(xy.x, xy.y, 1.0);
        (x.z.abs() > 1e-12).then(|| Vector2::new(x.x / x.z, x.y / x.z))
    }

    /// The same map for images resampled by `scale` (see [`ProjectionMatrix::for_image_scale`]).
    pub fn for_image_scale(&self, scale: f64) -> Self {
        let o = (scale - 1.0) / 2.0;
        // u = (u' − o) / s.
        let s_inv = Matrix3::new(
            1.0 / scale,
            0.0,
            -o / scale,
            0.0,
            1.0 / scale,
            -o / scale,
            0.0,
            0.0,
            1.0,
        );
        let g = self.0 * s_inv;
        Self(g / g[(2, 2)])
    }
}

/// How image points map to the floor: a full camera matrix (follows the body's attitude) or a
/// floor homography (level body only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FloorMap {
    Camera(ProjectionMatrix),
    Homography {
        map: Homography,
        /// The floor's z in the body frame at calibration, m.
        floor_z: f64,
    },
}

impl FloorMap {
    /// The body-frame floor point imaged at `uv` when the body stands `height` m above a level
    /// floor with the given roll and pitch. The homography ignores attitude and height.
    pub fn to_floor(
        &self,
        uv: &Vector2<f64>,
        height: f64,
        roll: f64,
        pitch: f64,
    ) -> Option<Vector3<f64>> {
        match self {
            FloorMap::Camera(p) => p.back_project(uv, &floor_plane(height, roll, pitch)),
            FloorMap::Homography { map, floor_z } => map
                .to_floor(uv)
                .map(|xy| Vector3::new(xy.x, xy.y, *floor_z)),
        }
    }
}
