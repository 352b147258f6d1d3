//! The seam between the rig task and what moves the rig: a [`TestProgram`] is
//! asked once per Running cycle for its request.

use hisrig_drivers::device::Measurements;
use hisrig_safety::AbortReason;

use crate::record::topics::ProgramPosition;
use crate::record::{EventKind, FixedText, ProgramTopics};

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
    /// The program's own recorded topics (`()`: none).
    type Topics: ProgramTopics;

    /// The request of the `tick`-th Running cycle (program time = tick / rate),
    /// given this cycle's measurements (`now_s`: loop time).
    fn step(&mut self, tick: u64, now_s: f64, m: &Measurements) -> ProgramStep;

    /// Where the program is, for `/rig/state`; `running` is false outside the
    /// Running phase.
    fn position(&self, running: bool) -> ProgramPosition {
        let _ = running;
        ProgramPosition::NONE
    }

    /// The program's own messages of `cycle` at loop time `t_s`.
    fn topics(&self, cycle: u64, t_s: f64, running: bool) -> Self::Topics {
        let _ = (cycle, t_s, running);
        Self::Topics::default()
    }

    /// A note for the run's events, if the program has one this cycle (taken once).
    fn take_note(&mut self) -> Option<(EventKind, FixedText)> {
        None
    }
}
