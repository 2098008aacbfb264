//! The controller loop in simulation: camera → vision → floor points → mission → gait → joint
//! targets → simulated robot, at a fixed control rate on the simulated clock.
//!
//! In simulation vision runs in the loop, on the frame the camera delivered in the previous
//! period (the frame is rendered at its capture time and picked up at the next tick): that keeps
//! runs bit-reproducible; on hardware it runs on its own thread.

use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use hexapod_gait::GaitConfig;
use hexapod_kinematics::nalgebra::Vector3;
use hexapod_kinematics::{BodyPose, ImageFrame, Robot, RobotIo};
use hexapod_nav::mission::Goal;
use hexapod_nav::{Course, EdgeKind, MissionStatus};
use hexapod_sim::{
    AnyModel, GoalVerdict, Judge, ModelKind, RapierModel, RapierParams, RenderOptions, Renderer,
    SimParams, SimulatedRobot, ThesisModel, WorldDraw, seed_camera,
};
use hexapod_vision::{Detector, DetectorConfig};
use serde::Serialize;

use crate::controller::Controller;
use crate::log::{self as mcap_log, Logger, Record};
use crate::perception::Projection;

/// What a simulated run is given.
pub struct SimOptions {
    pub robot: Robot,
    pub course: Course,
    pub gait: GaitConfig,
    pub start: u32,
    pub goals: Vec<Goal>,
    pub duration_s: f64,
    pub control_hz: f64,
    /// Simulator step, s (None: the model's default, 0.5 ms thesis, 1 ms rapier).
    pub dt_s: Option<f64>,
    /// Which dynamic model runs.
    pub model: ModelKind,
    /// Stride while following the line, m per step.
    pub step_length_m: f64,
    /// Foot friction model.
    pub friction: hexapod_sim::FrictionModel,
    /// Print progress lines.
    pub progress: bool,
    /// Write an MCAP log here.
    pub log: Option<std::path::PathBuf>,
    /// The configuration texts, recorded in the log for `hexapodd replay`.
    pub config: mcap_log::RunConfig,
    /// Pace the loop to the wall clock (absolute deadlines) instead of running flat out.
    pub realtime: bool,
    /// With `realtime`: real-time scheduling and locked memory (`--rt`).
    pub rt: bool,
    /// Serve the log's records live too (`--live`; the server is already started).
    pub live: bool,
    /// Camera frames logged per second of simulated time (0: none).
    pub image_hz: f64,
    /// The simulated plant, when it is a randomized draw (None: the nominal robot and world
    /// with `friction`). The controller keeps the nominal robot, camera and course.
    pub world: Option<WorldDraw>,
}

/// The simulated camera: the physical pinhole fitted to the seed's calibration, at 176 × 143.
pub fn sim_camera() -> Result<hexapod_sim::PinholeCamera> {
    let (cam, _) = seed_camera().context("fitting the simulated camera")?;
    Ok(cam.scaled(0.5, 176, 143))
}

/// The summary printed at the end and written with `--summary`.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Every goal truly reached (judged by the simulator's ground truth).
    pub finished: bool,
    pub outcome: String,
    /// Goals the mission counted as reached.
    pub goals_claimed: usize,
    /// Goals truly reached: claims within the capture radius of the goal by the true pose.
    pub goals_reached: usize,
    /// Claims the ground truth refutes.
    pub false_arrivals: usize,
    pub goals_total: usize,
    /// Per goal: the claim and the true arrival.
    pub goals: Vec<GoalVerdict>,
    /// How the mission ended, in one word: `finished`, `stopped`, `lost`, `time_limit`.
    pub mission_end: String,
    pub distance_m: f64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    pub real_time_factor: f64,
    pub tape_distance_mean_m: f64,
    pub tape_distance_max_m: f64,
    pub zmp_margin_min_m: f64,
    /// The longest stretch with the ZMP margin negative (or no foot down), s, sampled per
    /// control tick.
    pub zmp_negative_longest_s: f64,
    pub deadline_misses: u64,
    /// With `--realtime`: loop period percentiles, ms.
    pub period_p50_ms: Option<f64>,
    pub period_p99_ms: Option<f64>,
    pub period_max_ms: Option<f64>,
    pub log_messages: u64,
    pub log_dropped: u64,
    pub frames: u64,
    pub frames_with_line: u64,
    pub crossroads_seen: u32,
    pub replans: u32,
    /// The leg odometry's scale the mission measured (map distance over the gait's).
    pub odometry_scale: f64,
    /// The longest stretch the body was truly off the line the mission believed it followed,
    /// s (a wrong branch taken unnoticed).
    pub wrong_edge_s: f64,
    pub log_path: Option<String>,
    /// The body centre's distance from the nearest tape at the end, m.
    pub tape_distance_end_m: f64,
    /// Resident memory after the first simulated minute and at the end, kB (Linux; a run whose
    /// memory grows shows it here).
    pub rss_kb_at_60s: Option<u64>,
    pub rss_kb_end: Option<u64>,
    /// What `--rt` got.
    pub rt: Option<String>,
    /// Where the run's wall time went.
    pub profile: Profile,
}

