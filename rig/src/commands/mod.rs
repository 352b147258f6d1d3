//! One module per command of `hisrig`: its clap arguments beside its handler.

pub mod bench;
pub mod can;
pub mod canopen;
pub mod comfort;
pub mod hil;
pub mod hpu;
pub mod identify;
pub mod model_sweep;
pub mod report;
pub mod sim;
pub mod simdev;
pub mod sweep;
pub mod track;
pub mod vehicle;

use std::path::Path;

use hisrig_runtime::config::RigConfig;
use hisrig_runtime::session::Finished;

use crate::exit::CommandError;

/// The rig config of a run: the file `--config` names (or the defaults) with
/// `--device` on top; the caller adds its own flags and validates.
pub fn rig_config(config: Option<&Path>, device: Option<&str>) -> Result<RigConfig, CommandError> {
    let mut cfg = match config {
        Some(p) => RigConfig::load(p).map_err(|e| CommandError::Usage(e.0))?,
        None => RigConfig::default(),
    };
    if let Some(d) = device {
        cfg.rig.device = d
            .parse()
            .map_err(|e| CommandError::Usage(format!("--device = {e}")))?;
        // Some checks depend on the device (the CANopen bus load).
        cfg.validate()
            .map_err(|e| CommandError::Usage(format!("with --device {d}: {}", e.0)))?;
    }
    Ok(cfg)
}

/// Prints the loop's summary: outcome, scheduling, timing, overruns and what was
/// recorded (every command that runs a session).
pub fn print_run<P>(rate_hz: f64, f: &Finished<P>) {
    println!(
        "run: {:?} after {} cycles at {rate_hz} Hz",
        f.outcome, f.report.cycles
    );
    if f.synthetic_clock {
        println!(
            "loop: synthetic clock, stepped in lockstep with the simulated device \
             (no real-time timing measured)"
        );
    } else {
        println!(
            "loop: SCHED_FIFO {}, memory locked {}, CPU {}",
            f.setup.fifo,
            f.setup.memory_locked,
            f.setup.pinned_cpu.map_or("-".into(), |c| c.to_string())
        );
        println!("wake-up latency: {}", f.report.wake_latency);
        println!("compute time:    {}", f.report.compute);
        println!("overruns: {}", f.report.overruns);
    }
    println!(
        "recorded {} samples and {} events to {} ({} dropped)",
        f.record.samples_written,
        f.record.events_written,
        f.record.path.display(),
        f.dropped
    );
}
