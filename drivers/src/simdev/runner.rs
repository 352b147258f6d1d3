//! Running a simulated device on real time: its own thread (in-process, on the
//! memory bus) or a process's main loop (`hisrig simdev`, on SocketCAN). Any
//! `SimBusDevice` runs here, the hisrig CAN `SimDevice` among them.
//!
//! The loop wakes at the device's internal rate on absolute deadlines, hands every
//! received frame to the device, advances it to the present and sends what is due.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use super::SimDevice;
use crate::clock;
use crate::protocol::Frame;
use crate::transport::{BusEvent, SendError, Transport};

/// A clock-driven simulated device the runner can put on a bus: frames in with
/// `receive`, time moved on (and frames out) with `advance`, both on the device's
/// monotonic clock in seconds from the start of the run. Neither may block; the
/// runner calls them from a real-time loop, so after construction they should
/// not allocate either (beyond growing `out`).
pub trait SimBusDevice {
    /// The rate at which the device wants to be advanced (Hz): the runner wakes
    /// once per `1 / internal_rate_hz`.
    fn internal_rate_hz(&self) -> f64;

    /// A frame received from the bus at `now_s`. Untrusted input: must not panic.
    fn receive(&mut self, now_s: f64, frame: &Frame);

    /// Advances the device to `now_s` and pushes the frames due by then into `out`
    /// (which the runner clears before each call).
    fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>);
}

impl SimBusDevice for SimDevice {
    fn internal_rate_hz(&self) -> f64 {
        self.config().internal_rate_hz
    }

    fn receive(&mut self, now_s: f64, frame: &Frame) {
        SimDevice::receive(self, now_s, frame);
    }

    fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        SimDevice::advance(self, now_s, out);
    }
}

/// A boxed device is one too, so that different kinds of simulated device can
/// share one handle type: `RunningDevice<Box<dyn SimBusDevice + Send>>`.
impl<D: SimBusDevice + ?Sized> SimBusDevice for Box<D> {
    fn internal_rate_hz(&self) -> f64 {
        (**self).internal_rate_hz()
    }

    fn receive(&mut self, now_s: f64, frame: &Frame) {
        (**self).receive(now_s, frame);
    }

    fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        (**self).advance(now_s, out);
    }
}

/// What a run of the device loop saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunnerReport {
    /// Loop iterations.
    pub cycles: u64,
    /// Iterations that woke more than one internal period late.
    pub late_cycles: u64,
    /// Frames handed to the device.
    pub frames_received: u64,
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames dropped on a full transmit queue.
    pub tx_queue_full: u64,
    /// Bus error frames and frames outside the protocol.
    pub bus_events: u64,
}

/// Why the device loop stopped on its own.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RunnerError {
    /// The bus failed or closed.
    #[error("bus: {0}")]
    Bus(String),
}

/// Runs `device` on `transport` until `stop` is set; returns what it saw.
pub fn run<D: SimBusDevice + ?Sized, T: Transport>(
    device: &mut D,
    transport: &mut T,
    stop: &AtomicBool,
) -> Result<RunnerReport, RunnerError> {
    let period = 1.0 / device.internal_rate_hz();
    let mut out: Vec<Frame> = Vec::with_capacity(64);
    let mut report = RunnerReport::default();
    let start = clock::now_s();
    let mut deadline = start;
    while !stop.load(Ordering::Relaxed) {
        deadline += period;
        clock::sleep_until(deadline);
        let now = clock::now_s();
        if now - deadline > period {
            report.late_cycles += 1;
        }
        report.cycles += 1;
        let t = now - start;
        // Bounded so a flooding bus cannot starve the physics.
        for _ in 0..256 {
            match transport.try_recv() {
                Ok(Some(BusEvent::Frame(r))) => {
                    device.receive(t, &r.frame);
                    report.frames_received += 1;
                }
                Ok(Some(_)) => report.bus_events += 1,
                Ok(None) => break,
                Err(e) => return Err(RunnerError::Bus(e.to_string())),
            }
        }
        out.clear();
        device.advance(t, &mut out);
        for f in &out {
            match transport.send(f) {
                Ok(()) => report.frames_sent += 1,
                Err(SendError::QueueFull) => report.tx_queue_full += 1,
                Err(e) => return Err(RunnerError::Bus(e.to_string())),
            }
        }
        // Far behind (a stalled machine): catch up on time instead of bursting.
        if clock::now_s() - deadline > 100.0 * period {
            deadline = clock::now_s();
        }
    }
    Ok(report)
}

/// A simulated device (by default the hisrig CAN `SimDevice`) running on its own
/// thread.
pub struct RunningDevice<D = SimDevice> {
    stop: Arc<AtomicBool>,
    join: Option<JoinHandle<(D, Result<RunnerReport, RunnerError>)>>,
}

impl<D: SimBusDevice + Send + 'static> RunningDevice<D> {
    /// Starts `device` on a thread of its own, talking on `transport`.
    pub fn spawn<T: Transport + 'static>(
        device: D,
        transport: T,
    ) -> std::io::Result<RunningDevice<D>> {
        Self::spawn_pinned(device, transport, None, None)
    }

    /// As `spawn`, with the thread at SCHED_FIFO `priority` and pinned to `cpu`,
    /// each when the OS allows it (otherwise normal priority, any CPU). A physical
    /// drive does not stall because the PC does; given a priority above the control
    /// loop's on the loop's CPU, the simulation catches up first after any stall of
    /// the machine, so the loop never sees it as a silent device.
    pub fn spawn_pinned<T: Transport + 'static>(
        mut device: D,
        mut transport: T,
        priority: Option<i32>,
        cpu: Option<usize>,
    ) -> std::io::Result<RunningDevice<D>> {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let join = std::thread::Builder::new()
            .name("simdev".into())
            .spawn(move || {
                if let Some(p) = priority {
                    let param = libc::sched_param { sched_priority: p };
                    // SAFETY: plain data; 0 = this thread. Failure keeps normal priority.
                    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
                }
                if let Some(c) = cpu {
                    // SAFETY: cpu_set_t is plain data; 0 = this thread. Failure keeps any CPU.
                    unsafe {
                        let mut set: libc::cpu_set_t = std::mem::zeroed();
                        libc::CPU_SET(c, &mut set);
                        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set);
                    }
                }
                let r = run(&mut device, &mut transport, &flag);
                (device, r)
            })?;
        Ok(RunningDevice {
            stop,
            join: Some(join),
        })
    }

    /// Stops the thread and returns the device (for inspection) and the report.
    pub fn stop(mut self) -> (Option<D>, Result<RunnerReport, RunnerError>) {
        self.stop.store(true, Ordering::Relaxed);
        match self.join.take().map(|j| j.join()) {
            Some(Ok((device, report))) => (Some(device), report),
            _ => (None, Err(RunnerError::Bus("device thread panicked".into()))),
        }
    }
}

impl<D> Drop for RunningDevice<D> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}