/// Where a simulated mission's wall time goes, s: the dynamics, the camera's renderer, the
/// line detector, the controller (localization, mission layers, line tracking, gait), the
/// logging (records built and queued; the writer is a thread of its own) and the rest (the
/// judge and the run's bookkeeping). Each is timed around its calls in the loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Profile {
    pub dynamics_s: f64,
    pub render_s: f64,
    pub vision_s: f64,
    pub controller_s: f64,
    pub logging_s: f64,
    pub other_s: f64,
}

/// The shares of the time, in per cent: `dynamics 24 %, rendering 66 %, …`.
impl std::fmt::Display for Profile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let total = self.total_s().max(1e-9);
        let pc = |v: f64| 100.0 * v / total;
        write!(
            f,
            "dynamics {:.0} %, rendering {:.0} %, vision {:.0} %, controller {:.0} %, logging {:.0} %, rest {:.0} %",
            pc(self.dynamics_s),
            pc(self.render_s),
            pc(self.vision_s),
            pc(self.controller_s),
            pc(self.logging_s),
            pc(self.other_s)
        )
    }
}

impl Profile {
    pub fn total_s(&self) -> f64 {
        self.dynamics_s
            + self.render_s
            + self.vision_s
            + self.controller_s
            + self.logging_s
            + self.other_s
    }

    /// The sum of two profiles.
    pub fn add(&self, o: &Profile) -> Profile {
        Profile {
            dynamics_s: self.dynamics_s + o.dynamics_s,
            render_s: self.render_s + o.render_s,
            vision_s: self.vision_s + o.vision_s,
            controller_s: self.controller_s + o.controller_s,
            logging_s: self.logging_s + o.logging_s,
            other_s: self.other_s + o.other_s,
        }
    }
}

/// Resident memory of this process, kB (`VmRSS` of /proc/self/status; Linux only).
fn rss_kb() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "{}", self.outcome)?;
        writeln!(
            f,
            "goals truly reached {}/{} (claimed {}, false arrivals {}), distance {:.2} m in {:.1} s simulated ({:.1} s wall, {:.0}× real time)",
            self.goals_reached,
            self.goals_total,
            self.goals_claimed,
            self.false_arrivals,
            self.distance_m,
            self.sim_time_s,
            self.wall_time_s,
            self.real_time_factor
        )?;
        writeln!(
            f,
            "body centre from the tape on line edges: mean {:.4} m, max {:.4} m; minimum ZMP margin {:.4} m, negative for {:.2} s at most",
            self.tape_distance_mean_m,
            self.tape_distance_max_m,
            self.zmp_margin_min_m,
            self.zmp_negative_longest_s
        )?;
        write!(
            f,
            "frames {} ({} with the line), crossroads seen {}, re-plans {}, deadline misses {}",
            self.frames,
            self.frames_with_line,
            self.crossroads_seen,
            self.replans,
            self.deadline_misses
        )?;
        if let (Some(a), Some(b), Some(c)) =
            (self.period_p50_ms, self.period_p99_ms, self.period_max_ms)
        {
            write!(
                f,
                "\nloop period jitter: p50 {a:.3} ms, p99 {b:.3} ms, max {c:.3} ms"
            )?;
        }
        if let Some(r) = &self.rt {
            write!(f, "\n{r}")?;
        }
        write!(f, "\nwall time: {}", self.profile)?;
        if let Some(p) = &self.log_path {
            write!(f, "\nlog: {p}")?;
        }
        Ok(())
    }
}

