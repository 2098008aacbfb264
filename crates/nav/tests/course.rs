//! The course file: loading, validation and the tape geometry.

use hexapod_kinematics::ConfigError;
use hexapod_kinematics::nalgebra::Vector2;
use hexapod_nav::course::{DEFAULT_COURSE_TOML, TEST_COURSE_TOML};
use hexapod_nav::{Course, EdgeKind, NodeKind, Segment, Tape};
use proptest::prelude::*;

/// Table 14.1's edge lengths, m.
const TABLE_14_1: [(&str, f64); 24] = [
    ("A", 12.1),
    ("B", 1.1),
    ("C", 2.3),
    ("D", 4.3),
    ("E", 4.8),
    ("F", 8.8),
    ("G", 2.4),
    ("H", 1.5),
    ("I", 0.5),
    ("J", 1.2),
    ("K", 2.7),
    ("L", 1.3),
    ("M", 0.9),
    ("N", 1.9),
    ("O", 8.2),
    ("P", 0.9),
    ("Q", 6.6),
    ("R", 5.8),
    ("S", 0.5),
    ("T", 1.7),
    ("U", 4.4),
    ("V", 1.2),
    ("X", 1.5),
    ("Y", 1.4),
];

/// Table 14.2's node coordinates, m.
const TABLE_14_2: [(u32, f64, f64); 17] = [
    (0, 0.0, 0.0),
    (1, 7.1, 4.6),
    (2, 7.1, 5.6),
    (3, 4.8, 4.6),
    (4, 2.9, 5.7),
    (5, 2.9, 6.2),
    (6, 2.9, 7.4),
    (7, 2.9, 8.2),
    (8, 1.7, 7.3),
    (9, 5.6, 7.3),
    (10, 6.7, 7.3),
    (11, 5.0, 11.2),
    (12, 4.7, 11.0),
    (13, 1.6, 5.8),
    (14, 2.9, 4.1),
    (15, 1.9, 9.7),
    (16, -0.5, 2.8),
];

#[test]
fn seed_course_has_the_seeds_nodes_and_edges() {
    let c = Course::seed();
    assert_eq!(c.nodes.len(), 17);
    for (id, x, y) in TABLE_14_2 {
        let n = &c.nodes[c.node_index(id).unwrap()];
        assert!(
            (n.position - Vector2::new(x, y)).norm() < 1e-12,
            "node {id}"
        );
    }
    assert_eq!(c.edges.len(), 24);
    for (name, len) in TABLE_14_1 {
        let e = c
            .edges
            .iter()
            .find(|e| e.name == name)
            .unwrap_or_else(|| panic!("edge {name}"));
        assert_eq!(e.length, len, "edge {name}");
        if let Some(t) = &e.tape {
            assert!(
                (t.length() - len).abs() <= 0.05 * len,
                "edge {name}: tape {} m",
                t.length()
            );
        }
    }
    // The worked example's connectivity (§14.4.2).
    let ends = |name: &str| {
        let e = c.edges.iter().find(|e| e.name == name).unwrap();
        let mut v = [c.nodes[e.from].id, c.nodes[e.to].id];
        v.sort();
        v
    };
    for (name, a, b) in [
        ("A", 0, 1),
        ("B", 1, 2),
        ("C", 1, 3),
        ("G", 3, 14),
        ("D", 2, 4),
        ("E", 2, 4),
        ("L", 4, 5),
        ("Y", 4, 13),
        ("F", 4, 16),
        ("X", 8, 13),
    ] {
        assert_eq!(ends(name), [a, b], "edge {name}");
    }
    assert_eq!(c.nodes[c.node_index(0).unwrap()].kind, NodeKind::Start);
    // X (1.5 m) joins nodes 1.503 m apart: the tables' rounding is tolerated.
    // One-way edges exist (the seesaw) and there are on-line and off-line edges.
    assert!(c.edges.iter().any(|e| e.one_way));
    assert!(c.edges.iter().any(|e| e.kind == EdgeKind::Line));
    assert!(
        c.edges
            .iter()
            .any(|e| e.kind != EdgeKind::Line && e.tape.is_none())
    );
}

#[test]
fn no_tape_curve_is_sharper_than_half_a_metre() {
    for c in [Course::seed(), Course::test_course()] {
        for (_, s) in c.tape_segments() {
            if let Segment::Arc { radius, .. } = s {
                assert!(*radius >= 0.5);
            }
        }
        // Tapes are continuous from node to node.
        for e in &c.edges {
            if let Some(t) = &e.tape {
                for w in t.segments.windows(2) {
                    assert!((w[0].end() - w[1].start()).norm() < 1e-9, "edge {}", e.name);
                }
                assert!((t.segments[0].start() - c.nodes[e.from].position).norm() < 1e-9);
                assert!((t.segments.last().unwrap().end() - c.nodes[e.to].position).norm() < 1e-9);
            }
        }
    }
}

