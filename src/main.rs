//! `hexapodd`: the hexapod controller binary. It composes the workspace's crates; no
//! algorithm lives here.

use hexapodd::{
    calibrate, hardware, log, optimize_gait, plot, replay, run, teleop_input, teleop_run,
};

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use hexapod_kinematics::{
    BodyPose, GRAVITY, LegId, MassPoint, Robot, RobotConfig, SupportPolygon,
    nalgebra::{Vector2, Vector3},
    zmp,
};

/// `print!` to stdout that ends the process quietly when its reader has gone (`hexapodd … |
/// head`): exit status 141, as a process the pipe's signal would have ended.
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = write!(std::io::stdout(), $($arg)*) {
            stdout_failed(e);
        }
    }};
}

/// `println!` by [`out!`].
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        if let Err(e) = writeln!(std::io::stdout(), $($arg)*) {
            stdout_failed(e);
        }
    }};
}

fn stdout_failed(e: std::io::Error) -> ! {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        std::process::exit(141);
    }
    eprintln!("hexapodd: writing to stdout: {e}");
    std::process::exit(1);
}

/// Controller for the six-legged, 18-servo walking robot of the seed thesis ("Aranya").
///
/// The seed's robot is built in; `--robot FILE` loads another description (TOML, the format of
/// `config/robot.toml`).
#[derive(Debug, Parser)]
#[command(name = "hexapodd", version, about, long_about)]
struct Cli {
    /// Robot description (TOML). Default: the embedded seed robot.
    #[arg(long, global = true, value_name = "FILE")]
    robot: Option<PathBuf>,

    /// Run the autonomous mission in simulation: the robot walks the course seeing through the
    /// simulated camera, planning routes and tracking the line.
    #[arg(long)]
    sim: bool,

    /// Course file (TOML, the format of `config/course.toml`). Default: the seed's course.
    #[arg(long, value_name = "FILE")]
    course: Option<PathBuf>,

    /// Gait settings (TOML, the format of `config/gait.toml`). Default: the embedded ones.
    #[arg(long, value_name = "FILE")]
    gait: Option<PathBuf>,

    /// Goal nodes in order, e.g. `8,15,11,16` (the seed's example, the default); a name that is
    /// not a number is an edge goal.
    #[arg(long, value_delimiter = ',', value_name = "GOALS")]
    goals: Option<Vec<String>>,

    /// Start node.
    #[arg(long, default_value_t = 0)]
    start: u32,

    /// Drive a Lynxmotion SSC-32 servo board on this serial port (e.g. /dev/ttyUSB0).
    #[arg(long, value_name = "PORT", conflicts_with = "sim")]
    serial: Option<String>,

    /// Serial baud rate (9600, 38400 or 115200); default: the servo calibration's.
    #[arg(long)]
    baud: Option<u32>,

    /// Servo calibration (TOML, the format of `config/servos.toml`). Default: the embedded one.
    #[arg(long, value_name = "FILE")]
    servos: Option<PathBuf>,

