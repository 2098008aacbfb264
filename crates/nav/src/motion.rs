//! Motion management (seed §14.6, Fig. 14.14): carries out one command of a transfer — follows
//! the line, turns, walks blind, seeks the line or stops on it —, recovers a lost line, checks
//! the stop criterion and computes the gait parameters.
//!
//! Line recovery (the seed only says "a series of steps is conducted … so that it can find the
//! line again"): a line unseen for [`MotionConfig::line_lost_s`] while following starts a
//! bounded search — walk back [`MotionConfig::backtrack_m`], turn up to
//! [`MotionConfig::search_angle_rad`] towards the side the line was last seen on, then as far
//! to the other side, then back to the original heading. The line seen again (for
//! [`MotionConfig::line_confirm_s`]) resumes following; the search exhausted, or more than
//! [`MotionConfig::max_recoveries`] searches in one command, ends the command with
//! [`MotionFailure::LineLost`] and a standstill. Shorter drop-outs are bridged by holding the
//! last gait command.
//!
//! Seeking the line: walking its whole distance without seeing the line, the robot scans for it
//! in place — a turn of [`MotionConfig::scan_angle_rad`] to one side, as far to the other and
//! back — before the command fails: a line that lies beside the path (the robot reached the
//! place a little off, or facing a little wrong) is then still found.

use hexapod_kinematics::GaitCommand;
use hexapod_kinematics::nalgebra::Vector2;
use thiserror::Error;

use crate::line_tracker::{LineTracker, LineTrackerConfig, TapeEstimate, TrackerConfigError};
use crate::transfer::StopCriterion;

/// The line's goal points on the floor, body frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinePoints {
    /// P1: where the line enters the view nearest the robot.
    pub near: Vector2<f64>,
    /// P2: the far goal point.
    pub far: Vector2<f64>,
    /// The tape under the body, once the robot has walked onto tape it saw enter the view.
    pub tape: Option<TapeEstimate>,
}

/// What the robot perceives in one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Perception {
    /// The line to track, or `None` when the vision sees no line.
    pub line: Option<LinePoints>,
    /// The vision sees a crossroad (more than one pair of goal points).
    pub crossroad: bool,
    /// Body displacement since the previous tick, in the previous tick's body frame, m (the
    /// gait's dead reckoning).
    pub moved: Vector2<f64>,
    /// Body rotation since the previous tick, rad (positive left).
    pub turned_rad: f64,
    /// Where the line ends in view (a dead end), body frame, m.
    pub line_end: Option<Vector2<f64>>,
    /// The floor's colour just ahead of the body (mean RGB, 0–255), where the camera saw floor.
    pub floor_rgb: Option<[f64; 3]>,
    /// With a crossroad in view: where its tapes leave the view.
    pub exits: Exits,
}

/// Where the tapes of a crossroad in view cross the border of the camera's view (the vision's
/// goal points of a frame with more than two), body frame, m: the first `count` of `points`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exits {
    pub points: [Vector2<f64>; MAX_EXITS],
    pub count: usize,
}

/// Exits kept per frame (a four-way crossroad's).
pub const MAX_EXITS: usize = 4;

impl Default for Exits {
    fn default() -> Self {
        Exits {
            points: [Vector2::zeros(); MAX_EXITS],
            count: 0,
        }
    }
}

impl Exits {
    /// Up to [`MAX_EXITS`] points.
    pub fn new(points: &[Vector2<f64>]) -> Self {
        let mut e = Exits::default();
        for (dst, p) in e.points.iter_mut().zip(points) {
            *dst = *p;
            e.count += 1;
        }
        e
    }

    pub fn as_slice(&self) -> &[Vector2<f64>] {
        &self.points[..self.count.min(MAX_EXITS)]
    }
}

/// What the motion layer is asked to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionAction {
    FollowLine,
    /// Turn on the spot by this angle, rad (positive left).
    Turn {
        angle_rad: f64,
    },
    WalkBlind,
    SeekLine,
    StopOnLine,
    /// Stand still (until the criterion, if any).
    Stop,
}

/// One motion command with its stop criterion and failure bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionCommand {
    pub action: MotionAction,
    pub until: Option<StopCriterion>,
    pub max_distance_m: Option<f64>,
    pub max_time_s: Option<f64>,
    /// The distance bound completes the command instead of failing it.
    pub done_at_bound: bool,
    /// The stop criterion counts only after this distance, m.
    pub min_distance_m: Option<f64>,
}

