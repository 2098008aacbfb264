//! Route planning: A* with the Euclidean heuristic over the course's directed edges (seed
//! §14.4).
//!
//! The search follows the seed's outline (§14.4.2): an open list ordered by f = g + h, a closed
//! list, and a neighbour reached more cheaply is updated (and moved back to the open list if it
//! was closed). [`Graph::plan_traced`] records the open and closed lists after every step, as
//! the seed's tables print them.
//!
//! The Euclidean heuristic is admissible and consistent when every edge is at least as long as
//! the straight distance between its nodes; A* then returns a shortest route. The seed's tables
//! round to 0.1 m, so the course allows an edge up to [`LENGTH_ROUNDING_M`] shorter than the
//! straight distance (its X is 3 mm short); a route is then at most that much longer than the
//! shortest. The heuristic is not scaled down to hide this, because the worked example's
//! printed h values are the plain distances.
//!
//! [`LENGTH_ROUNDING_M`]: crate::course::LENGTH_ROUNDING_M

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use hexapod_kinematics::nalgebra::Vector2;
use thiserror::Error;

use crate::course::{Course, Traversal};

/// Why no route was found.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlanError {
    #[error("unknown node {0}: not in the course's [[nodes]]")]
    UnknownNode(u32),
    #[error("unknown edge `{0}`: not in the course's [[edges]]")]
    UnknownEdge(String),
    #[error("node {to} cannot be reached from node {from} over the directed edges")]
    Unreachable { from: u32, to: u32 },
    #[error("edge `{edge}` cannot be travelled in an allowed direction from node {from}")]
    EdgeUnreachable { from: u32, edge: String },
    #[error("invalid graph: {0}")]
    InvalidGraph(String),
}

/// One directed arc of the graph: a way along an edge in an allowed direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Arc {
    pub from: usize,
    pub to: usize,
    /// Cost, m (the edge's length along the path).
    pub length: f64,
    /// Index of the edge this arc travels.
    pub edge: usize,
}

/// A route: nodes from start to goal and the edges between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// Node ids, start first.
    pub nodes: Vec<u32>,
    /// The edges travelled, in order (one fewer than `nodes`).
    pub edges: Vec<Traversal>,
    /// Total length, m.
    pub length_m: f64,
}

/// One row of the seed's open/closed tables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceEntry {
    pub node: u32,
    pub parent: Option<u32>,
    /// Cost from the start, m.
    pub g: f64,
    /// Heuristic (straight distance to the goal), m.
    pub h: f64,
    pub f: f64,
}

/// The open list (by increasing f) and the closed list (in the order nodes were closed) after
/// one step.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TraceStep {
    pub open: Vec<TraceEntry>,
    pub closed: Vec<TraceEntry>,
}

/// A directed graph with node positions, planned over by A*.
#[derive(Debug, Clone, PartialEq)]
pub struct Graph {
    ids: Vec<u32>,
    positions: Vec<Vector2<f64>>,
    edge_names: Vec<String>,
    /// Arcs sorted by `from`; the arcs of node `n` are `arcs[first[n]..first[n + 1]]`.
    arcs: Vec<Arc>,
    first: Vec<usize>,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum State {
    New,
    Open,
    Closed,
}

/// Open-list key: lowest f first, then lowest h (closer to the goal), then first opened.
#[derive(Clone, Copy)]
struct Key {
    f: f64,
    h: f64,
    seq: u64,
    node: usize,
}

impl PartialEq for Key {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Key {}
impl PartialOrd for Key {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Key {
    /// Reversed so that `BinaryHeap` pops the smallest key.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .f
            .total_cmp(&self.f)
            .then(other.h.total_cmp(&self.h))
            .then(other.seq.cmp(&self.seq))
    }
}

struct Search {
    g: Vec<f64>,
    h: Vec<f64>,
    parent: Vec<Option<(usize, usize)>>,
    state: Vec<State>,
    seq: Vec<u64>,
    closed_order: Vec<usize>,
}

impl Graph {
    /// A graph from nodes `(id, position)` and arcs between node indices. Arc lengths must be
    /// finite and non-negative, ids unique.
    pub fn new(
        nodes: Vec<(u32, Vector2<f64>)>,
        mut arcs: Vec<Arc>,
        edge_names: Vec<String>,
    ) -> Result<Graph, PlanError> {
        let n = nodes.len();
        let mut ids: Vec<u32> = nodes.iter().map(|(id, _)| *id).collect();
        ids.sort_unstable();
        if ids.windows(2).any(|w| w[0] == w[1]) {
            return Err(PlanError::InvalidGraph("duplicate node id".into()));
        }
        if nodes
            .iter()
            .any(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(PlanError::InvalidGraph(
                "a node position is not finite".into(),
            ));
        }
        for a in &arcs {
            if a.from >= n || a.to >= n {
                return Err(PlanError::InvalidGraph(format!(
                    "arc {} → {} names a node index out of 0..{n}",
                    a.from, a.to
                )));
            }
            if !(a.length.is_finite() && a.length >= 0.0) {
                return Err(PlanError::InvalidGraph(format!(
                    "arc {} → {} has length {}",
                    a.from, a.to, a.length
                )));
            }
            if a.edge >= edge_names.len() {
                return Err(PlanError::InvalidGraph(format!(
                    "arc {} → {} names edge {} of {}",
                    a.from,
                    a.to,
                    a.edge,
                    edge_names.len()
                )));
            }
        }
        arcs.sort_by_key(|a| a.from);
        let mut first = vec![0; n + 1];
        for a in &arcs {
            first[a.from + 1] += 1;
        }
        for i in 0..n {
            first[i + 1] += first[i];
        }
        Ok(Graph {
            ids: nodes.iter().map(|(id, _)| *id).collect(),
            positions: nodes.iter().map(|(_, p)| *p).collect(),
            edge_names,
            arcs,
            first,
        })
    }

