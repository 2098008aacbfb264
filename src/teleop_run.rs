//! Teleoperation loops: the state machine, its input feed and the gait generator composed once
//! ([`TeleopDriver`]), run against the simulator ([`simulate`]) or the SSC-32 (in
//! `hardware.rs`), with a terminal status display for live runs.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use hexapod_gait::posture::{Stance, scale_to_feasible};
use hexapod_gait::{BodyOffset, GaitConfig, Generator};
use hexapod_kinematics::nalgebra::{Rotation2, Vector2, Vector3};
use hexapod_kinematics::{BodyPose, JointAngles, LegId, Robot};
use hexapod_sim::{Dynamics, ModelKind};
use serde::Serialize;

use crate::log::{self as mcap_log, Logger, Record};
use crate::teleop::{Action, HELP, Teleop, TeleopConfig};
use crate::teleop_input::Feed;

/// What the loop does after one driver step.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Send these joint targets (walking, standing, or holding after a halt).
    Joints(JointAngles),
    /// Emergency stop: stand down and free the servos.
    EStop,
    /// Stand down and end.
    Quit,
}

/// Teleop state machine + input feed + gait generator.
pub struct TeleopDriver {
    pub teleop: Teleop,
    pub gait: Generator,
    feed: Feed,
    robot: Robot,
    period_s: f64,
    sent_body: BodyOffset,
    /// A lift toggle waiting for the robot to stop walking.
    pending_lift: Option<Option<LegId>>,
    joints: JointAngles,
    /// When the robot was first halted, s, and why.
    pub halted_at_s: Option<f64>,
    pub halt_reason: Option<String>,
    /// Dead reckoning of the gait's commanded motion: position (m) and heading (rad) in the
    /// world frame of the start.
    pub dead_reckoned: (Vector2<f64>, f64),
    /// Ticks on which a posture request was scaled back, and the latest notice.
    pub posture_limited: u64,
    pub notice: Option<String>,
}

impl TeleopDriver {
    pub fn new(
        robot: &Robot,
        gait: &GaitConfig,
        feed: Feed,
        period_s: f64,
        start: (Vector2<f64>, f64),
    ) -> Result<Self> {
        let generator = Generator::new(robot, gait).context("the gait generator")?;
        let joints = generator.output().joints;
        Ok(Self {
            teleop: Teleop::new(TeleopConfig::for_period(period_s)),
            gait: generator,
            feed,
            robot: robot.clone(),
            period_s,
            sent_body: BodyOffset::ZERO,
            pending_lift: None,
            joints,
            halted_at_s: None,
            halt_reason: None,
            dead_reckoned: start,
            posture_limited: 0,
            notice: None,
        })
    }

    /// True once a scripted feed has delivered its last event.
    pub fn script_finished(&self) -> bool {
        self.feed.finished()
    }

    /// A script's last event time, s (a scripted run ends 5 s after it).
    pub fn script_end_s(&self) -> Option<f64> {
        self.feed.script_end_s()
    }

    /// One control period at `now_s`: input, teleop decision, gait.
    pub fn step(&mut self, now_s: f64) -> Result<Outcome> {
        self.feed.poll(now_s, &mut self.teleop);
        let stance_s = self.gait.pattern().duty * self.gait.period();
        let out = self.teleop.tick(now_s, stance_s);
        match out.action {
            Action::EStop => return Ok(Outcome::EStop),
            Action::Quit => return Ok(Outcome::Quit),
            Action::Halt(why) => {
                if self.halted_at_s.is_none() {
                    self.halted_at_s = Some(now_s);
                    self.halt_reason = Some(why);
                }
                // Hold: the joints stay where they were sent.
                return Ok(Outcome::Joints(self.joints));
            }
            Action::Run => {}
        }
        if let Some(p) = out.pattern {
            self.gait.set_pattern(p)?;
        }
        if let Some(l) = out.lift {
            self.pending_lift = Some(l);
        }
        if let Some(l) = self.pending_lift {
            match self.gait.lift_leg(l) {
                Ok(()) => self.pending_lift = None,
                // Still walking: the lift waits until the robot stands.
                Err(_) if !self.gait.output().standing && self.gait.output().lifted.is_none() => {}
                Err(e) => {
                    self.pending_lift = None;
                    self.teleop.lift_refused();
                    self.notice = Some(e.to_string());
                }
            }
        }
        if out.body != self.sent_body {
            let r = self.gait.set_body(out.body);
            self.sent_body = out.body;
            if let Some(limit) = r.limit {
                self.posture_limited += 1;
                self.notice = Some(format!("body pose scaled back: {limit}"));
            }
        }
        let g = self.gait.step(&out.gait, self.period_s).context("gait")?;
        let (xy, yaw) = &mut self.dead_reckoned;
        *xy += Rotation2::new(*yaw) * g.body_moved;
        *yaw += g.body_turned;
        self.joints = g.joints;
        Ok(Outcome::Joints(self.joints))
    }

