//! A* on the seed's course (the worked example of §14.4.2) and against an independent Dijkstra
//! on random graphs.

use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::astar::Arc;
use hexapod_nav::{Course, Graph, PlanError, TraceEntry, TraceStep};
use proptest::prelude::*;

fn seed_graph() -> (Course, Graph) {
    let c = Course::seed();
    let g = Graph::from_course(&c);
    (c, g)
}

/// A row of the seed's tables: node (parent), g, h, f as printed (0.1 m).
type Row = (u32, Option<u32>, f64, f64, f64);

fn assert_rows(what: &str, got: &[TraceEntry], want: &[Row]) {
    let got_nodes: Vec<(u32, Option<u32>)> = got.iter().map(|e| (e.node, e.parent)).collect();
    let want_nodes: Vec<(u32, Option<u32>)> = want.iter().map(|r| (r.0, r.1)).collect();
    assert_eq!(got_nodes, want_nodes, "{what}: nodes (parents)");
    for (e, r) in got.iter().zip(want) {
        // The seed prints one decimal; its values are the exact ones rounded.
        for (name, v, p) in [("g", e.g, r.2), ("h", e.h, r.3), ("f", e.f, r.4)] {
            assert!(
                (v - p).abs() <= 0.05 + 1e-9,
                "{what}: node {} {name} = {v:.4}, the seed prints {p}",
                e.node
            );
        }
    }
}

fn assert_step(step: &TraceStep, n: usize, open: &[Row], closed: &[Row]) {
    assert_rows(&format!("step {n} open list"), &step.open, open);
    assert_rows(&format!("step {n} closed list"), &step.closed, closed);
}

#[test]
fn worked_example_first_route() {
    let (c, g) = seed_graph();
    let r = g.plan(0, 8).unwrap();
    assert_eq!(r.nodes, [0, 1, 2, 4, 13, 8]);
    assert!((r.length_m - 20.4).abs() < 1e-9, "{}", r.length_m);
    let names: Vec<&str> = r
        .edges
        .iter()
        .map(|t| c.edges[t.edge].name.as_str())
        .collect();
    // Node 4 via D, not E.
    assert_eq!(names, ["A", "B", "D", "Y", "X"]);
}

#[test]
fn worked_example_trace_matches_the_seeds_tables() {
    let (_, g) = seed_graph();
    let (route, trace) = g.plan_traced(0, 8).unwrap();
    assert_eq!(route.nodes, [0, 1, 2, 4, 13, 8]);
    // Initialization, steps 1–5 as printed, two further expansions (14, 13) and the final
    // table with the goal closed.
    assert_eq!(trace.len(), 9);
    let c0: Row = (0, None, 0.0, 7.5, 7.5);
    let c1: Row = (1, Some(0), 12.1, 6.0, 18.1);
    let c3: Row = (3, Some(1), 14.4, 4.1, 18.5);
    let c2: Row = (2, Some(1), 13.2, 5.7, 18.9);
    let c4: Row = (4, Some(2), 17.5, 2.0, 19.5);
    let o14: Row = (14, Some(3), 16.8, 3.4, 20.2);
    let o13: Row = (13, Some(4), 18.9, 1.5, 20.4);
    let o5: Row = (5, Some(4), 18.8, 1.6, 20.4);
    let o16: Row = (16, Some(4), 26.3, 5.0, 31.3);
    assert_step(&trace[0], 0, &[c0], &[]);
    assert_step(&trace[1], 1, &[c1], &[c0]);
    assert_step(&trace[2], 2, &[c3, c2], &[c0, c1]);
    assert_step(&trace[3], 3, &[c2, o14], &[c0, c1, c3]);
    assert_step(&trace[4], 4, &[c4, o14], &[c0, c1, c3, c2]);
    // Step 5: node 14 keeps parent 3 (17.5 + 1.7 via 4 is not shorter than 16.8).
    assert_step(&trace[5], 5, &[o14, o13, o5, o16], &[c0, c1, c3, c2, c4]);
    // The final table; the seed prints g(8) = 20.3, an erratum: 18.9 + X (1.5) = 20.4, which
    // its f column and the route length agree with.
    let c8: Row = (8, Some(13), 20.4, 0.0, 20.4);
    assert_step(
        &trace[8],
        8,
        &[o5, o16],
        &[c0, c1, c3, c2, c4, o14, o13, c8],
    );
    // Step 4: 4 entered the open list once (via D; E is not shorter).
    let e4 = trace[4].open.iter().find(|e| e.node == 4).unwrap();
    assert!((e4.g - 17.5).abs() < 1e-9);
}

