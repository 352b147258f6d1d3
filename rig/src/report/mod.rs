//! `hisrig report RUN.mcap`: the characterisation of a recorded rig run from the
//! measured signals, next to the HIS model's prediction for the same motion, with
//! the loop-timing summary and the safety events.

pub mod analysis;
mod figures;
mod files;
pub mod fv;
pub mod multisine;
pub mod sensors;
pub mod timing;

use std::path::{Path, PathBuf};

use hisrig_model::his::HisParams;
use hisrig_runtime::config::{RigConfig, TestKind};
pub use hisrig_runtime::record::log::RunLog;
use hisrig_runtime::record::EventKind;
use hisrig_runtime::synthetic;

use crate::programs::sweep::Program;
pub use analysis::Characterisation;
pub use timing::TimingSummary;

/// Everything the report says about one run.
#[derive(Debug, Clone)]
pub struct Report {
    /// The recording it was made from.
    pub source: PathBuf,
    /// The recording, read back.
    pub log: RunLog,
    /// Measured and predicted characterisation.
    pub characterisation: Characterisation,
    /// The program's tests in order: name and kind (one for a sweep without a plan).
    pub tests: Vec<(String, TestKind)>,
    /// The multisine parts of the program, analysed (empty without one).
    pub multisine: Vec<multisine::MultisineResult>,
    /// Loop timing and communication counters.
    pub timing: TimingSummary,
    /// How the run ended (from its last event).
    pub outcome: String,
    /// What the report could not do, and why.
    pub notes: Vec<String>,
}

/// Reads `mcap` and analyses it (nothing is written).
pub fn analyse(mcap: &Path) -> anyhow::Result<Report> {
    analyse_log(mcap, RunLog::read(mcap)?)
}

/// Analyses the recording `mcap`, read back as `log`.
pub fn analyse_log(mcap: &Path, log: RunLog) -> anyhow::Result<Report> {
    let mut notes = Vec::new();
    let config = log.meta("config", "toml").map(RigConfig::from_toml_str);
    let cfg = match config {
        Some(Ok(c)) => Some(c),
        Some(Err(e)) => {
            notes.push(format!(
                "the recorded rig config does not load ({e}): no characterisation"
            ));
            None
        }
        None => {
            notes.push("no rig config in the recording's metadata: no characterisation".into());
            None
        }
    };
    let mut characterisation = Characterisation::default();
    let mut multisine = Vec::new();
    let mut tests = Vec::new();
    if let Some(cfg) = cfg {
        let params = match log.meta("his", "toml").map(HisParams::from_toml_str) {
            Some(Ok(p)) => p,
            Some(Err(e)) => {
                notes.push(format!(
                    "the recorded HIS parameters do not load ({e}); the model uses the config's [his]"
                ));
                cfg.his
            }
            None => cfg.his,
        };
        match Program::from_section(&cfg.sweep) {
            Ok(program) => {
                for (tag, _) in program.tags.iter().zip(&program.parts) {
                    if !tests.iter().any(|(t, _)| t == &tag.test) {
                        tests.push((tag.test.clone(), tag.kind));
                    }
                }
                // Validated with the config; a refusal here would be a bug, said.
                let analysed =
                    cfg.sensors
                        .responses()
                        .map_err(|e| e.to_string())
                        .and_then(|sensors| {
                            notes.extend(sensors::mismatch_note(&cfg, &sensors));
                            analysis::analyse_with(
                                &program,
                                &params,
                                &log.rows,
                                cfg.rig.rate_hz,
                                &sensors,
                            )
                        });
                match analysed {
                    Ok(c) => characterisation = c,
                    Err(e) => notes.push(format!("no model prediction: {e}")),
                }
                multisine =
                    multisine::analyse(&program, &log.rows, &characterisation, cfg.rig.rate_hz);
            }
            Err(e) => notes.push(format!("the recorded program does not build ({e})")),
        }
    }
    if let Some(d) = &log.damaged {
        notes.push(format!(
            "the recording is cut short or damaged; read up to: {d}"
        ));
    }
    if log.meta(synthetic::CLOCK_RECORD, "kind") == Some("synthetic") {
        notes.push(
            "recorded on the synthetic clock (`hisrig sweep --synthetic-clock`): the loop and \
             the simulated device were stepped in lockstep, so its loop timing is not a \
             real-time measurement"
                .into(),
        );
    }
    let timing = timing::summarise(&log.rows);
    let outcome = log
        .events
        .iter()
        .rev()
        .find_map(|e| e.text.as_str().strip_prefix("run ended: "))
        .map_or_else(
            || "unknown: no end-of-run event (the run was killed, or is not a sweep)".to_string(),
            str::to_string,
        );
    Ok(Report {
        source: mcap.to_path_buf(),
        log,
        characterisation,
        tests,
        multisine,
        timing,
        outcome,
        notes,
    })
}