    /// The way down after an emergency stop, as `n` joint targets: the feet on the ground stay
    /// where they are, a foot in the air comes down where it is, and the body lowers as far as
    /// the legs allow (at most the teleop's sit drop), in a straight line.
    pub fn sit_down(&self, n: usize) -> Vec<JointAngles> {
        let height = self.gait.geometry().height();
        let o = self.gait.output();
        let down_feet = o.feet.map(|p| Vector3::new(p.x, p.y, -height));
        let stance = Stance {
            feet: &down_feet,
            support: None,
        };
        let sit = BodyOffset::new(
            o.body.translation - Vector3::new(0.0, 0.0, self.teleop.config().sit_drop_m),
            0.0,
            0.0,
            0.0,
        );
        let target = scale_to_feasible(&self.robot, &stance, &o.body, &sit, self.gait.posture())
            .map_or(o.body, |(b, _, _)| b);
        let mut last = self.joints;
        (1..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                let body = o.body.lerp(&target, s);
                let feet: [Vector3<f64>; 6] =
                    std::array::from_fn(|i| o.feet[i] + (down_feet[i] - o.feet[i]) * s);
                if let Ok(q) = self.robot.ik_body(&feet.map(|p| body.to_body(&p))) {
                    last = q;
                }
                last
            })
            .collect()
    }
}

/// The terminal while a live teleop run drives: raw mode (keys arrive one by one), a status
/// display redrawn a few times a second, restored on drop.
pub struct TerminalUi {
    last: Option<Instant>,
}

impl TerminalUi {
    pub fn new() -> Result<Self> {
        crossterm::terminal::enable_raw_mode().context("cannot put the terminal in raw mode")?;
        Ok(Self { last: None })
    }

    /// Redraw when due: the help (when shown), the teleop state and `extra` lines.
    pub fn draw(&mut self, teleop: &Teleop, extra: &[String]) {
        if self
            .last
            .is_some_and(|t| t.elapsed() < Duration::from_millis(200))
        {
            return;
        }
        self.last = Some(Instant::now());
        let mut text = String::new();
        if teleop.help {
            text += HELP;
            text += "\n\n";
        }
        text += &teleop.status();
        if let Some(h) = teleop.halted() {
            text += &format!("\nHALTED: {h} (enter / start resumes)");
        }
        for l in extra {
            text += "\n";
            text += l;
        }
        let mut out = std::io::stdout();
        let _ = crossterm::execute!(
            out,
            crossterm::cursor::MoveTo(0, 0),
            crossterm::terminal::Clear(crossterm::terminal::ClearType::All)
        );
        let _ = write!(out, "{}", text.replace('\n', "\r\n"));
        let _ = out.flush();
    }
}

impl Drop for TerminalUi {
    fn drop(&mut self) {
        let _ = crossterm::terminal::disable_raw_mode();
        let _ = writeln!(std::io::stdout());
    }
}

/// A simulated teleop run.
pub struct TeleopSimOptions {
    pub robot: Robot,
    pub gait: GaitConfig,
    pub terrain: Vec<hexapod_nav::course::TerrainConfig>,
    pub model: ModelKind,
    pub dt_s: Option<f64>,
    pub friction: hexapod_sim::FrictionModel,
    pub control_hz: f64,
    /// Stop after this long, s (simulated).
    pub duration_s: f64,
    pub feed: Feed,
    /// Pace to the wall clock and draw the terminal display.
    pub live: bool,
    /// Serve the log's records over the Foxglove WebSocket server too (`--live`).
    pub serve: bool,
    pub log: Option<std::path::PathBuf>,
}

