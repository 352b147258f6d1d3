//! One tick of a test on the rig, as the real-time loop runs it: poll the device,
//! let the supervisor observe, ask the test program, filter through the safety
//! layer, send, record. The run's phases (arm, start, run, stop, halt) are the
//! same for every program; what moves is a [`TestProgram`] (the sweep's
//! [`SweepProgram`], the hardware-in-the-loop co-simulation). Nothing here
//! allocates, locks or logs. The HPU, when configured, is read from its poller's
//! seqlock (no lock, no I/O on this thread).

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

use hisrig_drivers::device::ActuatorSetpoint;
use hisrig_drivers::device::{Device, Measurements};
use hisrig_drivers::hpu::registers::PumpState;
use hisrig_drivers::hpu::{HpuShared, HpuSnapshot};
use hisrig_model::signals::Motion;
use hisrig_safety::{
    AbortReason, Decision, Event as SafetyEvent, HpuObservation, Refusal, Request, RunState,
    Supervisor,
};

use super::link;
use super::program::Program;
use crate::record::{Event, EventKind, FixedText, RecorderProducer, Sample};
use crate::rt::cycle::{Control, CycleTiming, Task};

/// How the run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Still running.
    Running = 0,
    /// The whole program ran and the unit is back at rest.
    Completed = 1,
    /// Stopped on request (Ctrl-C, SIGTERM): safe stop done.
    Interrupted = 2,
    /// A fault stopped the run: safe stop done, see the events.
    Fault = 3,
    /// Emergency stop.
    EStop = 4,
    /// The pre-run checks never passed: nothing moved.
    NotArmed = 5,
}

impl Outcome {
    fn from_u8(v: u8) -> Outcome {
        match v {
            1 => Outcome::Completed,
            2 => Outcome::Interrupted,
            3 => Outcome::Fault,
            4 => Outcome::EStop,
            5 => Outcome::NotArmed,
            _ => Outcome::Running,
        }
    }
}

/// What the loop shares with the display thread (atomics only).
#[derive(Debug, Default)]
pub struct Shared {
    /// Program time in microseconds.
    pub program_us: AtomicU64,
    /// 1 roll, 2 heave, 0 none.
    pub motion: AtomicU8,
    /// Frequency of the present segment, as f64 bits.
    pub freq_bits: AtomicU64,
    /// Run state, as the recorded `run_state` code (`ControllerState`).
    pub state: AtomicU8,
    /// Outcome code.
    pub outcome: AtomicU8,
    /// Set by a signal handler: stop safely.
    pub stop_requested: Arc<AtomicBool>,
}

impl Shared {
    /// The outcome so far.
    pub fn outcome(&self) -> Outcome {
        Outcome::from_u8(self.outcome.load(Ordering::Relaxed))
    }
}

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

/// The sweep as a test program: the stepped sines or chirp of [`Program`],
/// sampled at program time.
pub struct SweepProgram {
    program: Program,
    rate_hz: f64,
    shared: Arc<Shared>,
    /// The present motion code, segment, frequency and time into the segment.
    current: (u8, u32, f64, f64),
}

impl SweepProgram {
    /// The sweep `program` at loop rate `rate_hz`; the display reads its motion and
    /// frequency from `shared`.
    pub fn new(program: Program, rate_hz: f64, shared: Arc<Shared>) -> Self {
        SweepProgram {
            program,
            rate_hz,
            shared,
            current: (0, 0, 0.0, f64::NAN),
        }
    }
}

impl TestProgram for SweepProgram {
    fn step(&mut self, tick: u64, _now_s: f64, _m: &Measurements) -> ProgramStep {
        let tp = tick as f64 / self.rate_hz;
        let Some(s) = self.program.sample(tp) else {
            return ProgramStep::Finished;
        };
        let st = s.signal.strokes;
        // Segments numbered across the parts, so each (motion, frequency) is one.
        let segment = (s.part * 1000 + s.signal.segment) as u32;
        self.current = (
            motion_code(s.motion),
            segment,
            s.signal.freq_hz,
            s.signal.segment_t_s,
        );
        self.shared
            .motion
            .store(motion_code(s.motion), Ordering::Relaxed);
        self.shared
            .freq_bits
            .store(s.signal.freq_hz.to_bits(), Ordering::Relaxed);
        ProgramStep::Request([st.z_l_m, st.z_r_m])
    }

