//! `hisrig hil ride|crosswind`: the hardware-in-the-loop co-simulation (the
//! program: `programs::hil`), with the all-numerical prediction checked against
//! the envelope before anything moves, and its report.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args as ClapArgs;
use hisrig_model::compensation::{CompensationKind, Compensator};
use hisrig_model::vehicle::Vehicle;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::record::log::RunLog;
use hisrig_runtime::record::topics;
use hisrig_runtime::record::EventKind;
use hisrig_runtime::session::{Session, SessionOptions};
use hisrig_runtime::synthetic;
use hisrig_runtime::task::Shared;

use crate::exit::{self, CommandError};
use crate::programs::hil::program::HilProgram;
use crate::programs::hil::{kind_name, prediction, report, HilMeta, HilState, METADATA};
use crate::run_dir;
use crate::scenario::{Scenario, ScenarioFile};

/// Arguments of `hisrig hil`; each overrides the rig config.
#[derive(Debug, Clone, ClapArgs)]
pub struct Args {
    /// Which scenario.
    #[arg(value_enum)]
    pub scenario: Scenario,
    /// Rig config (TOML: [rig], [safety], [simdev], [his], [hil]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// Scenario file ([vehicle], [his] of the numerical wheelsets, [ride],
    /// [crosswind], [gust], [aero]; as `hisrig sim --config`) [default: built-in defaults].
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// sim (in-process simulated device), sim:canopen (the simulated CANopen
    /// rig, in-process), hisrig-can:IFACE (e.g. hisrig-can:vcan0; can:IFACE is the
    /// same) or canopen:IFACE (CiA 402 drives described by the config's
    /// [canopen] table) [default: sim].
    #[arg(long, value_name = "sim|sim:canopen|can:IFACE|canopen:IFACE")]
    pub device: Option<String>,
    /// The wheelset on the rig, 1 (leading) to 4 [default: 1].
    #[arg(long, value_name = "1..4")]
    pub physical_wheelset: Option<u8>,
    /// Delay compensation [default: ats].
    #[arg(long, value_name = "none|poly|ats")]
    pub compensation: Option<String>,
    /// Simulated (and real) time of the scenario, a shorter window for quick checks
    /// (s) [default: the scenario file's, 300 for ride, 20 for crosswind].
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Loop rate (Hz) [default: 1000; the model steps once per cycle].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Run folder to create (must not exist or be empty) [default: runs/hil-<scenario>-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Step the loop, the vehicle model and the built-in simulated device together
    /// on a synthetic clock, as fast as the CPU goes, as `hisrig sweep
    /// --synthetic-clock`: the same program, compensation and safety layer, with
    /// results that do not depend on how loaded the machine is; no timing measured.
    /// Only with the device `sim` and no HPU.
    #[arg(long)]
    pub synthetic_clock: bool,
}

fn compensation_kind(text: &str) -> Result<CompensationKind, CommandError> {
    match text.trim().to_ascii_lowercase().as_str() {
        "none" => Ok(CompensationKind::None),
        "poly" => Ok(CompensationKind::Poly),
        "ats" => Ok(CompensationKind::Ats),
        _ => Err(CommandError::Usage(format!(
            "--compensation = {text}: must be none, poly or ats"
        ))),
    }
}

/// The effective rig config: the file (or defaults) with the command line on top.
pub fn effective_config(args: &Args) -> Result<RigConfig, CommandError> {
    let mut cfg = super::rig_config(args.config.as_deref(), args.device.as_deref())?;
    if let Some(w) = args.physical_wheelset {
        cfg.hil.physical_wheelset = w;
    }
    if let Some(c) = &args.compensation {
        cfg.hil.compensation.kind = compensation_kind(c)?;
    }
    if let Some(r) = args.rate_hz {
        cfg.rig.rate_hz = r;
    }
    cfg.validate().map_err(|e| {
        // Name the flag when it was the command line's value.
        let m = e.0;
        if m.starts_with("hil.physical_wheelset") {
            CommandError::Usage(format!("--physical-wheelset: {m}"))
        } else {
            CommandError::Usage(m)
        }
    })?;
    Ok(cfg)
}

/// Runs the command.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let cfg = effective_config(args)?;
    let scenario_toml = match &args.vehicle {
        Some(p) => std::fs::read_to_string(p).map_err(|e| {
            CommandError::Usage(format!("--vehicle {}: cannot read: {e}", p.display()))
        })?,
        None => String::new(),
    };
    let source = args
        .vehicle
        .as_ref()
        .map_or("defaults".to_string(), |p| p.display().to_string());
    let mut file = ScenarioFile::from_toml_str(&scenario_toml, &source)
        .map_err(|e| CommandError::Usage(format!("--vehicle {source}: {e}")))?;
    let scenario = args.scenario;
    let default_duration_s = file.duration_s(scenario);
    if let Some(d) = args.duration_s {
        file.set_duration(scenario, d)
            .map_err(|e| CommandError::Usage(format!("--duration-s: {e}")))?;
    }
    let duration_s = file.duration_s(scenario);
    let step_s = file.step_s(scenario);
    let rate_hz = cfg.rig.rate_hz;
    if ((1.0 / rate_hz) - step_s).abs() > 1e-12 {
        return Err(CommandError::Usage(format!(
            "rig.rate_hz = {rate_hz}: the model steps once per cycle, so it must be 1 / {}.step_s = {} Hz",
            scenario.name(),
            1.0 / step_s
        )));
    }
    if cfg.rig.device.is_sim() && cfg.his != file.his {
        eprintln!(
            "warning: the simulated device's [his] (rig config) differs from the numerical wheelsets' [his] (--vehicle): the comparison with the all-numerical run is not like for like"
        );
    }
    let ws = cfg.hil.wheelset_index();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path(&format!("hil-{}", scenario.name())));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;

    // The prediction first: its indices are the comparison, its strokes and forces
    // must fit the rig before anything moves.
    let bar = crate::scenario::run::fraction_bar(format!("prediction {}", scenario.name()));
    let (_, extremes) = prediction::predict(&file, scenario, &cfg.hil, None, &mut |f| {
        bar.set_position((f * 1000.0) as u64)
    })
    .map_err(CommandError::Failed)?;
    bar.finish_and_clear();
    prediction::check_envelope(&extremes, &cfg.hil, &cfg.safety).map_err(CommandError::Usage)?;

    let vehicle = Vehicle::new(&file.vehicle, &prediction::vehicle_config(&file, Some(ws)))
        .map_err(|e| CommandError::Failed(e.into()))?;
    let run = prediction::scenario_run(&file, scenario, &vehicle).map_err(CommandError::Failed)?;
    let dt = 1.0 / rate_hz;
    let comp = || {
        Compensator::new(&cfg.hil.compensation, dt)
            .map_err(|e| CommandError::Usage(format!("hil.{e}")))
    };
    let program = HilProgram::new(vehicle, run, &cfg.hil, [comp()?, comp()?], rate_hz)
        .map_err(CommandError::Failed)?;
    let total_s = program.duration_s(rate_hz);

    // The motion is the experiment: a command the envelope would shape stops the run.
    let meta = HilMeta {
        scenario,
        duration_s,
        default_duration_s,
        scenario_toml,
        scenario_source: source,
        physical_wheelset: cfg.hil.physical_wheelset,
        compensation: kind_name(cfg.hil.compensation.kind).into(),
        device: cfg.rig.device.to_string(),
    };
    let opts = SessionOptions {
        metadata: vec![(METADATA.to_string(), meta.entries())],
        strict_envelope: true,
    };
    let mcap_path = out.join("run.mcap");
    let session = if args.synthetic_clock {
        None
    } else {
        Some(Session::<HilState>::open(&cfg, &out, opts.clone())?)
    };
    let approach_s = cfg.hil.approach_s;
    let name = scenario.name();
    let status = move |shared: &Shared| {
        let t = shared.program_us.load(Ordering::Relaxed) as f64 / 1e6 - approach_s;
        let state = topics::run_state_name(shared.state.load(Ordering::Relaxed));
        if t < 0.0 {
            format!("{name}: approach ({state})")
        } else {
            format!("{name} {t:.1} s ({state})")
        }
    };
    let finished = match session {
        Some(session) => session.run(program, total_s, &status)?,
        None => synthetic::run(&cfg, &out, opts, program, total_s, &status)?,
    };
    let q = *finished.program.quality();
    let outcome = finished.outcome;
    super::print_run(rate_hz, &finished);
    drop(finished);
    println!(
        "loop tracking: RMS error {:.4} of the desired RMS over {} cycles; energy added {:.3} J, absorbed {:.3} J",
        q.rms_error_ratio(),
        q.cycles(),
        q.energy_added_j(),
        q.energy_absorbed_j()
    );
    match RunLog::read(&mcap_path) {
        Ok(log) => {
            match report::write(&mcap_path, &log, &out) {
                Ok(r) => {
                    report::print(&r);
                    println!("report: {}", out.join("report.md").display());
                }
                Err(e) => eprintln!(
                    "warning: no report written ({e:#}); retry with `hisrig report {}`",
                    mcap_path.display()
                ),
            }
            for e in log
                .events
                .iter()
                .filter(|e| e.kind == EventKind::Fault || e.kind == EventKind::Warning)
            {
                println!("{} at {:.3} s: {}", e.kind, e.t_s, e.text);
            }
        }
        Err(e) => eprintln!("warning: the recording cannot be read back: {e}"),
    }
    println!("run folder: {}", out.display());
    exit::outcome_result(outcome)
}
