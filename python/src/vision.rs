//! `hexapod.vision`: the line detector with every stage, calibration (DLT, floor homography)
//! and floor projection.

use hexapod_kinematics::nalgebra::{Matrix3, Matrix3x4, Vector2};
use hexapod_vision::calib::{FloorPair, Homography, SEED_FLOOR_PAIRS, SEED_FLOOR_Z_M, floor_plane};
use hexapod_vision::{Channel, Detector, DetectorConfig, ProjectionMatrix};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::{err, finite, rows};

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(detect, m)?)?;
    m.add_function(wrap_pyfunction!(seed_projection, m)?)?;
    m.add_function(wrap_pyfunction!(seed_floor_pairs, m)?)?;
    m.add_function(wrap_pyfunction!(dlt, m)?)?;
    m.add_function(wrap_pyfunction!(fit_homography, m)?)?;
    m.add_function(wrap_pyfunction!(back_project, m)?)?;
    m.add_function(wrap_pyfunction!(homography_to_floor, m)?)?;
    Ok(())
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
    out.set_item("line_ends", points(&d.line_ends).into_pyarray(py))?;
    out.set_item(
        "line_ends_input",
        points(&d.line_ends_input).into_pyarray(py),
    )?;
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
    out.set_item(
        "junctions",
        Array2::from_shape_fn((r.junctions.len(), 2), |(i, k)| r.junctions[i][k]).into_pyarray(py),
    )?;
    let chains: Vec<Vec<usize>> = r
        .chains
        .iter()
        .map(|c| r.chain_members[c.members.clone()].to_vec())
        .collect();
    out.set_item("chains", chains)?;
    out.set_item(
        "chain_ends",
        Array2::from_shape_fn((r.chain_ends.len(), 2), |(i, k)| r.chain_ends[i].at[k])
            .into_pyarray(py),
    )?;
    Ok(out)
}

fn matrix<const R: usize, const C: usize>(
    a: &PyReadonlyArray2<'_, f64>,
    what: &str,
) -> PyResult<[[f64; C]; R]> {
    let m = rows::<C>(a, what)?;
    m.try_into().map_err(|m: Vec<[f64; C]>| {
        PyValueError::new_err(format!(
            "{what}: expected a {R}×{C} array, found {}×{C}",
            m.len()
        ))
    })
}

fn to_array<const R: usize, const C: usize>(
    py: Python<'_>,
    f: impl Fn(usize, usize) -> f64,
) -> Bound<'_, PyArray2<f64>> {
    Array2::from_shape_fn((R, C), |(i, j)| f(i, j)).into_pyarray(py)
}

/// The seed's camera matrix P̃ (§15) as 3×4, world points in m (body frame), image points in
/// px of the 352×288 calibration image.
#[pyfunction]
fn seed_projection(py: Python<'_>) -> Bound<'_, PyArray2<f64>> {
    let p = ProjectionMatrix::seed().0;
    to_array::<3, 4>(py, |i, j| p[(i, j)])
}

/// Table D.1's calibration pairs: image points (13×2, px of the 352×288 image), floor points
/// (13×2, m, body frame) and the floor's z (m).
#[pyfunction]
fn seed_floor_pairs(py: Python<'_>) -> (Bound<'_, PyArray2<f64>>, Bound<'_, PyArray2<f64>>, f64) {
    let p = &SEED_FLOOR_PAIRS;
    (
        to_array::<13, 2>(py, |i, j| p[i].image_px[j]),
        to_array::<13, 2>(py, |i, j| p[i].floor_m[j]),
        SEED_FLOOR_Z_M,
    )
}

/// The full DLT (seed App. D): a 3×4 camera matrix (P̃₃₄ = 1) from ≥ 6 image points (N×2, px)
/// and world points (N×3, m) not all on one plane.
#[pyfunction]
fn dlt<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, f64>,
    world: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let uv = rows::<2>(&image, "image")?;
    let xyz = rows::<3>(&world, "world")?;
    if uv.len() != xyz.len() {
        return Err(PyValueError::new_err(format!(
            "image and world: expected the same number of points, found {} and {}",
            uv.len(),
            xyz.len()
        )));
    }
    let pairs: Vec<([f64; 2], [f64; 3])> = uv.into_iter().zip(xyz).collect();
    let p = ProjectionMatrix::dlt(&pairs).map_err(err)?.0;
    Ok(to_array::<3, 4>(py, |i, j| p[(i, j)]))
}

/// A floor homography (8 unknowns, g₃₃ = 1) from ≥ 4 image points (N×2, px) and their floor
/// points (N×2, m), not all on one line: maps image px to floor (x, y).
#[pyfunction]
fn fit_homography<'py>(
    py: Python<'py>,
    image: PyReadonlyArray2<'py, f64>,
    floor: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let uv = rows::<2>(&image, "image")?;
    let xy = rows::<2>(&floor, "floor")?;
    if uv.len() != xy.len() {
        return Err(PyValueError::new_err(format!(
            "image and floor: expected the same number of points, found {} and {}",
            uv.len(),
            xy.len()
        )));
    }
    let pairs: Vec<FloorPair> = uv
        .into_iter()
        .zip(xy)
        .map(|(image_px, floor_m)| FloorPair { image_px, floor_m })
        .collect();
    let g = Homography::fit(&pairs).map_err(err)?.0;
    Ok(to_array::<3, 3>(py, |i, j| g[(i, j)]))
}

/// Eq. 15.16: back-project image points (N×2, px) through a 3×4 camera matrix onto the floor
/// under a body `height` m above it with `roll` and `pitch` (rad). Returns N×3 body-frame
/// points (m); rows whose ray misses the floor are NaN.
#[pyfunction]
#[pyo3(signature = (points, projection, height, roll=0.0, pitch=0.0))]
fn back_project<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    projection: PyReadonlyArray2<'py, f64>,
    height: f64,
    roll: f64,
    pitch: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let uv = rows::<2>(&points, "points")?;
    let p = matrix::<3, 4>(&projection, "projection")?;
    finite("height", height, false)?;
    finite("roll", roll, false)?;
    finite("pitch", pitch, false)?;
    let m = ProjectionMatrix(Matrix3x4::from_fn(|i, j| p[i][j]));
    let plane = floor_plane(height, roll, pitch);
    let mut out = Array2::from_elem((uv.len(), 3), f64::NAN);
    for (i, q) in uv.iter().enumerate() {
        if let Some(x) = m.back_project(&Vector2::from(*q), &plane) {
            for k in 0..3 {
                out[(i, k)] = x[k];
            }
        }
    }
    Ok(out.into_pyarray(py))
}

/// Map image points (N×2, px) to the floor (N×2, m) through a 3×3 floor homography; rows that
/// map to infinity are NaN.
#[pyfunction]
fn homography_to_floor<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    homography: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let uv = rows::<2>(&points, "points")?;
    let g = matrix::<3, 3>(&homography, "homography")?;
    let h = Homography(Matrix3::from_fn(|i, j| g[i][j]));
    let mut out = Array2::from_elem((uv.len(), 2), f64::NAN);
    for (i, q) in uv.iter().enumerate() {
        if let Some(x) = h.to_floor(&Vector2::from(*q)) {
            out[(i, 0)] = x.x;
            out[(i, 1)] = x.y;
        }
    }
    Ok(out.into_pyarray(py))
}