    /// The course's directed graph: one arc per edge, and one back for a two-way edge.
    pub fn from_course(course: &Course) -> Graph {
        let nodes = course.nodes.iter().map(|n| (n.id, n.position)).collect();
        let mut arcs = Vec::with_capacity(2 * course.edges.len());
        for (i, e) in course.edges.iter().enumerate() {
            arcs.push(Arc {
                from: e.from,
                to: e.to,
                length: e.length,
                edge: i,
            });
            if !e.one_way {
                arcs.push(Arc {
                    from: e.to,
                    to: e.from,
                    length: e.length,
                    edge: i,
                });
            }
        }
        let names = course.edges.iter().map(|e| e.name.clone()).collect();
        // A validated course has unique ids, finite positions and positive lengths; a course
        // built by hand that has not gives an empty graph, on which every plan is an error.
        Graph::new(nodes, arcs, names).unwrap_or_else(|_| Graph {
            ids: Vec::new(),
            positions: Vec::new(),
            edge_names: Vec::new(),
            arcs: Vec::new(),
            first: vec![0],
        })
    }

    pub fn node_count(&self) -> usize {
        self.ids.len()
    }

    pub fn node_index(&self, id: u32) -> Option<usize> {
        self.ids.iter().position(|&i| i == id)
    }

    fn index(&self, id: u32) -> Result<usize, PlanError> {
        self.node_index(id).ok_or(PlanError::UnknownNode(id))
    }

    fn arcs_from(&self, n: usize) -> &[Arc] {
        &self.arcs[self.first[n]..self.first[n + 1]]
    }

    fn heuristic(&self, n: usize, goal: usize) -> f64 {
        (self.positions[n] - self.positions[goal]).norm()
    }

    /// Shortest route between two node ids.
    pub fn plan(&self, from: u32, to: u32) -> Result<Route, PlanError> {
        let (s, t) = (self.index(from)?, self.index(to)?);
        let search = self.search(s, t, None)?;
        Ok(self.route(&search, s, t))
    }

    /// Shortest route with the open and closed lists after every step: the first step is the
    /// initialization (only the start open), each further step follows the expansion of the
    /// best open node, and the last one shows the goal moved to the closed list.
    pub fn plan_traced(&self, from: u32, to: u32) -> Result<(Route, Vec<TraceStep>), PlanError> {
        let (s, t) = (self.index(from)?, self.index(to)?);
        let mut trace = Vec::new();
        let search = self.search(s, t, Some(&mut trace))?;
        Ok((self.route(&search, s, t), trace))
    }

