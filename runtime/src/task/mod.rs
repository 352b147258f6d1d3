//! One tick of a test on the rig, as the real-time loop runs it: read the
//! device, let the supervisor observe, ask the test program, filter through the
//! safety layer, write, record. The run's phases (arm, start, run, stop, halt)
//! are the same for every program; what moves is a [`TestProgram`]. Nothing here
//! allocates, locks, logs or reads a clock: time comes in the [`CycleTiming`]. The
//! HPU, when configured, is read from its poller's seqlock (no lock, no I/O on
//! this thread).

pub mod link;
mod outcome;
mod program;

use std::fmt::Write as _;
use std::sync::atomic::Ordering;
use std::sync::Arc;

use hisrig_drivers::device::{ActuatorSetpoint, Device, DeviceError, Measurements, Outputs};
use hisrig_drivers::hpu::registers::PumpState;
use hisrig_drivers::hpu::{HpuShared, HpuSnapshot};
use hisrig_safety::{
    Decision, Event as SafetyEvent, HpuObservation, Refusal, Request, RunState, Supervisor,
};

pub use outcome::{Outcome, Shared};
pub use program::{ProgramStep, TestProgram};

use crate::record::topics::{HisPressures, HpuStatus, LoopTiming, Measured, RigState, Setpoint};
use crate::record::{Event, EventKind, FixedText, RecorderProducer, Sample};
use crate::rt::cycle::{Control, CycleTiming, Task};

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
pub struct RigTask<P: TestProgram> {
    device: Box<dyn Device + Send>,
    supervisor: Supervisor,
    program: P,
    recorder: RecorderProducer<P::Topics>,
    shared: Arc<Shared>,
    phase: Phase,
    rate_hz: f64,
    last_setpoints: [ActuatorSetpoint; 2],
    halt_cycles: u64,
    /// The HPU poller's hand-over and the latest snapshot read from it.
    hpu: Option<(Arc<HpuShared>, Option<HpuSnapshot>)>,
    /// Why arming or starting was last refused (reported when it never passes).
    last_refusal: Option<Refusal>,
    /// The last failure of a device write (reported once per change).
    last_write_error: Option<DeviceError>,
}

