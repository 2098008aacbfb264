//! `hexapod.gait`: the generator over a time vector, AEP/PEP and the constraint solver, the
//! swing profile, and the seed's trajectory optimization with its cost breakdown.

use hexapod_gait::{GaitConfig, Generator, Solver, SwingProfile, constraints::extremes};
use hexapod_kinematics::GaitCommand;
use hexapod_sim::ModelKind;
use hexapod_sim::gait_optimization::{self as opt, Bounds, Candidate, Floor, Reference, WalkSpec};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, finite, robot, rows};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(follow, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(profile, m)?)?;
    m.add_function(wrap_pyfunction!(measure_profile, m)?)?;
    m.add_function(wrap_pyfunction!(optimize, m)?)?;
    m.add_function(wrap_pyfunction!(default_gait_toml, m)?)?;
    m.add_function(wrap_pyfunction!(search_floors, m)?)?;
    m.add_function(wrap_pyfunction!(search_reference, m)?)?;
    m.add_function(wrap_pyfunction!(search_evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(search_refine, m)?)?;
    Ok(())
}

fn gait_config(toml: Option<&str>) -> PyResult<GaitConfig> {
    match toml {
        Some(t) => GaitConfig::parse(t, "gait").map_err(err),
        None => Ok(GaitConfig::default_gait()),
    }
}

/// Run the gait generator from standing through a command per control tick (N×3: v m per
/// step, φ rad, θ rad per step) at `dt` s: time (N), foot targets (N×6×3, body frame, m),
/// joint targets (N×6×3, rad), swinging flags (N×6), the phase in the cycle (N), the granted
/// commands (N×3) and whether each was limited (N).
#[pyfunction]
#[pyo3(signature = (commands, dt=0.02, gait_toml=None, robot_toml=None))]
fn follow<'py>(
    py: Python<'py>,
    commands: PyReadonlyArray2<'py, f64>,
    dt: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    finite("dt", dt, true)?;
    let cmds = rows::<3>(&commands, "commands")?;
    let n = cmds.len();
    let result = py.detach(|| -> Result<_, String> {
        let mut g = Generator::new(&r, &cfg).map_err(|e| e.to_string())?;
        let mut t = Array1::zeros(n);
        let mut feet = Array3::zeros((n, 6, 3));
        let mut joints = Array3::zeros((n, 6, 3));
        let mut swinging = Array2::from_elem((n, 6), false);
        let mut phase = Array1::zeros(n);
        let mut granted = Array2::zeros((n, 3));
        let mut limited = Array1::from_elem(n, false);
        for (k, c) in cmds.iter().enumerate() {
            let cmd = GaitCommand {
                step_length: c[0],
                direction: c[1],
                rotation: c[2],
            };
            let o = g.step(&cmd, dt).map_err(|e| format!("tick {k}: {e}"))?;
            t[k] = (k + 1) as f64 * dt;
            for l in 0..6 {
                for j in 0..3 {
                    feet[(k, l, j)] = o.feet[l][j];
                    joints[(k, l, j)] = o.joints[l][j];
                }
                swinging[(k, l)] = o.swinging[l];
            }
            phase[k] = o.phase;
            let gr = o.limits.granted;
            granted[(k, 0)] = gr.step_length;
            granted[(k, 1)] = gr.direction;
            granted[(k, 2)] = gr.rotation;
            limited[k] = o.limits.limited();
        }
        Ok((t, feet, joints, swinging, phase, granted, limited))
    });
    let (t, feet, joints, swinging, phase, granted, limited) = result.map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("t", t.into_pyarray(py))?;
    d.set_item("feet", feet.into_pyarray(py))?;
    d.set_item("joints", joints.into_pyarray(py))?;
    d.set_item("swinging", swinging.into_pyarray(py))?;
    d.set_item("phase", phase.into_pyarray(py))?;
    d.set_item("granted", granted.into_pyarray(py))?;
    d.set_item("limited", limited.into_pyarray(py))?;
    Ok(d)
}

