//! Reference generation (§12.3): from the edge map to the line's goal points, in the seed's five
//! steps — clusters (8-connected, same direction) with small-cluster removal; a straight segment
//! between each cluster's extreme points, kept only if dark on one side and light on the other;
//! junctions where segment ends meet, and chains of segments, short chains dropped; goal points
//! where pairs of chain ends leave the image.
//!
//! Everything lives in [`Reference`]'s buffers, reused frame to frame: after the first frames
//! have grown them, a run allocates nothing.

use std::ops::Range;

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::canny::{Direction, step};

/// Parameters of reference generation. Distances and sizes are pixels of the seed's 88-pixel-wide
/// frame and scale with the processed frame's width.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReferenceParams {
    /// Clusters with fewer pixels are dropped (§12.3.2: 5).
    pub min_cluster_px: f64,
    /// How far to each side of a segment's midpoint the dark/light check looks (§12.3.3: 5).
    pub side_sample_px: f64,
    /// Least intensity difference between a segment's dark and light side (smoothed levels).
    pub side_contrast: u8,
    /// The dark side must be at most this fraction of the light side: black tape (red ≈ 30)
    /// passes on every floor, a grey tile's edge on white (≈ 0.6) and shadows do not.
    pub max_dark_ratio: f64,
    /// Segment ends closer than this are one junction (§12.3.4), if their directions differ by
    /// at most 90° (a corner of one edge, never the tape's two opposite edges).
    pub junction_px: f64,
    /// Chains spanning fewer pixels are dropped (§12.3.4: 20).
    pub min_chain_span_px: f64,
    /// Chain ends within this distance of the frame's border are where the line leaves it.
    pub border_px: f64,
    /// Largest distance between the two chain ends of one goal (the tape's width in the image
    /// with margin).
    pub max_pair_px: f64,
}

impl Default for ReferenceParams {
    fn default() -> Self {
        Self {
            min_cluster_px: 5.0,
            side_sample_px: 5.0,
            side_contrast: 40,
            max_dark_ratio: 0.56,
            junction_px: 5.0,
            min_chain_span_px: 20.0,
            border_px: 5.0,
            max_pair_px: 20.0,
        }
    }
}

impl ReferenceParams {
    /// Check the parameters are usable; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("min_cluster_px", self.min_cluster_px),
            ("side_sample_px", self.side_sample_px),
            ("junction_px", self.junction_px),
            ("min_chain_span_px", self.min_chain_span_px),
            ("border_px", self.border_px),
            ("max_pair_px", self.max_pair_px),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be a finite number ≥ 0, found {v}"));
            }
        }
        if !(self.max_dark_ratio > 0.0 && self.max_dark_ratio <= 1.0) {
            return Err(format!(
                "max_dark_ratio must be in (0, 1], found {}",
                self.max_dark_ratio
            ));
        }
        Ok(())
    }
}

/// A cluster: edge pixels 8-connected to each other with one gradient direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Cluster {
    pub direction: Direction,
    pub pixels: usize,
    /// Its extreme points along the edge (perpendicular to the gradient), px.
    pub ends: [Vector2<f64>; 2],
    /// Its pixel halfway between the extremes along the edge: on the edge even when the
    /// cluster curves (the chord's midpoint of a 45° arc is off it).
    pub middle: Vector2<f64>,
    /// Its pixels' indices in [`Reference::members`].
    pub members: Range<usize>,
    /// False when dropped as smaller than the least cluster size.
    pub kept: bool,
}

/// A straight segment through a cluster's extreme points that passed the dark/light check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EdgeSegment {
    pub a: Vector2<f64>,
    pub b: Vector2<f64>,
    pub cluster: usize,
    pub direction: Direction,
    /// Darkest level on the dark side and brightest on the light side.
    pub dark: u8,
    pub light: u8,
}

/// A chain of segments linked at junctions.
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    /// Indices into [`Reference::chain_members`] (which hold segment indices).
    pub members: Range<usize>,
    /// Indices into [`Reference::chain_ends`]: the ends not joined to another segment.
    pub ends: Range<usize>,
    /// Largest distance between two of its junctions, px.
    pub span: f64,
    /// False when dropped as spanning less than the least chain span.
    pub kept: bool,
}

/// A free end of a chain: where it is and the direction the edge runs out of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainEnd {
    pub at: Vector2<f64>,
    pub outward: Vector2<f64>,
    /// Its segment's gradient direction (towards the light side).
    pub direction: Direction,
}

