//! The course file: floor regions, nodes, edges and tape (TOML), shared by navigation and the
//! simulator.
//!
//! A line edge's tape (and a terrain edge's, when it gives `corner_radius_m`) is the polyline
//! `from → waypoints… → to` with every interior corner rounded by a tangent arc of
//! `corner_radius_m` (the course has no curve under 0.5 m radius,
//! seed §2). The seed's course is embedded as [`DEFAULT_COURSE_TOML`], a small test course as
//! [`TEST_COURSE_TOML`].

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::f64::consts::PI;
use std::path::Path;

use hexapod_kinematics::ConfigError;
use hexapod_kinematics::config::describe_toml_error;
use hexapod_kinematics::nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// The seed's course (`config/course.toml`).
pub const DEFAULT_COURSE_TOML: &str = include_str!("../../../config/course.toml");
/// A small course for fast tests (`config/test_course.toml`).
pub const TEST_COURSE_TOML: &str = include_str!("../../../config/test_course.toml");

/// Smallest curve radius of the tape, m (seed §2, SPEC §7).
pub const MIN_TAPE_RADIUS_M: f64 = 0.5;
/// Slack for edge lengths against the straight distance between their nodes: the seed's tables
/// round lengths and coordinates to 0.1 m (its X, 1.5 m, joins nodes 1.503 m apart).
pub const LENGTH_ROUNDING_M: f64 = 0.05;
/// How far a tape's length may differ from its edge's stated length.
pub const TAPE_LENGTH_TOLERANCE: f64 = 0.05;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Material {
    White,
    Grey,
    Brown,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeKind {
    Start,
    Crossroad,
    DeadEnd,
    Goal,
    Waypoint,
}

/// How an edge is travelled (seed §13): on the black line, blind off the line, or over
/// difficult terrain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EdgeKind {
    Line,
    OffLine,
    Terrain,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CourseConfig {
    pub name: String,
    pub tape_width_m: f64,
    #[serde(default)]
    pub floor: Vec<FloorConfig>,
    pub nodes: Vec<NodeConfig>,
    pub edges: Vec<EdgeConfig>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorConfig {
    pub name: String,
    pub material: Material,
    /// Counter-clockwise polygon, m.
    pub polygon: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeConfig {
    pub id: u32,
    pub position: [f64; 2],
    pub kind: NodeKind,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub name: Option<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdgeConfig {
    pub name: String,
    pub from: u32,
    pub to: u32,
    pub length_m: f64,
    pub kind: EdgeKind,
    #[serde(default)]
    pub one_way: bool,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub waypoints: Vec<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_radius_m: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
}

/// One piece of tape centre line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Segment {
    Line {
        a: Vector2<f64>,
        b: Vector2<f64>,
    },
    /// From angle `start` about `center`, sweeping `sweep` (signed, rad; positive counter-
    /// clockwise).
    Arc {
        center: Vector2<f64>,
        radius: f64,
        start: f64,
        sweep: f64,
    },
}

impl Segment {
    pub fn length(&self) -> f64 {
        match *self {
            Segment::Line { a, b } => (b - a).norm(),
            Segment::Arc { radius, sweep, .. } => radius * sweep.abs(),
        }
    }

    /// Point at arc length `s` from the segment's start (clamped to the segment).
    pub fn point_at(&self, s: f64) -> Vector2<f64> {
        match *self {
            Segment::Line { a, b } => {
                let l = (b - a).norm();
                if l == 0.0 {
                    a
                } else {
                    a + (b - a) * (s / l).clamp(0.0, 1.0)
                }
            }
            Segment::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let t = (s / (radius * sweep.abs())).clamp(0.0, 1.0);
                let ang = start + sweep * t;
                center + Vector2::new(ang.cos(), ang.sin()) * radius
            }
        }
    }

    pub fn start(&self) -> Vector2<f64> {
        self.point_at(0.0)
    }

    pub fn end(&self) -> Vector2<f64> {
        self.point_at(f64::INFINITY)
    }

    /// Distance from `p` to the centre line.
    pub fn distance_to(&self, p: &Vector2<f64>) -> f64 {
        match *self {
            Segment::Line { a, b } => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).norm()
            }
            Segment::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let d = p - center;
                let radial = (d.norm() - radius).abs();
                let ang = d.y.atan2(d.x);
                // Angle from the start in the sweep's direction, in [0, 2π).
                let rel = ((ang - start) * sweep.signum()).rem_euclid(2.0 * PI);
                if rel <= sweep.abs() {
                    radial
                } else {
                    (p - self.start()).norm().min((p - self.end()).norm())
                }
            }
        }
    }

    /// Whether `p` is within `half_width` of the centre line (faster than
    /// [`Segment::distance_to`] for points far from an arc).
    pub fn within(&self, p: &Vector2<f64>, half_width: f64) -> bool {
        match *self {
            Segment::Line { a, b } => {
                let ab = b - a;
                let l2 = ab.norm_squared();
                let t = if l2 > 0.0 {
                    ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (p - (a + ab * t)).norm_squared() <= half_width * half_width
            }
            Segment::Arc { center, radius, .. } => {
                let r2 = (p - center).norm_squared();
                let (inner, outer) = ((radius - half_width).max(0.0), radius + half_width);
                r2 >= inner * inner && r2 <= outer * outer && self.distance_to(p) <= half_width
            }
        }
    }

    /// Axis-aligned bounding box `(min, max)`.
    pub fn bounds(&self) -> (Vector2<f64>, Vector2<f64>) {
        match *self {
            Segment::Line { a, b } => (a.inf(&b), a.sup(&b)),
            Segment::Arc { center, radius, .. } => {
                let r = Vector2::new(radius, radius);
                (center - r, center + r)
            }
        }
    }
}

