//! The supervisor: the one path from the program's requested positions to the
//! device. Each cycle the loop calls [`Supervisor::observe`] with the latest
//! measurements, then [`Supervisor::filter`] with the program's request, and
//! sends what the [`Decision`] says; operator requests go through
//! [`Supervisor::request`] at any time. Nothing here allocates, reads a clock or
//! panics.
//!
//! # What each state sends
//! - Idle: nothing (`send` false), setpoints zero. The very first decision also
//!   commands Disable, so a device left enabled by an earlier session stops.
//! - Armed: Enable once, then hold at the position measured when arming.
//! - Running: the program's request through the envelope.
//! - Stopping, Fault: the safe-stop trajectory from the last setpoints to zero;
//!   once there, Disable and stop sending (Stopping then becomes Idle).
//! - EStop: EStop every cycle (a lost frame cannot leave the device running),
//!   nothing sent, setpoints report the held measured position. While a reset
//!   waits for the device: ClearFault once instead, then no command.
//!
//! # What raises a fault
//! In every state: the device's status says Fault or has a bit of
//! `device_fault_mask` (-> Fault), or says EStop (-> EStop). While the device is
//! in use (Armed, Running, Stopping) also: stale feedback, status or pressures;
//! invalid or out-of-limit measurements; receive errors above the rate; the
//! device not Enabled within `enable_timeout_s` of arming, or Disabled after it
//! was; and in Running a non-finite request. With an HPU configured
//! ([`Supervisor::with_hpu`]), in use also: the HPU link older than
//! `link_timeout_s`, the interlock chain open, an HPU alarm, the supply below
//! `min_supply_pressure_pa` or the pump stopped; arming and starting need all of
//! these clear ([`Check::HpuReady`]).
//!
//! # Reset rules
//! Reset is accepted in Fault or EStop when
//! 1. in Fault, the safe stop has completed and Disable has been sent;
//! 2. every latched cause the supervisor itself checks is gone now (feedback,
//!    status and pressures fresh; readings valid and within limits; error rates
//!    back under the burst); causes the device latches itself (its fault, its
//!    e-stop, not enabled) are exempt, because only the reset's ClearFault can
//!    clear them; a requested e-stop or a non-finite request is gone by itself;
//! 3. both actuators' feedback is fresh and valid, and both are at rest (within
//!    `rest_band_m` for `rest_time_s`), whatever the cause.
//!
//! An accepted reset sends ClearFault once and stays latched until a device
//! status received after the reset reports Disabled with no masked fault bit
//! (-> Idle). Without that within `reset_timeout_s` the reset is abandoned
//! (event), and the operator may try again.

use crate::cause::{AbortReason, Cause, Causes, Sensor};
use crate::envelope::{check_measurements, Envelope, LimitFlags, Setpoint};
use crate::hpu::{check_hpu, HpuLimits, HpuObservation};
use crate::limits::{Limits, LimitsError};
use crate::list::FixedList;
use crate::observation::{BusState, DeviceState, Observation, Side};
use crate::preflight::{preflight, Check, PreflightReport, RestDetector};
use crate::safe_stop::SafeStop;
use crate::state::{Latched, Refusal, Request, RunState, StateMachine, Transition};
use crate::watchdog::{check_device, check_freshness, LinkWatchdog};

/// A command for the device. Send it before the setpoints of the same decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceCommand {
    /// Enable the actuators (after arming).
    Enable,
    /// Disable the actuators (after a safe stop, and at start-up).
    Disable,
    /// Emergency stop.
    EStop,
    /// Clear the device's latched faults and e-stop (after an accepted reset).
    ClearFault,
}

/// Something that happened, for the log and the recorder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The run state changed.
    StateChanged(Transition),
    /// A cause that latched a fault or an e-stop (all found in that cycle).
    Raised(Cause),
    /// The envelope shaped a setpoint of the program.
    Limited {
        /// Which actuator.
        side: Side,
        /// Which limits.
        flags: LimitFlags,
    },
    /// An accepted reset was not confirmed by the device in time.
    ResetAbandoned,
    /// The bus went error-warning or error-passive: the run goes on (bus-off and
    /// down are faults), but frames may soon be lost.
    BusDegraded(BusState),
    /// A node started reporting a warning (a drive's statusword bit 7): the run
    /// goes on.
    NodeWarning(crate::observation::NodeAlarm),
}

/// The events of one cycle (since the previous decision). More than fit are
/// counted in `dropped()`.
pub type Events = FixedList<Event, 24>;

/// What to do this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Setpoints per actuator (left, right): always finite and inside the envelope.
    pub setpoints: [Setpoint; 2],
    /// The run state (for the heartbeat).
    pub state: RunState,
    /// True: send the setpoints. False: send none (the device is disabled, being
    /// disabled by `device_command`, or e-stopped).
    pub send: bool,
    /// A command to send first, if any.
    pub device_command: Option<DeviceCommand>,
    /// What happened since the previous decision.
    pub events: Events,
}