/// A chain end on the frame's border: where a tape edge leaves the frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BorderEnd {
    /// Where the edge meets the border, px.
    pub on_border: Vector2<f64>,
    /// Its chain's index.
    pub chain: usize,
    /// The chain end itself, px.
    pub at: Vector2<f64>,
    /// Unit normal of the edge there, towards its light side.
    pub light_side: Vector2<f64>,
}

/// Results and scratch of reference generation, reused frame to frame.
#[derive(Debug, Clone, Default)]
pub struct Reference {
    /// Per pixel: its cluster's index, or `u32::MAX` for a non-edge pixel.
    pub labels: Vec<u32>,
    /// Pixel indices of all clusters, cluster after cluster.
    pub members: Vec<u32>,
    pub clusters: Vec<Cluster>,
    pub segments: Vec<EdgeSegment>,
    /// Segment end (2 per segment: a, b) → junction index.
    pub junction_of: Vec<u32>,
    /// Junction positions (the mean of the segment ends merged there).
    pub junctions: Vec<Vector2<f64>>,
    /// How many segment ends meet at each junction (1: a free end).
    pub junction_degree: Vec<u32>,
    pub chains: Vec<Chain>,
    pub chain_members: Vec<usize>,
    pub chain_ends: Vec<ChainEnd>,
    /// Goal points, px of the processed frame: where the line leaves the image.
    pub goals: Vec<Vector2<f64>>,
    /// Where a line that leaves the image ends inside it (a dead end in view), px of the
    /// processed frame: the mean of the free ends, inside the frame, of the two edges that
    /// pair into one of its goal points — as a goal is the mean of their ends on the border.
    pub line_ends: Vec<Vector2<f64>>,
    /// The chain ends on the border that may pair into goals.
    pub border_ends: Vec<BorderEnd>,
    stack: Vec<[u32; 2]>,
    member_s: Vec<i32>,
    parent: Vec<u32>,
    slot: Vec<u32>,
    pairs: Vec<(f64, u32, u32)>,
    used: Vec<bool>,
    /// Union–find over clusters: 8-adjacent dropped clusters in one group.
    groups: Vec<u32>,
    /// (group of dropped clusters, segment end) for every end that a dropped group touches.
    end_groups: Vec<(u32, u32)>,
    /// Per cluster: reached by the flood over dropped clusters.
    flooded: Vec<bool>,
    /// The flood's stack of clusters.
    cluster_stack: Vec<u32>,
}

/// (dx, dy) of the neighbours in the order of `canny::neighbours`.
const N8_XY: [(i32, i32); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

/// Label of a pixel that is not an edge.
pub const UNLABELLED: u32 = u32::MAX;

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let grand = parent[parent[i as usize] as usize];
        parent[i as usize] = grand;
        i = grand;
    }
    i
}

/// Merge the junctions of segment ends `i` and `j` (union–find over ends, two per segment),
/// unless that would put both ends of one segment into one junction: a segment shorter than
/// the join distance would otherwise close its chain's end on itself.
fn unite_ends(parent: &mut [u32], i: usize, j: usize) {
    let (ri, rj) = (find(parent, i as u32), find(parent, j as u32));
    if ri == rj {
        return;
    }
    for s in 0..parent.len() / 2 {
        let (a, b) = (find(parent, 2 * s as u32), find(parent, 2 * s as u32 + 1));
        if (a == ri && b == rj) || (a == rj && b == ri) {
            return;
        }
    }
    parent[ri as usize] = rj;
}

/// Unit vector of a gradient direction: towards the light side.
fn light(d: Direction) -> Vector2<f64> {
    let (x, y) = step(d);
    Vector2::new(x as f64, y as f64).normalize()
}

fn direction_gap(a: Direction, b: Direction) -> u8 {
    let d = (a as i16 - b as i16).rem_euclid(8) as u8;
    d.min(8 - d)
}