/// The centre line of one edge's tape.
#[derive(Debug, Clone, PartialEq)]
pub struct Tape {
    pub segments: Vec<Segment>,
}

impl Tape {
    /// The polyline through `points` with each interior corner rounded by a tangent arc of
    /// `radius`. A fillet may take at most half of each adjacent straight segment.
    pub fn from_polyline(points: &[Vector2<f64>], radius: f64) -> Result<Tape, String> {
        if points.len() < 2 {
            return Err(format!(
                "a tape needs at least two points, got {}",
                points.len()
            ));
        }
        for (i, w) in points.windows(2).enumerate() {
            if (w[1] - w[0]).norm() < 1e-9 {
                return Err(format!("points {i} and {} coincide", i + 1));
            }
        }
        let mut segments = Vec::new();
        let mut cursor = points[0];
        for i in 1..points.len() - 1 {
            let (p0, p1, p2) = (points[i - 1], points[i], points[i + 1]);
            let (l1, l2) = ((p1 - p0).norm(), (p2 - p1).norm());
            let d1 = (p1 - p0) / l1;
            let d2 = (p2 - p1) / l2;
            let cross = d1.perp(&d2);
            let turn = cross.atan2(d1.dot(&d2));
            if turn.abs() < 1e-9 {
                continue;
            }
            if turn.abs() > PI - 1e-6 {
                return Err(format!("the tape reverses at point {i}"));
            }
            let t = radius * (turn.abs() / 2.0).tan();
            if t > 0.5 * l1 + 1e-9 || t > 0.5 * l2 + 1e-9 {
                return Err(format!(
                    "the {radius} m corner at point {i} needs {t:.3} m of each adjacent segment, more than half of them ({l1:.3} m, {l2:.3} m)"
                ));
            }
            let t1 = p1 - d1 * t;
            let t2 = p1 + d2 * t;
            let normal = if cross > 0.0 {
                Vector2::new(-d1.y, d1.x)
            } else {
                Vector2::new(d1.y, -d1.x)
            };
            let center = t1 + normal * radius;
            segments.push(Segment::Line { a: cursor, b: t1 });
            let s = t1 - center;
            segments.push(Segment::Arc {
                center,
                radius,
                start: s.y.atan2(s.x),
                sweep: turn,
            });
            cursor = t2;
        }
        segments.push(Segment::Line {
            a: cursor,
            b: points[points.len() - 1],
        });
        segments.retain(|s| s.length() > 1e-12);
        Ok(Tape { segments })
    }