/// Which once-per-episode commands have gone out.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Sent {
    first_decision: bool,
    enable: bool,
    disable: bool,
    clear: bool,
}

/// True when more than `limit_s` has passed since `since_s`, or either time is
/// not a number: a timeout must not be dodged by a broken clock.
fn beyond(now_s: f64, since_s: f64, limit_s: f64) -> bool {
    let elapsed = now_s - since_s;
    elapsed.is_nan() || elapsed > limit_s
}

/// The safety supervisor of the rig. See the module documentation.
#[derive(Debug, Clone)]
pub struct Supervisor {
    limits: Limits,
    dt_s: f64,
    envelope: Envelope,
    safe_stop: SafeStop,
    machine: StateMachine,
    link: LinkWatchdog,
    rest: [RestDetector; 2],
    /// The time of the latest observation (NaN before the first).
    now_s: f64,
    obs: Observation,
    /// The last valid measured position per actuator (0 before any).
    measured_m: [f64; 2],
    /// The setpoints of the last decision.
    setpoints: [Setpoint; 2],
    previous_request_m: [Option<f64>; 2],
    armed_at_s: f64,
    enabled_confirmed: bool,
    reset_requested_at_s: f64,
    sent: Sent,
    events: Events,
    /// The HPU, when one is configured: its limits and latest observation.
    hpu: Option<(HpuLimits, HpuObservation)>,
    /// A request the envelope would shape is a fault, not a shaped setpoint.
    strict: bool,
    /// The bus state of the previous observation.
    bus: BusState,
    /// The nodes that reported a warning in the previous observation (bit =
    /// node id).
    warning_nodes: u128,
}

impl Supervisor {
    /// A supervisor in Idle for `limits` at cycle period `dt_s`, both validated.
    pub fn new(limits: Limits, dt_s: f64) -> Result<Supervisor, LimitsError> {
        limits.validate()?;
        limits.validate_period(dt_s)?;
        let envelope = Envelope::new(&limits, dt_s);
        Ok(Supervisor {
            limits,
            dt_s,
            envelope,
            safe_stop: SafeStop::new(&envelope),
            machine: StateMachine::new(),
            link: LinkWatchdog::new(&limits),
            rest: [RestDetector::default(); 2],
            now_s: f64::NAN,
            obs: Observation::default(),
            measured_m: [0.0; 2],
            setpoints: [Setpoint::ZERO; 2],
            previous_request_m: [None; 2],
            armed_at_s: f64::NAN,
            enabled_confirmed: false,
            reset_requested_at_s: f64::NAN,
            sent: Sent::default(),
            events: Events::new(),
            hpu: None,
            strict: false,
            bus: BusState::Active,
            warning_nodes: 0,
        })
    }

    /// The same supervisor watching a hydraulic power unit as well (validated
    /// `limits`): arming needs it ready, and in use its loss is a fault (see
    /// [`crate::hpu`]). Feed it with [`Supervisor::observe_hpu`] each cycle.
    pub fn with_hpu(mut self, limits: HpuLimits) -> Result<Supervisor, LimitsError> {
        limits.validate()?;
        self.hpu = Some((limits, HpuObservation::default()));
        Ok(self)
    }

    /// The same supervisor refusing to shape the program's requests: a request
    /// the envelope would limit (stroke, velocity, acceleration) raises
    /// [`Cause::EnvelopeLeft`] and the safe stop runs from the last setpoints
    /// sent. For programs whose motion is the experiment (hardware in the loop),
    /// where a clipped setpoint would silently falsify the result.
    pub fn strict_envelope(mut self) -> Supervisor {
        self.strict = true;
        self
    }

    /// Stops the run for the program's own reason: while Armed or Running the
    /// cause is latched as a fault and the safe stop runs (as for any fault);
    /// otherwise nothing happens. Returns true when it raised the fault.
    pub fn abort(&mut self, reason: AbortReason, value: f64, limit: f64) -> bool {
        if !matches!(self.machine.state(), RunState::Armed | RunState::Running) {
            return false;
        }
        let mut causes = Causes::new();
        causes.push(Cause::ProgramAbort {
            reason,
            value,
            limit,
        });
        self.raise(&causes);
        true
    }

    /// True when an HPU is configured.
    pub fn has_hpu(&self) -> bool {
        self.hpu.is_some()
    }

    /// Takes in the latest HPU state; call it before [`Supervisor::observe`] of the
    /// same cycle, which checks it. Ignored without an HPU configured.
    pub fn observe_hpu(&mut self, obs: &HpuObservation) {
        if let Some((_, o)) = &mut self.hpu {
            *o = *obs;
        }
    }

    /// The HPU causes present now (none without an HPU configured).
    fn check_hpu(&self, causes: &mut Causes) {
        if let Some((limits, obs)) = &self.hpu {
            check_hpu(limits, obs, self.now_s, causes);
        }
    }

