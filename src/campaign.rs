//! `hexapodd campaign`: many independent simulated missions on generated courses and
//! randomized robots, each judged by the ground truth.
//!
//! A run is a pure function of (course seed, world seed, goals, model), all drawn from the
//! campaign's seed and the run's index ([`RunSpec::new`]), so a campaign's rows do not depend
//! on how many run at a time, and any one row's `command` reproduces it alone. The output
//! directory holds `campaign.json` (the parameters), `runs.jsonl` (a row per run, in the order
//! they finished), `summary.json`, `success.png`, and `courses/` (the generated course files
//! the commands name). A directory that holds another campaign is refused; one that holds
//! this campaign's partial rows is resumed.

use std::collections::BTreeMap;
use std::fs::OpenOptions;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::mpsc;

use anyhow::{Context, Result, bail};
use hexapod_gait::GaitConfig;
use hexapod_kinematics::{Robot, RobotConfig};
use hexapod_nav::Course;
use hexapod_nav::generator::{self, GeneratorConfig};
use hexapod_sim::{ModelKind, WorldDraw, WorldRanges};
use serde::{Deserialize, Serialize};

use crate::log::RunConfig;
use crate::run::{self, SimOptions};

/// Goals per run.
pub const GOALS_PER_RUN: usize = 3;
/// Simulated time allowed per goal, s (a generated course's routes are up to some 12 m, walked
/// at about 0.08 m/s).
pub const TIME_PER_GOAL_S: f64 = 200.0;

/// What a campaign is: everything its rows depend on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignSpec {
    pub runs: usize,
    pub seed: u64,
    /// `thesis`, `rapier` or `both` (then runs alternate, even indices thesis).
    pub model: String,
    pub course: GeneratorConfig,
    pub goals_per_run: usize,
    pub time_per_goal_s: f64,
    pub version: String,
}

impl CampaignSpec {
    /// A campaign of `runs` on generated courses of the default size, `goals_per_run` goals
    /// each, on `model` (`thesis`, `rapier` or `both`).
    pub fn new(runs: usize, seed: u64, model: &str, goals_per_run: usize) -> Result<CampaignSpec> {
        if !matches!(model, "thesis" | "rapier" | "both") {
            bail!("model: expected thesis, rapier or both, found `{model}`");
        }
        if runs == 0 {
            bail!("runs: expected at least one run");
        }
        Ok(CampaignSpec {
            runs,
            seed,
            model: model.to_owned(),
            course: GeneratorConfig::default(),
            goals_per_run,
            time_per_goal_s: TIME_PER_GOAL_S,
            version: env!("CARGO_PKG_VERSION").to_owned(),
        })
    }
}

/// Write run `index`'s course file into `dir/courses` (the file its row's command names).
pub fn write_course(spec: &CampaignSpec, index: usize, dir: &Path) -> Result<()> {
    let (r, _, text) = RunSpec::new(spec, index)?;
    let courses = dir.join("courses");
    std::fs::create_dir_all(&courses)
        .with_context(|| format!("{}: cannot create", courses.display()))?;
    let p = courses.join(format!("course-{}.toml", r.course_seed));
    std::fs::write(&p, text).with_context(|| format!("{}: cannot write", p.display()))
}

/// The summary of the rows in `dir/runs.jsonl` (the last row of an index counts), written to
/// `summary.json` and drawn in `success.png`.
pub fn finish(spec: &CampaignSpec, dir: &Path, wall_time_s: f64) -> Result<CampaignSummary> {
    let rows_path = dir.join("runs.jsonl");
    let text = std::fs::read_to_string(&rows_path)
        .with_context(|| format!("{}: cannot read", rows_path.display()))?;
    let mut rows: BTreeMap<usize, Row> = BTreeMap::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let r: Row = serde_json::from_str(line)
            .with_context(|| format!("{}:{}: not a campaign row", rows_path.display(), n + 1))?;
        rows.insert(r.index, r);
    }
    let rows: Vec<Row> = rows.into_values().collect();
    let summary = summarize(spec, &rows, wall_time_s);
    let sp = dir.join("summary.json");
    std::fs::write(&sp, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("{}: cannot write", sp.display()))?;
    chart(&summary, &dir.join("success.png"))?;
    Ok(summary)
}