impl Reference {
    /// Bytes held by the buffers.
    pub fn capacity_bytes(&self) -> usize {
        fn cap<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        cap(&self.labels)
            + cap(&self.members)
            + cap(&self.clusters)
            + cap(&self.segments)
            + cap(&self.junction_of)
            + cap(&self.junctions)
            + cap(&self.junction_degree)
            + cap(&self.chains)
            + cap(&self.chain_members)
            + cap(&self.chain_ends)
            + cap(&self.goals)
            + cap(&self.line_ends)
            + cap(&self.border_ends)
            + cap(&self.stack)
            + cap(&self.member_s)
            + cap(&self.parent)
            + cap(&self.slot)
            + cap(&self.pairs)
            + cap(&self.used)
            + cap(&self.groups)
            + cap(&self.end_groups)
            + cap(&self.flooded)
            + cap(&self.cluster_stack)
    }

    /// Run the five steps on an edge map (`edges`, nonzero = edge), its gradient directions and
    /// the smoothed intensity image, all `w × h`.
    pub fn run(
        &mut self,
        edges: &[u8],
        dir: &[u8],
        smooth: &[u8],
        w: usize,
        h: usize,
        p: &ReferenceParams,
    ) {
        let scale = w as f64 / 88.0;
        self.cluster(
            edges,
            dir,
            w,
            h,
            (p.min_cluster_px * scale).round() as usize,
        );
        self.segment(smooth, w, h, p, scale);
        self.junctions(p.junction_px * scale, w);
        self.chain(p.min_chain_span_px * scale);
        self.goals(w, h, p.border_px * scale, p.max_pair_px * scale);
    }

    /// Step 1: clusters of 8-connected edge pixels with the same direction; those with fewer
    /// than `min_px` pixels are marked dropped (their labels stay, so a plot shows them).
    pub fn cluster(&mut self, edges: &[u8], dir: &[u8], w: usize, h: usize, min_px: usize) {
        self.labels.clear();
        self.labels.resize(w * h, UNLABELLED);
        self.clusters.clear();
        self.members.clear();
        self.member_s.clear();
        if w < 5 || h < 5 {
            return;
        }
        // Edge pixels lie two or more pixels inside the frame (see `canny::suppress`), so
        // neighbours need no bounds checks; whole zero words of the map are skipped.
        let n8 = crate::canny::neighbours(w);
        let n = w * h;
        let mut base = 0;
        while base < n {
            let end = (base + 8).min(n);
            let word = &edges[base..end];
            let chunk_start = base;
            base = end;
            let any = match <[u8; 8]>::try_from(word) {
                Ok(b) => u64::from_ne_bytes(b) != 0,
                Err(_) => word.iter().any(|&e| e != 0),
            };
            if !any {
                continue;
            }
            for start in chunk_start..end {
                if edges[start] == 0 || self.labels[start] != UNLABELLED {
                    continue;
                }
                self.fill_cluster(edges, dir, w, start, min_px, &n8);
            }
        }
    }

    fn fill_cluster(
        &mut self,
        edges: &[u8],
        dir: &[u8],
        w: usize,
        start: usize,
        min_px: usize,
        n8: &[isize; 8],
    ) {
        let d = dir[start];
        let id = self.clusters.len() as u32;
        // Position along the edge (perpendicular to the gradient; image x right, y down),
        // in integers: the tangent's components are −1, 0 or 1.
        let (dx, dy) = step(d);
        let (tx, ty) = (-dy, dx);
        let (mut lo, mut hi) = ((i32::MAX, 0u32), (i32::MIN, 0u32));
        let first = self.members.len();
        self.stack.clear();
        let (sx, sy) = ((start % w) as u32, (start / w) as u32);
        self.stack.push([start as u32, sx | sy << 16]);
        self.labels[start] = id;
        while let Some([j, xy]) = self.stack.pop() {
            let (x, y) = ((xy & 0xffff) as i32, (xy >> 16) as i32);
            let s = tx * x + ty * y;
            self.members.push(j);
            self.member_s.push(s);
            // Ties go to the lower index, so the result does not depend on the fill order.
            if s < lo.0 || (s == lo.0 && j < lo.1) {
                lo = (s, j);
            }
            if s > hi.0 || (s == hi.0 && j < hi.1) {
                hi = (s, j);
            }
            for (o, (ox, oy)) in n8.iter().zip(N8_XY) {
                let k = (j as isize + o) as usize;
                if edges[k] != 0 && self.labels[k] == UNLABELLED && dir[k] == d {
                    self.labels[k] = id;
                    let nxy = (x + ox) as u32 | ((y + oy) as u32) << 16;
                    self.stack.push([k as u32, nxy]);
                }
            }
        }
        let at = |j: u32| Vector2::new((j as usize % w) as f64, (j as usize / w) as f64);
        let members = first..self.members.len();
        let pixels = members.len();
        let kept = pixels >= min_px;
        let middle = if kept {
            let twice_mid = lo.0 + hi.0;
            let mut best = (i32::MAX, start as u32);
            for (&j, &s) in self.members[members.clone()]
                .iter()
                .zip(&self.member_s[members.clone()])
            {
                let e = (2 * s - twice_mid).abs();
                if e < best.0 || (e == best.0 && j < best.1) {
                    best = (e, j);
                }
            }
            at(best.1)
        } else {
            (at(lo.1) + at(hi.1)) / 2.0
        };
        self.clusters.push(Cluster {
            direction: d,
            pixels,
            ends: [at(lo.1), at(hi.1)],
            middle,
            members,
            kept,
        });
    }

