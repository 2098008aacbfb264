//! What the robot sees of the line between camera frames: the goal points on the floor (body
//! frame), the near and far point to track, the crossroad flag, and dead reckoning that keeps
//! the points where they are on the floor while the body moves.

use hexapod_kinematics::nalgebra::{Rotation2, Vector2};

use crate::motion::{LinePoints, Perception};

/// The newest floor points, carried along with the body's motion.
#[derive(Debug, Clone, Default)]
pub struct LineView {
    /// Floor points of the last frame, moved with the body since (body frame, m).
    points: Vec<Vector2<f64>>,
    /// Where the line ends in view, moved with the body like the points.
    end: Option<Vector2<f64>>,
    crossroad: bool,
    seen: bool,
}

impl LineView {
    pub fn new() -> Self {
        Self {
            points: Vec::with_capacity(16),
            ..Self::default()
        }
    }

    /// A new frame's goal points on the floor (body frame, m). Points behind the robot or
    /// beyond 2 m are projection artefacts, not the line, and are left out.
    pub fn update(
        &mut self,
        floor_points: impl IntoIterator<Item = Vector2<f64>>,
        crossroad: bool,
    ) {
        self.update_with_end(floor_points, crossroad, None);
    }

    /// [`LineView::update`] with where the line ends in view (a dead end), floor, body frame.
    pub fn update_with_end(
        &mut self,
        floor_points: impl IntoIterator<Item = Vector2<f64>>,
        crossroad: bool,
        end: Option<Vector2<f64>>,
    ) {
        self.end = end.filter(|p| p.x > 0.0 && p.norm() < 2.0 && p.iter().all(|v| v.is_finite()));
        self.points.clear();
        self.points.extend(
            floor_points
                .into_iter()
                .filter(|p| p.x > 0.0 && p.norm() < 2.0 && p.iter().all(|v| v.is_finite())),
        );
        self.crossroad = crossroad;
        self.seen = true;
    }

    /// The body moved by `d` (m, its frame at the start of the motion) and turned by `turn`
    /// (rad): keep the points where they are on the floor.
    pub fn moved(&mut self, d: Vector2<f64>, turn: f64) {
        let r = Rotation2::new(-turn);
        for p in self.points.iter_mut().chain(self.end.as_mut()) {
            *p = r * (*p - d);
        }
    }

    /// The floor points, body frame, m.
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// The mission's perception: near point P1 = the goal nearest the robot, far point P2 = of
    /// the others the one most nearly straight ahead (the same point when only one is seen).
    pub fn perception(&self, moved: Vector2<f64>, turned: f64) -> Perception {
        self.perception_aimed(moved, turned, 0.0)
    }

    /// [`LineView::perception`] with the far point the one most nearly in the direction `aim`
    /// (rad, body frame, positive left) rather than straight ahead: leaving a junction, the
    /// mission leans the choice towards its branch's side (see
    /// [`crate::mission::Mission::far_point_aim_rad`]).
    pub fn perception_aimed(&self, moved: Vector2<f64>, turned: f64, aim: f64) -> Perception {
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
                .min_by(|a, b| {
                    (a.y.atan2(a.x) - aim)
                        .abs()
                        .total_cmp(&(b.y.atan2(b.x) - aim).abs())
                })
                .copied()
                .unwrap_or(near);
            Some(LinePoints { near, far })
        } else {
            None
        };
        Perception {
            line_end: line.and(self.end),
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

    fn view(points: &[Vector2<f64>]) -> LineView {
        let mut v = LineView::new();
        v.update(points.iter().copied(), false);
        v
    }

    #[test]
    fn an_aim_leans_the_far_point_choice() {
        let v = view(&[
            Vector2::new(0.2, 0.0),
            Vector2::new(0.45, 0.12),
            Vector2::new(0.45, -0.1),
        ]);
        let far = |aim: f64| {
            v.perception_aimed(Vector2::zeros(), 0.0, aim)
                .line
                .unwrap()
                .far
        };
        // Straight ahead the right-hand point is nearer in angle; aimed left, the left one.
        assert_eq!(far(0.0), Vector2::new(0.45, -0.1));
        assert_eq!(far(0.3), Vector2::new(0.45, 0.12));
        assert_eq!(far(-0.3), Vector2::new(0.45, -0.1));
    }

    #[test]
    fn near_is_closest_and_far_is_most_nearly_ahead() {
        let v = view(&[
            Vector2::new(0.45, 0.2),
            Vector2::new(0.2, 0.01),
            Vector2::new(0.46, -0.01),
        ]);
        let line = v.perception(Vector2::zeros(), 0.0).line.expect("a line");
        assert_eq!(line.near, Vector2::new(0.2, 0.01));
        assert_eq!(line.far, Vector2::new(0.46, -0.01));
        assert!(
            LineView::new()
                .perception(Vector2::zeros(), 0.0)
                .line
                .is_none()
        );
        // Behind the robot, too far, or not finite: not the line.
        let v = view(&[
            Vector2::new(-0.1, 0.0),
            Vector2::new(3.0, 0.0),
            Vector2::new(f64::NAN, 0.0),
        ]);
        assert!(v.points().is_empty());
    }

    #[test]
    fn points_stay_put_on_the_floor_while_the_body_moves() {
        let mut v = view(&[Vector2::new(0.3, 0.0)]);
        v.moved(Vector2::new(0.1, 0.0), 0.0);
        assert!((v.points()[0] - Vector2::new(0.2, 0.0)).norm() < 1e-12);
        // Turning left by 90° puts a point ahead on the right.
        v.moved(Vector2::zeros(), std::f64::consts::FRAC_PI_2);
        assert!((v.points()[0] - Vector2::new(0.0, -0.2)).norm() < 1e-12);
    }
}