#[test]
fn test_course_has_crossroads_a_dead_end_and_grey_tiles() {
    let c = Course::test_course();
    let degree = |n: usize| {
        c.edges
            .iter()
            .filter(|e| e.tape.is_some() && (e.from == n || e.to == n))
            .count()
    };
    let crossroads = (0..c.nodes.len()).filter(|&n| degree(n) >= 3).count();
    assert!(crossroads >= 2, "{crossroads} crossroads");
    assert!((0..c.nodes.len()).any(|n| degree(n) == 1), "a dead end");
    assert!(
        c.floor
            .iter()
            .any(|r| r.material == hexapod_nav::Material::Grey)
    );
}

#[test]
fn filleted_polyline_has_the_geometric_length() {
    // An L of two 2 m legs with a 0.5 m fillet: 4 − 2r + πr/2.
    let pts = [
        Vector2::new(0.0, 0.0),
        Vector2::new(2.0, 0.0),
        Vector2::new(2.0, 2.0),
    ];
    let t = Tape::from_polyline(&pts, 0.5).unwrap();
    let expected = 4.0 - 2.0 * 0.5 + std::f64::consts::PI * 0.5 / 2.0;
    assert!((t.length() - expected).abs() < 1e-12);
    // The arc's midpoint is r (√2 − 1) inside the corner.
    let mid = t.point_at(t.length() / 2.0);
    let corner = Vector2::new(2.0, 0.0);
    assert!(((mid - corner).norm() - 0.5 * (2f64.sqrt() - 1.0)).abs() < 1e-9);
    assert!(t.distance_to(&Vector2::new(1.0, 0.01)) - 0.01 < 1e-12);
    // A corner too tight for its segments is refused.
    let short = [
        Vector2::new(0.0, 0.0),
        Vector2::new(0.3, 0.0),
        Vector2::new(0.3, 0.3),
    ];
    assert!(Tape::from_polyline(&short, 0.5).is_err());
    assert!(Tape::from_polyline(&pts[..1], 0.5).is_err());
}

fn invalid_key(text: &str) -> String {
    match Course::parse(text, "course.toml") {
        Err(ConfigError::Invalid { key, .. }) => key,
        other => panic!("expected a validation error, got {other:?}"),
    }
}

const SMALL: &str = r#"
name = "small"
tape_width_m = 0.019
[[nodes]]
id = 0
position = [0.0, 0.0]
kind = "start"
[[nodes]]
id = 1
position = [2.0, 0.0]
kind = "dead_end"
[[edges]]
name = "A"
from = 0
to = 1
length_m = 2.0
kind = "line"
"#;

#[test]
fn bad_courses_are_refused_with_the_key() {
    assert!(Course::parse(SMALL, "course.toml").is_ok());
    assert_eq!(
        invalid_key(&SMALL.replace("to = 1", "to = 7")),
        "edges[0].to"
    );
    assert_eq!(
        invalid_key(&SMALL.replace("tape_width_m = 0.019", "tape_width_m = -0.019")),
        "tape_width_m"
    );
    assert_eq!(
        invalid_key(&SMALL.replace("length_m = 2.0", "length_m = 1.9")),
        "edges[0].length_m"
    );
    assert_eq!(
        invalid_key(&SMALL.replace("length_m = 2.0", "length_m = 2.5")),
        "edges[0].waypoints"
    );
    let dup = format!(
        "{SMALL}\n[[edges]]\nname = \"A\"\nfrom = 1\nto = 0\nlength_m = 2.0\nkind = \"off_line\"\n"
    );
    assert_eq!(invalid_key(&dup), "edges[1].name");
    let island = format!("{SMALL}\n[[nodes]]\nid = 2\nposition = [5.0, 5.0]\nkind = \"goal\"\n");
    assert_eq!(invalid_key(&island), "nodes[2]");
    let one_way = SMALL
        .replace("kind = \"line\"", "kind = \"line\"\none_way = true")
        .replace("from = 0\nto = 1", "from = 1\nto = 0");
    assert_eq!(invalid_key(&one_way), "nodes[1]");
    let same = SMALL
        .replace("position = [2.0, 0.0]", "position = [0.0, 0.0]")
        .replace("length_m = 2.0", "length_m = 0.1");
    assert_eq!(invalid_key(&same), "edges[0].waypoints");
    let tight = SMALL.replace("kind = \"line\"", "kind = \"line\"\ncorner_radius_m = 0.3");
    assert_eq!(invalid_key(&tight), "edges[0].corner_radius_m");
    match Course::parse(
        &SMALL.replace("kind = \"start\"", "kind = \"begin\""),
        "course.toml",
    ) {
        Err(ConfigError::Parse { message, .. }) => assert!(message.contains("begin"), "{message}"),
        other => panic!("{other:?}"),
    }
}

const TERRAIN_COURSE: &str = include_str!("../../../config/terrain_course.toml");