    /// The limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// The cycle period (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The envelope the setpoints stay in.
    pub fn envelope(&self) -> &Envelope {
        &self.envelope
    }

    /// The run state.
    pub fn state(&self) -> RunState {
        self.machine.state()
    }

    /// The causes latched in Fault or EStop.
    pub fn latched(&self) -> &Latched {
        self.machine.latched()
    }

    /// True while an accepted reset waits for the device.
    pub fn reset_pending(&self) -> bool {
        self.machine.reset_pending()
    }

    /// The setpoints of the last decision.
    pub fn setpoints(&self) -> [Setpoint; 2] {
        self.setpoints
    }

    /// The most decisions from a fault (counting the one that first reports it)
    /// until one commands Disable with the setpoints at zero: the safe stop's
    /// bound plus the disabling decision itself. 69 cycles (69 ms) for the default
    /// limits at 1 kHz.
    pub fn safe_stop_bound_cycles(&self) -> u32 {
        SafeStop::max_cycles(&self.envelope) + 1
    }

    /// The pre-run checks on the latest observation (all of them; arming waives
    /// [`Check::DeviceEnabled`]).
    pub fn preflight(&self) -> PreflightReport {
        let mut report = preflight(&self.limits, &self.obs, self.now_s, &self.rest, &self.link);
        let mut causes = Causes::new();
        self.check_hpu(&mut causes);
        if let Some(c) = causes.first() {
            report.fail(Check::HpuReady, c);
        }
        report
    }

    /// Takes in this cycle's measurements (`now_s`: the loop's monotonic time) and
    /// runs the watchdogs. Returns the state afterwards.
    pub fn observe(&mut self, now_s: f64, obs: &Observation) -> RunState {
        self.now_s = now_s;
        self.obs = *obs;
        for side in Side::BOTH {
            let i = side.index();
            let a = obs.actuator(side);
            self.rest[i].update(a, self.limits.rest_band_m);
            if let Some(z) = a.position_m.filter(|z| z.is_finite()) {
                self.measured_m[i] = z;
            }
        }
        self.link.update(now_s, obs);
        if obs.link.bus != self.bus {
            if matches!(obs.link.bus, BusState::Warning | BusState::Passive) {
                self.events.push(Event::BusDegraded(obs.link.bus));
            }
            self.bus = obs.link.bus;
        }

        if self.machine.reset_pending() {
            let mask = self.limits.device_fault_mask;
            let requested = self.reset_requested_at_s;
            let confirmed = obs.device.is_some_and(|d| {
                d.received_s > requested
                    && d.state == DeviceState::Disabled
                    && d.fault_bits & mask == 0
            });
            if confirmed {
                if let Some(t) = self.machine.reset_confirmed() {
                    self.enter(t);
                }
            } else if beyond(now_s, requested, self.limits.reset_timeout_s) {
                self.machine.abandon_reset();
                self.events.push(Event::ResetAbandoned);
            }
        }

        let state = self.machine.state();
        let mut causes = Causes::new();
        if let Some(c) = check_device(obs.device.as_ref(), self.limits.device_fault_mask) {
            causes.push(c);
        }
        // A node's alarm stops a run in any state, like the device's own fault;
        // a warning is reported once when it appears.
        let mut warning_nodes = 0u128;
        for alarm in obs.node_alarms.iter() {
            if alarm.condition.is_fault() {
                causes.push(Cause::Node(alarm));
            } else {
                let bit = 1u128 << (alarm.node & 0x7F);
                if self.warning_nodes & bit == 0 {
                    self.events.push(Event::NodeWarning(alarm));
                }
                warning_nodes |= bit;
            }
        }
        self.warning_nodes = warning_nodes;
        if state.device_in_use() {
            check_freshness(&self.limits, obs, now_s, &mut causes);
            check_measurements(&self.limits, obs, &mut causes);
            self.link.check(&mut causes);
            self.check_hpu(&mut causes);
            if let Some(c) = self.check_enabled(now_s, obs) {
                causes.push(c);
            }
        }
        self.raise(&causes);
        self.machine.state()
    }

    /// The device must report Enabled within `enable_timeout_s` of arming (a
    /// status received after the arming counts), and must not report Disabled
    /// after that.
    fn check_enabled(&mut self, now_s: f64, obs: &Observation) -> Option<Cause> {
        let state = obs.device.map(|d| d.state);
        if !self.enabled_confirmed {
            self.enabled_confirmed = obs
                .device
                .is_some_and(|d| d.state == DeviceState::Enabled && d.received_s > self.armed_at_s);
        }
        if self.enabled_confirmed {
            (state == Some(DeviceState::Disabled)).then_some(Cause::DeviceNotEnabled { state })
        } else if beyond(now_s, self.armed_at_s, self.limits.enable_timeout_s) {
            Some(Cause::DeviceNotEnabled { state })
        } else {
            None
        }
    }