    /// Step 2: a segment per kept cluster through its extreme points, kept if the smoothed image
    /// is dark on one side and light on the other, looking up to `side_sample_px` along the
    /// segment's normal from the cluster's middle pixel (the seed looks from the segment's
    /// midpoint, which leaves the edge when the cluster curves).
    pub fn segment(&mut self, smooth: &[u8], w: usize, h: usize, p: &ReferenceParams, scale: f64) {
        self.segments.clear();
        if w == 0 || h == 0 {
            return;
        }
        let sample = |q: Vector2<f64>| -> u8 {
            let x = (q.x.round() as isize).clamp(0, w as isize - 1) as usize;
            let y = (q.y.round() as isize).clamp(0, h as isize - 1) as usize;
            smooth[y * w + x]
        };
        let reach = (p.side_sample_px * scale).round().max(1.0) as usize;
        for (i, c) in self.clusters.iter().enumerate() {
            if !c.kept {
                continue;
            }
            let [a, b] = c.ends;
            // Gradient direction in image coordinates (rows down): towards the light side.
            let (gx, gy) = step(c.direction);
            let g = Vector2::new(gx as f64, gy as f64);
            let along = b - a;
            let mut n = if along.norm() > 0.5 {
                Vector2::new(-along.y, along.x).normalize()
            } else {
                g.normalize()
            };
            if n.dot(&g) < 0.0 {
                n = -n;
            }
            let m = c.middle;
            let (mut dark, mut light) = (u8::MAX, 0u8);
            for k in 1..=reach {
                let k = k as f64;
                dark = dark.min(sample(m - n * k));
                light = light.max(sample(m + n * k));
            }
            if light.saturating_sub(dark) >= p.side_contrast
                && dark as f64 <= p.max_dark_ratio * light as f64
            {
                self.segments.push(EdgeSegment {
                    a,
                    b,
                    cluster: i,
                    direction: c.direction,
                    dark,
                    light,
                });
            }
        }
    }

