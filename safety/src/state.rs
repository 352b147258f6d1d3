//! The run state machine: idle -> armed -> running -> stopping -> idle, with
//! fault and e-stop reachable from every state and latched until an explicit,
//! confirmed reset. Requests are refused with a reason, never a panic.
//!
//! ```text
//! state     | Arm        | Start      | Stop     | Reset         | EStop | fault | e-stop cause
//! ----------+------------+------------+----------+---------------+-------+-------+-------------
//! Idle      | Armed (1)  | refused    | refused  | refused       | EStop | Fault | EStop
//! Armed     | refused    | Running(1) | Stopping | refused       | EStop | Fault | EStop
//! Running   | refused    | refused    | Stopping | refused       | EStop | Fault | EStop
//! Stopping  | refused    | refused    | (stays)  | refused       | EStop | Fault | EStop
//! Fault     | refused    | refused    | refused  | pending (1,2) | EStop | -     | EStop
//! EStop     | refused    | refused    | refused  | pending (1,2) | (3)   | -     | -
//! ```
//! (1) only when the guard the supervisor evaluates passes (pre-run checks; reset
//! conditions). (2) a reset does not leave the latched state by itself: it makes
//! the supervisor send ClearFault and waits for the device to confirm
//! ([`StateMachine::reset_confirmed`] -> Idle) or for the timeout
//! ([`StateMachine::abandon_reset`]). (3) accepted, stays, cancels a pending reset.
//! Stopping -> Idle when the safe stop completes ([`StateMachine::stop_complete`]).

use crate::cause::{Cause, Causes};
use crate::list::FixedList;
use crate::observation::Side;
use crate::preflight::{CheckSet, PreflightReport};

/// The supervisor's run state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RunState {
    /// Not running; the device is disabled and nothing is sent.
    Idle,
    /// Pre-run checks passed; the device is being enabled and holds position.
    Armed,
    /// The program's setpoints go through the envelope to the device.
    Running,
    /// A requested stop: the safe-stop trajectory to zero, then Idle.
    Stopping,
    /// A fault is latched: safe stop to zero, disable, wait for a reset.
    Fault,
    /// Emergency stop, latched: the device is told to e-stop every cycle.
    EStop,
}

impl RunState {
    /// True in Fault and EStop, which only a reset leaves.
    pub fn is_latched(self) -> bool {
        matches!(self, RunState::Fault | RunState::EStop)
    }

    /// True in the states where the device is enabled (or being enabled) and fed
    /// setpoints: Armed, Running, Stopping. The watchdogs guard these.
    pub fn device_in_use(self) -> bool {
        matches!(
            self,
            RunState::Armed | RunState::Running | RunState::Stopping
        )
    }

    /// Lower-case name, for messages.
    pub fn name(self) -> &'static str {
        match self {
            RunState::Idle => "idle",
            RunState::Armed => "armed",
            RunState::Running => "running",
            RunState::Stopping => "stopping",
            RunState::Fault => "fault",
            RunState::EStop => "e-stop",
        }
    }
}

impl std::fmt::Display for RunState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What an operator (or the program's end, or a signal) can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Request {
    /// Run the pre-run checks and, if they pass, enable the device: Idle -> Armed.
    Arm,
    /// Start the program: Armed -> Running.
    Start,
    /// Stop safely: Armed or Running -> Stopping -> Idle.
    Stop,
    /// Leave Fault or EStop once the causes are gone and the actuators are at rest.
    Reset,
    /// Emergency stop, from anywhere, always accepted.
    EStop,
}

impl std::fmt::Display for Request {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Request::Arm => "arm",
            Request::Start => "start",
            Request::Stop => "stop",
            Request::Reset => "reset",
            Request::EStop => "e-stop",
        })
    }
}

