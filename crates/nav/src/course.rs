//! The course file: floor regions, nodes, edges and tape (TOML), shared by navigation and the
//! simulator.
//!
//! A line edge's tape (and a terrain edge's, when it gives `corner_radius_m`) is the polyline
//! `from → waypoints… → to` with every interior corner rounded by a tangent arc of
//! `corner_radius_m` (the course has no curve under 0.5 m radius,
//! seed §2). An edge may carry its command queues (`[[edges.commands]]` for `from → to`,
//! `[[edges.reverse_commands]]` for `to → from`; see [`crate::transfer`]); commands are checked
//! on load (required and forbidden keys per action, positive distances and times, a
//! `turn_to_edge` edge that touches the queue's start node). The seed's course is embedded as
//! [`DEFAULT_COURSE_TOML`], a small test course as [`TEST_COURSE_TOML`].

use std::collections::{BTreeMap, BTreeSet, VecDeque};
use std::f64::consts::PI;
use std::path::Path;

use hexapod_kinematics::ConfigError;
use hexapod_kinematics::config::describe_toml_error;
use hexapod_kinematics::nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::transfer::{
    Action, ActionKind, CommandConfig, EdgeEnd, QueuedCommand, StopCriterion, default_queue,
};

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
    /// Terrain above (or below) the flat floor: ramps, blocks, steps and hump fields.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub terrain: Vec<TerrainConfig>,
}

/// A piece of terrain (`[[terrain]]` in the course file, SPEC §7: the 9° ramp up, the 15° ramp
/// or the 0.40 m × 0.11 m stairs down, a 2 cm edge, the hump track). Only the rapier model
/// builds it; the thesis model, the renderer and navigation treat the floor as flat. World
/// frame, SI units; a heading is the direction of travel across the piece, rad from +x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TerrainConfig {
    Ramp(RampConfig),
    Block(BlockConfig),
    Steps(StepsConfig),
    Humps(HumpsConfig),
}

/// An inclined plane of `length_m` horizontal run from `start`, rising (`slope_rad` > 0) or
/// falling from the height `base_z_m`; solid down to the floor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RampConfig {
    pub start: [f64; 2],
    pub heading_rad: f64,
    pub length_m: f64,
    pub width_m: f64,
    pub slope_rad: f64,
    #[serde(default)]
    pub base_z_m: f64,
}

/// A flat-topped block (a platform, or a step edge) centred on `center`, `size_m` along and
/// across `heading_rad`, its top at `height_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockConfig {
    pub center: [f64; 2],
    pub size_m: [f64; 2],
    #[serde(default)]
    pub heading_rad: f64,
    pub height_m: f64,
}

/// Stairs: `count` treads of `run_m` from `start` along `heading_rad`, tread i's top at
/// `base_z_m + (i + 1) rise_m` (a negative rise goes down).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepsConfig {
    pub start: [f64; 2],
    pub heading_rad: f64,
    pub width_m: f64,
    pub count: u32,
    pub run_m: f64,
    pub rise_m: f64,
    #[serde(default)]
    pub base_z_m: f64,
}

/// A field of humps and holes replacing the floor over an axis-aligned rectangle: each bump
/// `[x, y, radius, height]` (relative to `center`) is a raised-cosine hump, or a hole when its
/// height is negative, sampled on a grid of `cell_m`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HumpsConfig {
    pub center: [f64; 2],
    pub size_m: [f64; 2],
    #[serde(default = "default_hump_cell")]
    pub cell_m: f64,
    pub bumps: Vec<[f64; 4]>,
}

fn default_hump_cell() -> f64 {
    0.01
}

impl HumpsConfig {
    /// Height of the field at `(x, y)` relative to its centre (the floor is 0): the sum of the
    /// bumps' raised cosines `h (1 + cos(π r / R)) / 2` for `r < R`.
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        self.bumps
            .iter()
            .map(|&[bx, by, r, h]| {
                let d = ((x - bx).powi(2) + (y - by).powi(2)).sqrt();
                if d < r {
                    h * (1.0 + (PI * d / r).cos()) / 2.0
                } else {
                    0.0
                }
            })
            .sum()
    }
}

