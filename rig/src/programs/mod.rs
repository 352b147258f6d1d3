//! The test programs the rig runs (each a `hisrig_runtime::task::TestProgram`):
//! the characterisation sweep and the hardware-in-the-loop co-simulation.

pub mod hil;
pub mod sweep;
