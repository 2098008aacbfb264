//! Courses nobody tuned for: a generator of valid course files under the seed's rules.
//!
//! A course is drawn on a jittered grid: a random connected set of grid points, joined by a
//! random spanning tree and a few extra links (which make loops, tees and four-way crosses).
//! Where only two links meet at a grid point the tape runs through it as one edge with a
//! rounded corner, so the junctions of the course are its crossroads (3 or 4 branches) and
//! its dead ends (1). On top of that:
//! - goals sit on lines: nodes inserted in the middle of straight stretches of tape, where
//!   nothing is seen and the goal is reached by the estimate along the tape;
//! - the start is such a node too, the robot placed on the line facing along it;
//! - an off-line edge joins two dead ends 1–2 m apart, walked blind;
//! - the floor is white with grey and brown regions;
//! - no terrain: ramps, steps and humps only exist in the rapier model, and a generated course
//!   runs on both.
//!
//! Every rule the loader checks holds by construction: tape corners no sharper than
//! [`MIN_TAPE_RADIUS_M`], tape lengths within tolerance of the stated length, every node
//! reachable. [`generate`] is deterministic per seed, and its output always loads (property
//! tests).

use std::collections::BTreeSet;

use hexapod_kinematics::nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::course::{
    Course, CourseConfig, EdgeConfig, EdgeKind, FloorConfig, Material, NodeConfig, NodeKind, Tape,
};

/// What to generate.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GeneratorConfig {
    /// The floor's size, m (x, y).
    pub size_m: [f64; 2],
    /// Grid points (junctions and corners) to use, at most what fits.
    pub nodes: usize,
    /// Grid spacing, m: junctions this far apart (the seed's crossroads are 0.8–3 m apart).
    pub spacing_m: f64,
    /// Each grid point moved by up to this much in x and y, m: branches meet at other angles
    /// than right ones.
    pub jitter_m: f64,
    /// Extra links beyond the spanning tree, as a fraction of the possible ones.
    pub loop_fraction: f64,
    /// Goal nodes placed on lines.
    pub line_goals: usize,
    /// Corner radius of the tape, m (≥ [`MIN_TAPE_RADIUS_M`]).
    pub corner_radius_m: f64,
}

pub use crate::course::MIN_TAPE_RADIUS_M;

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            size_m: [8.0, 6.0],
            nodes: 12,
            spacing_m: 1.8,
            jitter_m: 0.1,
            loop_fraction: 0.3,
            line_goals: 2,
            corner_radius_m: 0.5,
        }
    }
}

/// Why a course cannot be generated.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum GenerateError {
    #[error("course generator: {key}: expected {expected}, found {found}")]
    Invalid {
        key: &'static str,
        expected: &'static str,
        found: String,
    },
    /// A generated course that the loader refuses: a bug of the generator.
    #[error("course generator: the course of seed {seed} does not load: {message}")]
    Refused { seed: u64, message: String },
}

/// A small deterministic generator (SplitMix64): the course depends on the seed alone, not on
/// a library's algorithm.
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize % n.max(1)
    }
}

fn check(cfg: &GeneratorConfig) -> Result<(), GenerateError> {
    let bad = |key, expected, found: String| {
        Err(GenerateError::Invalid {
            key,
            expected,
            found,
        })
    };
    if !cfg
        .size_m
        .iter()
        .all(|v| v.is_finite() && *v >= 2.0 && *v <= 100.0)
    {
        return bad("size", "2–100 m each way", format!("{:?}", cfg.size_m));
    }
    if !(cfg.spacing_m.is_finite() && (1.2..=5.0).contains(&cfg.spacing_m)) {
        return bad("spacing", "1.2–5 m", cfg.spacing_m.to_string());
    }
    if !(cfg.jitter_m.is_finite() && cfg.jitter_m >= 0.0 && cfg.jitter_m <= 0.1 * cfg.spacing_m) {
        return bad("jitter", "0 to 0.1 × the spacing", cfg.jitter_m.to_string());
    }
    if !(cfg.corner_radius_m.is_finite()
        && cfg.corner_radius_m >= MIN_TAPE_RADIUS_M
        && cfg.corner_radius_m <= 0.3 * cfg.spacing_m)
    {
        return bad(
            "corner radius",
            "0.5 m to 0.3 × the spacing",
            cfg.corner_radius_m.to_string(),
        );
    }
    if !(cfg.loop_fraction.is_finite() && (0.0..=1.0).contains(&cfg.loop_fraction)) {
        return bad("loop fraction", "0–1", cfg.loop_fraction.to_string());
    }
    // The worst corner: the shortest segment between two grid points moved towards each other,
    // turning by the most the jitter allows; its fillet must fit in half a segment.
    let shortest = cfg.spacing_m - 2.0 * std::f64::consts::SQRT_2 * cfg.jitter_m;
    let turn = std::f64::consts::FRAC_PI_2
        + 2.0 * (2.0 * cfg.jitter_m / (cfg.spacing_m - 2.0 * cfg.jitter_m)).atan();
    if cfg.corner_radius_m * (0.5 * turn).tan() > 0.5 * shortest {
        return bad(
            "corner radius",
            "a radius whose fillet fits the grid's shortest segment (less jitter or radius, or more spacing)",
            cfg.corner_radius_m.to_string(),
        );
    }
    if cfg.nodes < 3 || cfg.nodes > 400 {
        return bad("nodes", "3–400", cfg.nodes.to_string());
    }
    if cfg.line_goals > 20 {
        return bad("line goals", "0–20", cfg.line_goals.to_string());
    }
    Ok(())
}

