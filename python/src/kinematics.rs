//! `hexapod.kinematics`: FK/IK for one leg or all six, vectorized; the standing pose; ZMP and
//! the stability margin.

use hexapod_kinematics::nalgebra::{Vector2, Vector3};
use hexapod_kinematics::zmp::{MassPoint, SupportPolygon, zmp as zmp_point};
use hexapod_kinematics::{JointAngles, LegId};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2};
use numpy::{PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, finite, leg, robot, rows};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(ik_all, m)?)?;
    m.add_function(wrap_pyfunction!(fk_all, m)?)?;
    m.add_function(wrap_pyfunction!(standing, m)?)?;
    m.add_function(wrap_pyfunction!(zmp, m)?)?;
    m.add_function(wrap_pyfunction!(stability_margin, m)?)?;
    Ok(())
}

/// Joint angles and the reachable mask.
type IkResult<'py> = (Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<bool>>);

/// Inverse kinematics of one leg for N body-frame foot targets (N×3, m). Returns the joint
/// angles (N×3, rad; NaN where unreachable) and a mask of the reachable rows; with `strict`,
/// an unreachable row raises `ValueError` naming the row and the reason instead.
#[pyfunction]
#[pyo3(signature = (targets, leg_name, robot_toml=None, strict=false))]
fn ik<'py>(
    py: Python<'py>,
    targets: PyReadonlyArray2<'py, f64>,
    leg_name: &str,
    robot_toml: Option<&str>,
    strict: bool,
) -> PyResult<IkResult<'py>> {
    let r = robot(robot_toml)?;
    let l = leg(leg_name)?;
    let rows = rows::<3>(&targets, "targets")?;
    let (q, ok, first_error) = py.detach(|| {
        let model = r.leg(l);
        let mut q = Array2::from_elem((rows.len(), 3), f64::NAN);
        let mut ok = Array1::from_elem(rows.len(), false);
        let mut first_error = None;
        for (i, t) in rows.iter().enumerate() {
            match model.ik_body(&Vector3::new(t[0], t[1], t[2])) {
                Ok(a) => {
                    for j in 0..3 {
                        q[(i, j)] = a[j];
                    }
                    ok[i] = true;
                }
                Err(e) if first_error.is_none() => first_error = Some((i, e.to_string())),
                Err(_) => {}
            }
        }
        (q, ok, first_error)
    });
    if let (true, Some((i, e))) = (strict, first_error) {
        return Err(PyValueError::new_err(format!(
            "targets: row {i} ({leg_name}): {e}"
        )));
    }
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
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let r = robot(robot_toml)?;
    let l = leg(leg_name)?;
    let rows = rows::<3>(&angles, "angles")?;
    let out = py.detach(|| {
        let model = r.leg(l);
        let mut out = Array2::zeros((rows.len(), 3));
        for (i, q) in rows.iter().enumerate() {
            let p = model.foot_in_body(q);
            for j in 0..3 {
                out[(i, j)] = p[j];
            }
        }
        out
    });
    Ok(out.into_pyarray(py))
}

/// The rows of an N×6×3 array, every value finite.
fn poses(a: &PyReadonlyArray3<'_, f64>, what: &str) -> PyResult<Vec<[[f64; 3]; 6]>> {
    let shape = a.shape();
    if shape[1] != 6 || shape[2] != 3 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an N×6×3 array (legs L1, L2, L3, R1, R2, R3), found {shape:?}"
        )));
    }
    let a = a.as_array();
    let mut out = vec![[[0.0; 3]; 6]; shape[0]];
    for ((i, l, j), v) in a.indexed_iter() {
        if !v.is_finite() {
            return Err(PyValueError::new_err(format!(
                "{what}: [{i}, {l}, {j}] is not finite"
            )));
        }
        out[i][l][j] = *v;
    }
    Ok(out)
}

/// Joint angles of all six legs and the reachable mask.
type IkAllResult<'py> = (Bound<'py, PyArray3<f64>>, Bound<'py, PyArray2<bool>>);

