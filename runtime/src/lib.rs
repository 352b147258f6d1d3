//! hisrig runtime: what every test on the rig runs on, whatever the program.
//!
//! - [`rt`]: the fixed-rate real-time loop (absolute deadlines, SCHED_FIFO,
//!   mlockall, pinning) and its timing statistics.
//! - [`record`]: the recorder: samples and events from the loop through
//!   lock-free queues into an MCAP file.
//! - [`task`]: the rig task (one tick: read the device, supervise, ask the
//!   program, filter, write, record) and the [`task::TestProgram`] seam.
//! - [`config`]: the rig config (TOML), validated with the key, value and range.
//! - [`device`]: opens the device a [`hisrig_drivers::device::DeviceSpec`] names.
//! - [`session`]: owns device, supervisor, recorder and HPU and runs a program.
//! - [`lockstep`]: the rig task and the simulated device stepped together on a
//!   synthetic clock (no threads, no sleeping), for deterministic tests.
//! - [`synthetic`]: a whole recorded run on that synthetic clock, as fast as
//!   the CPU goes (`hisrig sweep --synthetic-clock`).
//!
//! No command-line parsing here: the `hisrig` binary (`rig/`) does that.

pub mod config;
pub mod device;
pub mod error;
pub mod lockstep;
pub mod record;
pub mod rt;
pub mod session;
pub mod synthetic;
pub mod task;

pub use error::RuntimeError;
