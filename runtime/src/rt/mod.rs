//! The real-time side of the rig: thread set-up (SCHED_FIFO, mlockall, pinning),
//! the fixed-rate loop and its timing statistics.

pub mod cycle;
pub mod sched;
pub mod stats;