    /// With --serial: walk this open-loop gait command, `V,PHI,THETA` (m per step, rad, rad per
    /// step); otherwise the robot stands and holds.
    #[arg(
        long,
        value_name = "V,PHI,THETA",
        value_delimiter = ',',
        allow_negative_numbers = true
    )]
    walk: Option<Vec<f64>>,

    /// With --serial: camera frames from a directory of images (PNG, JPEG, PPM) replayed at
    /// 15 Hz; the robot then runs the mission instead of --walk.
    #[arg(
        long,
        value_name = "DIR",
        requires = "serial",
        conflicts_with = "camera"
    )]
    frames: Option<PathBuf>,

    /// With --serial: a CMUcam-style camera on this serial port (115200 baud); the robot then
    /// runs the mission.
    #[arg(long, value_name = "PORT", requires = "serial")]
    camera: Option<String>,

    /// With --serial: give up when the link stays down this long, s.
    #[arg(long, default_value_t = 5.0)]
    reconnect: f64,

    /// Stop after this long, s (simulated time with --sim, default 1200; wall time with
    /// --serial, default until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,

    /// Control rate, Hz.
    #[arg(long, default_value_t = 50.0)]
    rate: f64,

    /// Simulator step, s. Default: the seed's 0.5 ms for the thesis model (its implicit
    /// integrator is stable to 2 ms), 1 ms for rapier.
    #[arg(long)]
    dt: Option<f64>,

    /// Dynamic model in simulation: `thesis` (the seed's model, the default) or `rapier`
    /// (rigid bodies and the course's terrain: ramps, steps, humps).
    #[arg(long, default_value = "thesis", value_parser = ["thesis", "rapier"])]
    model: String,

    /// Stride while following the line, m per step (one stance phase; a tripod steps twice per
    /// cycle: the default is the seed's 0.10 m per cycle).
    #[arg(long, default_value_t = 0.05)]
    step: f64,

    /// Foot friction in simulation: `viscous` (the seed's model, the default; loaded feet creep,
    /// App. G.3's wobble) or `stick-slip` (Coulomb with an anchor spring: feet grip).
    #[arg(long, default_value = "viscous", value_parser = ["viscous", "stick-slip"])]
    friction: String,

    /// Write an MCAP log of the run (Foxglove opens it as is). Default with `--sim`:
    /// `hexapod-sim.mcap` in the working directory; `--log none` writes none. With `--serial`:
    /// the joint targets and leg frames, none by default.
    #[arg(long, value_name = "FILE.mcap")]
    log: Option<PathBuf>,

    /// With --sim: pace the loop to the wall clock on absolute deadlines (default: as fast as
    /// possible) and report the loop period jitter.
    #[arg(long)]
    realtime: bool,

    /// Drive the robot by hand instead of running the mission (with --sim or --serial): the
    /// keyboard in this terminal, and a gamepad when built with the `gamepad` feature. Walk
    /// speed and direction, turn rate, body height, tilt and shift, gait pattern, stand/sit,
    /// single-leg lift, emergency stop; `h` shows the keys.
    #[arg(long, conflicts_with_all = ["walk", "frames", "camera"])]
    teleop: bool,

    /// Teleoperate from a script of timed input events instead of the terminal (implies
    /// --teleop; runs as fast as possible in simulation). One event per line: `TIME key K`,
    /// `TIME axis left_x|left_y|right_x|right_y VALUE`, `TIME button NAME down|up`,
    /// `TIME connected|lost|silent keyboard|gamepad`.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["walk", "frames", "camera"])]
    teleop_script: Option<PathBuf>,

    /// With --serial, or --sim --realtime: run the control loop on a real-time scheduling policy
    /// (SCHED_FIFO) with locked memory where the OS allows it (root); otherwise a warning.
    #[arg(long)]
    rt: bool,

    /// Serve the log's topics live over the Foxglove WebSocket protocol on 127.0.0.1
    /// (Foxglove: Open connection → Foxglove WebSocket); a simulation is paced to the wall
    /// clock. With --serial it needs --log.
    #[arg(long)]
    live: bool,

    /// Port for --live (0: any free one; the one taken is printed).
    #[arg(long, default_value_t = 8765)]
    live_port: u16,

    /// With --sim and a log: camera frames logged per second of simulated time as JPEG
    /// (`/camera/image`; 0: none). Every frame's goal points go to `/camera/annotations`.
    #[arg(long, default_value_t = 2.0, value_name = "HZ")]
    image_hz: f64,

    /// Write the run's summary as JSON.
    #[arg(long, value_name = "FILE")]
    summary: Option<PathBuf>,

    /// With --sim: run a randomized robot and world, drawn from this seed (friction, masses,
    /// servos, camera mounting, lighting, tape width, start pose; the controller keeps the
    /// nominal ones). The draw is recorded in the log's /run/config.
    #[arg(long, value_name = "SEED", requires = "sim")]
    world_seed: Option<u64>,

    /// No progress lines.
    #[arg(long, short)]
    quiet: bool,

    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the standing pose: per leg the joint angles and the foot position in the body
    /// and world frames, the centre of mass and the static stability margin (the default).
    Pose,
    /// Print the robot description in effect, as TOML.
    Config,
    /// Print the robot as URDF (links with masses and inertias, joints at their zero-angle
    /// frames, ball feet) for ROS tools, MuJoCo or Foxglove's URDF panel.
    Urdf,
    /// Feed a simulation log's recorded inputs back through the controller and check that every
    /// output matches the log bit for bit; reports the first divergence.
    Replay {
        /// An MCAP log written by `hexapodd --sim`.
        log: PathBuf,
    },
    /// Draw a simulation log as a PNG: the course (floor materials, tape, nodes), the path
    /// the body took (red, from green to blue) and the path the mission believed it took
    /// (orange).
    Plot {
        /// An MCAP log written by `hexapodd --sim`.
        log: PathBuf,
        /// The image to write.
        #[arg(long, default_value = "run.png")]
        out: PathBuf,
        /// Pixels per metre.
        #[arg(long, default_value_t = 100.0)]
        scale: f64,
    },
    /// With `--serial PORT`: find each servo's centre pulse and direction interactively (one
    /// command per line on stdin: + - ++ -- to move the centre, t to test the direction, r to
    /// reverse it, n/p for the next/previous servo, s to save, q to quit).
    Calibrate {
        /// Where to save the calibration (TOML).
        #[arg(long, default_value = "servos.toml")]
        out: PathBuf,
    },
    /// Optimize the swing profile (seed §19): Nelder–Mead over its knots, minimizing the seed's
    /// performance function on a simulated tripod walk, normalized by the square-wave
    /// reference; prints each term before and after and writes the gait settings with the
    /// optimized profile (use them with `--gait FILE`). `--gait` sets the gait it starts from,
    /// `--dt` the simulator step (default 2 ms), `--summary` writes the report as JSON.
    OptimizeGait {
        /// Where to write the gait settings with the optimized profile (TOML).
        #[arg(long, default_value = "gait-optimized.toml")]
        out: PathBuf,
        /// Stop after this many cost evaluations.
        #[arg(long, default_value_t = 400)]
        max_evals: usize,
        /// Length of each simulated walk, s.
        #[arg(long, default_value_t = 4.0)]
        walk_s: f64,
        /// Stride of the walk, m per step.
        #[arg(long, default_value_t = 0.05)]
        stride: f64,
    },
    /// Courses: `course generate` writes a valid course file under the seed's rules.
    Course {
        #[command(subcommand)]
        action: CourseAction,
    },
    /// Many simulated missions on generated courses and randomized robots, each judged by the
    /// ground truth: a row per run (runs.jsonl, with the command that reproduces it), a
    /// summary (summary.json) and a chart (success.png) in the output directory. A directory
    /// that holds this campaign's partial rows is resumed; one that holds another is refused.
    Campaign {
        /// Runs.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// The campaign's seed: each run's course, goals and robot are drawn from it.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Dynamic model: thesis, rapier, or both (alternating).
        #[arg(long, default_value = "thesis", value_parser = ["thesis", "rapier", "both"])]
        model: String,
        /// Runs at a time (default: the machine's cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// The output directory.
        #[arg(long)]
        out: PathBuf,
        /// Goals per run.
        #[arg(long, default_value_t = hexapodd::campaign::GOALS_PER_RUN)]
        goals_per_run: usize,
    },
    /// Detect the line in image files (PNG, JPEG, PPM): per frame the goal points (px of the
    /// input image) and where they lie on the floor by the seed's calibration (m, body frame),
    /// or "no line". The seed's "virtual-cam" workflow.
    Vision {
        /// Image files.
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
        /// Write an overlay PNG per frame into this directory (edges, segments, chain ends,
        /// goal points).
        #[arg(long, value_name = "DIR")]
        overlay: Option<PathBuf>,
        /// Work at full resolution instead of averaging 2 × 2 blocks first.
        #[arg(long)]
        full_resolution: bool,
        /// Use luminance instead of the red channel.
        #[arg(long)]
        luminance: bool,
    },
}