/// A course under the seed's rules, from `seed`; see the module's doc.
pub fn generate(seed: u64, cfg: &GeneratorConfig) -> Result<CourseConfig, GenerateError> {
    check(cfg)?;
    let mut rng = Rng(seed ^ 0x00C0_05E5_EED5);
    let margin = 0.8;
    let cols = (((cfg.size_m[0] - 2.0 * margin) / cfg.spacing_m).floor() as usize + 1).max(2);
    let rows = (((cfg.size_m[1] - 2.0 * margin) / cfg.spacing_m).floor() as usize + 1).max(2);
    let n_grid = cols * rows;
    let at = |c: usize, r: usize| r * cols + c;
    let mut pos: Vec<Vector2<f64>> = (0..n_grid)
        .map(|i| {
            Vector2::new(
                margin + (i % cols) as f64 * cfg.spacing_m,
                margin + (i / cols) as f64 * cfg.spacing_m,
            )
        })
        .collect();
    for p in &mut pos {
        p.x = round_mm(p.x + rng.range(-cfg.jitter_m, cfg.jitter_m));
        p.y = round_mm(p.y + rng.range(-cfg.jitter_m, cfg.jitter_m));
    }
    let neighbours = |i: usize| {
        let (c, r) = (i % cols, i / cols);
        let mut v = Vec::with_capacity(4);
        if c > 0 {
            v.push(at(c - 1, r));
        }
        if c + 1 < cols {
            v.push(at(c + 1, r));
        }
        if r > 0 {
            v.push(at(c, r - 1));
        }
        if r + 1 < rows {
            v.push(at(c, r + 1));
        }
        v
    };

    // A random spanning tree grown over `nodes` grid points (Prim's with random picks), then
    // extra links among the chosen points.
    let want = cfg.nodes.min(n_grid);
    let mut chosen = vec![false; n_grid];
    let first = rng.below(n_grid);
    chosen[first] = true;
    let mut count = 1;
    let mut links: BTreeSet<(usize, usize)> = BTreeSet::new();
    let key = |a: usize, b: usize| (a.min(b), a.max(b));
    while count < want {
        let frontier: Vec<(usize, usize)> = (0..n_grid)
            .filter(|&i| chosen[i])
            .flat_map(|i| neighbours(i).into_iter().map(move |j| (i, j)))
            .filter(|&(_, j)| !chosen[j])
            .collect();
        if frontier.is_empty() {
            break;
        }
        let (i, j) = frontier[rng.below(frontier.len())];
        chosen[j] = true;
        count += 1;
        links.insert(key(i, j));
    }
    let extra: Vec<(usize, usize)> = (0..n_grid)
        .filter(|&i| chosen[i])
        .flat_map(|i| neighbours(i).into_iter().map(move |j| key(i, j)))
        .filter(|&(a, b)| chosen[a] && chosen[b])
        .collect::<BTreeSet<_>>()
        .into_iter()
        .filter(|k| !links.contains(k))
        .collect();
    for k in extra {
        if rng.unit() < cfg.loop_fraction {
            links.insert(k);
        }
    }
    // A course that is one ring of two-link points has no junction to start its edges from:
    // open it into a line with two dead ends.
    let mut degree = vec![0usize; n_grid];
    for &(a, b) in &links {
        degree[a] += 1;
        degree[b] += 1;
    }
    if (0..n_grid).all(|i| !chosen[i] || degree[i] == 2)
        && let Some(&k) = links.iter().next_back()
    {
        links.remove(&k);
    }
    let mut adj: Vec<Vec<usize>> = vec![Vec::new(); n_grid];
    for &(a, b) in &links {
        adj[a].push(b);
        adj[b].push(a);
    }
    // Junctions: grid points where 1, 3 or 4 links meet (a ring of two-link points only was
    // opened above, so every chain runs from a junction to a junction).
    let junction = |i: usize| adj[i].len() != 2;

    // Chains of links between junctions, each a polyline of grid points.
    let mut used: BTreeSet<(usize, usize)> = BTreeSet::new();
    let mut chains: Vec<Vec<usize>> = Vec::new();
    let starts: Vec<usize> = (0..n_grid)
        .filter(|&i| chosen[i] && junction(i) && !adj[i].is_empty())
        .collect();
    let walk = |start: usize, next: usize, used: &mut BTreeSet<(usize, usize)>| {
        let mut chain = vec![start, next];
        used.insert(key(start, next));
        let (mut prev, mut cur) = (start, next);
        while !junction(cur) && cur != start {
            let Some(&n) = adj[cur].iter().find(|&&n| n != prev) else {
                break;
            };
            used.insert(key(cur, n));
            chain.push(n);
            prev = cur;
            cur = n;
        }
        chain
    };
    for &s in &starts {
        for &n in &adj[s].clone() {
            if !used.contains(&key(s, n)) {
                chains.push(walk(s, n, &mut used));
            }
        }
    }

    // Polylines in metres, and where they may be cut: straight stretches long enough for a
    // node in their middle with no fillet reaching it.
    let r = cfg.corner_radius_m;
    let lines: Vec<Vec<Vector2<f64>>> = chains
        .iter()
        .map(|c| c.iter().map(|&i| pos[i]).collect())
        .collect();
    // A chain that leaves a junction and comes back to it is cut by a node on the line: an
    // edge does not join a node to itself.
    let mut cuts: Vec<(usize, CutKind)> = Vec::new();
    for (k, l) in lines.iter().enumerate() {
        if (l[0] - l[l.len() - 1]).norm() < 1e-9 {
            cuts.push((k, CutKind::Loop));
        }
    }
    // The start and the line goals on other chains, as far as straight stretches allow.
    let mut order: Vec<usize> = (0..lines.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, rng.below(i + 1));
    }
    let wanted = 1 + cfg.line_goals;
    let mut placed = 0;
    for &k in &order {
        if placed >= wanted {
            break;
        }
        if cuts.iter().any(|(c, _)| *c == k) {
            continue;
        }
        if cut_point(&lines[k], r).is_some() {
            cuts.push((
                k,
                if placed == 0 {
                    CutKind::Start
                } else {
                    CutKind::Goal
                },
            ));
            placed += 1;
        }
    }

    // Nodes: the junctions first, then the cut points.
    let mut nodes: Vec<NodeConfig> = Vec::new();
    let mut node_of_grid = vec![usize::MAX; n_grid];
    let node_at = |p: Vector2<f64>, kind: NodeKind, nodes: &mut Vec<NodeConfig>| {
        let id = nodes.len() as u32;
        nodes.push(NodeConfig {
            id,
            position: [p.x, p.y],
            kind,
            name: None,
        });
        nodes.len() - 1
    };
    for i in 0..n_grid {
        if chosen[i] && junction(i) && !adj[i].is_empty() {
            let kind = if adj[i].len() == 1 {
                NodeKind::DeadEnd
            } else {
                NodeKind::Crossroad
            };
            node_of_grid[i] = node_at(pos[i], kind, &mut nodes);
        }
    }
    struct Piece {
        from: usize,
        to: usize,
        points: Vec<Vector2<f64>>,
    }
    let mut pieces: Vec<Piece> = Vec::new();
    for (k, chain) in chains.iter().enumerate() {
        let l = &lines[k];
        let (a, b) = (node_of_grid[chain[0]], node_of_grid[chain[chain.len() - 1]]);
        match cuts.iter().find(|(c, _)| *c == k) {
            Some((_, kind)) => {
                let (seg, p) = cut_point(l, r).unwrap_or_else(|| longest_middle(l));
                let kind = match kind {
                    CutKind::Start => NodeKind::Start,
                    CutKind::Goal => NodeKind::Goal,
                    CutKind::Loop => NodeKind::Goal,
                };
                let m = node_at(p, kind, &mut nodes);
                let mut first: Vec<Vector2<f64>> = l[..=seg].to_vec();
                first.push(p);
                let mut second = vec![p];
                second.extend_from_slice(&l[seg + 1..]);
                pieces.push(Piece {
                    from: a,
                    to: m,
                    points: first,
                });
                pieces.push(Piece {
                    from: m,
                    to: b,
                    points: second,
                });
            }
            None => pieces.push(Piece {
                from: a,
                to: b,
                points: l.clone(),
            }),
        }
    }
    // No straight stretch for the start: a dead end (or else the first junction) starts.
    if !nodes.iter().any(|n| n.kind == NodeKind::Start) {
        let k = nodes
            .iter()
            .position(|n| n.kind == NodeKind::DeadEnd)
            .unwrap_or(0);
        nodes[k].kind = NodeKind::Start;
    }

    let mut edges: Vec<EdgeConfig> = Vec::with_capacity(pieces.len() + 1);
    for (k, piece) in pieces.iter().enumerate() {
        let tape = Tape::from_polyline(&piece.points, r).map_err(|why| GenerateError::Refused {
            seed,
            message: format!("edge e{k}: {why}"),
        })?;
        edges.push(EdgeConfig {
            name: format!("e{k}"),
            from: nodes[piece.from].id,
            to: nodes[piece.to].id,
            length_m: (tape.length() * 100.0).round() / 100.0,
            kind: EdgeKind::Line,
            one_way: false,
            waypoints: piece.points[1..piece.points.len() - 1]
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
            corner_radius_m: Some(r),
            note: None,
            commands: Vec::new(),
            reverse_commands: Vec::new(),
        });
    }
    // One off-line edge: two dead ends that no tape joins directly, walked blind, at most
    // 2 m apart: the seed's off-line edges are 0.5–1.3 m long, and a longer blind walk drifts
    // off by more than the line seek's reach (the feet slip). The grid's spacing makes them at
    // least 1.5 m apart here.
    let dead: Vec<usize> = (0..nodes.len())
        .filter(|&i| nodes[i].kind == NodeKind::DeadEnd)
        .collect();
    let mut pairs = Vec::new();
    for (x, &a) in dead.iter().enumerate() {
        for &b in &dead[x + 1..] {
            let d = dist(&nodes[a], &nodes[b]);
            if (BLIND_EDGE_M[0]..=BLIND_EDGE_M[1]).contains(&d) {
                pairs.push((a, b, d));
            }
        }
    }
    if !pairs.is_empty() {
        let (a, b, d) = pairs[rng.below(pairs.len())];
        edges.push(EdgeConfig {
            name: "blind".into(),
            from: nodes[a].id,
            to: nodes[b].id,
            length_m: ((d + 0.005) * 100.0).ceil() / 100.0,
            kind: EdgeKind::OffLine,
            one_way: false,
            waypoints: Vec::new(),
            corner_radius_m: None,
            note: Some("walked blind between two dead ends".into()),
            commands: Vec::new(),
            reverse_commands: Vec::new(),
        });
    }

    // The floor: a white hall, and grey and brown regions over parts of it.
    let (w, h) = (cfg.size_m[0], cfg.size_m[1]);
    let mut floor = vec![FloorConfig {
        name: "hall".into(),
        material: Material::White,
        polygon: vec![
            [-0.5, -0.5],
            [w + 0.5, -0.5],
            [w + 0.5, h + 0.5],
            [-0.5, h + 0.5],
        ],
    }];
    let regions = 2 + rng.below(3);
    for k in 0..regions {
        let material = if k % 2 == 0 {
            Material::Grey
        } else {
            Material::Brown
        };
        let (rw, rh) = (rng.range(1.0, 0.45 * w), rng.range(1.0, 0.45 * h));
        let (x0, y0) = (rng.range(0.0, w - rw), rng.range(0.0, h - rh));
        let (x0, y0, x1, y1) = (
            round_mm(x0),
            round_mm(y0),
            round_mm(x0 + rw),
            round_mm(y0 + rh),
        );
        floor.push(FloorConfig {
            name: format!("region{k}"),
            material,
            polygon: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
        });
    }

    // The start node first in the file (the loader's reachability starts from it).
    let course = CourseConfig {
        name: format!("generated course, seed {seed}"),
        tape_width_m: 0.019,
        floor,
        nodes,
        edges,
        terrain: Vec::new(),
    };
    Course::from_config(&course, "<generated>").map_err(|e| GenerateError::Refused {
        seed,
        message: e.to_string(),
    })?;
    Ok(course)
}

