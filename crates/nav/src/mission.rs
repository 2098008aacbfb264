//! The mission layers of seed §14 (Fig. 14.2) above motion management: goal management, path
//! management, transfer management and localization, and [`Mission`], which stacks them with
//! the [motion layer](crate::motion) into one `step(perception, dt) -> gait command`.
//!
//! * Goal management (§14.3): the goals in the given order, no reordering; the last goal ends
//!   the run.
//! * Path management (§14.4): A* from the current node to the goal node, or the shortest route
//!   through the goal edge; re-plans when localization puts the robot somewhere else.
//! * Transfer management (§14.5): runs the command queue of each edge of the route.
//! * Localization (§13.2): the position snaps to a node whenever a crossroad is seen. Which
//!   node: the seed assumes "the perceived crossroad is the correct node"; here that is the
//!   expected end of the edge when the dead-reckoned position (odometry since the last node,
//!   plus the camera's look-ahead) is within [`MissionConfig::expected_radius_m`] of it, else
//!   the crossroad node nearest the dead-reckoned position — a wrong node, which triggers a
//!   re-plan — if it is within [`RELOCALIZE_RADIUS_M`] (plus [`RELOCALIZE_DRIFT`] of the
//!   distance since the last fix) of it, or clearly the nearest (see
//!   [`RELOCALIZE_CLEAR_RATIO`]); else the robot is lost and the mission stops.
//!   Crossroads count only while the robot follows a line (walking blind it may cross other
//!   tapes).

use std::sync::Arc;

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::{Matrix2, Rotation2, Vector2};
use thiserror::Error;

use crate::astar::{Graph, PlanError, Route};
use crate::course::{Bend, Course, EdgeKind, Material, Traversal, wrap_angle};
use crate::motion::{
    Debounce, MotionAction, MotionCommand, MotionConfig, MotionFailure, MotionManager,
    MotionOutput, MotionStatus,
};
pub use crate::motion::{LinePoints, Perception};
use crate::transfer::{
    Action, CROSSROAD_APPROACH_M, EdgeEnd, GOAL_APPROACH_MAX_M, GOAL_CROSSROAD_EXIT_M,
    LINE_END_APPROACH_M, QueuedCommand, SEEK_DISTANCE_M, StopCriterion,
};

/// A mission goal (§14.3.1): reach a node, or travel an edge.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Goal {
    /// A node id.
    Node(u32),
    /// An edge name; travelled in any allowed direction.
    Edge(String),
}

// ------------------------------------------------------------------------------------------
// Goal management

/// Input of the goal layer for one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GoalEvents {
    /// The goal being pursued has been reached.
    pub reached: bool,
}

/// Output of the goal layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GoalCommand {
    /// Pursue goal number `index` of the list.
    Pursue { index: usize },
    /// All goals done: the run is over.
    Finished,
}

/// Goal management: the goals in the order given.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalManager {
    goals: Vec<Goal>,
    next: usize,
}

impl GoalManager {
    pub fn new(goals: Vec<Goal>) -> Self {
        Self { goals, next: 0 }
    }

    pub fn goals(&self) -> &[Goal] {
        &self.goals
    }

    pub fn step(&mut self, events: &GoalEvents, _dt: f64) -> GoalCommand {
        if events.reached && self.next < self.goals.len() {
            self.next += 1;
        }
        if self.next < self.goals.len() {
            GoalCommand::Pursue { index: self.next }
        } else {
            GoalCommand::Finished
        }
    }
}

// ------------------------------------------------------------------------------------------
// Path management

/// Input of the path layer for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathEvents<'a> {
    /// The goal to pursue (its index in the goal list and the goal).
    pub goal: Option<(usize, &'a Goal)>,
    /// The node the robot is at or last passed (index into the course's nodes).
    pub node: usize,
    /// The edge of the route being travelled has been completed.
    pub edge_done: bool,
    /// Localization put the robot at `node`, off the plan: plan again from there.
    pub relocalized: bool,
}

/// Output of the path layer.
#[derive(Debug, Clone, PartialEq)]
pub enum PathCommand {
    /// Travel this edge.
    Traverse(Traversal),
    /// The goal is reached.
    GoalReached,
    /// Nothing to do (no goal).
    Idle,
    Failed(PlanError),
}

/// Path management: a route to the goal and the edge to travel next.
#[derive(Debug, Clone, PartialEq)]
pub struct PathManager {
    graph: Graph,
    ids: Vec<u32>,
    goal: Option<usize>,
    route: Option<Route>,
    leg: usize,
    replans: u32,
}

impl PathManager {
    pub fn new(course: &Course) -> Self {
        Self {
            graph: Graph::from_course(course),
            ids: course.nodes.iter().map(|n| n.id).collect(),
            goal: None,
            route: None,
            leg: 0,
            replans: 0,
        }
    }

    /// The current route.
    pub fn route(&self) -> Option<&Route> {
        self.route.as_ref()
    }

    /// Plans made after the first one for a goal (re-plans).
    pub fn replans(&self) -> u32 {
        self.replans
    }

    fn plan(&mut self, goal: &Goal, node: usize) -> Result<(), PlanError> {
        let from = self
            .ids
            .get(node)
            .copied()
            .ok_or(PlanError::InvalidGraph(format!(
                "node index {node} is not in the course"
            )))?;
        let route = match goal {
            Goal::Node(id) => self.graph.plan(from, *id)?,
            Goal::Edge(name) => self.graph.plan_through_edge(from, name)?,
        };
        self.route = Some(route);
        self.leg = 0;
        Ok(())
    }

    pub fn step(&mut self, events: &PathEvents<'_>, _dt: f64) -> PathCommand {
        let Some((index, goal)) = events.goal else {
            self.goal = None;
            self.route = None;
            return PathCommand::Idle;
        };
        if self.goal != Some(index) || events.relocalized {
            if self.goal == Some(index) {
                self.replans += 1;
            }
            self.goal = Some(index);
            if let Err(e) = self.plan(goal, events.node) {
                self.route = None;
                return PathCommand::Failed(e);
            }
        } else if events.edge_done {
            self.leg += 1;
        }
        match &self.route {
            Some(r) if self.leg < r.edges.len() => PathCommand::Traverse(r.edges[self.leg]),
            Some(_) => PathCommand::GoalReached,
            None => PathCommand::Idle,
        }
    }
}

// ------------------------------------------------------------------------------------------
// Transfer management

/// Input of the transfer layer for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransferEvents {
    /// The edge to travel (from the path layer).
    pub traversal: Option<Traversal>,
    /// Heading estimate, world frame, rad (to resolve turns towards an edge).
    pub heading_rad: f64,
    /// Status of the motion command running now.
    pub motion: MotionStatus,
}

/// Output of the transfer layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TransferCommand {
    /// Begin this motion command (command `index` of the edge's queue).
    Start {
        index: usize,
        command: MotionCommand,
    },
    /// The running motion command goes on.
    Continue,
    /// The queue is done: the robot is at the edge's end node.
    EdgeDone,
    /// Nothing to travel.
    Idle,
    /// Command `index` of the queue failed.
    Failed {
        index: usize,
        failure: MotionFailure,
    },
}

/// Transfer management: the command queue of the edge being travelled.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferManager {
    course: Arc<Course>,
    traversal: Option<Traversal>,
    /// The traversal whose queue ended where this one begins.
    arrived_by: Option<Traversal>,
    queue: Vec<QueuedCommand>,
    index: usize,
    done: bool,
    /// The node of the goal being pursued, if it is a node.
    goal_node: Option<usize>,
}

impl TransferManager {
    pub fn new(course: Arc<Course>) -> Self {
        Self {
            course,
            traversal: None,
            arrived_by: None,
            queue: Vec::new(),
            index: 0,
            done: false,
            goal_node: None,
        }
    }

    /// Go on with `more` after the edge's queue has run out: a correction decided on the way (a
    /// blind walk that stopped on its dead end's tape beyond the end walks back along it).
    /// Returns the command that starts; `None` without an edge being travelled or commands.
    pub fn extend(&mut self, more: &[QueuedCommand], heading: f64) -> Option<TransferCommand> {
        self.traversal?;
        let first = more.first()?;
        let command = self.resolve(first, heading);
        self.index = self.queue.len();
        self.queue.extend_from_slice(more);
        self.done = false;
        Some(TransferCommand::Start {
            index: self.index,
            command,
        })
    }

    /// The node of the goal being pursued (index), if the goal is a node.
    pub fn set_goal_node(&mut self, node: Option<usize>) {
        self.goal_node = node;
    }

    /// The edge's queue is done and its end node reached: like [`TransferManager::reset`], but
    /// the next edge knows how the robot arrived.
    pub fn arrived(&mut self) {
        let by = self.traversal;
        self.reset();
        self.arrived_by = by;
    }

    /// Forget the edge being travelled: the next step loads its queue anew.
    pub fn reset(&mut self) {
        self.traversal = None;
        self.arrived_by = None;
        self.queue.clear();
        self.index = 0;
        self.done = false;
    }

    /// The command of the queue running now.
    pub fn current(&self) -> Option<&QueuedCommand> {
        self.queue.get(self.index)
    }

    /// The queue of the edge being travelled.
    pub fn queue(&self) -> &[QueuedCommand] {
        &self.queue
    }

    /// Whether leaving node `node` by edge `edge` continues the tape the robot arrived by.
    fn continues_tape(&self, edge: usize, node: usize) -> bool {
        let c = &self.course;
        let taped = |e: usize| c.edges.get(e).is_some_and(|e| e.tape.is_some());
        self.arrived_by.is_some_and(|a| {
            a.to == node
                && c.edge_end(node) == EdgeEnd::PassThrough
                && taped(a.edge)
                && taped(edge)
                && match (
                    c.arrival_heading(a.edge, node),
                    c.departure_heading(edge, node),
                ) {
                    (Some(a), Some(d)) => wrap_angle(d - a).abs() < 0.5,
                    _ => false,
                }
        })
    }

    fn resolve(&self, q: &QueuedCommand, heading: f64) -> MotionCommand {
        let from = self.traversal.map_or(0, |t| t.from);
        let action = match q.action {
            Action::FollowLine => MotionAction::FollowLine,
            Action::Turn { angle_rad } => MotionAction::Turn { angle_rad },
            // Arriving along a tape that the edge continues through a node where only the two
            // meet, the robot is already on its line and facing along it: no turn. (There the
            // node is reached by distance, and a heading estimate that lags along the tape
            // would turn the robot off it in the bend after the node.)
            Action::TurnToEdge { edge } if self.continues_tape(edge, from) => {
                MotionAction::Turn { angle_rad: 0.0 }
            }
            Action::TurnTo { heading_rad } => MotionAction::Turn {
                angle_rad: wrap_angle(heading_rad - heading),
            },
            Action::TurnToEdge { edge } => MotionAction::Turn {
                angle_rad: self
                    .course
                    .departure_heading(edge, from)
                    .map_or(0.0, |h| wrap_angle(h - heading)),
            },
            Action::WalkBlind => MotionAction::WalkBlind,
            Action::SeekLine => MotionAction::SeekLine,
            Action::StopOnLine => MotionAction::StopOnLine,
        };
        MotionCommand {
            action,
            until: q.until,
            max_distance_m: q.max_distance_m,
            max_time_s: q.max_time_s,
            done_at_bound: q.done_at_bound,
            min_distance_m: q.min_distance_m,
        }
    }

    pub fn step(&mut self, events: &TransferEvents, _dt: f64) -> TransferCommand {
        let Some(t) = events.traversal else {
            self.traversal = None;
            self.queue.clear();
            return TransferCommand::Idle;
        };
        if self.traversal != Some(t) {
            if self.traversal.is_some() {
                self.arrived_by = self.traversal.filter(|_| self.done);
            }
            self.traversal = Some(t);
            self.queue = self.course.queue(t);
            // The goal's crossroad: the approach ends on a mark of the view, not a distance.
            if self.goal_node == Some(t.to)
                && self.course.edge_end(t.to) == EdgeEnd::Crossroad
                && let Some(last) = self.queue.last_mut()
                && last.action == Action::FollowLine
                && last.until == Some(StopCriterion::DistanceM(CROSSROAD_APPROACH_M))
            {
                *last = QueuedCommand::new(
                    Action::WalkBlind,
                    Some(StopCriterion::CrossroadPassed(GOAL_CROSSROAD_EXIT_M)),
                )
                .with_max_distance(GOAL_APPROACH_MAX_M)
                .done_at_bound();
            }
            self.index = 0;
            self.done = false;
            return match self.queue.first() {
                Some(q) => TransferCommand::Start {
                    index: 0,
                    command: self.resolve(q, events.heading_rad),
                },
                None => {
                    self.done = true;
                    TransferCommand::EdgeDone
                }
            };
        }
        if self.done {
            return TransferCommand::EdgeDone;
        }
        match events.motion {
            MotionStatus::Done => {
                self.index += 1;
                match self.queue.get(self.index) {
                    Some(q) => TransferCommand::Start {
                        index: self.index,
                        command: self.resolve(q, events.heading_rad),
                    },
                    None => {
                        self.done = true;
                        TransferCommand::EdgeDone
                    }
                }
            }
            MotionStatus::Failed(failure) => TransferCommand::Failed {
                index: self.index,
                failure,
            },
            MotionStatus::Running | MotionStatus::Recovering | MotionStatus::Idle => {
                TransferCommand::Continue
            }
        }
    }
}

// ------------------------------------------------------------------------------------------
// Localization

/// A crossroad seen, and the node it was taken for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrossroadSighting {
    /// Node index.
    pub node: usize,
    /// Whether it is the node the route expected.
    pub expected: bool,
    /// Whether the node is where the dead reckoning puts the crossroad, within
    /// [`RELOCALIZE_RADIUS_M`] plus [`RELOCALIZE_DRIFT`] of the distance since the last fix.
    pub plausible: bool,
    /// How far the node is from where the dead reckoning put the crossroad, m.
    pub seen_at_m: f64,
    /// How far the next nearest crossroad of the map is from there, m.
    pub runner_up_m: f64,
}

impl CrossroadSighting {
    /// Whether the dead reckoning tells the node from every other crossroad of the map: one
    /// that is not [`plausible`](Self::plausible) is still taken for the nearest when the next
    /// nearest is at least [`RELOCALIZE_CLEAR_RATIO`] times as far.
    pub fn unambiguous(&self) -> bool {
        self.plausible || self.runner_up_m >= RELOCALIZE_CLEAR_RATIO * self.seen_at_m
    }
}

