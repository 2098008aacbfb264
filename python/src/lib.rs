//! Python bindings for the hexapod, imported as `hexapod` (pyo3, built with maturin).
//!
//! This crate will wrap the workspace's crates for notebooks — kinematics, gait, vision,
//! navigation, simulation and MCAP logs as numpy arrays — and re-implement nothing.