/// How far apart the two dead ends of a generated off-line edge are, m.
pub const BLIND_EDGE_M: [f64; 2] = [1.0, 2.0];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum CutKind {
    Start,
    Goal,
    Loop,
}

fn dist(a: &NodeConfig, b: &NodeConfig) -> f64 {
    ((a.position[0] - b.position[0]).powi(2) + (a.position[1] - b.position[1]).powi(2)).sqrt()
}

fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

/// The length of tape a corner's fillet takes from each of its segments, m: r·tan(θ/2) for a
/// turn of θ at inner point `i` of the polyline (0 at its ends).
fn fillet(l: &[Vector2<f64>], i: usize, radius: f64) -> f64 {
    if i == 0 || i == l.len() - 1 {
        return 0.0;
    }
    let (a, b) = ((l[i] - l[i - 1]).normalize(), (l[i + 1] - l[i]).normalize());
    let turn = a.dot(&b).clamp(-1.0, 1.0).acos();
    radius * (0.5 * turn).tan()
}

/// Where a polyline may be cut by a node: in its longest straight stretch, with the tape
/// straight for [`CUT_CLEAR_M`] on either side of the node, and each half of the cut segment
/// long enough for its corner's fillet (half a segment at most). Returns the segment index
/// and the point.
fn cut_point(l: &[Vector2<f64>], radius: f64) -> Option<(usize, Vector2<f64>)> {
    let mut best: Option<(usize, f64, f64, f64)> = None;
    for s in 0..l.len() - 1 {
        let len = (l[s + 1] - l[s]).norm();
        let (ta, tb) = (fillet(l, s, radius), fillet(l, s + 1, radius));
        let lo = (2.0 * ta).max(ta + CUT_CLEAR_M);
        let hi = len - (2.0 * tb).max(tb + CUT_CLEAR_M);
        if hi - lo >= 0.0 && best.is_none_or(|(_, l0, h0, _)| hi - lo > h0 - l0) {
            best = Some((s, lo, hi, len));
        }
    }
    best.map(|(s, lo, hi, len)| {
        let dir = (l[s + 1] - l[s]) / len;
        (s, l[s] + dir * (0.5 * (lo + hi)))
    })
}