#[derive(Debug, Subcommand)]
enum CourseAction {
    /// Generate a course (TOML, the format of `config/course.toml`): junctions on a jittered
    /// grid joined by tape (tees, four-way crosses, dead ends, corners of 0.5 m radius), goals
    /// on lines, an off-line edge, floors of three materials. The same seed gives the same
    /// course.
    Generate {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The floor's size, m, `WxH`.
        #[arg(long, default_value = "8x6", value_name = "WxH")]
        size: String,
        /// Grid points to use (junctions and corners).
        #[arg(long, default_value_t = 12)]
        nodes: usize,
        /// Write the course here (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `WxH` in metres.
fn parse_size(s: &str) -> Result<[f64; 2]> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size: expected WxH in m (e.g. 8x6), found `{s}`"))?;
    let p = |v: &str| -> Result<f64> {
        v.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .with_context(|| format!("--size: expected WxH in m (e.g. 8x6), found `{s}`"))
    };
    Ok([p(w)?, p(h)?])
}

fn load(robot: &Option<PathBuf>) -> Result<(Robot, RobotConfig)> {
    match robot {
        Some(path) => {
            let file = path.display().to_string();
            let text =
                std::fs::read_to_string(path).with_context(|| format!("{file}: cannot read"))?;
            let cfg = RobotConfig::parse(&text, &file)?;
            Ok((Robot::from_config(&cfg, &file)?, cfg))
        }
        None => Ok((Robot::seed(), RobotConfig::default_robot())),
    }
}

fn print_pose(robot: &Robot) -> Result<()> {
    let pose: BodyPose = robot.standing_pose();
    let q = robot
        .standing_angles()
        .context("the normal foot positions are not reachable at the standing height")?;
    let feet_body = robot.feet_in_body(&q);
    let feet_world = robot.feet_in_world(&pose, &q);
    outln!("{}: standing pose", robot.name);
    outln!(
        "body at ({:.4}, {:.4}, {:.4}) m in the world, level; total mass {:.4} kg",
        pose.position.x,
        pose.position.y,
        pose.position.z,
        robot.total_mass()
    );
    outln!();
    outln!(
        "{:<4} {:>8} {:>8} {:>8}   {:>26}   {:>26}",
        "leg",
        "coxa°",
        "femur°",
        "tibia°",
        "foot in body frame [m]",
        "foot in world frame [m]"
    );
    for l in LegId::ALL {
        let [a, b, c] = q[l.index()];
        let fb = feet_body[l.index()];
        let fw = feet_world[l.index()];
        outln!(
            "{:<4} {:>8.3} {:>8.3} {:>8.3}   ({:>7.4}, {:>7.4}, {:>7.4})   ({:>7.4}, {:>7.4}, {:>7.4})",
            l.name(),
            a.to_degrees(),
            b.to_degrees(),
            c.to_degrees(),
            fb.x,
            fb.y,
            fb.z,
            fw.x,
            fw.y,
            fw.z
        );
    }
    let com = robot.center_of_mass(&pose, &q);
    let bodies = robot
        .mass_points(&pose, &q)
        .map(|(mass, position)| MassPoint {
            mass,
            position,
            accel: Vector3::zeros(),
        });
    let feet: Vec<Vector2<f64>> = feet_world.iter().map(|p| p.xy()).collect();
    let support = SupportPolygon::from_points(&feet);
    let zmp = zmp(&bodies, GRAVITY, 0.0).context("no vertical load: the ZMP is undefined")?;
    let margin = support
        .stability_margin(&zmp)
        .context("no foot in contact")?;
    outln!();
    outln!(
        "centre of mass ({:.4}, {:.4}, {:.4}) m; ZMP ({:.4}, {:.4}) m; stability margin {:.4} m",
        com.x,
        com.y,
        com.z,
        zmp.x,
        zmp.y,
        margin
    );
    Ok(())
}

fn vision(
    files: &[PathBuf],
    overlay: Option<&PathBuf>,
    full_resolution: bool,
    luminance: bool,
) -> Result<()> {
    use hexapod_vision::calib::{Homography, SEED_CALIBRATION_SIZE, SEED_FLOOR_PAIRS};
    use hexapod_vision::{Channel, Detector, DetectorConfig};
    let config = DetectorConfig {
        downsample: !full_resolution,
        channel: if luminance {
            Channel::Luminance
        } else {
            Channel::Red
        },
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(config)?;
    let seed_map = Homography::fit(&SEED_FLOOR_PAIRS)?;
    if let Some(dir) = overlay {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create the overlay directory", dir.display()))?;
    }
    for path in files {
        let frame = hexapod_vision::io::load_frame(path)?;
        let d = det.detect_frame(&frame)?;
        // The seed's calibration is for 352-pixel-wide frames; scale it to this one.
        let map = seed_map.for_image_scale(frame.width as f64 / SEED_CALIBRATION_SIZE.0 as f64);
        let verdict = if d.no_line() {
            "no line".to_owned()
        } else if d.crossroad() {
            format!("{} goals, crossroad", d.goals.len())
        } else {
            format!(
                "{} goal{}",
                d.goals.len(),
                if d.goals.len() == 1 { "" } else { "s" }
            )
        };
        outln!(
            "{}: {}×{} px, processed {}×{}: {verdict}",
            path.display(),
            frame.width,
            frame.height,
            d.width,
            d.height
        );
        for g in &d.goals_input {
            match map.to_floor(g) {
                Some(f) => outln!(
                    "  goal ({:7.2}, {:7.2}) px  floor ({:.3}, {:.3}) m",
                    g.x,
                    g.y,
                    f.x,
                    f.y
                ),
                None => outln!("  goal ({:7.2}, {:7.2}) px  above the horizon", g.x, g.y),
            }
        }
        if let Some(dir) = overlay {
            let stem = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "frame".into());
            let out = dir.join(format!("{stem}.overlay.png"));
            let (w, h, rgb) = hexapod_vision::io::overlay(&det, 4);
            hexapod_vision::io::save_png(&out, w, h, &rgb)?;
        }
    }
    Ok(())
}

fn read(path: &PathBuf) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}

