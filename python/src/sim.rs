//! `hexapod.sim`: open-loop gait walks on either dynamic model as time series, the full
//! autonomous mission (the same run as `hexapodd --sim`), and the simulated camera's view.

use std::path::PathBuf;

use hexapod_gait::DEFAULT_GAIT_TOML;
use hexapod_kinematics::{BodyPose, GaitCommand, ImageFrame};
use hexapod_nav::course::DEFAULT_COURSE_TOML;
use hexapod_sim::{Dynamics, FrictionModel, ModelKind, RenderOptions, Renderer};
use hexapodd::run;
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, finite, robot, robot_config};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(mission, m)?)?;
    m.add_function(wrap_pyfunction!(render, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_spec, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_row, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_finish, m)?)?;
    m.add_function(wrap_pyfunction!(campaign_failed_row, m)?)?;
    Ok(())
}

fn model_kind(name: &str) -> PyResult<ModelKind> {
    match name {
        "thesis" => Ok(ModelKind::Thesis),
        "rapier" => Ok(ModelKind::Rapier),
        other => Err(PyValueError::new_err(format!(
            "model: expected \"thesis\" or \"rapier\", found {other:?}"
        ))),
    }
}

fn friction(name: &str) -> PyResult<FrictionModel> {
    match name {
        "viscous" => Ok(FrictionModel::Viscous),
        "stick-slip" | "stick_slip" => Ok(FrictionModel::StickSlip),
        other => Err(PyValueError::new_err(format!(
            "friction: expected \"viscous\" or \"stick-slip\", found {other:?}"
        ))),
    }
}

/// Walk the gait under a constant command on a simulated robot (the thesis model or rapier)
/// for `duration` s from standing: the time series `t` (N), body `position` (N×3, m) and `rpy`
/// (N×3, rad), `joints` and `torques` (N×6×3), `foot_forces` (N×6×3, N, world frame),
/// `in_contact` (N×6) and `zmp_margin` (N, m; NaN with no support), one sample per control
/// period; and the robot's `mass`.
#[pyfunction]
#[pyo3(signature = (step_length, direction, rotation, duration, control_dt=0.02, sim_dt=None, friction_model="viscous", model="thesis"))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    step_length: f64,
    direction: f64,
    rotation: f64,
    duration: f64,
    control_dt: f64,
    sim_dt: Option<f64>,
    friction_model: &str,
    model: &str,
) -> PyResult<Bound<'py, PyDict>> {
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "duration: expected a time ≥ 0 s, found {duration}"
        )));
    }
    finite("control_dt", control_dt, true)?;
    if let Some(dt) = sim_dt {
        finite("sim_dt", dt, true)?;
    }
    let kind = model_kind(model)?;
    let fm = friction(friction_model)?;
    let robot = robot(None)?;
    let cfg = hexapod_gait::GaitConfig::default_gait();
    let cmd = GaitCommand {
        step_length,
        direction,
        rotation,
    };
    let n = (duration / control_dt).round() as usize;
    let result = py.detach(|| -> anyhow::Result<_> {
        let mut gait = hexapod_gait::Generator::new(&robot, &cfg)?;
        let q0 = gait.output().joints;
        let mut model = run::build_model(&robot, kind, sim_dt, fm, &[], robot.standing_pose(), q0)?;
        let sub = (control_dt / model.dt_s()).round().max(1.0) as usize;
        if (sub as f64 * model.dt_s() - control_dt).abs() > 1e-9 * control_dt {
            anyhow::bail!(
                "control_dt {control_dt} s is not a whole number of simulator steps of {} s",
                model.dt_s()
            );
        }
        let mut t = Array1::zeros(n);
        let mut position = Array2::zeros((n, 3));
        let mut rpy = Array2::zeros((n, 3));
        let mut joints = Array3::zeros((n, 6, 3));
        let mut torques = Array3::zeros((n, 6, 3));
        let mut forces = Array3::zeros((n, 6, 3));
        let mut contact = Array2::from_elem((n, 6), false);
        let mut margin = Array1::from_elem(n, f64::NAN);
        for k in 0..n {
            let q = gait.step(&cmd, control_dt)?.joints;
            for _ in 0..sub {
                model.step(&q)?;
            }
            let s = model.state();
            t[k] = s.time_s;
            for j in 0..3 {
                position[(k, j)] = s.position[j];
            }
            rpy[(k, 0)] = s.pose().roll;
            rpy[(k, 1)] = s.pose().pitch;
            rpy[(k, 2)] = s.pose().yaw;
            for l in 0..6 {
                for j in 0..3 {
                    joints[(k, l, j)] = s.joint_angles[l][j];
                    torques[(k, l, j)] = s.joint_torques[l][j];
                    forces[(k, l, j)] = s.foot_forces[l][j];
                }
                contact[(k, l)] = s.in_contact[l];
            }
            if let Some(m) = s.stability_margin() {
                margin[k] = m;
            }
        }
        Ok((t, position, rpy, joints, torques, forces, contact, margin))
    });
    let (t, position, rpy, joints, torques, forces, contact, margin) = result.map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("t", t.into_pyarray(py))?;
    d.set_item("position", position.into_pyarray(py))?;
    d.set_item("rpy", rpy.into_pyarray(py))?;
    d.set_item("joints", joints.into_pyarray(py))?;
    d.set_item("torques", torques.into_pyarray(py))?;
    d.set_item("foot_forces", forces.into_pyarray(py))?;
    d.set_item("in_contact", contact.into_pyarray(py))?;
    d.set_item("zmp_margin", margin.into_pyarray(py))?;
    d.set_item("mass", robot.total_mass())?;
    Ok(d)
}