/// Why a request was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// The request means nothing in this state.
    #[error("{request} refused in state {state}")]
    WrongState {
        /// The request.
        request: Request,
        /// The state it arrived in.
        state: RunState,
    },
    /// Pre-run checks failed: which, and the first one's reason (the full report
    /// with every reason: `Supervisor::preflight`). A summary rather than the
    /// report, so a refusal stays a small value.
    #[error("pre-run checks failed: {failed} (first: {first})")]
    Preflight {
        /// The failed checks.
        failed: CheckSet,
        /// The reason of the first.
        first: Cause,
    },
    /// Reset refused: the safe stop has not completed (and the device not been
    /// told to disable) yet.
    #[error("reset refused: the safe stop has not completed")]
    SafeStopInProgress,
    /// Reset refused: a latched cause is still present.
    #[error("reset refused: {0}")]
    CausePresent(Cause),
    /// Reset refused: an actuator is still moving.
    #[error("reset refused: the {0} actuator is not at rest")]
    NotAtRest(Side),
}

impl Refusal {
    /// The refusal for a failed pre-run report, `None` if it passed.
    pub fn preflight(report: &PreflightReport) -> Option<Refusal> {
        report.first_failure().map(|(_, first)| Refusal::Preflight {
            failed: report.failed_checks(),
            first,
        })
    }
}

/// A change of state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Transition {
    /// The state left.
    pub from: RunState,
    /// The state entered.
    pub to: RunState,
}

/// The causes latched by a fault or e-stop (at most 8 are kept; every one is
/// reported as an event when raised).
pub type Latched = FixedList<Cause, 8>;

/// The state machine itself: the state, what is latched, whether a reset waits
/// for the device's confirmation. Guards are evaluated by the caller (the
/// supervisor knows the measurements) and passed in as closures, so they are only
/// evaluated when the request is valid in the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateMachine {
    state: RunState,
    latched: Latched,
    reset_pending: bool,
}

impl Default for StateMachine {
    fn default() -> Self {
        StateMachine::new()
    }
}

impl StateMachine {
    /// Idle, nothing latched.
    pub fn new() -> StateMachine {
        StateMachine {
            state: RunState::Idle,
            latched: Latched::new(),
            reset_pending: false,
        }
    }

    /// The state.
    pub fn state(&self) -> RunState {
        self.state
    }

    /// The latched causes (empty unless in Fault or EStop).
    pub fn latched(&self) -> &Latched {
        &self.latched
    }

    /// True while an accepted reset waits for the device's confirmation.
    pub fn reset_pending(&self) -> bool {
        self.reset_pending
    }

    fn go(&mut self, to: RunState) -> Option<Transition> {
        let from = self.state;
        self.state = to;
        (from != to).then_some(Transition { from, to })
    }

    /// Applies `request`; `guard` is evaluated only if the request is valid in the
    /// present state. Returns the transition made, if any.
    pub fn request(
        &mut self,
        request: Request,
        guard: impl FnOnce() -> Result<(), Refusal>,
    ) -> Result<Option<Transition>, Refusal> {
        use RunState::*;
        let refused = Err(Refusal::WrongState {
            request,
            state: self.state,
        });
        match (request, self.state) {
            (Request::EStop, _) => {
                self.reset_pending = false;
                if !self.latched.iter().any(|c| c == Cause::EStopRequested) {
                    self.latched.push(Cause::EStopRequested);
                }
                Ok(self.go(EStop))
            }
            (Request::Arm, Idle) => {
                guard()?;
                Ok(self.go(Armed))
            }
            (Request::Start, Armed) => {
                guard()?;
                Ok(self.go(Running))
            }
            (Request::Stop, Armed | Running) => Ok(self.go(Stopping)),
            (Request::Stop, Stopping) => Ok(None),
            (Request::Reset, Fault | EStop) => {
                guard()?;
                self.reset_pending = true;
                Ok(None)
            }
            _ => refused,
        }
    }