/// A crossroad seen far from where the dead reckoning puts any (not
/// [`plausible`](CrossroadSighting::plausible)) is taken for the nearest only when the next
/// nearest is this many times as far; else the robot is lost. (After the seed course's wrong
/// branch at tee 1, 2.7 m along the chord to cross 2, the next crossroad is 1.34 times as far
/// as cross 2, which is the right one; on a randomized robot that had left a crossroad on the
/// wrong branch, 1.12 times, and the nearest was the wrong one.)
pub const RELOCALIZE_CLEAR_RATIO: f64 = 1.25;

/// A crossroad that is not the expected one confirms the place only this near where the dead
/// reckoning puts it, m, …
pub const RELOCALIZE_RADIUS_M: f64 = 0.5;
/// … plus this fraction of the distance walked since the last fix.
pub const RELOCALIZE_DRIFT: f64 = 0.15;

/// Localization on the topological map, with dead reckoning between nodes.
#[derive(Debug, Clone, PartialEq)]
pub struct Localization {
    course: Arc<Course>,
    node: usize,
    position: Vector2<f64>,
    heading: f64,
    crossroad: Debounce,
    armed: bool,
    confirm_s: f64,
    look_ahead_m: f64,
    expected_radius_m: f64,
    odometry_drift: f64,
    /// Distance dead-reckoned since the last fix, m.
    since_fix_m: f64,
    /// While the line of a tape edge is followed: the edge, the direction, and the distance
    /// along its tape from the traversal's start.
    track: Option<TapeTrack>,
    /// An edge whose tape the body was found not to be on, until the next fix.
    off_tape: Option<usize>,
    /// Between a crossroad sighting and the arrival at its node: the body crosses the
    /// junction, where the line it follows may already be the next edge's, so the edge's tape
    /// does not say where it is or which way it faces.
    at_junction: bool,
    tape_tolerance_rad: f64,
    /// Each edge's tape bends of at least [`BEND_MIN_TURN_RAD`], in order along the tape.
    bends: Vec<Vec<Bend>>,
    /// A bend fix of this tick: how far along the tape the estimate moved, m.
    bend_shift: Option<BendFix>,
    /// The body did not turn through a bend of the tape it was believed on (this tick).
    bend_missed: bool,
    /// How far the body walked since the estimate passed the tape's end with no node seen
    /// there (m), until the next fix or track.
    past_end_m: Option<f64>,
    /// Each edge's floor boundaries along its tape (see [`floor_boundaries`]).
    boundaries: Vec<Vec<FloorBoundary>>,
}

/// The point of a tape `s` m along a traversal of it (`forward`: in the tape's own direction)
/// and the heading of that traversal there, rad.
fn tape_pose(tape: &crate::course::Tape, forward: bool, s: f64) -> (Vector2<f64>, f64) {
    let along = if forward { s } else { tape.length() - s };
    let dir = tape.direction_at(along) * if forward { 1.0 } else { -1.0 };
    (tape.point_at(along), dir.y.atan2(dir.x))
}

/// Where a tape crosses from one floor material to another: m along the tape (its own
/// direction), the material before and after.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorBoundary {
    pub at_m: f64,
    pub from: Material,
    pub to: Material,
}

/// The boundaries a tape crosses cleanly: sampled every centimetre; one counts where the
/// floor 5 cm to either side of the tape, 4 cm before and after it, is the material before and
/// after (a boundary the tape runs along, or a region's corner, does not), and no other
/// boundary lies within 0.15 m.
pub fn floor_boundaries(course: &Course, tape: &crate::course::Tape) -> Vec<FloorBoundary> {
    let len = tape.length();
    let n = (len / 0.01) as usize;
    let mut raw = Vec::new();
    let mut prev = course.material_at(&tape.point_at(0.0));
    for k in 1..=n {
        let at = k as f64 * 0.01;
        let m = course.material_at(&tape.point_at(at));
        if m != prev {
            raw.push(FloorBoundary {
                at_m: at - 0.005,
                from: prev,
                to: m,
            });
            prev = m;
        }
    }
    let clean = |b: &FloorBoundary| {
        let side = |s: f64, off: f64| {
            let s = s.clamp(0.0, len);
            let d = tape.direction_at(s);
            course.material_at(&(tape.point_at(s) + Vector2::new(-d.y, d.x) * off))
        };
        [-0.05, 0.0, 0.05]
            .iter()
            .all(|&off| side(b.at_m - 0.04, off) == b.from && side(b.at_m + 0.04, off) == b.to)
    };
    raw.iter()
        .enumerate()
        .filter(|(i, b)| {
            let lonely = raw
                .iter()
                .enumerate()
                .all(|(j, c)| j == *i || (c.at_m - b.at_m).abs() > 0.15);
            lonely && clean(b)
        })
        .map(|(_, b)| *b)
        .collect()
}

/// A fix on a tape's bend: the body turned through the middle of a bend of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BendFix {
    /// The correction along the tape, m (positive: the body was further than estimated).
    pub shift_m: f64,
    /// Where the fix puts the body, m along the tape from the traversal's start.
    pub at_m: f64,
}

/// Bends that turn less than this are not used for fixes, rad.
pub const BEND_MIN_TURN_RAD: f64 = 0.5;
/// A bend counts as turned through when the body turned at least this fraction of it in its
/// window (the gait's rotation is half the body's or twice it, depending on the feet's slip) …
const BEND_SEEN_FRACTION: f64 = 0.3;
/// … and as missed when it turned less than this fraction.
const BEND_MISSED_FRACTION: f64 = 0.1;
/// A bend's middle is looked for within this distance of the estimate, m, …
const BEND_WINDOW_M: f64 = 0.3;
/// … plus this fraction of the distance walked since the last fix (the odometry's error
/// grows with it).
const BEND_WINDOW_FRACTION: f64 = 0.2;
/// The body's turning through a bend is centred this far past the bend's middle, m (the line
/// tracker steers by the tape under the body, fitted from behind it). Measured on generated
/// courses and randomized robots, 214 bend fixes against the simulator's truth: after the
/// fixes made more than 1.2 m from the last one, the estimate was still 0.033–0.042 m behind
/// the body.
const BEND_TURN_LAG_M: f64 = 0.035;

/// A bend's window closes this far before the tape's end, m, less the estimate's growth of
/// the window (see [`BEND_WINDOW_FRACTION`]), but no nearer the bend's end than this, m.
const BEND_END_MARGIN_M: f64 = 0.05;
const BEND_MIN_TAIL_M: f64 = 0.15;

/// Dead reckoning along a tape: following the line, the body moves along it, so its position
/// is the tape's point at the distance walked and its heading the tape's direction there.
/// While the gait's rotation disagrees with the tape's turning by more than the tolerance over
/// the last half metre or so, the body is not on this tape (it took another branch): the track
/// is dropped until the next fix, and dead reckoning goes on from the gait alone. The window
/// lets the slow drift of the gait's rotation (feet slip in turns) pass and catches a branch
/// taken (a quarter turn within a few decimetres).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TapeTrack {
    edge: usize,
    forward: bool,
    s: f64,
    /// The tape's heading at `s`, rad.
    heading: f64,
    /// The body's heading against the tape's at `s`, rad (positive left): the tape's
    /// direction where the line is seen, less the line's angle in the view. Following a line
    /// the body weaves, most after a turn onto it, by up to half a radian either way.
    offset: f64,
    /// Ticks in a row the view's offset jumped from the gait's turning.
    jumps: u32,
    /// Whether `offset` stands for the body's heading against the tape: the view measured it
    /// this tick, or the gait turned it near a crossroad.
    viewed: bool,
    /// The gait's rotation minus the body's turning against the map (the tape's turning plus
    /// the change of `offset`), leaky-integrated over [`DISCREPANCY_WINDOW_M`] of walking,
    /// rad. The line in view turns against the body as the body weaves, so the weaving
    /// cancels; another line, which turns otherwise than the tape, does not.
    discrepancy: f64,
    /// The next bend to fix on (index in travel order), the body's turn in the bend's
    /// direction summed since the estimate came within the bend's window, and that turn's
    /// moment about the traversal's start (Σ turn · distance along).
    bend: usize,
    bend_turn: f64,
    bend_moment: f64,
}

/// A line in view fixes the heading only with a chord at least this long, m …
const MIN_CHORD_M: f64 = 0.1;
/// … on a tape within this distance of where dead reckoning puts the chord's middle, m …
const LINE_MATCH_M: f64 = 0.3;
/// … and within this angle of the dead-reckoned heading, rad; where the tape turns by at most
/// this angle, rad, over this distance to either side, m.
const LINE_HEADING_MATCH_RAD: f64 = 0.6;
const LINE_BEND_MAX_RAD: f64 = 0.1;
const LINE_STRAIGHT_M: f64 = 0.2;

/// The body's heading against the tape is measured from a chord in view at least this long,
/// m, and only while it changes by at most this angle from the gait's turning in one tick,
/// rad (noise is a degree; a far point that jumps onto another branch moves it by tens).
const VIEW_OFFSET_MIN_CHORD_M: f64 = 0.2;
const VIEW_OFFSET_JUMP_RAD: f64 = 0.15;
/// … for this many ticks in a row at most; …
const VIEW_OFFSET_JUMP_TICKS: u32 = 10;
/// … and not within this distance of a crossroad, m.
const VIEW_OFFSET_JUNCTION_CLEAR_M: f64 = 0.25;
/// … where the tape turns by at most this angle between the body and the far point, rad.
const VIEW_OFFSET_MAX_BEND_RAD: f64 = 0.1;

/// A body facing more than this angle away from the tape's direction does not follow it, rad:
/// a track starts only with the dead-reckoned heading within it, where no line in view measures
/// the heading against the tape, and ends when the gait turns the body beyond it (after a turn
/// onto a line the body weaves on it by up to 0.9 rad).
const TRACK_MAX_FACING_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// Leaving a node that is no crossroad, the line in view is taken for its tape within this
/// distance along it, m.
const SOLE_TAPE_M: f64 = 0.5;

/// The length over which the gait's and the tape's turning are compared, m, where the tape
/// curves less than this, rad/m (the course's bends curve by 2 rad/m at most).
const DISCREPANCY_WINDOW_M: f64 = 0.5;
const DISCREPANCY_MAX_CURVATURE: f64 = 0.5;

/// Leaving a junction: a branch within this angle of the robot's is its neighbour, rad; the
/// far point is looked for away from it by at most this angle, rad, over this distance, m.
const AIM_NEIGHBOUR_RAD: f64 = 1.0;
const AIM_MAX_RAD: f64 = 0.3;
const AIM_DISTANCE_M: f64 = 0.6;

/// A crossroad seen again within this distance of its fix is the same sighting, m (the
/// camera's view reaches 0.48 m ahead, and a junction's branches stay in view about as far past
/// it).
const REPEAT_SIGHTING_M: f64 = 0.8;

impl Localization {
    fn new(course: Arc<Course>, node: usize, heading: f64, cfg: &MissionConfig) -> Self {
        let position = course
            .nodes
            .get(node)
            .map_or(Vector2::zeros(), |n| n.position);
        Self {
            node,
            position,
            heading,
            crossroad: Debounce::default(),
            armed: true,
            confirm_s: cfg.motion.crossroad_confirm_s,
            look_ahead_m: cfg.look_ahead_m,
            expected_radius_m: cfg.expected_radius_m,
            odometry_drift: cfg.odometry_drift,
            since_fix_m: 0.0,
            track: None,
            off_tape: None,
            at_junction: false,
            tape_tolerance_rad: cfg.tape_heading_tolerance_rad,
            bends: course
                .edges
                .iter()
                .map(|e| match &e.tape {
                    Some(t) if cfg.bend_matching => t.bends(BEND_MIN_TURN_RAD),
                    _ => Vec::new(),
                })
                .collect(),
            bend_shift: None,
            bend_missed: false,
            past_end_m: None,
            boundaries: course
                .edges
                .iter()
                .map(|e| match &e.tape {
                    Some(t) if cfg.floor_colours.is_some() => floor_boundaries(&course, t),
                    _ => Vec::new(),
                })
                .collect(),
            course,
        }
    }

    /// A floor fix: following the tape of traversal `t`, the floor ahead turned from `from` to
    /// `to` when the body was `walked_m` behind where it is now. Where the map has that one
    /// boundary within `window_m` of where the estimate put the view then (`ahead_m` ahead of
    /// the body), the estimate moves along the tape by the difference.
    fn floor_fix(
        &mut self,
        t: Traversal,
        from: Material,
        to: Material,
        walked_m: f64,
        ahead_m: f64,
        window_m: f64,
    ) -> Option<BendFix> {
        let mut k = self.track.filter(|k| k.edge == t.edge)?;
        let course = self.course.clone();
        let tape = course.edges.get(t.edge)?.tape.as_ref()?;
        let len = tape.length();
        let view = k.s - walked_m + ahead_m;
        let mut found = self.boundaries.get(t.edge)?.iter().filter_map(|b| {
            // In travel order.
            let (at, f, g) = if k.forward {
                (b.at_m, b.from, b.to)
            } else {
                (len - b.at_m, b.to, b.from)
            };
            (f == from && g == to && (at - view).abs() <= window_m).then_some(at)
        });
        let at = found.next()?;
        if found.next().is_some() {
            // Two such boundaries in the window: no telling which.
            return None;
        }
        let shift = at - view;
        let before = k.s;
        k.s = (k.s + shift).clamp(0.0, len);
        // The bend being matched was seen at distances the estimate has now moved by as much:
        // its centroid moves with them (else the bend's fix would correct the error again).
        k.bend_moment += (k.s - before) * k.bend_turn;
        let (p, h) = tape_pose(tape, k.forward, k.s);
        k.heading = h;
        self.position = p;
        self.heading = if k.viewed {
            wrap_angle(h + k.offset)
        } else {
            h
        };
        self.track = Some(k);
        self.since_fix_m = 0.0;
        Some(BendFix {
            shift_m: shift,
            at_m: k.s,
        })
    }

    /// The node the robot is at or last passed (index).
    pub fn node(&self) -> usize {
        self.node
    }

    /// Dead-reckoned position, world frame, m.
    pub fn position(&self) -> Vector2<f64> {
        self.position
    }

    /// Heading estimate, world frame, rad.
    pub fn heading(&self) -> f64 {
        self.heading
    }

    /// Distance dead-reckoned since the last fix, m.
    pub fn since_fix_m(&self) -> f64 {
        self.since_fix_m
    }

    /// The bend fix of the last tick, if there was one.
    pub fn bend_fix(&self) -> Option<BendFix> {
        self.bend_shift
    }

    fn dead_reckon(&mut self, p: &Perception) {
        let (s, c) = self.heading.sin_cos();
        self.position += Vector2::new(c * p.moved.x - s * p.moved.y, s * p.moved.x + c * p.moved.y);
        self.heading = wrap_angle(self.heading + p.turned_rad);
        self.since_fix_m += p.moved.norm();
        if let Some(m) = &mut self.past_end_m {
            *m += p.moved.norm();
        }
    }