/// Inverse kinematics of all six legs for N poses of body-frame foot targets (N×6×3, m; legs
/// L1, L2, L3, R1, R2, R3). Returns the angles (N×6×3, rad; NaN where unreachable) and the
/// reachable mask (N×6).
#[pyfunction]
#[pyo3(signature = (feet, robot_toml=None))]
fn ik_all<'py>(
    py: Python<'py>,
    feet: PyReadonlyArray3<'py, f64>,
    robot_toml: Option<&str>,
) -> PyResult<IkAllResult<'py>> {
    let r = robot(robot_toml)?;
    let feet = poses(&feet, "feet")?;
    let (q, ok) = py.detach(|| {
        let n = feet.len();
        let mut q = Array3::from_elem((n, 6, 3), f64::NAN);
        let mut ok = Array2::from_elem((n, 6), false);
        for (i, pose) in feet.iter().enumerate() {
            for (l, id) in LegId::ALL.iter().enumerate() {
                let t = pose[l];
                if let Ok(a) = r.leg(*id).ik_body(&Vector3::new(t[0], t[1], t[2])) {
                    for j in 0..3 {
                        q[(i, l, j)] = a[j];
                    }
                    ok[(i, l)] = true;
                }
            }
        }
        (q, ok)
    });
    Ok((q.into_pyarray(py), ok.into_pyarray(py)))
}

/// Forward kinematics of all six legs: N×6×3 joint angles (rad) to N×6×3 body-frame foot
/// positions (m).
#[pyfunction]
#[pyo3(signature = (angles, robot_toml=None))]
fn fk_all<'py>(
    py: Python<'py>,
    angles: PyReadonlyArray3<'py, f64>,
    robot_toml: Option<&str>,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let r = robot(robot_toml)?;
    let q = poses(&angles, "angles")?;
    let out = py.detach(|| {
        let mut out = Array3::zeros((q.len(), 6, 3));
        for (i, pose) in q.iter().enumerate() {
            let joints: JointAngles = *pose;
            let feet = r.feet_in_body(&joints);
            for (l, p) in feet.iter().enumerate() {
                for j in 0..3 {
                    out[(i, l, j)] = p[j];
                }
            }
        }
        out
    });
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

/// The zero-moment point (x, y, m) on the floor `z = floor_z` of bodies with masses (M, kg),
/// centre positions (M×3, m) and accelerations (M×3, m/s²), seed eqs. 9.4–9.5; `None` when the
/// bodies carry no vertical load (free fall).
#[pyfunction]
#[pyo3(signature = (masses, positions, accelerations, gravity=9.81, floor_z=0.0))]
fn zmp(
    masses: PyReadonlyArray1<'_, f64>,
    positions: PyReadonlyArray2<'_, f64>,
    accelerations: PyReadonlyArray2<'_, f64>,
    gravity: f64,
    floor_z: f64,
) -> PyResult<Option<(f64, f64)>> {
    let m = masses.as_array();
    let p = rows::<3>(&positions, "positions")?;
    let a = rows::<3>(&accelerations, "accelerations")?;
    if p.len() != m.len() || a.len() != m.len() {
        return Err(PyValueError::new_err(format!(
            "masses, positions and accelerations: expected the same number of rows, found {}, {} and {}",
            m.len(),
            p.len(),
            a.len()
        )));
    }
    if let Some(bad) = m.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
        return Err(PyValueError::new_err(format!(
            "masses: expected values ≥ 0 kg, found {bad}"
        )));
    }
    finite("gravity", gravity, false)?;
    finite("floor_z", floor_z, false)?;
    let bodies: Vec<MassPoint> = (0..m.len())
        .map(|i| MassPoint {
            mass: m[i],
            position: Vector3::from(p[i]),
            accel: Vector3::from(a[i]),
        })
        .collect();
    Ok(zmp_point(&bodies, gravity, floor_z).map(|z| (z.x, z.y)))
}

/// The stability margin (m) of `point` (x, y) in the support polygon of up to six foot
/// contacts (K×2, m): the distance to the polygon's boundary, positive inside, negative
/// outside; `None` with no contact.
#[pyfunction]
fn stability_margin(
    contacts: PyReadonlyArray2<'_, f64>,
    point: (f64, f64),
) -> PyResult<Option<f64>> {
    let c = rows::<2>(&contacts, "contacts")?;
    if c.len() > 6 {
        return Err(PyValueError::new_err(format!(
            "contacts: a hexapod has at most 6 feet down, found {}",
            c.len()
        )));
    }
    finite("point x", point.0, false)?;
    finite("point y", point.1, false)?;
    let pts: Vec<Vector2<f64>> = c.iter().map(|v| Vector2::from(*v)).collect();
    Ok(SupportPolygon::from_points(&pts).stability_margin(&Vector2::new(point.0, point.1)))
}
