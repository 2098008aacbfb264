//! The controller on the real robot: an SSC-32 on a serial port, driven at a fixed rate on
//! absolute deadlines of the monotonic clock.
//!
//! Start-up checks the board (`VER`) and the link budget, then stands the robot up slowly from
//! the servos' queried pulses. Each tick sends one group move; every other tick asks `Q` (a
//! 3-byte question and a 1-byte answer), so a board that stopped answering is noticed within
//! two control periods. A link fault holds the last
//! pose (the board keeps its pulses), reopens the port with back-off and resumes, or gives up
//! with one line saying why. Ctrl-C or the end of `--duration` stands the robot down and frees
//! the servos.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use std::sync::Mutex;

use anyhow::{Context, Result, bail};
use hexapod_driver::{DriverError, FrameSource, Servos, Ssc32, Ssc32Robot, open_port};
use hexapod_gait::{GaitConfig, Generator};
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_kinematics::{GaitCommand, ImageFrame, JointAngles, Robot, RobotIo};
use hexapod_nav::mission::Goal;
use hexapod_nav::{Course, MissionStatus};
use hexapod_vision::calib::{FloorMap, Homography, SEED_CALIBRATION_SIZE, SEED_FLOOR_PAIRS};
use hexapod_vision::{Detector, DetectorConfig};

use crate::controller::Controller;
use crate::perception::Projection;

/// The mission on the real robot: a camera and the map.
pub struct VisionSetup {
    pub source: Box<dyn FrameSource>,
    pub course: Course,
    pub start: u32,
    pub goals: Vec<Goal>,
    pub step_length_m: f64,
}

/// The newest detection, handed from the vision thread to the loop (fixed size: the loop
/// takes it without allocating).
#[derive(Clone, Copy)]
struct Seen {
    goals: [Vector2<f64>; 8],
    count: usize,
    crossroad: bool,
    /// Where the line ends in view, input px.
    line_end: Option<Vector2<f64>>,
    /// The floor's colour just ahead.
    floor_rgb: Option<[f64; 3]>,
    /// When the frame was grabbed, s since the loop's start.
    grabbed_s: f64,
}

pub struct SerialOptions {
    pub port: String,
    pub servos: Servos,
    pub robot: Robot,
    pub gait: GaitConfig,
    /// Open-loop gait command; `None`: stand and hold.
    pub walk: Option<GaitCommand>,
    /// Stop after this long, s; `None`: until Ctrl-C.
    pub duration_s: Option<f64>,
    /// Give up when the link stays down this long, s.
    pub reconnect_s: f64,
    pub quiet: bool,
    /// With a camera: run the mission instead of the open-loop command.
    pub vision: Option<VisionSetup>,
    /// Teleoperation input: drive by hand instead of the open-loop command.
    pub teleop: Option<crate::teleop_input::Feed>,
    /// Draw the teleop status in the terminal (a live feed).
    pub teleop_ui: bool,
    /// Real-time scheduling and locked memory for the loop (`--rt`).
    pub rt: bool,
    /// Write an MCAP log of the joint targets (and serve it live with `live`).
    pub log: Option<std::path::PathBuf>,
    pub live: bool,
}

/// What a hardware run did.
#[derive(Debug, Clone)]
pub struct SerialSummary {
    pub version: String,
    pub ticks: u64,
    pub deadline_misses: u64,
    pub reconnects: u32,
    pub clamped: u64,
    pub period_p50_ms: f64,
    pub period_p99_ms: f64,
    pub period_max_ms: f64,
    pub bytes_sent: u64,
    pub frames_seen: u64,
    /// From grabbing a camera frame to sending the first servo frame computed with its
    /// detection: p50, p99, max, ms.
    pub vision_latency_ms: Option<[f64; 3]>,
    pub mission: Option<String>,
    /// How a teleoperated run ended.
    pub teleop: Option<String>,
    /// What `--rt` got.
    pub realtime: Option<String>,
    /// The log, and the records it could not take in time (dropped, never waited for).
    pub log_path: Option<String>,
    pub log_dropped: u64,
}

