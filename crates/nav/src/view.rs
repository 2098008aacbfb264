//! What the robot sees of the line between camera frames: the goal points on the floor (body
//! frame), the near and far point to track, the crossroad flag, and dead reckoning that keeps
//! the points where they are on the floor while the body moves.

use hexapod_kinematics::nalgebra::{Rotation2, Vector2};

use crate::line_tracker::TapeEstimate;
use crate::motion::{Exits, LinePoints, Perception};

/// The newest floor points, carried along with the body's motion.
#[derive(Debug, Clone, Default)]
pub struct LineView {
    /// Floor points of the last frame, moved with the body since (body frame, m).
    points: Vec<Vector2<f64>>,
    /// Where the line ends in view, moved with the body like the points.
    end: Option<Vector2<f64>>,
    crossroad: bool,
    seen: bool,
    /// Tape points where the line entered the view (the near goal point of past frames),
    /// oldest first, moved with the body: the tape the robot has walked onto.
    trail: Vec<Vector2<f64>>,
    /// Frames in a row whose goal points did not continue the trail.
    trail_misses: u32,
    /// The floor's colour in the last frame.
    floor_rgb: Option<[f64; 3]>,
}

/// A new near point is added to the trail once it is this far from the newest one, m.
const TRAIL_SPACING_M: f64 = 0.005;
/// A near point farther than this from the newest trail point starts a new trail: the view
/// has moved onto another tape (a branch, or the line found again elsewhere), m.
const TRAIL_JUMP_M: f64 = 0.04;
/// After this many frames in a row without a goal point that continues the trail, the trail
/// starts anew from the near point.
const TRAIL_RESTART_FRAMES: u32 = 3;
/// Only goal points this near the body centre continue the trail, m: where the tape enters
/// the view (the seed's camera sees the floor from 0.11 m ahead), not where it leaves it far
/// ahead, whose place after the body's dead-reckoned motion is less certain.
const TRAIL_REACH_M: f64 = 0.3;
/// Trail points this far behind the body centre are forgotten, m.
const TRAIL_BEHIND_M: f64 = 0.15;
/// The tape estimate needs a trail spanning at least this much, m.
const TRAIL_MIN_SPAN_M: f64 = 0.06;
/// A trail that strays from its fitted parabola by more than this (root mean square) is not
/// one smooth tape, m.
const TRAIL_MAX_RMS_M: f64 = 0.004;
/// Nor is a trail bending more sharply than this, 1/m: the course has no curve of less than
/// 0.5 m radius (2 /m).
const TRAIL_MAX_CURVATURE_PER_M: f64 = 3.0;
/// Most trail points kept.
const TRAIL_POINTS: usize = 64;