impl TerrainConfig {
    /// Check every number; `key` is the piece's place in the file (`terrain[i]`).
    fn validate(&self, file: &str, key: &str) -> Result<(), ConfigError> {
        let finite = |name: &str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(invalid(file, format!("{key}.{name}"), "a finite number", v))
            }
        };
        let positive = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    file,
                    format!("{key}.{name}"),
                    "a positive length in m",
                    v,
                ))
            }
        };
        let height = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(invalid(
                    file,
                    format!("{key}.{name}"),
                    "a height in m at or above the floor",
                    v,
                ))
            }
        };
        match self {
            TerrainConfig::Ramp(r) => {
                r.start.iter().try_for_each(|&v| finite("start", v))?;
                finite("heading_rad", r.heading_rad)?;
                positive("length_m", r.length_m)?;
                positive("width_m", r.width_m)?;
                height("base_z_m", r.base_z_m)?;
                if !(r.slope_rad.is_finite() && r.slope_rad.abs() < PI / 4.0) {
                    return Err(invalid(
                        file,
                        format!("{key}.slope_rad"),
                        "a slope between −π/4 and π/4 rad",
                        r.slope_rad,
                    ));
                }
                // A derived height may round a tenth of a millimetre below the floor.
                height(
                    "end height",
                    r.base_z_m + r.length_m * r.slope_rad.tan() + 1e-4,
                )
            }
            TerrainConfig::Block(b) => {
                b.center.iter().try_for_each(|&v| finite("center", v))?;
                b.size_m.iter().try_for_each(|&v| positive("size_m", v))?;
                finite("heading_rad", b.heading_rad)?;
                positive("height_m", b.height_m)
            }
            TerrainConfig::Steps(s) => {
                s.start.iter().try_for_each(|&v| finite("start", v))?;
                finite("heading_rad", s.heading_rad)?;
                positive("width_m", s.width_m)?;
                positive("run_m", s.run_m)?;
                finite("rise_m", s.rise_m)?;
                height("base_z_m", s.base_z_m)?;
                if s.count == 0 || s.count > 100 {
                    return Err(invalid(
                        file,
                        format!("{key}.count"),
                        "between 1 and 100 steps",
                        s.count,
                    ));
                }
                height(
                    "last step height",
                    s.base_z_m + f64::from(s.count) * s.rise_m + 1e-4,
                )
            }
            TerrainConfig::Humps(h) => {
                h.center.iter().try_for_each(|&v| finite("center", v))?;
                h.size_m.iter().try_for_each(|&v| positive("size_m", v))?;
                positive("cell_m", h.cell_m)?;
                let cells = (h.size_m[0] / h.cell_m).ceil() * (h.size_m[1] / h.cell_m).ceil();
                if cells > 4.0e6 {
                    return Err(invalid(
                        file,
                        format!("{key}.cell_m"),
                        "at most 4 million cells over the field",
                        format!("{cells} cells"),
                    ));
                }
                for (j, b) in h.bumps.iter().enumerate() {
                    b.iter()
                        .try_for_each(|&v| finite(&format!("bumps[{j}]"), v))?;
                    positive(&format!("bumps[{j}] radius"), b[2])?;
                }
                Ok(())
            }
        }
    }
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
    /// Command queue for travelling `from → to` (seed §14.5); empty: the default queue.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub commands: Vec<CommandConfig>,
    /// Command queue for travelling `to → from` (two-way edges only); empty: the default queue.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub reverse_commands: Vec<CommandConfig>,
}

