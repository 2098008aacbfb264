//! Navigation for the hexapod (seed ch. 13, 14, 20).
//!
//! This crate owns the course description ([`course`]): the map that navigation plans over and
//! the simulator renders — floor regions, nodes, directed edges with their kinds and the tape
//! geometry of the on-line edges — loaded from TOML and validated. It will own A* with the
//! Euclidean heuristic and its trace, the mission layers (goal, path, transfer and motion
//! management, localization by crossroads) and the two-PI-loop line-tracking controller that
//! turns floor goal points into a gait command (v, φ, θ).

pub mod course;

pub use course::{
    Course, CourseConfig, Edge, EdgeKind, FloorRegion, Material, Node, NodeKind, Segment, Tape,
};
