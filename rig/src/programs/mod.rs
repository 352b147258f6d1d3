//! The test programs the rig runs (each a `hisrig_runtime::task::TestProgram`):
//! the characterisation sweep, the hardware-in-the-loop co-simulation and the
//! actuator identification.

pub mod hil;
pub mod identify;
pub mod sweep;
