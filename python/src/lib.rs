//! Python bindings for the hexapod, imported as `hexapod` (pyo3, built with maturin).
//!
//! A thin layer: each function converts numpy arrays to the workspace's types, calls the Rust
//! crate that owns the algorithm, and converts back. Errors arrive as `ValueError` carrying the
//! Rust error's message (`TypeError` for a wrong array type); long calls release the GIL. The
//! Python package (`pysrc/hexapod`) arranges these into `hexapod.kinematics`, `hexapod.vision`,
//! `hexapod.gait`, `hexapod.nav`, `hexapod.sim` and `hexapod.log`.

mod gait;
mod kinematics;
mod nav;
mod sim;
mod vision;

use hexapod_kinematics::{LegId, Robot, RobotConfig};
use numpy::PyReadonlyArray2;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A Rust error as a `ValueError` with its message (anyhow's chain joined by ": ").
pub(crate) fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

/// A robot from a robot TOML's text, or the seed's.
pub(crate) fn robot(toml: Option<&str>) -> PyResult<Robot> {
    let cfg = robot_config(toml)?;
    Robot::from_config(&cfg, "robot").map_err(err)
}

pub(crate) fn robot_config(toml: Option<&str>) -> PyResult<RobotConfig> {
    match toml {
        None => Ok(RobotConfig::default_robot()),
        Some(text) => RobotConfig::parse(text, "robot").map_err(err),
    }
}

pub(crate) fn leg(name: &str) -> PyResult<LegId> {
    name.parse::<LegId>().map_err(err)
}

/// The rows of an N×K array, every value finite.
pub(crate) fn rows<const K: usize>(
    a: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<Vec<[f64; K]>> {
    let a = a.as_array();
    if a.ncols() != K {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an N×{K} array, found {}×{}",
            a.nrows(),
            a.ncols()
        )));
    }
    let mut out = Vec::with_capacity(a.nrows());
    for (i, r) in a.rows().into_iter().enumerate() {
        let mut v = [0.0; K];
        for (k, x) in r.iter().enumerate() {
            if !x.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "{what}: row {i} is not finite: {r}"
                )));
            }
            v[k] = *x;
        }
        out.push(v);
    }
    Ok(out)
}

/// A value that must be finite (and, with `positive`, > 0).
pub(crate) fn finite(what: &str, v: f64, positive: bool) -> PyResult<f64> {
    if !v.is_finite() || (positive && v <= 0.0) {
        let want = if positive {
            "a value > 0"
        } else {
            "a finite value"
        };
        return Err(PyValueError::new_err(format!(
            "{what}: expected {want}, found {v}"
        )));
    }
    Ok(v)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The workspace's version: with the extension file's hash, the build a Ray worker compares.
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    kinematics::register(m)?;
    vision::register(m)?;
    gait::register(m)?;
    nav::register(m)?;
    sim::register(m)?;
    Ok(())
}