impl MotionCommand {
    pub fn new(action: MotionAction, until: Option<StopCriterion>) -> Self {
        Self {
            action,
            until,
            max_distance_m: None,
            max_time_s: None,
            done_at_bound: false,
            min_distance_m: None,
        }
    }
}

/// Parameters of the motion layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionConfig {
    pub tracker: LineTrackerConfig,
    /// Step length when walking blind, seeking or backtracking, m per cycle.
    pub walk_step_length_m: f64,
    /// Rotation per step when turning on the spot, rad.
    pub turn_rotation_rad: f64,
    /// A turn is complete within this angle, rad.
    pub turn_tolerance_rad: f64,
    /// A stop on the line is complete within this distance, m.
    pub stop_tolerance_m: f64,
    /// Stride when stepping straight sideways (stopping on a line beside the robot), m per
    /// step: the tripod's support triangles are narrow across the body, and its ZMP leaves
    /// them beyond about 0.03 m (the thesis model, open loop: 0.05 m sideways tips for 0.14 s
    /// at a time, 0.03 m never).
    pub side_step_length_m: f64,
    /// The line counts as found once seen this long, s.
    pub line_confirm_s: f64,
    /// The line counts as lost once unseen this long, s.
    pub line_lost_s: f64,
    /// A crossroad counts as seen once seen this long, s.
    pub crossroad_confirm_s: f64,
    /// Line search: distance walked back first, m.
    pub backtrack_m: f64,
    /// Line search: turn to each side up to this angle, rad.
    pub search_angle_rad: f64,
    /// Line searches allowed per command.
    pub max_recoveries: u32,
    /// Seeking the line: at the end of the distance, scan up to this angle to each side, rad.
    pub scan_angle_rad: f64,
}

impl Default for MotionConfig {
    /// Debounce times of a few frames at the seed's 11 Hz vision; a search of 0.15 m back and
    /// ±45° (the camera's view is ±0.13 m wide at 0.18 m, ±28°, so ±45° covers a line that
    /// turned away at the tape's sharpest curve, 0.5 m radius, within one look-ahead).
    fn default() -> Self {
        let tracker = LineTrackerConfig::default();
        Self {
            tracker,
            walk_step_length_m: tracker.step_length_m,
            turn_rotation_rad: tracker.max_rotation_rad,
            turn_tolerance_rad: 0.02,
            stop_tolerance_m: 0.01,
            side_step_length_m: 0.03,
            line_confirm_s: 0.15,
            line_lost_s: 0.3,
            crossroad_confirm_s: 0.15,
            backtrack_m: 0.15,
            search_angle_rad: std::f64::consts::FRAC_PI_4,
            max_recoveries: 3,
            scan_angle_rad: std::f64::consts::FRAC_PI_2,
        }
    }
}

/// Why a motion command ended without its stop criterion.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum MotionFailure {
    #[error(
        "the line was lost and not found again (walked back {backtracked_m:.2} m, searched ±{searched_rad:.2} rad)"
    )]
    LineLost {
        backtracked_m: f64,
        searched_rad: f64,
    },
    #[error("the line was lost {0} times in one command")]
    TooManyRecoveries(u32),
    #[error(
        "stop criterion {criterion:?} not met within the bound (after {distance_m:.2} m, {time_s:.1} s)"
    )]
    BoundReached {
        criterion: Option<StopCriterion>,
        distance_m: f64,
        time_s: f64,
    },
    #[error("no line in view to stop on")]
    NoLineToStopOn,
    #[error("invalid input: {0}")]
    InvalidInput(&'static str),
}

/// State of the current command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MotionStatus {
    /// No command yet.
    Idle,
    Running,
    /// Following is suspended: searching for the lost line.
    Recovering,
    /// The stop criterion is met.
    Done,
    Failed(MotionFailure),
}

/// The motion layer's output for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionOutput {
    pub gait: GaitCommand,
    pub status: MotionStatus,
}

/// Seen/unseen timer of a flickering observation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Debounce {
    pub on_s: f64,
    pub off_s: f64,
}

