//! The ground truth's judge of a simulated mission.
//!
//! The mission claims goals from what the robot sees and its dead reckoning; in simulation the
//! true pose is known. [`Judge`] is fed, every control tick, the true body position and the
//! number of goals the mission claims so far, and checks every claim against the course: a goal
//! is *truly reached* when, at the tick the mission claims it, the body centre is within the
//! capture radius of the goal's point. A claim without truth behind it is a *false arrival*.
//!
//! - A node goal's point is the node. At a crossroad or a dead end the mission walks onto the
//!   node, which is then under the body: the radius is [`CAPTURE_NODE_M`]. A goal on a line has
//!   no crossroad to fix it and is reached by the estimate along the tape: [`CAPTURE_LINE_M`].
//! - An edge goal is reached at the edge's far end as travelled: the claim is true when the
//!   body is within the radius of one of the edge's ends and the body truly walked the edge
//!   (its centre came within [`EDGE_VISIT_M`] of the edge's midpoint since the previous claim).
//!
//! The judge never feeds anything back to the controller: it only reads the simulator's state.

use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::transfer::EdgeEnd;
use hexapod_nav::{Course, Goal};
use serde::Serialize;

/// Capture radius at a crossroad or a dead end, m: the node is under the body.
pub const CAPTURE_NODE_M: f64 = 0.15;
/// Capture radius of a goal on a line, m: reached by the estimate along the tape.
pub const CAPTURE_LINE_M: f64 = 0.20;
/// An edge goal's edge counts as walked when the body centre came this near its midpoint, m.
pub const EDGE_VISIT_M: f64 = 0.15;

/// The capture radius at node index `n`: [`CAPTURE_NODE_M`] where the robot sees the node (a
/// crossroad, or the line's end), else [`CAPTURE_LINE_M`].
pub fn capture_radius(course: &Course, n: usize) -> f64 {
    match course.edge_end(n) {
        EdgeEnd::Crossroad | EdgeEnd::LineEnd => CAPTURE_NODE_M,
        EdgeEnd::PassThrough | EdgeEnd::Untaped => CAPTURE_LINE_M,
    }
}

/// The judge's verdict on one goal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalVerdict {
    /// The goal as given (a node id or an edge name).
    pub goal: String,
    /// The capture radius it is judged with, m.
    pub capture_radius_m: f64,
    /// When the mission claimed it, s (None: never claimed).
    pub claimed_s: Option<f64>,
    /// The body centre's true distance from the goal's point at the claim, m.
    pub claimed_distance_m: Option<f64>,
    /// The edge the body was truly nearest at the claim (its tape, or the straight line of an
    /// off-line edge).
    pub claimed_true_edge: Option<String>,
    /// How far past the goal the body was at the claim, along its direction of travel, m
    /// (negative: short of it).
    pub claimed_past_m: Option<f64>,
    /// Whether the claim is backed by the truth.
    pub reached: bool,
    /// When the body first came within the capture radius (since the previous claim), s: the
    /// true arrival, whether or not the mission noticed it.
    pub true_arrival_s: Option<f64>,
    /// The closest the body came to the goal's point since the previous claim, m.
    pub closest_m: f64,
}

/// The judge's summary of a mission.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Goals the mission counted as reached.
    pub goals_claimed: usize,
    /// Claims the truth backs: true arrivals within the capture radius.
    pub goals_reached: usize,
    /// Claims the truth refutes.
    pub false_arrivals: usize,
    pub goals: Vec<GoalVerdict>,
}

