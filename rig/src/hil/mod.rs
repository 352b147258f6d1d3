//! `hisrig hil ride|crosswind`: hardware-in-the-loop co-simulation. The vehicle
//! model runs in the real-time loop; one wheelset's HIS is the prototype on the
//! rig (or the simulated device), fed with the model's strokes through a delay
//! compensator and the safety layer, its measured forces fed back into the model;
//! the other wheelsets use the numerical HIS (substructuring).

pub mod config;
pub mod prediction;
pub mod program;
pub mod quality;
pub mod report;

use std::sync::atomic::Ordering;
use std::sync::Arc;

use hisrig_model::compensation::{CompensationKind, Compensator};
use hisrig_model::vehicle::Vehicle;

pub use config::{HilSection, Mapping};
use program::HilProgram;

use crate::cli::{CliError, HilCliArgs};
use crate::record;
use crate::report::RunLog;
use crate::run_dir;
use crate::session;
use crate::sim::{Scenario, ScenarioFile};
use crate::sweep::task::{RigTask, Shared};
use crate::sweep::RigConfig;

/// Name of the recording's metadata record of a HIL run.
pub const METADATA: &str = "hil";

/// A HIL run's settings as its recording keeps them (the `hil` metadata record).
#[derive(Debug, Clone)]
pub struct HilMeta {
    /// The scenario.
    pub scenario: Scenario,
    /// Its simulated duration in this run (s).
    pub duration_s: f64,
    /// The scenario file's own duration (s).
    pub default_duration_s: f64,
    /// The scenario file's text ("" for the defaults).
    pub scenario_toml: String,
    /// Where it came from.
    pub scenario_source: String,
    /// 1 (leading) to 4.
    pub physical_wheelset: u8,
    /// none, poly or ats.
    pub compensation: String,
    /// The device (`sim`, `can:IFACE`).
    pub device: String,
}

impl HilMeta {
    fn entries(&self) -> Vec<(String, String)> {
        vec![
            ("scenario".into(), self.scenario.name().into()),
            ("duration_s".into(), self.duration_s.to_string()),
            (
                "default_duration_s".into(),
                self.default_duration_s.to_string(),
            ),
            ("scenario_toml".into(), self.scenario_toml.clone()),
            ("scenario_source".into(), self.scenario_source.clone()),
            (
                "physical_wheelset".into(),
                self.physical_wheelset.to_string(),
            ),
            ("compensation".into(), self.compensation.clone()),
            ("device".into(), self.device.clone()),
        ]
    }

    /// Reads the record back from a recording.
    pub fn from_log(log: &RunLog) -> anyhow::Result<HilMeta> {
        let get = |k: &str| {
            log.meta(METADATA, k)
                .ok_or_else(|| anyhow::anyhow!("the recording's hil metadata has no {k}"))
        };
        let num = |k: &str| -> anyhow::Result<f64> {
            get(k)?
                .parse()
                .map_err(|e| anyhow::anyhow!("hil metadata {k}: {e}"))
        };
        let scenario = match get("scenario")? {
            "ride" => Scenario::Ride,
            "crosswind" => Scenario::Crosswind,
            other => anyhow::bail!("hil metadata scenario = {other}: not ride or crosswind"),
        };
        Ok(HilMeta {
            scenario,
            duration_s: num("duration_s")?,
            default_duration_s: num("default_duration_s")?,
            scenario_toml: get("scenario_toml")?.to_string(),
            scenario_source: get("scenario_source")?.to_string(),
            physical_wheelset: num("physical_wheelset")? as u8,
            compensation: get("compensation")?.to_string(),
            device: get("device")?.to_string(),
        })
    }
}

fn compensation_kind(text: &str) -> Result<CompensationKind, CliError> {
    match text.trim().to_ascii_lowercase().as_str() {
        "none" => Ok(CompensationKind::None),
        "poly" => Ok(CompensationKind::Poly),
        "ats" => Ok(CompensationKind::Ats),
        _ => Err(CliError::Usage(format!(
            "--compensation = {text}: must be none, poly or ats"
        ))),
    }
}

fn kind_name(k: CompensationKind) -> &'static str {
    match k {
        CompensationKind::None => "none",
        CompensationKind::Poly => "poly",
        CompensationKind::Ats => "ats",
    }
}

/// The effective rig config: the file (or defaults) with the command line on top.
pub fn effective_config(args: &HilCliArgs) -> Result<RigConfig, CliError> {
    let mut cfg = match &args.config {
        Some(p) => RigConfig::load(p).map_err(|e| CliError::Usage(e.0))?,
        None => RigConfig::default(),
    };
    if let Some(d) = &args.device {
        cfg.rig.device = d.clone();
    }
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
            CliError::Usage(format!("--physical-wheelset: {m}"))
        } else {
            CliError::Usage(m)
        }
    })?;
    Ok(cfg)
}