/// One run, drawn from the campaign's seed and its index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    pub index: usize,
    pub model: ModelKind,
    pub course_seed: u64,
    pub world_seed: u64,
    pub goals: Vec<u32>,
}

/// SplitMix64's output function: independent-looking seeds from (seed, index, stream).
fn mix(seed: u64, index: u64, stream: u64) -> u64 {
    let mut z = seed
        .wrapping_add(index.wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add(stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (z ^ (z >> 31)) >> 1
}

impl RunSpec {
    /// Run `index` of campaign `spec`; its course as generated.
    pub fn new(spec: &CampaignSpec, index: usize) -> Result<(RunSpec, Course, String)> {
        let model = match spec.model.as_str() {
            "thesis" => ModelKind::Thesis,
            "rapier" => ModelKind::Rapier,
            _ if index.is_multiple_of(2) => ModelKind::Thesis,
            _ => ModelKind::Rapier,
        };
        let course_seed = mix(spec.seed, index as u64, 1);
        let world_seed = mix(spec.seed, index as u64, 2);
        let cfg = generator::generate(course_seed, &spec.course)?;
        let text = generator::to_toml(&cfg)?;
        let course = Course::parse(&text, "<generated>")?;
        let goals = generator::goals(&course, mix(spec.seed, index as u64, 3), spec.goals_per_run);
        Ok((
            RunSpec {
                index,
                model,
                course_seed,
                world_seed,
                goals,
            },
            course,
            text,
        ))
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Failure {
    /// Every goal truly reached.
    None,
    /// The mission claimed a goal the robot was not at (caught by the judge).
    FalseArrival,
    /// The robot took another branch than the one it believed and ended elsewhere.
    WrongBranch,
    /// The line was lost and not found again.
    LostLine,
    /// The mission said it could not tell where it was, and stopped.
    Lost,
    /// The body tipped (the ZMP outside the support polygon for a second or more).
    Tipped,
    /// The time ran out.
    TimedOut,
    /// The mission stopped for another reason (a bound reached, no route).
    Stopped,
    /// The simulation diverged.
    Diverged,
    /// The run panicked (a bug; the campaign goes on).
    Panicked,
}

impl Failure {
    pub const ALL: [Failure; 10] = [
        Failure::None,
        Failure::FalseArrival,
        Failure::WrongBranch,
        Failure::LostLine,
        Failure::Lost,
        Failure::Tipped,
        Failure::TimedOut,
        Failure::Stopped,
        Failure::Diverged,
        Failure::Panicked,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Failure::None => "none",
            Failure::FalseArrival => "false_arrival",
            Failure::WrongBranch => "wrong_branch",
            Failure::LostLine => "lost_line",
            Failure::Lost => "lost",
            Failure::Tipped => "tipped",
            Failure::TimedOut => "timed_out",
            Failure::Stopped => "stopped",
            Failure::Diverged => "diverged",
            Failure::Panicked => "panicked",
        }
    }

    /// The chart's colour for this kind.
    fn rgb(self) -> [u8; 3] {
        match self {
            Failure::None => [60, 170, 80],
            Failure::FalseArrival => [200, 40, 40],
            Failure::WrongBranch => [240, 150, 30],
            Failure::LostLine => [150, 90, 200],
            Failure::Lost => [90, 140, 230],
            Failure::Tipped => [120, 70, 40],
            Failure::TimedOut => [160, 160, 160],
            Failure::Stopped => [230, 210, 60],
            Failure::Diverged => [20, 20, 20],
            Failure::Panicked => [240, 80, 200],
        }
    }
}

/// One row of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    pub index: usize,
    pub model: ModelKind,
    pub course_seed: u64,
    pub world_seed: u64,
    pub goals: Vec<u32>,
    pub success: bool,
    pub failure: Failure,
    pub goals_claimed: usize,
    pub goals_reached: usize,
    pub false_arrivals: usize,
    pub outcome: String,
    pub sim_time_s: f64,
    pub distance_m: f64,
    pub zmp_margin_min_m: f64,
    pub wrong_edge_s: f64,
    pub odometry_scale: f64,
    pub world: WorldDraw,
    /// The command that reproduces the run alone (from the campaign directory's parent).
    pub command: String,
    /// Wall-clock time of the run, s (not part of the result: it varies with the machine).
    pub wall_time_s: f64,
    /// Where that time went (nor is this).
    #[serde(default)]
    pub profile: run::Profile,
}

impl Row {
    /// The row without what depends on the machine (wall time): what two runs of the same
    /// campaign must agree on bit for bit.
    pub fn result(&self) -> Row {
        Row {
            wall_time_s: 0.0,
            profile: run::Profile::default(),
            ..self.clone()
        }
    }
}

/// Options of a campaign.
pub struct CampaignOptions {
    pub spec: CampaignSpec,
    pub jobs: usize,
    pub out: PathBuf,
    pub progress: bool,
    pub robot_cfg: RobotConfig,
    pub robot: Robot,
}

/// The command that reproduces run `r` of `spec` alone, its course at `dir/courses/`.
pub fn reproduce_command(spec: &CampaignSpec, r: &RunSpec, course: &Course, dir: &Path) -> String {
    let start = course
        .nodes
        .iter()
        .find(|n| n.kind == hexapod_nav::NodeKind::Start)
        .map_or(0, |n| n.id);
    let model_name = match r.model {
        ModelKind::Thesis => "thesis",
        ModelKind::Rapier => "rapier",
    };
    let goals: Vec<String> = r.goals.iter().map(|g| g.to_string()).collect();
    let duration = spec.time_per_goal_s * r.goals.len().max(1) as f64;
    let course_file = dir
        .join("courses")
        .join(format!("course-{}.toml", r.course_seed));
    format!(
        "hexapodd --sim --course {} --start {start} --goals {} --model {model_name} --world-seed {} --duration {duration} --log none",
        course_file.display(),
        goals.join(","),
        r.world_seed
    )
}

/// One run, judged. Never panics outward: a panic is that run's failure.
pub fn run_one(
    spec: &CampaignSpec,
    index: usize,
    robot: &Robot,
    robot_cfg: &RobotConfig,
    dir: &Path,
) -> Result<Row> {
    let (r, course, course_text) = RunSpec::new(spec, index)?;
    let world = WorldDraw::draw(r.world_seed, &WorldRanges::default());
    let goal_names: Vec<String> = r.goals.iter().map(|g| g.to_string()).collect();
    let start = course
        .nodes
        .iter()
        .find(|n| n.kind == hexapod_nav::NodeKind::Start)
        .map_or(0, |n| n.id);
    let duration = spec.time_per_goal_s * r.goals.len().max(1) as f64;
    let command = reproduce_command(spec, &r, &course, dir);
    let opts = SimOptions {
        robot: robot.clone(),
        course,
        gait: GaitConfig::default_gait(),
        start,
        goals: r
            .goals
            .iter()
            .map(|g| hexapod_nav::Goal::Node(*g))
            .collect(),
        duration_s: duration,
        control_hz: 50.0,
        dt_s: None,
        model: r.model,
        step_length_m: 0.05,
        friction: world.friction,
        progress: false,
        log: None,
        config: RunConfig {
            robot_toml: robot_cfg.to_toml(),
            course_toml: course_text,
            gait_toml: hexapod_gait::DEFAULT_GAIT_TOML.to_owned(),
            start,
            goals: goal_names,
            step_length_m: 0.05,
            control_hz: 50.0,
            world: serde_json::to_value(world).ok(),
        },
        realtime: false,
        rt: false,
        live: false,
        image_hz: 0.0,
        world: Some(world),
    };
    let wall = std::time::Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run::simulate(opts)));
    let base = |failure: Failure, outcome: String| Row {
        index,
        model: r.model,
        course_seed: r.course_seed,
        world_seed: r.world_seed,
        goals: r.goals.clone(),
        success: failure == Failure::None,
        failure,
        goals_claimed: 0,
        goals_reached: 0,
        false_arrivals: 0,
        outcome,
        sim_time_s: 0.0,
        distance_m: 0.0,
        zmp_margin_min_m: 0.0,
        wrong_edge_s: 0.0,
        odometry_scale: 1.0,
        world,
        command: command.clone(),
        wall_time_s: wall.elapsed().as_secs_f64(),
        profile: run::Profile::default(),
    };
    Ok(match result {
        Err(panic) => {
            let what = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "a panic".into());
            base(Failure::Panicked, format!("panicked: {what}"))
        }
        Ok(Err(e)) => {
            let text = format!("{e:#}");
            let kind = if text.contains("diverged") {
                Failure::Diverged
            } else {
                Failure::Stopped
            };
            base(kind, text)
        }
        Ok(Ok(s)) => {
            let failure = if s.finished {
                Failure::None
            } else if s.false_arrivals > 0 {
                Failure::FalseArrival
            } else if s.zmp_negative_longest_s >= 1.0 {
                Failure::Tipped
            } else if s.wrong_edge_s >= 2.0 {
                Failure::WrongBranch
            } else {
                match s.mission_end.as_str() {
                    "lost" => Failure::Lost,
                    "time_limit" => Failure::TimedOut,
                    _ if s.outcome.contains("line was lost") => Failure::LostLine,
                    _ => Failure::Stopped,
                }
            };
            Row {
                goals_claimed: s.goals_claimed,
                goals_reached: s.goals_reached,
                false_arrivals: s.false_arrivals,
                sim_time_s: s.sim_time_s,
                distance_m: s.distance_m,
                zmp_margin_min_m: s.zmp_margin_min_m,
                wrong_edge_s: s.wrong_edge_s,
                odometry_scale: s.odometry_scale,
                profile: s.profile,
                ..base(failure, s.outcome.clone())
            }
        }
    })
}