impl std::fmt::Display for SerialSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: {} frames, {} bytes, {} deadline misses, {} reconnects, {} joint targets clamped\n\
             loop period jitter: p50 {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.version,
            self.ticks,
            self.bytes_sent,
            self.deadline_misses,
            self.reconnects,
            self.clamped,
            self.period_p50_ms,
            self.period_p99_ms,
            self.period_max_ms
        )?;
        if let Some(m) = &self.mission {
            write!(f, "\nmission: {m}; camera frames used {}", self.frames_seen)?;
        }
        if let Some([a, b, c]) = self.vision_latency_ms {
            write!(
                f,
                "\nvision-to-servo latency: p50 {a:.2} ms, p99 {b:.2} ms, max {c:.2} ms"
            )?;
        }
        if let Some(t) = &self.teleop {
            write!(f, "\nteleop: {t}")?;
        }
        if let Some(r) = &self.realtime {
            write!(f, "\n{r}")?;
        }
        if let Some(p) = &self.log_path {
            write!(f, "\nlog: {p} ({} records dropped)", self.log_dropped)?;
        }
        Ok(())
    }
}

type Board = Ssc32Robot<Box<dyn serialport::SerialPort>>;

fn connect(o: &SerialOptions, timeout: Duration) -> Result<(Board, String), DriverError> {
    let port = open_port(&o.port, o.servos.config.baud, timeout)?;
    Ssc32Robot::new(Ssc32::new(port, &o.port, timeout), o.servos.clone(), None)
}

/// Sleep until `t`, waking early when `stop` is set.
fn sleep_until(t: Instant, stop: &AtomicBool) {
    loop {
        let now = Instant::now();
        if now >= t || stop.load(Ordering::Relaxed) {
            return;
        }
        std::thread::sleep((t - now).min(Duration::from_millis(20)));
    }
}