#[test]
fn goal_list_of_the_example_routes_in_order() {
    let (_, g) = seed_graph();
    let goals = [8, 15, 11, 16];
    let mut at = 0;
    let mut total = 0.0;
    for goal in goals {
        let r = g.plan(at, goal).unwrap();
        assert_eq!(r.nodes.first(), Some(&at));
        assert_eq!(r.nodes.last(), Some(&goal));
        total += r.length_m;
        at = goal;
    }
    assert!(total > 20.4);
}

#[test]
fn edge_goals_traverse_the_edge_in_an_allowed_direction() {
    let (c, g) = seed_graph();
    // X from node 0: the shortest way to either end, then across.
    let r = g.plan_through_edge(0, "X").unwrap();
    let last = r.edges.last().unwrap();
    assert_eq!(c.edges[last.edge].name, "X");
    // 0 → 13 is 18.9 (A B D Y), 0 → 8 is 20.4: X is travelled 13 → 8.
    assert_eq!(r.nodes.last(), Some(&8));
    assert!((r.length_m - 20.4).abs() < 1e-9);
    // The seesaw C is one-way 1 → 3: from node 3 the route must go round to 1 first, which
    // is impossible (nodes 0–2 cannot be reached once the plateau is left).
    assert_eq!(
        g.plan_through_edge(3, "C"),
        Err(PlanError::EdgeUnreachable {
            from: 3,
            edge: "C".into()
        })
    );
    let r = g.plan_through_edge(1, "C").unwrap();
    assert_eq!(r.nodes, [1, 3]);
    // An edge goal at the start: the edge itself.
    let r = g.plan_through_edge(4, "Y").unwrap();
    assert_eq!(r.nodes, [4, 13]);
    assert!((r.length_m - 1.4).abs() < 1e-12);
}

#[test]
fn errors_not_panics() {
    let (_, g) = seed_graph();
    assert_eq!(g.plan(0, 99), Err(PlanError::UnknownNode(99)));
    assert_eq!(g.plan(99, 0), Err(PlanError::UnknownNode(99)));
    assert_eq!(
        g.plan_through_edge(0, "W"),
        Err(PlanError::UnknownEdge("W".into()))
    );
    // Nodes 0–2 cannot be reached from below the plateau (C, D, E are one-way down).
    assert_eq!(g.plan(4, 0), Err(PlanError::Unreachable { from: 4, to: 0 }));
    assert!(
        g.plan(4, 2)
            .unwrap_err()
            .to_string()
            .contains("cannot be reached")
    );
    // A trivial route.
    let r = g.plan(5, 5).unwrap();
    assert_eq!(r.nodes, [5]);
    assert!(r.edges.is_empty() && r.length_m == 0.0);
    // Invalid graphs are refused.
    let bad = Graph::new(
        vec![(0, Vector2::zeros())],
        vec![Arc {
            from: 0,
            to: 3,
            length: 1.0,
            edge: 0,
        }],
        vec!["a".into()],
    );
    assert!(matches!(bad, Err(PlanError::InvalidGraph(_))));
}

/// Dijkstra written independently: O(n²), over the raw arc list.
fn dijkstra(n: usize, edges: &Edges, s: usize, t: usize) -> Option<f64> {
    let arcs = arcs_of(edges);
    let mut dist = vec![f64::INFINITY; n];
    let mut done = vec![false; n];
    dist[s] = 0.0;
    loop {
        let u = (0..n)
            .filter(|&i| !done[i] && dist[i].is_finite())
            .min_by(|&a, &b| dist[a].partial_cmp(&dist[b]).unwrap())?;
        if u == t {
            return Some(dist[t]);
        }
        done[u] = true;
        for &(a, b, l, _) in &arcs {
            if a == u && dist[u] + l < dist[b] {
                dist[b] = dist[u] + l;
            }
        }
    }
}

/// A random graph: node positions and edges `(a, b, length, two_way)`.
type Edges = Vec<(usize, usize, f64, bool)>;

