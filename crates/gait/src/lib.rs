//! Gait generation for the hexapod (seed ch. 16–19, App. C).
//!
//! This crate will own the gait patterns as data (tripod, ripple, wave: phase offsets and duty
//! factor), the extreme positions AEP/PEP (eqs. 17.11–17.12), the constraint solver (reach
//! annulus, joint limits, leg domains; lower v, then θ), the foot trajectory with its optimized
//! z profile, and the trajectory optimizer, which takes its cost as a closure so that this
//! crate does not depend on the simulator.