/// The course, gait and goals of a mission, with the texts they were read from.
struct MissionInputs {
    course: hexapod_nav::Course,
    course_toml: String,
    gait: hexapod_gait::GaitConfig,
    gait_toml: String,
    goals: Vec<hexapod_nav::Goal>,
    goal_names: Vec<String>,
}

fn mission_inputs(cli: &Cli) -> Result<MissionInputs> {
    let (course, course_toml) = match &cli.course {
        Some(p) => {
            let text = read(p)?;
            (
                hexapod_nav::Course::parse(&text, &p.display().to_string())?,
                text,
            )
        }
        None => (
            hexapod_nav::Course::seed(),
            hexapod_nav::course::DEFAULT_COURSE_TOML.to_owned(),
        ),
    };
    let (gait, gait_toml) = match &cli.gait {
        Some(p) => {
            let text = read(p)?;
            (
                hexapod_gait::GaitConfig::parse(&text, &p.display().to_string())?,
                text,
            )
        }
        None => (
            hexapod_gait::GaitConfig::default_gait(),
            hexapod_gait::DEFAULT_GAIT_TOML.to_owned(),
        ),
    };
    let goal_names: Vec<String> = match &cli.goals {
        Some(g) => g.iter().map(|s| s.trim().to_owned()).collect(),
        None => ["8", "15", "11", "16"].map(String::from).to_vec(),
    };
    Ok(MissionInputs {
        course,
        course_toml,
        gait,
        gait_toml,
        goals: goal_names.iter().map(|s| run::parse_goal(s)).collect(),
        goal_names,
    })
}