/// Vision on its own thread: grab, detect, publish the newest result.
fn spawn_vision(
    mut source: Box<dyn FrameSource>,
    slot: Arc<Mutex<Option<Seen>>>,
    stop: Arc<AtomicBool>,
    start: Instant,
) -> std::thread::JoinHandle<u64> {
    std::thread::spawn(move || {
        let mut det = match Detector::new(DetectorConfig::default()) {
            Ok(d) => d,
            Err(_) => return 0,
        };
        let mut frame = ImageFrame::default();
        let mut n = 0;
        while !stop.load(Ordering::Relaxed) {
            let grabbed_s = start.elapsed().as_secs_f64();
            match source.latest(&mut frame, grabbed_s) {
                Ok(true) => {
                    if let Ok(d) = det.detect_frame(&frame) {
                        let mut goals = [Vector2::zeros(); 8];
                        for (g, p) in goals.iter_mut().zip(&d.goals_input) {
                            *g = *p;
                        }
                        let seen = Seen {
                            goals,
                            count: d.goals_input.len().min(8),
                            crossroad: d.crossroad(),
                            line_end: d.line_ends_input.first().copied(),
                            floor_rgb: d.floor_rgb,
                            grabbed_s,
                        };
                        if let Ok(mut s) = slot.lock() {
                            *s = Some(seen);
                        }
                        n += 1;
                    }
                }
                Ok(false) => std::thread::sleep(Duration::from_millis(5)),
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
        n
    })
}

pub fn run_serial(mut o: SerialOptions, stop: Arc<AtomicBool>) -> Result<SerialSummary> {
    let rate = o.servos.config.frame_rate_hz;
    let period = Duration::from_secs_f64(1.0 / rate);
    let timeout = period * 2;
    let (mut robot, version) = connect(&o, timeout)?;
    if !o.quiet {
        let c = &o.servos.config;
        let budget =
            hexapod_driver::LinkBudget::worst_case(18, c.baud, c.frame_rate_hz, c.move_time_ms);
        eprintln!("{}: {version}; {budget}", o.port);
    }
    let stand: JointAngles = o.robot.standing_angles()?;
    // Soft start: from where the servos are (their queried pulses) to standing, slowly.
    let from = robot.read_joints().ok();
    if !o.quiet {
        eprintln!(
            "standing up from {}",
            if from.is_some() {
                "the servos' current positions"
            } else {
                "unknown positions (QP did not answer)"
            }
        );
    }
    robot.move_slowly(&stand, Duration::from_secs(2))?;
    sleep_until(Instant::now() + Duration::from_secs(2), &stop);

    let mut gait = Generator::new(&o.robot, &o.gait)?;
    let cmd = o.walk.unwrap_or(GaitCommand::STOP);
    let start = Instant::now();
    // With a camera, the mission: the seed's floor calibration, scaled to 176-pixel frames.
    let slot = Arc::new(Mutex::new(None::<Seen>));
    let (mut controller, vision_thread) = match o.vision.take() {
        Some(v) => {
            let height = o.gait.height_m.unwrap_or(o.robot.standing_height);
            let map = Homography::fit(&SEED_FLOOR_PAIRS)
                .context("the seed's floor calibration")?
                .for_image_scale(176.0 / SEED_CALIBRATION_SIZE.0 as f64);
            let c = Controller::new(
                &o.robot,
                Arc::new(v.course),
                &o.gait,
                v.start,
                v.goals,
                v.step_length_m,
                Projection::Floor(FloorMap::Homography {
                    map,
                    floor_z: -height,
                }),
            )?;
            let t = spawn_vision(v.source, slot.clone(), stop.clone(), start);
            (Some(c), Some(t))
        }
        None => (None, None),
    };
    let mut mission_state = None::<String>;
    let mut driver = match o.teleop.take() {
        Some(feed) => Some(crate::teleop_run::TeleopDriver::new(
            &o.robot,
            &o.gait,
            feed,
            period.as_secs_f64(),
            (Vector2::zeros(), 0.0),
        )?),
        None => None,
    };
    let mut ui = if driver.is_some() && o.teleop_ui {
        Some(crate::teleop_run::TerminalUi::new()?)
    } else {
        None
    };
    let mut teleop_end = None::<String>;
    let mut estop = false;
    let end = o.duration_s.map(|d| start + Duration::from_secs_f64(d));
    let mut periods: Vec<f64> = Vec::with_capacity(
        o.duration_s
            .map_or(60_000, |d| (d * rate) as usize + 16)
            .min(1 << 22),
    );
    let (mut ticks, mut misses, mut reconnects) = (0u64, 0u64, 0u32);
    // Never blocking the loop: a full channel drops the record (counted).
    let mut logger = match &o.log {
        Some(p) => Some(crate::log::Logger::start(p, 4096, false, &o.robot, o.live)?),
        None => None,
    };
    // After the vision and logger threads are spawned: they keep the default policy.
    let realtime = o.rt.then(crate::rt::enter);
    let mut deadline = start;
    let mut last = start;
    let mut joints = stand;
    // Grab times of the detections used this tick, and the latencies (capacity reserved: the
    // loop does not allocate).
    let mut used_grab = None::<f64>;
    let mut latencies: Vec<f64> = Vec::with_capacity(if controller.is_some() {
        periods.capacity()
    } else {
        0
    });
    while !stop.load(Ordering::Relaxed) && end.is_none_or(|e| Instant::now() < e) {
        deadline += period;
        let now = Instant::now();
        if now > deadline {
            // Missed: skip to the next deadline rather than bunching frames.
            misses += 1;
            while deadline < now {
                deadline += period;
            }
        }
        sleep_until(deadline, &stop);
        let t = Instant::now();
        if ticks > 0 && periods.len() < periods.capacity() {
            periods.push((t - last).as_secs_f64());
        }
        last = t;
        let dt = period.as_secs_f64();
        joints = match &mut controller {
            Some(c) => {
                let seen = slot.lock().ok().and_then(|mut s| s.take());
                if let Some(seen) = seen {
                    c.see(
                        &seen.goals[..seen.count],
                        seen.crossroad,
                        seen.line_end,
                        seen.floor_rgb,
                    );
                    used_grab = Some(seen.grabbed_s);
                }
                let (out, g) = c.step(dt)?;
                let q = g.joints;
                match out.status {
                    MissionStatus::Finished => {
                        mission_state = Some("finished: all goals reached".into());
                        break;
                    }
                    MissionStatus::Stopped(reason) => {
                        mission_state = Some(format!("stopped: {reason}"));
                        break;
                    }
                    MissionStatus::Running { goal, .. } => {
                        mission_state = Some(format!("running, goal {}", goal + 1));
                    }
                }
                q
            }
            None => match &mut driver {
                Some(d) => match d.step(start.elapsed().as_secs_f64())? {
                    crate::teleop_run::Outcome::Joints(q) => {
                        if let Some(ui) = &mut ui {
                            let extra: Vec<String> = d.notice.iter().cloned().collect();
                            ui.draw(&d.teleop, &extra);
                        }
                        q
                    }
                    crate::teleop_run::Outcome::EStop => {
                        estop = true;
                        teleop_end = Some(format!(
                            "emergency stop at {:.2} s: sat down, servos freed",
                            start.elapsed().as_secs_f64()
                        ));
                        break;
                    }
                    crate::teleop_run::Outcome::Quit => {
                        teleop_end = Some(format!(
                            "quit at {:.2} s: stood down",
                            start.elapsed().as_secs_f64()
                        ));
                        break;
                    }
                },
                None => gait.step(&cmd, dt)?.joints,
            },
        };
        let sent = robot.command(&joints).and_then(|_| {
            if ticks % 2 == 1 {
                robot.board().moving().map(|_| ())
            } else {
                Ok(())
            }
        });
        if let Err(e) = sent {
            if !e.is_link_fault() {
                return Err(e.into());
            }
            if !o.quiet {
                eprintln!("link fault: {e}; holding and reconnecting");
            }
            // Hold: the board keeps the last pulses. Reopen with back-off.
            let down = Instant::now();
            let mut backoff = Duration::from_millis(50);
            drop(robot);
            robot = loop {
                sleep_until(Instant::now() + backoff, &stop);
                if stop.load(Ordering::Relaxed) {
                    bail!("{}: stopped while the link was down ({e})", o.port);
                }
                match connect(&o, timeout) {
                    Ok((r, _)) => break r,
                    Err(e2) if down.elapsed().as_secs_f64() >= o.reconnect_s => {
                        bail!(
                            "{}: the link stayed down for {:.1} s ({e2}); stopping",
                            o.port,
                            down.elapsed().as_secs_f64()
                        );
                    }
                    Err(_) => backoff = (backoff * 2).min(Duration::from_secs(1)),
                }
            };
            reconnects += 1;
            robot.board().resend_all();
            deadline = Instant::now();
        }
        if let Some(l) = &mut logger {
            l.log(crate::log::Record::Targets(crate::log::TargetsRecord {
                time_s: start.elapsed().as_secs_f64(),
                joints,
            }));
        }
        if let Some(g) = used_grab.take()
            && latencies.len() < latencies.capacity()
        {
            // The frame computed with this detection has gone out.
            latencies.push(start.elapsed().as_secs_f64() - g);
        }
        if let Some(c) = &mut controller {
            // No position feedback on the SSC-32: the servos are where they were sent.
            c.observe(&joints, None);
        }
        ticks += 1;
    }
    stop.store(true, Ordering::Relaxed);
    drop(ui);
    let frames_seen = vision_thread.map_or(0, |t| t.join().unwrap_or(0));
    // Stand down: to the standing pose (sitting after an emergency stop), then free the
    // servos.
    let _ = joints;
    match (&driver, estop) {
        (Some(d), true) => {
            // Sit: the body lowers over the planted feet, one frame per period.
            for q in d.sit_down((1.0 / period.as_secs_f64()).round() as usize) {
                robot.command(&q)?;
                std::thread::sleep(period);
            }
        }
        _ => {
            robot.move_slowly(&stand, Duration::from_secs(1))?;
            std::thread::sleep(Duration::from_secs(1));
        }
    }
    robot.free_all()?;
    let (log_path, log_dropped) = match logger {
        Some(l) => {
            let (p, d) = (l.path().display().to_string(), l.dropped());
            l.finish()?;
            (Some(p), d)
        }
        None => (None, 0),
    };
    if let Some(d) = &driver {
        let mut t = teleop_end.unwrap_or_else(|| "ended".into());
        if let (Some(at), Some(why)) = (d.halted_at_s, &d.halt_reason) {
            t += &format!("; halted at {at:.2} s ({why})");
        }
        teleop_end = Some(t);
    }
    let mut sorted = periods.clone();
    sorted.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        if sorted.is_empty() {
            0.0
        } else {
            sorted[((sorted.len() - 1) as f64 * q).round() as usize] * 1e3
        }
    };
    Ok(SerialSummary {
        version,
        ticks,
        deadline_misses: misses,
        reconnects,
        clamped: robot.clamped().0,
        period_p50_ms: pct(0.5),
        period_p99_ms: pct(0.99),
        period_max_ms: sorted.last().map_or(0.0, |m| m * 1e3),
        bytes_sent: robot.board().bytes_sent(),
        frames_seen,
        vision_latency_ms: (!latencies.is_empty()).then(|| {
            latencies.sort_by(f64::total_cmp);
            let q = |p: f64| latencies[((latencies.len() - 1) as f64 * p).round() as usize] * 1e3;
            [q(0.5), q(0.99), q(1.0)]
        }),
        mission: mission_state,
        teleop: teleop_end,
        realtime,
        log_path,
        log_dropped,
    })
}