/// The autonomous mission in simulation, exactly as `hexapodd --sim` runs it: camera, vision,
/// floor projection, mission layers, line tracking and gait on the simulated robot, logged to
/// `log_path` (MCAP). Goals are node ids or edge names (default the seed's [8, 15, 11, 16]);
/// texts of course, robot and gait files replace the embedded defaults. Returns the summary
/// as JSON text (the wrapper decodes it and reads the log).
#[pyfunction]
#[pyo3(signature = (log_path, goals=None, start=0, duration=1200.0, course_toml=None, robot_toml=None, gait_toml=None, model="thesis", sim_dt=None, friction_model="viscous", step_length=0.05, control_hz=50.0, image_hz=2.0))]
#[allow(clippy::too_many_arguments)]
fn mission(
    py: Python<'_>,
    log_path: PathBuf,
    goals: Option<Vec<String>>,
    start: u32,
    duration: f64,
    course_toml: Option<&str>,
    robot_toml: Option<&str>,
    gait_toml: Option<&str>,
    model: &str,
    sim_dt: Option<f64>,
    friction_model: &str,
    step_length: f64,
    control_hz: f64,
    image_hz: f64,
) -> PyResult<String> {
    finite("duration", duration, true)?;
    if !(image_hz.is_finite() && image_hz >= 0.0) {
        return Err(PyValueError::new_err(format!(
            "image_hz: expected a rate ≥ 0 Hz, found {image_hz}"
        )));
    }
    finite("step_length", step_length, true)?;
    finite("control_hz", control_hz, true)?;
    if let Some(dt) = sim_dt {
        finite("sim_dt", dt, true)?;
    }
    let robot_cfg = robot_config(robot_toml)?;
    let robot = robot(robot_toml)?;
    let course_text = course_toml.unwrap_or(DEFAULT_COURSE_TOML).to_owned();
    let gait_text = gait_toml.unwrap_or(DEFAULT_GAIT_TOML).to_owned();
    let course = hexapod_nav::Course::parse(&course_text, "course").map_err(err)?;
    let gait = hexapod_gait::GaitConfig::parse(&gait_text, "gait").map_err(err)?;
    let goal_names = goals.unwrap_or_else(|| ["8", "15", "11", "16"].map(String::from).to_vec());
    let options = run::SimOptions {
        robot,
        course,
        gait,
        start,
        goals: goal_names.iter().map(|g| run::parse_goal(g)).collect(),
        duration_s: duration,
        control_hz,
        dt_s: sim_dt,
        model: model_kind(model)?,
        step_length_m: step_length,
        friction: friction(friction_model)?,
        progress: false,
        log: Some(log_path),
        config: hexapodd::log::RunConfig {
            robot_toml: robot_cfg.to_toml(),
            course_toml: course_text,
            gait_toml: gait_text,
            start,
            goals: goal_names,
            step_length_m: step_length,
            control_hz,
            world: None,
        },
        realtime: false,
        rt: false,
        live: false,
        image_hz,
        world: None,
    };
    let summary = py.detach(|| run::simulate(options)).map_err(err)?;
    serde_json::to_string(&summary).map_err(err)
}