/// The teleop input: the script, or the terminal (and gamepad).
fn teleop_feed(cli: &Cli) -> Result<(teleop_input::Feed, Option<f64>)> {
    match &cli.teleop_script {
        Some(p) => {
            let script = teleop_input::Script::load(p)?;
            let end = script.end_s();
            Ok((teleop_input::Feed::script(script), Some(end)))
        }
        None => Ok((
            teleop_input::live(std::time::Duration::from_secs_f64(0.2 / cli.rate))?,
            None,
        )),
    }
}

fn sim_teleop(cli: &Cli, robot: Robot) -> Result<()> {
    let m = mission_inputs(cli)?;
    if !(cli.rate.is_finite() && cli.rate > 0.0) {
        anyhow::bail!("--rate: expected a control rate > 0 Hz, found {}", cli.rate);
    }
    let live = start_live(cli)?;
    let (feed, script_end) = teleop_feed(cli)?;
    let duration = cli
        .duration
        .unwrap_or_else(|| script_end.map_or(3600.0, |e| e + 30.0));
    if !(duration.is_finite() && duration > 0.0) {
        anyhow::bail!("--duration: expected a time > 0 s, found {duration}");
    }
    let summary = teleop_run::simulate(teleop_run::TeleopSimOptions {
        robot,
        gait: m.gait,
        // Terrain only from a course given explicitly: by default the robot stands on a flat
        // floor.
        terrain: if cli.course.is_some() {
            m.course.terrain.clone()
        } else {
            Vec::new()
        },
        model: if cli.model == "rapier" {
            hexapod_sim::ModelKind::Rapier
        } else {
            hexapod_sim::ModelKind::Thesis
        },
        dt_s: cli.dt,
        friction: if cli.friction == "viscous" {
            hexapod_sim::FrictionModel::Viscous
        } else {
            hexapod_sim::FrictionModel::StickSlip
        },
        control_hz: cli.rate,
        duration_s: duration,
        feed,
        live: script_end.is_none() || cli.realtime || live,
        serve: live,
        log: match &cli.log {
            Some(p) if p.as_os_str() == "none" => None,
            Some(p) => Some(p.clone()),
            None => Some(PathBuf::from("hexapod-teleop.mcap")),
        },
    })?;
    if let Some(path) = &cli.summary {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("{}: cannot write the summary", path.display()))?;
    }
    // The terminal may be gone (that can be how the run ended).
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{summary}");
    Ok(())
}