    /// Following the line of traversal `t` (with a tape): the dead-reckoned position moves
    /// along the tape by the forward distance walked, the heading is the tape's. The first
    /// tick on an edge finds the distance by projecting the position onto the tape. Map
    /// matching of this kind keeps the gait's rotation, which drifts from the body's while it
    /// tracks a curved line, out of the heading estimate; the distance keeps the dead
    /// reckoning's error. `turned_rad` is the gait's rotation this tick: when it disagrees
    /// with the tape's turning by more than the tolerance, the body is on another line and
    /// the track is dropped. `crossroad` is the view's crossroad flag: the line's far point
    /// may then be on any of its branches.
    fn follow_tape(
        &mut self,
        t: Traversal,
        forward_m: f64,
        turned_rad: f64,
        line: Option<LinePoints>,
        crossroad: bool,
    ) {
        if self.off_tape == Some(t.edge) || self.at_junction {
            return;
        }
        let course = self.course.clone();
        let Some(tape) = course.edges.get(t.edge).and_then(|e| e.tape.as_ref()) else {
            self.track = None;
            return;
        };
        let forward = t.is_forward(&course);
        let len = tape.length();
        let heading_at = |s: f64| tape_pose(tape, forward, s);
        // The body's heading against the tape at `s` from the line in view: the tape's
        // direction where the chord's middle is, less the chord's angle (a tape seen either
        // way along is the same tape).
        let (junction_behind, junction_ahead) =
            (course.is_crossroad(t.from), course.is_crossroad(t.to));
        // Near a crossroad the line in view may be any of its tapes: within the clearance
        // of it, as far as the estimate may be behind along the tape (measured on a
        // randomized robot: 0.11 m behind after 1.35 m, the far point on a branch ahead
        // turned the heading estimate by 37°), or where the view shows a crossroad.
        let margin = VIEW_OFFSET_JUNCTION_CLEAR_M + ALONG_DRIFT * self.since_fix_m;
        let clear = |s: f64, l: &LinePoints| {
            !(crossroad
                || junction_behind && s < VIEW_OFFSET_JUNCTION_CLEAR_M
                || junction_ahead && s + l.far.norm() > len - margin)
        };
        let view_offset = |s: f64| {
            line.filter(|l| (l.far - l.near).norm() >= VIEW_OFFSET_MIN_CHORD_M && clear(s, l))
                .and_then(|l| {
                    // Where the tape is straight from the body to the far point: along a bend,
                    // the chord's direction is not the tape's at its middle.
                    let at = |x: f64| heading_at((s + x.max(0.0)).min(len)).1;
                    let there = at(0.5 * (l.near.x + l.far.x));
                    let straight = [0.0, l.near.x, l.far.x]
                        .iter()
                        .all(|&x| wrap_angle(at(x) - there).abs() <= VIEW_OFFSET_MAX_BEND_RAD);
                    let c = l.far - l.near;
                    let mut angle = c.y.atan2(c.x);
                    if angle.abs() > std::f64::consts::FRAC_PI_2 {
                        angle = wrap_angle(angle + std::f64::consts::PI);
                    }
                    straight.then(|| wrap_angle(there - angle - heading_at(s).1))
                })
        };
        let bends = &self.bends[t.edge.min(self.bends.len().saturating_sub(1))];
        // Bend `i` in travel order: where it starts, ends and its middle (m along the
        // traversal) and its turn (positive left).
        let bend_at = |i: usize| -> Option<(f64, f64, f64, f64)> {
            let n = bends.len();
            if i >= n {
                return None;
            }
            Some(if forward {
                let b = bends[i];
                (b.start_m, b.end_m, b.middle_m(), b.turn_rad)
            } else {
                let b = bends[n - 1 - i];
                (
                    len - b.end_m,
                    len - b.start_m,
                    len - b.middle_m(),
                    -b.turn_rad,
                )
            })
        };
        let mut fix = None;
        let track = match self.track {
            Some(k) if k.edge == t.edge && k.forward == forward => {
                if k.s + forward_m > len {
                    // Past the tape's end (onto the node and beyond it, on the next edge's
                    // line): the tape no longer says where the body is or which way it faces.
                    // The dead reckoning goes on from the tape's end, with the heading as the
                    // body turned it: held at the node, the estimate would stay there while
                    // the body walked on, and a crossroad seen next be taken for this one.
                    let (end, _) = heading_at(len);
                    let over = k.s + forward_m - len;
                    let heading = self.heading;
                    self.past_end_m = Some(over);
                    self.leave_tape(
                        t.edge,
                        end + Vector2::new(heading.cos(), heading.sin()) * over,
                        heading,
                    );
                    return;
                }
                let mut s = (k.s + forward_m).max(0.0);
                let (mut bend, mut bend_turn, mut bend_moment) =
                    (k.bend, k.bend_turn, k.bend_moment);
                let mut discrepancy = k.discrepancy;
                // Bend matching: while the estimate is within a bend's window, the body's
                // turning in the bend's direction is summed, and its centroid along the
                // estimate: the body turns through the bend's arc, so that centroid is where
                // the estimate put the arc's middle, whatever the scale of the gait's rotation
                // or of its distance. When the window closes the estimate moves by the
                // difference.
                let window = BEND_WINDOW_M + BEND_WINDOW_FRACTION * self.since_fix_m;
                // Within a bend's window the body may turn where the estimate has the tape
                // straight (the estimate is off along the tape): bend matching judges there.
                let near_bend = bend_at(bend)
                    .is_some_and(|(start, end, _, _)| s >= start - window && s <= end + window);
                if let Some((start, end, mid, turn)) = bend_at(bend) {
                    if s >= start - window {
                        // Signed: the tracker's weaving left and right cancels.
                        let w = turned_rad * turn.signum();
                        bend_turn += w;
                        bend_moment += w * s;
                    }
                    // The window closes its width past the bend's end, or short of the next
                    // bend's window.
                    // And before the body can have reached the tape's end, where the node
                    // is (the estimate may be behind it by the window's growth): a goal
                    // there is claimed on the fix, not on the dead reckoning.
                    let late = window - BEND_WINDOW_M;
                    let close = bend_at(bend + 1)
                        .map_or(f64::INFINITY, |(next, _, _, _)| next - window - 0.05)
                        .min(end + window)
                        .min((len - late - BEND_END_MARGIN_M).max(end + BEND_MIN_TAIL_M));
                    // Bends too near each other for their windows: no contradiction from one.
                    let crowded = close < end;
                    if s > close {
                        let centroid = bend_moment / bend_turn.max(1e-9);
                        if bend_turn >= BEND_SEEN_FRACTION * turn.abs()
                            && (mid - centroid).abs() <= window + 0.1
                        {
                            let shift = mid + BEND_TURN_LAG_M - centroid;
                            fix = Some(BendFix {
                                shift_m: shift,
                                at_m: s + shift,
                            });
                            s += shift;
                            discrepancy = 0.0;
                        } else if !crowded && bend_turn < BEND_MISSED_FRACTION * turn.abs() {
                            // The window passed without the body turning through the bend:
                            // it is not on this tape (another branch, or a line that goes on
                            // straight where the map bends).
                            let (p, h) = heading_at(s);
                            self.leave_tape(
                                t.edge,
                                p,
                                wrap_angle(h - turn + bend_turn * turn.signum()),
                            );
                            self.bend_missed = true;
                            return;
                        }
                        bend += 1;
                        bend_turn = 0.0;
                        bend_moment = 0.0;
                    }
                }
                let (_, h) = heading_at(s);
                // Where the tape bends the gait's rotation is half the body's or twice it (the
                // feet slip in turns): there, and in a bend's window, bend matching judges, and
                // the comparison waits.
                let dh = wrap_angle(h - k.heading);
                let bending = near_bend || dh.abs() > DISCREPANCY_MAX_CURVATURE * forward_m.abs();
                // The offset as the gait turned it against the tape (in a bend, where the
                // gait's rotation is no measure, as it was); the view's, unless it jumped from
                // that (the far point on another branch ahead, a short chord's noise): the body
                // turns smoothly.
                let turned_offset = if bending {
                    k.offset
                } else {
                    wrap_angle(k.offset + turned_rad - dh)
                };
                if turned_offset.abs() > TRACK_MAX_FACING_RAD {
                    // The body faces across the tape or against it (it circles at a
                    // crossroad, or took a branch there): it does not follow this tape.
                    let (p, _) = heading_at(s);
                    self.leave_tape(t.edge, p, wrap_angle(h + turned_offset));
                    return;
                }
                let seen = view_offset(s);
                let jumped = seen
                    .is_some_and(|v| wrap_angle(v - turned_offset).abs() > VIEW_OFFSET_JUMP_RAD);
                // A view that stays away from the gait's turning for long is right, and the
                // gait drifted (its rotation slips in turns).
                let jumps = if jumped { k.jumps + 1 } else { 0 };
                // Taking the view's offset after it stayed away: the offset was unobserved,
                // and the step to it is no turn of the body's.
                let reanchored = jumped && jumps > VIEW_OFFSET_JUMP_TICKS;
                // Near a crossroad, where the view is not used, the offset the gait turned
                // stands for the body's (the approach turns the body by tens of degrees).
                let viewed = seen.is_some() && (!jumped || reanchored)
                    || seen.is_none() && line.is_some_and(|l| !clear(s, &l));
                let offset = match seen {
                    Some(v) if viewed => v,
                    _ => turned_offset,
                };
                let jumps = if jumps > VIEW_OFFSET_JUMP_TICKS {
                    0
                } else {
                    jumps
                };
                TapeTrack {
                    s,
                    heading: h,
                    offset,
                    jumps,
                    viewed,
                    discrepancy: if fix.is_some() {
                        0.0
                    } else {
                        discrepancy * (-forward_m.abs() / DISCREPANCY_WINDOW_M).exp()
                            + if bending || reanchored {
                                0.0
                            } else {
                                wrap_angle(turned_rad - dh - wrap_angle(offset - k.offset))
                            }
                    },
                    bend,
                    bend_turn,
                    bend_moment,
                    ..k
                }
            }
            _ => {
                let (s, _) = tape.project(&self.position);
                let s = if forward { s } else { len - s };
                // The first bend that has not begun.
                let mut bend = 0;
                while bend_at(bend).is_some_and(|(start, _, _, _)| start < s) {
                    bend += 1;
                }
                let h = heading_at(s).1;
                // The line in view, placed by the dead-reckoned heading (which holds every
                // turn since the last track: a search's, a turn's), against the tape's
                // direction where the view is (a bend's chord turns with it): a line that
                // crosses it is another tape. (Within the tolerance the track starts as
                // before, the heading the tape's.)
                let measured = line
                    .filter(|l| (l.far - l.near).norm() >= MIN_CHORD_M && clear(s, l))
                    .map(|l| {
                        let c = l.far - l.near;
                        let ahead = (0.5 * (l.near.x + l.far.x)).max(0.0);
                        let there = heading_at((s + ahead).min(len)).1;
                        let off = wrap_angle(self.heading + c.y.atan2(c.x) - there);
                        // A tape seen either way along is the same tape.
                        if off.abs() <= std::f64::consts::FRAC_PI_2 {
                            off
                        } else {
                            wrap_angle(off + std::f64::consts::PI)
                        }
                    });
                let crossing = measured.unwrap_or(0.0);
                // With no line to measure it by, a body that faces across or against the tape
                // by the dead reckoning is not following it (a search's or a turn's heading,
                // near a crossroad whose branches all look alike).
                let facing_away =
                    measured.is_none() && wrap_angle(self.heading - h).abs() > TRACK_MAX_FACING_RAD;
                // Leaving a node that is no crossroad, the line in view is its tape (a dead
                // end has one, a node on a line two in line): what crosses it is the heading's
                // error (the leg odometry's turning errs most in the turns onto a line's end
                // and back), which the view measures.
                let sole = !junction_behind && s <= SOLE_TAPE_M;
                if facing_away || crossing.abs() > self.tape_tolerance_rad && !sole {
                    // Not this tape: go on from the dead-reckoned heading.
                    self.track = None;
                    self.off_tape = Some(t.edge);
                    return;
                }
                TapeTrack {
                    edge: t.edge,
                    forward,
                    s,
                    heading: h,
                    // From the view: the chord's, or else the dead-reckoned heading's less the
                    // crossing.
                    offset: view_offset(s)
                        .unwrap_or_else(|| wrap_angle(self.heading - crossing - h)),
                    jumps: 0,
                    viewed: view_offset(s).is_some(),
                    discrepancy: 0.0,
                    bend,
                    bend_turn: 0.0,
                    bend_moment: 0.0,
                }
            }
        };
        if fix.is_some() {
            self.since_fix_m = 0.0;
        }
        self.past_end_m = None;
        self.bend_shift = fix;
        let (p, h) = heading_at(track.s);
        self.position = p;
        if track.discrepancy.abs() > self.tape_tolerance_rad {
            // Not this tape: go on from the gait's heading.
            self.leave_tape(t.edge, p, wrap_angle(h + track.offset + track.discrepancy));
            return;
        }
        // The body's heading where its offset stands (see `TapeTrack::viewed`); else the
        // tape's (in bends and at a line's end the gait's turning is no measure of it).
        self.heading = if track.viewed {
            wrap_angle(h + track.offset)
        } else {
            h
        };
        self.track = Some(track);
    }

    /// The body is not on the tape of edge `edge`: the estimate goes on by dead reckoning from
    /// `position` and `heading` (world frame), and that tape is not tracked again until the
    /// next fix.
    fn leave_tape(&mut self, edge: usize, position: Vector2<f64>, heading: f64) {
        self.position = position;
        self.heading = heading;
        self.track = None;
        self.off_tape = Some(edge);
    }

    /// The crossroad at node index `node` seen at `j` (body frame, m), the view turned by
    /// `turn` (rad) against the map where a tape runs through it: the heading moves by that
    /// turn, and the position is where the node is then seen from.
    fn junction_fix(&mut self, node: usize, j: Vector2<f64>, turn: Option<f64>) {
        let Some(n) = self.course.nodes.get(node) else {
            return;
        };
        if let Some(t) = turn.filter(|t| t.is_finite()) {
            self.heading = wrap_angle(self.heading - t);
        }
        self.position = n.position - Rotation2::new(self.heading) * j;
    }

    /// Snap to a node (position = node position).
    fn arrive(&mut self, node: usize, heading: Option<f64>) {
        self.node = node;
        self.past_end_m = None;
        self.since_fix_m = 0.0;
        self.track = None;
        self.off_tape = None;
        self.at_junction = false;
        if let Some(n) = self.course.nodes.get(node) {
            self.position = n.position;
        }
        if let Some(h) = heading {
            self.heading = h;
        }
    }