/// Analyses `mcap` and writes the report files into `out` (created if needed):
/// `summary.csv`, `events.csv`, `report.md`, `hysteresis.png`,
/// `dynamic_stiffness.png`, `timing.png` (and, with a multisine, `multisine.csv`
/// and `multisine.png`; with several amplitudes, `amplitude_dependence.png`; with
/// a force-velocity test, `fv.csv`, `force_velocity.png` and `fv_loops.png`).
pub fn write(mcap: &Path, out: &Path) -> anyhow::Result<Report> {
    write_log(mcap, RunLog::read(mcap)?, out)
}

/// [`write`] for a recording already read back.
pub fn write_log(mcap: &Path, log: RunLog, out: &Path) -> anyhow::Result<Report> {
    let report = analyse_log(mcap, log)?;
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", out.display()))?;
    files::write_all(out, &report)?;
    figures::write_all(out, &report.log, &report.characterisation)?;
    fv::write_figures(out, &report.log, &report.characterisation)?;
    multisine::write_figure(out, &report)?;
    Ok(report)
}

/// Prints the short form: the left cylinder's figures, timing and events.
pub fn print_summary(r: &Report) {
    print_characterisation(r);
    let t = &r.timing;
    println!(
        "timing: wake-up p50 {:.1} / p99 {:.1} / p99.9 {:.1} / max {:.1} us; compute p99 {:.1} us; {} overruns",
        t.wake_latency.p50_s * 1e6,
        t.wake_latency.p99_s * 1e6,
        t.wake_latency.p999_s * 1e6,
        t.wake_latency.max_s * 1e6,
        t.compute.p99_s * 1e6,
        t.overruns
    );
    print_events(r);
}

/// Prints the left cylinder's corrected figures (sensor dynamics undone), the raw
/// ones in brackets and the model's in square brackets.
pub fn print_characterisation(r: &Report) {
    let stiffness = r.characterisation.cycles.iter().any(|c| c.fv.is_none());
    if stiffness || !r.characterisation.missing.is_empty() {
        print_stiffness(r);
    }
    multisine::print(r);
    fv::print(r);
}

/// The stiffness rows of [`print_characterisation`].
fn print_stiffness(r: &Report) {
    println!(
        "{:<6} {:>8} {:>10} {:>27} {:>27} {:>21}",
        "motion",
        "freq_hz",
        "peak_kN",
        "K'_kN/mm corr (raw) [model]",
        "K''_kN/mm corr (raw) [model]",
        "loss_deg corr (raw) [model]"
    );
    for c in r.characterisation.cycles.iter().filter(|c| c.fv.is_none()) {
        let (Ok(m), k, p) = (&c.measured[0], &c.corrected[0], &c.model[0]) else {
            println!(
                "{:<6} {:>8.3}   (not characterised)",
                c.motion.name(),
                c.freq_hz
            );
            continue;
        };
        type Pick = fn(&hisrig_model::characterise::CycleCharacteristics) -> f64;
        let of = |x: &Result<hisrig_model::characterise::CycleCharacteristics, String>, f: Pick| {
            x.as_ref().map_or(f64::NAN, f)
        };
        println!(
            "{:<6} {:>8.3} {:>10.3} {:>8.4} ({:>7.4}) [{:>6.4}] {:>8.4} ({:>7.4}) [{:>6.4}] {:>6.1} ({:>5.1}) [{:>5.1}]",
            c.motion.name(),
            c.freq_hz,
            m.peak_force_n / 1e3,
            of(k, |x| x.k_storage_n_per_m / 1e6),
            m.k_storage_n_per_m / 1e6,
            of(p, |x| x.k_storage_n_per_m / 1e6),
            of(k, |x| x.k_loss_n_per_m / 1e6),
            m.k_loss_n_per_m / 1e6,
            of(p, |x| x.k_loss_n_per_m / 1e6),
            of(k, |x| x.loss_angle_deg),
            m.loss_angle_deg,
            of(p, |x| x.loss_angle_deg),
        );
    }
    for m in &r.characterisation.missing {
        println!("{:<6} {:>8.3}   {}", m.motion.name(), m.freq_hz, m.reason);
    }
}

/// Prints the event count, the faults and the report's notes.
pub fn print_events(r: &Report) {
    for e in r.log.events.iter().filter(|e| e.kind == EventKind::Fault) {
        println!("fault at {:.3} s: {}", e.t_s, e.text);
    }
    let faults = r
        .log
        .events
        .iter()
        .filter(|e| e.kind == EventKind::Fault || e.kind == EventKind::SafeStop)
        .count();
    println!(
        "events: {} recorded, {} faults or safe stops; outcome: {}",
        r.log.events.len(),
        faults,
        r.outcome
    );
    for n in &r.notes {
        println!("note: {n}");
    }
}