/// The dynamic model for a run: the body at `pose` (its feet on the floor: the rapier model's
/// ball feet lift it by their radius), the joints at `q0`.
pub fn build_model(
    robot: &Robot,
    kind: ModelKind,
    dt_s: Option<f64>,
    friction: hexapod_sim::FrictionModel,
    terrain: &[hexapod_nav::course::TerrainConfig],
    pose: BodyPose,
    q0: hexapod_kinematics::JointAngles,
) -> Result<AnyModel> {
    let world = WorldDraw::nominal(friction);
    build_plant(robot, kind, dt_s, &world, terrain, pose, q0)
}

/// [`build_model`] for a plant drawn by `world` (its servos and feet; its masses are in
/// `robot`).
pub fn build_plant(
    robot: &Robot,
    kind: ModelKind,
    dt_s: Option<f64>,
    world: &WorldDraw,
    terrain: &[hexapod_nav::course::TerrainConfig],
    pose: BodyPose,
    q0: hexapod_kinematics::JointAngles,
) -> Result<AnyModel> {
    Ok(match kind {
        ModelKind::Thesis => {
            let mut params = SimParams::default();
            params.dt_s = dt_s.unwrap_or(params.dt_s);
            world.apply_thesis(&mut params);
            AnyModel::Thesis(Box::new(
                ThesisModel::new(robot.clone(), params, pose, q0).context("the simulator")?,
            ))
        }
        ModelKind::Rapier => {
            let mut params = RapierParams::default();
            params.dt_s = dt_s.unwrap_or(params.dt_s);
            world.apply_rapier(&mut params);
            let mut pose = pose;
            pose.position.z += params.foot_radius_m;
            AnyModel::Rapier(Box::new(
                RapierModel::new(robot.clone(), params, terrain, pose, q0)
                    .context("the rapier simulator")?,
            ))
        }
    })
}