    /// A crossroad seen now would be the one just left, seen again while the body turns onto
    /// its branch: within the repeat window it is nearer the point the camera looks at than
    /// the `expected` one, even when that is within the match radius (crossroads 0.8 m apart,
    /// as 6 and 7).
    /// Where the camera looks on the floor: the look-ahead point in front of the estimate.
    fn ahead(&self) -> Vector2<f64> {
        self.position + Vector2::new(self.heading.cos(), self.heading.sin()) * self.look_ahead_m
    }

    fn sees_last_crossroad(&self, expected: Option<usize>) -> bool {
        let ahead = self.ahead();
        let dist = |n: usize| {
            self.course
                .nodes
                .get(n)
                .map_or(f64::INFINITY, |n| (n.position - ahead).norm())
        };
        (self.at_junction || self.since_fix_m < REPEAT_SIGHTING_M)
            && expected.is_some_and(|e| e != self.node && dist(self.node) < dist(e))
    }

    /// Update with one tick's view; a newly confirmed crossroad (while `counting`) is
    /// identified, with `expected` the node the route expects, and the position snaps to it.
    fn step(
        &mut self,
        p: &Perception,
        dt: f64,
        counting: bool,
        expected: Option<usize>,
    ) -> Option<CrossroadSighting> {
        self.crossroad.update(p.crossroad, dt);
        if self.crossroad.off_s >= self.confirm_s {
            self.armed = true;
        }
        if !(counting && self.armed && self.crossroad.on_s >= self.confirm_s) {
            return None;
        }
        self.armed = false;
        let ahead = self.ahead();
        if self.sees_last_crossroad(expected) {
            return None;
        }
        let dist = |n: usize| (self.course.nodes[n].position - ahead).norm();
        let node = match expected {
            Some(e)
                if dist(e) <= self.expected_radius_m + self.odometry_drift * self.since_fix_m =>
            {
                e
            }
            _ => (0..self.course.nodes.len())
                .filter(|&n| self.course.is_crossroad(n))
                .min_by(|&a, &b| dist(a).total_cmp(&dist(b)))?,
        };
        let (seen_at, since_fix) = (dist(node), self.since_fix_m);
        // The next nearest crossroad: how clearly the dead reckoning tells them apart.
        let runner_up_m = (0..self.course.nodes.len())
            .filter(|&n| n != node && self.course.is_crossroad(n))
            .map(dist)
            .fold(f64::INFINITY, f64::min);
        if node == self.node && (self.at_junction || self.since_fix_m < REPEAT_SIGHTING_M) {
            // The same crossroad again, seen from its middle or just past it (the branches
            // come and go from the view as the body turns onto one): not a new fix.
            return None;
        }
        self.node = node;
        self.since_fix_m = 0.0;
        self.track = None;
        self.off_tape = None;
        self.at_junction = true;
        self.past_end_m = None;
        // The crossroad is seen ahead: the body is the look-ahead short of it.
        self.position = self.course.nodes[node].position
            - Vector2::new(self.heading.cos(), self.heading.sin()) * self.look_ahead_m;
        Some(CrossroadSighting {
            node,
            expected: Some(node) == expected,
            plausible: seen_at <= RELOCALIZE_RADIUS_M + RELOCALIZE_DRIFT * since_fix,
            seen_at_m: seen_at,
            runner_up_m,
        })
    }
}

/// The body's heading at which the line in view lies along a tape at `node`: the chord
/// from P1 to P2 (body frame) is placed in the world by the dead-reckoned pose (`position`,
/// `estimate`), and its
/// middle projected onto each of the node's tapes; a tape within `LINE_MATCH_M` of it
/// gives its direction there, one way or the other, less the chord's angle. Of those, the
/// one nearest the dead-reckoned heading, if within `LINE_HEADING_MATCH_RAD` of it.
/// (Arriving by following a line, the body has walked past the node onto the next edge's
/// line, whose direction is not the arriving tape's; stopped on a line at a dead end, the
/// heading has only been dead-reckoned since the last node.)
pub fn line_heading(
    course: &Course,
    node: usize,
    line: LinePoints,
    position: Vector2<f64>,
    estimate: f64,
) -> Option<f64> {
    let chord = line.far - line.near;
    if chord.norm() < MIN_CHORD_M {
        return None;
    }
    let seen = chord.y.atan2(chord.x);
    let (sin, cos) = estimate.sin_cos();
    let mid = 0.5 * (line.near + line.far);
    let mid = position + Vector2::new(cos * mid.x - sin * mid.y, sin * mid.x + cos * mid.y);
    let off = |h: f64| wrap_angle(h - estimate).abs();
    course
        .edges
        .iter()
        .filter(|e| e.from == node || e.to == node)
        .filter_map(|e| e.tape.as_ref())
        .filter_map(|tape| {
            let (s, d) = tape.project(&mid);
            // Where the tape bends, a few centimetres of dead-reckoning error along it turn
            // its direction by degrees: only straight stretches fix the heading.
            let bend = |ds: f64| tape.direction_at((s + ds).clamp(0.0, tape.length()));
            let straight =
                bend(-LINE_STRAIGHT_M).angle(&bend(LINE_STRAIGHT_M)) <= LINE_BEND_MAX_RAD;
            (d <= LINE_MATCH_M && straight).then(|| tape.direction_at(s))
        })
        .flat_map(|d| {
            let h = d.y.atan2(d.x);
            [
                wrap_angle(h - seen),
                wrap_angle(h + std::f64::consts::PI - seen),
            ]
        })
        .filter(|&h| off(h) <= LINE_HEADING_MATCH_RAD)
        .min_by(|&a, &b| off(a).total_cmp(&off(b)))
}

// ------------------------------------------------------------------------------------------
// The mission

/// Parameters of the mission.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionConfig {
    pub motion: MotionConfig,
    /// Where the body centre is when a crossroad is confirmed: this far short of it, m (the
    /// middle of the camera's footprint, 0.18–0.48 m ahead, SPEC §3).
    pub look_ahead_m: f64,
    /// A crossroad seen within this distance of the expected node is that node, m …
    pub expected_radius_m: f64,
    /// … plus this fraction of the distance walked since the last fix: dead reckoning drifts
    /// (feet slip, servos lag), so the further from the last node, the wider the match.
    pub odometry_drift: f64,
    /// Following a line, dead reckoning moves along the edge's tape while the gait's rotation
    /// agrees with the tape's turning within this angle, rad; beyond it the body is taken to
    /// be on another line.
    pub tape_heading_tolerance_rad: f64,
    /// Initial heading, world frame, rad; `None`: facing along the first edge of the route
    /// (the robot is placed on the start plate on the line).
    pub initial_heading_rad: Option<f64>,
    /// Ticks of cascading layer changes allowed within one tick (a zero-angle turn completes
    /// at once, an edge completes and the next begins …).
    pub max_cascade: u32,
    /// Fix the distance along a followed tape where the body turns through the tape's bends
    /// (and take a bend it does not turn through for a contradiction).
    pub bend_matching: bool,
    /// The floor materials' colours as the camera sees them (None: the floor is not used as
    /// a cue).
    pub floor_colours: Option<FloorColours>,
    /// Goals on a line: walk on to a fix beyond and back after more than this much dead
    /// reckoning along the tape, m ([`DETOUR_MIN_M`]; None: never).
    pub detour_min_m: Option<f64>,
    /// Goals on a line: never claimed after more than this much dead reckoning along the tape
    /// before the odometry's scale is measured, m ([`CLAIM_MAX_ALONG_M`]; None: always).
    pub claim_max_along_m: Option<f64>,
}

/// The floor materials' colours, mean RGB 0–255, up to an overall gain (the lighting), which
/// the mission measures at the start on the floor the map has there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorColours {
    pub white: [f64; 3],
    pub grey: [f64; 3],
    pub brown: [f64; 3],
}

impl Default for FloorColours {
    /// The simulated camera's (`hexapod_sim::RenderOptions`' defaults); a real floor's come
    /// from a calibration frame of each.
    fn default() -> Self {
        FloorColours {
            white: [225.0, 224.0, 218.0],
            grey: [138.0, 138.0, 136.0],
            brown: [152.0, 102.0, 62.0],
        }
    }
}

impl FloorColours {
    fn of(&self, m: Material) -> [f64; 3] {
        match m {
            Material::White => self.white,
            Material::Grey => self.grey,
            Material::Brown => self.brown,
        }
    }

    /// The material nearest a colour (already divided by the gain), when the nearest is at
    /// most half as far as the next.
    fn classify(&self, c: [f64; 3]) -> Option<Material> {
        let d = |m: Material| {
            let n = self.of(m);
            ((c[0] - n[0]).powi(2) + (c[1] - n[1]).powi(2) + (c[2] - n[2]).powi(2)).sqrt()
        };
        let mut all = [Material::White, Material::Grey, Material::Brown].map(|m| (d(m), m));
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        (all[0].0 <= 0.5 * all[1].0).then_some(all[0].1)
    }
}

fn luma(c: [f64; 3]) -> f64 {
    0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2]
}

/// The floor seen ahead against the map's: the lighting's gain measured at the start, then a
/// material seen that the map has nowhere near where the estimate puts the camera's view, for
/// [`FLOOR_CONTRADICTION_S`], is a contradiction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct FloorCheck {
    /// Σ luminance seen and Σ the map's material's, over the calibration's frames.
    seen_sum: f64,
    map_sum: f64,
    samples: u32,
    gain: Option<f64>,
    /// How long the contradiction has lasted, s.
    against_s: f64,
}

/// Where the frame's bottom third sees the floor, m ahead of the body centre (the camera's
/// footprint starts 0.18 m ahead, SPEC §3).
const FLOOR_AHEAD_M: f64 = 0.22;

/// Following a tape, the floor ahead changing material for good is a fix along the tape where
/// the map has that boundary: the new material must be seen for this long, s, …
const FLOOR_FLIP_S: f64 = 0.2;
/// … the body is then this far short of the boundary, m (where the frame's bottom third is
/// mostly the new material: measured against the simulator's ground truth over 17 crossings,
/// 0.146 m on average, 0.109–0.177 m) …
pub const FLOOR_FLIP_AHEAD_M: f64 = 0.15;
/// … and the boundary is looked for within this distance of where the estimate puts it, m, plus
/// this fraction of the distance dead-reckoned along the tape since the last fix.
const FLOOR_WINDOW_M: f64 = 0.15;
const FLOOR_WINDOW_FRACTION: f64 = 0.2;

/// The floor's material as last seen for good, and one seen since, for how long and over how
/// much walking.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct FloorTransition {
    stable: Option<Material>,
    candidate: Option<Material>,
    on_s: f64,
    walked_m: f64,
}
/// Calibration frames at the start.
const FLOOR_CALIBRATION_FRAMES: u32 = 10;
/// A contradiction must last this long, s.
pub const FLOOR_CONTRADICTION_S: f64 = 1.5;
/// The map's materials are looked up within this radius of the view's estimated place, m, …
const FLOOR_RADIUS_M: f64 = 0.25;
/// … plus this fraction of the distance since the last fix.
const FLOOR_RADIUS_DRIFT: f64 = 0.15;

impl Default for MissionConfig {
    fn default() -> Self {
        Self {
            motion: MotionConfig::default(),
            look_ahead_m: 0.4,
            expected_radius_m: 1.0,
            odometry_drift: 0.25,
            tape_heading_tolerance_rad: 0.8,
            initial_heading_rad: None,
            max_cascade: 16,
            bend_matching: true,
            floor_colours: Some(FloorColours::default()),
            detour_min_m: Some(DETOUR_MIN_M),
            claim_max_along_m: Some(CLAIM_MAX_ALONG_M),
        }
    }
}

/// Why a mission stopped before its last goal.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MissionFailure {
    #[error("no route to goal {goal:?}: {error}")]
    Plan { goal: Goal, error: PlanError },
    #[error("edge `{edge}`, command {index}: {failure}")]
    Motion {
        edge: String,
        index: usize,
        failure: MotionFailure,
    },
    #[error("the start node {0} is not in the course")]
    UnknownStart(u32),
    #[error("the mission's layers did not settle within one tick")]
    NoProgress,
    #[error("invalid configuration: {0}")]
    Config(String),
    /// The evidence contradicts every place on the map the robot could be: it stops rather
    /// than claim anything.
    #[error("lost: {0}")]
    Lost(String),
}

impl MissionFailure {
    /// The robot stopped because it could not tell where it is.
    pub fn is_lost(&self) -> bool {
        matches!(self, MissionFailure::Lost(_))
    }
}

/// Where the mission is.
#[derive(Debug, Clone, PartialEq)]
pub enum MissionStatus {
    Running {
        /// Index of the goal pursued.
        goal: usize,
        /// The edge travelled and the index of its command running now.
        traversal: Option<Traversal>,
        command: usize,
    },
    /// All goals reached; the robot stands.
    Finished,
    /// Stopped for a reason; the robot stands.
    Stopped(MissionFailure),
}

/// The mission's output for one tick.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionOutput {
    pub gait: GaitCommand,
    pub status: MissionStatus,
    /// A crossroad was identified this tick.
    pub crossroad: Option<CrossroadSighting>,
}

/// All the layers together: initialization (goal list in, run) and, per tick, goal → path →
/// transfer → motion management with localization.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    course: Arc<Course>,
    cfg: MissionConfig,
    goals: GoalManager,
    path: PathManager,
    transfer: TransferManager,
    motion: MotionManager,
    localization: Localization,
    goal: GoalCommand,
    traversal: Option<Traversal>,
    command_index: usize,
    /// A re-plan at a crossroad first walks onto the node.
    approaching: bool,
    /// The crossroad in view is the one just left, seen again (until it leaves the view).
    seeing_last_crossroad: bool,
    relocalizations: u32,
    stopped: Option<MissionStatus>,
    odometry: OdometryScale,
    /// Why the robot's place is not confirmed by what it saw since the last fix (a crossroad
    /// the map has that was not seen, a tape whose turning the body did not follow): no goal
    /// is claimed on such a place.
    unconfirmed: Option<String>,
    floor: FloorCheck,
    floor_seen: FloorTransition,
    floor_fixes: u32,
    rotation: RotationScale,
    /// Dead-reckoned along the tape since the last fix that places the body along it (a
    /// crossroad, a line's end, a bend's middle), m.
    since_along_fix_m: f64,
    /// The node the mission walks to first, to come back to the goal from it (see
    /// [`DETOUR_MIN_M`]), and the goal it is for.
    detour: Option<(usize, Goal)>,
    detoured_for: Option<usize>,
    /// Turned back on a detour's tape short of its crossroad (see [`Mission::turn_back_short`]):
    /// the edge, its crossroad (node index) and how far short of it the body turned, m. The
    /// follow back along the edge is that much shorter.
    turned_short: Option<(usize, usize, f64)>,
    /// Standing short of a detour's crossroad just seen, for the junction's fix.
    detour_look: bool,
    /// Walking onto a crossroad seen ahead: where its tapes cross, body frame, m (from the last
    /// frame that showed it, carried by the dead reckoning since).
    onto: Option<Vector2<f64>>,
    /// The walk onto a dead end goes to where its line's end was last seen (see
    /// [`LINE_END_WALK_MAX_M`]): `onto` is that point.
    onto_end: bool,
    /// Where the line's end was last seen while following the line to it, body frame, m
    /// (carried by the dead reckoning since).
    end_seen: Option<Vector2<f64>>,
}