/// Resolve a gait command against the constraints: the granted (v, φ, θ), whether it was
/// limited and why, and the AEP and PEP (6×2, body frame, m) of the granted command.
#[pyfunction]
#[pyo3(signature = (step_length, direction, rotation, numeric=false, robot_toml=None))]
fn resolve<'py>(
    py: Python<'py>,
    step_length: f64,
    direction: f64,
    rotation: f64,
    numeric: bool,
    robot_toml: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let r = robot(robot_toml)?;
    let cfg = GaitConfig::default_gait();
    let height = cfg.height_m.unwrap_or(r.standing_height);
    let geo = hexapod_gait::LegGeometry::new(&r, height, cfg.constraints);
    let cmd = GaitCommand {
        step_length,
        direction,
        rotation,
    };
    let solver = if numeric {
        Solver::Numeric
    } else {
        Solver::Closed
    };
    let l = geo.resolve(&cmd, solver).map_err(err)?;
    let ext = extremes(geo.normal(), &l.granted);
    let d = PyDict::new(py);
    d.set_item(
        "granted",
        (
            l.granted.step_length,
            l.granted.direction,
            l.granted.rotation,
        ),
    )?;
    d.set_item("limited", l.limited())?;
    d.set_item(
        "step_length_reason",
        l.step_length.map(|r| format!("{r:?}")),
    )?;
    d.set_item("rotation_reason", l.rotation.map(|r| format!("{r:?}")))?;
    d.set_item(
        "aep",
        Array2::from_shape_fn((6, 2), |(i, k)| ext[i][0][k]).into_pyarray(py),
    )?;
    d.set_item(
        "pep",
        Array2::from_shape_fn((6, 2), |(i, k)| ext[i][1][k]).into_pyarray(py),
    )?;
    Ok(d)
}

/// Two sampled series (x, y).
type Samples<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>);

/// The swing profile's foot height (m above the ground) over the swing, sampled at `n` points
/// of s ∈ [0, 1]: (s, z). `heights` are the knots (default: the seed's optimized five).
#[pyfunction]
#[pyo3(signature = (heights=None, n=101))]
fn profile(py: Python<'_>, heights: Option<Vec<f64>>, n: usize) -> PyResult<Samples<'_>> {
    let p = match heights {
        Some(h) => SwingProfile { heights: h },
        None => SwingProfile::default(),
    };
    p.validate().map_err(err)?;
    if n < 2 {
        return Err(PyValueError::new_err(format!(
            "n: expected at least 2 samples, found {n}"
        )));
    }
    let s = Array1::from_shape_fn(n, |i| i as f64 / (n - 1) as f64);
    let z = s.mapv(|v| p.height(v));
    Ok((s.into_pyarray(py), z.into_pyarray(py)))
}

fn walk_spec(
    step: f64,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
) -> PyResult<WalkSpec> {
    Ok(WalkSpec {
        step_m: finite("step", step, true)?,
        settle_s: finite("settle_s", settle_s, false)?.max(0.0),
        walk_s: finite("walk_s", walk_s, true)?,
        dt_s: finite("dt", dt, true)?,
        control_hz: finite("control_hz", control_hz, true)?,
    })
}

/// The seed's performance terms (§19, unweighted) of a simulated tripod walk with the swing
/// profile `heights` (m): a dict of the seven terms plus `zmp_margin_min_m`, `commanded_m`
/// and `moved_m`, as JSON text (the wrapper decodes it).
#[pyfunction]
#[pyo3(signature = (heights, step=0.05, settle_s=0.5, walk_s=4.0, dt=0.002, control_hz=50.0, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn measure_profile(
    py: Python<'_>,
    heights: Vec<f64>,
    step: f64,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<String> {
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    let w = walk_spec(step, settle_s, walk_s, dt, control_hz)?;
    let m = py
        .detach(|| opt::measure(&r, &cfg, &heights, &w))
        .map_err(err)?;
    serde_json::to_string(&m).map_err(err)
}

/// The seed's trajectory optimization (§19): Nelder–Mead over the swing knots from the square
/// wave, each evaluation a simulated walk. Returns the report as JSON text (the wrapper decodes
/// it): the weights, the terms of the reference, optimized and seed profiles (raw and
/// weighted), the heights, and the evaluations made.
#[pyfunction]
#[pyo3(signature = (max_evals=300, step=0.05, settle_s=0.5, walk_s=4.0, dt=0.002, control_hz=50.0, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn optimize(
    py: Python<'_>,
    max_evals: usize,
    step: f64,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<String> {
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    let w = walk_spec(step, settle_s, walk_s, dt, control_hz)?;
    let report = py
        .detach(|| opt::optimize(&r, &cfg, &w, max_evals, |_, _| {}))
        .map_err(err)?;
    serde_json::to_string(&report).map_err(err)
}

/// The built-in gait settings' text (`config/gait.toml`).
#[pyfunction]
fn default_gait_toml() -> &'static str {
    hexapod_gait::DEFAULT_GAIT_TOML
}

