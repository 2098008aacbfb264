//! How the detector's goal points (image px) reach the floor (body frame, m).

use hexapod_kinematics::nalgebra::Vector2;
use hexapod_vision::ProjectionMatrix;
use hexapod_vision::calib::{FloorMap, floor_plane};

/// How image points reach the floor.
#[derive(Debug, Clone, Copy)]
pub enum Projection {
    /// A calibrated camera: follows the body height (and attitude, when known).
    Camera(ProjectionMatrix),
    /// A floor-only calibration (the seed's, on the real robot).
    Floor(FloorMap),
}

impl Projection {
    /// The floor point (body frame x, y) imaged at `uv` with the body `height` m above a level
    /// floor; `None` on the horizon.
    pub fn floor_point(&self, uv: &Vector2<f64>, height: f64) -> Option<Vector2<f64>> {
        let p = match self {
            Projection::Camera(p) => p.back_project(uv, &floor_plane(height, 0.0, 0.0)),
            Projection::Floor(m) => m.to_floor(uv, height, 0.0, 0.0),
        };
        p.map(|p| p.xy())
    }
}