    /// Step 3: junctions. Segment ends within `join` px of each other whose directions differ
    /// by at most 90° are merged at their mean; every other end is a junction of its own.
    ///
    /// Ends are also merged, up to `4 join` apart, when one group of 8-connected dropped
    /// clusters touches both (within 2 px): where an edge's direction lies on the boundary
    /// between two of the eight directions, as on a tape that curves, it breaks into a
    /// staircase of clusters of a few pixels each, too small to keep, and the edge on either
    /// side of it would otherwise end there (`w`: the frame's width).
    pub fn junctions(&mut self, join: f64, w: usize) {
        let ends = 2 * self.segments.len();
        let end_at = |s: &EdgeSegment, k: usize| if k == 0 { s.a } else { s.b };
        self.parent.clear();
        self.parent.extend(0..ends as u32);
        // Candidate merges (squared distance, end, end), nearest first.
        self.pairs.clear();
        let join2 = join * join;
        for i in 0..ends {
            let si = &self.segments[i / 2];
            let pi = end_at(si, i % 2);
            for j in (i / 2 + 1) * 2..ends {
                let sj = &self.segments[j / 2];
                let d2 = (end_at(sj, j % 2) - pi).norm_squared();
                if direction_gap(si.direction, sj.direction) <= 2 && d2 <= join2 {
                    self.pairs.push((d2, i as u32, j as u32));
                }
            }
        }
        self.bridged_ends(w);
        let bridge2 = 16.0 * join2;
        let mut run = 0;
        while run < self.end_groups.len() {
            let group = self.end_groups[run].0;
            let len = self.end_groups[run..]
                .iter()
                .take_while(|g| g.0 == group)
                .count();
            for a in run..run + len {
                for b in a + 1..run + len {
                    let (i, j) = (self.end_groups[a].1, self.end_groups[b].1);
                    let (si, sj) = (
                        &self.segments[i as usize / 2],
                        &self.segments[j as usize / 2],
                    );
                    let d2 =
                        (end_at(si, i as usize % 2) - end_at(sj, j as usize % 2)).norm_squared();
                    if i / 2 != j / 2
                        && direction_gap(si.direction, sj.direction) <= 2
                        && d2 <= bridge2
                    {
                        self.pairs.push((d2, i, j));
                    }
                }
            }
            run += len;
        }
        self.pairs
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        for k in 0..self.pairs.len() {
            let (_, i, j) = self.pairs[k];
            unite_ends(&mut self.parent, i as usize, j as usize);
        }
        self.junction_of.clear();
        self.junctions.clear();
        self.junction_degree.clear();
        self.slot.clear();
        self.slot.resize(ends, u32::MAX);
        for i in 0..ends {
            let r = find(&mut self.parent, i as u32) as usize;
            if self.slot[r] == u32::MAX {
                self.slot[r] = self.junctions.len() as u32;
                self.junctions.push(Vector2::zeros());
                self.junction_degree.push(0);
            }
            let j = self.slot[r] as usize;
            self.junction_of.push(j as u32);
            self.junctions[j] += end_at(&self.segments[i / 2], i % 2);
            self.junction_degree[j] += 1;
        }
        for (q, &c) in self.junctions.iter_mut().zip(&self.junction_degree) {
            *q /= c as f64;
        }
    }

    /// For [`Reference::junctions`]: group the dropped clusters that touch each other, and list
    /// the segment ends each group comes within 2 px of, sorted by group.
    fn bridged_ends(&mut self, w: usize) {
        self.end_groups.clear();
        let h = self.labels.len().checked_div(w).unwrap_or(0);
        let dropped = |clusters: &[Cluster], l: u32| l != UNLABELLED && !clusters[l as usize].kept;
        // The dropped clusters within 2 px of each end (cluster, end).
        for e in 0..2 * self.segments.len() {
            let s = &self.segments[e / 2];
            let p = if e % 2 == 0 { s.a } else { s.b };
            let (x0, y0) = (p.x.round() as i32, p.y.round() as i32);
            for y in (y0 - 2).max(0)..=(y0 + 2).min(h as i32 - 1) {
                for x in (x0 - 2).max(0)..=(x0 + 2).min(w as i32 - 1) {
                    let l = self.labels[y as usize * w + x as usize];
                    if dropped(&self.clusters, l) {
                        self.end_groups.push((l, e as u32));
                    }
                }
            }
        }
        if self.end_groups.is_empty() {
            return;
        }
        // Group those clusters with the dropped clusters 8-connected to them, transitively
        // (a flood over dropped clusters from the ones the ends touch, not over the frame).
        self.groups.clear();
        self.groups.extend(0..self.clusters.len() as u32);
        self.flooded.clear();
        self.flooded.resize(self.clusters.len(), false);
        for k in 0..self.end_groups.len() {
            let start = self.end_groups[k].0;
            if self.flooded[start as usize] {
                continue;
            }
            self.flooded[start as usize] = true;
            self.cluster_stack.clear();
            self.cluster_stack.push(start);
            while let Some(ci) = self.cluster_stack.pop() {
                for m in self.clusters[ci as usize].members.clone() {
                    let j = self.members[m] as usize;
                    let (x, y) = ((j % w) as i32, (j / w) as i32);
                    for (ox, oy) in N8_XY {
                        let (nx, ny) = (x + ox, y + oy);
                        if nx < 0 || ny < 0 || nx as usize >= w || ny as usize >= h {
                            continue;
                        }
                        let l = self.labels[ny as usize * w + nx as usize];
                        if dropped(&self.clusters, l) && !self.flooded[l as usize] {
                            self.flooded[l as usize] = true;
                            let (a, b) = (find(&mut self.groups, l), find(&mut self.groups, start));
                            self.groups[a as usize] = b;
                            self.cluster_stack.push(l);
                        }
                    }
                }
            }
        }
        for k in 0..self.end_groups.len() {
            let (l, e) = self.end_groups[k];
            self.end_groups[k] = (find(&mut self.groups, l), e);
        }
        self.end_groups.sort_unstable();
        self.end_groups.dedup();
    }