    /// Applies the causes found in a cycle: any e-stop cause -> EStop (from any
    /// state but EStop), else any cause -> Fault (from any state but Fault and
    /// EStop). The causes are latched (e-stop ones first). Returns the transition.
    pub fn raise(&mut self, causes: &Causes) -> Option<Transition> {
        let estop = causes.iter().any(|c| c.is_estop());
        let to = match self.state {
            RunState::EStop => return None,
            _ if estop => RunState::EStop,
            RunState::Fault => return None,
            _ if !causes.is_empty() => RunState::Fault,
            _ => return None,
        };
        // A new latch supersedes a reset that was waiting.
        self.reset_pending = false;
        for c in causes.iter().filter(|c| c.is_estop()) {
            self.latched.push(c);
        }
        for c in causes.iter().filter(|c| !c.is_estop()) {
            self.latched.push(c);
        }
        self.go(to)
    }

    /// The safe stop of a requested stop has completed: Stopping -> Idle.
    pub fn stop_complete(&mut self) -> Option<Transition> {
        if self.state == RunState::Stopping {
            self.go(RunState::Idle)
        } else {
            None
        }
    }

    /// The device confirmed a pending reset: -> Idle, nothing latched.
    pub fn reset_confirmed(&mut self) -> Option<Transition> {
        if !self.reset_pending {
            return None;
        }
        self.reset_pending = false;
        self.latched.clear();
        self.go(RunState::Idle)
    }