    /// Shortest route from `from` that travels edge `edge` in an allowed direction and ends at
    /// the far end of it (seed §14.4: an edge goal becomes a node goal through that edge).
    pub fn plan_through_edge(&self, from: u32, edge: &str) -> Result<Route, PlanError> {
        let s = self.index(from)?;
        let e = self
            .edge_names
            .iter()
            .position(|n| n == edge)
            .ok_or_else(|| PlanError::UnknownEdge(edge.to_owned()))?;
        let mut best: Option<Route> = None;
        for arc in self.arcs.iter().filter(|a| a.edge == e) {
            let Ok(search) = self.search(s, arc.from, None) else {
                continue;
            };
            let mut route = self.route(&search, s, arc.from);
            route.length_m += arc.length;
            route.nodes.push(self.ids[arc.to]);
            route.edges.push(Traversal {
                edge: arc.edge,
                from: arc.from,
                to: arc.to,
            });
            if best.as_ref().is_none_or(|b| route.length_m < b.length_m) {
                best = Some(route);
            }
        }
        best.ok_or_else(|| PlanError::EdgeUnreachable {
            from,
            edge: edge.to_owned(),
        })
    }

    fn search(
        &self,
        s: usize,
        t: usize,
        mut trace: Option<&mut Vec<TraceStep>>,
    ) -> Result<Search, PlanError> {
        let n = self.node_count();
        let mut st = Search {
            g: vec![f64::INFINITY; n],
            h: (0..n).map(|i| self.heuristic(i, t)).collect(),
            parent: vec![None; n],
            state: vec![State::New; n],
            seq: vec![0; n],
            closed_order: Vec::new(),
        };
        let mut heap = BinaryHeap::new();
        let mut counter = 0u64;
        st.g[s] = 0.0;
        st.state[s] = State::Open;
        heap.push(Key {
            f: st.h[s],
            h: st.h[s],
            seq: counter,
            node: s,
        });
        if let Some(tr) = trace.as_deref_mut() {
            tr.push(self.snapshot(&st));
        }
        while let Some(key) = heap.pop() {
            let u = key.node;
            if st.state[u] != State::Open || st.seq[u] != key.seq {
                continue; // superseded entry
            }
            st.state[u] = State::Closed;
            st.closed_order.push(u);
            if u == t {
                if let Some(tr) = trace.as_deref_mut() {
                    tr.push(self.snapshot(&st));
                }
                return Ok(st);
            }
            for arc in self.arcs_from(u) {
                let v = arc.to;
                let g = st.g[u] + arc.length;
                if g < st.g[v] {
                    st.g[v] = g;
                    st.parent[v] = Some((u, arc.edge));
                    if st.state[v] == State::Closed {
                        st.closed_order.retain(|&c| c != v);
                    }
                    st.state[v] = State::Open;
                    counter += 1;
                    st.seq[v] = counter;
                    heap.push(Key {
                        f: g + st.h[v],
                        h: st.h[v],
                        seq: counter,
                        node: v,
                    });
                }
            }
            if let Some(tr) = trace.as_deref_mut() {
                tr.push(self.snapshot(&st));
            }
        }
        Err(PlanError::Unreachable {
            from: self.ids[s],
            to: self.ids[t],
        })
    }

    fn entry(&self, st: &Search, n: usize) -> TraceEntry {
        TraceEntry {
            node: self.ids[n],
            parent: st.parent[n].map(|(p, _)| self.ids[p]),
            g: st.g[n],
            h: st.h[n],
            f: st.g[n] + st.h[n],
        }
    }

    fn snapshot(&self, st: &Search) -> TraceStep {
        let mut open: Vec<usize> = (0..self.node_count())
            .filter(|&i| st.state[i] == State::Open)
            .collect();
        open.sort_by(|&a, &b| {
            (st.g[a] + st.h[a])
                .total_cmp(&(st.g[b] + st.h[b]))
                .then(st.h[a].total_cmp(&st.h[b]))
                .then(st.seq[a].cmp(&st.seq[b]))
        });
        TraceStep {
            open: open.iter().map(|&i| self.entry(st, i)).collect(),
            closed: st.closed_order.iter().map(|&i| self.entry(st, i)).collect(),
        }
    }

    fn route(&self, st: &Search, s: usize, t: usize) -> Route {
        let mut nodes = vec![t];
        let mut edges = Vec::new();
        let mut n = t;
        while n != s {
            let Some((p, e)) = st.parent[n] else { break };
            edges.push(Traversal {
                edge: e,
                from: p,
                to: n,
            });
            nodes.push(p);
            n = p;
        }
        nodes.reverse();
        edges.reverse();
        Route {
            nodes: nodes.into_iter().map(|i| self.ids[i]).collect(),
            edges,
            length_m: st.g[t],
        }
    }
}
