//! Transfer commands: how the robot moves along one edge (seed §14.5).
//!
//! Each edge of the course carries a *command queue*: actions (follow the line, turn, walk
//! blind, seek the line, stop on the line), each with its *command data*, the stop criterion
//! that ends it (distance travelled, line lost, line found, time, crossroad seen). The queue is
//! data in the course file (`[[edges.commands]]`, and `[[edges.reverse_commands]]` for the
//! other direction of a two-way edge); an edge without one gets the [default
//! queue](default_queue).
//!
//! Signs and units: angles in rad, counter-clockwise (left) positive seen from above; distances
//! in m, times in s.

use serde::{Deserialize, Serialize};

/// The stop criterion of a command (the seed's "command data", §14.5).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum StopCriterion {
    /// Distance travelled forward since the command began, m.
    DistanceM(f64),
    /// Time since the command began, s.
    TimeS(f64),
    /// The line is no longer seen (e.g. its end at a dead end).
    LineLost,
    /// The line is seen.
    LineFound,
    /// A crossroad comes into view (one that was not already in view when the command began).
    Crossroad,
    /// The crossroad in view has left the view (its branches pass the footprint's near edge)
    /// and the body has walked this much further forward, m.
    CrossroadPassed(f64),
}

/// The kind of a command in the course file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    FollowLine,
    Turn,
    TurnToEdge,
    WalkBlind,
    SeekLine,
    StopOnLine,
}

/// One command as written in the course file (validated into [`QueuedCommand`] on load).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandConfig {
    pub action: ActionKind,
    /// Stop criterion; required for `follow_line` and `walk_blind`, `line_found` by default for
    /// `seek_line`, not allowed for the turns and `stop_on_line` (they end by themselves).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub until: Option<StopCriterion>,
    /// `turn`: angle to turn, rad (positive left).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_rad: Option<f64>,
    /// `turn_to_edge`: name of the edge to face; it must touch the node the queue starts at.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub edge: Option<String>,
    /// Failure bound: the command fails if its criterion is not met within this distance, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_distance_m: Option<f64>,
    /// Failure bound: the command fails if its criterion is not met within this time, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_time_s: Option<f64>,
}

/// What a queued command does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Track the line with the line-tracking controller.
    FollowLine,
    /// Turn on the spot by this angle, rad (positive left).
    Turn { angle_rad: f64 },
    /// Turn on the spot to face the departure direction of an edge (index into
    /// [`Course::edges`](crate::Course::edges)) at the node the robot is at; the angle is worked
    /// out from the heading estimate when the command begins.
    TurnToEdge { edge: usize },
    /// Turn on the spot to face this heading, world frame, rad (worked out from the heading
    /// estimate when the command begins).
    TurnTo { heading_rad: f64 },
    /// Walk straight ahead ignoring the line.
    WalkBlind,
    /// Walk straight ahead looking for the line.
    SeekLine,
    /// Walk onto the line just found (its nearest point under the body centre), then stop.
    StopOnLine,
}

/// A validated command of an edge's queue.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QueuedCommand {
    pub action: Action,
    pub until: Option<StopCriterion>,
    pub max_distance_m: Option<f64>,
    pub max_time_s: Option<f64>,
    /// Reaching the distance bound completes the command instead of failing it: a crossroad
    /// whose branches stay out of the camera's narrow view is passed by dead reckoning.
    pub done_at_bound: bool,
    /// The stop criterion counts only after this distance, m: a line lost at a curve early on
    /// the edge is a line to search for, not the edge's end.
    pub min_distance_m: Option<f64>,
}

impl QueuedCommand {
    pub fn new(action: Action, until: Option<StopCriterion>) -> Self {
        Self {
            action,
            until,
            max_distance_m: None,
            max_time_s: None,
            done_at_bound: false,
            min_distance_m: None,
        }
    }

    /// Count the stop criterion only after `m` metres.
    pub fn with_min_distance(mut self, m: f64) -> Self {
        self.min_distance_m = Some(m);
        self
    }

    pub fn with_max_distance(mut self, m: f64) -> Self {
        self.max_distance_m = Some(m);
        self
    }

    /// Complete, rather than fail, at the distance bound.
    pub fn done_at_bound(mut self) -> Self {
        self.done_at_bound = true;
        self
    }
}

/// How far past a crossroad's first sighting the robot keeps following the line before the
/// node counts as reached, m. The camera sees the floor 0.18–0.48 m ahead of the body centre
/// (SPEC §3), but a junction's branches enter the view later than its centre does (on a
/// curve, or a tee's side branch): measured against the simulator's ground truth on generated
/// courses and the seed's, 0.35 m walked the body 0.1–0.2 m past the node, 0.25 m ends it
/// within the judge's 0.15 m more often. (Walking on until the branches leave the view at the
/// footprint's near edge was tried: the tracker turns onto a branch of a tee approached up its
/// stem, and walking straight instead leaves a curved approach's tape.) The seed does not say
/// how the approach is done.
pub const CROSSROAD_APPROACH_M: f64 = 0.25;

