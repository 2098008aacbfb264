//! `hexapod.nav`: the course map and A* routes (with the seed's open/closed trace).

use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::astar::TraceEntry;
use hexapod_nav::{Course, Graph};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::err;

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(course, m)?)?;
    m.add_function(wrap_pyfunction!(astar, m)?)?;
    Ok(())
}

fn load(course_toml: Option<&str>) -> PyResult<Course> {
    match course_toml {
        Some(t) => Course::parse(t, "course").map_err(err),
        None => Ok(Course::seed()),
    }
}

fn kind_name<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_value(v)
        .ok()
        .and_then(|v| v.as_str().map(str::to_owned))
        .unwrap_or_default()
}

/// The course map for plotting: `name`, `tape_width` (m), `nodes` (a dict of arrays: `id`,
/// `xy` N×2 m, `kind`, `name`) and `edges` (a list of dicts: `name`, `from` and `to` node ids,
/// `length` m, `kind` line / off_line / terrain, `one_way`, `tape` K×2 m sampled every 2 cm
/// along a line edge's tape, or None).
#[pyfunction]
#[pyo3(signature = (course_toml=None))]
fn course<'py>(py: Python<'py>, course_toml: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let c = load(course_toml)?;
    let d = PyDict::new(py);
    d.set_item("name", &c.name)?;
    d.set_item("tape_width", c.tape_width)?;
    let nodes = PyDict::new(py);
    nodes.set_item("id", c.nodes.iter().map(|n| n.id).collect::<Vec<_>>())?;
    nodes.set_item(
        "xy",
        Array2::from_shape_fn((c.nodes.len(), 2), |(i, k)| c.nodes[i].position[k]).into_pyarray(py),
    )?;
    nodes.set_item(
        "kind",
        c.nodes
            .iter()
            .map(|n| kind_name(&n.kind))
            .collect::<Vec<_>>(),
    )?;
    nodes.set_item(
        "name",
        c.nodes.iter().map(|n| n.name.clone()).collect::<Vec<_>>(),
    )?;
    d.set_item("nodes", nodes)?;
    let edges = PyList::empty(py);
    for e in &c.edges {
        let ed = PyDict::new(py);
        ed.set_item("name", &e.name)?;
        ed.set_item("from", c.nodes[e.from].id)?;
        ed.set_item("to", c.nodes[e.to].id)?;
        ed.set_item("length", e.length)?;
        ed.set_item("kind", kind_name(&e.kind))?;
        ed.set_item("one_way", e.one_way)?;
        match &e.tape {
            Some(t) => {
                let n = ((t.length() / 0.02).ceil() as usize).max(1) + 1;
                let pts: Vec<Vector2<f64>> = (0..n)
                    .map(|i| t.point_at(t.length() * i as f64 / (n - 1) as f64))
                    .collect();
                ed.set_item(
                    "tape",
                    Array2::from_shape_fn((n, 2), |(i, k)| pts[i][k]).into_pyarray(py),
                )?;
            }
            None => ed.set_item("tape", py.None())?,
        }
        edges.append(ed)?;
    }
    d.set_item("edges", edges)?;
    Ok(d)
}

fn entries<'py>(py: Python<'py>, list: &[TraceEntry]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for e in list {
        let d = PyDict::new(py);
        d.set_item("node", e.node)?;
        d.set_item("parent", e.parent)?;
        d.set_item("g", e.g)?;
        d.set_item("h", e.h)?;
        d.set_item("f", e.f)?;
        out.append(d)?;
    }
    Ok(out)
}

/// A goal: a node id, or an edge's name (the shortest route that travels that edge).
#[derive(FromPyObject)]
enum Goal {
    Node(u32),
    Edge(String),
}

/// A* on a course (the seed's by default, or a course file's text) from node `start` to
/// `goal` (a node id, or an edge name): the route's node ids, edge names and length (m); with
/// `trace` (node goals), the open and closed lists after every step as lists of dicts
/// (`node`, `parent`, `g`, `h`, `f`), the seed's §14.4.2 tables.
#[pyfunction]
#[pyo3(signature = (start, goal, course_toml=None, trace=false))]
fn astar<'py>(
    py: Python<'py>,
    start: u32,
    goal: Goal,
    course_toml: Option<&str>,
    trace: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let course = load(course_toml)?;
    let g = Graph::from_course(&course);
    let (route, steps) = match (&goal, trace) {
        (Goal::Node(n), true) => {
            let (r, s) = g.plan_traced(start, *n).map_err(err)?;
            (r, Some(s))
        }
        (Goal::Node(n), false) => (g.plan(start, *n).map_err(err)?, None),
        (Goal::Edge(e), false) => (g.plan_through_edge(start, e).map_err(err)?, None),
        (Goal::Edge(_), true) => {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "trace: the trace is of a node goal's search; give the goal as a node id",
            ));
        }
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
        let list = PyList::empty(py);
        for step in &s {
            let sd = PyDict::new(py);
            sd.set_item("open", entries(py, &step.open)?)?;
            sd.set_item("closed", entries(py, &step.closed)?)?;
            list.append(sd)?;
        }
        d.set_item("trace", list)?;
    }
    Ok(d)
}