/// Onto a crossroad, the body walks straight at the junction — in whatever direction it lies,
/// the tripod steps sideways as well as forwards — until it is within this distance of it, m.
pub const ONTO_TOLERANCE_M: f64 = 0.015;
/// That walk is bounded by this time, s (then the node counts as reached where the body is).
pub const ONTO_MAX_S: f64 = 20.0;
/// A blind walk stopped on the line it found arrives at its node only within this distance of
/// it, m, plus this fraction of the distance dead-reckoned since the last fix (measured on the
/// seed's course, rapier model: a tape along the walk first seen past its end, and the body
/// stopped on it 0.38 m beyond the dead end).
pub const BLIND_ARRIVAL_M: f64 = 0.15;
pub const BLIND_ARRIVAL_DRIFT: f64 = 0.15;

/// A dead end's line end last seen no farther than this from the body, m, is where the walk
/// onto the dead end goes (the view's depth is 0.48 m; the end is lost at its near edge, 0.18 m
/// ahead, or earlier where the body turned): straight at it, as onto a crossroad. (Over runs on
/// randomized robots, dead ends were claimed 0.17–0.23 m short, where the tracker turned the
/// body 20–40° off the tape in the line's last centimetres.)
pub const LINE_END_WALK_MAX_M: f64 = 0.4;

/// Walking onto a crossroad: the shortest stride, a fraction of the stable one.
pub const ONTO_MIN_STRIDE: f64 = 0.5;

/// A goal on a line — where two tapes meet, with nothing to see — is reached by the distance
/// along the tape, and the leg odometry errs by up to 15 % on some floors (feet that slip
/// more or less than the gait plans). Where the estimate has been dead-reckoned further than
/// this since the last fix along the tape, m, and the tape beyond the goal reaches a crossroad
/// or a line's end closer than that, the robot walks on to it for a fix and comes back: the
/// goal is claimed on the estimate from the nearer fix. (Measured on generated courses and
/// randomized robots: claims 0.20–0.31 m off came after 1.2–3 m of dead reckoning.)
pub const DETOUR_MIN_M: f64 = 0.9;
/// Standing short of a detour's crossroad just seen, the longest wait for the junction's fix
/// from the view, s (else the sighting's fix).
pub const DETOUR_LOOK_S: f64 = 1.0;
/// Where a crossroad's tapes cross: from `exits`, where they leave the camera's view, and
/// `branches`, the unit directions in which the map's tapes leave the node (all body frame, by
/// the heading estimate), near `predicted`, where the dead reckoning puts it. Each exit is
/// matched to the branch whose direction from the predicted junction is nearest its own (within
/// [`JUNCTION_MAX_ANGLE_RAD`]). Two exits on opposite branches (a tape running through the
/// crossroad, straight or kinked at the node) give a chord, and its angle against the map's
/// chord between the same distances along the two branches gives the view's rotation (the
/// heading estimate's error, and the floor projection's where the camera sits off its
/// calibration); each exit gives the line along its branch, rotated by as much. The junction is
/// the point nearest every line (least squares); `None` with fewer than [`JUNCTION_MIN_EXITS`]
/// exits matched, fewer than two lines across each other, two tapes through it turned
/// differently (by more than [`JUNCTION_MAX_SPREAD_RAD`]), an exit farther than
/// [`JUNCTION_MAX_RESIDUAL_M`] off its line, or one in view on no branch. The matching needs
/// the prediction nearer the junction than the exits are by several times (a few centimetres
/// against the view's 0.15–0.3 m); the caller bounds how far the junction may be from it. The
/// tapes are taken for straight within the view's 0.3 m of the node (the course's curves have
/// radii of 0.5 m and more, and start away from its crossroads).
pub fn junction_of(
    exits: &[Vector2<f64>],
    branches: &[Vector2<f64>],
    predicted: Vector2<f64>,
) -> Option<Vector2<f64>> {
    junction_and_turn_of(exits, branches, predicted).map(|(j, _)| j)
}

/// [`junction_of`], with the view's rotation against the map (rad, positive where the view
/// turns the tapes left of the map's directions: the heading estimate is that much left of the
/// body's), where a tape runs through the crossroad in view.
pub fn junction_and_turn_of(
    exits: &[Vector2<f64>],
    branches: &[Vector2<f64>],
    predicted: Vector2<f64>,
) -> Option<(Vector2<f64>, Option<f64>)> {
    // The exits are matched again from each estimate: one far from the prediction may be
    // matched only once the estimate is nearer.
    let (mut j, mut matched, mut turn) = junction_from(exits, branches, predicted)?;
    for _ in 0..3 {
        let (next, m, t) = junction_from(exits, branches, j)?;
        let settled = m == matched && (next - j).norm() < 1e-6;
        (j, matched, turn) = (next, m, t);
        if settled {
            break;
        }
    }
    Some((j, turn))
}

/// One estimate of [`junction_of`] from `predicted`: the junction, how many exits were
/// matched, and the view's rotation where a pair gave it.
fn junction_from(
    exits: &[Vector2<f64>],
    branches: &[Vector2<f64>],
    predicted: Vector2<f64>,
) -> Option<(Vector2<f64>, usize, Option<f64>)> {
    let angle_of = |v: &Vector2<f64>| v.y.atan2(v.x);
    // Exits matched to branches, one per branch, the nearest in angle first (an exit seen
    // first must not take the branch of another that lies along it better).
    let mut matched: [Option<Vector2<f64>>; 8] = [None; 8];
    let mut taken = [false; 8];
    let (ne, nb) = (exits.len().min(8), branches.len().min(8));
    for _ in 0..ne.min(nb) {
        let mut best: Option<(usize, usize, f64)> = None;
        for (i, e) in exits.iter().take(ne).enumerate() {
            let v = e - predicted;
            if taken[i] || v.norm() < 0.03 {
                continue;
            }
            for (k, d) in branches.iter().take(nb).enumerate() {
                let a = wrap_angle(angle_of(&v) - angle_of(d)).abs();
                if matched[k].is_none()
                    && a <= JUNCTION_MAX_ANGLE_RAD
                    && best.is_none_or(|(_, _, b)| a < b)
                {
                    best = Some((i, k, a));
                }
            }
        }
        let Some((i, k, _)) = best else { break };
        taken[i] = true;
        matched[k] = Some(exits[i]);
    }
    // Two exits fix any two lines across each other exactly, wherever they are (the two
    // places where a single tape crosses the view, matched to two branches, would put a
    // junction ahead of the body as it walks on past the crossroad): three or more, or none.
    if matched.iter().flatten().count() < JUNCTION_MIN_EXITS {
        return None;
    }
    // Lines through the junction: (a point, a direction).
    let mut lines = [(Vector2::zeros(), Vector2::zeros()); 8];
    let mut n = 0;
    let (mut rotation, mut pairs) = (0.0, 0);
    let mut paired = [false; 8];
    for i in 0..branches.len().min(8) {
        for k in i + 1..branches.len().min(8) {
            let (Some(a), Some(b)) = (matched[i], matched[k]) else {
                continue;
            };
            if paired[i] || paired[k] || branches[i].dot(&branches[k]) > -0.94 {
                continue;
            }
            // The map's chord from exit i to exit k, at their distances from the junction as
            // estimated: the two tapes need not run on in one line (a jittered grid kinks
            // them at the node by several degrees, and 8° put an exit 0.04 m off one line).
            let (da, db) = ((a - predicted).norm(), (b - predicted).norm());
            let chord = branches[k] * db - branches[i] * da;
            let r = wrap_angle(angle_of(&(b - a)) - angle_of(&chord));
            if pairs > 0 && (r - rotation / pairs as f64).abs() > JUNCTION_MAX_SPREAD_RAD {
                // Two tapes through the crossroad that the view turns differently.
                return None;
            }
            rotation += r;
            pairs += 1;
            paired[i] = true;
            paired[k] = true;
        }
    }
    let turn = Rotation2::new(if pairs > 0 {
        rotation / pairs as f64
    } else {
        0.0
    });
    // Each exit gives the line along its branch, turned by the view's rotation.
    for k in 0..branches.len().min(8) {
        if let Some(e) = matched[k]
            && n < lines.len()
        {
            lines[n] = (e, turn * branches[k]);
            n += 1;
        }
    }
    let mut a = Matrix2::zeros();
    let mut b = Vector2::zeros();
    for (p, d) in &lines[..n] {
        let normal = Vector2::new(-d.y, d.x);
        a += normal * normal.transpose();
        b += normal * normal.dot(p);
    }
    // Two lines at 30° or more to each other: sin² ≥ 0.25.
    if n < 2 || a.determinant() < 0.25 {
        return None;
    }
    let j = a.try_inverse()? * b;
    // Every exit in view lies on a branch out of the junction (an exit that none explains
    // means a matching gone wrong: the lines then cross anywhere).
    let explained = |p: &Vector2<f64>| {
        (p - j).norm() < 0.03
            || branches.iter().take(nb).any(|d| {
                let d = turn * d;
                let v = p - j;
                v.dot(&d) > 0.0 && Vector2::new(-d.y, d.x).dot(&v).abs() <= JUNCTION_MAX_RESIDUAL_M
            })
    };
    (lines[..n]
        .iter()
        .all(|(p, d)| Vector2::new(-d.y, d.x).dot(&(p - j)).abs() <= JUNCTION_MAX_RESIDUAL_M)
        && exits.iter().take(ne).all(explained))
    .then_some((j, n, (pairs > 0).then(|| rotation / pairs as f64)))
    .filter(|(j, _, _)| j.iter().all(|v| v.is_finite()))
}

/// A junction is fixed from at least this many exits matched to its branches.
pub const JUNCTION_MIN_EXITS: usize = 3;
/// The tapes through a crossroad must be turned alike in the view within this angle, rad.
pub const JUNCTION_MAX_SPREAD_RAD: f64 = 0.1;
/// An exit is matched to a branch within this angle, rad.
pub const JUNCTION_MAX_ANGLE_RAD: f64 = 0.6;
/// An exit farther than this off its branch's line through the junction refutes it, m.
pub const JUNCTION_MAX_RESIDUAL_M: f64 = 0.03;
/// The junction must lie within this of where the dead reckoning puts it, m, plus the
/// odometry's drift since the last fix along the tape.
pub const JUNCTION_PRIOR_M: f64 = 0.15;

/// The leg odometry's error along the tape, as a fraction of the distance dead-reckoned.
pub const ALONG_DRIFT: f64 = 0.15;
/// Without such a fix to come back from, a goal on a line is claimed only this far from the
/// last fix along the tape, m: a drift of 5 % (the nominal robot's is 1–2 %; on randomized
/// robots it reaches 8–14 %) then keeps the estimate within the judge's capture radius on a
/// line, 0.20 m. The distance grows with the square root of the map's distance the scale has
/// been measured over (its error shrinks so), in units of [`CLAIM_GROWTH_M`], to at most
/// [`CLAIM_MAX_ALONG_CAP_M`]. Farther, the mission stops rather than claim the goal.
pub const CLAIM_MAX_ALONG_M: f64 = 4.0;
/// The measured distance that grows the claim's distance by a factor of √2, m.
pub const CLAIM_GROWTH_M: f64 = 2.0;
/// The cap of that distance, m.
pub const CLAIM_MAX_ALONG_CAP_M: f64 = 8.0;

/// The turn on the spot's measured error: the ratio of the body's true turn to the gait's, as
/// the line seen after a turn at a node shows it. Feet slip when the robot turns on the spot
/// (more or less than planned, by up to half on some floors), and a turn that falls short or
/// overshoots by a quarter lands on another branch. After each turn of at least
/// [`ROTATION_MIN_TURN_RAD`], the first frame with the line (a chord of 0.1 m or more on a
/// straight stretch of the departing tape) gives the body's true heading: the tape's less the
/// line's angle in the image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationScale {
    real_rad: f64,
    gait_rad: f64,
    /// The gait's rotation of the turn in progress, and of the last finished turn while its
    /// measurement is pending.
    turning_rad: f64,
    pending: Option<f64>,
}

/// Turns smaller than this are not measured, rad.
pub const ROTATION_MIN_TURN_RAD: f64 = 0.5;
/// A turn's error larger than this is another branch in view, not a measurement, rad.
const ROTATION_MAX_ERROR_RAD: f64 = 0.6;
/// The prior: this much turning at scale 1, rad.
const ROTATION_PRIOR_RAD: f64 = 2.0;

impl Default for RotationScale {
    fn default() -> Self {
        RotationScale {
            real_rad: ROTATION_PRIOR_RAD,
            gait_rad: ROTATION_PRIOR_RAD,
            turning_rad: 0.0,
            pending: None,
        }
    }
}

impl RotationScale {
    /// The scale applied to the gait's rotation while turning on the spot.
    pub fn scale(&self) -> f64 {
        (self.real_rad / self.gait_rad).clamp(0.5, 2.0)
    }
}

/// The leg odometry's measured error: the ratio of the map's distance to the gait's dead
/// reckoning, learnt on the way. The gait's stride is what the feet were asked to do; the body
/// truly moves more (feet that slip back less than planned, servos that overshoot) or less
/// (feet that creep), by a few per cent that differ from robot to robot and floor to floor.
/// Every edge followed from a node fix to the sighting of its far crossroad is a measurement:
/// the map says how far the body is from one to the other (the tape's length less the
/// camera's look-ahead), the gait how far it walked. The scale is their ratio over all such
/// edges, weighted by length, with a prior of [`ODOMETRY_PRIOR_M`] of walking at 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryScale {
    map_m: f64,
    walked_m: f64,
    /// The gait's forward distance while following the line since the last node fix, m (raw).
    since_node_m: f64,
    /// At the last measurement since the node: the map's distance from the node and the raw
    /// distance walked, m.
    last_map_m: f64,
    last_walked_m: f64,
}