    /// Step 4: chains of segments linked through junctions; chains spanning less than
    /// `min_span` px are marked dropped.
    pub fn chain(&mut self, min_span: f64) {
        let n = self.segments.len();
        // Union–find over segments sharing a junction (slot: a junction's first segment).
        self.parent.clear();
        self.parent.extend(0..n as u32);
        self.slot.clear();
        self.slot.resize(self.junctions.len(), u32::MAX);
        for e in 0..2 * n {
            let j = self.junction_of[e] as usize;
            let s = (e / 2) as u32;
            if self.slot[j] == u32::MAX {
                self.slot[j] = s;
            } else {
                let (a, b) = (
                    find(&mut self.parent, s),
                    find(&mut self.parent, self.slot[j]),
                );
                self.parent[a as usize] = b;
            }
        }
        // Group segments by chain (in order of their first segment) with a counting sort.
        self.slot.clear();
        self.slot.resize(n, u32::MAX);
        self.chains.clear();
        self.chain_members.clear();
        self.chain_members.resize(n, 0);
        self.chain_ends.clear();
        let mut sizes_start = 0;
        // First pass: chain ids and sizes (sizes kept in `members.end` temporarily).
        for s in 0..n {
            let r = find(&mut self.parent, s as u32) as usize;
            if self.slot[r] == u32::MAX {
                self.slot[r] = self.chains.len() as u32;
                self.chains.push(Chain {
                    members: 0..0,
                    ends: 0..0,
                    span: 0.0,
                    kept: false,
                });
            }
            self.chains[self.slot[r] as usize].members.end += 1;
        }
        for c in &mut self.chains {
            let len = c.members.end;
            c.members = sizes_start..sizes_start;
            sizes_start += len;
        }
        for s in 0..n {
            let r = find(&mut self.parent, s as u32) as usize;
            let c = &mut self.chains[self.slot[r] as usize];
            self.chain_members[c.members.end] = s;
            c.members.end += 1;
        }
        for ci in 0..self.chains.len() {
            let members = self.chains[ci].members.clone();
            let first_end = self.chain_ends.len();
            let mut span2: f64 = 0.0;
            for (k, &m) in self.chain_members[members.clone()].iter().enumerate() {
                for side in 0..2 {
                    let j = self.junction_of[2 * m + side] as usize;
                    let at = self.junctions[j];
                    if self.junction_degree[j] == 1 {
                        let other = self.junctions[self.junction_of[2 * m + 1 - side] as usize];
                        let d = at - other;
                        let norm = d.norm();
                        self.chain_ends.push(ChainEnd {
                            at,
                            outward: if norm > 0.0 { d / norm } else { d },
                            direction: self.segments[m].direction,
                        });
                    }
                    for &m2 in &self.chain_members[members.start + k..members.end] {
                        for side2 in 0..2 {
                            let q = self.junctions[self.junction_of[2 * m2 + side2] as usize];
                            span2 = span2.max((at - q).norm_squared());
                        }
                    }
                }
            }
            let span = span2.sqrt();
            let c = &mut self.chains[ci];
            c.ends = first_end..self.chain_ends.len();
            c.span = span;
            c.kept = span >= min_span;
        }
    }