impl LineView {
    pub fn new() -> Self {
        Self {
            points: Vec::with_capacity(16),
            trail: Vec::with_capacity(TRAIL_POINTS),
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
        if crossroad {
            // The near goal point may lie on any of the branches.
            self.trail.clear();
        } else {
            self.extend_trail();
        }
    }

    /// Continue the trail with the goal point nearest its newest point, or start it anew from
    /// the near point when no goal has continued it for [`TRAIL_RESTART_FRAMES`] frames.
    fn extend_trail(&mut self) {
        let Some(near) = self.near().filter(|p| p.norm() <= TRAIL_REACH_M) else {
            self.trail_misses += 1;
            return;
        };
        let next = match self.trail.last() {
            None => near,
            Some(last) => {
                let (next, gap) = self
                    .points
                    .iter()
                    .filter(|p| p.norm() <= TRAIL_REACH_M)
                    .map(|p| (*p, (p - last).norm()))
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((near, f64::INFINITY));
                if gap < TRAIL_SPACING_M {
                    self.trail_misses = 0;
                    return;
                }
                if gap > TRAIL_JUMP_M {
                    self.trail_misses += 1;
                    if self.trail_misses < TRAIL_RESTART_FRAMES {
                        return;
                    }
                    self.trail.clear();
                    near
                } else {
                    next
                }
            }
        };
        self.trail_misses = 0;
        if self.trail.len() == TRAIL_POINTS {
            self.trail.remove(0);
        }
        self.trail.push(next);
    }

    /// The near goal point P1: the one nearest the robot.
    fn near(&self) -> Option<Vector2<f64>> {
        self.points
            .iter()
            .min_by(|a, b| a.norm().total_cmp(&b.norm()))
            .copied()
    }

    /// The trail of tape points the near point has passed over, oldest first, body frame, m.
    pub fn trail(&self) -> &[Vector2<f64>] {
        &self.trail
    }

    /// The body moved by `d` (m, its frame at the start of the motion) and turned by `turn`
    /// (rad): keep the points where they are on the floor.
    pub fn moved(&mut self, d: Vector2<f64>, turn: f64) {
        let r = Rotation2::new(-turn);
        for p in self
            .points
            .iter_mut()
            .chain(self.end.as_mut())
            .chain(self.trail.iter_mut())
        {
            *p = r * (*p - d);
        }
        let behind = self
            .trail
            .iter()
            .take_while(|p| p.x < -TRAIL_BEHIND_M)
            .count();
        self.trail.drain(..behind);
    }

    /// The floor points, body frame, m.
    pub fn points(&self) -> &[Vector2<f64>] {
        &self.points
    }

    /// The mission's perception: near point P1 = the goal nearest the robot, far point P2 = of
    /// the others the one most nearly straight ahead (the same point when only one is seen).
    /// The floor's colour the last frame saw just ahead (see `hexapod_vision::floor_colour`).
    pub fn set_floor(&mut self, rgb: Option<[f64; 3]>) {
        self.floor_rgb = rgb.filter(|c| c.iter().all(|v| v.is_finite()));
    }

    pub fn perception(&self, moved: Vector2<f64>, turned: f64) -> Perception {
        self.perception_aimed(moved, turned, 0.0)
    }

    /// [`LineView::perception`] with the far point the one most nearly in the direction `aim`
    /// (rad, body frame, positive left) rather than straight ahead: leaving a junction, the
    /// mission leans the choice towards its branch's side (see
    /// [`crate::mission::Mission::far_point_aim_rad`]).
    pub fn perception_aimed(&self, moved: Vector2<f64>, turned: f64, aim: f64) -> Perception {
        let line = if self.seen
            && let Some(near) = self.near()
        {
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
            Some(LinePoints {
                near,
                far,
                tape: TapeEstimate::fit(
                    &self.trail,
                    TRAIL_MIN_SPAN_M,
                    TRAIL_MAX_RMS_M,
                    TRAIL_MAX_CURVATURE_PER_M,
                ),
            })
        } else {
            None
        };
        Perception {
            line_end: line.and(self.end),
            floor_rgb: self.floor_rgb,
            line,
            crossroad: self.crossroad,
            moved,
            turned_rad: turned,
            exits: if self.seen && self.crossroad {
                Exits::new(&self.points)
            } else {
                Exits::default()
            },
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

    /// The tape estimate of the view's perception (the view sees a line).
    fn tape_of(v: &LineView) -> Option<TapeEstimate> {
        v.perception(Vector2::zeros(), 0.0).line.unwrap().tape
    }

    /// Walk `steps` of 1 cm along a straight tape 2 cm to the left, seeing its near point
    /// where it enters the view (0.11 m ahead) and its far point, in the frame after each step.
    fn walk_beside_a_tape(v: &mut LineView, steps: usize) {
        for _ in 0..steps {
            v.moved(Vector2::new(0.01, 0.0), 0.0);
            v.update([Vector2::new(0.11, 0.02), Vector2::new(0.6, 0.02)], false);
        }
    }

    #[test]
    fn the_trail_is_the_tape_the_body_walks_onto() {
        let mut v = LineView::new();
        walk_beside_a_tape(&mut v, 3);
        // Too short a trail yet: the seed's goal points alone.
        assert!(tape_of(&v).is_none());
        walk_beside_a_tape(&mut v, 27);
        // Near points only, carried back with the body, up to 0.15 m behind it.
        let trail = v.trail();
        assert!(
            trail
                .iter()
                .all(|p| (p.y - 0.02).abs() < 1e-12 && p.x <= 0.11 + 1e-12)
        );
        assert!(
            trail[0].x >= -TRAIL_BEHIND_M && trail[0].x < -0.14,
            "{:?}",
            trail[0]
        );
        let tape = tape_of(&v).unwrap();
        assert!((tape.offset_m - 0.02).abs() < 1e-9, "{tape:?}");
        assert!(tape.heading_rad.abs() < 1e-9 && tape.curvature_per_m.abs() < 1e-6);
        // Turning in place by 0.1 rad left: the tape now runs 0.1 rad to the right.
        v.moved(Vector2::zeros(), 0.1);
        let tape = tape_of(&v).unwrap();
        assert!((tape.heading_rad + 0.1).abs() < 1e-9, "{tape:?}");
    }

    #[test]
    fn the_trail_keeps_to_its_tape() {
        let mut v = LineView::new();
        walk_beside_a_tape(&mut v, 20);
        let n = v.trail().len();
        // A frame with the far point only does not extend it, nor do two more; the trail
        // carries on when the near point comes back.
        for _ in 0..3 {
            v.moved(Vector2::new(0.01, 0.0), 0.0);
            v.update([Vector2::new(0.6, 0.02)], false);
        }
        assert_eq!(v.trail().len(), n);
        walk_beside_a_tape(&mut v, 1);
        assert_eq!(v.trail().len(), n + 1);
        // Another tape's near point 5 cm away is a jump: not taken at once, but after three
        // frames in a row it starts a new trail.
        for k in 0..3 {
            v.moved(Vector2::new(0.01, 0.0), 0.0);
            v.update([Vector2::new(0.11, -0.05)], false);
            assert_eq!(v.trail().len() == 1, k == 2, "frame {k}");
        }
        // A crossroad in view clears it: the near goal may lie on any branch.
        walk_beside_a_tape(&mut v, 10);
        v.update([Vector2::new(0.11, 0.02), Vector2::new(0.3, 0.13)], true);
        assert!(v.trail().is_empty());
        assert!(tape_of(&v).is_none());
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