/// The prior's weight, m of walking at scale 1 (a quarter of a typical measurement: the first
/// one, often 2–3 m to a bend with the scale 8–10 % off on a randomized robot, then counts
/// nearly whole; at 2 m it was discounted by 40 %, and goals 1.2 m past that bend were claimed
/// 0.23–0.25 m past them).
pub const ODOMETRY_PRIOR_M: f64 = 0.5;
/// The scale's bounds: outside them the measurement is wrong, not the odometry.
pub const ODOMETRY_SCALE_RANGE: [f64; 2] = [0.8, 1.25];
/// Edges shorter than this are no measurement, m (the sighting's spread is a few centimetres).
const ODOMETRY_MIN_EDGE_M: f64 = 1.0;

impl Default for OdometryScale {
    fn default() -> Self {
        OdometryScale {
            map_m: ODOMETRY_PRIOR_M,
            walked_m: ODOMETRY_PRIOR_M,
            since_node_m: 0.0,
            last_map_m: 0.0,
            last_walked_m: 0.0,
        }
    }
}

impl OdometryScale {
    /// The scale applied to the gait's displacement.
    pub fn scale(&self) -> f64 {
        (self.map_m / self.walked_m).clamp(ODOMETRY_SCALE_RANGE[0], ODOMETRY_SCALE_RANGE[1])
    }

    /// The distance of map over which the scale was measured, m (without the prior).
    pub fn measured_m(&self) -> f64 {
        self.map_m - ODOMETRY_PRIOR_M
    }

    fn walk(&mut self, forward_m: f64, following: bool) {
        if following {
            self.since_node_m += forward_m;
        }
    }

    fn node_fix(&mut self) {
        self.since_node_m = 0.0;
        self.last_map_m = 0.0;
        self.last_walked_m = 0.0;
    }

    /// A place seen `map_m` (by the map, along the line) from the last node fix: the far
    /// crossroad of an edge, or a bend's middle. The stretch since the previous measurement is
    /// measured once it is long enough.
    fn measure(&mut self, map_m: f64) {
        let map = map_m - self.last_map_m;
        let walked = self.since_node_m - self.last_walked_m;
        if map >= ODOMETRY_MIN_EDGE_M && walked > 0.0 {
            let r = map / walked;
            if (ODOMETRY_SCALE_RANGE[0]..=ODOMETRY_SCALE_RANGE[1]).contains(&r) {
                self.map_m += map;
                self.walked_m += walked;
            }
            self.last_map_m = map_m;
            self.last_walked_m = self.since_node_m;
        }
    }
}

impl Mission {
    /// A mission from node id `start` over `goals`, in the given order.
    pub fn new(
        course: Arc<Course>,
        start: u32,
        goals: Vec<Goal>,
        cfg: MissionConfig,
    ) -> Result<Mission, MissionFailure> {
        let node = course
            .node_index(start)
            .ok_or(MissionFailure::UnknownStart(start))?;
        let motion =
            MotionManager::new(cfg.motion).map_err(|e| MissionFailure::Config(e.to_string()))?;
        let mut path = PathManager::new(&course);
        let mut goal_mgr = GoalManager::new(goals);
        // Plan the first goal now, so that an unreachable goal is reported before the run and
        // the initial heading can face the first edge.
        let goal = goal_mgr.step(&GoalEvents::default(), 0.0);
        let mut heading = cfg.initial_heading_rad.unwrap_or(0.0);
        if let GoalCommand::Pursue { index } = goal {
            let g = &goal_mgr.goals()[index];
            match path.step(
                &PathEvents {
                    goal: Some((index, g)),
                    node,
                    edge_done: false,
                    relocalized: false,
                },
                0.0,
            ) {
                PathCommand::Failed(error) => {
                    return Err(MissionFailure::Plan {
                        goal: g.clone(),
                        error,
                    });
                }
                PathCommand::Traverse(t) if cfg.initial_heading_rad.is_none() => {
                    heading = course.departure_heading(t.edge, t.from).unwrap_or(0.0);
                }
                _ => {}
            }
        }
        let localization = Localization::new(course.clone(), node, heading, &cfg);
        Ok(Mission {
            transfer: TransferManager::new(course.clone()),
            course,
            cfg,
            goals: goal_mgr,
            path,
            motion,
            localization,
            goal,
            traversal: None,
            command_index: 0,
            approaching: false,
            seeing_last_crossroad: false,
            relocalizations: 0,
            stopped: None,
            odometry: OdometryScale::default(),
            unconfirmed: None,
            floor: FloorCheck::default(),
            floor_seen: FloorTransition::default(),
            floor_fixes: 0,
            rotation: RotationScale::default(),
            since_along_fix_m: 0.0,
            detour: None,
            detoured_for: None,
            turned_short: None,
            detour_look: false,
            onto: None,
            onto_end: false,
            end_seen: None,
        })
    }

    /// Dead-reckoned along the tape since the last fix along it, m.
    pub fn since_along_fix_m(&self) -> f64 {
        self.since_along_fix_m
    }

    /// Where the crossroad at node index `node` is, body frame, m, from where its tapes leave
    /// the view (see [`junction_and_turn_of`]), the map's branch directions there and the
    /// heading estimate, and the view's rotation against the map where a tape runs through it;
    /// `None` unless it is in view and the exits agree with the map.
    fn junction(&self, p: &Perception, node: usize) -> Option<(Vector2<f64>, Option<f64>)> {
        let c = &self.course;
        let n = c.nodes.get(node)?;
        let h = self.localization.heading();
        let to_body = Rotation2::new(-h);
        let predicted = to_body * (n.position - self.localization.position());
        let mut dirs = [Vector2::zeros(); 8];
        let mut k = 0;
        for (e, edge) in c.edges.iter().enumerate() {
            if edge.tape.is_none() || k == dirs.len() {
                continue;
            }
            for _ in 0..(usize::from(edge.from == node) + usize::from(edge.to == node)) {
                if let Some(d) = c.departure_heading(e, node)
                    && k < dirs.len()
                {
                    dirs[k] = to_body * Vector2::new(d.cos(), d.sin());
                    k += 1;
                }
            }
        }
        let (j, turn) = junction_and_turn_of(p.exits.as_slice(), &dirs[..k], predicted)?;
        let tolerance = JUNCTION_PRIOR_M + ALONG_DRIFT * self.since_along_fix_m;
        ((j - predicted).norm() <= tolerance).then_some((j, turn))
    }

    /// For goal `index`, reached by distance at node index `node` along traversal `t`: the
    /// node beyond it along the tape to walk to for a fix, if that is worth it (see
    /// [`DETOUR_MIN_M`]).
    fn detour_for(&self, index: usize, node: usize, t: Option<Traversal>) -> Option<usize> {
        let c = &self.course;
        let t = t.filter(|t| t.to == node)?;
        if self.detoured_for == Some(index)
            || self
                .cfg
                .detour_min_m
                .is_none_or(|m| self.since_along_fix_m <= m)
            || c.edge_end(node) != EdgeEnd::PassThrough
            || c.edges.get(t.edge).is_none_or(|e| e.tape.is_none())
        {
            return None;
        }
        let (k, beyond) =
            c.edges.iter().enumerate().find(|(k, e)| {
                *k != t.edge && e.tape.is_some() && (e.from == node || e.to == node)
            })?;
        let other = if beyond.from == node {
            beyond.to
        } else {
            beyond.from
        };
        let back = Traversal {
            edge: k,
            from: other,
            to: node,
        };
        let len = beyond
            .tape
            .as_ref()
            .map_or(f64::INFINITY, |tape| tape.length());
        let observable = matches!(c.edge_end(other), EdgeEnd::Crossroad | EdgeEnd::LineEnd);
        let two_way = !beyond.one_way || back.is_forward(c);
        // Worth it where the way back is shorter, and short enough to claim the goal after.
        let claimable = self.claim_max_along_m().is_none_or(|m| len <= m);
        (observable && two_way && claimable && len < self.since_along_fix_m).then_some(other)
    }

    /// Whether the robot walking traversal `t` onto a crossroad turns back short of it: the
    /// crossroad is a detour's, seen ahead on its tape, and the junction's fix is what the
    /// detour walks for. (Turning on the node, whose branches all look alike after the turn,
    /// the slip of a turn on the spot can leave the body facing a neighbouring branch: on
    /// randomized robots the tracker took it, and the goal was claimed 1.3–1.5 m off.) Only
    /// where the edge's queues are the default ones (a course's own commands are kept).
    fn detour_turns_short(&self, t: Traversal) -> bool {
        self.detour.as_ref().is_some_and(|(n, _)| *n == t.to)
            && self.localization.node() == t.to
            && self.course.edges.get(t.edge).is_some_and(|e| {
                e.tape.is_some() && e.commands.is_empty() && e.reverse_commands.is_empty()
            })
    }

    /// Turn back on the tape `short_m` short of the detour's crossroad (see
    /// [`Mission::detour_turns_short`]): the edge is done, at the crossroad as the
    /// localization has it since its sighting, and the walk back along the same tape is
    /// shortened by as much.
    fn turn_back_short(&mut self, short_m: f64) -> bool {
        let Some(t) = self.traversal else {
            return false;
        };
        self.localization.at_junction = false;
        self.detour_look = false;
        self.turned_short = Some((t.edge, t.to, short_m));
        self.transfer.arrived();
        true
    }

    /// Why the place the mission believes it is at is not confirmed by an observation, if it
    /// is not.
    pub fn unconfirmed(&self) -> Option<&str> {
        self.unconfirmed.as_deref()
    }

    /// The turn on the spot's scale as measured so far.
    pub fn rotation(&self) -> &RotationScale {
        &self.rotation
    }

    /// After a turn at a node, the first frame of the departing tape's line: the body's true
    /// heading against the estimate measures the turn (see [`RotationScale`]).
    fn measure_turn(&mut self, p: &Perception) {
        let Some(raw) = self.rotation.pending else {
            return;
        };
        let (Some(t), Some(line)) = (self.traversal, p.line) else {
            return;
        };
        if !self.motion.is_following() {
            return;
        }
        self.rotation.pending = None;
        let chord = line.far - line.near;
        let c = &self.course;
        // No bend within the first 0.6 m of the departing tape (the bends as the localization
        // keeps them: no allocation here).
        let straight = c
            .edges
            .get(t.edge)
            .and_then(|e| e.tape.as_ref())
            .is_some_and(|tape| {
                let len = tape.length();
                let forward = t.is_forward(c);
                self.localization.bends.get(t.edge).is_none_or(|bends| {
                    bends.iter().all(|b| {
                        let start = if forward { b.start_m } else { len - b.end_m };
                        start > 0.6
                    })
                })
            });
        if chord.norm() < MIN_CHORD_M || !straight || self.localization.node() != t.from {
            return;
        }
        let Some(h) = c.departure_heading(t.edge, t.from) else {
            return;
        };
        let real = wrap_angle(h - chord.y.atan2(chord.x));
        let err = wrap_angle(real - self.localization.heading());
        if err.abs() <= ROTATION_MAX_ERROR_RAD {
            let turn = self.rotation.scale() * raw + err;
            if turn * raw > 0.0 {
                self.rotation.real_rad += turn.abs();
                self.rotation.gait_rad += raw.abs();
            }
        }
    }

    /// The floor seen against the map (see [`FloorCheck`]): why the place is contradicted,
    /// once that has lasted [`FLOOR_CONTRADICTION_S`].
    fn floor_contradiction(&mut self, rgb: Option<[f64; 3]>, dt: f64) -> Option<String> {
        let colours = self.cfg.floor_colours?;
        let rgb = rgb?;
        let loc = &self.localization;
        let ahead =
            loc.position() + Vector2::new(loc.heading().cos(), loc.heading().sin()) * FLOOR_AHEAD_M;
        let radius = FLOOR_RADIUS_M + FLOOR_RADIUS_DRIFT * loc.since_fix_m();
        // The map's materials near the view: its centre and two rings of eight.
        let mut near = [false; 3];
        let index = |m: Material| match m {
            Material::White => 0,
            Material::Grey => 1,
            Material::Brown => 2,
        };
        near[index(self.course.material_at(&ahead))] = true;
        for ring in [0.5, 1.0] {
            for k in 0..8 {
                let a = k as f64 * std::f64::consts::FRAC_PI_4;
                let q = ahead + Vector2::new(a.cos(), a.sin()) * (ring * radius);
                near[index(self.course.material_at(&q))] = true;
            }
        }
        let f = &mut self.floor;
        let Some(gain) = f.gain else {
            // Calibrating: only where the map has one material all round.
            if near.iter().filter(|v| **v).count() == 1 {
                let m = self.course.material_at(&ahead);
                f.seen_sum += luma(rgb);
                f.map_sum += luma(colours.of(m));
                f.samples += 1;
                if f.samples >= FLOOR_CALIBRATION_FRAMES && f.map_sum > 0.0 {
                    f.gain = Some(f.seen_sum / f.map_sum);
                }
            }
            return None;
        };
        let seen = colours.classify(rgb.map(|v| v / gain.max(1e-6)))?;
        if near[index(seen)] {
            f.against_s = 0.0;
            return None;
        }
        f.against_s += dt;
        (f.against_s >= FLOOR_CONTRADICTION_S).then(|| {
            format!(
                "the floor ahead is {} where the map has none within {radius:.2} m of the estimate ({:.2}, {:.2}) m",
                match seen {
                    Material::White => "white",
                    Material::Grey => "grey",
                    Material::Brown => "brown",
                },
                ahead.x,
                ahead.y
            )
        })
    }

    /// Following the tape of traversal `t`: the floor's material seen this tick; a change that
    /// holds for [`FLOOR_FLIP_S`] is a floor fix ([`Localization::floor_fix`]).
    fn floor_transition(&mut self, p: &Perception, dt: f64, t: Traversal) -> Option<BendFix> {
        let colours = self.cfg.floor_colours?;
        let gain = self.floor.gain?;
        let seen = p
            .floor_rgb
            .and_then(|rgb| colours.classify(rgb.map(|v| v / gain.max(1e-6))));
        let f = &mut self.floor_seen;
        let Some(seen) = seen else {
            // Between two materials: wait.
            return None;
        };
        let Some(stable) = f.stable.filter(|&m| m != seen) else {
            f.stable = Some(seen);
            f.candidate = None;
            return None;
        };
        if f.candidate != Some(seen) {
            f.candidate = Some(seen);
            f.on_s = 0.0;
            f.walked_m = 0.0;
        }
        f.on_s += dt;
        f.walked_m += p.moved.x;
        if f.on_s < FLOOR_FLIP_S {
            return None;
        }
        let walked = f.walked_m;
        f.stable = Some(seen);
        f.candidate = None;
        let window = FLOOR_WINDOW_M + FLOOR_WINDOW_FRACTION * self.since_along_fix_m;
        self.localization
            .floor_fix(t, stable, seen, walked, FLOOR_FLIP_AHEAD_M, window)
    }

