//! Python bindings for the hexapod, imported as `hexapod` (pyo3, built with maturin).
//!
//! A thin layer: each function converts numpy arrays to the workspace's types, calls the Rust
//! crate that owns the algorithm, and converts back. Errors arrive as `ValueError` carrying the
//! Rust error's message; long calls release the GIL. The Python package (`pysrc/hexapod`)
//! arranges these into `hexapod.kinematics`, `hexapod.vision`, `hexapod.gait`, `hexapod.nav`
//! and `hexapod.log`.

use hexapod_gait::{GaitConfig, Generator, Solver, constraints::extremes};
use hexapod_kinematics::{GaitCommand, LegId, Robot, RobotConfig, nalgebra::Vector3};
use hexapod_nav::{Course, Graph};
use hexapod_vision::{Channel, Detector, DetectorConfig};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn robot(toml: Option<&str>) -> PyResult<Robot> {
    match toml {
        None => Ok(Robot::seed()),
        Some(text) => {
            let cfg = RobotConfig::parse(text, "robot").map_err(err)?;
            Robot::from_config(&cfg, "robot").map_err(err)
        }
    }
}

fn leg(name: &str) -> PyResult<LegId> {
    name.parse::<LegId>().map_err(err)
}

fn rows3(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let a = a.as_array();
    if a.ncols() != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an N×3 array, found N×{}",
            a.ncols()
        )));
    }
    Ok(a.rows().into_iter().map(|r| [r[0], r[1], r[2]]).collect())
}

/// Joint angles and the reachable mask.
type IkResult<'py> = (
    Bound<'py, numpy::PyArray2<f64>>,
    Bound<'py, numpy::PyArray1<bool>>,
);

/// Inverse kinematics of one leg for N body-frame foot targets (N×3, m). Returns the joint
/// angles (N×3, rad; NaN where unreachable) and a mask of the reachable rows.
#[pyfunction]
#[pyo3(signature = (targets, leg_name, robot_toml=None))]
fn ik<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray2<'py, f64>,
    leg_name: &str,
    robot_toml: Option<&str>,
) -> PyResult<IkResult<'py>> {
    let r = robot(robot_toml)?;
    let l = leg(leg_name)?;
    let rows = rows3(&targets, "targets")?;
    let (q, ok) = py.detach(|| {
        let model = r.leg(l);
        let mut q = Array2::from_elem((rows.len(), 3), f64::NAN);
        let mut ok = Array1::from_elem(rows.len(), false);
        for (i, t) in rows.iter().enumerate() {
            if let Ok(a) = model.ik_body(&Vector3::new(t[0], t[1], t[2])) {
                for j in 0..3 {
                    q[(i, j)] = a[j];
                }
                ok[i] = true;
            }
        }
        (q, ok)
    });
    Ok((q.into_pyarray(py), ok.into_pyarray(py)))
}

/// Forward kinematics of one leg: N×3 joint angles (rad) to N×3 body-frame foot positions (m).
#[pyfunction]
#[pyo3(signature = (angles, leg_name, robot_toml=None))]
fn fk<'py>(
    py: Python<'py>,
    angles: PyReadonlyArray2<'py, f64>,
    leg_name: &str,
    robot_toml: Option<&str>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let r = robot(robot_toml)?;
    let l = leg(leg_name)?;
    let rows = rows3(&angles, "angles")?;
    let model = r.leg(l);
    let mut out = Array2::zeros((rows.len(), 3));
    for (i, q) in rows.iter().enumerate() {
        let p = model.foot_in_body(q);
        for j in 0..3 {
            out[(i, j)] = p[j];
        }
    }
    Ok(out.into_pyarray(py))
}

/// The standing pose: joint angles (6×3, rad), feet (6×3, m, body frame), standing height (m),
/// total mass (kg), leg names.
#[pyfunction]
#[pyo3(signature = (robot_toml=None))]
fn standing<'py>(py: Python<'py>, robot_toml: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let r = robot(robot_toml)?;
    let q = r.standing_angles().map_err(err)?;
    let feet = r.feet_in_body(&q);
    let d = PyDict::new(py);
    d.set_item(
        "angles",
        Array2::from_shape_fn((6, 3), |(l, j)| q[l][j]).into_pyarray(py),
    )?;
    d.set_item(
        "feet",
        Array2::from_shape_fn((6, 3), |(l, j)| feet[l][j]).into_pyarray(py),
    )?;
    d.set_item("height", r.standing_height)?;
    d.set_item("mass", r.total_mass())?;
    d.set_item("legs", LegId::ALL.map(|l| l.name()).to_vec())?;
    Ok(d)
}