    /// Latches `causes` (if they change the state) and reports them.
    fn raise(&mut self, causes: &Causes) {
        if let Some(t) = self.machine.raise(causes) {
            for c in causes.iter() {
                self.events.push(Event::Raised(c));
            }
            self.enter(t);
        }
    }

    /// Everything that goes with entering a state.
    fn enter(&mut self, t: Transition) {
        self.events.push(Event::StateChanged(t));
        match t.to {
            RunState::Idle => self.setpoints = [Setpoint::ZERO; 2],
            RunState::Armed => {
                self.armed_at_s = self.now_s;
                self.enabled_confirmed = false;
                self.sent.enable = false;
                // The pre-run checks put the measured positions inside the stroke.
                for side in Side::BOTH {
                    let i = side.index();
                    self.setpoints[i] = self.envelope.axis(side).hold(self.measured_m[i]);
                }
            }
            RunState::Running => {
                self.previous_request_m = [None; 2];
                self.enabled_confirmed = true;
            }
            RunState::Stopping | RunState::Fault => {
                // From the last setpoints sent: the trajectory continues them
                // without a jump. (From Idle they are zero: nothing to move.)
                self.safe_stop.start(self.setpoints);
                self.sent.disable = false;
                self.sent.clear = false;
            }
            RunState::EStop => self.sent.clear = false,
        }
    }

    /// Handles an operator request. Never panics; a refusal says why.
    pub fn request(&mut self, request: Request) -> Result<(), Refusal> {
        let report = match request {
            Request::Arm => self.preflight().waive(Check::DeviceEnabled),
            Request::Start => self.preflight(),
            _ => PreflightReport::default(),
        };
        let reset_guard = self.reset_guard();
        let guard = || match request {
            Request::Arm | Request::Start => Refusal::preflight(&report).map_or(Ok(()), Err),
            Request::Reset => reset_guard,
            _ => Ok(()),
        };
        let estop_was_latched = self
            .machine
            .latched()
            .iter()
            .any(|c| c == Cause::EStopRequested);
        let transition = self.machine.request(request, guard)?;
        if request == Request::EStop && !estop_was_latched {
            self.events.push(Event::Raised(Cause::EStopRequested));
        }
        if let Some(t) = transition {
            self.enter(t);
        }
        if request == Request::Reset {
            self.reset_requested_at_s = self.now_s;
            self.sent.clear = false;
        }
        Ok(())
    }

    /// Whether a reset may be accepted now (see the module documentation).
    fn reset_guard(&self) -> Result<(), Refusal> {
        if self.machine.state() == RunState::Fault
            && !(self.safe_stop.is_done() && self.sent.disable)
        {
            return Err(Refusal::SafeStopInProgress);
        }
        let mut present = Causes::new();
        check_freshness(&self.limits, &self.obs, self.now_s, &mut present);
        check_measurements(&self.limits, &self.obs, &mut present);
        self.link.check(&mut present);
        self.check_hpu(&mut present);
        for latched in self.machine.latched().iter() {
            if latched.is_device_side() {
                continue;
            }
            if let Some(c) = present.iter().find(|c| c.same_condition(&latched)) {
                return Err(Refusal::CausePresent(c));
            }
        }
        // "At rest" means nothing without live positions.
        let blind = present.iter().find(|c| {
            matches!(
                c,
                Cause::FeedbackStale { .. }
                    | Cause::SensorInvalid {
                        sensor: Sensor::Position(_)
                    }
            )
        });
        if let Some(c) = blind {
            return Err(Refusal::CausePresent(c));
        }
        for side in Side::BOTH {
            if !self.rest[side.index()].at_rest(self.now_s, self.limits.rest_time_s) {
                return Err(Refusal::NotAtRest(side));
            }
        }
        Ok(())
    }

    /// Decides this cycle's output from the program's requested positions (m, left
    /// and right; used only in Running).
    pub fn filter(&mut self, requested_m: [f64; 2]) -> Decision {
        if self.machine.state() == RunState::Running {
            self.run_program(requested_m);
        }
        let mut command = None;
        let send = match self.machine.state() {
            RunState::Idle => {
                self.setpoints = [Setpoint::ZERO; 2];
                if !self.sent.first_decision {
                    command = Some(DeviceCommand::Disable);
                }
                false
            }
            RunState::Armed => {
                if !self.sent.enable {
                    self.sent.enable = true;
                    command = Some(DeviceCommand::Enable);
                }
                true
            }
            RunState::Running => true,
            RunState::Stopping | RunState::Fault => {
                if self.safe_stop.is_done() {
                    self.setpoints = [Setpoint::ZERO; 2];
                    if !self.sent.disable {
                        self.sent.disable = true;
                        command = Some(DeviceCommand::Disable);
                    } else if self.machine.reset_pending() && !self.sent.clear {
                        self.sent.clear = true;
                        command = Some(DeviceCommand::ClearFault);
                    }
                    if let Some(t) = self.machine.stop_complete() {
                        self.enter(t);
                    }
                    false
                } else {
                    self.setpoints = self.safe_stop.step();
                    true
                }
            }
            RunState::EStop => {
                for side in Side::BOTH {
                    let i = side.index();
                    self.setpoints[i] = self.envelope.axis(side).hold(self.measured_m[i]);
                }
                command = if !self.machine.reset_pending() {
                    Some(DeviceCommand::EStop)
                } else if !self.sent.clear {
                    self.sent.clear = true;
                    Some(DeviceCommand::ClearFault)
                } else {
                    None
                };
                false
            }
        };
        self.sent.first_decision = true;
        let events = self.events;
        self.events.clear();
        Decision {
            setpoints: self.setpoints,
            state: self.machine.state(),
            send,
            device_command: command,
            events,
        }
    }