/// The campaign's summary.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignSummary {
    pub runs: usize,
    pub seed: u64,
    /// Per model: runs, successes, the success rate, and the count of each failure kind.
    pub by_model: BTreeMap<String, ModelSummary>,
    pub false_arrivals: usize,
    pub wall_time_s: f64,
    pub sim_time_s: f64,
    /// Seed-length missions (554 s simulated) per core-hour, from the runs' own wall times.
    pub seed_missions_per_core_hour: f64,
}

#[derive(Debug, Clone, Default, Serialize)]
pub struct ModelSummary {
    pub runs: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub failures: BTreeMap<String, usize>,
    /// Where the runs' wall time went, summed over them, s (dynamics, rendering, vision, the
    /// controller, logging, the rest).
    pub profile_s: run::Profile,
    /// The runs' wall time, s (a core each).
    pub wall_time_s: f64,
}

/// Summarize rows (in any order).
pub fn summarize(spec: &CampaignSpec, rows: &[Row], wall_time_s: f64) -> CampaignSummary {
    let mut by_model: BTreeMap<String, ModelSummary> = BTreeMap::new();
    for r in rows {
        let m = by_model
            .entry(format!("{:?}", r.model).to_lowercase())
            .or_default();
        m.runs += 1;
        m.successes += r.success as usize;
        m.profile_s = m.profile_s.add(&r.profile);
        m.wall_time_s += r.wall_time_s;
        *m.failures.entry(r.failure.name().to_owned()).or_default() += 1;
    }
    for m in by_model.values_mut() {
        m.success_rate = m.successes as f64 / m.runs.max(1) as f64;
    }
    let sim: f64 = rows.iter().map(|r| r.sim_time_s).sum();
    let cpu: f64 = rows.iter().map(|r| r.wall_time_s).sum();
    CampaignSummary {
        runs: rows.len(),
        seed: spec.seed,
        by_model,
        false_arrivals: rows.iter().map(|r| r.false_arrivals).sum(),
        wall_time_s,
        sim_time_s: sim,
        seed_missions_per_core_hour: if cpu > 0.0 {
            3600.0 * sim / 554.0 / cpu
        } else {
            0.0
        },
    }
}