impl Verdict {
    /// Every goal truly reached.
    pub fn all_reached(&self) -> bool {
        self.goals_reached == self.goals.len()
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Target {
    Node(Vector2<f64>),
    /// The edge's two ends and its midpoint; `visited` once the body passed the midpoint.
    Edge {
        ends: [Vector2<f64>; 2],
        middle: Vector2<f64>,
        visited: bool,
    },
    /// A goal that is not on the course (the mission refuses it before the run).
    Unknown,
}

/// Judges a mission's claims against the simulator's true pose; see the module's doc.
#[derive(Debug, Clone, PartialEq)]
pub struct Judge {
    targets: Vec<Target>,
    verdicts: Vec<GoalVerdict>,
    claimed: usize,
    /// The course's edges as polylines (tapes sampled every 5 cm, off-line edges straight),
    /// for the true edge at a claim.
    edges: Vec<(String, Vec<Vector2<f64>>)>,
    /// Which edges are taped lines (the others are walked blind).
    taped: Vec<bool>,
    /// The current and the longest stretch with the body off the edge the mission believes it
    /// follows, s.
    wrong_now_s: f64,
    wrong_longest_s: f64,
    /// Where the body was some 0.2 m of walking ago and before that: its direction of travel.
    trail: [Vector2<f64>; 2],
}

/// The body is on another line than the believed edge's when that edge's tape is farther than
/// this, m (the tracker keeps the body within a few centimetres of the tape).
pub const WRONG_EDGE_M: f64 = 0.3;

impl Judge {
    pub fn new(course: &Course, goals: &[Goal]) -> Judge {
        let mut targets = Vec::with_capacity(goals.len());
        let mut verdicts = Vec::with_capacity(goals.len());
        for g in goals {
            let (target, radius, name) = match g {
                Goal::Node(id) => match course.node_index(*id) {
                    Some(i) => (
                        Target::Node(course.nodes[i].position),
                        capture_radius(course, i),
                        id.to_string(),
                    ),
                    None => (Target::Unknown, CAPTURE_NODE_M, id.to_string()),
                },
                Goal::Edge(name) => match course.edges.iter().find(|e| &e.name == name) {
                    Some(e) => {
                        let (a, b) = (course.nodes[e.from].position, course.nodes[e.to].position);
                        let middle = e
                            .tape
                            .as_ref()
                            .map_or(0.5 * (a + b), |t| t.point_at(0.5 * t.length()));
                        let r = capture_radius(course, e.from).max(capture_radius(course, e.to));
                        (
                            Target::Edge {
                                ends: [a, b],
                                middle,
                                visited: false,
                            },
                            r,
                            name.clone(),
                        )
                    }
                    None => (Target::Unknown, CAPTURE_NODE_M, name.clone()),
                },
            };
            targets.push(target);
            verdicts.push(GoalVerdict {
                goal: name,
                capture_radius_m: radius,
                claimed_s: None,
                claimed_distance_m: None,
                claimed_true_edge: None,
                claimed_past_m: None,
                reached: false,
                true_arrival_s: None,
                closest_m: f64::INFINITY,
            });
        }
        let edges = course
            .edges
            .iter()
            .map(|e| {
                let pts = match &e.tape {
                    Some(t) => {
                        let n = (t.length() / 0.05).ceil().max(1.0) as usize;
                        (0..=n)
                            .map(|k| t.point_at(t.length() * k as f64 / n as f64))
                            .collect()
                    }
                    None => vec![course.nodes[e.from].position, course.nodes[e.to].position],
                };
                (e.name.clone(), pts)
            })
            .collect();
        Judge {
            targets,
            verdicts,
            claimed: 0,
            edges,
            taped: course.edges.iter().map(|e| e.tape.is_some()).collect(),
            wrong_now_s: 0.0,
            wrong_longest_s: 0.0,
            trail: [Vector2::new(f64::NAN, f64::NAN); 2],
        }
    }

    /// The edge whose line (tape, or straight line when off-line) is nearest `p`.
    pub fn true_edge(&self, p: &Vector2<f64>) -> Option<&str> {
        self.edges
            .iter()
            .map(|(name, pts)| (name, polyline_distance(pts, p)))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(n, _)| n.as_str())
    }

    /// One control tick of `dt` s while the mission believes it follows edge index `edge`'s
    /// line: the time the body is truly off that line (further than [`WRONG_EDGE_M`]) is a
    /// wrong branch the mission has not noticed.
    pub fn observe_belief(&mut self, dt: f64, p: Vector2<f64>, edge: Option<usize>) {
        let off = edge
            .filter(|&e| self.taped.get(e).copied().unwrap_or(false))
            .map(|e| polyline_distance(&self.edges[e].1, &p) > WRONG_EDGE_M)
            .unwrap_or(false);
        if off {
            self.wrong_now_s += dt;
            self.wrong_longest_s = self.wrong_longest_s.max(self.wrong_now_s);
        } else {
            self.wrong_now_s = 0.0;
        }
    }

    /// The longest stretch the body was off the line the mission believed it followed, s.
    pub fn wrong_edge_s(&self) -> f64 {
        self.wrong_longest_s
    }

    fn distance(&self, i: usize, p: &Vector2<f64>) -> f64 {
        match &self.targets[i] {
            Target::Node(q) => (q - p).norm(),
            Target::Edge { ends, .. } => (ends[0] - p).norm().min((ends[1] - p).norm()),
            Target::Unknown => f64::INFINITY,
        }
    }

    /// One control tick: the true body centre `p` at `time_s`, and the number of goals the
    /// mission has claimed so far (it only grows).
    pub fn observe(&mut self, time_s: f64, p: Vector2<f64>, claimed: usize) {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return;
        }
        let claimed = claimed.min(self.targets.len());
        if !(self.trail[1] - p).norm().is_finite() || (self.trail[1] - p).norm() >= 0.2 {
            self.trail = [self.trail[1], p];
        }
        // The goal being pursued: its closest approach and first true arrival.
        if let Some(i) = (self.claimed < self.targets.len()).then_some(self.claimed) {
            let d = self.distance(i, &p);
            if let Target::Edge {
                middle, visited, ..
            } = &mut self.targets[i]
                && (*middle - p).norm() <= EDGE_VISIT_M
            {
                *visited = true;
            }
            let v = &mut self.verdicts[i];
            v.closest_m = v.closest_m.min(d);
            if v.true_arrival_s.is_none() && d <= v.capture_radius_m {
                v.true_arrival_s = Some(time_s);
            }
        }
        while self.claimed < claimed {
            let i = self.claimed;
            let d = self.distance(i, &p);
            let visited = match &self.targets[i] {
                Target::Edge { visited, .. } => *visited,
                Target::Node(_) => true,
                Target::Unknown => false,
            };
            let edge = self.true_edge(&p).map(str::to_owned);
            let dir = p - self.trail[0];
            let past = match &self.targets[i] {
                Target::Node(q) if dir.norm() > 0.05 => Some((p - q).dot(&dir.normalize())),
                _ => None,
            };
            let v = &mut self.verdicts[i];
            v.claimed_past_m = past;
            v.claimed_s = Some(time_s);
            v.claimed_distance_m = Some(d);
            v.claimed_true_edge = edge;
            v.closest_m = v.closest_m.min(d);
            v.reached = visited && d <= v.capture_radius_m;
            self.claimed += 1;
        }
    }

