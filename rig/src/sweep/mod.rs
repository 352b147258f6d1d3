//! `hisrig sweep`: the product's main job, a roll/heave characterisation of an HIS
//! prototype on the rig or on the simulated device, through the real-time loop and
//! the safety layer, recorded to MCAP.

pub mod config;
mod link;
pub mod program;
pub mod task;

use std::sync::atomic::Ordering;
use std::sync::Arc;

use hisrig_drivers::hpu::HpuPoller;

pub use config::{ConfigError, RigConfig};
use program::Program;
use task::{RigTask, Shared, SweepProgram};

use crate::cli::{CliError, SweepCliArgs};
use crate::record;
use crate::report;
use crate::run_dir;
use crate::session;

pub use crate::session::{EXIT_ESTOP, EXIT_FAULT, EXIT_INTERRUPTED, EXIT_NOT_ARMED};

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
    let (supervisor, hpu_poller) = session::supervisor_and_hpu(&cfg)?;
    let session::OpenDevice { device, sim_thread } = session::open_device(&cfg)?;
    run_dir::create(&out)?;
    let mcap_path = out.join("run.mcap");
    let (producer, recorder) = session::start_recorder(&cfg, &out, Vec::new(), false)?;

    let shared = Arc::new(Shared::default());
    session::stop_on_signals(&shared)?;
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
    let status = |shared: &Shared| {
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
        format!(
            "{motion} {freq} Hz ({}{hpu})",
            record::topics::run_state_name(state)
        )
    };
    let (setup, report, task) = session::run_loop(&cfg, task, &shared, duration_s, &status)?;
    drop(sim_thread);
    if let Some(p) = &hpu_poller {
        print_hpu(&cfg, p);
    }
    drop(hpu_poller);
    let (producer, _) = task.into_parts();
    let outcome = shared.outcome();
    session::finish_and_print(rate_hz, outcome, &setup, &report, producer, recorder)?;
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
    session::outcome_result(outcome)
}

/// Prints the HPU poller's last word.
fn print_hpu(cfg: &RigConfig, p: &HpuPoller) {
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
