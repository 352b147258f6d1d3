//! The rig task and the simulated device stepped together on a synthetic clock:
//! no threads, no sleeping, every cycle at exactly the time it is given. The
//! same [`RigTask`] the real-time loop runs, with the same [`SimDevice`] the
//! in-process simulation runs, over the same in-memory bus; so every phase of a
//! program (arming, running, safe stop, fault, e-stop, a stall of the PC) can be
//! tested deterministically.
//!
//! A stall of the controller ([`Lockstep::stall`]) is what a stalled PC looks
//! like from the rig: the device goes on (a physical drive does not stop when
//! the PC does), the task does not tick, and the next tick runs on the first
//! deadline after the stall, as `rt::cycle::run` skips the missed ones.

use std::fmt::Write as _;

use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::protocol::catalog::MESSAGES;
use hisrig_drivers::protocol::e2e::CounterSender;
use hisrig_drivers::protocol::{Frame, Message};
use hisrig_drivers::simdev::SimDevice;
use hisrig_drivers::transport::memory::{self, MemoryPort};
use hisrig_drivers::transport::{BusEvent, SendError, Transport};
use hisrig_safety::Supervisor;

use crate::config::RigConfig;
use crate::record::{self, Event, RecorderQueue, Sample};
use crate::rt::cycle::{Control, CycleTiming, Task};
use crate::task::{Outcome, RigTask, Shared, TestProgram};
use crate::RuntimeError;

/// What a lockstep run holds: the task, the simulated device and what was
/// recorded.
pub struct Lockstep<P: TestProgram> {
    task: RigTask<P>,
    sim: SimDevice,
    port: MemoryPort,
    queue: RecorderQueue<P::Topics>,
    frames: Vec<Frame>,
    /// Alive counters of the messages the test sends itself.
    counters: [CounterSender; MESSAGES.len()],
    timing: CycleTiming,
    /// The next tick's deadline, in periods.
    deadline_k: u64,
    /// How late the next tick wakes (s): an injected stall.
    stall_s: f64,
    period_s: f64,
    sim_period_s: f64,
    /// The simulated device's time (s, the loop's clock).
    sim_t_s: f64,
    done: bool,
    /// Every sample recorded so far, in cycle order.
    pub samples: Vec<Sample<P::Topics>>,
    /// Every event recorded so far.
    pub events: Vec<Event>,
}

impl<P: TestProgram> Lockstep<P> {
    /// The rig task of `cfg` (its safety limits and loop rate; `strict`: the HIL's
    /// strict envelope) running `program` against the simulated device of `cfg`
    /// (`[simdev]`, `[his]`).
    pub fn new(cfg: &RigConfig, program: P, strict: bool) -> Result<Self, RuntimeError> {
        let rate_hz = cfg.rig.rate_hz;
        let mut supervisor = Supervisor::new(cfg.safety, 1.0 / rate_hz)
            .map_err(|e| RuntimeError::Config(e.to_string()))?;
        if strict {
            supervisor = supervisor.strict_envelope();
        }
        let sim = SimDevice::new(cfg.simdev.clone(), cfg.his)
            .map_err(|e| RuntimeError::Config(e.to_string()))?;
        let sim_period_s = 1.0 / sim.config().internal_rate_hz;
        let (ctrl, port) = memory::pair(4096);
        // Drained every cycle: a few cycles' room would do.
        let (producer, queue) = record::queue(1024, 4096);
        let shared = std::sync::Arc::new(Shared::default());
        let task = RigTask::new(
            Box::new(HisrigCanDevice::new(ctrl)),
            supervisor,
            program,
            producer,
            shared,
            rate_hz,
        );
        Ok(Lockstep {
            task,
            sim,
            port,
            queue,
            frames: Vec::with_capacity(64),
            counters: [CounterSender::default(); MESSAGES.len()],
            timing: CycleTiming::default(),
            deadline_k: 0,
            stall_s: 0.0,
            period_s: 1.0 / rate_hz,
            sim_period_s,
            sim_t_s: 0.0,
            done: false,
            samples: Vec::new(),
            events: Vec::new(),
        })
    }

    /// Loop time of the next tick's deadline (s).
    pub fn now_s(&self) -> f64 {
        self.deadline_k as f64 * self.period_s
    }

    /// The task's shared state (outcome, stop request, program time).
    pub fn shared(&self) -> &std::sync::Arc<Shared> {
        self.task.shared()
    }

    /// The program.
    pub fn program(&self) -> &P {
        self.task.program()
    }

    /// The supervisor.
    pub fn supervisor(&self) -> &Supervisor {
        self.task.supervisor()
    }

    /// The simulated device (its state, positions, forces).
    pub fn device(&self) -> &SimDevice {
        &self.sim
    }

    /// The simulated device, to inject a fault (`SimDevice::set_fault`).
    pub fn device_mut(&mut self) -> &mut SimDevice {
        &mut self.sim
    }

