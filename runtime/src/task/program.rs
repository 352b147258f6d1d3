//! The seam between the rig task and what moves the rig: a [`TestProgram`] is
//! asked once per Running cycle for its request.

use hisrig_drivers::device::Measurements;
use hisrig_safety::AbortReason;

use crate::record::{EventKind, FixedText, Sample};

/// What a test program asks for in one Running cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProgramStep {
    /// Positions (m, left and right) for the safety layer to send.
    Request([f64; 2]),
    /// The program is over: stop safely, the run completed.
    Finished,
    /// Stop the run as a fault, for the program's own reason.
    Abort {
        /// Why.
        reason: AbortReason,
        /// The value past its limit.
        value: f64,
        /// The limit.
        limit: f64,
    },
}

/// What moves the rig: asked once per Running cycle, in the loop thread, so it
/// must not allocate, lock, log or do I/O.
pub trait TestProgram: Send {
    /// The request of the `tick`-th Running cycle (program time = tick / rate),
    /// given this cycle's measurements (`now_s`: loop time).
    fn step(&mut self, tick: u64, now_s: f64, m: &Measurements) -> ProgramStep;

    /// Adds the program's own fields to this cycle's sample; `running` is false
    /// outside the Running phase.
    fn fill(&self, sample: &mut Sample, running: bool);

    /// A note for the run's events, if the program has one this cycle (taken once).
    fn take_note(&mut self) -> Option<(EventKind, FixedText)> {
        None
    }
}
