//! The simulated camera: a physical pinhole (square pixels, no skew) mounted on the body's
//! front, fitted to the seed's floor calibration (Table D.1).
//!
//! The seed's own calibration matrix P̃ is not a physical camera (SPEC §3: its RQ decomposition
//! has a skew of −175 px, focal lengths in a 3:1 ratio and a centre below the floor), so it
//! cannot be rendered from. Instead [`fit_to_floor`] finds the focal length and 6-DOF mount
//! pose whose floor-to-image mapping best matches the calibration pairs
//! (Levenberg–Marquardt on the reprojection error, pixels).

use hexapod_kinematics::Transform;
use hexapod_kinematics::nalgebra::{
    DMatrix, DVector, Point3, Rotation3, Translation3, Vector2, Vector3,
};

pub use hexapod_vision::calib::{
    FloorPair, SEED_CALIBRATION_SIZE, SEED_FLOOR_PAIRS, SEED_FLOOR_Z_M,
};

/// A pinhole camera on the body. Camera axes: x right, y down, z along the optical axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    pub width: u32,
    pub height: u32,
    /// Focal length, px (square pixels).
    pub focal_px: f64,
    /// Principal point, px.
    pub cx: f64,
    pub cy: f64,
    /// Body ← camera.
    pub mount: Transform,
}

/// Camera axes looking straight ahead along body x: camera x = body −y, camera y = body −z.
fn forward_axes() -> Rotation3<f64> {
    Rotation3::from_matrix_unchecked(hexapod_kinematics::nalgebra::Matrix3::new(
        0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0,
    ))
}

impl PinholeCamera {
    /// A camera at `position` (body frame) looking ahead and down by `tilt` rad.
    pub fn looking_down(
        width: u32,
        height: u32,
        focal_px: f64,
        position: Vector3<f64>,
        tilt: f64,
    ) -> Self {
        let rot = Rotation3::from_axis_angle(&Vector3::y_axis(), tilt) * forward_axes();
        Self {
            width,
            height,
            focal_px,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
            mount: Transform::from_parts(Translation3::from(position), rot),
        }
    }

    /// Image point of a body-frame point, px; `None` behind the camera.
    pub fn project_body(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        let c = self.mount.inverse_transform_point(&Point3::from(*p));
        if c.z <= 1e-9 {
            return None;
        }
        Some(Vector2::new(
            self.focal_px * c.x / c.z + self.cx,
            self.focal_px * c.y / c.z + self.cy,
        ))
    }

    /// Direction of the ray through pixel coordinates (u, v), camera frame (not normalized).
    pub fn ray_camera(&self, u: f64, v: f64) -> Vector3<f64> {
        Vector3::new(
            (u - self.cx) / self.focal_px,
            (v - self.cy) / self.focal_px,
            1.0,
        )
    }

    /// Where the ray through (u, v) meets the plane z = `floor_z` of the body frame.
    pub fn floor_point(&self, u: f64, v: f64, floor_z: f64) -> Option<Vector3<f64>> {
        let d = self.mount.rotation * self.ray_camera(u, v);
        let o = self.mount.translation.vector;
        if d.z.abs() < 1e-12 {
            return None;
        }
        let t = (floor_z - o.z) / d.z;
        (t > 0.0).then(|| o + d * t)
    }

    /// The camera's 3 × 4 projection matrix (body frame, m → px), P̃₃₄ = 1: what a calibration
    /// of this camera would give, for the vision crate's floor projection.
    pub fn projection(&self) -> hexapod_vision::ProjectionMatrix {
        let k = hexapod_kinematics::nalgebra::Matrix3::new(
            self.focal_px,
            0.0,
            self.cx,
            0.0,
            self.focal_px,
            self.cy,
            0.0,
            0.0,
            1.0,
        );
        hexapod_vision::ProjectionMatrix::from_camera(&k, &self.mount.inverse().to_homogeneous())
    }

    /// The same camera delivering frames of another size: the sensor is binned by `scale`
    /// (0.5 for the seed's 176 × 143 frames from the 352 × 288 sensor, the last row cropped),
    /// so the intrinsics scale and the pixels stay square.
    pub fn scaled(&self, scale: f64, width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            focal_px: self.focal_px * scale,
            // Pixel centres: continuous coordinate c maps to (c + 0.5) s − 0.5.
            cx: (self.cx + 0.5) * scale - 0.5,
            cy: (self.cy + 0.5) * scale - 0.5,
            mount: self.mount,
        }
    }
}

/// How well a fitted camera reproduces the calibration pairs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitReport {
    pub rms_px: f64,
    pub max_px: f64,
    pub iterations: usize,
}

/// Why a camera could not be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    #[error("a camera fit needs at least 4 floor pairs for its 7 parameters, got {0}")]
    TooFewPairs(usize),
    #[error("the camera fit did not converge: {0}")]
    NoConvergence(String),
}

