//! `hisrig sweep`: the product's main job, a roll/heave characterisation of an HIS
//! prototype on the rig or on the simulated device, through the real-time loop and
//! the safety layer, recorded to MCAP.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args as ClapArgs;
use hisrig_drivers::hpu::HpuSnapshot;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::record::topics;
use hisrig_runtime::session::{Session, SessionOptions};
use hisrig_runtime::synthetic;
use hisrig_runtime::task::Shared;

use crate::exit::{self, CommandError};
use crate::programs::sweep::{Program, SweepProgram};
use crate::report;
use crate::run_dir;

/// Arguments of `hisrig sweep`; each overrides the rig config.
#[derive(Debug, Clone, ClapArgs)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Rig config (TOML: [rig], [sweep], [safety], [simdev], [his]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// sim (in-process simulated device), sim:canopen (the simulated CANopen
    /// rig, in-process), hisrig-can:IFACE (e.g. hisrig-can:vcan0; can:IFACE is the
    /// same) or canopen:IFACE (CiA 402 drives described by the config's
    /// [canopen] table).
    #[arg(long, value_name = "sim|sim:canopen|can:IFACE|canopen:IFACE")]
    pub device: Option<String>,
    /// roll, heave or both [default: both].
    #[arg(long, value_name = "roll|heave|both")]
    pub motion: Option<String>,
    /// Stroke amplitude (mm, peak) [default: 2].
    #[arg(long, value_name = "MM")]
    pub amplitude_mm: Option<f64>,
    /// Stepped-sine frequencies, comma-separated (Hz) [default: 0.5,1,2,4,8].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with_all = ["chirp", "multisine"]
    )]
    pub freqs: Option<Vec<f64>>,
    /// A logarithmic chirp instead: F0:F1:DURATION (Hz, Hz, s).
    #[arg(long, value_name = "F0:F1:DURATION", conflicts_with = "multisine")]
    pub chirp: Option<String>,
    /// A multisine instead: N log-spaced lines from F0 to F1 (Hz) on the bins of
    /// a period, low-crest-factor (Schroeder) phases, DURATION (s) of whole
    /// periods (the first is discarded as the transient), faded in and out; the
    /// report gives K', K'' and the loss angle at every line in multisine.csv.
    /// E.g. 0.5:8:8:10.
    #[arg(long, value_name = "F0:F1:N:DURATION")]
    pub multisine: Option<String>,
    /// RMS stroke of the multisine, all lines together (mm) [default: 2].
    #[arg(long, value_name = "MM")]
    pub multisine_rms_mm: Option<f64>,
    /// Full-amplitude cycles per frequency [default: 5].
    #[arg(long, value_name = "N")]
    pub cycles: Option<u32>,
    /// Loop rate (Hz) [default: 1000].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Run folder to create (must not exist or be empty) [default: runs/sweep-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Step the loop and the built-in simulated device together on a synthetic
    /// clock, as fast as the CPU goes, instead of in real time: the same program,
    /// safety layer, recording and report, with results that do not depend on how
    /// loaded the machine is. For checking a test plan or the analysis; no timing
    /// is measured. Only with the device `sim` and no HPU.
    #[arg(long)]
    pub synthetic_clock: bool,
}

/// The effective config: the file (or defaults) with the command line on top.
pub fn effective_config(args: &Args) -> Result<RigConfig, CommandError> {
    let mut cfg = super::rig_config(args.config.as_deref(), args.device.as_deref())?;
    if let Some(m) = &args.motion {
        cfg.sweep.motion = m.clone();
    }
    if let Some(a) = args.amplitude_mm {
        cfg.sweep.amplitude_mm = a;
    }
    if let Some(f) = &args.freqs {
        cfg.sweep.freqs_hz = f.clone();
        cfg.sweep.chirp = None;
        cfg.sweep.multisine = None;
    }
    if let Some(c) = &args.chirp {
        cfg.sweep.chirp = Some(c.clone());
        cfg.sweep.multisine = None;
    }
    if let Some(m) = &args.multisine {
        cfg.sweep.multisine = Some(m.clone());
        cfg.sweep.chirp = None;
    }
    if let Some(r) = args.multisine_rms_mm {
        cfg.sweep.multisine_rms_mm = r;
    }
    if let Some(n) = args.cycles {
        cfg.sweep.cycles = n;
    }
    if let Some(r) = args.rate_hz {
        cfg.rig.rate_hz = r;
    }
    cfg.validate().map_err(|e| CommandError::Usage(e.0))?;
    // The sweep's own: other commands read the same config and leave [sweep] alone.
    cfg.sweep
        .check_frequency_bounds(cfg.rig.rate_hz)
        .map_err(|e| CommandError::Usage(e.0))?;
    Ok(cfg)
}

/// Checks the program against the safety envelope before anything moves.
fn check_program(cfg: &RigConfig, program: &Program) -> Result<(), CommandError> {
    let (z, v, a) = program.extremes(cfg.rig.rate_hz);
    for (side, l) in [("left", &cfg.safety.left), ("right", &cfg.safety.right)] {
        let checks = [
            ("stroke_m", z, l.stroke_m, "m"),
            ("velocity_m_s", v, l.velocity_m_s, "m/s"),
            ("acceleration_m_s2", a, l.acceleration_m_s2, "m/s^2"),
        ];
        for (key, need, limit, unit) in checks {
            if need > limit {
                return Err(CommandError::Usage(format!(
                    "the sweep needs {need:.4} {unit} but safety.{side}.{key} = {limit}: lower sweep.amplitude_mm \
                     (sweep.multisine_rms_mm for a multisine) or the highest frequency, or raise the limit (nothing moved)"
                )));
            }
        }
    }
    Ok(())
}

/// Runs the command.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let cfg = effective_config(args)?;
    let program = Program::from_section(&cfg.sweep).map_err(|e| CommandError::Usage(e.0))?;
    check_program(&cfg, &program)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("sweep"));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;
    let rate_hz = cfg.rig.rate_hz;
    let mcap_path = out.join("run.mcap");
    let duration_s = program.duration_s();
    let program = SweepProgram::new(program, rate_hz);
    let display = program.display();
    let session = if args.synthetic_clock {
        None
    } else {
        Some(Session::<()>::open(&cfg, &out, SessionOptions::default())?)
    };
    let hpu = session.as_ref().and_then(Session::hpu_shared);
    let status = move |shared: &Shared| {
        let motion = topics::motion_name(display.motion.load(Ordering::Relaxed));
        let freq = f64::from_bits(display.freq_bits.load(Ordering::Relaxed));
        let state = shared.state.load(Ordering::Relaxed);
        // The display thread reads the same hand-over as the loop (it never blocks it).
        let hpu = hpu
            .as_ref()
            .and_then(|h| h.read())
            .map_or(String::new(), |h| {
                format!(", HPU {:.1} MPa", h.status.supply_pressure_pa / 1e6)
            });
        format!(
            "{motion} {freq} Hz ({}{hpu})",
            topics::run_state_name(state)
        )
    };
    let finished = match session {
        Some(session) => session.run(program, duration_s, &status)?,
        None => synthetic::run(
            &cfg,
            &out,
            SessionOptions::default(),
            program,
            duration_s,
            &status,
        )?,
    };
    if let Some(h) = &finished.hpu {
        print_hpu(&cfg, h.as_ref());
    }
    super::print_run(rate_hz, &finished);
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
    exit::outcome_result(finished.outcome)
}

/// Prints the HPU poller's last word.
fn print_hpu(cfg: &RigConfig, last: Option<&HpuSnapshot>) {
    match last {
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
