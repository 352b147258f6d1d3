//! The run folder's data files: time series, summary, and what the run used.

use std::path::Path;

use anyhow::Context;
use serde::Serialize;

use super::{SweepPlan, SweepResult};

#[derive(Serialize)]
struct TimeseriesRow {
    motion: &'static str,
    freq_hz: f64,
    t_s: f64,
    z_l_m: f64,
    z_r_m: f64,
    f_l_n: f64,
    f_r_n: f64,
    p_ul_pa: f64,
    p_ll_pa: f64,
    p_ur_pa: f64,
    p_lr_pa: f64,
    p_g1_pa: f64,
    p_g2_pa: f64,
}

#[derive(Serialize)]
struct SummaryRow {
    motion: &'static str,
    freq_hz: f64,
    amplitude_m: f64,
    peak_force_n: f64,
    k_storage_n_per_m: f64,
    k_loss_n_per_m: f64,
    loss_angle_deg: f64,
    energy_per_cycle_j: f64,
}

/// Writes `timeseries.csv`, `summary.csv`, `params.toml` and `run.toml` into `dir`.
pub fn write_all(dir: &Path, plan: &SweepPlan, result: &SweepResult) -> anyhow::Result<()> {
    write_timeseries(&dir.join("timeseries.csv"), result)?;
    write_summary(&dir.join("summary.csv"), result)?;
    let params = dir.join("params.toml");
    std::fs::write(&params, plan.params.to_toml_string())
        .with_context(|| format!("cannot write {}", params.display()))?;
    let run = dir.join("run.toml");
    std::fs::write(&run, run_record(plan, result))
        .with_context(|| format!("cannot write {}", run.display()))?;
    Ok(())
}

/// Every sample; time restarts at 0 for each motion and frequency.
fn write_timeseries(path: &Path, result: &SweepResult) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for record in &result.records {
        let motion = record.signal.motion().name();
        for s in &record.samples {
            let p = s.output.pressures;
            w.serialize(TimeseriesRow {
                motion,
                freq_hz: s.input.freq_hz,
                t_s: s.input.segment_t_s,
                z_l_m: s.input.strokes.z_l_m,
                z_r_m: s.input.strokes.z_r_m,
                f_l_n: s.output.f_l_n,
                f_r_n: s.output.f_r_n,
                p_ul_pa: p.ul_pa,
                p_ll_pa: p.ll_pa,
                p_ur_pa: p.ur_pa,
                p_lr_pa: p.lr_pa,
                p_g1_pa: p.g1_pa,
                p_g2_pa: p.g2_pa,
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn write_summary(path: &Path, result: &SweepResult) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for c in &result.cycles {
        let l = &c.left;
        w.serialize(SummaryRow {
            motion: c.motion.name(),
            freq_hz: c.freq_hz,
            amplitude_m: l.amplitude_m,
            peak_force_n: l.peak_force_n,
            k_storage_n_per_m: l.k_storage_n_per_m,
            k_loss_n_per_m: l.k_loss_n_per_m,
            loss_angle_deg: l.loss_angle_deg,
            energy_per_cycle_j: l.energy_per_cycle_j,
        })
        .with_context(|| format!("cannot write {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// What was run, with which version and signals, and which limits were reached.
fn run_record(plan: &SweepPlan, result: &SweepResult) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# hisrig model sweep: what this run folder holds and how it was made"
    );
    let _ = writeln!(s, "hisrig_version = \"{}\"", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "finished = \"{}\"", chrono::Local::now().to_rfc3339());
    let _ = writeln!(
        s,
        "params = \"{}\"",
        plan.params_source.replace('\\', "/").replace('"', "'")
    );
    let _ = writeln!(s, "rate_hz = {}", plan.rate_hz);
    let _ = writeln!(s, "force_convention = \"summary and plots use the force applied to the unit, -F_L; timeseries has rod forces\"");
    for sig in &plan.signals {
        let freqs: Vec<String> = sig
            .segments()
            .iter()
            .map(|g| g.freq_hz.to_string())
            .collect();
        let _ = writeln!(s, "\n[[motion]]");
        let _ = writeln!(s, "motion = \"{}\"", sig.motion());
        let _ = writeln!(s, "amplitude_m = {}", sig.amplitude_m());
        let _ = writeln!(s, "freqs_hz = [{}]", freqs.join(", "));
        let _ = writeln!(s, "cycles = {}", sig.cycles());
        let _ = writeln!(s, "fade_cycles = {}", sig.fade_cycles());
    }
    for c in result.cycles.iter().filter(|c| !c.limit_counts.is_empty()) {
        let _ = writeln!(s, "\n[[limit]]");
        let _ = writeln!(s, "motion = \"{}\"\nfreq_hz = {}", c.motion, c.freq_hz);
        for (name, count) in &c.limit_counts {
            let _ = writeln!(s, "\"{name}\" = {count}");
        }
    }
    s
}
