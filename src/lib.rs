//! The hexapod controller's composition, behind the `hexapodd` binary and the Python package:
//! the fixed-rate loop in simulation and on the servo board, logging and replay, teleoperation,
//! calibration and the gait optimization's command. It composes the workspace's crates; no
//! algorithm lives here.

pub mod calibrate;
pub mod campaign;
pub mod controller;
pub mod hardware;
pub mod log;
pub mod optimize_gait;
pub mod perception;
pub mod plot;
pub mod replay;
pub mod rt;
pub mod run;
pub mod scene;
pub mod teleop;
pub mod teleop_input;
pub mod teleop_run;