    /// A pending reset was not confirmed in time: stay latched.
    pub fn abandon_reset(&mut self) {
        self.reset_pending = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok() -> Result<(), Refusal> {
        Ok(())
    }

    fn t(from: RunState, to: RunState) -> Option<Transition> {
        Some(Transition { from, to })
    }

    fn one(c: Cause) -> Causes {
        let mut l = Causes::new();
        l.push(c);
        l
    }

    const FAULT: Cause = Cause::NonFiniteRequest { side: Side::Left };

    #[test]
    fn the_normal_cycle() {
        use RunState::*;
        let mut m = StateMachine::new();
        assert_eq!(m.request(Request::Arm, ok), Ok(t(Idle, Armed)));
        assert_eq!(m.request(Request::Start, ok), Ok(t(Armed, Running)));
        assert_eq!(m.request(Request::Stop, ok), Ok(t(Running, Stopping)));
        assert_eq!(m.request(Request::Stop, ok), Ok(None), "stop is idempotent");
        assert_eq!(m.stop_complete(), t(Stopping, Idle));
        assert_eq!(m.stop_complete(), None);
        // Disarm: Armed -> Stopping too.
        m.request(Request::Arm, ok).unwrap();
        assert_eq!(m.request(Request::Stop, ok), Ok(t(Armed, Stopping)));
    }

    #[test]
    fn requests_out_of_place_are_refused_with_the_state() {
        use RunState::*;
        let table: [(RunState, [bool; 5]); 6] = [
            //              Arm    Start  Stop   Reset  EStop
            (Idle, [true, false, false, false, true]),
            (Armed, [false, true, true, false, true]),
            (Running, [false, false, true, false, true]),
            (Stopping, [false, false, true, false, true]),
            (Fault, [false, false, false, true, true]),
            (EStop, [false, false, false, true, true]),
        ];
        let reqs = [
            Request::Arm,
            Request::Start,
            Request::Stop,
            Request::Reset,
            Request::EStop,
        ];
        for (state, allowed) in table {
            for (req, ok_expected) in reqs.into_iter().zip(allowed) {
                let mut m = StateMachine {
                    state,
                    ..StateMachine::new()
                };
                let got = m.request(req, ok);
                assert_eq!(got.is_ok(), ok_expected, "{req} in {state}: {got:?}");
                if !ok_expected {
                    assert_eq!(
                        got,
                        Err(Refusal::WrongState {
                            request: req,
                            state
                        })
                    );
                    assert_eq!(m.state(), state, "a refusal changes nothing");
                }
            }
        }
    }

    #[test]
    fn a_failing_guard_refuses_and_is_only_asked_when_relevant() {
        let mut m = StateMachine::new();
        let no = || Err(Refusal::SafeStopInProgress);
        assert_eq!(
            m.request(Request::Arm, no),
            Err(Refusal::SafeStopInProgress)
        );
        assert_eq!(m.state(), RunState::Idle);
        let mut asked = false;
        let _ = m.request(Request::Start, || {
            asked = true;
            Ok(())
        });
        assert!(!asked, "Start in Idle is refused before the guard");
    }

    #[test]
    fn faults_latch_and_only_a_confirmed_reset_clears_them() {
        use RunState::*;
        let mut m = StateMachine::new();
        m.request(Request::Arm, ok).unwrap();
        m.request(Request::Start, ok).unwrap();
        assert_eq!(
            m.raise(&Causes::new()),
            None,
            "nothing found, nothing happens"
        );
        assert_eq!(m.raise(&one(FAULT)), t(Running, Fault));
        assert_eq!(m.raise(&one(FAULT)), None);
        assert_eq!(m.latched().iter().collect::<Vec<_>>(), vec![FAULT]);
        assert_eq!(m.reset_confirmed(), None, "no reset asked for");
        m.request(Request::Reset, ok).unwrap();
        assert!(m.reset_pending());
        assert_eq!(m.state(), Fault, "still latched until confirmed");
        m.abandon_reset();
        assert_eq!(m.reset_confirmed(), None);
        m.request(Request::Reset, ok).unwrap();
        assert_eq!(m.reset_confirmed(), t(Fault, Idle));
        assert!(m.latched().is_empty());
    }

    #[test]
    fn estop_wins_from_everywhere_and_cancels_a_pending_reset() {
        use RunState::*;
        for state in [Idle, Armed, Running, Stopping, Fault] {
            let mut m = StateMachine {
                state,
                ..StateMachine::new()
            };
            assert_eq!(m.raise(&one(Cause::DeviceEStop)), t(state, EStop));
            let mut m = StateMachine {
                state,
                ..StateMachine::new()
            };
            assert_eq!(m.request(Request::EStop, ok), Ok(t(state, EStop)));
        }
        // A fault and an e-stop in the same cycle: e-stop, both latched, e-stop first.
        let mut m = StateMachine::new();
        let mut both = one(FAULT);
        both.push(Cause::DeviceEStop);
        assert_eq!(m.raise(&both), t(Idle, EStop));
        assert_eq!(
            m.latched().iter().collect::<Vec<_>>(),
            vec![Cause::DeviceEStop, FAULT]
        );
        // Nothing but a reset leaves EStop; a new e-stop request cancels one.
        assert_eq!(m.raise(&one(FAULT)), None);
        assert_eq!(m.stop_complete(), None);
        m.request(Request::Reset, ok).unwrap();
        assert_eq!(m.request(Request::EStop, ok), Ok(None));
        assert!(!m.reset_pending());
        assert_eq!(m.reset_confirmed(), None);
        assert_eq!(m.state(), EStop);
        // A fault while a reset waits in Fault cancels it.
        let mut m = StateMachine::new();
        m.raise(&one(FAULT));
        m.request(Request::Reset, ok).unwrap();
        assert_eq!(m.raise(&one(Cause::EStopRequested)), t(Fault, EStop));
        assert!(!m.reset_pending());
    }

    #[test]
    fn names() {
        assert_eq!(RunState::EStop.to_string(), "e-stop");
        assert_eq!(Request::Reset.to_string(), "reset");
        assert!(RunState::Fault.is_latched() && !RunState::Stopping.is_latched());
        assert!(RunState::Armed.device_in_use() && !RunState::Idle.device_in_use());
        let r = Refusal::WrongState {
            request: Request::Start,
            state: RunState::Idle,
        };
        assert_eq!(r.to_string(), "start refused in state idle");
        assert_eq!(
            Refusal::NotAtRest(Side::Left).to_string(),
            "reset refused: the left actuator is not at rest"
        );
        assert_eq!(StateMachine::default(), StateMachine::new());
    }
}