impl<P: TestProgram> RigTask<P> {
    /// A task ready to run; everything it needs is allocated here.
    pub fn new(
        device: Box<dyn Device + Send>,
        supervisor: Supervisor,
        program: P,
        recorder: RecorderProducer<P::Topics>,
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
            last_write_error: None,
        }
    }

    /// The same task reading the HPU from its poller (the supervisor must have been
    /// built `with_hpu`).
    pub fn with_hpu(mut self, shared: Arc<HpuShared>) -> Self {
        self.hpu = Some((shared, None));
        self
    }

    /// Hands the latest HPU snapshot to the supervisor, its receive time moved
    /// onto the loop's clock (the monotonic clock shifted to the loop's start,
    /// `t.clock_origin_s`); returns that receive time (`None` without an HPU or
    /// before its first status).
    fn observe_hpu(&mut self, t: &CycleTiming) -> Option<f64> {
        let Some((shared, last)) = &mut self.hpu else {
            return None;
        };
        if let Some(s) = shared.read() {
            *last = Some(s);
        }
        let received_s = last.map(|s| s.received_mono_s - t.clock_origin_s);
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
    pub fn into_parts(self) -> (RecorderProducer<P::Topics>, P) {
        (self.recorder, self.program)
    }

    /// The program.
    pub fn program(&self) -> &P {
        &self.program
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// The shared state (outcome, stop request, program time).
    pub fn shared(&self) -> &Arc<Shared> {
        &self.shared
    }

    fn event(&mut self, t: &CycleTiming, kind: EventKind, text: &FixedText) {
        let mut e = Event::new(t.t_s, t.cycle, kind, "");
        e.text = *text;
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
                SafetyEvent::BusDegraded(state) => {
                    let _ = write!(text, "bus {state:?}: frames may be lost");
                    EventKind::Warning
                }
                SafetyEvent::NodeWarning(alarm) => {
                    let _ = write!(text, "{alarm}");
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
                    self.request_stop(t);
                    Phase::Stopping {
                        outcome: Outcome::Interrupted,
                    }
                } else if !self.refused(Request::Start) {
                    Phase::Running { tick: 0 }
                } else if now - since_s > ARM_TIMEOUT_S {
                    self.report_refusal(t);
                    self.request_stop(t);
                    Phase::Stopping {
                        outcome: Outcome::NotArmed,
                    }
                } else {
                    self.phase
                }
            }
            Phase::Running { .. } if stop => {
                self.request_stop(t);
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
                    self.request_stop(t);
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

    /// Asks the supervisor for a safe stop; a refusal (the run already stopping or
    /// halted) is recorded.
    fn request_stop(&mut self, t: &CycleTiming) {
        if let Err(e) = self.supervisor.request(Request::Stop) {
            let mut text = FixedText::default();
            let _ = write!(text, "stop not taken: {e}");
            self.event(t, EventKind::Info, &text);
        }
    }

    /// Records a failed device write when it differs from the last one (a dead
    /// bus fails every cycle; its counters and the supervisor carry the rest).
    fn write_result(&mut self, t: &CycleTiming, r: Result<(), DeviceError>) {
        match r {
            Ok(()) => self.last_write_error = None,
            Err(e) if self.last_write_error == Some(e) => {}
            Err(e) => {
                self.last_write_error = Some(e);
                let mut text = FixedText::default();
                let _ = write!(text, "device write failed: {e}");
                self.event(t, EventKind::Warning, &text);
            }
        }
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
        self.shared.set_outcome(outcome);
        let mut text = FixedText::default();
        let _ = write!(text, "run ended: {outcome:?}");
        self.event(t, EventKind::Info, &text);
    }
}

impl<P: TestProgram> Task for RigTask<P> {
    fn tick(&mut self, t: &CycleTiming) -> Control {
        let now = t.t_s;
        let m = *self.device.read(now);
        let obs = link::observation(&m);
        let hpu_received_s = self.observe_hpu(t);
        let state = self.supervisor.observe(now, &obs);
        let requested = self.advance_phase(t, state, &m);
        if let Some((kind, text)) = self.program.take_note() {
            self.event(t, kind, &text);
        }
        let d = self.supervisor.filter(requested);
        let setpoints = d.send.then(|| {
            d.setpoints.map(|s| ActuatorSetpoint {
                position_m: s.position_m,
                velocity_m_s: Some(s.velocity_m_s),
            })
        });
        let controller_state = link::controller_state(d.state);
        let outputs = Outputs {
            command: d.device_command.map(link::command),
            setpoints,
            state: controller_state,
        };
        let written = self.device.write(now, &outputs);
        self.write_result(t, written);
        if let Some(sp) = setpoints {
            self.last_setpoints = sp;
        }
        self.shared
            .state
            .store(controller_state as u8, Ordering::Relaxed);
        self.record_events(t, &d);

        let (cycle, sent) = (t.cycle, d.setpoints);
        let sent_m = sent.map(|s| s.position_m);
        let (mut position_m, mut force_n, mut age_s, mut sample_age_s) =
            ([f64::NAN; 2], [f64::NAN; 2], [f64::NAN; 2], [f64::NAN; 2]);
        let mut feedback_seq = [f64::NAN; 2];
        for i in 0..2 {
            if let Some(fb) = m.feedback[i] {
                position_m[i] = fb.value.position_m.unwrap_or(f64::NAN);
                force_n[i] = fb.value.force_n.unwrap_or(f64::NAN);
                age_s[i] = now - fb.received_s;
                if let Some(sampled) = fb.sampled_s {
                    sample_age_s[i] = now - sampled;
                }
                if let Some(seq) = fb.sequence {
                    feedback_seq[i] = seq as f64;
                }
            }
        }
        let pressures_pa = match m.pressures_received_s {
            Some(_) => m.pressures_pa,
            None => [f64::NAN; 6],
        };
        let (device_state, device_faults) = m
            .status
            .map_or((0, 0), |st| (st.value.state as u8, st.value.faults.0));
        let running = matches!(self.phase, Phase::Running { .. });
        let hpu = match (&self.hpu, hpu_received_s) {
            (Some((_, Some(h))), Some(received_s)) => {
                let st = &h.status;
                Some(HpuStatus {
                    cycle,
                    t_s: now,
                    supply_pressure_pa: st.supply_pressure_pa,
                    return_pressure_pa: st.return_pressure_pa,
                    oil_temperature_c: st.oil_temperature_c,
                    // The age the supervisor judged this cycle.
                    status_age_s: now - received_s,
                    alarms: st.alarms,
                    interlock: st.interlock,
                    pump: st.pump as u8,
                    polls_failed: h.polls_failed,
                })
            }
            _ => None,
        };
        let s = Sample {
            setpoint: Setpoint::new(cycle, now, requested, sent_m, sent.map(|s| s.velocity_m_s)),
            measured: Measured::new(cycle, now, position_m, force_n, age_s, sent_m)
                .with_sample_age_s(sample_age_s)
                .with_feedback_seq(feedback_seq),
            pressures: HisPressures::new(cycle, now, pressures_pa),
            state: RigState::new(
                cycle,
                now,
                controller_state as u8,
                device_state,
                device_faults,
                self.program.position(running),
            ),
            timing: LoopTiming::new(
                cycle,
                now,
                t.wake_latency_s,
                t.last_compute_s,
                t.overruns,
                &m.link,
                self.recorder.dropped(),
            ),
            hpu,
            program: self.program.topics(cycle, now, running),
        };
        self.recorder.push(&s);

        if self.phase == Phase::Done {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}