fn json_arg<T: serde::de::DeserializeOwned>(what: &str, text: &str) -> PyResult<T> {
    serde_json::from_str(text).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// The floors a gait search measures on by default on `model` ("thesis" or "rapier"): JSON
/// text of a list of `{model, friction, friction_coefficient, viscous_friction_scale}`.
#[pyfunction]
#[pyo3(signature = (model="thesis"))]
fn search_floors(model: &str) -> PyResult<String> {
    let kind = match model {
        "thesis" => ModelKind::Thesis,
        "rapier" => ModelKind::Rapier,
        other => {
            return Err(PyValueError::new_err(format!(
                "model: expected \"thesis\" or \"rapier\", found {other:?}"
            )));
        }
    };
    serde_json::to_string(&Floor::defaults(kind)).map_err(err)
}

/// Today's gait (the gait's profile and period at the seed's 0.05 m stride) on the nominal
/// floor of each model `floors` (JSON text of a list) uses: what a search normalizes by (JSON
/// text). Releases the GIL.
#[pyfunction]
#[pyo3(signature = (floors, settle_s=0.5, walk_s=4.0, dt=0.0005, control_hz=50.0, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn search_reference(
    py: Python<'_>,
    floors: &str,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<String> {
    let floors: Vec<Floor> = json_arg("floors", floors)?;
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    let w = walk_spec(0.05, settle_s, walk_s, dt, control_hz)?;
    let reference = py
        .detach(|| Reference::new(&r, &cfg, &w, &floors))
        .map_err(err)?;
    serde_json::to_string(&reference).map_err(err)
}

/// One candidate gait (JSON text: `{heights_m, step_m, period_s}`) walked on every floor
/// (JSON text of a list) after standing and the stride's ramp: per floor the seed's terms, the
/// minimum ZMP margin and the speed; the cost (the performance per metre against `reference`),
/// the smallest margin, the mean and smallest speed, and whether it stayed stable (JSON text;
/// infinite values as null). A walk that cannot be simulated makes it infeasible, not an
/// error. Releases the GIL.
#[pyfunction]
#[pyo3(signature = (candidate, floors, reference, settle_s=0.5, walk_s=4.0, dt=0.0005, control_hz=50.0, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn search_evaluate(
    py: Python<'_>,
    candidate: &str,
    floors: &str,
    reference: &str,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<String> {
    let candidate: Candidate = json_arg("candidate", candidate)?;
    let floors: Vec<Floor> = json_arg("floors", floors)?;
    let reference: Reference = json_arg("reference", reference)?;
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    let w = walk_spec(
        candidate.step_m.max(f64::MIN_POSITIVE),
        settle_s,
        walk_s,
        dt,
        control_hz,
    )?;
    let e = py.detach(|| opt::evaluate(&r, &cfg, &candidate, &w, &floors, &reference));
    serde_json::to_string(&e).map_err(err)
}

/// Nelder–Mead from `start` (a candidate, JSON text) toward the fastest walk stable on every
/// floor, inside `bounds` (JSON text: `{knot_m, step_m, period_s}`, each `[lo, hi]`), with at
/// most `max_evals` evaluations (more by at most the first simplex's) run in parallel on this
/// machine's threads: every evaluation, in order (JSON text of a list, as
/// `search_evaluate`'s). Releases the GIL.
#[pyfunction]
#[pyo3(signature = (start, floors, reference, bounds, max_evals, settle_s=0.5, walk_s=4.0, dt=0.0005, control_hz=50.0, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn search_refine(
    py: Python<'_>,
    start: &str,
    floors: &str,
    reference: &str,
    bounds: &str,
    max_evals: usize,
    settle_s: f64,
    walk_s: f64,
    dt: f64,
    control_hz: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<String> {
    let start: Candidate = json_arg("start", start)?;
    let floors: Vec<Floor> = json_arg("floors", floors)?;
    let reference: Reference = json_arg("reference", reference)?;
    let bounds: Bounds = json_arg("bounds", bounds)?;
    let r = robot(robot_toml)?;
    let cfg = gait_config(gait_toml)?;
    let w = walk_spec(0.05, settle_s, walk_s, dt, control_hz)?;
    let all = py.detach(|| {
        opt::refine(
            &r, &cfg, &start, &w, &floors, &reference, &bounds, max_evals,
        )
    });
    serde_json::to_string(&all).map_err(err)
}
