//! Navigation for the hexapod (seed ch. 13, 14, 20).
//!
//! This crate will own the course map (nodes, directed edges with kinds and command queues),
//! A* with the Euclidean heuristic and its trace, the mission layers (goal, path, transfer and
//! motion management, localization by crossroads) and the two-PI-loop line-tracking controller
//! that turns floor goal points into a gait command (v, φ, θ).