/// `--live`: the server, before the run; its address on stderr.
fn start_live(cli: &Cli) -> Result<bool> {
    if !cli.live {
        return Ok(false);
    }
    if cli.log.as_ref().is_some_and(|p| p.as_os_str() == "none") {
        anyhow::bail!("--live serves the log's topics: it needs a log (drop --log none)");
    }
    let port = log::serve_live(cli.live_port)?;
    eprintln!(
        "live: ws://127.0.0.1:{port} (Foxglove: Open connection, Foxglove WebSocket; \
         subprotocols {})",
        log::LIVE_SUBPROTOCOLS.join(", ")
    );
    Ok(true)
}

fn sim(cli: &Cli, robot: Robot, robot_cfg: &RobotConfig) -> Result<()> {
    if cli.teleop || cli.teleop_script.is_some() {
        return sim_teleop(cli, robot);
    }
    let live = start_live(cli)?;
    let m = mission_inputs(cli)?;
    let world = cli
        .world_seed
        .map(|s| hexapod_sim::WorldDraw::draw(s, &hexapod_sim::WorldRanges::default()));
    let config = log::RunConfig {
        robot_toml: robot_cfg.to_toml(),
        course_toml: m.course_toml.clone(),
        gait_toml: m.gait_toml.clone(),
        start: cli.start,
        goals: m.goal_names.clone(),
        step_length_m: cli.step,
        control_hz: cli.rate,
        world: world.as_ref().and_then(|w| serde_json::to_value(w).ok()),
    };
    let (course, gait, goals) = (m.course, m.gait, m.goals);
    if !(cli.rate.is_finite() && cli.rate > 0.0) {
        anyhow::bail!("--rate: expected a control rate > 0 Hz, found {}", cli.rate);
    }
    let duration = cli.duration.unwrap_or(1200.0);
    if !(duration.is_finite() && duration > 0.0) {
        anyhow::bail!("--duration: expected a time > 0 s, found {duration}");
    }
    if !(cli.image_hz.is_finite() && cli.image_hz >= 0.0) {
        anyhow::bail!("--image-hz: expected a rate ≥ 0 Hz, found {}", cli.image_hz);
    }
    let options = run::SimOptions {
        robot,
        course,
        gait,
        start: cli.start,
        goals,
        duration_s: duration,
        control_hz: cli.rate,
        dt_s: cli.dt,
        model: if cli.model == "rapier" {
            hexapod_sim::ModelKind::Rapier
        } else {
            hexapod_sim::ModelKind::Thesis
        },
        step_length_m: cli.step,
        friction: if cli.friction == "viscous" {
            hexapod_sim::FrictionModel::Viscous
        } else {
            hexapod_sim::FrictionModel::StickSlip
        },
        progress: !cli.quiet,
        log: match &cli.log {
            Some(p) if p.as_os_str() == "none" => None,
            Some(p) => Some(p.clone()),
            None => Some(PathBuf::from("hexapod-sim.mcap")),
        },
        config,
        realtime: cli.realtime || live,
        rt: cli.rt,
        live,
        image_hz: cli.image_hz,
        world,
    };
    let summary = run::simulate(options)?;
    outln!("{summary}");
    if let Some(path) = &cli.summary {
        let text = serde_json::to_string_pretty(&summary)?;
        std::fs::write(path, text + "\n")
            .with_context(|| format!("{}: cannot write the summary", path.display()))?;
    }
    if !summary.finished {
        anyhow::bail!("{}", summary.outcome);
    }
    Ok(())
}

