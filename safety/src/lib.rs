//! hisrig safety logic: envelope limits, watchdogs, the run state machine and
//! safe-stop trajectories. Pure logic, no I/O.
//!
//! Empty until the real-time loop issue lands; the crate exists so the workspace has
//! its final shape from the start.