    /// Goals claimed so far.
    pub fn claimed(&self) -> usize {
        self.claimed
    }

    /// The verdict so far.
    pub fn verdict(&self) -> Verdict {
        let reached = self.verdicts.iter().filter(|v| v.reached).count();
        Verdict {
            goals_claimed: self.claimed,
            goals_reached: reached,
            false_arrivals: self.claimed - reached,
            goals: self.verdicts.clone(),
        }
    }
}

/// Distance from `p` to a polyline, m.
fn polyline_distance(pts: &[Vector2<f64>], p: &Vector2<f64>) -> f64 {
    pts.windows(2)
        .map(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = b - a;
            let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            (a + ab * t - p).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn course() -> Course {
        Course::test_course()
    }

    #[test]
    fn a_claim_at_the_node_is_reached_and_one_away_is_false() {
        let c = course();
        // Node 2 is the east cross (3.1, 1.5); node 3 the north goal on the loop (1.8, 2.7).
        let mut j = Judge::new(&c, &[Goal::Node(2), Goal::Node(3)]);
        assert_eq!(j.verdicts[0].capture_radius_m, CAPTURE_NODE_M);
        assert_eq!(j.verdicts[1].capture_radius_m, CAPTURE_LINE_M);
        j.observe(1.0, Vector2::new(3.0, 1.45), 0);
        j.observe(2.0, Vector2::new(3.05, 1.5), 1);
        // Claimed 0.4 m short of node 3: false.
        j.observe(3.0, Vector2::new(1.4, 2.7), 2);
        let v = j.verdict();
        assert_eq!(
            (v.goals_claimed, v.goals_reached, v.false_arrivals),
            (2, 1, 1)
        );
        assert!(v.goals[0].reached);
        assert_eq!(v.goals[0].true_arrival_s, Some(1.0));
        assert!(!v.goals[1].reached);
        assert!((v.goals[1].claimed_distance_m.unwrap() - 0.4).abs() < 1e-12);
        assert!(!v.all_reached());
    }

    #[test]
    fn an_unclaimed_arrival_is_recorded_but_not_reached() {
        let c = course();
        let mut j = Judge::new(&c, &[Goal::Node(3)]);
        j.observe(5.0, Vector2::new(1.8, 2.75), 0);
        let v = j.verdict();
        assert_eq!((v.goals_claimed, v.goals_reached), (0, 0));
        assert_eq!(v.goals[0].true_arrival_s, Some(5.0));
    }

    #[test]
    fn an_edge_goal_needs_the_edge_walked() {
        let c = course();
        let e = c.edges.iter().find(|e| e.name == "b").unwrap();
        let far = c.nodes[e.to].position;
        // Claimed at the far end without passing the middle: false.
        let mut j = Judge::new(&c, &[Goal::Edge("b".into())]);
        j.observe(1.0, far, 1);
        assert_eq!(j.verdict().false_arrivals, 1);
        // Through the middle, then at the end: reached.
        let mid = e
            .tape
            .as_ref()
            .unwrap()
            .point_at(e.tape.as_ref().unwrap().length() / 2.0);
        let mut j = Judge::new(&c, &[Goal::Edge("b".into())]);
        j.observe(1.0, mid, 0);
        j.observe(2.0, far, 1);
        assert_eq!(j.verdict().goals_reached, 1);
    }

    #[test]
    fn the_true_edge_is_the_nearest_tape() {
        let c = course();
        let j = Judge::new(&c, &[]);
        let e = c.edges.iter().find(|e| e.name == "b").unwrap();
        let t = e.tape.as_ref().unwrap();
        let p = t.point_at(0.3 * t.length()) + Vector2::new(0.01, 0.0);
        assert_eq!(j.true_edge(&p), Some("b"));
    }

    #[test]
    fn a_body_off_the_believed_line_is_a_wrong_branch() {
        let c = course();
        let b = c.edges.iter().position(|e| e.name == "b").unwrap();
        let t = c.edges[b].tape.as_ref().unwrap();
        let on = t.point_at(0.5 * t.length());
        let mut j = Judge::new(&c, &[]);
        for _ in 0..100 {
            j.observe_belief(0.02, on, Some(b));
        }
        assert_eq!(j.wrong_edge_s(), 0.0);
        // 1 m away from every point of edge b (the loop's west side is at x = 0.4).
        for _ in 0..100 {
            j.observe_belief(0.02, Vector2::new(2.0, 2.0), Some(b));
        }
        assert!((j.wrong_edge_s() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn unknown_goals_and_non_finite_positions_never_count() {
        let c = course();
        let mut j = Judge::new(&c, &[Goal::Node(999)]);
        j.observe(1.0, Vector2::new(f64::NAN, 0.0), 1);
        assert_eq!(j.verdict().goals_claimed, 0);
        j.observe(1.0, Vector2::new(0.0, 0.0), 5);
        let v = j.verdict();
        assert_eq!(
            (v.goals_claimed, v.goals_reached, v.false_arrivals),
            (1, 0, 1)
        );
    }
}