    /// Floor fixes so far: floor boundaries crossed where the map has them.
    pub fn floor_fixes(&self) -> u32 {
        self.floor_fixes
    }

    /// The leg odometry's scale as measured so far.
    pub fn odometry(&self) -> &OdometryScale {
        &self.odometry
    }

    pub fn course(&self) -> &Course {
        &self.course
    }

    pub fn localization(&self) -> &Localization {
        &self.localization
    }

    pub fn route(&self) -> Option<&Route> {
        self.path.route()
    }

    pub fn replans(&self) -> u32 {
        self.path.replans()
    }

    /// Crossroads that put the robot somewhere the route did not expect.
    pub fn relocalizations(&self) -> u32 {
        self.relocalizations
    }

    /// The motion command running now.
    pub fn motion_command(&self) -> &MotionCommand {
        self.motion.command()
    }

    fn stop(&mut self, failure: MissionFailure) -> MissionOutput {
        let status = MissionStatus::Stopped(failure);
        self.stopped = Some(status.clone());
        MissionOutput {
            gait: GaitCommand::STOP,
            status,
            crossroad: None,
        }
    }

    fn edge_name(&self) -> String {
        self.traversal
            .and_then(|t| self.course.edges.get(t.edge))
            .map_or_else(String::new, |e| e.name.clone())
    }

    /// One tick.
    pub fn step(&mut self, p: &Perception, dt: f64) -> MissionOutput {
        if let Some(status) = &self.stopped {
            return MissionOutput {
                gait: GaitCommand::STOP,
                status: status.clone(),
                crossroad: None,
            };
        }
        // The gait's displacement, corrected by the odometry's measured scale: every layer
        // (dead reckoning, distances along edges) sees the corrected one.
        self.odometry
            .walk(p.moved.x, self.motion.is_following() && p.line.is_some());
        let turning = matches!(self.motion.command().action, MotionAction::Turn { .. })
            && !self.motion.is_done();
        if turning {
            self.rotation.turning_rad += p.turned_rad;
        } else if self.rotation.turning_rad != 0.0 {
            if self.rotation.turning_rad.abs() >= ROTATION_MIN_TURN_RAD {
                self.rotation.pending = Some(self.rotation.turning_rad);
            }
            self.rotation.turning_rad = 0.0;
        }
        let corrected = Perception {
            moved: p.moved * self.odometry.scale(),
            turned_rad: if turning {
                p.turned_rad * self.rotation.scale()
            } else {
                p.turned_rad
            },
            ..*p
        };
        let p = &corrected;
        self.localization.dead_reckon(p);
        self.since_along_fix_m += p.moved.x.abs();
        self.measure_turn(p);
        match self.traversal {
            Some(t) if self.motion.is_following() && p.line.is_some() && !self.approaching => {
                let was_off = self.localization.off_tape;
                self.localization.bend_shift = None;
                self.localization.bend_missed = false;
                self.localization
                    .follow_tape(t, p.moved.x, p.turned_rad, p.line, p.crossroad);
                if self.localization.bend_missed && self.unconfirmed.is_none() {
                    self.unconfirmed = Some(format!(
                        "the body did not turn through a bend of edge `{}`",
                        self.course
                            .edges
                            .get(t.edge)
                            .map_or("?", |e| e.name.as_str())
                    ));
                }
                if let Some(f) = self.localization.bend_shift {
                    // The distances along the edge move with the estimate, and the odometry
                    // is measured against the bend's place on the map.
                    self.motion.shift_forward(f.shift_m);
                    self.odometry.measure(f.at_m);
                    self.since_along_fix_m = 0.0;
                }
                if let Some(f) = self.floor_transition(p, dt, t) {
                    // The same for a floor boundary crossed.
                    self.motion.shift_forward(f.shift_m);
                    self.odometry.measure(f.at_m);
                    self.since_along_fix_m = 0.0;
                    self.floor_fixes += 1;
                }
                // (Past the tape's end the body may be on the node: see
                // `Localization::past_end_m` below.)
                if was_off.is_none()
                    && self.localization.off_tape.is_some()
                    && self.unconfirmed.is_none()
                    && self.localization.past_end_m.is_none()
                {
                    self.unconfirmed = Some(format!(
                        "the body did not turn as the tape of edge `{}` does",
                        self.course
                            .edges
                            .get(t.edge)
                            .map_or("?", |e| e.name.as_str())
                    ));
                }
            }
            _ => {
                self.localization.track = None;
                self.localization.bend_shift = None;
                // A change of floor seen off the tape's track is no fix.
                self.floor_seen = FloorTransition::default();
            }
        }
        if let Some(t) = self.traversal
            && let Some(m) = self.localization.past_end_m
            && self.unconfirmed.is_none()
            && self.course.is_crossroad(t.to)
            && self.localization.node() != t.to
            && m > self.cfg.look_ahead_m + ALONG_DRIFT * self.localization.since_fix_m
        {
            // The estimate went on past the tape's end further than the camera looks ahead
            // (and the drift), and no crossroad was seen where the map has one: the body may
            // have left the tape short of it (the tracker cut onto a branch), and a crossroad
            // seen next is not taken for this one on the route's word.
            self.unconfirmed = Some(format!(
                "the crossroad at node {} was not seen where the map has it",
                self.course.nodes.get(t.to).map_or(0, |n| n.id)
            ));
        }
        if let Some(why) = self.floor_contradiction(p.floor_rgb, dt) {
            return self.stop(MissionFailure::Lost(why));
        }
        // Localization: a crossroad seen while following the line.
        let expected = self.traversal.filter(|_| {
            self.motion.command().until == Some(StopCriterion::Crossroad) && !self.approaching
        });
        // The crossroad just left does not end the edge either, for as long as it stays in view.
        self.seeing_last_crossroad = p.crossroad
            && (self.seeing_last_crossroad
                || self
                    .localization
                    .sees_last_crossroad(expected.map(|t| t.to)));
        // Walking onto a crossroad: straight at where its tapes cross, as the view shows it
        // (following the line there would turn the body onto a branch).
        if let Some(j) = &mut self.onto {
            *j = Rotation2::new(-p.turned_rad) * (*j - p.moved);
        }
        if let Some(e) = &mut self.end_seen {
            *e = Rotation2::new(-p.turned_rad) * (*e - p.moved);
        }
        if self.motion.command().until == Some(StopCriterion::LineLost) && p.line_end.is_some() {
            self.end_seen = p.line_end;
        }
        let onto_walk = self.onto.is_some() && self.motion.command().action == MotionAction::Stop;
        let mut short_of = None;
        match self.traversal {
            Some(t)
                if self.course.is_crossroad(t.to)
                    && !self.motion.is_done()
                    && (onto_walk
                        || self.detour_look
                        || matches!(
                            self.motion.command().until,
                            Some(StopCriterion::DistanceM(CROSSROAD_APPROACH_M))
                                | Some(StopCriterion::CrossroadPassed(_))
                        )) =>
            {
                if let Some((j, turn)) = self.junction(p, t.to) {
                    // The junction seen fixes the pose: the heading by the view's rotation
                    // against the map (the leg odometry's turning errs most in these
                    // sideways steps: on a randomized robot it reported 28° left while the
                    // body turned 12° right), the position by where the node is seen.
                    self.localization.junction_fix(t.to, j, turn);
                    if self.detour_look {
                        // A detour's crossroad: turned back here, short of it.
                        short_of = Some(j.x.max(0.0));
                    } else {
                        self.onto = Some(j);
                        if !onto_walk {
                            self.motion.start(MotionCommand::new(
                                MotionAction::Stop,
                                Some(StopCriterion::TimeS(ONTO_MAX_S)),
                            ));
                        }
                    }
                }
            }
            _ if self.onto_end => {}
            _ => self.onto = None,
        }
        let mut out = if self.seeing_last_crossroad {
            self.motion.step(
                &Perception {
                    crossroad: false,
                    ..*p
                },
                dt,
            )
        } else {
            self.motion.step(p, dt)
        };
        if let Some(j) = self.onto
            && out.status == MotionStatus::Running
            && self.motion.command().action == MotionAction::Stop
        {
            if j.norm() <= ONTO_TOLERANCE_M {
                self.onto = None;
                self.onto_end = false;
                out = MotionOutput {
                    gait: GaitCommand::STOP,
                    status: MotionStatus::Done,
                };
            } else {
                // Strides no shorter than half the stable one: a stride shrunk to what is
                // left takes ever more cycles to cover it, and the feet slip in each (measured
                // on a randomized robot: 0.1 m dead-reckoned in 10 s while the body truly
                // went 0.45 m).
                let direction = j.y.atan2(j.x);
                let stride = self.motion.stable_step(direction);
                out.gait = GaitCommand {
                    step_length: stride.min(j.norm().max(ONTO_MIN_STRIDE * stride)),
                    direction,
                    rotation: 0.0,
                };
            }
        }
        if out.status == MotionStatus::Done
            && self.motion.ended_at_bound()
            && self.motion.command().until == Some(StopCriterion::Crossroad)
            && self.unconfirmed.is_none()
        {
            let node = self
                .traversal
                .and_then(|t| self.course.nodes.get(t.to))
                .map_or(0, |n| n.id);
            self.unconfirmed = Some(format!(
                "the crossroad at node {node} was not seen where the map has it"
            ));
        }
        if out.status == MotionStatus::Done
            && !self.motion.ended_at_bound()
            && self.motion.command().until == Some(StopCriterion::LineLost)
        {
            // The line's end seen where the map has a dead end: a fix.
            self.unconfirmed = None;
            self.since_along_fix_m = 0.0;
        }
        // Where the place is unconfirmed, a crossroad seen is not taken for the expected one
        // on the route's word: it is the crossroad nearest where the dead reckoning says.
        let trusted = self.unconfirmed.is_none();
        let sighting = self.localization.step(
            p,
            dt,
            self.motion.is_following()
                || out.status == MotionStatus::Done
                    && self.motion.command().action == MotionAction::FollowLine,
            expected.map(|t| t.to).filter(|_| trusted),
        );
        if sighting.is_some_and(|s| s.expected || s.plausible) {
            // A crossroad seen where the map has one: the expected one, or one near where the
            // dead reckoning says.
            self.unconfirmed = None;
            self.since_along_fix_m = 0.0;
        }
        if let (Some(s), Some(t)) = (sighting, expected)
            && s.expected
            && let Some(tape) = self.course.edges.get(t.edge).and_then(|e| e.tape.as_ref())
        {
            self.odometry.measure(tape.length() - self.cfg.look_ahead_m);
        }
        if self.detour_look && out.status == MotionStatus::Done {
            // No fix from the view: the sighting's.
            short_of = short_of.or(Some(self.cfg.look_ahead_m));
        }
        let turned_back = short_of.is_some_and(|m| self.turn_back_short(m));
        if turned_back {
            out.status = MotionStatus::Idle;
        } else if let (Some(s), Some(t)) = (sighting, expected)
            && s.expected
            && self.detour_turns_short(t)
        {
            // Stand and look at it (walking on, the tracker may take one of its branches).
            self.detour_look = true;
            self.motion.start(MotionCommand::new(
                MotionAction::Stop,
                Some(StopCriterion::TimeS(DETOUR_LOOK_S)),
            ));
            out = self.motion.step(
                &Perception {
                    moved: Vector2::zeros(),
                    turned_rad: 0.0,
                    ..*p
                },
                0.0,
            );
        }
        if let Some(s) = sighting
            && !s.expected
            && !s.unambiguous()
        {
            // A crossroad where the map has none near the estimate, and more than one about
            // as near: the place is not known, and taking the nearest crossroad for it has the
            // robot claim goals where it is not (on randomized robots, 5.1 m off after a wrong
            // branch). It stops, lost.
            return self.stop(MissionFailure::Lost(format!(
                "a crossroad seen where the map has none near the estimate: the nearest, node \
                 {}, is {:.2} m from where the estimate puts it, the next {:.2} m",
                self.course.nodes.get(s.node).map_or(0, |n| n.id),
                s.seen_at_m,
                s.runner_up_m
            )));
        }
        let mut relocalized = false;
        if let Some(s) = sighting
            && !s.expected
        {
            // Off the plan: walk onto the node, then re-plan from it.
            relocalized = true;
            self.relocalizations += 1;
            self.approaching = true;
            self.transfer.reset();
            self.motion.start(MotionCommand::new(
                MotionAction::FollowLine,
                Some(StopCriterion::DistanceM(CROSSROAD_APPROACH_M)),
            ));
            out = self.motion.step(
                &Perception {
                    moved: Vector2::zeros(),
                    turned_rad: 0.0,
                    ..*p
                },
                0.0,
            );
        }

        let mut edge_done = turned_back;
        for _ in 0..self.cfg.max_cascade {
            if self.approaching {
                match out.status {
                    MotionStatus::Done => {
                        self.approaching = false;
                        self.localization.arrive(self.localization.node(), None);
                        self.odometry.node_fix();
                        relocalized = true;
                    }
                    MotionStatus::Failed(failure) => {
                        return self.stop(MissionFailure::Motion {
                            edge: self.edge_name(),
                            index: self.command_index,
                            failure,
                        });
                    }
                    _ => {
                        return MissionOutput {
                            gait: out.gait,
                            status: self.running_status(),
                            crossroad: sighting,
                        };
                    }
                }
            }
            // Goal and path layers.
            let path_cmd = loop {
                let goal = match (&self.detour, self.goal) {
                    // The detour is planned as a goal of its own (an index no goal has).
                    (Some((_, g)), GoalCommand::Pursue { .. }) => Some((usize::MAX, g)),
                    (None, GoalCommand::Pursue { index }) => {
                        Some((index, &self.goals.goals()[index]))
                    }
                    (_, GoalCommand::Finished) => None,
                };
                let cmd = self.path.step(
                    &PathEvents {
                        goal,
                        node: self.localization.node(),
                        edge_done,
                        relocalized,
                    },
                    dt,
                );
                edge_done = false;
                relocalized = false;
                let detour = match (&cmd, self.goal, self.goals.goals().get(self.goal_index())) {
                    (
                        PathCommand::GoalReached,
                        GoalCommand::Pursue { index },
                        Some(Goal::Node(id)),
                    ) if self.detour.is_none() => self
                        .course
                        .node_index(*id)
                        .and_then(|n| self.detour_for(index, n, self.traversal))
                        .map(|n| (index, n)),
                    _ => None,
                };
                match cmd {
                    PathCommand::GoalReached if self.detour.is_some() => {
                        // At the detour's node: now to the goal, from there.
                        self.detour = None;
                        continue;
                    }
                    PathCommand::GoalReached if detour.is_some() => {
                        if let Some((index, n)) = detour {
                            self.detoured_for = Some(index);
                            let id = self.course.nodes[n].id;
                            self.detour = Some((n, Goal::Node(id)));
                        }
                        continue;
                    }
                    PathCommand::GoalReached
                        if self.detour.is_none()
                            && self.reached_by_distance()
                            && self
                                .claim_max_along_m()
                                .is_some_and(|m| self.since_along_fix_m > m) =>
                    {
                        return self.stop(MissionFailure::Lost(format!(
                            "at the goal by {:.1} m of dead reckoning along the tape since the \
                             last fix, with none to come back from: not claimed",
                            self.since_along_fix_m
                        )));
                    }
                    PathCommand::GoalReached if self.unconfirmed.is_some() => {
                        let why = self.unconfirmed.clone().unwrap_or_default();
                        return self.stop(MissionFailure::Lost(format!(
                            "at the goal by dead reckoning only ({why}): not claimed"
                        )));
                    }
                    PathCommand::GoalReached => {
                        self.goal = self.goals.step(&GoalEvents { reached: true }, dt);
                        if self.goal == GoalCommand::Finished {
                            self.stopped = Some(MissionStatus::Finished);
                            return MissionOutput {
                                gait: GaitCommand::STOP,
                                status: MissionStatus::Finished,
                                crossroad: sighting,
                            };
                        }
                    }
                    other => break other,
                }
            };
            let traversal = match path_cmd {
                PathCommand::Traverse(t) => Some(t),
                PathCommand::Failed(error) => {
                    let goal = match self.goal {
                        GoalCommand::Pursue { index } => self.goals.goals()[index].clone(),
                        GoalCommand::Finished => Goal::Node(0),
                    };
                    return self.stop(MissionFailure::Plan { goal, error });
                }
                PathCommand::Idle | PathCommand::GoalReached => None,
            };
            let goal_node = match self.goal {
                GoalCommand::Pursue { index } => match &self.goals.goals()[index] {
                    Goal::Node(id) => self.course.node_index(*id),
                    Goal::Edge(_) => None,
                },
                GoalCommand::Finished => None,
            };
            self.transfer.set_goal_node(goal_node);
            let t_cmd = self.transfer.step(
                &TransferEvents {
                    traversal,
                    heading_rad: self.localization.heading(),
                    motion: out.status,
                },
                dt,
            );
            self.traversal = traversal;
            // A blind walk that stopped on its dead end's tape beyond the end: back along it.
            let t_cmd = match t_cmd {
                TransferCommand::EdgeDone => traversal
                    .and_then(|t| self.back_to_line_end(t))
                    .and_then(|q| self.transfer.extend(&q, self.localization.heading()))
                    .unwrap_or(TransferCommand::EdgeDone),
                other => other,
            };
            match t_cmd {
                TransferCommand::Start { index, mut command } => {
                    self.command_index = index;
                    // A line's end counts only after a distance, so that a line lost at a
                    // curve is searched for; from an estimate that may be off along the tape,
                    // the end may come sooner by that much.
                    // (A blind walk's follow of the tape it found is measured from where it
                    // found it: not shortened.)
                    let taped = traversal
                        .and_then(|t| self.course.edges.get(t.edge))
                        .is_some_and(|e| e.tape.is_some());
                    // The walk onto a dead end is measured from where its line was last seen:
                    // the body walked on while the line's loss was confirmed (over 290 dead
                    // ends claimed on randomized robots, it stopped 0.041 m past them on
                    // average when the walk was measured from the confirmation).
                    let end_walk = command.action == MotionAction::WalkBlind
                        && command.until == Some(StopCriterion::DistanceM(LINE_END_APPROACH_M))
                        && self.motion.command().until == Some(StopCriterion::LineLost);
                    let end_seen = self.end_seen.take();
                    if end_walk {
                        command.until = Some(StopCriterion::DistanceM(
                            (LINE_END_APPROACH_M - self.motion.forward_since_line_m()).max(0.0),
                        ));
                    }
                    if self.onto_end {
                        self.onto = None;
                        self.onto_end = false;
                    }
                    if end_walk
                        && let Some(e) = end_seen
                            .filter(|e| e.x > ONTO_TOLERANCE_M && e.norm() <= LINE_END_WALK_MAX_M)
                    {
                        // Onto the end as it was seen: the body may have turned off the tape
                        // as its end came near (the end jumps in the view), and then the line
                        // leaves the view early, or the walk straight ahead goes beside it.
                        self.onto = Some(e);
                        self.onto_end = true;
                        command = MotionCommand::new(
                            MotionAction::Stop,
                            Some(StopCriterion::TimeS(ONTO_MAX_S)),
                        );
                    }
                    if command.until == Some(StopCriterion::LineLost)
                        && taped
                        && let Some(m) = command.min_distance_m
                    {
                        command.min_distance_m =
                            Some((m - ALONG_DRIFT * self.since_along_fix_m).max(0.0));
                    }
                    self.motion.start(command);
                    if let (Some((edge, node, short)), Some(t)) = (self.turned_short, traversal) {
                        if t.edge != edge || t.from != node {
                            self.turned_short = None;
                        } else if command.action == MotionAction::FollowLine
                            && matches!(command.until, Some(StopCriterion::DistanceM(_)))
                        {
                            // The walk back starts that much along the edge.
                            self.motion.shift_forward(short);
                            self.turned_short = None;
                        }
                    }
                    // The new command acts this tick (no time passes).
                    out = self.motion.step(
                        &Perception {
                            moved: Vector2::zeros(),
                            turned_rad: 0.0,
                            ..*p
                        },
                        0.0,
                    );
                    if matches!(out.status, MotionStatus::Running | MotionStatus::Recovering) {
                        return MissionOutput {
                            gait: out.gait,
                            status: self.running_status(),
                            crossroad: sighting,
                        };
                    }
                }
                TransferCommand::Continue => {
                    return MissionOutput {
                        gait: out.gait,
                        status: self.running_status(),
                        crossroad: sighting,
                    };
                }
                TransferCommand::EdgeDone => {
                    // A blind walk that ends stopped on the line it found, or at the end of a
                    // dead end's tape it followed: the dead reckoning should put the body where
                    // the map has the node (a tape along the walk, first seen past its end,
                    // would put it beyond; a follow that found no line, where the walk left
                    // it).
                    if let Some(t) = traversal
                        && self.unconfirmed.is_none()
                        && self
                            .course
                            .edges
                            .get(t.edge)
                            .is_some_and(|e| e.tape.is_none())
                        && (self.motion.command().action == MotionAction::StopOnLine
                            || self.course.edge_end(t.to) == EdgeEnd::LineEnd)
                        && let Some(n) = self.course.nodes.get(t.to)
                    {
                        let d = (self.localization.position() - n.position).norm();
                        let limit =
                            BLIND_ARRIVAL_M + BLIND_ARRIVAL_DRIFT * self.localization.since_fix_m();
                        if d > limit {
                            self.unconfirmed = Some(format!(
                                "a blind walk ended {d:.2} m from node {} by dead reckoning, beyond {limit:.2} m",
                                n.id
                            ));
                        }
                    }
                    if let Some(t) = traversal
                        && self.unconfirmed.is_none()
                        && matches!(
                            self.course.edge_end(t.to),
                            EdgeEnd::Crossroad | EdgeEnd::LineEnd
                        )
                    {
                        // On a node the view confirmed: a fix along the tape.
                        self.since_along_fix_m = 0.0;
                    }
                    if let Some(t) = traversal {
                        let heading = self.arrival_heading(t, p.line);
                        self.localization.arrive(t.to, heading);
                        self.odometry.node_fix();
                    }
                    self.transfer.arrived();
                    edge_done = true;
                    out.status = MotionStatus::Idle;
                }
                TransferCommand::Idle => {
                    return MissionOutput {
                        gait: GaitCommand::STOP,
                        status: self.running_status(),
                        crossroad: sighting,
                    };
                }
                TransferCommand::Failed { index, failure } => {
                    return self.stop(MissionFailure::Motion {
                        edge: self.edge_name(),
                        index,
                        failure,
                    });
                }
            }
        }
        self.stop(MissionFailure::NoProgress)
    }