/// For the segment from `a` to `b`: its vector, squared length, and the parameter in [0, 1] of
/// its point nearest `p`.
fn line_param(a: &Vector2<f64>, b: &Vector2<f64>, p: &Vector2<f64>) -> (Vector2<f64>, f64, f64) {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (ab, l2, t)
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

    /// Unit tangent at arc length `s` (clamped), in the segment's direction of travel.
    pub fn direction_at(&self, s: f64) -> Vector2<f64> {
        match *self {
            Segment::Line { a, b } => (b - a).try_normalize(0.0).unwrap_or(Vector2::x()),
            Segment::Arc {
                radius,
                start,
                sweep,
                ..
            } => {
                let t = (s / (radius * sweep.abs())).clamp(0.0, 1.0);
                let ang = start + sweep * t;
                Vector2::new(-ang.sin(), ang.cos()) * sweep.signum()
            }
        }
    }

    pub fn end(&self) -> Vector2<f64> {
        self.point_at(f64::INFINITY)
    }

    /// Distance from `p` to the centre line.
    pub fn distance_to(&self, p: &Vector2<f64>) -> f64 {
        match *self {
            Segment::Line { a, b } => {
                let (ab, _, t) = line_param(&a, &b, p);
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

    /// The arc length of the centre line's point nearest `p` (in `[0, length]`) and the
    /// distance to it.
    pub fn project(&self, p: &Vector2<f64>) -> (f64, f64) {
        match *self {
            Segment::Line { a, b } => {
                let (ab, l2, t) = line_param(&a, &b, p);
                (t * l2.sqrt(), (p - (a + ab * t)).norm())
            }
            Segment::Arc {
                center,
                radius,
                start,
                sweep,
            } => {
                let d = p - center;
                let ang = d.y.atan2(d.x);
                let rel = ((ang - start) * sweep.signum()).rem_euclid(2.0 * PI);
                if rel <= sweep.abs() {
                    (rel * radius, (d.norm() - radius).abs())
                } else {
                    let (ds, de) = ((p - self.start()).norm(), (p - self.end()).norm());
                    if ds <= de {
                        (0.0, ds)
                    } else {
                        (self.length(), de)
                    }
                }
            }
        }
    }

    /// Whether `p` is within `half_width` of the centre line (faster than
    /// [`Segment::distance_to`] for points far from an arc).
    pub fn within(&self, p: &Vector2<f64>, half_width: f64) -> bool {
        match *self {
            Segment::Line { a, b } => {
                let (ab, _, t) = line_param(&a, &b, p);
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

    /// The tape's bends that turn by at least `min_turn_rad`, in order along it: where each
    /// starts and ends (arc length from the tape's first point, m) and its signed turn (rad,
    /// positive counter-clockwise).
    pub fn bends(&self, min_turn_rad: f64) -> Vec<Bend> {
        let mut out = Vec::new();
        let mut offset = 0.0;
        for seg in &self.segments {
            let l = seg.length();
            if let Segment::Arc { sweep, .. } = seg
                && sweep.abs() >= min_turn_rad
            {
                out.push(Bend {
                    start_m: offset,
                    end_m: offset + l,
                    turn_rad: *sweep,
                });
            }
            offset += l;
        }
        out
    }

    pub fn distance_to(&self, p: &Vector2<f64>) -> f64 {
        self.segments
            .iter()
            .map(|s| s.distance_to(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// The arc length along the whole tape of its point nearest `p`, and the distance to it.
    pub fn project(&self, p: &Vector2<f64>) -> (f64, f64) {
        let mut offset = 0.0;
        let mut best = (0.0, f64::INFINITY);
        for seg in &self.segments {
            let (s, d) = seg.project(p);
            if d < best.1 {
                best = (offset + s, d);
            }
            offset += seg.length();
        }
        best
    }

    /// Unit tangent at arc length `s` along the whole tape (clamped to the tape).
    pub fn direction_at(&self, mut s: f64) -> Vector2<f64> {
        for seg in &self.segments {
            let l = seg.length();
            if s <= l {
                return seg.direction_at(s);
            }
            s -= l;
        }
        self.end_direction()
    }

    /// Unit tangent where the tape leaves its first point.
    pub fn start_direction(&self) -> Vector2<f64> {
        self.segments
            .first()
            .map_or(Vector2::x(), |s| s.direction_at(0.0))
    }

    /// Unit tangent where the tape reaches its last point.
    pub fn end_direction(&self) -> Vector2<f64> {
        self.segments
            .last()
            .map_or(Vector2::x(), |s| s.direction_at(f64::INFINITY))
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

/// A bend of a tape (one of its arcs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bend {
    /// Arc length from the tape's first point where the bend starts, m.
    pub start_m: f64,
    /// … and where it ends, m.
    pub end_m: f64,
    /// Its turn, rad (positive counter-clockwise, travelling from the tape's first point).
    pub turn_rad: f64,
}

impl Bend {
    /// The bend's middle, m along the tape.
    pub fn middle_m(&self) -> f64 {
        0.5 * (self.start_m + self.end_m)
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
    /// The course file's queue for `from → to`; empty when the edge uses the default queue.
    pub commands: Vec<QueuedCommand>,
    /// The course file's queue for `to → from`; empty when the edge uses the default queue.
    pub reverse_commands: Vec<QueuedCommand>,
}

/// One edge travelled in one direction (indices into [`Course::edges`] and [`Course::nodes`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Traversal {
    pub edge: usize,
    pub from: usize,
    pub to: usize,
}

impl Traversal {
    /// Whether the edge is travelled in its file direction (`from → to`).
    pub fn is_forward(&self, course: &Course) -> bool {
        course
            .edges
            .get(self.edge)
            .is_some_and(|e| e.from == self.from && e.to == self.to)
    }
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
    /// Terrain pieces, validated (see [`TerrainConfig`]).
    pub terrain: Vec<TerrainConfig>,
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
                commands: Vec::new(),
                reverse_commands: Vec::new(),
            });
        }

        for (i, t) in cfg.terrain.iter().enumerate() {
            t.validate(file, &format!("terrain[{i}]"))?;
        }
        let mut course = Course {
            name: cfg.name.clone(),
            tape_width: w,
            floor,
            nodes,
            edges,
            terrain: cfg.terrain.clone(),
        };
        // Command queues refer to edges by name, so they are checked once all edges are known.
        for (i, e) in cfg.edges.iter().enumerate() {
            let (from, to) = (course.edges[i].from, course.edges[i].to);
            let fwd = parse_queue(&course, file, i, "commands", &e.commands, from)?;
            if !e.reverse_commands.is_empty() && e.one_way {
                return Err(invalid(
                    file,
                    format!("edges[{i}].reverse_commands"),
                    "no reverse queue on a one-way edge",
                    format!("{} commands", e.reverse_commands.len()),
                ));
            }
            let rev = parse_queue(
                &course,
                file,
                i,
                "reverse_commands",
                &e.reverse_commands,
                to,
            )?;
            course.edges[i].commands = fwd;
            course.edges[i].reverse_commands = rev;
        }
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

    /// Index of the edge with this name.
    pub fn edge_index(&self, name: &str) -> Option<usize> {
        self.edges.iter().position(|e| e.name == name)
    }

    /// Number of tape ends at node index `n` (a tape whose both ends are at `n` counts twice).
    pub fn tape_degree(&self, n: usize) -> usize {
        self.edges
            .iter()
            .filter(|e| e.tape.is_some())
            .map(|e| usize::from(e.from == n) + usize::from(e.to == n))
            .sum()
    }

    /// What the robot observes at node index `n`: a crossroad where three or more tapes meet,
    /// the line's end at a single tape, nothing special where two meet.
    pub fn edge_end(&self, n: usize) -> EdgeEnd {
        match self.tape_degree(n) {
            0 => EdgeEnd::Untaped,
            1 => EdgeEnd::LineEnd,
            2 => EdgeEnd::PassThrough,
            _ => EdgeEnd::Crossroad,
        }
    }

    /// Whether node index `n` is seen as a crossroad (three or more tapes meet there).
    pub fn is_crossroad(&self, n: usize) -> bool {
        self.edge_end(n) == EdgeEnd::Crossroad
    }

    /// Heading (rad, world frame, counter-clockwise from +x) in which edge `edge` leaves node
    /// index `node`: the tape's tangent there, or the straight line to the other node for an
    /// edge without tape. `None` when the edge does not touch the node.
    pub fn departure_heading(&self, edge: usize, node: usize) -> Option<f64> {
        let e = self.edges.get(edge)?;
        let d = if e.from == node {
            match &e.tape {
                Some(t) => t.start_direction(),
                None => self.nodes[e.to].position - self.nodes[e.from].position,
            }
        } else if e.to == node {
            match &e.tape {
                Some(t) => -t.end_direction(),
                None => self.nodes[e.from].position - self.nodes[e.to].position,
            }
        } else {
            return None;
        };
        Some(d.y.atan2(d.x))
    }

    /// The first taped edge at node index `node` (at a dead end, its one tape).
    pub fn tape_at(&self, node: usize) -> Option<usize> {
        self.edges
            .iter()
            .position(|x| x.tape.is_some() && (x.from == node || x.to == node))
    }

    /// How far the tape of edge `edge` runs straight from node index `node` (within 0.1 rad of
    /// its departure heading), m, in steps of 5 cm; 0 without tape.
    pub fn straight_run(&self, edge: usize, node: usize) -> f64 {
        let Some(e) = self.edges.get(edge) else {
            return 0.0;
        };
        let Some(tape) = &e.tape else {
            return 0.0;
        };
        let len = tape.length();
        let from_start = e.from == node;
        let dir = |s: f64| {
            if from_start {
                tape.direction_at(s)
            } else {
                -tape.direction_at(len - s)
            }
        };
        let d0 = dir(0.0);
        let mut s = 0.0;
        while s + 0.05 <= len && dir(s + 0.05).angle(&d0) <= 0.1 {
            s += 0.05;
        }
        s
    }

    /// Heading (rad, world frame) in which edge `edge` arrives at node index `node`.
    pub fn arrival_heading(&self, edge: usize, node: usize) -> Option<f64> {
        // Arriving is leaving backwards.
        Some(wrap_angle(self.departure_heading(edge, node)? + PI))
    }

    /// The command queue for one traversal: the course file's, or the default queue
    /// ([`default_queue`]).
    pub fn queue(&self, t: Traversal) -> Vec<QueuedCommand> {
        let Some(e) = self.edges.get(t.edge) else {
            return Vec::new();
        };
        let explicit = if t.is_forward(self) {
            &e.commands
        } else {
            &e.reverse_commands
        };
        if !explicit.is_empty() {
            return explicit.clone();
        }
        let straight = (self.nodes[t.to].position - self.nodes[t.from].position).norm();
        if e.tape.is_none()
            && self.edge_end(t.to) == EdgeEnd::LineEnd
            && let Some(k) = self.tape_at(t.to)
            && let Some(h) = self.departure_heading(k, t.to)
        {
            let (a, b) = (self.nodes[t.from].position, self.nodes[t.to].position);
            let straight_run = self.straight_run(k, t.to);
            if let Some(q) = crate::transfer::blind_across_queue(
                [a.x, a.y],
                [b.x, b.y],
                [h.cos(), h.sin()],
                straight_run,
            ) {
                return q;
            }
        }
        default_queue(
            t.edge,
            e.tape.is_some(),
            e.length,
            straight,
            self.edge_end(t.to),
        )
    }

    /// All tape segments, each with the index of its edge.
    /// Distance from `p` to the nearest tape (its centre line), m; infinite without tape.
    /// Segments whose bounding box is farther than the nearest found so far are skipped.
    pub fn tape_distance(&self, p: &Vector2<f64>) -> f64 {
        let mut best = f64::INFINITY;
        for (_, seg) in self.tape_segments() {
            let (lo, hi) = seg.bounds();
            let dx = (lo.x - p.x).max(p.x - hi.x).max(0.0);
            let dy = (lo.y - p.y).max(p.y - hi.y).max(0.0);
            if dx * dx + dy * dy < best * best {
                best = best.min(seg.distance_to(p));
            }
        }
        best
    }

    pub fn tape_segments(&self) -> impl Iterator<Item = (usize, &Segment)> {
        self.edges
            .iter()
            .enumerate()
            .filter_map(|(i, e)| e.tape.as_ref().map(|t| (i, t)))
            .flat_map(|(i, t)| t.segments.iter().map(move |s| (i, s)))
    }
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI { w - 2.0 * PI } else { w }
}

/// Validate one edge's command queue; `start` is the node index the queue starts at.
fn parse_queue(
    course: &Course,
    file: &str,
    edge: usize,
    field: &str,
    cmds: &[CommandConfig],
    start: usize,
) -> Result<Vec<QueuedCommand>, ConfigError> {
    let mut out = Vec::with_capacity(cmds.len());
    for (k, c) in cmds.iter().enumerate() {
        let key = |name: &str| format!("edges[{edge}].{field}[{k}].{name}");
        let positive = |v: Option<f64>, name: &str, what: &str| -> Result<(), ConfigError> {
            match v {
                Some(x) if !(x.is_finite() && x > 0.0) => {
                    Err(invalid(file, key(name), &format!("a positive {what}"), x))
                }
                _ => Ok(()),
            }
        };
        positive(c.max_distance_m, "max_distance_m", "distance in m")?;
        positive(c.max_time_s, "max_time_s", "time in s")?;
        match c.until {
            Some(StopCriterion::DistanceM(x)) => positive(Some(x), "until", "distance in m")?,
            Some(StopCriterion::TimeS(x)) => positive(Some(x), "until", "time in s")?,
            _ => {}
        }
        let forbid = |present: bool, name: &str| -> Result<(), ConfigError> {
            if present {
                Err(invalid(
                    file,
                    key(name),
                    &format!("no `{name}` for the action {:?}", c.action),
                    "a value",
                ))
            } else {
                Ok(())
            }
        };
        let require_until = || {
            c.until.ok_or_else(|| {
                invalid(
                    file,
                    key("until"),
                    "a stop criterion (distance_m, time_s, line_lost, line_found, crossroad)",
                    "none",
                )
            })
        };
        let self_ending = matches!(
            c.action,
            ActionKind::Turn | ActionKind::TurnToEdge | ActionKind::StopOnLine
        );
        if self_ending {
            forbid(c.until.is_some(), "until")?;
        }
        if c.action != ActionKind::Turn {
            forbid(c.angle_rad.is_some(), "angle_rad")?;
        }
        if c.action != ActionKind::TurnToEdge {
            forbid(c.edge.is_some(), "edge")?;
        }
        let (action, until) = match c.action {
            ActionKind::FollowLine => (Action::FollowLine, Some(require_until()?)),
            ActionKind::WalkBlind => (Action::WalkBlind, Some(require_until()?)),
            ActionKind::SeekLine => (
                Action::SeekLine,
                Some(c.until.unwrap_or(StopCriterion::LineFound)),
            ),
            ActionKind::StopOnLine => (Action::StopOnLine, None),
            ActionKind::Turn => {
                let a = c.angle_rad.ok_or_else(|| {
                    invalid(file, key("angle_rad"), "a turn angle in rad", "none")
                })?;
                if !(a.is_finite() && a.abs() <= 2.0 * PI) {
                    return Err(invalid(
                        file,
                        key("angle_rad"),
                        "an angle within ±2π rad",
                        a,
                    ));
                }
                (Action::Turn { angle_rad: a }, None)
            }
            ActionKind::TurnToEdge => {
                let name = c.edge.as_deref().ok_or_else(|| {
                    invalid(file, key("edge"), "the name of an edge to face", "none")
                })?;
                let target = course.edge_index(name).ok_or_else(|| {
                    invalid(file, key("edge"), "the name of an edge of [[edges]]", name)
                })?;
                if course.departure_heading(target, start).is_none() {
                    return Err(invalid(
                        file,
                        key("edge"),
                        &format!(
                            "an edge that touches node {} (where this queue starts)",
                            course.nodes[start].id
                        ),
                        name,
                    ));
                }
                (Action::TurnToEdge { edge: target }, None)
            }
        };
        out.push(QueuedCommand {
            action,
            until,
            max_distance_m: c.max_distance_m,
            max_time_s: c.max_time_s,
            done_at_bound: false,
            min_distance_m: None,
        });
    }
    Ok(out)
}
