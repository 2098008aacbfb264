//! From the detector's goal points to what the mission perceives: the points on the floor (body
//! frame), the near and far point to track, a crossroad flag, and dead reckoning that keeps the
//! points current between camera frames.

use hexapod_kinematics::nalgebra::{Rotation2, Vector2};
use hexapod_nav::mission::{LinePoints, Perception};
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

/// The perception state between frames.
#[derive(Debug, Clone)]
pub struct Tracker {
    projection: Projection,
    /// Floor points of the last frame, moved with the body since (body frame, m).
    points: Vec<Vector2<f64>>,
    crossroad: bool,
    seen: bool,
}

impl Tracker {
    pub fn new(projection: Projection) -> Self {
        Self {
            projection,
            points: Vec::with_capacity(16),
            crossroad: false,
            seen: false,
        }
    }

    /// A new detection, its goal points in input-image px; the body stands `height` m above the
    /// floor.
    pub fn update(&mut self, goals_input: &[Vector2<f64>], crossroad: bool, height: f64) {
        self.points.clear();
        for g in goals_input {
            let p = match &self.projection {
                Projection::Camera(p) => p.back_project(g, &floor_plane(height, 0.0, 0.0)),
                Projection::Floor(m) => m.to_floor(g, height, 0.0, 0.0),
            };
            // A point behind the robot or beyond 2 m is a projection artefact, not the line.
            if let Some(p) = p
                && p.x > 0.0
                && p.xy().norm() < 2.0
            {
                self.points.push(p.xy());
            }
        }
        self.crossroad = crossroad;
        self.seen = true;
    }

    /// The body moved by `d` (m, its frame) and turned by `turn` (rad): keep the points where
    /// they are on the floor.
    pub fn moved(&mut self, d: Vector2<f64>, turn: f64) {
        let r = Rotation2::new(-turn);
        for p in &mut self.points {
            *p = r * (*p - d);
        }
    }

    /// The perception for the mission: near point P1 = the goal nearest the robot, far point
    /// P2 = of the others the one most nearly straight ahead.
    pub fn perception(&self, moved: Vector2<f64>, turned: f64) -> Perception {
        let line = if self.seen && !self.points.is_empty() {
            let near = *self
                .points
                .iter()
                .min_by(|a, b| a.norm().total_cmp(&b.norm()))
                .unwrap_or(&self.points[0]);
            let far = self
                .points
                .iter()
                .filter(|p| (**p - near).norm() > 1e-6)
                .min_by(|a, b| a.y.atan2(a.x).abs().total_cmp(&b.y.atan2(b.x).abs()))
                .copied()
                .unwrap_or(near);
            Some(LinePoints { near, far })
        } else {
            None
        };
        Perception {
            line,
            crossroad: self.crossroad,
            moved,
            turned_rad: turned,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hexapod_kinematics::nalgebra::Matrix3x4;

    fn tracker_with(points: &[Vector2<f64>]) -> Tracker {
        let mut t = Tracker::new(Projection::Camera(ProjectionMatrix(Matrix3x4::identity())));
        t.points.extend_from_slice(points);
        t.seen = true;
        t
    }

    #[test]
    fn near_is_closest_and_far_is_most_nearly_ahead() {
        let t = tracker_with(&[
            Vector2::new(0.45, 0.2),
            Vector2::new(0.2, 0.01),
            Vector2::new(0.46, -0.01),
        ]);
        let p = t.perception(Vector2::zeros(), 0.0);
        let line = p.line.expect("a line");
        assert_eq!(line.near, Vector2::new(0.2, 0.01));
        assert_eq!(line.far, Vector2::new(0.46, -0.01));
        assert!(
            tracker_with(&[])
                .perception(Vector2::zeros(), 0.0)
                .line
                .is_none()
        );
    }

    #[test]
    fn points_stay_put_on_the_floor_while_the_body_moves() {
        let mut t = tracker_with(&[Vector2::new(0.3, 0.0)]);
        t.moved(Vector2::new(0.1, 0.0), 0.0);
        assert!((t.points[0] - Vector2::new(0.2, 0.0)).norm() < 1e-12);
        // Turning left by 90° puts a point ahead on the right.
        t.moved(Vector2::zeros(), std::f64::consts::FRAC_PI_2);
        assert!((t.points[0] - Vector2::new(0.0, -0.2)).norm() < 1e-12);
    }
}