#[test]
fn terrain_pieces_load_and_bad_ones_are_refused_with_the_key() {
    let c = Course::parse(TERRAIN_COURSE, "terrain_course.toml").unwrap();
    assert_eq!(c.terrain.len(), 5);
    let with = |piece: &str| format!("{SMALL}\n[[terrain]]\n{piece}");
    let ramp = "kind = \"ramp\"\nstart = [0.5, 0.0]\nheading_rad = 0.0\nlength_m = 0.8\nwidth_m = 0.6\nslope_rad = 0.157";
    assert!(Course::parse(&with(ramp), "course.toml").is_ok());
    assert_eq!(
        invalid_key(&with(&ramp.replace("slope_rad = 0.157", "slope_rad = 1.2"))),
        "terrain[0].slope_rad"
    );
    assert_eq!(
        invalid_key(&with(
            &ramp.replace("slope_rad = 0.157", "slope_rad = -0.157")
        )),
        "terrain[0].end height"
    );
    assert_eq!(
        invalid_key(&with(&ramp.replace("width_m = 0.6", "width_m = -0.6"))),
        "terrain[0].width_m"
    );
    let steps = "kind = \"steps\"\nstart = [0.5, 0.0]\nheading_rad = 0.0\nwidth_m = 0.6\ncount = 0\nrun_m = 0.4\nrise_m = 0.11";
    assert_eq!(invalid_key(&with(steps)), "terrain[0].count");
    let humps =
        "kind = \"humps\"\ncenter = [1.0, 0.0]\nsize_m = [1.0, 1.0]\ncell_m = 0.0001\nbumps = []";
    assert_eq!(invalid_key(&with(humps)), "terrain[0].cell_m");
    // Unknown kinds and keys are parse errors that name the place.
    for bad in [ramp.replace("ramp", "cliff"), format!("{ramp}\ncolour = 3")] {
        match Course::parse(&with(&bad), "course.toml") {
            Err(ConfigError::Parse { message, .. }) => {
                assert!(message.contains("line "), "{message}")
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn corrupted_course_files_never_panic(start in 0usize..DEFAULT_COURSE_TOML.len(), len in 0usize..60, byte in 32u8..127) {
        let mut bytes = DEFAULT_COURSE_TOML.as_bytes().to_vec();
        let end = (start + len).min(bytes.len());
        bytes.drain(start..end);
        if start < bytes.len() {
            bytes[start] = byte;
        }
        let _ = Course::parse(&String::from_utf8_lossy(&bytes), "course.toml");
    }

    #[test]
    fn corrupted_test_courses_never_panic(start in 0usize..TEST_COURSE_TOML.len(), len in 0usize..60) {
        let mut bytes = TEST_COURSE_TOML.as_bytes().to_vec();
        let end = (start + len).min(bytes.len());
        bytes.drain(start..end);
        let _ = Course::parse(&String::from_utf8_lossy(&bytes), "course.toml");
    }

    /// Distance to a filleted tape equals the brute-force distance to densely sampled points.
    #[test]
    fn tape_distance_matches_sampling(px in -1.0..3.0f64, py in -1.0..3.0f64, r in 0.5..0.9f64) {
        let pts = [Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 2.0), Vector2::new(0.5, 2.5)];
        let t = Tape::from_polyline(&pts, r).unwrap();
        let p = Vector2::new(px, py);
        let n = 20000;
        let brute = (0..=n).map(|k| (t.point_at(t.length() * k as f64 / n as f64) - p).norm()).fold(f64::INFINITY, f64::min);
        prop_assert!((t.distance_to(&p) - brute).abs() < 1e-3);
        prop_assert!(t.distance_to(&p) <= brute + 1e-12);
    }

    /// Projection onto a tape finds the point of the brute-force nearest sample, its distance is
    /// the tape distance, and a point on the tape projects to its own arc length.
    #[test]
    fn tape_projection_matches_sampling(px in -1.0..3.0f64, py in -1.0..3.0f64, r in 0.5..0.9f64, u in 0.0..1.0f64) {
        let pts = [Vector2::new(0.0, 0.0), Vector2::new(2.0, 0.0), Vector2::new(2.0, 2.0), Vector2::new(0.5, 2.5)];
        let t = Tape::from_polyline(&pts, r).unwrap();
        let p = Vector2::new(px, py);
        let (s, d) = t.project(&p);
        prop_assert!((d - t.distance_to(&p)).abs() < 1e-12);
        prop_assert!(((t.point_at(s) - p).norm() - d).abs() < 1e-9);
        let on = t.point_at(u * t.length());
        let (s_on, d_on) = t.project(&on);
        prop_assert!(d_on < 1e-9);
        prop_assert!((s_on - u * t.length()).abs() < 1e-6, "{s_on} vs {}", u * t.length());
        // The direction is the unit tangent: the central difference of the points.
        let h = 1e-5;
        let sm = (u * t.length()).clamp(h, t.length() - h);
        let fd = (t.point_at(sm + h) - t.point_at(sm - h)) / (2.0 * h);
        prop_assert!((t.direction_at(sm) - fd).norm() < 1e-4);
    }
}