/// What a teleop run did.
#[derive(Debug, Clone, Serialize)]
pub struct TeleopSummary {
    pub outcome: String,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Body position (m) and heading (rad) at the start and the end, from the simulator.
    pub start: [f64; 3],
    pub end: [f64; 3],
    /// The end by dead reckoning of the gait commands.
    pub dead_reckoned_end: [f64; 3],
    pub distance_from_start_m: f64,
    /// The farthest the body got from the start, m, and its height at the end, m.
    pub farthest_from_start_m: f64,
    pub end_height_m: f64,
    /// Dead-reckoned vs simulated end position, m.
    pub dead_reckoning_error_m: f64,
    pub zmp_margin_min_m: f64,
    pub inputs: u64,
    pub posture_limited: u64,
    /// The first halt (a lost input source): when, why, the largest change of any joint target
    /// while halted (rad), and how far the body moved from 0.5 s after the halt to the halt's
    /// end (m).
    pub halted_at_s: Option<f64>,
    pub halt_reason: Option<String>,
    pub joint_change_after_halt_rad: f64,
    pub drift_after_halt_m: f64,
    pub emergency_stop: bool,
    pub log_path: Option<String>,
}

impl std::fmt::Display for TeleopSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.outcome)?;
        write!(
            f,
            "{:.1} s simulated in {:.1} s; end ({:.3}, {:.3}) m, heading {:.3} rad, {:.3} m from the start; \
             dead reckoning ({:.3}, {:.3}) m, {:.3} m off; minimum ZMP margin {:.4} m",
            self.sim_time_s,
            self.wall_time_s,
            self.end[0],
            self.end[1],
            self.end[2],
            self.distance_from_start_m,
            self.dead_reckoned_end[0],
            self.dead_reckoned_end[1],
            self.dead_reckoning_error_m,
            self.zmp_margin_min_m
        )?;
        if let (Some(t), Some(why)) = (self.halted_at_s, &self.halt_reason) {
            write!(
                f,
                "\nhalted at {t:.2} s ({why}); joint targets moved {:.2e} rad after, body {:.4} m",
                self.joint_change_after_halt_rad, self.drift_after_halt_m
            )?;
        }
        if let Some(p) = &self.log_path {
            write!(f, "\nlog: {p}")?;
        }
        Ok(())
    }
}