/// Parameters: focal length, mount position (3), mount rotation vector (3). The principal point
/// stays at the image centre: a single view of a plane cannot separate it from the mount's
/// rotation (the fit then drifts to a lopsided lens), and a simulated lens is centred.
const N_PARAMS: usize = 7;

fn camera_from(params: &[f64; N_PARAMS], width: u32, height: u32) -> PinholeCamera {
    let rot = Rotation3::new(Vector3::new(params[4], params[5], params[6])) * forward_axes();
    PinholeCamera {
        width,
        height,
        focal_px: params[0],
        cx: width as f64 / 2.0,
        cy: height as f64 / 2.0,
        mount: Transform::from_parts(Translation3::new(params[1], params[2], params[3]), rot),
    }
}

fn residuals(
    params: &[f64; N_PARAMS],
    pairs: &[FloorPair],
    floor_z: f64,
    w: u32,
    h: u32,
) -> DVector<f64> {
    let cam = camera_from(params, w, h);
    let mut r = DVector::zeros(2 * pairs.len());
    for (i, p) in pairs.iter().enumerate() {
        let x = Vector3::new(p.floor_m[0], p.floor_m[1], floor_z);
        match cam.project_body(&x) {
            Some(uv) => {
                r[2 * i] = uv.x - p.image_px[0];
                r[2 * i + 1] = uv.y - p.image_px[1];
            }
            None => {
                r[2 * i] = 1e4;
                r[2 * i + 1] = 1e4;
            }
        }
    }
    r
}

/// Fit a pinhole camera (focal length, mount position and orientation; principal point at the
/// image centre) to
/// floor calibration pairs by Levenberg–Marquardt, starting from `initial`.
pub fn fit_to_floor(
    pairs: &[FloorPair],
    floor_z: f64,
    initial: &PinholeCamera,
) -> Result<(PinholeCamera, FitReport), FitError> {
    if pairs.len() < 4 {
        return Err(FitError::TooFewPairs(pairs.len()));
    }
    let (w, h) = (initial.width, initial.height);
    let r0 = initial.mount.rotation * forward_axes().inverse();
    let rv = r0.scaled_axis();
    let t = initial.mount.translation.vector;
    let mut p = [initial.focal_px, t.x, t.y, t.z, rv.x, rv.y, rv.z];
    let mut r = residuals(&p, pairs, floor_z, w, h);
    let mut cost = r.norm_squared();
    let mut lambda = 1e-3;
    let mut iterations = 0;
    for it in 0..500 {
        iterations = it + 1;
        let mut jac = DMatrix::zeros(r.len(), N_PARAMS);
        for k in 0..N_PARAMS {
            let step = 1e-6 * p[k].abs().max(1e-2);
            let (mut pp, mut pm) = (p, p);
            pp[k] += step;
            pm[k] -= step;
            let col = (residuals(&pp, pairs, floor_z, w, h) - residuals(&pm, pairs, floor_z, w, h))
                / (2.0 * step);
            jac.set_column(k, &col);
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let mut improved = false;
        for _ in 0..20 {
            let mut a = jtj.clone();
            for k in 0..N_PARAMS {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-9);
            }
            let Some(delta) = a.lu().solve(&(-&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let mut cand = p;
            for k in 0..N_PARAMS {
                cand[k] += delta[k];
            }
            let rc = residuals(&cand, pairs, floor_z, w, h);
            let c = rc.norm_squared();
            if c < cost {
                let gain = cost - c;
                p = cand;
                r = rc;
                cost = c;
                lambda = (lambda / 3.0).max(1e-12);
                improved = true;
                if gain < 1e-12 * cost.max(1e-12) {
                    break;
                }
                break;
            }
            lambda *= 4.0;
        }
        if !improved || jtr.norm() < 1e-10 {
            break;
        }
    }
    if !cost.is_finite() {
        return Err(FitError::NoConvergence(format!("cost {cost}")));
    }
    let n = pairs.len() as f64;
    let per_point: Vec<f64> = (0..pairs.len())
        .map(|i| (r[2 * i].powi(2) + r[2 * i + 1].powi(2)).sqrt())
        .collect();
    let report = FitReport {
        rms_px: (cost / n).sqrt(),
        max_px: per_point.iter().cloned().fold(0.0, f64::max),
        iterations,
    };
    if report.max_px > 100.0 {
        return Err(FitError::NoConvergence(format!(
            "largest reprojection error {:.1} px",
            report.max_px
        )));
    }
    Ok((camera_from(&p, w, h), report))
}

/// The seed's camera: fitted to Table D.1 at the calibration resolution (352 × 288).
pub fn seed_camera() -> Result<(PinholeCamera, FitReport), FitError> {
    let (w, h) = SEED_CALIBRATION_SIZE;
    // Start: on the body's front, 10 cm up, looking 45° down, ~50° horizontal field of view.
    let initial = PinholeCamera::looking_down(w, h, 380.0, Vector3::new(0.10, 0.0, 0.10), 0.8);
    fit_to_floor(&SEED_FLOOR_PAIRS, SEED_FLOOR_Z_M, &initial)
}
