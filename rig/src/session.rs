//! What every run on the rig sets up around its real-time loop, whatever the
//! test program: the device (in-process simulation or a CAN interface), the HPU
//! poller, the recorder with the run's metadata, the loop thread with its
//! scheduling and a progress bar, and the summary printed at the end.

use std::path::Path;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use hisrig_drivers::device::{CanDevice, Device};
use hisrig_drivers::hpu::HpuPoller;
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::SimDevice;
use hisrig_drivers::transport::memory;
use hisrig_drivers::transport::socketcan::SocketCanTransport;
use hisrig_safety::Supervisor;
use indicatif::{ProgressBar, ProgressStyle};

use crate::cli::CliError;
use crate::record::{self, RecorderConfig, RecorderProducer, RecorderThread};
use crate::rt::cycle::{self, LoopReport};
use crate::rt::sched::{self, RtSetup as SetupReport};

use crate::sweep::task::{Outcome, RigTask, Shared, TestProgram};
use crate::sweep::RigConfig;

/// Exit codes of a run beyond 0 (completed), 1 (error) and 2 (bad input).
pub const EXIT_INTERRUPTED: u8 = 3;
/// A fault stopped the run (safe stop done).
pub const EXIT_FAULT: u8 = 4;
/// An emergency stop ended the run.
pub const EXIT_ESTOP: u8 = 5;
/// The pre-run checks never passed; nothing moved.
pub const EXIT_NOT_ARMED: u8 = 6;

/// The device of a run and, for the in-process simulation, its thread (stops
/// when dropped).
pub struct OpenDevice {
    /// The device the loop talks to.
    pub device: Box<dyn Device + Send>,
    /// The simulated device's thread, when `rig.device = "sim"`.
    pub sim_thread: Option<RunningDevice>,
}

/// Opens `cfg.rig.device`: a CAN interface, or the simulated device on the
/// in-memory bus, on a thread above the loop's priority on the loop's CPU.
pub fn open_device(cfg: &RigConfig) -> Result<OpenDevice, CliError> {
    Ok(match cfg.rig.device.strip_prefix("can:") {
        Some(iface) => OpenDevice {
            device: Box::new(CanDevice::new(
                SocketCanTransport::open(iface).map_err(|e| CliError::Failed(e.into()))?,
            )),
            sim_thread: None,
        },
        None => {
            let (ctrl, dev) = memory::pair(4096);
            let sim = SimDevice::new(cfg.simdev.clone(), cfg.his)
                .map_err(|e| CliError::Usage(e.to_string()))?;
            // Above the loop's priority on the loop's CPU: after any stall of the
            // machine the simulated drive catches up before the loop polls it.
            let cpu = loop_cpu(cfg.rig.cpu);
            let thread = RunningDevice::spawn_pinned(
                sim,
                dev,
                Some((cfg.rig.priority + 5).min(99)),
                Some(cpu),
            )
            .map_err(|e| CliError::Failed(e.into()))?;
            OpenDevice {
                device: Box::new(CanDevice::new(ctrl)),
                sim_thread: Some(thread),
            }
        }
    })
}

/// The supervisor for `cfg` and, with `[hpu] enabled`, the HPU poller (started
/// now, so a status is there by the time the loop tries to arm).
pub fn supervisor_and_hpu(cfg: &RigConfig) -> Result<(Supervisor, Option<HpuPoller>), CliError> {
    let mut supervisor = Supervisor::new(cfg.safety, 1.0 / cfg.rig.rate_hz)
        .map_err(|e| CliError::Usage(e.to_string()))?;
    if !cfg.hpu.enabled {
        return Ok((supervisor, None));
    }
    supervisor = supervisor
        .with_hpu(cfg.hpu.limits())
        .map_err(|e| CliError::Usage(e.to_string()))?;
    tracing::info!(
        "HPU on {} (unit {}, {} baud), polled at {} Hz, link timeout {} s",
        cfg.hpu.port,
        cfg.hpu.unit,
        cfg.hpu.baud,
        cfg.hpu.poll_hz,
        cfg.hpu.link_timeout_s
    );
    let poller = HpuPoller::spawn(cfg.hpu.port(), cfg.hpu.poll_hz)
        .map_err(|e| CliError::Failed(e.into()))?;
    Ok((supervisor, Some(poller)))
}

/// Writes `config.toml` into the run folder `out` and starts the recorder on
/// `out/run.mcap` with the run's metadata (`extra`: more named metadata records).
pub fn start_recorder(
    cfg: &RigConfig,
    out: &Path,
    extra: Vec<(String, Vec<(String, String)>)>,
    hil: bool,
) -> Result<(RecorderProducer, RecorderThread), CliError> {
    let config_toml = toml::to_string(cfg).unwrap_or_default();
    std::fs::write(out.join("config.toml"), &config_toml)
        .map_err(|e| CliError::Failed(e.into()))?;
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let mut rec_cfg = RecorderConfig::new(out.join("run.mcap"))
        .with_metadata(
            "hisrig",
            [
                ("version", env!("CARGO_PKG_VERSION").to_string()),
                ("host", host.trim().to_string()),
                ("command", std::env::args().collect::<Vec<_>>().join(" ")),
            ],
        )
        .with_metadata("config", [("toml", config_toml)])
        .with_metadata("his", [("toml", cfg.his.to_toml_string())]);
    for (name, entries) in extra {
        rec_cfg = rec_cfg.with_metadata(&name, entries);
    }
    if cfg.hpu.enabled {
        rec_cfg = rec_cfg.with_hpu();
    }
    if hil {
        rec_cfg = rec_cfg.with_hil();
    }
    record::start(rec_cfg).map_err(|e| CliError::Failed(e.into()))
}