/// Detect the line in an image (H×W×3 uint8 RGB, or H×W grey). Returns the goal points (K×2,
/// processed px and input px), the crossroad and no-line flags, and every stage for plotting:
/// intensity, smoothed, magnitude, directions, classes (0/1/2), edges, cluster labels, and the
/// segments (S×4: ax, ay, bx, by).
#[pyfunction]
#[pyo3(signature = (image, downsample=true, luminance=false))]
fn detect<'py>(
    py: Python<'py>,
    image: PyReadonlyArrayDyn<'py, u8>,
    downsample: bool,
    luminance: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let a = image.as_array();
    let shape = a.shape().to_vec();
    let (h, w) = match shape.as_slice() {
        [h, w] | [h, w, 3] => (*h, *w),
        s => {
            return Err(PyValueError::new_err(format!(
                "image: expected H×W×3 or H×W, found shape {s:?}"
            )));
        }
    };
    let rgb: Vec<u8> = if shape.len() == 2 {
        a.iter().flat_map(|&v| [v, v, v]).collect()
    } else {
        a.iter().copied().collect()
    };
    let cfg = DetectorConfig {
        downsample,
        channel: if luminance {
            Channel::Luminance
        } else {
            Channel::Red
        },
        ..DetectorConfig::default()
    };
    let mut det = Detector::new(cfg).map_err(err)?;
    let d = py
        .detach(|| det.detect(&rgb, w, h, 0.0).cloned())
        .map_err(err)?;
    let (pw, ph) = (d.width, d.height);
    let out = PyDict::new(py);
    let points = |p: &[hexapod_kinematics::nalgebra::Vector2<f64>]| {
        Array2::from_shape_fn((p.len(), 2), |(i, k)| p[i][k])
    };
    out.set_item("goals", points(&d.goals).into_pyarray(py))?;
    out.set_item("goals_input", points(&d.goals_input).into_pyarray(py))?;
    out.set_item("crossroad", d.crossroad())?;
    out.set_item("no_line", d.no_line())?;
    out.set_item("thresholds", (d.low, d.high))?;
    let plane = |v: &[u8]| Array2::from_shape_vec((ph, pw), v.to_vec());
    out.set_item(
        "intensity",
        plane(det.intensity()).map_err(err)?.into_pyarray(py),
    )?;
    out.set_item(
        "smoothed",
        plane(det.smoothed()).map_err(err)?.into_pyarray(py),
    )?;
    out.set_item(
        "magnitude",
        Array2::from_shape_vec((ph, pw), det.magnitude().to_vec())
            .map_err(err)?
            .into_pyarray(py),
    )?;
    out.set_item(
        "directions",
        plane(det.directions()).map_err(err)?.into_pyarray(py),
    )?;
    out.set_item(
        "classes",
        plane(det.classes()).map_err(err)?.into_pyarray(py),
    )?;
    out.set_item("edges", plane(det.edges()).map_err(err)?.into_pyarray(py))?;
    let r = det.reference();
    let labels: Vec<i64> = r
        .labels
        .iter()
        .map(|&l| if l == u32::MAX { -1 } else { l as i64 })
        .collect();
    out.set_item(
        "labels",
        Array2::from_shape_vec((ph, pw), labels)
            .map_err(err)?
            .into_pyarray(py),
    )?;
    out.set_item(
        "segments",
        Array2::from_shape_fn((r.segments.len(), 4), |(i, k)| {
            let s = &r.segments[i];
            [s.a.x, s.a.y, s.b.x, s.b.y][k]
        })
        .into_pyarray(py),
    )?;
    Ok(out)
}

/// Run the gait generator under a constant command for `duration` s at `dt`: time (N), foot
/// targets (N×6×3, body frame, m), joint targets (N×6×3, rad), swinging flags (N×6).
#[pyfunction]
#[pyo3(signature = (step_length, direction, rotation, duration, dt=0.02, gait_toml=None, robot_toml=None))]
#[allow(clippy::too_many_arguments)]
fn walk<'py>(
    py: Python<'py>,
    step_length: f64,
    direction: f64,
    rotation: f64,
    duration: f64,
    dt: f64,
    gait_toml: Option<&str>,
    robot_toml: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let r = robot(robot_toml)?;
    let cfg = match gait_toml {
        Some(t) => GaitConfig::parse(t, "gait").map_err(err)?,
        None => GaitConfig::default_gait(),
    };
    if !(duration.is_finite() && duration >= 0.0 && dt.is_finite() && dt > 0.0) {
        return Err(PyValueError::new_err("duration must be ≥ 0 s and dt > 0 s"));
    }
    let n = (duration / dt).round() as usize;
    let cmd = GaitCommand {
        step_length,
        direction,
        rotation,
    };
    let result = py.detach(|| -> Result<_, String> {
        let mut g = Generator::new(&r, &cfg).map_err(|e| e.to_string())?;
        let mut t = Array1::zeros(n);
        let mut feet = Array3::zeros((n, 6, 3));
        let mut joints = Array3::zeros((n, 6, 3));
        let mut swinging = Array2::from_elem((n, 6), false);
        for k in 0..n {
            let o = g.step(&cmd, dt).map_err(|e| e.to_string())?;
            t[k] = (k + 1) as f64 * dt;
            for l in 0..6 {
                for j in 0..3 {
                    feet[(k, l, j)] = o.feet[l][j];
                    joints[(k, l, j)] = o.joints[l][j];
                }
                swinging[(k, l)] = o.swinging[l];
            }
        }
        Ok((t, feet, joints, swinging))
    });
    let (t, feet, joints, swinging) = result.map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("t", t.into_pyarray(py))?;
    d.set_item("feet", feet.into_pyarray(py))?;
    d.set_item("joints", joints.into_pyarray(py))?;
    d.set_item("swinging", swinging.into_pyarray(py))?;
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