    /// Running: the program's request through the envelope, or a fault if it is
    /// not a number (the safe stop then starts from the last setpoints sent).
    fn run_program(&mut self, requested_m: [f64; 2]) {
        let mut bad = Causes::new();
        let mut next = self.setpoints;
        let mut flags = [LimitFlags::NONE; 2];
        for side in Side::BOTH {
            let i = side.index();
            let r = requested_m[i];
            if !r.is_finite() {
                bad.push(Cause::NonFiniteRequest { side });
                continue;
            }
            let axis = self.envelope.axis(side);
            let zmax = axis.stroke_m();
            // The request's own velocity, of the part inside the stroke: a request
            // pinned beyond the stroke is a fixed target there.
            let vr = self.previous_request_m[i].map_or(0.0, |p| {
                (r.clamp(-zmax, zmax) - p.clamp(-zmax, zmax)) / self.dt_s
            });
            let l = axis.step(self.setpoints[i], r, vr);
            next[i] = l.setpoint;
            flags[i] = l.flags;
            self.previous_request_m[i] = Some(r);
        }
        if self.strict {
            for side in Side::BOTH {
                let f = flags[side.index()];
                if !f.is_empty() {
                    bad.push(Cause::EnvelopeLeft {
                        side,
                        flags: f,
                        requested_m: requested_m[side.index()],
                    });
                }
            }
        }
        if !bad.is_empty() {
            self.raise(&bad);
            return;
        }
        for side in Side::BOTH {
            let f = flags[side.index()];
            if !f.is_empty() {
                self.events.push(Event::Limited { side, flags: f });
            }
        }
        self.setpoints = next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{ActuatorObservation, DeviceStatus, LinkCounters};

    const DT: f64 = 1e-3;

    /// A healthy observation at `t` with the device in `state`, actuators at `z`.
    fn obs(t: f64, state: DeviceState, z: [f64; 2]) -> Observation {
        let a = |z| ActuatorObservation {
            position_m: Some(z),
            force_n: Some(50.0),
            received_s: Some(t),
        };
        Observation {
            actuators: [a(z[0]), a(z[1])],
            pressures_pa: [6.5e6; 6],
            pressures_received_s: Some(t),
            pressures_absent: false,
            device: Some(DeviceStatus {
                state,
                fault_bits: 0,
                crc_errors: 0,
                sequence_errors: 0,
                received_s: t,
            }),
            link: LinkCounters::default(),
            node_alarms: Default::default(),
        }
    }

    /// A supervisor that has seen a healthy, still, disabled device for 0.3 s.
    fn rested() -> (Supervisor, f64) {
        let mut s = Supervisor::new(Limits::default(), DT).unwrap();
        let mut t = 0.0;
        for _ in 0..300 {
            t += DT;
            s.observe(t, &obs(t, DeviceState::Disabled, [0.0; 2]));
            s.filter([0.0; 2]);
        }
        (s, t)
    }

    fn cycle(s: &mut Supervisor, t: &mut f64, state: DeviceState, req: [f64; 2]) -> Decision {
        *t += DT;
        let z = [s.setpoints()[0].position_m, s.setpoints()[1].position_m];
        s.observe(*t, &obs(*t, state, z));
        s.filter(req)
    }

    #[test]
    fn new_validates_limits_and_period() {
        let mut l = Limits::default();
        l.left.stroke_m = 1.0;
        assert!(Supervisor::new(l, DT).is_err());
        assert!(Supervisor::new(Limits::default(), 0.01).is_err());
        let s = Supervisor::new(Limits::default(), DT).unwrap();
        assert_eq!(s.state(), RunState::Idle);
        assert_eq!(s.dt_s(), DT);
        assert_eq!(s.safe_stop_bound_cycles(), 69);
        assert_eq!(*s.limits(), Limits::default());
        assert_eq!(s.envelope().axis(Side::Left).stroke_m(), 0.015);
    }

    #[test]
    fn the_first_decision_disables_and_idle_sends_nothing() {
        let mut s = Supervisor::new(Limits::default(), DT).unwrap();
        let d = s.filter([0.01, 0.01]);
        assert_eq!(d.device_command, Some(DeviceCommand::Disable));
        assert!(!d.send);
        assert_eq!(d.setpoints, [Setpoint::ZERO; 2]);
        let d = s.filter([0.01, 0.01]);
        assert_eq!(d.device_command, None);
    }

    #[test]
    fn arm_start_run_stop() {
        let (mut s, mut t) = rested();
        assert_eq!(
            s.request(Request::Start),
            Err(Refusal::WrongState {
                request: Request::Start,
                state: RunState::Idle
            })
        );
        s.request(Request::Arm).unwrap();
        let d = cycle(&mut s, &mut t, DeviceState::Disabled, [0.0; 2]);
        assert_eq!(d.state, RunState::Armed);
        assert_eq!(d.device_command, Some(DeviceCommand::Enable));
        assert!(d.send);
        assert!(matches!(
            d.events.first(),
            Some(Event::StateChanged(Transition {
                from: RunState::Idle,
                to: RunState::Armed
            }))
        ));
        // Not yet enabled: start refused with the reason.
        match s.request(Request::Start) {
            Err(Refusal::Preflight { failed, first }) => {
                assert_eq!(
                    failed.iter().collect::<Vec<_>>(),
                    vec![Check::DeviceEnabled]
                );
                assert!(matches!(first, Cause::DeviceNotEnabled { .. }));
            }
            other => panic!("{other:?}"),
        }
        let d = cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
        assert_eq!(d.device_command, None, "enable goes out once");
        s.request(Request::Start).unwrap();
        let w = 2.0 * std::f64::consts::PI * 2.0;
        let mut k = 0;
        for _ in 0..500 {
            k += 1;
            let r = 0.005 * (1.0 - (w * k as f64 * DT).cos());
            let d = cycle(&mut s, &mut t, DeviceState::Enabled, [r, -r]);
            assert_eq!(d.state, RunState::Running);
            assert_eq!(d.setpoints[0].position_m, r, "feasible: passes unchanged");
            assert_eq!(d.setpoints[1].position_m, -r);
            if k == 1 {
                assert!(matches!(d.events.first(), Some(Event::StateChanged(_))));
            } else {
                assert!(d.events.is_empty(), "{:?}", d.events);
            }
        }
        s.request(Request::Stop).unwrap();
        let mut n = 0;
        let d = loop {
            let d = cycle(&mut s, &mut t, DeviceState::Enabled, [0.01; 2]);
            n += 1;
            if d.state != RunState::Stopping {
                break d;
            }
            assert!(d.send);
        };
        assert!(n <= s.safe_stop_bound_cycles());
        assert_eq!(d.state, RunState::Idle);
        assert_eq!(d.device_command, Some(DeviceCommand::Disable));
        assert!(!d.send);
        assert_eq!(d.setpoints, [Setpoint::ZERO; 2]);
    }

    /// A supervisor Running on an enabled device, and its clock.
    fn running(s: Supervisor) -> (Supervisor, f64) {
        let mut s = s;
        let mut t = 0.0;
        for _ in 0..300 {
            t += DT;
            s.observe(t, &obs(t, DeviceState::Disabled, [0.0; 2]));
            s.filter([0.0; 2]);
        }
        s.request(Request::Arm).unwrap();
        cycle(&mut s, &mut t, DeviceState::Disabled, [0.0; 2]);
        cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
        s.request(Request::Start).unwrap();
        (s, t)
    }

    #[test]
    fn a_node_alarm_faults_a_run_names_the_node_and_blocks_arming() {
        use crate::observation::{NodeAlarm, NodeCondition};
        let lost = NodeAlarm {
            node: 2,
            role: "right axis",
            condition: NodeCondition::HeartbeatLost {
                age_s: 0.25,
                limit_s: 0.2,
            },
        };
        let (mut s, mut t) = running(Supervisor::new(Limits::default(), DT).unwrap());
        t += DT;
        let mut o = obs(t, DeviceState::Enabled, [0.0; 2]);
        o.node_alarms.push(lost);
        assert_eq!(s.observe(t, &o), RunState::Fault);
        let raised: Vec<_> = s
            .filter([0.0; 2])
            .events
            .iter()
            .filter_map(|e| match e {
                Event::Raised(c) => Some(c.to_string()),
                _ => None,
            })
            .collect();
        assert_eq!(
            raised,
            vec!["right axis (node 2): heartbeat lost, last 250.0 ms ago (limit 200.0 ms)"]
        );
        // Not the device's own latch: a reset needs the heartbeat back.
        assert!(!Cause::Node(lost).is_device_side());
        let emcy = NodeAlarm {
            node: 1,
            role: "left axis",
            condition: NodeCondition::Emergency {
                code: 0x8611,
                register: 0x20,
                text: "following error",
            },
        };
        assert!(Cause::Node(emcy).is_device_side());
        assert!(Cause::Node(emcy).same_condition(&Cause::Node(NodeAlarm {
            condition: NodeCondition::Emergency {
                code: 0x5000,
                register: 0,
                text: "device hardware",
            },
            ..emcy
        })));
        assert!(!Cause::Node(emcy).same_condition(&Cause::Node(lost)));

        // A drive's warning is an event, once, not a fault.
        let (mut s, mut t) = running(Supervisor::new(Limits::default(), DT).unwrap());
        let warning = NodeAlarm {
            node: 1,
            role: "left axis",
            condition: NodeCondition::Warning { statusword: 0x10B7 },
        };
        let mut warnings = 0;
        for _ in 0..3 {
            t += DT;
            let mut o = obs(t, DeviceState::Enabled, [0.0; 2]);
            o.node_alarms.push(warning);
            assert_eq!(s.observe(t, &o), RunState::Running);
            warnings += s
                .filter([0.0; 2])
                .events
                .iter()
                .filter(|e| matches!(e, Event::NodeWarning(_)))
                .count();
        }
        assert_eq!(warnings, 1);

        // In Idle, an alarm fails the pre-run check that arming needs.
        let (mut s, t) = rested();
        let mut o = obs(t + DT, DeviceState::Disabled, [0.0; 2]);
        o.node_alarms.push(emcy);
        s.observe(t + DT, &o);
        let report = s.preflight();
        assert!(report.failed_checks().contains(Check::DeviceReady));
    }

    #[test]
    fn a_strict_envelope_stops_instead_of_shaping() {
        for (name, request) in [
            ("stroke", 0.016),
            ("velocity", 0.0006),
            ("acceleration", 0.00004),
        ] {
            // The lenient supervisor shapes the jump and goes on.
            let (mut lenient, mut t) = running(Supervisor::new(Limits::default(), DT).unwrap());
            let d = cycle(&mut lenient, &mut t, DeviceState::Enabled, [request, 0.0]);
            assert_eq!(d.state, RunState::Running, "{name}");
            assert!(d.events.iter().any(|e| matches!(
                e,
                Event::Limited {
                    side: Side::Left,
                    ..
                }
            )));
            // The strict one latches a fault naming the side and the limit, and
            // the safe stop starts from the last setpoint sent (zero).
            let strict = Supervisor::new(Limits::default(), DT)
                .unwrap()
                .strict_envelope();
            let (mut s, mut t) = running(strict);
            let feasible = cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
            assert_eq!(feasible.state, RunState::Running);
            let d = cycle(&mut s, &mut t, DeviceState::Enabled, [request, 0.0]);
            assert_eq!(d.state, RunState::Fault, "{name}");
            let raised: Vec<_> = d
                .events
                .iter()
                .filter_map(|e| match e {
                    Event::Raised(c) => Some(c),
                    _ => None,
                })
                .collect();
            assert!(
                matches!(raised[..], [Cause::EnvelopeLeft { side: Side::Left, requested_m, .. }] if requested_m == request),
                "{name}: {raised:?}"
            );
            assert!(
                raised[0].to_string().contains("left envelope"),
                "{}",
                raised[0]
            );
            assert_eq!(d.setpoints[0].position_m, 0.0);
            assert!(s
                .latched()
                .iter()
                .any(|c| matches!(c, Cause::EnvelopeLeft { .. })));
        }
    }

    #[test]
    fn a_program_abort_is_a_fault_with_its_reason_only_when_in_use() {
        let mut idle = Supervisor::new(Limits::default(), DT).unwrap();
        assert!(!idle.abort(AbortReason::EnergyAdded, 0.6, 0.5));
        assert_eq!(idle.state(), RunState::Idle);
        let (mut s, mut t) = running(Supervisor::new(Limits::default(), DT).unwrap());
        for k in 1..=50 {
            cycle(&mut s, &mut t, DeviceState::Enabled, [k as f64 * 1e-5; 2]);
        }
        assert!(s.abort(AbortReason::EnergyAdded, 0.6, 0.5));
        let d = cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
        assert_eq!(d.state, RunState::Fault);
        assert!(d.events.iter().any(|e| matches!(
            e,
            Event::Raised(Cause::ProgramAbort {
                reason: AbortReason::EnergyAdded,
                ..
            })
        )));
        // The safe stop continues from the last setpoint without a jump.
        let p = d.setpoints[0].position_m;
        assert!((p - 50.0 * 1e-5).abs() < 5e-5, "{p}");
        // A second abort while in Fault changes nothing.
        assert!(!s.abort(AbortReason::TrackingError, 1.0, 0.5));
    }

    #[test]
    fn arming_is_refused_with_the_failed_checks() {
        let mut s = Supervisor::new(Limits::default(), DT).unwrap();
        match s.request(Request::Arm) {
            Err(Refusal::Preflight { failed, .. }) => {
                assert!(failed.contains(Check::DevicePresent));
                assert!(!failed.contains(Check::DeviceEnabled), "waived for arming");
                let full = s.preflight();
                assert!(full.finding(Check::DevicePresent).is_some());
            }
            other => panic!("{other:?}"),
        }
        // Present and still, but loaded.
        let (mut s, t) = rested();
        let mut o = obs(t + DT, DeviceState::Disabled, [0.0; 2]);
        o.actuators[1].force_n = Some(900.0);
        s.observe(t + DT, &o);
        let e = s.request(Request::Arm).unwrap_err();
        assert!(e.to_string().contains("right load 900 N"), "{e}");
        assert_eq!(s.state(), RunState::Idle);
    }

    #[test]
    fn a_device_that_does_not_enable_is_a_fault() {
        let (mut s, mut t) = rested();
        s.request(Request::Arm).unwrap();
        let mut d = cycle(&mut s, &mut t, DeviceState::Disabled, [0.0; 2]);
        let mut n = 0;
        while d.state == RunState::Armed {
            d = cycle(&mut s, &mut t, DeviceState::Disabled, [0.0; 2]);
            n += 1;
        }
        // enable_timeout_s = 0.2 s: the fault comes with the first cycle past it.
        assert!((200..=201).contains(&(n + 1)), "{n}");
        assert_eq!(d.state, RunState::Fault);
        assert!(d
            .events
            .iter()
            .any(|e| matches!(e, Event::Raised(Cause::DeviceNotEnabled { .. }))));
        assert_eq!(
            d.device_command,
            Some(DeviceCommand::Disable),
            "nothing to move"
        );
    }

    #[test]
    fn a_non_finite_request_faults_in_the_same_cycle() {
        let (mut s, mut t) = rested();
        s.request(Request::Arm).unwrap();
        cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
        s.request(Request::Start).unwrap();
        for _ in 0..20 {
            cycle(&mut s, &mut t, DeviceState::Enabled, [0.01, 0.0]);
        }
        let before = s.setpoints();
        let d = cycle(&mut s, &mut t, DeviceState::Enabled, [f64::NAN, 0.0]);
        assert_eq!(d.state, RunState::Fault);
        assert!(d.send, "the safe stop runs");
        assert!(d.setpoints.iter().all(|sp| sp.position_m.is_finite()));
        let dv = (d.setpoints[0].velocity_m_s - before[0].velocity_m_s).abs();
        assert!(dv <= 0.03 + 1e-12, "continues without a jump: {dv}");
        assert!(d
            .events
            .iter()
            .any(|e| e == Event::Raised(Cause::NonFiniteRequest { side: Side::Left })));
    }

    #[test]
    fn estop_request_wins_at_once_and_repeats() {
        let (mut s, mut t) = rested();
        s.request(Request::Arm).unwrap();
        cycle(&mut s, &mut t, DeviceState::Enabled, [0.0; 2]);
        s.request(Request::EStop).unwrap();
        assert_eq!(s.state(), RunState::EStop);
        for _ in 0..3 {
            let d = cycle(&mut s, &mut t, DeviceState::EStop, [0.0; 2]);
            assert_eq!(d.state, RunState::EStop);
            assert_eq!(d.device_command, Some(DeviceCommand::EStop));
            assert!(!d.send);
        }
        assert_eq!(
            s.request(Request::Arm),
            Err(Refusal::WrongState {
                request: Request::Arm,
                state: RunState::EStop
            })
        );
        assert!(s.request(Request::EStop).is_ok());
        assert_eq!(s.latched().len(), 1, "latched once");
    }

    #[test]
    fn a_bus_down_faults_a_run_and_a_passive_bus_only_warns() {
        let (mut s, mut t) = running(Supervisor::new(Limits::default(), DT).unwrap());
        let mut o = obs(t + DT, DeviceState::Enabled, [0.0; 2]);
        o.link.bus = BusState::Passive;
        t += DT;
        s.observe(t, &o);
        let d = s.filter([0.0; 2]);
        assert_eq!(d.state, RunState::Running);
        assert!(d
            .events
            .iter()
            .any(|e| e == Event::BusDegraded(BusState::Passive)));
        // The same state again: no second warning.
        t += DT;
        o = obs(t, DeviceState::Enabled, [0.0; 2]);
        o.link.bus = BusState::Passive;
        s.observe(t, &o);
        assert!(s.filter([0.0; 2]).events.is_empty());
        t += DT;
        o = obs(t, DeviceState::Enabled, [0.0; 2]);
        o.link.bus = BusState::Down;
        assert_eq!(s.observe(t, &o), RunState::Fault);
        let d = s.filter([0.0; 2]);
        assert!(d.events.iter().any(|e| e == Event::Raised(Cause::BusDown)));
        assert_eq!(
            Cause::BusDown.to_string(),
            "bus down: the device's interface is down or gone"
        );
    }
}