/// Registers SIGINT and SIGTERM to ask the loop for a safe stop.
pub fn stop_on_signals(shared: &Shared) -> Result<(), CliError> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, shared.stop_requested.clone())
            .map_err(|e| CliError::Failed(e.into()))?;
    }
    Ok(())
}

/// Runs `task` on the real-time loop thread (SCHED_FIFO, pinned, memory locked
/// where permitted; the one-line warnings printed when not) with a progress bar
/// over `duration_s` of program time, whose message `status` writes from the
/// shared atomics. Returns when the task stops.
pub fn run_loop<P: TestProgram + 'static>(
    cfg: &RigConfig,
    task: RigTask<P>,
    shared: &Arc<Shared>,
    duration_s: f64,
    status: &dyn Fn(&Shared) -> String,
) -> Result<(SetupReport, LoopReport, RigTask<P>), CliError> {
    let rate_hz = cfg.rig.rate_hz;
    let cpu = loop_cpu(cfg.rig.cpu);
    let priority = cfg.rig.priority;
    let latency_hold = sched::hold_cpu_wakeup_latency();
    if let Err(w) = &latency_hold {
        eprintln!("{w}");
    }
    let (warn_tx, warn_rx) = std::sync::mpsc::channel();
    let mut task = task;
    let loop_thread = std::thread::Builder::new()
        .name("rt-loop".into())
        .spawn(move || {
            let setup = sched::setup_current_thread(priority, Some(cpu));
            let _ = warn_tx.send(setup.warnings.clone());
            let never = std::sync::atomic::AtomicBool::new(false);
            let report = cycle::run(1.0 / rate_hz, &mut task, &never);
            (setup, report, task)
        })
        .map_err(|e| CliError::Failed(e.into()))?;
    if let Ok(warnings) = warn_rx.recv_timeout(Duration::from_secs(2)) {
        for w in warnings {
            eprintln!("{w}");
        }
    }
    let bar = ProgressBar::new((duration_s * 1000.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg:<28} [{bar:40}] {percent:>3}%  eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    while !loop_thread.is_finished() {
        std::thread::sleep(Duration::from_millis(100));
        bar.set_message(status(shared));
        bar.set_position(shared.program_us.load(Ordering::Relaxed) / 1000);
    }
    bar.finish_and_clear();
    let joined = loop_thread
        .join()
        .map_err(|_| CliError::Failed(anyhow::anyhow!("the loop thread panicked")));
    drop(latency_hold);
    joined
}

/// Ends the recording and prints the loop's summary: outcome, scheduling,
/// timing, overruns and what was recorded.
pub fn finish_and_print(
    rate_hz: f64,
    outcome: Outcome,
    setup: &SetupReport,
    report: &LoopReport,
    producer: RecorderProducer,
    recorder: RecorderThread,
) -> Result<(), CliError> {
    let dropped = producer.dropped();
    drop(producer);
    let summary = recorder.finish().map_err(|e| CliError::Failed(e.into()))?;
    println!(
        "run: {outcome:?} after {} cycles at {rate_hz} Hz",
        report.cycles
    );
    println!(
        "loop: SCHED_FIFO {}, memory locked {}, CPU {}",
        setup.fifo,
        setup.memory_locked,
        setup.pinned_cpu.map_or("-".into(), |c| c.to_string())
    );
    println!("wake-up latency: {}", report.wake_latency);
    println!("compute time:    {}", report.compute);
    println!("overruns: {}", report.overruns);
    println!(
        "recorded {} samples and {} events to {} ({} dropped)",
        summary.samples_written,
        summary.events_written,
        summary.path.display(),
        dropped
    );
    Ok(())
}

/// The command's result for a run's outcome (exit codes above).
pub fn outcome_result(outcome: Outcome) -> Result<(), CliError> {
    match outcome {
        Outcome::Completed => Ok(()),
        Outcome::Interrupted => Err(CliError::Exit(EXIT_INTERRUPTED, "interrupted: safe stop done".into())),
        Outcome::Fault => Err(CliError::Exit(EXIT_FAULT, "a fault stopped the run: see /safety/events in run.mcap".into())),
        Outcome::EStop => Err(CliError::Exit(EXIT_ESTOP, "emergency stop".into())),
        Outcome::NotArmed | Outcome::Running => Err(CliError::Exit(
            EXIT_NOT_ARMED,
            "the pre-run checks never passed (device present, enabled, sensors in range, loads near zero, HPU at pressure when configured): nothing moved".into(),
        )),
    }
}

/// The loop's CPU: the configured one, or the last.
pub fn loop_cpu(configured: i32) -> usize {
    if configured < 0 {
        sched::cpu_count() - 1
    } else {
        configured as usize
    }
}
