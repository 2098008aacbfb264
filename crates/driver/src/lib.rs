//! Hardware drivers for the hexapod (seed §4.2, §12.1).
//!
//! This crate will own the Lynxmotion SSC-32 protocol (group moves, queries, stop) over a real
//! serial port, per-servo calibration (channel, direction, centre, µs per radian, limits), the
//! link-budget check for a servo frame rate, and camera frames over serial (CMUcam3).