    pub fn length(&self) -> f64 {
        self.segments.iter().map(Segment::length).sum()
    }

    pub fn distance_to(&self, p: &Vector2<f64>) -> f64 {
        self.segments
            .iter()
            .map(|s| s.distance_to(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Point at arc length `s` along the whole tape.
    pub fn point_at(&self, mut s: f64) -> Vector2<f64> {
        for seg in &self.segments {
            let l = seg.length();
            if s <= l {
                return seg.point_at(s);
            }
            s -= l;
        }
        self.segments.last().map_or(Vector2::zeros(), Segment::end)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct FloorRegion {
    pub name: String,
    pub material: Material,
    pub polygon: Vec<Vector2<f64>>,
    /// Bounding box `(min, max)`.
    pub bounds: (Vector2<f64>, Vector2<f64>),
}

impl FloorRegion {
    /// Even–odd point-in-polygon test.
    pub fn contains(&self, p: &Vector2<f64>) -> bool {
        let (lo, hi) = self.bounds;
        if p.x < lo.x || p.y < lo.y || p.x > hi.x || p.y > hi.y {
            return false;
        }
        let v = &self.polygon;
        let mut inside = false;
        let mut j = v.len() - 1;
        for i in 0..v.len() {
            if (v[i].y > p.y) != (v[j].y > p.y)
                && p.x < (v[j].x - v[i].x) * (p.y - v[i].y) / (v[j].y - v[i].y) + v[i].x
            {
                inside = !inside;
            }
            j = i;
        }
        inside
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Node {
    pub id: u32,
    pub position: Vector2<f64>,
    pub kind: NodeKind,
    pub name: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    pub name: String,
    /// Indices into [`Course::nodes`].
    pub from: usize,
    pub to: usize,
    pub length: f64,
    pub kind: EdgeKind,
    pub one_way: bool,
    /// The tape of a line edge.
    pub tape: Option<Tape>,
    pub note: Option<String>,
}

/// A validated course.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    pub name: String,
    pub tape_width: f64,
    /// Floor regions, drawn in order (later over earlier); outside all of them the floor is
    /// white.
    pub floor: Vec<FloorRegion>,
    pub nodes: Vec<Node>,
    pub edges: Vec<Edge>,
}

fn invalid(file: &str, key: String, expected: &str, found: impl ToString) -> ConfigError {
    ConfigError::Invalid {
        file: file.to_owned(),
        key,
        expected: expected.to_owned(),
        found: found.to_string(),
    }
}

fn point(file: &str, key: String, p: [f64; 2]) -> Result<Vector2<f64>, ConfigError> {
    if p.iter().all(|v| v.is_finite()) {
        Ok(Vector2::new(p[0], p[1]))
    } else {
        Err(invalid(
            file,
            key,
            "finite coordinates in m",
            format!("{p:?}"),
        ))
    }
}

impl Course {
    /// Parse and validate a course; `file` names the source in errors.
    pub fn parse(text: &str, file: &str) -> Result<Course, ConfigError> {
        let cfg: CourseConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            file: file.to_owned(),
            message: describe_toml_error(text, &e),
        })?;
        Course::from_config(&cfg, file)
    }

    /// Read, parse and validate a course file.
    pub fn load(path: &Path) -> Result<Course, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            file: file.clone(),
            source,
        })?;
        Course::parse(&text, &file)
    }

    /// The seed's course.
    pub fn seed() -> Course {
        Course::parse(DEFAULT_COURSE_TOML, "<embedded config/course.toml>")
            .unwrap_or_else(|e| panic!("embedded course is invalid: {e}"))
    }

    /// The small test course.
    pub fn test_course() -> Course {
        Course::parse(TEST_COURSE_TOML, "<embedded config/test_course.toml>")
            .unwrap_or_else(|e| panic!("embedded test course is invalid: {e}"))
    }

    pub fn from_config(cfg: &CourseConfig, file: &str) -> Result<Course, ConfigError> {
        let w = cfg.tape_width_m;
        if !(w.is_finite() && w > 0.0) {
            return Err(invalid(
                file,
                "tape_width_m".into(),
                "a positive width in m",
                w,
            ));
        }
        let mut floor = Vec::with_capacity(cfg.floor.len());
        for (i, f) in cfg.floor.iter().enumerate() {
            if f.polygon.len() < 3 {
                return Err(invalid(
                    file,
                    format!("floor[{i}].polygon"),
                    "at least three corners",
                    f.polygon.len(),
                ));
            }
            let polygon = f
                .polygon
                .iter()
                .enumerate()
                .map(|(k, p)| point(file, format!("floor[{i}].polygon[{k}]"), *p))
                .collect::<Result<Vec<_>, _>>()?;
            let lo = polygon
                .iter()
                .fold(Vector2::repeat(f64::INFINITY), |a, p| a.inf(p));
            let hi = polygon
                .iter()
                .fold(Vector2::repeat(f64::NEG_INFINITY), |a, p| a.sup(p));
            floor.push(FloorRegion {
                name: f.name.clone(),
                material: f.material,
                polygon,
                bounds: (lo, hi),
            });
        }

        let mut index = BTreeMap::new();
        let mut nodes = Vec::with_capacity(cfg.nodes.len());
        for (i, n) in cfg.nodes.iter().enumerate() {
            if index.insert(n.id, i).is_some() {
                return Err(invalid(
                    file,
                    format!("nodes[{i}].id"),
                    "a node id used once",
                    n.id,
                ));
            }
            nodes.push(Node {
                id: n.id,
                position: point(file, format!("nodes[{i}].position"), n.position)?,
                kind: n.kind,
                name: n.name.clone(),
            });
        }
        if nodes.is_empty() {
            return Err(invalid(file, "nodes".into(), "at least one node", 0));
        }

        let mut names = BTreeSet::new();
        let mut edges = Vec::with_capacity(cfg.edges.len());
        for (i, e) in cfg.edges.iter().enumerate() {
            let key = |k: &str| format!("edges[{i}].{k}");
            if !names.insert(e.name.clone()) {
                return Err(invalid(
                    file,
                    key("name"),
                    "an edge name used once",
                    &e.name,
                ));
            }
            let known: Vec<u32> = index.keys().copied().collect();
            let lookup = |id: u32, k: &str| {
                index.get(&id).copied().ok_or_else(|| {
                    invalid(
                        file,
                        key(k),
                        &format!("a node id of [[nodes]] ({known:?})"),
                        id,
                    )
                })
            };
            let from = lookup(e.from, "from")?;
            let to = lookup(e.to, "to")?;
            let (a, b) = (nodes[from].position, nodes[to].position);
            let straight = (b - a).norm();
            if !(e.length_m.is_finite() && e.length_m > 0.0) {
                return Err(invalid(
                    file,
                    key("length_m"),
                    "a positive length in m",
                    e.length_m,
                ));
            }
            if e.length_m < straight - LENGTH_ROUNDING_M {
                return Err(invalid(
                    file,
                    key("length_m"),
                    &format!(
                        "at least the straight distance {straight:.3} m between nodes {} and {}",
                        e.from, e.to
                    ),
                    e.length_m,
                ));
            }
            // Line edges are taped; a terrain edge is when it gives a corner radius (the line
            // runs over the seesaw, the stairs, the hump track); off-line edges never are.
            let taped = match e.kind {
                EdgeKind::Line => true,
                EdgeKind::Terrain => e.corner_radius_m.is_some(),
                EdgeKind::OffLine => {
                    if !e.waypoints.is_empty() || e.corner_radius_m.is_some() {
                        return Err(invalid(
                            file,
                            key("waypoints"),
                            "no tape geometry on an off-line edge",
                            format!("{} waypoints", e.waypoints.len()),
                        ));
                    }
                    false
                }
            };
            let tape = if taped {
                let radius = e.corner_radius_m.unwrap_or(MIN_TAPE_RADIUS_M);
                if !(radius.is_finite() && radius >= MIN_TAPE_RADIUS_M) {
                    return Err(invalid(
                        file,
                        key("corner_radius_m"),
                        &format!(
                            "a radius of at least {MIN_TAPE_RADIUS_M} m (no sharper curve on the course)"
                        ),
                        radius,
                    ));
                }
                let mut pts = vec![a];
                for (k, p) in e.waypoints.iter().enumerate() {
                    pts.push(point(file, format!("edges[{i}].waypoints[{k}]"), *p)?);
                }
                pts.push(b);
                let tape = Tape::from_polyline(&pts, radius)
                    .map_err(|why| invalid(file, key("waypoints"), "a tape polyline of at least two distinct points whose corners fit their radius", why))?;
                let l = tape.length();
                if (l - e.length_m).abs() > TAPE_LENGTH_TOLERANCE * e.length_m {
                    return Err(invalid(
                        file,
                        key("waypoints"),
                        &format!(
                            "a tape within {:.0} % of length_m = {} m",
                            TAPE_LENGTH_TOLERANCE * 100.0,
                            e.length_m
                        ),
                        format!("a tape of {l:.3} m"),
                    ));
                }
                Some(tape)
            } else {
                None
            };
            edges.push(Edge {
                name: e.name.clone(),
                from,
                to,
                length: e.length_m,
                kind: e.kind,
                one_way: e.one_way,
                tape,
                note: e.note.clone(),
            });
        }

        let course = Course {
            name: cfg.name.clone(),
            tape_width: w,
            floor,
            nodes,
            edges,
        };
        // Every node reachable from the start over directed edges.
        let start = course
            .nodes
            .iter()
            .position(|n| n.kind == NodeKind::Start)
            .unwrap_or(0);
        let mut seen = vec![false; course.nodes.len()];
        let mut queue = VecDeque::from([start]);
        seen[start] = true;
        while let Some(n) = queue.pop_front() {
            for (next, _) in course.successors(n) {
                if !seen[next] {
                    seen[next] = true;
                    queue.push_back(next);
                }
            }
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(invalid(
                file,
                format!("nodes[{i}]"),
                &format!(
                    "a node reachable from the start node {}",
                    course.nodes[start].id
                ),
                format!("node {} has no route to it", course.nodes[i].id),
            ));
        }
        Ok(course)
    }

    /// Index of the node with this id.
    pub fn node_index(&self, id: u32) -> Option<usize> {
        self.nodes.iter().position(|n| n.id == id)
    }

    /// Nodes reachable from node index `n` in one edge, with the edge index.
    pub fn successors(&self, n: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.edges.iter().enumerate().filter_map(move |(i, e)| {
            if e.from == n {
                Some((e.to, i))
            } else if e.to == n && !e.one_way {
                Some((e.from, i))
            } else {
                None
            }
        })
    }

    /// The floor's material at a point (the last region containing it; white outside all).
    pub fn material_at(&self, p: &Vector2<f64>) -> Material {
        self.floor
            .iter()
            .rev()
            .find(|r| r.contains(p))
            .map_or(Material::White, |r| r.material)
    }

    /// Whether a floor point is on tape.
    pub fn on_tape(&self, p: &Vector2<f64>) -> bool {
        let half = self.tape_width / 2.0;
        self.edges
            .iter()
            .filter_map(|e| e.tape.as_ref())
            .flat_map(|t| t.segments.iter())
            .any(|s| s.distance_to(p) <= half)
    }

    /// All tape segments, each with the index of its edge.
    pub fn tape_segments(&self) -> impl Iterator<Item = (usize, &Segment)> {
        self.edges
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.tape.as_ref().map(|t| (i, t)))
            .flat_map(|(i, t)| t.segments.iter().map(move |s| (i, s)))
    }
}