/// Runs the command.
pub fn command(args: &HilCliArgs) -> Result<(), CliError> {
    let cfg = effective_config(args)?;
    let scenario_toml = match &args.vehicle {
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| CliError::Usage(format!("--vehicle {}: cannot read: {e}", p.display())))?,
        None => String::new(),
    };
    let source = args
        .vehicle
        .as_ref()
        .map_or("defaults".to_string(), |p| p.display().to_string());
    let mut file = ScenarioFile::from_toml_str(&scenario_toml, &source)
        .map_err(|e| CliError::Usage(format!("--vehicle {source}: {e}")))?;
    let scenario = args.scenario;
    let default_duration_s = file.duration_s(scenario);
    if let Some(d) = args.duration_s {
        file.set_duration(scenario, d)
            .map_err(|e| CliError::Usage(format!("--duration-s: {e}")))?;
    }
    let duration_s = file.duration_s(scenario);
    let step_s = file.step_s(scenario);
    let rate_hz = cfg.rig.rate_hz;
    if ((1.0 / rate_hz) - step_s).abs() > 1e-12 {
        return Err(CliError::Usage(format!(
            "rig.rate_hz = {rate_hz}: the model steps once per cycle, so it must be 1 / {}.step_s = {} Hz",
            scenario.name(),
            1.0 / step_s
        )));
    }
    if cfg.rig.device == "sim" && cfg.his != file.his {
        eprintln!(
            "warning: the simulated device's [his] (rig config) differs from the numerical wheelsets' [his] (--vehicle): the comparison with the all-numerical run is not like for like"
        );
    }
    let ws = cfg.hil.wheelset_index();
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path(&format!("hil-{}", scenario.name())));
    run_dir::check_usable(&out).map_err(|e| CliError::Usage(e.to_string()))?;

    // The prediction first: its indices are the comparison, its strokes and forces
    // must fit the rig before anything moves.
    let bar = crate::sim::run::fraction_bar(format!("prediction {}", scenario.name()));
    let (_, extremes) = prediction::predict(&file, scenario, &cfg.hil, None, &mut |f| {
        bar.set_position((f * 1000.0) as u64)
    })
    .map_err(CliError::Failed)?;
    bar.finish_and_clear();
    prediction::check_envelope(&extremes, &cfg.hil, &cfg.safety).map_err(CliError::Usage)?;

    let vehicle = Vehicle::new(&file.vehicle, &prediction::vehicle_config(&file, Some(ws)))
        .map_err(|e| CliError::Failed(e.into()))?;
    let run = prediction::scenario_run(&file, scenario, &vehicle).map_err(CliError::Failed)?;
    let dt = 1.0 / rate_hz;
    let comp = || {
        Compensator::new(&cfg.hil.compensation, dt).map_err(|e| CliError::Usage(format!("hil.{e}")))
    };
    let program = HilProgram::new(vehicle, run, &cfg.hil, [comp()?, comp()?], rate_hz)
        .map_err(CliError::Failed)?;
    let total_s = program.duration_s(rate_hz);

    // The motion is the experiment: a command the envelope would shape stops the run.
    let (supervisor, hpu_poller) = session::supervisor_and_hpu(&cfg)?;
    let supervisor = supervisor.strict_envelope();
    let session::OpenDevice { device, sim_thread } = session::open_device(&cfg)?;
    run_dir::create(&out)?;
    let mcap_path = out.join("run.mcap");
    let meta = HilMeta {
        scenario,
        duration_s,
        default_duration_s,
        scenario_toml,
        scenario_source: source,
        physical_wheelset: cfg.hil.physical_wheelset,
        compensation: kind_name(cfg.hil.compensation.kind).into(),
        device: cfg.rig.device.clone(),
    };
    let (producer, recorder) = session::start_recorder(
        &cfg,
        &out,
        vec![(METADATA.to_string(), meta.entries())],
        true,
    )?;
    let shared = Arc::new(Shared::default());
    session::stop_on_signals(&shared)?;
    let mut task = RigTask::new(
        device,
        supervisor,
        program,
        producer,
        shared.clone(),
        rate_hz,
    );
    if let Some(p) = &hpu_poller {
        task = task.with_hpu(p.shared());
    }
    let approach_s = cfg.hil.approach_s;
    let name = scenario.name();
    let status = move |shared: &Shared| {
        let t = shared.program_us.load(Ordering::Relaxed) as f64 / 1e6 - approach_s;
        let state = record::topics::run_state_name(shared.state.load(Ordering::Relaxed));
        if t < 0.0 {
            format!("{name}: approach ({state})")
        } else {
            format!("{name} {t:.1} s ({state})")
        }
    };
    let (setup, report, task) = session::run_loop(&cfg, task, &shared, total_s, &status)?;
    drop(sim_thread);
    drop(hpu_poller);
    let (producer, program) = task.into_parts();
    let q = *program.quality();
    drop(program);
    let outcome = shared.outcome();
    session::finish_and_print(rate_hz, outcome, &setup, &report, producer, recorder)?;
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
                .filter(|e| e.kind == "fault" || e.kind == "warning")
            {
                println!("{} at {:.3} s: {}", e.kind, e.t_s, e.text);
            }
        }
        Err(e) => eprintln!("warning: the recording cannot be read back: {e}"),
    }
    println!("run folder: {}", out.display());
    session::outcome_result(outcome)
}
