//! Simulation of the hexapod and its world (seed ch. 7–8, App. G).
//!
//! This crate will own the seed's dynamic model (discrete servo model, spring–damper foot
//! contact, free rigid body coupled to the legs' Newton–Euler dynamics), a rapier3d rigid-body
//! model behind the same actuator/sensor interface, the course world (floor regions, tape,
//! terrain) and the simulated pinhole camera that renders what the robot sees.