    /// Sends the simulated device a message that only the test sends (SIM_FAULT),
    /// with its own alive counter; it takes effect at once. A message the
    /// controller sends too (a command) would collide with the controller's
    /// counter and be refused as a repeat: press the device's e-stop button with
    /// [`Lockstep::press_estop`] instead of commanding EStop.
    pub fn send_to_device(&mut self, msg: &Message) {
        let index = msg.catalog_index();
        let frame = msg
            .encode(self.counters[index].advance())
            .expect("a message the protocol defines encodes");
        self.sim.receive(self.sim_t_s, &frame);
    }

    /// Presses the simulated device's own e-stop button (its hardware input):
    /// the device goes EStop at once and reports it in its next status.
    pub fn press_estop(&mut self) {
        self.sim.press_estop();
    }

    /// True once the task has stopped (its outcome is set).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// Runs the simulated device up to `t_s`: each of its steps takes the frames
    /// the controller sent, advances the physics and puts its frames on the bus.
    fn advance_device(&mut self, t_s: f64) {
        while self.sim_t_s + self.sim_period_s <= t_s + 1e-12 {
            self.sim_t_s += self.sim_period_s;
            let t = self.sim_t_s;
            while let Ok(Some(BusEvent::Frame(r))) = self.port.try_recv() {
                self.sim.receive(t, &r.frame);
            }
            self.frames.clear();
            self.sim.advance(t, &mut self.frames);
            for f in &self.frames {
                match self.port.send(f) {
                    Ok(()) => {}
                    // The controller drains the bus every tick; a full one is a
                    // test that stopped ticking: the device drops as a real bus would.
                    Err(SendError::QueueFull) => {}
                    Err(e) => panic!("the in-memory bus failed: {e}"),
                }
            }
        }
    }

    /// One cycle: the device runs up to the tick's time, then the task ticks.
    /// Returns the task's word (Stop once the run has ended).
    pub fn step(&mut self) -> Control {
        if self.done {
            return Control::Stop;
        }
        let deadline_s = self.deadline_k as f64 * self.period_s;
        let t = deadline_s + self.stall_s;
        self.advance_device(t);
        self.timing.deadline_s = deadline_s;
        self.timing.t_s = t;
        self.timing.wake_latency_s = self.stall_s;
        self.stall_s = 0.0;
        let control = self.task.tick(&self.timing);
        self.timing.cycle += 1;
        self.deadline_k += 1;
        // As the real loop: a tick that ends after the next deadline is an overrun,
        // and the deadlines already missed are skipped. A tick takes no time here,
        // so one that wakes on the next deadline or later (a stall of whole periods)
        // ends just after it, as a real tick would: the next tick runs on the first
        // deadline after this wake-up, never at the same instant.
        let next_s = self.deadline_k as f64 * self.period_s;
        let tol = 1e-9 * self.period_s;
        if t >= next_s - tol {
            self.timing.overruns += 1;
            self.deadline_k = ((t + tol) / self.period_s).floor() as u64 + 1;
        }
        self.queue.drain_into(&mut self.samples, &mut self.events);
        if control == Control::Stop {
            self.done = true;
        }
        control
    }

    /// The controller stalls for `duration_s` before its next tick (the device
    /// runs on meanwhile): that tick wakes up `duration_s` late.
    pub fn stall(&mut self, duration_s: f64) {
        self.stall_s += duration_s.max(0.0);
    }

    /// Steps until the run ends or `max_cycles` more cycles have run; returns the
    /// outcome (`Running` when it had not ended).
    pub fn run(&mut self, max_cycles: u64) -> Outcome {
        for _ in 0..max_cycles {
            if self.step() == Control::Stop {
                break;
            }
        }
        self.shared().outcome()
    }

    /// Steps until `cond` holds after a cycle (true) or the run ends or
    /// `max_cycles` have run (false).
    pub fn run_until(&mut self, max_cycles: u64, mut cond: impl FnMut(&Self) -> bool) -> bool {
        for _ in 0..max_cycles {
            if self.step() == Control::Stop {
                return cond(self);
            }
            if cond(self) {
                return true;
            }
        }
        false
    }

    /// Asks for a safe stop, as Ctrl-C does.
    pub fn interrupt(&self) {
        self.shared()
            .stop_requested
            .store(true, std::sync::atomic::Ordering::Relaxed);
    }

    /// Cycles stepped and overruns counted so far.
    pub fn cycles(&self) -> (u64, u64) {
        (self.timing.cycle, self.timing.overruns)
    }

    /// The program, once the run is over.
    pub fn into_program(self) -> P {
        self.task.into_parts().1
    }

    /// The texts of the events of `kind` (`fault`, `warning`, ...), in order.
    pub fn event_texts(&self, kind: crate::record::EventKind) -> Vec<String> {
        self.events
            .iter()
            .filter(|e| e.kind == kind)
            .map(|e| {
                let mut s = String::new();
                let _ = write!(s, "{}", e.text);
                s
            })
            .collect()
    }
}