/// Run the mission in simulation.
pub fn simulate(o: SimOptions) -> Result<Summary> {
    let course = Arc::new(o.course.clone());
    let cam = sim_camera()?;
    let mut controller = Controller::new(
        &o.robot,
        course.clone(),
        &o.gait,
        o.start,
        o.goals.clone(),
        o.step_length_m,
        Projection::Camera(cam.projection()),
    )?;
    let start_node = course
        .node_index(o.start)
        .with_context(|| format!("start node {} is not in the course", o.start))?;
    let start_xy = course.nodes[start_node].position;
    let height = controller.height();
    let world = o.world.unwrap_or_else(|| WorldDraw::nominal(o.friction));
    // The start pose as placed by hand: off the tape sideways and in heading by the draw's.
    let heading = controller.heading();
    let side = Vector3::new(-heading.sin(), heading.cos(), 0.0) * world.start_lateral_m;
    let pose = BodyPose::new(
        Vector3::new(start_xy.x, start_xy.y, height) + side,
        heading + world.start_yaw_rad,
        0.0,
        0.0,
    );
    let q0 = o
        .robot
        .standing_angles()
        .context("the robot cannot stand on its normal foot positions")?;
    // The plant: the nominal robot, or its randomized masses.
    let plant = match &o.world {
        Some(w) => {
            let nominal = hexapod_kinematics::RobotConfig::parse(&o.config.robot_toml, "robot")
                .context("the robot description recorded for the run")?;
            Robot::from_config(&w.robot(&nominal), "the randomized robot")
                .context("the randomized robot")?
        }
        None => o.robot.clone(),
    };
    let model = build_plant(&plant, o.model, o.dt_s, &world, &o.course.terrain, pose, q0)?;
    // The world as it is: the camera as truly mounted, the lighting, the tape's true width.
    let true_cam = world.camera(&cam);
    let mut true_course = o.course.clone();
    if let Some(w) = world.tape_width_m {
        true_course.tape_width = w;
    }
    let renderer = Renderer::new(true_cam, world.render(&RenderOptions::realistic()));
    let mut judge = Judge::new(&course, &o.goals);
    let mut robot = SimulatedRobot::new(model, true_course, renderer);
    let period = 1.0 / o.control_hz;
    robot.control_period_s = period;
    let mut detector = Detector::new(DetectorConfig::default())?;
    let mut frame = ImageFrame::default();
    let mut logger = match &o.log {
        Some(p) => Some(Logger::start(p, 4096, true, &o.robot, o.live)?),
        None => None,
    };
    if let Some(l) = &mut logger {
        l.log(Record::Config(Box::new(o.config.clone())));
        l.log(Record::Scene(course.clone()));
        l.set_image_rate(o.image_hz);
    }
    // After the logger thread is spawned: it keeps the default policy.
    let rt = (o.realtime && o.rt).then(crate::rt::enter);
    let wall = Instant::now();
    let (mut vision_time, mut controller_time, mut logging_time) =
        (Duration::ZERO, Duration::ZERO, Duration::ZERO);
    let goals_total = o.goals.len();
    let (mut frames, mut frames_with_line) = (0u64, 0u64);
    let (mut tape_sum, mut tape_n, mut tape_max) = (0.0, 0u64, 0.0f64);
    let mut zmp_min = f64::INFINITY;
    let (mut negative_s, mut negative_longest) = (0.0, 0.0f64);
    let mut distance = 0.0;
    let mut last_xy = start_xy;
    let mut crossroads = 0u32;
    let mut outcome = String::from("time limit reached");
    let mut mission_end = "time_limit";
    let mut last_print = -10.0;
    let mut last_mission = None;
    let (mut rss_60, mut tape_end) = (None, f64::NAN);
    let steps = (o.duration_s * o.control_hz).ceil() as u64;
    let mut periods: Vec<f64> = Vec::with_capacity(if o.realtime { steps as usize } else { 0 });
    let (mut misses, mut last_tick) = (0u64, Instant::now());
    let tick_period = std::time::Duration::from_secs_f64(period);
    // A progress bar where stdout is a terminal; the progress lines (on stderr) elsewhere.
    let bar = (o.progress && std::io::IsTerminal::is_terminal(&std::io::stdout())).then(|| {
        let bar = indicatif::ProgressBar::new(o.duration_s.ceil() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:40}] sim {pos:>4}/{len} s  {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar
    });
    for tick in 0..steps {
        if o.realtime {
            let deadline = wall + tick_period * tick as u32;
            let now = Instant::now();
            if now > deadline + tick_period {
                misses += 1;
            } else if now < deadline {
                std::thread::sleep(deadline - now);
            }
            let t = Instant::now();
            if tick > 0 {
                periods.push((t - last_tick).as_secs_f64() * 1e3);
            }
            last_tick = t;
        }
        let mut seen = None;
        if robot.latest_frame(&mut frame).context("camera")? {
            let started = Instant::now();
            let d = detector.detect_frame(&frame)?;
            vision_time += started.elapsed();
            frames += 1;
            frames_with_line += !d.no_line() as u64;
            let count = d.goals_input.len().min(mcap_log::MAX_GOALS);
            let line_end = d.line_ends_input.first().copied();
            let started = Instant::now();
            controller.see(
                &d.goals_input[..count],
                d.crossroad(),
                line_end,
                d.floor_rgb,
            );
            controller_time += started.elapsed();
            let mut image_px = [[0.0; 2]; mcap_log::MAX_GOALS];
            for (dst, g) in image_px.iter_mut().zip(&d.goals_input) {
                *dst = [g.x, g.y];
            }
            seen = Some(mcap_log::Seen {
                count,
                image_px,
                crossroad: d.crossroad(),
                line_end_px: line_end.map(|e| [e.x, e.y]),
                floor_rgb: d.floor_rgb,
            });
            if let Some(l) = &mut logger {
                let started = Instant::now();
                l.log_image(&frame);
                l.log(Record::Vision(mcap_log::VisionRecord {
                    time_s: d.time_s,
                    count: d.goals_input.len().min(mcap_log::MAX_GOALS),
                    image_px,
                    crossroad: d.crossroad(),
                }));
                logging_time += started.elapsed();
            }
        }
        let started = Instant::now();
        let (out, g) = controller.step(period)?;
        controller_time += started.elapsed();
        if out.crossroad.is_some() {
            crossroads += 1;
        }
        let started = Instant::now();
        if let Some(l) = &mut logger {
            let c = |c: &hexapod_kinematics::GaitCommand| mcap_log::Command {
                step_length_m: c.step_length,
                direction_rad: c.direction,
                rotation_rad: c.rotation,
            };
            l.log(Record::Gait(mcap_log::GaitRecord {
                time_s: robot.state().time_s,
                requested: c(&out.gait),
                granted: c(&g.limits.granted),
                limited: g.limits.limited(),
            }));
        }
        logging_time += started.elapsed();
        let joints = g.joints;
        robot.command(&joints).context("simulator")?;
        let s = robot.state();
        let started = Instant::now();
        controller.observe(&s.joint_angles, Some(&s.in_contact));
        controller_time += started.elapsed();
        let started = Instant::now();
        if let Some(l) = &mut logger {
            l.log(Record::Input(mcap_log::ControllerInput {
                tick,
                time_s: s.time_s,
                seen,
                measured: s.joint_angles,
                contact: s.in_contact,
            }));
        }
        logging_time += started.elapsed();
        let xy = s.position.xy();
        let claimed = match &out.status {
            MissionStatus::Running { goal, .. } => *goal,
            MissionStatus::Finished => goals_total,
            MissionStatus::Stopped(_) => judge.claimed(),
        };
        judge.observe(s.time_s, xy, claimed);
        let believed = match &out.status {
            MissionStatus::Running {
                traversal: Some(t), ..
            } if controller.following_line() => Some(t.edge),
            _ => None,
        };
        judge.observe_belief(period, xy, believed);
        // Path length sampled every half second: the gait's sway is not distance walked.
        if (s.time_s / 0.5).floor() != ((s.time_s - period) / 0.5).floor() {
            distance += (xy - last_xy).norm();
            last_xy = xy;
        }
        if let Some(m) = s.stability_margin() {
            zmp_min = zmp_min.min(m);
        }
        if s.stability_margin().is_none_or(|m| m < 0.0) {
            negative_s += period;
            negative_longest = negative_longest.max(negative_s);
        } else {
            negative_s = 0.0;
        }
        if !s.position.iter().all(|v| v.is_finite()) {
            bail!("the simulation diverged at t = {:.3} s", s.time_s);
        }
        // Body centre from the tape while on an on-line edge.
        let tape_d = course.tape_distance(&xy);
        tape_end = tape_d;
        // Once, after the first minute (one read of /proc: memory growth shows against the end).
        if rss_60.is_none() && s.time_s >= 60.0 {
            rss_60 = Some(rss_kb());
        }
        if let MissionStatus::Running {
            traversal: Some(t), ..
        } = &out.status
            && course.edges[t.edge].kind == EdgeKind::Line
            && tape_d.is_finite()
        {
            tape_sum += tape_d;
            tape_n += 1;
            tape_max = tape_max.max(tape_d);
        }
        let started = Instant::now();
        if let Some(l) = &mut logger {
            l.log(Record::Truth(mcap_log::Truth {
                time_s: s.time_s,
                position: [s.position.x, s.position.y, s.position.z],
                rpy: s.pose().rpy(),
                zmp_margin_m: s.stability_margin(),
                in_contact: s.in_contact,
                tape_distance_m: if tape_d.is_finite() { tape_d } else { -1.0 },
                joints: s.joint_angles,
                torques: s.joint_torques,
                foot_forces: mcap_log::Truth::forces(&s.foot_forces),
            }));
            let (state, goal, edge, command) = match &out.status {
                MissionStatus::Running {
                    goal,
                    traversal,
                    command,
                } => (0, Some(*goal), traversal.map(|t| t.edge), Some(*command)),
                MissionStatus::Finished => (1, None, None, None),
                MissionStatus::Stopped(_) => (2, None, None, None),
            };
            let loc = controller.localization();
            l.log(Record::Estimate(mcap_log::EstimateRecord {
                time_s: s.time_s,
                position: [loc.position().x, loc.position().y],
                heading_rad: loc.heading(),
                node: loc.node(),
                since_fix_m: loc.since_fix_m(),
            }));
            let now = (state, goal, edge, command);
            if last_mission != Some(now) {
                last_mission = Some(now);
                l.log(Record::Mission(mcap_log::MissionRecord {
                    time_s: s.time_s,
                    state,
                    goal,
                    edge,
                    command,
                }));
            }
        }
        logging_time += started.elapsed();
        if let Some(bar) = &bar {
            // On a terminal: a bar of simulated time, redrawn a few times a second.
            if tick % 25 == 0 {
                bar.set_position(s.time_s as u64);
                bar.set_message(format!(
                    "goals claimed {claimed}/{goals_total}  {:.0}× real time  {}",
                    s.time_s / wall.elapsed().as_secs_f64().max(1e-9),
                    describe(&out.status, &course)
                ));
            }
        } else if o.progress && s.time_s - last_print >= 10.0 {
            last_print = s.time_s;
            eprintln!(
                "t = {:6.1} s  at ({:6.2}, {:6.2}) m  {}",
                s.time_s,
                xy.x,
                xy.y,
                describe(&out.status, &course)
            );
        }
        match &out.status {
            MissionStatus::Finished => {
                mission_end = "finished";
                break;
            }
            MissionStatus::Stopped(reason) => {
                mission_end = if reason.is_lost() { "lost" } else { "stopped" };
                outcome = format!("mission stopped: {reason}");
                break;
            }
            MissionStatus::Running { .. } => {}
        }
    }
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let sim_time = robot.state().time_s;
    let (log_messages, log_dropped, log_path) = match logger {
        Some(l) => {
            let dropped = l.dropped();
            let path = l.path().display().to_string();
            (l.finish()?, dropped, Some(path))
        }
        None => (0, 0, None),
    };
    let wall_time = wall.elapsed().as_secs_f64();
    let secs = |d: Duration| d.as_secs_f64();
    let mut profile = Profile {
        dynamics_s: secs(robot.dynamics_time),
        render_s: secs(robot.render_time),
        vision_s: secs(vision_time),
        controller_s: secs(controller_time),
        logging_s: secs(logging_time),
        other_s: 0.0,
    };
    profile.other_s = (wall_time - profile.total_s()).max(0.0);
    let verdict = judge.verdict();
    let finished = verdict.all_reached();
    if mission_end == "finished" {
        outcome = if finished {
            format!(
                "mission finished: all {goals_total} goals reached (judged by the ground truth)"
            )
        } else {
            format!(
                "mission claimed all {goals_total} goals, but only {} are truly reached: {}",
                verdict.goals_reached,
                describe_false(&verdict)
            )
        };
    } else if verdict.false_arrivals > 0 {
        outcome = format!("{outcome}; false arrivals: {}", describe_false(&verdict));
    }
    Ok(Summary {
        finished,
        outcome,
        goals_claimed: verdict.goals_claimed,
        goals_reached: verdict.goals_reached,
        false_arrivals: verdict.false_arrivals,
        goals_total,
        goals: verdict.goals,
        mission_end: mission_end.to_owned(),
        distance_m: distance,
        sim_time_s: sim_time,
        wall_time_s: wall_time,
        real_time_factor: sim_time / wall_time.max(1e-9),
        tape_distance_mean_m: if tape_n > 0 {
            tape_sum / tape_n as f64
        } else {
            0.0
        },
        tape_distance_max_m: tape_max,
        zmp_margin_min_m: if zmp_min.is_finite() { zmp_min } else { 0.0 },
        zmp_negative_longest_s: negative_longest,
        deadline_misses: misses,
        period_p50_ms: percentile(&mut periods, 0.5),
        period_p99_ms: percentile(&mut periods, 0.99),
        period_max_ms: percentile(&mut periods, 1.0),
        log_messages,
        log_dropped,
        frames,
        frames_with_line,
        crossroads_seen: crossroads,
        replans: controller.replans(),
        odometry_scale: controller.odometry_scale(),
        wrong_edge_s: judge.wrong_edge_s(),
        log_path,
        tape_distance_end_m: tape_end,
        rss_kb_at_60s: rss_60.flatten(),
        rss_kb_end: rss_kb(),
        rt,
        profile,
    })
}