/// Straight tape on either side of a node on a line, m: the camera sees the line straight
/// there, and the node is no corner.
const CUT_CLEAR_M: f64 = 0.4;

/// The middle of a polyline's longest segment (a loop too short for [`cut_point`]).
fn longest_middle(l: &[Vector2<f64>]) -> (usize, Vector2<f64>) {
    let s = (0..l.len() - 1)
        .max_by(|&a, &b| {
            (l[a + 1] - l[a])
                .norm()
                .total_cmp(&(l[b + 1] - l[b]).norm())
        })
        .unwrap_or(0);
    (s, 0.5 * (l[s] + l[s + 1]))
}

/// The course's text as a TOML file.
pub fn to_toml(course: &CourseConfig) -> Result<String, GenerateError> {
    toml::to_string(course).map_err(|e| GenerateError::Refused {
        seed: 0,
        message: format!("cannot write TOML: {e}"),
    })
}

/// A goal list on `course`: `count` nodes other than the start, no two consecutive the same,
/// each with a route from the one before (the course's edges are two-way). Line goals and
/// dead ends come first in the draw's preference, then crossroads.
pub fn goals(course: &Course, seed: u64, count: usize) -> Vec<u32> {
    let mut rng = Rng(seed ^ 0x60A1_5EED);
    let start = course
        .nodes
        .iter()
        .position(|n| n.kind == NodeKind::Start)
        .unwrap_or(0);
    let candidates: Vec<usize> = (0..course.nodes.len())
        .filter(|&i| i != start && course.nodes[i].kind != NodeKind::Waypoint)
        .collect();
    let mut out = Vec::with_capacity(count);
    let mut last = start;
    for _ in 0..count {
        let options: Vec<usize> = candidates.iter().copied().filter(|&c| c != last).collect();
        if options.is_empty() {
            break;
        }
        // Line goals twice as likely: they are the cases dead reckoning decides.
        let weight = |i: usize| {
            if course.nodes[i].kind == NodeKind::Goal {
                2
            } else {
                1
            }
        };
        let total: usize = options.iter().map(|&i| weight(i)).sum();
        let mut pick = rng.below(total);
        let mut chosen = options[0];
        for &i in &options {
            let w = weight(i);
            if pick < w {
                chosen = i;
                break;
            }
            pick -= w;
        }
        out.push(course.nodes[chosen].id);
        last = chosen;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_default_course_has_the_seeds_features() {
        let mut tees = 0;
        let mut crosses = 0;
        let mut dead = 0;
        let mut line_goals = 0;
        let mut blind = 0;
        for seed in 0..20 {
            let cfg = generate(seed, &GeneratorConfig::default()).unwrap();
            let c = Course::from_config(&cfg, "gen").unwrap();
            for n in 0..c.nodes.len() {
                match c.tape_degree(n) {
                    1 => dead += 1,
                    3 => tees += 1,
                    4 => crosses += 1,
                    _ => {}
                }
                line_goals += (c.nodes[n].kind == NodeKind::Goal) as usize;
            }
            blind += c
                .edges
                .iter()
                .filter(|e| e.kind == EdgeKind::OffLine)
                .count();
            let materials: BTreeSet<_> = cfg.floor.iter().map(|f| f.material as u8).collect();
            assert_eq!(materials.len(), 3, "seed {seed}: three floor materials");
            assert_eq!(
                c.nodes.iter().filter(|n| n.kind == NodeKind::Start).count(),
                1
            );
        }
        assert!(
            tees > 20 && crosses > 0 && dead > 20,
            "{tees} {crosses} {dead}"
        );
        assert!(line_goals >= 30, "{line_goals}");
        assert!(blind >= 5, "{blind}");
    }

    #[test]
    fn bad_settings_are_refused() {
        let bad = GeneratorConfig {
            spacing_m: 0.3,
            ..Default::default()
        };
        assert!(matches!(
            generate(1, &bad),
            Err(GenerateError::Invalid { key: "spacing", .. })
        ));
        let bad = GeneratorConfig {
            size_m: [f64::NAN, 3.0],
            ..Default::default()
        };
        assert!(generate(1, &bad).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// Every generated course loads (through its TOML text, as a user would), every node
        /// is reachable (the loader checks it), and the same seed gives the same course.
        #[test]
        fn generated_courses_load_and_are_deterministic(
            seed in any::<u64>(),
            w in 3.0f64..12.0,
            h in 3.0f64..10.0,
            nodes in 3usize..40,
            line_goals in 0usize..5,
            loops in 0.0f64..1.0,
        ) {
            let cfg = GeneratorConfig {
                size_m: [w, h],
                nodes,
                line_goals,
                loop_fraction: loops,
                ..Default::default()
            };
            let a = generate(seed, &cfg).unwrap();
            let text = to_toml(&a).unwrap();
            let course = Course::parse(&text, "generated.toml").unwrap();
            prop_assert_eq!(&a, &generate(seed, &cfg).unwrap());
            let g = goals(&course, seed, 4);
            for w in g.windows(2) {
                prop_assert_ne!(w[0], w[1]);
            }
            for id in &g {
                prop_assert!(course.node_index(*id).is_some());
            }
            // Tape curves no sharper than the rule's radius: the loader checks the corners'
            // radius within edges; where two tapes meet at a node they continue each other
            // (no corner between two edges).
            for n in 0..course.nodes.len() {
                let taped: Vec<usize> = (0..course.edges.len())
                    .filter(|&e| course.edges[e].tape.is_some())
                    .filter(|&e| course.edges[e].from == n || course.edges[e].to == n)
                    .collect();
                if taped.len() == 2 {
                    let a = course.arrival_heading(taped[0], n).unwrap();
                    let d = course.departure_heading(taped[1], n).unwrap();
                    prop_assert!(crate::course::wrap_angle(d - a).abs() < 1e-6,
                        "node {}: tapes meet at {} rad", course.nodes[n].id, d - a);
                }
            }
        }
    }
}