impl std::fmt::Display for CampaignSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "campaign seed {}: {} runs", self.seed, self.runs)?;
        for (model, m) in &self.by_model {
            let fails: Vec<String> = m
                .failures
                .iter()
                .filter(|(k, _)| k.as_str() != "none")
                .map(|(k, v)| format!("{k} {v}"))
                .collect();
            writeln!(
                f,
                "  {model}: {}/{} truly reached every goal ({:.1} %){}{}",
                m.successes,
                m.runs,
                100.0 * m.success_rate,
                if fails.is_empty() { "" } else { "; failures: " },
                fails.join(", ")
            )?;
            if m.profile_s.total_s() > 0.0 {
                writeln!(f, "    time: {}", m.profile_s)?;
            }
        }
        write!(
            f,
            "false arrivals {}; {:.0} s simulated in {:.1} s wall; {:.0} seed-length missions per core-hour",
            self.false_arrivals,
            self.sim_time_s,
            self.wall_time_s,
            self.seed_missions_per_core_hour
        )
    }
}

/// Run a campaign into `o.out`; returns its summary.
pub fn campaign(o: &CampaignOptions) -> Result<CampaignSummary> {
    let dir = &o.out;
    let spec_path = dir.join("campaign.json");
    let rows_path = dir.join("runs.jsonl");
    let mut done: BTreeMap<usize, Row> = BTreeMap::new();
    if spec_path.exists() {
        let text = std::fs::read_to_string(&spec_path)
            .with_context(|| format!("{}: cannot read", spec_path.display()))?;
        let old: CampaignSpec = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a campaign's parameters", spec_path.display()))?;
        if old != o.spec {
            bail!(
                "{}: holds another campaign (seed {}, {} runs, model {}); give another --out or remove it",
                dir.display(),
                old.seed,
                old.runs,
                old.model
            );
        }
        if rows_path.exists() {
            let text = std::fs::read_to_string(&rows_path)
                .with_context(|| format!("{}: cannot read", rows_path.display()))?;
            for (n, line) in text.lines().enumerate() {
                // A row cut short by an interrupted campaign is run again.
                if let Ok(r) = serde_json::from_str::<Row>(line) {
                    done.insert(r.index, r);
                } else if !line.trim().is_empty() && n + 1 < text.lines().count() {
                    bail!("{}:{}: not a campaign row", rows_path.display(), n + 1);
                }
            }
        }
    } else if dir.exists() && std::fs::read_dir(dir).is_ok_and(|mut d| d.next().is_some()) {
        bail!(
            "{}: exists and is not a campaign directory; give an empty or new --out",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir.join("courses"))
        .with_context(|| format!("{}: cannot create", dir.display()))?;
    std::fs::write(&spec_path, serde_json::to_string_pretty(&o.spec)? + "\n")
        .with_context(|| format!("{}: cannot write", spec_path.display()))?;
    // Rewrite the kept rows (drops a line cut short), then append.
    {
        let mut f = std::fs::File::create(&rows_path)
            .with_context(|| format!("{}: cannot write", rows_path.display()))?;
        for r in done.values() {
            writeln!(f, "{}", serde_json::to_string(r)?)?;
        }
    }
    let todo: Vec<usize> = (0..o.spec.runs).filter(|i| !done.contains_key(i)).collect();
    // The course files the rows' commands name.
    for &i in &todo {
        let (r, _, text) = RunSpec::new(&o.spec, i)?;
        let p = dir
            .join("courses")
            .join(format!("course-{}.toml", r.course_seed));
        std::fs::write(&p, text).with_context(|| format!("{}: cannot write", p.display()))?;
    }
    let bar = if o.progress {
        indicatif::ProgressBar::new(o.spec.runs as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} runs  {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_position(done.len() as u64);
    if !done.is_empty() {
        eprintln!(
            "resuming: {} of {} runs already in {}",
            done.len(),
            o.spec.runs,
            rows_path.display()
        );
    }
    let wall = std::time::Instant::now();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(o.jobs.max(1))
        .build()
        .context("the campaign's worker threads")?;
    let (tx, rx) = mpsc::channel::<Result<Row>>();
    let mut rows_file = OpenOptions::new()
        .append(true)
        .open(&rows_path)
        .with_context(|| format!("{}: cannot append", rows_path.display()))?;
    let mut first_error = None;
    pool.in_place_scope(|scope| {
        for &i in &todo {
            let tx = tx.clone();
            let (spec, robot, cfg, dir) = (&o.spec, &o.robot, &o.robot_cfg, dir.as_path());
            scope.spawn(move |_| {
                let _ = tx.send(run_one(spec, i, robot, cfg, dir));
            });
        }
        drop(tx);
        let (mut ok, mut n) = (done.values().filter(|r| r.success).count(), done.len());
        for r in rx {
            match r {
                Ok(row) => {
                    n += 1;
                    ok += row.success as usize;
                    if let Err(e) = serde_json::to_string(&row)
                        .map_err(anyhow::Error::from)
                        .and_then(|t| writeln!(rows_file, "{t}").map_err(Into::into))
                    {
                        first_error.get_or_insert(e);
                    }
                    bar.set_message(format!(
                        "{ok}/{n} truly reached every goal; last: run {} {}",
                        row.index,
                        row.failure.name()
                    ));
                    done.insert(row.index, row);
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
            bar.inc(1);
        }
    });
    bar.finish_and_clear();
    if let Some(e) = first_error {
        return Err(e.context("the campaign"));
    }
    drop(done);
    drop(rows_file);
    let summary = finish(&o.spec, dir, wall.elapsed().as_secs_f64())?;
    Ok(summary)
}

/// `success.png`: a bar per model, its height the runs, stacked by failure kind (green: every
/// goal truly reached), with a legend of the kinds present.
pub fn chart(s: &CampaignSummary, path: &Path) -> Result<()> {
    let (w, h) = (120 + 140 * s.by_model.len() as u32, 360u32);
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    let max = s
        .by_model
        .values()
        .map(|m| m.runs)
        .max()
        .unwrap_or(1)
        .max(1);
    let (top, bottom) = (20u32, h - 40);
    let fill = |img: &mut image::RgbImage, x0: u32, y0: u32, x1: u32, y1: u32, c: [u8; 3]| {
        for y in y0..y1.min(h) {
            for x in x0..x1.min(w) {
                img.put_pixel(x, y, image::Rgb(c));
            }
        }
    };
    for (k, m) in s.by_model.values().enumerate() {
        let x0 = 40 + 140 * k as u32;
        let mut y = bottom;
        for f in Failure::ALL {
            let n = m.failures.get(f.name()).copied().unwrap_or(0);
            let px = ((bottom - top) as f64 * n as f64 / max as f64).round() as u32;
            fill(&mut img, x0, y.saturating_sub(px), x0 + 80, y, f.rgb());
            y = y.saturating_sub(px);
        }
        // The axis under the bar.
        fill(&mut img, x0 - 10, bottom, x0 + 90, bottom + 2, [0, 0, 0]);
    }
    // Legend: a swatch per failure kind present, top to bottom in the order of Failure::ALL.
    let mut y = top;
    for f in Failure::ALL {
        if s.by_model
            .values()
            .any(|m| m.failures.contains_key(f.name()))
        {
            fill(&mut img, w - 60, y, w - 40, y + 14, f.rgb());
            y += 20;
        }
    }
    img.save(path)
        .with_context(|| format!("{}: cannot write the chart", path.display()))?;
    Ok(())
}