/// At a crossroad that is the goal, where the body must end on the node, the approach goes on
/// straight ahead until the crossroad has left the view — its branches pass the footprint's
/// near edge, 0.18 m ahead of the body centre (SPEC §3) — and then this much further, m: a mark
/// that does not depend on where the branches first came into view. (Straight ahead, not along
/// the line: a tracker turns onto a branch of a tee approached up its stem.)
pub const GOAL_CROSSROAD_EXIT_M: f64 = 0.16;

/// That approach is bounded by this distance, m (the view's depth, 0.48 m, and a little).
pub const GOAL_APPROACH_MAX_M: f64 = 0.6;

/// At a dead end the line is lost when its end leaves the camera's view at the footprint's
/// near edge, 0.18 m ahead of the body centre (SPEC §3): walked blind onto the node, m.
pub const LINE_END_APPROACH_M: f64 = 0.18;

/// A blind walk onto a node that has tape stops this far short of it and then seeks the line,
/// m (the camera sees the line before the body is over it).
pub const SEEK_MARGIN_M: f64 = 0.3;

/// Distance over which a default seek looks for the line, m.
pub const SEEK_DISTANCE_M: f64 = 0.6;

/// A blind walk ends off its aim by a fraction of its length (the turn before it is 10 % off
/// on floors where the feet slip, the odometry's scale up to 15 %): the seek begins this
/// fraction of the walk earlier than [`SEEK_MARGIN_M`] and looks as much further. Measured on
/// a randomized robot: a 1.8 m walk crossed the tape it was aimed down while still walking
/// blind, and the seek after it found nothing.
pub const SEEK_EARLY_FRACTION: f64 = 0.15;

/// Walks longer than this get the slack of [`SEEK_EARLY_FRACTION`] and
/// [`BLIND_AIM_FRACTION`], m; shorter ones keep the seed's margins (the seed's own blind edge,
/// 0.36 m between two dead ends, does not cross the tape early, and aimed further down it the
/// robot reached the dead end turned off its tape).
pub const LONG_WALK_M: f64 = 1.0;

/// A blind walk of `walk_m` towards tape: walked blind to [`SEEK_MARGIN_M`] plus
/// [`SEEK_EARLY_FRACTION`] of it short, then sought as far past it.
fn walk_then_seek(q: &mut Vec<QueuedCommand>, walk_m: f64) {
    let slack = if walk_m > LONG_WALK_M {
        SEEK_EARLY_FRACTION * walk_m
    } else {
        0.0
    };
    let blind = (walk_m - SEEK_MARGIN_M - slack).max(0.0);
    // Where the default seek would end, and the slack beyond.
    let end = walk_m - SEEK_MARGIN_M + SEEK_DISTANCE_M + slack;
    if blind > 0.0 {
        q.push(QueuedCommand::new(
            Action::WalkBlind,
            Some(StopCriterion::DistanceM(blind)),
        ));
    }
    q.push(
        QueuedCommand::new(Action::SeekLine, Some(StopCriterion::LineFound))
            .with_max_distance(end - blind),
    );
}

/// A blind walk onto a dead end whose tape leaves it across the walk (45–135° to it) aims this
/// far along that tape from its end, m: the turn on the spot before the walk errs by 10–20 % on
/// floors where the feet slip, and a walk of 1–2 m aimed at the tape's end then passes beside
/// it, out of the camera's narrow view; aimed down the tape, it crosses the tape whichever side
/// it drifts to. Stopped on the tape, the robot turns along it, follows it to its end, and walks
/// [`LINE_END_APPROACH_M`] onto the node.
pub const BLIND_AIM_M: f64 = 0.4;

/// … and this fraction of the walk further, within the tape's straight run from its end: a
/// turn 20 % short of 90° puts a 1.8 m walk 0.6 m beside its aim (measured on a randomized
/// robot).
pub const BLIND_AIM_FRACTION: f64 = 0.35;