/// The false arrivals of a verdict, for the outcome line: goal, and how far off it was.
fn describe_false(v: &hexapod_sim::Verdict) -> String {
    v.goals
        .iter()
        .filter(|g| g.claimed_s.is_some() && !g.reached)
        .map(|g| {
            format!(
                "goal {} claimed {:.2} m from it (capture radius {:.2} m, truly on edge {})",
                g.goal,
                g.claimed_distance_m.unwrap_or(f64::NAN),
                g.capture_radius_m,
                g.claimed_true_edge.as_deref().unwrap_or("?")
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

fn percentile(v: &mut [f64], q: f64) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(v[((v.len() - 1) as f64 * q).round() as usize])
}

fn describe(status: &MissionStatus, course: &Course) -> String {
    match status {
        MissionStatus::Running {
            goal,
            traversal,
            command,
        } => match traversal {
            Some(t) => format!(
                "goal {}: edge {} from node {}, command {command}",
                goal + 1,
                course.edges[t.edge].name,
                course.nodes[t.from].id
            ),
            None => format!("goal {}", goal + 1),
        },
        MissionStatus::Finished => "finished".into(),
        MissionStatus::Stopped(r) => format!("stopped: {r}"),
    }
}

/// A goal: a node id, or else an edge name.
pub fn parse_goal(s: &str) -> hexapod_nav::Goal {
    match s.parse::<u32>() {
        Ok(n) => hexapod_nav::Goal::Node(n),
        Err(_) => hexapod_nav::Goal::Edge(s.to_owned()),
    }
}