fn random_graph() -> impl Strategy<Value = (Vec<Vector2<f64>>, Edges)> {
    (2usize..14).prop_flat_map(|n| {
        let nodes = prop::collection::vec((-10.0..10.0f64, -10.0..10.0f64), n);
        let edges = prop::collection::vec((0..n, 0..n, 1.0..3.0f64, any::<bool>()), 0..3 * n);
        (nodes, edges).prop_map(|(nodes, edges)| {
            let pos: Vec<Vector2<f64>> = nodes.iter().map(|&(x, y)| Vector2::new(x, y)).collect();
            let edges = edges
                .into_iter()
                // Lengths at least the straight distance, as the course requires.
                .map(|(a, b, stretch, two_way)| {
                    (a, b, (pos[a] - pos[b]).norm() * stretch + 0.01, two_way)
                })
                .collect();
            (pos, edges)
        })
    })
}

/// The directed arcs `(from, to, length, edge)` of the edges.
fn arcs_of(edges: &Edges) -> Vec<(usize, usize, f64, usize)> {
    let mut out = Vec::new();
    for (k, &(a, b, l, two_way)) in edges.iter().enumerate() {
        out.push((a, b, l, k));
        if two_way {
            out.push((b, a, l, k));
        }
    }
    out
}

fn graph_of(pos: &[Vector2<f64>], edges: &Edges) -> Graph {
    let nodes = pos
        .iter()
        .enumerate()
        .map(|(i, p)| (100 + i as u32, *p))
        .collect();
    let a = arcs_of(edges)
        .into_iter()
        .map(|(from, to, length, edge)| Arc {
            from,
            to,
            length,
            edge,
        })
        .collect();
    let names = (0..edges.len()).map(|k| format!("e{k}")).collect();
    Graph::new(nodes, a, names).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(500))]

    /// A* finds the same cost as Dijkstra, always, and reports unreachable goals as errors.
    #[test]
    fn astar_cost_equals_dijkstra((pos, edges) in random_graph(), s in 0usize..14, t in 0usize..14) {
        let n = pos.len();
        let (s, t) = (s % n, t % n);
        let g = graph_of(&pos, &edges);
        let want = dijkstra(n, &edges, s, t);
        match (g.plan(100 + s as u32, 100 + t as u32), want) {
            (Ok(r), Some(d)) => {
                prop_assert!((r.length_m - d).abs() < 1e-9, "A* {} vs Dijkstra {d}", r.length_m);
                // The route is a real walk along the arcs and its length adds up.
                let mut sum = 0.0;
                for e in &r.edges {
                    let (a, b, l, two_way) = edges[e.edge];
                    prop_assert!((a, b) == (e.from, e.to) || two_way && (b, a) == (e.from, e.to));
                    sum += l;
                }
                prop_assert!((sum - r.length_m).abs() < 1e-9);
                prop_assert_eq!(r.nodes.first().copied(), Some(100 + s as u32));
                prop_assert_eq!(r.nodes.last().copied(), Some(100 + t as u32));
                // The trace ends with the goal closed at the same cost.
                let (_, trace) = g.plan_traced(100 + s as u32, 100 + t as u32).unwrap();
                let last = trace.last().unwrap().closed.last().unwrap();
                prop_assert_eq!(last.node, 100 + t as u32);
                prop_assert!((last.g - d).abs() < 1e-9);
            }
            (Err(PlanError::Unreachable { .. }), None) => {}
            (got, want) => prop_assert!(false, "A* {got:?}, Dijkstra {want:?}"),
        }
    }

    /// An edge goal costs the best of its allowed directions: min d(s, a) + l, d(s, b) + l.
    #[test]
    fn edge_goal_cost_equals_dijkstra((pos, edges) in random_graph(), s in 0usize..14, k in 0usize..40) {
        let n = pos.len();
        let s = s % n;
        prop_assume!(!edges.is_empty());
        let k = k % edges.len();
        let g = graph_of(&pos, &edges);
        let (a, b, l, two_way) = edges[k];
        let forward = dijkstra(n, &edges, s, a).map(|d| d + l);
        let backward = if two_way { dijkstra(n, &edges, s, b).map(|d| d + l) } else { None };
        let want = match (forward, backward) {
            (Some(x), Some(y)) => Some(x.min(y)),
            (x, y) => x.or(y),
        };
        match (g.plan_through_edge(100 + s as u32, &format!("e{k}")), want) {
            (Ok(r), Some(d)) => prop_assert!((r.length_m - d).abs() < 1e-9),
            (Err(PlanError::EdgeUnreachable { .. }), None) => {}
            (got, want) => prop_assert!(false, "{got:?} vs {want:?}"),
        }
    }
}
