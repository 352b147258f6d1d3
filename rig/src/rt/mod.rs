//! The real-time side of the rig: thread set-up (SCHED_FIFO, mlockall, pinning)
//! and timing statistics. The loop itself arrives with the real-time loop issue.

pub mod sched;
pub mod stats;