/// The simulated camera's frame (H×W×3 uint8 RGB, 176×143) with the body at (x, y) m and yaw
/// rad on the course (the seed's by default), standing at its height; `realistic` adds the
/// lens blur, noise and floor texture the mission sees; `frame_index` picks the noise.
#[pyfunction]
#[pyo3(signature = (x, y, yaw, course_toml=None, realistic=true, frame_index=0))]
fn render<'py>(
    py: Python<'py>,
    x: f64,
    y: f64,
    yaw: f64,
    course_toml: Option<&str>,
    realistic: bool,
    frame_index: u64,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    finite("x", x, false)?;
    finite("y", y, false)?;
    finite("yaw", yaw, false)?;
    let course = match course_toml {
        Some(t) => hexapod_nav::Course::parse(t, "course").map_err(err)?,
        None => hexapod_nav::Course::seed(),
    };
    let r = robot(None)?;
    let cam = run::sim_camera().map_err(err)?;
    let options = if realistic {
        RenderOptions::realistic()
    } else {
        RenderOptions::default()
    };
    let mut renderer = Renderer::new(cam, options);
    let mut pose = BodyPose::level_at(x, y, r.standing_height);
    pose.yaw = yaw;
    let mut frame = ImageFrame::default();
    py.detach(|| renderer.render(&course, &pose, 0.0, frame_index, &mut frame));
    let (w, h) = (frame.width as usize, frame.height as usize);
    Array3::from_shape_vec((h, w, 3), frame.rgb)
        .map_err(err)
        .map(|a| a.into_pyarray(py))
}

fn spec_of(text: &str) -> PyResult<hexapodd::campaign::CampaignSpec> {
    serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("campaign spec: {e}")))
}

/// A campaign's parameters as `hexapodd campaign` writes them to `campaign.json` (JSON text).
#[pyfunction]
#[pyo3(signature = (runs, seed, model="thesis", goals_per_run=3))]
fn campaign_spec(runs: usize, seed: u64, model: &str, goals_per_run: usize) -> PyResult<String> {
    let spec = hexapodd::campaign::CampaignSpec::new(runs, seed, model, goals_per_run)
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    serde_json::to_string_pretty(&spec).map_err(err)
}

/// Run `index` of the campaign `spec` (JSON text of `campaign_spec`): its generated course
/// written into `out_dir/courses`, the mission simulated on its randomized robot and judged by
/// the ground truth. Returns the row, as `hexapodd campaign` writes it to `runs.jsonl` (JSON
/// text). Releases the GIL while it runs.
#[pyfunction]
fn campaign_row(py: Python<'_>, spec: &str, index: usize, out_dir: PathBuf) -> PyResult<String> {
    let spec = spec_of(spec)?;
    if index >= spec.runs {
        return Err(PyValueError::new_err(format!(
            "index: expected a run below {}, found {index}",
            spec.runs
        )));
    }
    let robot = hexapod_kinematics::Robot::seed();
    let cfg = hexapod_kinematics::RobotConfig::default_robot();
    let row = py
        .detach(|| {
            hexapodd::campaign::write_course(&spec, index, &out_dir)?;
            hexapodd::campaign::run_one(&spec, index, &robot, &cfg, &out_dir)
        })
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    serde_json::to_string(&row).map_err(err)
}

/// The summary of `out_dir/runs.jsonl`, written to `summary.json` with the chart
/// `success.png`, as `hexapodd campaign` does. Returns it (JSON text).
#[pyfunction]
fn campaign_finish(spec: &str, out_dir: PathBuf, wall_time_s: f64) -> PyResult<String> {
    let spec = spec_of(spec)?;
    let s = hexapodd::campaign::finish(&spec, &out_dir, wall_time_s)
        .map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    serde_json::to_string(&s).map_err(err)
}

/// The row of run `index` of the campaign `spec` when it could not be run at all (its worker
/// died twice): the run's draw (model, seeds, goals, world) and the command that reproduces it,
/// with the failure `panicked` and `outcome` (JSON text, as `runs.jsonl` holds rows).
#[pyfunction]
fn campaign_failed_row(
    spec: &str,
    index: usize,
    out_dir: PathBuf,
    outcome: &str,
) -> PyResult<String> {
    use hexapodd::campaign::{Failure, Row, RunSpec};
    let spec = spec_of(spec)?;
    if index >= spec.runs {
        return Err(PyValueError::new_err(format!(
            "index: expected a run below {}, found {index}",
            spec.runs
        )));
    }
    let (r, course, _) =
        RunSpec::new(&spec, index).map_err(|e| PyValueError::new_err(format!("{e:#}")))?;
    let command = hexapodd::campaign::reproduce_command(&spec, &r, &course, &out_dir);
    let row = Row {
        index,
        model: r.model,
        course_seed: r.course_seed,
        world_seed: r.world_seed,
        goals: r.goals.clone(),
        success: false,
        failure: Failure::Panicked,
        goals_claimed: 0,
        goals_reached: 0,
        false_arrivals: 0,
        outcome: outcome.to_owned(),
        sim_time_s: 0.0,
        distance_m: 0.0,
        zmp_margin_min_m: 0.0,
        wrong_edge_s: 0.0,
        odometry_scale: 1.0,
        world: hexapod_sim::WorldDraw::draw(r.world_seed, &hexapod_sim::WorldRanges::default()),
        command,
        wall_time_s: 0.0,
        profile: Default::default(),
    };
    serde_json::to_string(&row).map_err(err)
}