    /// Step 5: the kept chains' free ends within `border` px of the frame's border, moved along
    /// their edge onto it, are paired by least distance (at most `max_pair` px apart, and with
    /// their dark sides facing each other, so the pair brackets tape, not floor); each pair's
    /// mean is a goal point. Free ends inside the frame (a dead end, a gap) are not goals.
    pub fn goals(&mut self, w: usize, h: usize, border: f64, max_pair: f64) {
        self.goals.clear();
        self.line_ends.clear();
        self.border_ends.clear();
        let (wf, hf) = ((w as f64 - 1.0).max(0.0), (h as f64 - 1.0).max(0.0));
        for (ci, c) in self.chains.iter().enumerate() {
            if !c.kept {
                continue;
            }
            for e in &self.chain_ends[c.ends.clone()] {
                if let Some(q) = onto_border(e, wf, hf, border) {
                    // The edge's own normal, not its direction's: that is quantized to 45°.
                    let g = light(e.direction);
                    let n = Vector2::new(-e.outward.y, e.outward.x);
                    let n = if n.norm() < 0.5 {
                        g.normalize()
                    } else if n.dot(&g) < 0.0 {
                        -n
                    } else {
                        n
                    };
                    self.border_ends.push(BorderEnd {
                        on_border: q,
                        chain: ci,
                        at: e.at,
                        light_side: n,
                    });
                }
            }
        }
        self.pairs.clear();
        let max2 = max_pair * max_pair;
        for i in 0..self.border_ends.len() {
            let bi = self.border_ends[i];
            for j in i + 1..self.border_ends.len() {
                let bj = self.border_ends[j];
                let d = bj.on_border - bi.on_border;
                // The two edges of one tape face each other with their dark sides: the other
                // end lies against each edge's light-side normal. (A light gap between two
                // tapes fails.) Tested on the chain ends, not on their points on the border:
                // where the tape leaves the frame at a shallow angle, those lie along the
                // border, nearly square to the normals.
                let across = bj.at - bi.at;
                if d.norm_squared() <= max2
                    && across.dot(&bi.light_side) < 0.0
                    && across.dot(&bj.light_side) > 0.0
                {
                    self.pairs.push((d.norm_squared(), i as u32, j as u32));
                }
            }
        }
        self.pairs
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        self.used.clear();
        self.used.resize(self.border_ends.len(), false);
        for &(_, i, j) in &self.pairs {
            let (i, j) = (i as usize, j as usize);
            if self.used[i] || self.used[j] {
                continue;
            }
            self.used[i] = true;
            self.used[j] = true;
            self.goals
                .push((self.border_ends[i].on_border + self.border_ends[j].on_border) / 2.0);
            let (ci, cj) = (self.border_ends[i].chain, self.border_ends[j].chain);
            if ci != cj
                && let Some(end) = self.inner_end_pair(ci, cj, wf, hf, border, max2)
            {
                self.line_ends.push(end);
            }
        }
    }

    /// The closest pair of free ends of chains `ci` and `cj` that are not on the border (at
    /// most `max2` px² apart): their mean, where the tape the two edges bracket ends.
    fn inner_end_pair(
        &self,
        ci: usize,
        cj: usize,
        wf: f64,
        hf: f64,
        border: f64,
        max2: f64,
    ) -> Option<Vector2<f64>> {
        let inner = |c: usize| {
            self.chain_ends[self.chains[c].ends.clone()]
                .iter()
                .filter(move |e| onto_border(e, wf, hf, border).is_none())
        };
        let mut best: Option<(f64, Vector2<f64>)> = None;
        for a in inner(ci) {
            for b in inner(cj) {
                let d2 = (a.at - b.at).norm_squared();
                if d2 <= max2 && best.is_none_or(|(d, _)| d2 < d) {
                    best = Some((d2, (a.at + b.at) / 2.0));
                }
            }
        }
        best.map(|(_, p)| p)
    }
}

/// A chain end within `border` of the frame's edge (or within `2 border` with its edge running
/// into the edge as near), continued along its edge onto the edge (the pixel-centre rectangle
/// `[0, wf] × [0, hf]`). `None` if it is not near the border or its edge runs away from it.
fn onto_border(e: &ChainEnd, wf: f64, hf: f64, border: f64) -> Option<Vector2<f64>> {
    let p = e.at;
    let gap = p.x.min(p.y).min(wf - p.x).min(hf - p.y);
    if gap > 2.0 * border {
        return None;
    }
    let d = e.outward;
    let mut t_best = f64::INFINITY;
    for (pos, comp, lim) in [
        (p.x, d.x, 0.0),
        (p.x, d.x, wf),
        (p.y, d.y, 0.0),
        (p.y, d.y, hf),
    ] {
        if comp.abs() > 1e-9 {
            let t = (lim - pos) / comp;
            if t >= 0.0 {
                t_best = t_best.min(t);
            }
        }
    }
    // An end within `2 border` of the border counts if its edge runs into the border within
    // that distance: where the tape leaves the frame diagonally near a corner, the edge's last
    // few pixels make clusters too small to keep.
    if gap > border && t_best > 2.0 * border {
        return None;
    }
    // Continue the edge if the border is close along it; an edge running along the border
    // (far along its own direction) stays where it ends, clamped onto the frame.
    let q = if t_best <= 3.0 * border {
        p + d * t_best
    } else {
        p
    };
    Some(Vector2::new(q.x.clamp(0.0, wf), q.y.clamp(0.0, hf)))
}