/// Drive the simulated robot by teleoperation.
pub fn simulate(o: TeleopSimOptions) -> Result<TeleopSummary> {
    let period = 1.0 / o.control_hz;
    let height = o.gait.height_m.unwrap_or(o.robot.standing_height);
    let pose = BodyPose::level_at(0.0, 0.0, height);
    let q0 = o
        .robot
        .standing_angles()
        .context("the robot cannot stand on its normal foot positions")?;
    let mut model =
        crate::run::build_model(&o.robot, o.model, o.dt_s, o.friction, &o.terrain, pose, q0)?;
    let mut driver = TeleopDriver::new(&o.robot, &o.gait, o.feed, period, (Vector2::zeros(), 0.0))?;
    let mut logger = match &o.log {
        Some(p) => Some(Logger::start(p, 4096, !o.live, &o.robot, o.serve)?),
        None => None,
    };
    let mut ui = if o.live {
        Some(TerminalUi::new()?)
    } else {
        None
    };
    let wall = Instant::now();
    let start = *model.state();
    let mut zmp_min = f64::INFINITY;
    let mut farthest = 0.0f64;
    let mut outcome = String::from("time limit reached");
    let mut estop = false;
    let mut held: Option<JointAngles> = None;
    let (mut joint_change, mut settled_at) = (0.0f64, None::<Vector2<f64>>);
    // Where the body was on the last tick of the halt.
    let mut held_xy = None::<Vector2<f64>>;
    let mut halt_over = false;
    let ticks = (o.duration_s / period).ceil() as u64;
    let mut tick = 0u64;
    while tick < ticks {
        let now = tick as f64 * period;
        if o.live {
            let deadline = wall + Duration::from_secs_f64(now);
            if let Some(d) = deadline.checked_duration_since(Instant::now()) {
                std::thread::sleep(d);
            }
        }
        let joints = match driver.step(now)? {
            Outcome::Joints(q) => q,
            Outcome::EStop => {
                outcome = format!("emergency stop at {now:.2} s: sat down");
                estop = true;
                for q in driver.sit_down((1.0 / period).round() as usize) {
                    model.run_for(&q, period).context("simulator")?;
                }
                break;
            }
            Outcome::Quit => {
                outcome = format!("quit at {now:.2} s: stood down");
                for _ in 0..(3.0 / period) as usize {
                    let g = driver
                        .gait
                        .step(&hexapod_kinematics::GaitCommand::STOP, period)?;
                    let q = g.joints;
                    let standing = g.standing;
                    model.run_for(&q, period).context("simulator")?;
                    if standing {
                        break;
                    }
                }
                break;
            }
        };
        // The first halt, while it lasts.
        let first_halt = driver.teleop.halted().is_some() && !halt_over;
        halt_over |= held.is_some() && !first_halt;
        if let (Some(t), true) = (driver.halted_at_s, first_halt) {
            let h = *held.get_or_insert(joints);
            for (a, b) in joints.iter().flatten().zip(h.iter().flatten()) {
                joint_change = joint_change.max((a - b).abs());
            }
            if settled_at.is_none() && now >= t + 0.5 {
                settled_at = Some(model.state().position.xy());
            }
        }
        let s = model.run_for(&joints, period).context("simulator")?;
        if first_halt && settled_at.is_some() {
            held_xy = Some(s.position.xy());
        }
        if !s.position.iter().all(|v| v.is_finite()) {
            anyhow::bail!("the simulation diverged at t = {:.3} s", s.time_s);
        }
        if let Some(m) = s.stability_margin() {
            zmp_min = zmp_min.min(m);
        }
        farthest = farthest.max((s.position.xy() - start.position.xy()).norm());
        if let Some(l) = &mut logger {
            l.log(Record::Truth(mcap_log::Truth {
                time_s: s.time_s,
                position: [s.position.x, s.position.y, s.position.z],
                rpy: s.pose().rpy(),
                zmp_margin_m: s.stability_margin(),
                in_contact: s.in_contact,
                tape_distance_m: -1.0,
                joints: s.joint_angles,
                torques: s.joint_torques,
                foot_forces: mcap_log::Truth::forces(&s.foot_forces),
            }));
            let lim = &driver.gait.output().limits;
            let c = |c: &hexapod_kinematics::GaitCommand| mcap_log::Command {
                step_length_m: c.step_length,
                direction_rad: c.direction,
                rotation_rad: c.rotation,
            };
            l.log(Record::Gait(mcap_log::GaitRecord {
                time_s: s.time_s,
                requested: c(&lim.requested),
                granted: c(&lim.granted),
                limited: lim.limited(),
            }));
        }
        if let Some(ui) = &mut ui {
            let p = s.position;
            let mut extra = vec![format!(
                "t {:7.1} s  body ({:+.3}, {:+.3}, {:.3}) m  heading {:+.3} rad  ZMP margin {}",
                s.time_s,
                p.x,
                p.y,
                p.z,
                s.pose().yaw,
                s.stability_margin()
                    .map_or("-".into(), |m| format!("{m:.3} m"))
            )];
            if let Some(n) = &driver.notice {
                extra.push(n.clone());
            }
            ui.draw(&driver.teleop, &extra);
        }
        tick += 1;
        if let Some(end) = driver.script_end_s()
            && driver.script_finished()
            && now >= end + 5.0
        {
            outcome = "script finished".into();
            break;
        }
    }
    drop(ui);
    let s = *model.state();
    let (dr, dr_yaw) = driver.dead_reckoned;
    let end_xy = s.position.xy();
    let log_path = match logger {
        Some(l) => {
            let p = l.path().display().to_string();
            l.finish()?;
            Some(p)
        }
        None => None,
    };
    Ok(TeleopSummary {
        outcome,
        sim_time_s: s.time_s,
        wall_time_s: wall.elapsed().as_secs_f64(),
        start: [start.position.x, start.position.y, start.pose().yaw],
        end: [end_xy.x, end_xy.y, s.pose().yaw],
        dead_reckoned_end: [dr.x, dr.y, dr_yaw],
        distance_from_start_m: (end_xy - start.position.xy()).norm(),
        farthest_from_start_m: farthest,
        end_height_m: s.position.z,
        dead_reckoning_error_m: (end_xy - dr).norm(),
        zmp_margin_min_m: if zmp_min.is_finite() { zmp_min } else { 0.0 },
        inputs: driver.teleop.events(),
        posture_limited: driver.posture_limited,
        halted_at_s: driver.halted_at_s,
        halt_reason: driver.halt_reason.clone(),
        joint_change_after_halt_rad: joint_change,
        drift_after_halt_m: match (settled_at, held_xy) {
            (Some(a), Some(b)) => (b - a).norm(),
            _ => 0.0,
        },
        emergency_stop: estop,
        log_path,
    })
}