impl Debounce {
    pub fn update(&mut self, seen: bool, dt: f64) {
        if seen {
            self.on_s += dt;
            self.off_s = 0.0;
        } else {
            self.off_s += dt;
            self.on_s = 0.0;
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum SearchLeg {
    Back { left_m: f64 },
    Rotate { left_rad: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Search {
    legs: [SearchLeg; 4],
    leg: usize,
    /// A seek's scan at the end of its distance, not a lost line's search.
    scan: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Idle,
    Active,
    Searching(Search),
    Finished(MotionStatus),
}

/// The motion management layer.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionManager {
    cfg: MotionConfig,
    tracker: LineTracker,
    command: MotionCommand,
    phase: Phase,
    forward_m: f64,
    path_m: f64,
    elapsed_s: f64,
    turned_rad: f64,
    line: Debounce,
    crossroad: Debounce,
    /// A crossroad criterion only counts a crossroad that comes into view after the command
    /// began (the one just left may still be in view).
    crossroad_armed: bool,
    last_line: Option<LinePoints>,
    last_side: f64,
    last_gait: GaitCommand,
    recoveries: u32,
    stop_target: Option<Vector2<f64>>,
    /// The stop's target is where the line ends in view.
    stop_at_end: bool,
    /// The seek's scan has been made.
    scanned: bool,
    /// The last command ended at its distance bound, its criterion not observed.
    ended_at_bound: bool,
    /// Forward distance walked since a crossroad was last in view, m.
    forward_since_crossroad_m: f64,
    /// Forward distance walked since the line was last in view, m (kept across commands).
    forward_since_line_m: f64,
    /// The line has been in view since the command began: only then can it be lost (a line
    /// out of view through the turn before a follow is not the line's end).
    line_seen: bool,
    /// Where the last line seen ended in view, if it did.
    last_end: Option<Vector2<f64>>,
    /// The running command ends when the forward distance reaches this, m (see
    /// [`MotionManager::end_in`]).
    end_at_m: Option<f64>,
}

impl MotionManager {
    pub fn new(cfg: MotionConfig) -> Result<Self, TrackerConfigError> {
        Ok(Self {
            tracker: LineTracker::new(cfg.tracker)?,
            cfg,
            command: MotionCommand::new(MotionAction::Stop, None),
            phase: Phase::Idle,
            forward_m: 0.0,
            path_m: 0.0,
            elapsed_s: 0.0,
            turned_rad: 0.0,
            line: Debounce::default(),
            crossroad: Debounce::default(),
            crossroad_armed: false,
            last_line: None,
            last_side: 1.0,
            last_gait: GaitCommand::STOP,
            recoveries: 0,
            stop_target: None,
            stop_at_end: false,
            scanned: false,
            ended_at_bound: false,
            forward_since_crossroad_m: 0.0,
            forward_since_line_m: 0.0,
            line_seen: false,
            last_end: None,
            end_at_m: None,
        })
    }

    pub fn config(&self) -> &MotionConfig {
        &self.cfg
    }

    /// Whether the last command was done at its distance bound, without observing its stop
    /// criterion (a crossroad not seen where the map has one).
    pub fn ended_at_bound(&self) -> bool {
        self.ended_at_bound
    }

    pub fn command(&self) -> &MotionCommand {
        &self.command
    }

    /// Whether the robot is following the line right now (not searching, not blind).
    /// The command has ended (done or failed).
    pub fn is_done(&self) -> bool {
        matches!(self.phase, Phase::Finished(_))
    }

    pub fn is_following(&self) -> bool {
        self.command.action == MotionAction::FollowLine && self.phase == Phase::Active
    }

    /// Move the distances walked since the command began by `delta_m` (a fix along the line
    /// found the body that much further than the odometry said).
    pub fn shift_forward(&mut self, delta_m: f64) {
        if delta_m.is_finite() {
            self.forward_m += delta_m;
            self.path_m = (self.path_m + delta_m).max(0.0);
        }
    }

    /// End the running command, done, once the body has walked `m` further forward, whatever
    /// its criterion (the node it walks onto has been seen ahead at that distance).
    pub fn end_in(&mut self, m: f64) {
        if m.is_finite() && !self.is_done() {
            self.end_at_m = Some(self.forward_m + m.max(0.0));
        }
    }

    /// Whether the stop on the line (the running or last command) walks to where the line
    /// ends in view: the robot then stands on the tape's end.
    pub fn stops_at_line_end(&self) -> bool {
        self.stop_at_end
    }

    /// Distance walked forward since the line was last in view, m.
    pub fn forward_since_line_m(&self) -> f64 {
        self.forward_since_line_m
    }

    /// Distance walked forward since the command began, m.
    pub fn forward_m(&self) -> f64 {
        self.forward_m
    }

    /// Begin a command. The line and crossroad timers carry over (they describe the view, not
    /// the command).
    pub fn start(&mut self, command: MotionCommand) {
        self.command = command;
        self.phase = Phase::Active;
        self.forward_m = 0.0;
        self.path_m = 0.0;
        self.elapsed_s = 0.0;
        self.turned_rad = 0.0;
        // Armed once the view has been clear of crossroads for the confirmation time.
        self.crossroad_armed = false;
        self.recoveries = 0;
        self.stop_target = None;
        self.stop_at_end = false;
        self.scanned = false;
        self.ended_at_bound = false;
        self.forward_since_crossroad_m = 0.0;
        self.line_seen = false;
        self.end_at_m = None;
        self.tracker.reset();
        if command.action == MotionAction::StopOnLine {
            match self
                .last_line
                .filter(|_| self.line.off_s < self.cfg.line_lost_s)
            {
                Some(l) => {
                    self.stop_target = Some(stop_point(l, self.last_end));
                    self.stop_at_end = self.last_end.is_some();
                }
                None => {
                    self.phase =
                        Phase::Finished(MotionStatus::Failed(MotionFailure::NoLineToStopOn))
                }
            }
        }
    }

    fn criterion_met(&self, c: StopCriterion) -> bool {
        match c {
            StopCriterion::DistanceM(d) => self.forward_m >= d,
            StopCriterion::TimeS(t) => self.elapsed_s >= t,
            StopCriterion::LineLost => self.line_seen && self.line.off_s >= self.cfg.line_lost_s,
            StopCriterion::LineFound => self.line.on_s >= self.cfg.line_confirm_s,
            StopCriterion::Crossroad => {
                self.crossroad_armed && self.crossroad.on_s >= self.cfg.crossroad_confirm_s
            }
            StopCriterion::CrossroadPassed(d) => {
                self.crossroad.off_s >= self.cfg.crossroad_confirm_s
                    && self.forward_since_crossroad_m >= d
            }
        }
    }

    fn finish(&mut self, status: MotionStatus) -> MotionOutput {
        self.phase = Phase::Finished(status);
        self.last_gait = GaitCommand::STOP;
        MotionOutput {
            gait: GaitCommand::STOP,
            status,
        }
    }

    /// One tick: the perception of this tick and the time since the last one, s.
    pub fn step(&mut self, p: &Perception, dt: f64) -> MotionOutput {
        let finite = p.moved.x.is_finite() && p.moved.y.is_finite() && p.turned_rad.is_finite();
        let line_ok = p
            .line
            .is_none_or(|l| l.near.iter().chain(l.far.iter()).all(|v| v.is_finite()));
        if !(dt.is_finite() && dt >= 0.0 && finite && line_ok) {
            return self.finish(MotionStatus::Failed(MotionFailure::InvalidInput(
                "non-finite perception or time step",
            )));
        }
        // The view, whatever the command.
        self.line.update(p.line.is_some(), dt);
        self.crossroad.update(p.crossroad, dt);
        if p.crossroad {
            self.forward_since_crossroad_m = 0.0;
        } else {
            self.forward_since_crossroad_m += p.moved.x;
        }
        if p.line.is_some() {
            self.forward_since_line_m = 0.0;
            self.line_seen = true;
        } else {
            self.forward_since_line_m += p.moved.x;
        }
        if self.crossroad.off_s >= self.cfg.crossroad_confirm_s {
            self.crossroad_armed = true;
        }
        if let Some(l) = p.line {
            self.last_line = Some(l);
            self.last_end = p.line_end;
            let y = if l.near.y.abs() > 1e-3 {
                l.near.y
            } else {
                l.far.y
            };
            if y != 0.0 {
                self.last_side = y.signum();
            }
        }
        match self.phase {
            Phase::Idle => {
                return MotionOutput {
                    gait: GaitCommand::STOP,
                    status: MotionStatus::Idle,
                };
            }
            Phase::Finished(status) => {
                return MotionOutput {
                    gait: GaitCommand::STOP,
                    status,
                };
            }
            _ => {}
        }
        self.forward_m += p.moved.x;
        self.path_m += p.moved.norm();
        self.elapsed_s += dt;
        self.turned_rad += p.turned_rad;

        if let Some(c) = self.command.until
            && self
                .command
                .min_distance_m
                .is_none_or(|m| self.forward_m >= m)
            && self.criterion_met(c)
        {
            return self.finish(MotionStatus::Done);
        }
        if self.end_at_m.is_some_and(|m| self.forward_m >= m) {
            return self.finish(MotionStatus::Done);
        }
        let over_distance = self
            .command
            .max_distance_m
            .is_some_and(|m| self.path_m >= m);
        let over_time = self.command.max_time_s.is_some_and(|t| self.elapsed_s >= t);
        if over_distance && self.command.done_at_bound {
            self.ended_at_bound = true;
            return self.finish(MotionStatus::Done);
        }
        if let Phase::Searching(search) = self.phase
            && search.scan
        {
            return self.search_step(search, p);
        }
        if over_distance && self.command.action == MotionAction::SeekLine && !self.scanned {
            self.scanned = true;
            return self.begin_scan();
        }
        if over_distance || over_time {
            return self.finish(MotionStatus::Failed(MotionFailure::BoundReached {
                criterion: self.command.until,
                distance_m: self.path_m,
                time_s: self.elapsed_s,
            }));
        }

        if let Phase::Searching(search) = self.phase {
            return self.search_step(search, p);
        }

        let walk = GaitCommand::forward(self.cfg.walk_step_length_m);
        let gait = match self.command.action {
            MotionAction::FollowLine => match p.line {
                Some(l) => {
                    let g = self.tracker.track(&l, dt);
                    let step_length = g
                        .step_length
                        .min(self.stable_step(g.direction) * (1.0 - 0.5 * g.rotation.abs()));
                    // A shorter step walks the same curve with less rotation.
                    let curve = self.tracker.curvature_feed_forward();
                    GaitCommand {
                        step_length,
                        rotation: g.rotation - curve * (g.step_length - step_length),
                        ..g
                    }
                }
                None if self.line.off_s < self.cfg.line_lost_s => self.last_gait,
                None => return self.begin_search(),
            },
            MotionAction::Turn { angle_rad } => {
                let left = angle_rad - self.turned_rad;
                if left.abs() <= self.cfg.turn_tolerance_rad {
                    return self.finish(MotionStatus::Done);
                }
                GaitCommand {
                    rotation: left.signum() * self.cfg.turn_rotation_rad.min(left.abs()),
                    ..GaitCommand::STOP
                }
            }
            MotionAction::WalkBlind | MotionAction::SeekLine => walk,
            MotionAction::StopOnLine => {
                let target = self.stop_target.unwrap_or_else(Vector2::zeros);
                let left = target.norm() - self.path_m;
                if left <= self.cfg.stop_tolerance_m {
                    return self.finish(MotionStatus::Done);
                }
                let direction = target.y.atan2(target.x);
                GaitCommand {
                    step_length: self.stable_step(direction).min(left),
                    direction,
                    rotation: 0.0,
                }
            }
            MotionAction::Stop => {
                if self.command.until.is_none() {
                    return self.finish(MotionStatus::Done);
                }
                GaitCommand::STOP
            }
        };
        self.last_gait = gait;
        MotionOutput {
            gait,
            status: MotionStatus::Running,
        }
    }

    /// The walking stride in `direction` (rad, body frame): the tripod's support triangles are
    /// long along the body and narrow across it, so sideways steps are kept within
    /// [`MotionConfig::side_step_length_m`], on an ellipse between it and the forward stride.
    /// Following the line, the stride is also shortened by half the fraction of a radian the
    /// step turns: the thesis model, open loop, tips for 0.14 s at a time at 0.05 m, 0.15 rad
    /// left of straight, turning 0.15 rad a step, and never at 0.045 m turning 0.2 rad.
    pub fn stable_step(&self, direction: f64) -> f64 {
        let (a, b) = (
            self.cfg.walk_step_length_m,
            self.cfg.side_step_length_m.min(self.cfg.walk_step_length_m),
        );
        let (s, c) = direction.sin_cos();
        1.0 / ((c / a).powi(2) + (s / b).powi(2)).sqrt()
    }

    fn begin_search(&mut self) -> MotionOutput {
        self.recoveries += 1;
        if self.recoveries > self.cfg.max_recoveries {
            return self.finish(MotionStatus::Failed(MotionFailure::TooManyRecoveries(
                self.recoveries - 1,
            )));
        }
        let a = self.cfg.search_angle_rad * self.last_side;
        let search = Search {
            legs: [
                SearchLeg::Back {
                    left_m: self.cfg.backtrack_m,
                },
                SearchLeg::Rotate { left_rad: a },
                SearchLeg::Rotate { left_rad: -2.0 * a },
                SearchLeg::Rotate { left_rad: a },
            ],
            leg: 0,
            scan: false,
        };
        self.phase = Phase::Searching(search);
        self.last_gait = GaitCommand::STOP;
        MotionOutput {
            gait: GaitCommand::STOP,
            status: MotionStatus::Recovering,
        }
    }

    /// A seek walked its distance without the line: turn to one side, to the other, and back.
    fn begin_scan(&mut self) -> MotionOutput {
        let a = self.cfg.scan_angle_rad * self.last_side;
        self.phase = Phase::Searching(Search {
            legs: [
                SearchLeg::Rotate { left_rad: a },
                SearchLeg::Rotate { left_rad: -2.0 * a },
                SearchLeg::Rotate { left_rad: a },
                SearchLeg::Rotate { left_rad: 0.0 },
            ],
            leg: 0,
            scan: true,
        });
        self.last_gait = GaitCommand::STOP;
        MotionOutput {
            gait: GaitCommand::STOP,
            status: MotionStatus::Recovering,
        }
    }

    fn search_step(&mut self, mut s: Search, p: &Perception) -> MotionOutput {
        if self.line.on_s >= self.cfg.line_confirm_s {
            self.phase = Phase::Active;
            self.tracker.reset();
            self.last_gait = GaitCommand::STOP;
            return MotionOutput {
                gait: GaitCommand::STOP,
                status: MotionStatus::Running,
            };
        }
        // Progress of the current leg from this tick's odometry.
        match &mut s.legs[s.leg] {
            SearchLeg::Back { left_m } => *left_m += p.moved.x,
            SearchLeg::Rotate { left_rad } => *left_rad -= p.turned_rad,
        }
        let done = |leg: &SearchLeg, tol: f64| match *leg {
            SearchLeg::Back { left_m } => left_m <= 1e-3,
            SearchLeg::Rotate { left_rad } => left_rad.abs() <= tol,
        };
        while s.leg < s.legs.len() && done(&s.legs[s.leg], self.cfg.turn_tolerance_rad) {
            s.leg += 1;
        }
        if s.leg == s.legs.len() && s.scan {
            return self.finish(MotionStatus::Failed(MotionFailure::BoundReached {
                criterion: self.command.until,
                distance_m: self.path_m,
                time_s: self.elapsed_s,
            }));
        }
        if s.leg == s.legs.len() {
            return self.finish(MotionStatus::Failed(MotionFailure::LineLost {
                backtracked_m: self.cfg.backtrack_m,
                searched_rad: self.cfg.search_angle_rad,
            }));
        }
        let gait = match s.legs[s.leg] {
            SearchLeg::Back { left_m } => GaitCommand {
                step_length: self.cfg.walk_step_length_m.min(left_m),
                direction: std::f64::consts::PI,
                rotation: 0.0,
            },
            SearchLeg::Rotate { left_rad } => GaitCommand {
                rotation: left_rad.signum() * self.cfg.turn_rotation_rad.min(left_rad.abs()),
                ..GaitCommand::STOP
            },
        };
        self.phase = Phase::Searching(s);
        self.last_gait = gait;
        MotionOutput {
            gait,
            status: MotionStatus::Recovering,
        }
    }
}

/// Where to stop on the line: the point of the line through P1 and P2 closest to the body
/// centre; when only one goal point is seen and the line ends in view, the point of the tape
/// between its end and that goal point closest to the body (the goal point alone is where the
/// tape leaves the view, up to the view's depth beyond its nearest part).
fn stop_point(l: LinePoints, end: Option<Vector2<f64>>) -> Vector2<f64> {
    match end {
        Some(e) if (l.far - l.near).norm_squared() < 1e-12 => {
            let d = l.near - e;
            let n2 = d.norm_squared();
            if n2 < 1e-12 {
                return e;
            }
            e + d * (-e.dot(&d) / n2).clamp(0.0, 1.0)
        }
        _ => closest_point_to_origin(l),
    }
}

/// The point of the line through P1 and P2 closest to the body centre (body frame, m).
fn closest_point_to_origin(l: LinePoints) -> Vector2<f64> {
    let d = l.far - l.near;
    let n2 = d.norm_squared();
    if n2 < 1e-12 {
        return l.near;
    }
    let t = -l.near.dot(&d) / n2;
    l.near + d * t
}