/// A* on a course (the seed's by default, or a course file's text): the route's node ids,
/// edge names and length (m); with `trace`, the open and closed lists step by step.
#[pyfunction]
#[pyo3(signature = (start, goal, course_toml=None, trace=false))]
fn astar<'py>(
    py: Python<'py>,
    start: u32,
    goal: u32,
    course_toml: Option<&str>,
    trace: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let course = match course_toml {
        Some(t) => Course::parse(t, "course").map_err(err)?,
        None => Course::seed(),
    };
    let g = Graph::from_course(&course);
    let (route, steps) = if trace {
        let (r, s) = g.plan_traced(start, goal).map_err(err)?;
        (r, Some(s))
    } else {
        (g.plan(start, goal).map_err(err)?, None)
    };
    let d = PyDict::new(py);
    d.set_item("nodes", route.nodes.clone())?;
    d.set_item(
        "edges",
        route
            .edges
            .iter()
            .map(|t| course.edges[t.edge].name.clone())
            .collect::<Vec<_>>(),
    )?;
    d.set_item("length", route.length_m)?;
    if let Some(s) = steps {
        d.set_item("trace", format!("{s:#?}"))?;
    }
    Ok(d)
}

/// Walk the gait under a constant command on the simulator (the thesis model) for `duration` s:
/// the time series `t` (N), body `position` (N×3, m) and `rpy` (N×3, rad), `joints` and
/// `torques` (N×6×3), `foot_forces` (N×6×3, N, world frame), `in_contact` (N×6) and
/// `zmp_margin` (N, m; NaN with no support), one sample per control period.
#[pyfunction]
#[pyo3(signature = (step_length, direction, rotation, duration, control_dt=0.02, sim_dt=0.002, stick_slip=false))]
#[allow(clippy::too_many_arguments)]
fn simulate<'py>(
    py: Python<'py>,
    step_length: f64,
    direction: f64,
    rotation: f64,
    duration: f64,
    control_dt: f64,
    sim_dt: f64,
    stick_slip: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use hexapod_sim::{FrictionModel, SimParams, ThesisModel};
    if !(duration.is_finite() && duration >= 0.0 && control_dt > 0.0 && sim_dt > 0.0) {
        return Err(PyValueError::new_err(
            "duration must be ≥ 0 s and the steps > 0 s",
        ));
    }
    let robot = Robot::seed();
    let cfg = GaitConfig::default_gait();
    let cmd = GaitCommand {
        step_length,
        direction,
        rotation,
    };
    let n = (duration / control_dt).round() as usize;
    let result = py.detach(|| -> Result<_, String> {
        let mut params = SimParams {
            dt_s: sim_dt,
            ..SimParams::default()
        };
        if stick_slip {
            params.contact.friction = FrictionModel::StickSlip;
        }
        let mut model = ThesisModel::standing(robot.clone(), params).map_err(|e| e.to_string())?;
        let mut gait = Generator::new(&robot, &cfg).map_err(|e| e.to_string())?;
        let sub = (control_dt / sim_dt).round().max(1.0) as usize;
        let mut t = Array1::zeros(n);
        let mut position = Array2::zeros((n, 3));
        let mut rpy = Array2::zeros((n, 3));
        let mut joints = Array3::zeros((n, 6, 3));
        let mut torques = Array3::zeros((n, 6, 3));
        let mut forces = Array3::zeros((n, 6, 3));
        let mut contact = Array2::from_elem((n, 6), false);
        let mut margin = Array1::from_elem(n, f64::NAN);
        for k in 0..n {
            let q = gait
                .step(&cmd, control_dt)
                .map_err(|e| e.to_string())?
                .joints;
            for _ in 0..sub {
                model.step(&q).map_err(|e| e.to_string())?;
            }
            let s = model.state();
            t[k] = s.time_s;
            for j in 0..3 {
                position[(k, j)] = s.pose.position[j];
            }
            rpy[(k, 0)] = s.pose.roll;
            rpy[(k, 1)] = s.pose.pitch;
            rpy[(k, 2)] = s.pose.yaw;
            for l in 0..6 {
                for j in 0..3 {
                    joints[(k, l, j)] = s.joint_angles[l][j];
                    torques[(k, l, j)] = s.joint_torques[l][j];
                    forces[(k, l, j)] = s.foot_forces[l][j];
                }
                contact[(k, l)] = s.in_contact[l];
            }
            if let Some(m) = s.stability_margin {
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

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(standing, m)?)?;
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(walk, m)?)?;
    m.add_function(wrap_pyfunction!(resolve, m)?)?;
    m.add_function(wrap_pyfunction!(astar, m)?)?;
    Ok(())
}