    /// The heading on arriving: with a line in view that lies along one of the node's tapes,
    /// the heading at which it does (see [`line_heading`]); else the tape's tangent at
    /// the node when the edge ended following its line; else the dead-reckoned heading.
    fn arrival_heading(&self, t: Traversal, line: Option<LinePoints>) -> Option<f64> {
        let loc = &self.localization;
        if let Some(h) =
            line.and_then(|l| line_heading(&self.course, t.to, l, loc.position(), loc.heading()))
        {
            return Some(h);
        }
        let e = self.course.edges.get(t.edge)?;
        let followed = self.motion.command().action == MotionAction::FollowLine
            && self.localization.track.is_some_and(|k| k.edge == t.edge);
        if e.tape.is_some() && e.kind != EdgeKind::OffLine && followed {
            self.course.arrival_heading(t.edge, t.to)
        } else {
            None
        }
    }

    /// Where the far point of the line should be looked for (rad, body frame, positive left):
    /// leaving a crossroad along an edge with a neighbouring branch within
    /// `AIM_NEIGHBOUR_RAD` of it, away from that neighbour by half their angle (at most
    /// `AIM_MAX_RAD`) for the first `AIM_DISTANCE_M`; otherwise straight ahead. The two
    /// branches leave the junction side by side, and a heading a little off would take the
    /// tracker onto the neighbour; which side of it its own branch lies on does not depend on
    /// the heading.
    pub fn far_point_aim_rad(&self) -> f64 {
        let Some(t) = self.traversal else {
            return 0.0;
        };
        let c = &self.course;
        let following = self.motion.command().action == MotionAction::FollowLine;
        if !following
            || self.approaching
            || self.localization.node() != t.from
            || self.localization.since_fix_m > AIM_DISTANCE_M
            || !c.is_crossroad(t.from)
        {
            return 0.0;
        }
        let Some(own) = c.departure_heading(t.edge, t.from) else {
            return 0.0;
        };
        let neighbour = c
            .edges
            .iter()
            .enumerate()
            .filter(|(i, e)| {
                *i != t.edge && e.tape.is_some() && (e.from == t.from || e.to == t.from)
            })
            .filter_map(|(i, _)| c.departure_heading(i, t.from))
            .map(|h| wrap_angle(h - own))
            .filter(|d| d.abs() < AIM_NEIGHBOUR_RAD)
            .min_by(|a, b| a.abs().total_cmp(&b.abs()));
        match neighbour {
            Some(d) => -d.signum() * (d.abs() / 2.0).min(AIM_MAX_RAD),
            None => 0.0,
        }
    }

    /// How far from the last fix along the tape a goal on a line may be claimed, m (see
    /// [`CLAIM_MAX_ALONG_M`]).
    fn claim_max_along_m(&self) -> Option<f64> {
        let measured = self.odometry.measured_m().max(0.0);
        self.cfg.claim_max_along_m.map(|m| {
            (m * (1.0 + measured / CLAIM_GROWTH_M).sqrt()).min(CLAIM_MAX_ALONG_CAP_M.max(m))
        })
    }

    /// The goal being pursued is a node where two tapes meet, reached along one of them by
    /// distance.
    fn reached_by_distance(&self) -> bool {
        let node = match (self.goal, self.traversal) {
            (GoalCommand::Pursue { index }, Some(t)) => match self.goals.goals().get(index) {
                Some(Goal::Node(id)) => self.course.node_index(*id).filter(|n| *n == t.to),
                _ => None,
            },
            _ => None,
        };
        node.is_some_and(|n| self.course.edge_end(n) == EdgeEnd::PassThrough)
    }

    fn goal_index(&self) -> usize {
        match self.goal {
            GoalCommand::Pursue { index } => index,
            GoalCommand::Finished => usize::MAX,
        }
    }

    /// The walk back along a dead end's tape after a blind walk onto it stopped on that tape
    /// beyond the end: the tape leaves the dead end along the walk, and a frame that missed the
    /// end put the stop at the tape's far side of the view (on the seed's course, rapier model,
    /// 0.38 m past node 11). Where the estimate is beyond the node along its tape by more than
    /// the blind arrival's tolerance, the robot turns back along the tape, follows it to its
    /// end and walks [`LINE_END_APPROACH_M`] onto the node: the line's end confirms it. `None`
    /// where that does not apply (the walk's arrival check then judges).
    fn back_to_line_end(&self, t: Traversal) -> Option<[QueuedCommand; 3]> {
        if self.unconfirmed.is_some()
            || self.course.edges.get(t.edge)?.tape.is_some()
            || self.motion.command().action != MotionAction::StopOnLine
            || self.course.edge_end(t.to) != EdgeEnd::LineEnd
        {
            return None;
        }
        let node = self.course.nodes.get(t.to)?.position;
        let k = self.course.tape_at(t.to)?;
        let h = self.course.departure_heading(k, t.to)?;
        let along = Vector2::new(h.cos(), h.sin());
        let r = self.localization.position() - node;
        let s = r.dot(&along);
        let lateral = (r.x * along.y - r.y * along.x).abs();
        let limit = BLIND_ARRIVAL_M + BLIND_ARRIVAL_DRIFT * self.localization.since_fix_m();
        // Stopped on the tape without its end in view, the body is on it beyond the end, and
        // the estimate says by how much as well as the blind walk's drift allows: by more
        // than the node's capture, the line's end decides.
        let beyond = if self.motion.stops_at_line_end() {
            r.norm() > limit
        } else {
            s > BLIND_ARRIVAL_M
        };
        if !beyond || s <= 0.0 || lateral > limit {
            return None;
        }
        Some([
            QueuedCommand::new(
                Action::TurnTo {
                    heading_rad: wrap_angle(h + std::f64::consts::PI),
                },
                None,
            ),
            QueuedCommand::new(Action::FollowLine, Some(StopCriterion::LineLost))
                .with_max_distance(s + SEEK_DISTANCE_M),
            QueuedCommand::new(
                Action::WalkBlind,
                Some(StopCriterion::DistanceM(LINE_END_APPROACH_M)),
            ),
        ])
    }

    fn running_status(&self) -> MissionStatus {
        match self.goal {
            GoalCommand::Pursue { index } => MissionStatus::Running {
                goal: index,
                traversal: self.traversal,
                command: self.command_index,
            },
            GoalCommand::Finished => MissionStatus::Finished,
        }
    }
}
