//! `hisrig sweep`: the product's main job, a roll/heave characterisation of an HIS
//! prototype on the rig or on the simulated device, through the real-time loop and
//! the safety layer, recorded to MCAP.

pub mod config;
mod link;
pub mod program;
pub mod task;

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

pub use config::{ConfigError, RigConfig};
use program::Program;
use task::{Outcome, RigTask, Shared, SweepProgram};

use crate::cli::{CliError, SweepCliArgs};
use crate::record::{self, RecorderConfig};
use crate::report;
use crate::rt::{cycle, sched};
use crate::run_dir;

/// Exit codes of `hisrig sweep` beyond 0 (completed), 1 (error) and 2 (bad input).
pub const EXIT_INTERRUPTED: u8 = 3;
/// A fault stopped the run (safe stop done).
pub const EXIT_FAULT: u8 = 4;
/// An emergency stop ended the run.
pub const EXIT_ESTOP: u8 = 5;
/// The pre-run checks never passed; nothing moved.
pub const EXIT_NOT_ARMED: u8 = 6;

/// The effective config: the file (or defaults) with the command line on top.
pub fn effective_config(args: &SweepCliArgs) -> Result<RigConfig, CliError> {
    let mut cfg = match &args.config {
        Some(p) => RigConfig::load(p).map_err(|e| CliError::Usage(e.0))?,
        None => RigConfig::default(),
    };
    if let Some(d) = &args.device {
        cfg.rig.device = d.clone();
    }
    if let Some(m) = &args.motion {
        cfg.sweep.motion = m.clone();
    }
    if let Some(a) = args.amplitude_mm {
        cfg.sweep.amplitude_mm = a;
    }
    if let Some(f) = &args.freqs {
        cfg.sweep.freqs_hz = f.clone();
        cfg.sweep.chirp = None;
    }
    if let Some(c) = &args.chirp {
        cfg.sweep.chirp = Some(c.clone());
    }
    if let Some(n) = args.cycles {
        cfg.sweep.cycles = n;
    }
    if let Some(r) = args.rate_hz {
        cfg.rig.rate_hz = r;
    }
    cfg.validate().map_err(|e| CliError::Usage(e.0))?;
    Ok(cfg)
}

/// Checks the program against the safety envelope before anything moves.
fn check_program(cfg: &RigConfig, program: &Program) -> Result<(), CliError> {
    let (z, v, a) = program.extremes(cfg.rig.rate_hz);
    for (side, l) in [("left", &cfg.safety.left), ("right", &cfg.safety.right)] {
        let checks = [
            ("stroke_m", z, l.stroke_m, "m"),
            ("velocity_m_s", v, l.velocity_m_s, "m/s"),
            ("acceleration_m_s2", a, l.acceleration_m_s2, "m/s^2"),
        ];
        for (key, need, limit, unit) in checks {
            if need > limit {
                return Err(CliError::Usage(format!(
                    "the sweep needs {need:.4} {unit} but safety.{side}.{key} = {limit}: lower sweep.amplitude_mm \
                     or the highest frequency, or raise the limit (nothing moved)"
                )));
            }
        }
    }
    Ok(())
}