/// The queue of a blind walk onto the dead end at `end` from `start` (world, m), whose tape
/// leaves it in the unit direction `tape`, straight for `straight_m` ([`BLIND_AIM_M`],
/// [`BLIND_AIM_FRACTION`]); `None` where the tape does not leave it across the walk (the
/// default queue then aims at the node).
pub fn blind_across_queue(
    start: [f64; 2],
    end: [f64; 2],
    tape: [f64; 2],
    straight_m: f64,
) -> Option<Vec<QueuedCommand>> {
    let (ax, ay) = (end[0] - start[0], end[1] - start[1]);
    let len = ax.hypot(ay);
    if !(len.is_finite() && len > 1e-6) {
        return None;
    }
    let cos = (ax * tape[0] + ay * tape[1]) / len / tape[0].hypot(tape[1]).max(1e-12);
    if cos.abs() > std::f64::consts::FRAC_1_SQRT_2 {
        return None;
    }
    // Down the tape by the walk's expected error, short of the tape's first bend (and never
    // less than the base aim).
    let down = (BLIND_AIM_M
        + if len > LONG_WALK_M {
            BLIND_AIM_FRACTION * len
        } else {
            0.0
        })
    .min(straight_m - SEEK_MARGIN_M)
    .max(BLIND_AIM_M);
    let aim = [end[0] + down * tape[0], end[1] + down * tape[1]];
    let (wx, wy) = (aim[0] - start[0], aim[1] - start[1]);
    let walk = wx.hypot(wy);
    let mut q = vec![QueuedCommand::new(
        Action::TurnTo {
            heading_rad: wy.atan2(wx),
        },
        None,
    )];
    walk_then_seek(&mut q, walk);
    q.push(QueuedCommand::new(Action::StopOnLine, None));
    q.push(QueuedCommand::new(
        Action::TurnTo {
            heading_rad: (-tape[1]).atan2(-tape[0]),
        },
        None,
    ));
    q.push(
        QueuedCommand::new(Action::FollowLine, Some(StopCriterion::LineLost))
            .with_max_distance(down + SEEK_DISTANCE_M),
    );
    q.push(QueuedCommand::new(
        Action::WalkBlind,
        Some(StopCriterion::DistanceM(LINE_END_APPROACH_M)),
    ));
    Some(q)
}

/// What the robot can observe at the end of an edge, from the number of tapes that meet there.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EdgeEnd {
    /// Three or more tapes: the vision reports a crossroad.
    Crossroad,
    /// One tape: the line ends (a dead end).
    LineEnd,
    /// Two tapes meet in line: nothing to see; the node is reached by distance.
    PassThrough,
    /// No tape at the node.
    Untaped,
}

/// The default queue of an edge traversal without a queue in the course file (a choice where
/// the seed only gives the example 4 → 13 and "move forward until a crossroad is reached"):
///
/// * a taped edge: turn to face the edge, then follow the line until the end node is observed —
///   a crossroad (then [`CROSSROAD_APPROACH_M`] more along the line), the line's end at a dead
///   end (then [`LINE_END_APPROACH_M`] walked blind onto it), or, where two tapes meet in line,
///   the edge's length; a crossroad not seen within 1.15 × the length + 0.5 m of dead reckoning
///   ends the edge (its branches can stay out of the camera's narrow view when the robot arrives
///   on a curve) but leaves the place unconfirmed: no goal is claimed there, a line end counts only after
///   half the length (a line lost earlier, at a curve, is searched for) and fails if not seen
///   within 1.3 × the length + 1 m (the robot is then lost);
/// * an edge without tape: turn to face the far node, walk blind the straight distance; when the
///   end node has tape, stop [`SEEK_MARGIN_M`] short (and [`SEEK_EARLY_FRACTION`] of the walk
///   more), seek the line for [`SEEK_DISTANCE_M`] (and twice that fraction more) and
///   stop on it.
pub fn default_queue(
    edge: usize,
    taped: bool,
    length_m: f64,
    straight_m: f64,
    end: EdgeEnd,
) -> Vec<QueuedCommand> {
    let mut q = vec![QueuedCommand::new(Action::TurnToEdge { edge }, None)];
    let bound = 1.3 * length_m + 1.0;
    if taped {
        match end {
            EdgeEnd::Crossroad => {
                q.push(
                    QueuedCommand::new(Action::FollowLine, Some(StopCriterion::Crossroad))
                        .with_max_distance(1.15 * length_m + 0.5)
                        .done_at_bound(),
                );
                q.push(QueuedCommand::new(
                    Action::FollowLine,
                    Some(StopCriterion::DistanceM(CROSSROAD_APPROACH_M)),
                ));
            }
            EdgeEnd::LineEnd => {
                q.push(
                    QueuedCommand::new(Action::FollowLine, Some(StopCriterion::LineLost))
                        .with_max_distance(bound)
                        .with_min_distance(0.5 * length_m),
                );
                q.push(QueuedCommand::new(
                    Action::WalkBlind,
                    Some(StopCriterion::DistanceM(LINE_END_APPROACH_M)),
                ));
            }
            EdgeEnd::PassThrough | EdgeEnd::Untaped => q.push(QueuedCommand::new(
                Action::FollowLine,
                Some(StopCriterion::DistanceM(length_m)),
            )),
        }
    } else if end == EdgeEnd::Untaped || straight_m <= SEEK_MARGIN_M {
        q.push(QueuedCommand::new(
            Action::WalkBlind,
            Some(StopCriterion::DistanceM(straight_m)),
        ));
    } else {
        walk_then_seek(&mut q, straight_m);
        q.push(QueuedCommand::new(Action::StopOnLine, None));
    }
    q
}