    fn fill(&self, s: &mut Sample, running: bool) {
        if running {
            (s.motion, s.segment, s.freq_hz, s.segment_t_s) = self.current;
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Waiting for the pre-run checks, then Arm.
    Arming { since_s: f64 },
    /// Armed: waiting for the device to report enabled, then Start.
    Starting { since_s: f64 },
    /// The program runs; this is its `tick`-th cycle (program time = tick / rate).
    ///
    /// Program time advances one period per tick, not with the wall clock: after a
    /// stall of the machine the motion resumes where it was instead of jumping ahead
    /// (a jump of half a period at 3 Hz once asked for 0.3 m/s in 12 ms and tripped
    /// the force limit).
    Running { tick: u64 },
    /// A stop was requested (end of program or interrupt); waiting for Idle.
    Stopping { outcome: Outcome },
    /// A fault or e-stop: waiting for the safe stop to finish.
    Halting { outcome: Outcome, since_s: f64 },
    /// Done.
    Done,
}

/// Longest wait for the pre-run checks and for the device to enable (s).
const ARM_TIMEOUT_S: f64 = 3.0;

/// The tick of a run of test program `P`.
pub struct RigTask<P> {
    device: Box<dyn Device + Send>,
    supervisor: Supervisor,
    program: P,
    recorder: RecorderProducer,
    shared: Arc<Shared>,
    phase: Phase,
    rate_hz: f64,
    last_setpoints: [ActuatorSetpoint; 2],
    halt_cycles: u64,
    /// The HPU poller's hand-over and the latest snapshot read from it.
    hpu: Option<(Arc<HpuShared>, Option<HpuSnapshot>)>,
    /// Why arming or starting was last refused (reported when it never passes).
    last_refusal: Option<Refusal>,
}

impl<P: TestProgram> RigTask<P> {
    /// A task ready to run; everything it needs is allocated here.
    pub fn new(
        device: Box<dyn Device + Send>,
        supervisor: Supervisor,
        program: P,
        recorder: RecorderProducer,
        shared: Arc<Shared>,
        rate_hz: f64,
    ) -> Self {
        let halt_cycles = supervisor.safe_stop_bound_cycles() as u64 + (0.5 * rate_hz) as u64;
        RigTask {
            device,
            supervisor,
            program,
            recorder,
            shared,
            phase: Phase::Arming { since_s: 0.0 },
            rate_hz,
            last_setpoints: [ActuatorSetpoint::default(); 2],
            halt_cycles,
            hpu: None,
            last_refusal: None,
        }
    }

    /// The same task reading the HPU from its poller (the supervisor must have been
    /// built `with_hpu`).
    pub fn with_hpu(mut self, shared: Arc<HpuShared>) -> Self {
        self.hpu = Some((shared, None));
        self
    }

    /// Hands the latest HPU snapshot to the supervisor, its receive time moved
    /// onto the loop's clock (`now`: loop time of this cycle); returns that receive
    /// time (`None` without an HPU or before its first status).
    fn observe_hpu(&mut self, now: f64) -> Option<f64> {
        let Some((shared, last)) = &mut self.hpu else {
            return None;
        };
        if let Some(s) = shared.read() {
            *last = Some(s);
        }
        // The loop's clock is the monotonic clock shifted to the loop's start.
        let offset = hisrig_drivers::clock::now_s() - now;
        let received_s = last.map(|s| s.received_mono_s - offset);
        let obs = match last {
            Some(s) => HpuObservation {
                received_s,
                supply_pressure_pa: s.status.supply_pressure_pa,
                alarm_bits: s.status.alarms,
                interlock_closed: s.status.interlock_closed(),
                pump_running: s.status.pump == PumpState::Running,
            },
            None => HpuObservation::default(),
        };
        self.supervisor.observe_hpu(&obs);
        received_s
    }

    /// The recorder's producer (to read its drop count at the end) and the program.
    pub fn into_parts(self) -> (RecorderProducer, P) {
        (self.recorder, self.program)
    }

    fn event(&mut self, t: &CycleTiming, kind: EventKind, text: &FixedText) {
        let e = Event {
            t_s: t.t_s,
            cycle: t.cycle,
            kind,
            text: *text,
        };
        self.recorder.event(&e);
    }

    fn record_events(&mut self, t: &CycleTiming, d: &Decision) {
        for ev in d.events.iter() {
            let mut text = FixedText::default();
            let kind = match ev {
                SafetyEvent::StateChanged(tr) => {
                    let _ = write!(text, "{} -> {}", tr.from, tr.to);
                    EventKind::StateChange
                }
                SafetyEvent::Raised(cause) => {
                    let _ = write!(text, "{cause}");
                    EventKind::Fault
                }
                SafetyEvent::Limited { side, flags } => {
                    let _ = write!(text, "{side:?}: {flags:?}");
                    EventKind::LimitApplied
                }
                SafetyEvent::ResetAbandoned => {
                    let _ = write!(text, "reset not confirmed by the device");
                    EventKind::Warning
                }
            };
            self.event(t, kind, &text);
        }
    }

    fn advance_phase(&mut self, t: &CycleTiming, state: RunState, m: &Measurements) -> [f64; 2] {
        let now = t.t_s;
        let stop = self.shared.stop_requested.load(Ordering::Relaxed);
        let mut requested = [
            self.last_setpoints[0].position_m,
            self.last_setpoints[1].position_m,
        ];
        if matches!(state, RunState::Fault | RunState::EStop)
            && !matches!(self.phase, Phase::Halting { .. } | Phase::Done)
        {
            let outcome = if state == RunState::EStop {
                Outcome::EStop
            } else {
                Outcome::Fault
            };
            self.phase = Phase::Halting {
                outcome,
                since_s: now,
            };
        }
        self.phase = match self.phase {
            Phase::Arming { since_s } => {
                if stop {
                    Phase::Stopping {
                        outcome: Outcome::Interrupted,
                    }
                } else if self.refused(Request::Arm) {
                    if now - since_s > ARM_TIMEOUT_S {
                        self.report_refusal(t);
                        self.finish(t, Outcome::NotArmed);
                        Phase::Done
                    } else {
                        self.phase
                    }
                } else {
                    Phase::Starting { since_s: now }
                }
            }
            Phase::Starting { since_s } => {
                if stop {
                    let _ = self.supervisor.request(Request::Stop);
                    Phase::Stopping {
                        outcome: Outcome::Interrupted,
                    }
                } else if !self.refused(Request::Start) {
                    Phase::Running { tick: 0 }
                } else if now - since_s > ARM_TIMEOUT_S {
                    self.report_refusal(t);
                    let _ = self.supervisor.request(Request::Stop);
                    Phase::Stopping {
                        outcome: Outcome::NotArmed,
                    }
                } else {
                    self.phase
                }
            }
            Phase::Running { .. } if stop => {
                let _ = self.supervisor.request(Request::Stop);
                Phase::Stopping {
                    outcome: Outcome::Interrupted,
                }
            }
            Phase::Running { tick } => match self.program.step(tick, now, m) {
                ProgramStep::Request(r) => {
                    requested = r;
                    let tp = tick as f64 / self.rate_hz;
                    self.shared
                        .program_us
                        .store((tp * 1e6) as u64, Ordering::Relaxed);
                    Phase::Running { tick: tick + 1 }
                }
                ProgramStep::Finished => {
                    let _ = self.supervisor.request(Request::Stop);
                    Phase::Stopping {
                        outcome: Outcome::Completed,
                    }
                }
                ProgramStep::Abort {
                    reason,
                    value,
                    limit,
                } => {
                    // The fault's safe stop starts this cycle; the phase follows the
                    // supervisor's state into Halting next cycle.
                    self.supervisor.abort(reason, value, limit);
                    Phase::Running { tick }
                }
            },
            Phase::Stopping { outcome } => {
                if state == RunState::Idle {
                    self.finish(t, outcome);
                    Phase::Done
                } else {
                    self.phase
                }
            }
            Phase::Halting { outcome, since_s } => {
                // The supervisor runs the safe stop and disables; give it its bound.
                if now - since_s > self.halt_cycles as f64 / self.rate_hz {
                    self.finish(t, outcome);
                    Phase::Done
                } else {
                    self.phase
                }
            }
            Phase::Done => Phase::Done,
        };
        requested
    }

    /// Makes `request`; true (and the reason kept) when refused.
    fn refused(&mut self, request: Request) -> bool {
        match self.supervisor.request(request) {
            Ok(()) => false,
            Err(e) => {
                self.last_refusal = Some(e);
                true
            }
        }
    }

    /// Records why arming or starting never passed.
    fn report_refusal(&mut self, t: &CycleTiming) {
        if let Some(e) = self.last_refusal {
            let mut text = FixedText::default();
            let _ = write!(text, "{e}");
            self.event(t, EventKind::Warning, &text);
        }
    }

    fn finish(&mut self, t: &CycleTiming, outcome: Outcome) {
        self.shared.outcome.store(outcome as u8, Ordering::Relaxed);
        let mut text = FixedText::default();
        let _ = write!(text, "run ended: {outcome:?}");
        self.event(t, EventKind::Info, &text);
    }
}

fn motion_code(m: Motion) -> u8 {
    match m {
        Motion::Roll => 1,
        Motion::Heave => 2,
    }
}

impl<P: TestProgram> Task for RigTask<P> {
    fn tick(&mut self, t: &CycleTiming) -> Control {
        let now = t.t_s;
        let m = *self.device.poll(now);
        let obs = link::observation(&m);
        let hpu_received_s = self.observe_hpu(now);
        let state = self.supervisor.observe(now, &obs);
        let requested = self.advance_phase(t, state, &m);
        if let Some((kind, text)) = self.program.take_note() {
            self.event(t, kind, &text);
        }
        let d = self.supervisor.filter(requested);
        if let Some(c) = d.device_command {
            let _ = self.device.command(link::command(c));
        }
        if d.send {
            let sp = [
                ActuatorSetpoint {
                    position_m: d.setpoints[0].position_m,
                    velocity_m_s: Some(d.setpoints[0].velocity_m_s),
                },
                ActuatorSetpoint {
                    position_m: d.setpoints[1].position_m,
                    velocity_m_s: Some(d.setpoints[1].velocity_m_s),
                },
            ];
            let _ = self.device.send_setpoints(&sp);
            self.last_setpoints = sp;
        }
        if t.cycle
            .is_multiple_of(((self.rate_hz * 0.02) as u64).max(1))
        {
            let _ = self.device.heartbeat(link::heartbeat_state(d.state));
        }
        self.shared
            .state
            .store(link::heartbeat_state(d.state) as u8, Ordering::Relaxed);
        self.record_events(t, &d);

        let mut s = Sample::unknown(t.cycle, now);
        s.requested_m = requested;
        s.setpoint_m = [d.setpoints[0].position_m, d.setpoints[1].position_m];
        s.setpoint_velocity_m_s = [d.setpoints[0].velocity_m_s, d.setpoints[1].velocity_m_s];
        for i in 0..2 {
            if let Some(fb) = m.feedback[i] {
                s.measured_position_m[i] = fb.value.position_m.unwrap_or(f64::NAN);
                s.measured_force_n[i] = fb.value.force_n.unwrap_or(f64::NAN);
                s.feedback_age_s[i] = now - fb.received_s;
            }
        }
        if m.pressures_received_s.iter().all(|p| p.is_some()) {
            s.pressures_pa = m.pressures_pa;
        }
        s.run_state = link::heartbeat_state(d.state) as u8;
        if let Some(st) = m.status {
            s.device_state = st.value.state as u8;
            s.device_faults = st.value.faults.0;
        }
        self.program
            .fill(&mut s, matches!(self.phase, Phase::Running { .. }));
        s.wake_latency_s = t.wake_latency_s;
        s.compute_s = t.last_compute_s;
        s.overruns = t.overruns;
        s.rx_accepted = m.rx.accepted;
        s.rx_refused = m.rx.refused();
        s.rx_lost = m.rx.lost;
        s.tx_queue_full = m.tx_queue_full;
        s.queue_full_drops = self.recorder.dropped();
        if let (Some((_, Some(h))), Some(received_s)) = (&self.hpu, hpu_received_s) {
            let st = &h.status;
            s.hpu_supply_pressure_pa = st.supply_pressure_pa;
            s.hpu_return_pressure_pa = st.return_pressure_pa;
            s.hpu_oil_temperature_c = st.oil_temperature_c;
            // The age the supervisor judged this cycle.
            s.hpu_status_age_s = now - received_s;
            s.hpu_alarms = st.alarms;
            s.hpu_interlock = st.interlock;
            s.hpu_pump = st.pump as u8;
            s.hpu_polls_failed = h.polls_failed;
        }
        self.recorder.push(&s);

        if self.phase == Phase::Done {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}
