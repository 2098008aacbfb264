//! Navigation for the hexapod (seed ch. 13, 14, 20).
//!
//! This crate owns:
//! * the course description ([`course`]): the map that navigation plans over and the
//!   simulator renders — floor regions, nodes, directed edges with their kinds, the tape
//!   geometry of the on-line edges and each edge's command queue — loaded from TOML and
//!   validated;
//! * route planning ([`astar`]): A* with the Euclidean heuristic, node and edge goals, and a
//!   trace of the open and closed lists;
//! * the mission layers ([`mission`], [`motion`], [`transfer`]): goal, path, transfer and motion
//!   management and localization by crossroads, each a state machine stepped with plain values;
//! * the line-tracking controller ([`line_tracker`]): two PI loops that turn the floor goal
//!   points into a gait command (v, φ, θ).
//!
//! It does not own the vision (goal points come in as floor points in the body frame) nor the
//! gait (the output is a [`GaitCommand`](hexapod_kinematics::GaitCommand)).
//!
//! ```
//! use hexapod_nav::{Course, Graph};
//!
//! let course = Course::seed();
//! let route = Graph::from_course(&course).plan(0, 8).unwrap();
//! assert_eq!(route.nodes, [0, 1, 2, 4, 13, 8]);
//! assert!((route.length_m - 20.4).abs() < 1e-9);
//! ```

pub mod astar;
pub mod course;
pub mod generator;
pub mod line_tracker;
pub mod mission;
pub mod motion;
pub mod transfer;
pub mod view;

pub use astar::{Graph, PlanError, Route, TraceEntry, TraceStep};
pub use course::{
    Bend, BlockConfig, Course, CourseConfig, Edge, EdgeKind, FloorRegion, HumpsConfig, Material,
    Node, NodeKind, RampConfig, Segment, StepsConfig, Tape, TerrainConfig, Traversal,
};
pub use line_tracker::{LineTracker, LineTrackerConfig, TapeEstimate};
pub use mission::{Goal, Mission, MissionConfig, MissionOutput, MissionStatus, Perception};
pub use motion::{MotionCommand, MotionConfig, MotionManager, MotionOutput, MotionStatus};
pub use transfer::{Action, QueuedCommand, StopCriterion};
pub use view::LineView;
