//! How a run ended, and what the loop shares with the threads that watch it.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

/// How the run ended (the binary maps each to its exit status).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Outcome {
    /// Still running.
    Running,
    /// The whole program ran and the unit is back at rest.
    Completed,
    /// Stopped on request (Ctrl-C, SIGTERM): safe stop done.
    Interrupted,
    /// A fault stopped the run: safe stop done, see the events.
    Fault,
    /// Emergency stop.
    EStop,
    /// The pre-run checks never passed: nothing moved.
    NotArmed,
}

impl Outcome {
    const ALL: [Outcome; 6] = [
        Outcome::Running,
        Outcome::Completed,
        Outcome::Interrupted,
        Outcome::Fault,
        Outcome::EStop,
        Outcome::NotArmed,
    ];

    /// Its place in [`Outcome::ALL`], for the shared atomic (not an exit code).
    fn index(self) -> u8 {
        Outcome::ALL.iter().position(|o| *o == self).unwrap_or(0) as u8
    }

    fn from_index(v: u8) -> Outcome {
        Outcome::ALL
            .get(usize::from(v))
            .copied()
            .unwrap_or(Outcome::Running)
    }
}

/// What the loop shares with the display thread and the signal handlers (atomics
/// only).
#[derive(Debug, Default)]
pub struct Shared {
    /// Program time in microseconds.
    pub program_us: AtomicU64,
    /// Run state, as the recorded `run_state` code (`ControllerState`).
    pub state: AtomicU8,
    /// The outcome, by [`Shared::set_outcome`].
    outcome: AtomicU8,
    /// Set by a signal handler: stop safely.
    pub stop_requested: Arc<AtomicBool>,
}

impl Shared {
    /// The outcome so far.
    pub fn outcome(&self) -> Outcome {
        Outcome::from_index(self.outcome.load(Ordering::Relaxed))
    }

    /// Sets the outcome.
    pub fn set_outcome(&self, outcome: Outcome) {
        self.outcome.store(outcome.index(), Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_outcome_goes_through_the_atomic() {
        let s = Shared::default();
        assert_eq!(s.outcome(), Outcome::Running);
        for o in Outcome::ALL {
            s.set_outcome(o);
            assert_eq!(s.outcome(), o);
        }
    }
}