fn serial(cli: &Cli, robot: Robot, port: &str) -> Result<()> {
    let mut servos = match &cli.servos {
        Some(p) => hexapod_driver::ServoConfig::parse(&read(p)?, &p.display().to_string())?,
        None => hexapod_driver::Servos::default_servos(),
    };
    if let Some(b) = cli.baud {
        let mut c = servos.config.clone();
        c.baud = b;
        servos = hexapod_driver::Servos::new(c, "--baud")?;
    }
    let m = mission_inputs(cli)?;
    let (course, gait, goals) = (m.course, m.gait, m.goals);
    let source: Option<Box<dyn hexapod_driver::FrameSource>> = match (&cli.frames, &cli.camera) {
        (Some(dir), _) => Some(Box::new(hexapod_driver::DirectoryFrames::new(dir, 15.0)?)),
        (None, Some(cam)) => {
            let p = hexapod_driver::open_port(cam, 115_200, std::time::Duration::from_millis(5))?;
            Some(Box::new(hexapod_driver::SerialCamera::new(
                p,
                std::time::Duration::from_millis(500),
            )))
        }
        (None, None) => None,
    };
    let (teleop, teleop_ui) = if cli.teleop || cli.teleop_script.is_some() {
        let (feed, end) = teleop_feed(cli)?;
        (Some(feed), end.is_none())
    } else {
        (None, false)
    };
    let vision = source.map(|source| hardware::VisionSetup {
        source,
        course,
        start: cli.start,
        goals,
        step_length_m: cli.step,
    });
    let walk = match cli.walk.as_deref() {
        Some([v, phi, theta]) if [v, phi, theta].iter().all(|x| x.is_finite()) => {
            Some(hexapod_kinematics::GaitCommand {
                step_length: *v,
                direction: *phi,
                rotation: *theta,
            })
        }
        Some(w) => anyhow::bail!("--walk: expected three finite numbers V,PHI,THETA, found {w:?}"),
        None => None,
    };
    if let Some(d) = cli.duration
        && !(d.is_finite() && d > 0.0)
    {
        anyhow::bail!("--duration: expected a time > 0 s, found {d}");
    }
    let live = start_live(cli)?;
    if live && cli.log.is_none() {
        anyhow::bail!("--live with --serial serves the log's topics: give --log FILE.mcap");
    }
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flag = stop.clone();
    // A second Ctrl-C while standing down is ignored: the stand-down finishes.
    let _ = ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed));
    let summary = hardware::run_serial(
        hardware::SerialOptions {
            port: port.to_owned(),
            servos,
            robot,
            gait,
            walk,
            duration_s: cli.duration,
            reconnect_s: cli.reconnect,
            quiet: cli.quiet,
            vision,
            teleop,
            teleop_ui,
            rt: cli.rt,
            log: cli.log.clone().filter(|p| p.as_os_str() != "none"),
            live,
        },
        stop,
    )?;
    outln!("{summary}");
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    let (robot, cfg) = load(&cli.robot)?;
    if cli.sim {
        return sim(&cli, robot, &cfg);
    }
    if let Some(Command::Calibrate { out }) = &cli.command {
        let port = cli
            .serial
            .as_deref()
            .context("calibrate needs the board's port: hexapodd --serial PORT calibrate")?;
        let servos = match &cli.servos {
            Some(p) => hexapod_driver::ServoConfig::parse(&read(p)?, &p.display().to_string())?,
            None => hexapod_driver::Servos::default_servos(),
        };
        let stdin = std::io::stdin();
        calibrate::calibrate(port, servos, out, stdin.lock(), |m| outln!("{m}"))?;
        return Ok(());
    }
    if let Some(port) = &cli.serial {
        return serial(&cli, robot, port);
    }
    match cli.command.unwrap_or(Command::Pose) {
        Command::Pose => print_pose(&robot),
        Command::Config => {
            out!("{}", cfg.to_toml());
            Ok(())
        }
        Command::Urdf => {
            out!("{}", robot.to_urdf());
            Ok(())
        }
        Command::Replay { log } => {
            let r = replay::replay(&log)?;
            match r.divergence {
                None => {
                    outln!(
                        "{}: replayed {} ticks: every output matches",
                        log.display(),
                        r.ticks
                    );
                    Ok(())
                }
                Some((tick, what)) => anyhow::bail!(
                    "{}: the replay diverges at tick {tick} {what}",
                    log.display()
                ),
            }
        }
        Command::Calibrate { .. } => {
            anyhow::bail!("calibrate needs the board's port: hexapodd --serial PORT calibrate")
        }
        Command::Course {
            action:
                CourseAction::Generate {
                    seed,
                    size,
                    nodes,
                    out,
                },
        } => {
            let cfg = hexapod_nav::generator::GeneratorConfig {
                size_m: parse_size(&size)?,
                nodes,
                ..Default::default()
            };
            let course = hexapod_nav::generator::generate(seed, &cfg)?;
            let text = hexapod_nav::generator::to_toml(&course)?;
            match out {
                Some(p) => {
                    std::fs::write(&p, &text)
                        .with_context(|| format!("{}: cannot write", p.display()))?;
                    outln!(
                        "{}: {} nodes, {} edges",
                        p.display(),
                        course.nodes.len(),
                        course.edges.len()
                    );
                }
                None => out!("{text}"),
            }
            Ok(())
        }
        Command::Campaign {
            runs,
            seed,
            model,
            jobs,
            out,
            goals_per_run,
        } => {
            let spec = hexapodd::campaign::CampaignSpec::new(runs, seed, &model, goals_per_run)
                .map_err(|e| anyhow::anyhow!("--{e:#}"))?;
            let jobs =
                jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let s = hexapodd::campaign::campaign(&hexapodd::campaign::CampaignOptions {
                spec,
                jobs,
                out: out.clone(),
                progress: !cli.quiet && std::io::stderr().is_terminal(),
                robot_cfg: cfg.clone(),
                robot: robot.clone(),
            })?;
            outln!("{s}");
            outln!("rows: {}", out.join("runs.jsonl").display());
            if s.false_arrivals > 0 {
                anyhow::bail!("{} false arrivals in the campaign", s.false_arrivals);
            }
            Ok(())
        }
        Command::Plot { log, out, scale } => {
            let p = plot::plot(&log, &out, scale)?;
            outln!(
                "{}: {} × {} px, {} path points, {} estimated{}",
                out.display(),
                p.width,
                p.height,
                p.path_points,
                p.estimate_points,
                if p.course {
                    ""
                } else {
                    " (no course in the log)"
                }
            );
            Ok(())
        }
        Command::OptimizeGait {
            out,
            max_evals,
            walk_s,
            stride,
        } => {
            let gait = match &cli.gait {
                Some(p) => hexapod_gait::GaitConfig::parse(&read(p)?, &p.display().to_string())?,
                None => hexapod_gait::GaitConfig::default_gait(),
            };
            let walk = hexapod_sim::gait_optimization::WalkSpec {
                step_m: stride,
                walk_s,
                dt_s: cli.dt.unwrap_or(0.002),
                control_hz: cli.rate,
                ..hexapod_sim::gait_optimization::WalkSpec::default()
            };
            for (name, v) in [
                ("--walk-s", walk_s),
                ("--stride", stride),
                ("--dt", walk.dt_s),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    anyhow::bail!("{name}: expected a value > 0, found {v}");
                }
            }
            let o = optimize_gait::OptimizeOptions {
                robot: &robot,
                gait: &gait,
                walk,
                max_evals,
                progress: !cli.quiet,
            };
            let r = optimize_gait::run(&o, &out)?;
            outln!("{r}");
            outln!("wrote {}", out.display());
            if let Some(path) = &cli.summary {
                std::fs::write(path, serde_json::to_string_pretty(&r)? + "\n")
                    .with_context(|| format!("{}: cannot write the summary", path.display()))?;
            }
            Ok(())
        }
        Command::Vision {
            files,
            overlay,
            full_resolution,
            luminance,
        } => vision(&files, overlay.as_ref(), full_resolution, luminance),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hexapodd: {e:#}");
            ExitCode::FAILURE
        }
    }
}