/// Runs the command.
pub fn command(args: &SweepCliArgs) -> Result<(), CliError> {
    let cfg = effective_config(args)?;
    let program = Program::from_section(&cfg.sweep).map_err(|e| CliError::Usage(e.0))?;
    check_program(&cfg, &program)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("sweep"));
    run_dir::check_usable(&out).map_err(|e| CliError::Usage(e.to_string()))?;
    let rate_hz = cfg.rig.rate_hz;
    let mut supervisor =
        Supervisor::new(cfg.safety, 1.0 / rate_hz).map_err(|e| CliError::Usage(e.to_string()))?;
    // The HPU poll runs on its own thread, started before the loop so a status is
    // there by the time the loop tries to arm; it stops when dropped after the loop.
    let hpu_poller = if cfg.hpu.enabled {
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
        Some(
            HpuPoller::spawn(cfg.hpu.port(), cfg.hpu.poll_hz)
                .map_err(|e| CliError::Failed(e.into()))?,
        )
    } else {
        None
    };

    // The device: in-process simulation on the memory bus, or a CAN interface.
    let mut sim_thread = None;
    let device: Box<dyn Device + Send> = match cfg.rig.device.strip_prefix("can:") {
        Some(iface) => Box::new(CanDevice::new(
            SocketCanTransport::open(iface).map_err(|e| CliError::Failed(e.into()))?,
        )),
        None => {
            let (ctrl, dev) = memory::pair(4096);
            let sim = SimDevice::new(cfg.simdev.clone(), cfg.his)
                .map_err(|e| CliError::Usage(e.to_string()))?;
            // Above the loop's priority on the loop's CPU: after any stall of the
            // machine the simulated drive catches up before the loop polls it.
            let cpu = loop_cpu(cfg.rig.cpu);
            sim_thread = Some(
                RunningDevice::spawn_pinned(
                    sim,
                    dev,
                    Some((cfg.rig.priority + 5).min(99)),
                    Some(cpu),
                )
                .map_err(|e| CliError::Failed(e.into()))?,
            );
            Box::new(CanDevice::new(ctrl))
        }
    };

    run_dir::create(&out)?;
    let config_toml = toml::to_string(&cfg).unwrap_or_default();
    std::fs::write(out.join("config.toml"), &config_toml)
        .map_err(|e| CliError::Failed(e.into()))?;
    let mcap_path = out.join("run.mcap");
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let rec_cfg = RecorderConfig::new(&mcap_path)
        .with_metadata(
            "hisrig",
            [
                ("version", env!("CARGO_PKG_VERSION").to_string()),
                ("host", host.trim().to_string()),
                ("command", std::env::args().collect::<Vec<_>>().join(" ")),
            ],
        )
        .with_metadata("config", [("toml", config_toml.clone())])
        .with_metadata("his", [("toml", cfg.his.to_toml_string())]);
    let rec_cfg = if cfg.hpu.enabled {
        rec_cfg.with_hpu()
    } else {
        rec_cfg
    };
    let (producer, recorder) = record::start(rec_cfg).map_err(|e| CliError::Failed(e.into()))?;

    let shared = Arc::new(Shared::default());
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, shared.stop_requested.clone())
            .map_err(|e| CliError::Failed(e.into()))?;
    }
    let duration_s = program.duration_s();
    let mut task = RigTask::new(
        device,
        supervisor,
        SweepProgram::new(program, rate_hz, shared.clone()),
        producer,
        shared.clone(),
        rate_hz,
    );
    if let Some(p) = &hpu_poller {
        task = task.with_hpu(p.shared());
    }
    let cpu = loop_cpu(cfg.rig.cpu);
    let priority = cfg.rig.priority;
    let latency_hold = sched::hold_cpu_wakeup_latency();
    if let Err(w) = &latency_hold {
        eprintln!("{w}");
    }
    let (warn_tx, warn_rx) = std::sync::mpsc::channel();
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
        let motion = record::topics::motion_name(shared.motion.load(Ordering::Relaxed));
        let freq = f64::from_bits(shared.freq_bits.load(Ordering::Relaxed));
        let state = shared.state.load(Ordering::Relaxed);
        // The display thread reads the same hand-over as the loop (it never blocks it).
        let hpu = hpu_poller
            .as_ref()
            .and_then(|p| p.shared().read())
            .map_or(String::new(), |h| {
                format!(", HPU {:.1} MPa", h.status.supply_pressure_pa / 1e6)
            });
        bar.set_message(format!(
            "{motion} {freq} Hz ({}{hpu})",
            record::topics::run_state_name(state)
        ));
        bar.set_position(shared.program_us.load(Ordering::Relaxed) / 1000);
    }
    bar.finish_and_clear();
    let (setup, report, task) = loop_thread
        .join()
        .map_err(|_| CliError::Failed(anyhow::anyhow!("the loop thread panicked")))?;
    drop(sim_thread);
    if let Some(p) = &hpu_poller {
        match p.shared().read() {
            Some(h) => println!(
                "HPU: {} polls answered, {} failed; last: pump {}, supply {:.2} MPa, alarms 0x{:04X}, interlock {}",
                h.polls_ok,
                h.polls_failed,
                h.status.pump.name(),
                h.status.supply_pressure_pa / 1e6,
                h.status.alarms,
                if h.status.interlock_closed() { "closed" } else { "open" }
            ),
            None => println!("HPU: no status received from {}", cfg.hpu.port),
        }
    }
    drop(hpu_poller);
    drop(latency_hold);
    let (producer, _) = task.into_parts();
    let dropped = producer.dropped();
    drop(producer);
    let summary = recorder.finish().map_err(|e| CliError::Failed(e.into()))?;

    let outcome = shared.outcome();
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
    match report::write(&mcap_path, &out) {
        Ok(r) => {
            report::print_characterisation(&r);
            report::print_events(&r);
            println!("report: {}", out.join("report.md").display());
        }
        // The run and its recording stand without the report: say so, keep the exit code.
        Err(e) => eprintln!(
            "warning: no report written ({e:#}); retry with `hisrig report {}`",
            mcap_path.display()
        ),
    }
    println!("run folder: {}", out.display());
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
fn loop_cpu(configured: i32) -> usize {
    if configured < 0 {
        sched::cpu_count() - 1
    } else {
        configured as usize
    }
}
