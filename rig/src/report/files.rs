//! The report's data files: `summary.csv`, `events.csv` and the readable `report.md`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use hisrig_model::characterise::CycleCharacteristics;
use hisrig_runtime::config::TestKind;
use serde::Serialize;

use super::analysis::{Analysed, CYLINDERS};
use super::Report;

#[derive(Serialize)]
struct SummaryRow {
    test: String,
    kind: &'static str,
    motion: &'static str,
    freq_hz: f64,
    cylinder: &'static str,
    nominal_amplitude_m: f64,
    amplitude_m: f64,
    peak_force_n: f64,
    k_storage_n_per_m: f64,
    k_loss_n_per_m: f64,
    loss_angle_deg: f64,
    energy_per_cycle_j: f64,
    corrected_amplitude_m: f64,
    corrected_peak_force_n: f64,
    corrected_k_storage_n_per_m: f64,
    corrected_k_loss_n_per_m: f64,
    corrected_loss_angle_deg: f64,
    corrected_energy_per_cycle_j: f64,
    model_peak_force_n: f64,
    model_k_storage_n_per_m: f64,
    model_k_loss_n_per_m: f64,
    model_loss_angle_deg: f64,
    model_energy_per_cycle_j: f64,
    note: String,
}

/// Writes `summary.csv`, `events.csv` and `report.md` into `dir`.
pub fn write_all(dir: &Path, r: &Report) -> anyhow::Result<()> {
    write_summary(&dir.join("summary.csv"), r)?;
    write_events(&dir.join("events.csv"), r)?;
    super::fv::write_csv(dir, r)?;
    super::multisine::write_csv(dir, r)?;
    let md = dir.join("report.md");
    std::fs::write(&md, markdown(r)).with_context(|| format!("cannot write {}", md.display()))?;
    Ok(())
}

fn write_summary(path: &Path, r: &Report) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for c in &r.characterisation.cycles {
        for (side, cylinder) in CYLINDERS.iter().enumerate() {
            let (m, m_err) = split(&c.measured[side]);
            let (k, _) = split(&c.corrected[side]);
            let (p, p_err) = split(&c.model[side]);
            // The corrected figures fail exactly when the raw ones do: one note.
            let note = [
                m_err.map(|e| format!("measured: {e}")),
                p_err.map(|e| format!("model: {e}")),
            ]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
            w.serialize(SummaryRow {
                test: c.test.clone(),
                kind: c.kind.name(),
                motion: c.motion.name(),
                freq_hz: c.freq_hz,
                cylinder,
                nominal_amplitude_m: c.nominal_amplitude_m,
                amplitude_m: m.amplitude_m,
                peak_force_n: m.peak_force_n,
                k_storage_n_per_m: m.k_storage_n_per_m,
                k_loss_n_per_m: m.k_loss_n_per_m,
                loss_angle_deg: m.loss_angle_deg,
                energy_per_cycle_j: m.energy_per_cycle_j,
                corrected_amplitude_m: k.amplitude_m,
                corrected_peak_force_n: k.peak_force_n,
                corrected_k_storage_n_per_m: k.k_storage_n_per_m,
                corrected_k_loss_n_per_m: k.k_loss_n_per_m,
                corrected_loss_angle_deg: k.loss_angle_deg,
                corrected_energy_per_cycle_j: k.energy_per_cycle_j,
                model_peak_force_n: p.peak_force_n,
                model_k_storage_n_per_m: p.k_storage_n_per_m,
                model_k_loss_n_per_m: p.k_loss_n_per_m,
                model_loss_angle_deg: p.loss_angle_deg,
                model_energy_per_cycle_j: p.energy_per_cycle_j,
                note,
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn split(r: &Result<CycleCharacteristics, String>) -> (CycleCharacteristics, Option<&str>) {
    match r {
        Ok(c) => (*c, None),
        Err(e) => (CycleCharacteristics::NAN, Some(e.as_str())),
    }
}

fn write_events(path: &Path, r: &Report) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    w.write_record(["t_s", "cycle", "kind", "text"])
        .with_context(|| format!("cannot write {}", path.display()))?;
    for e in &r.log.events {
        w.write_record([
            format!("{:.6}", e.t_s),
            e.cycle.to_string(),
            e.kind.name().to_string(),
            e.text.as_str().to_string(),
        ])
        .with_context(|| format!("cannot write {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The program's tests in order (or, without a program, those of the analysed
/// cycles).
fn test_order(r: &Report) -> Vec<(String, TestKind)> {
    let mut out: Vec<(String, TestKind)> = r.tests.clone();
    for c in &r.characterisation.cycles {
        if !out.iter().any(|(t, _)| t == &c.test) {
            out.push((c.test.clone(), c.kind));
        }
    }
    out
}

/// The stiffness table of some analysed cycles (all rows, both cylinders).
fn stiffness_table(s: &mut String, cycles: &[&Analysed]) {
    let _ = writeln!(
        s,
        "| motion | freq Hz | cylinder | amplitude mm | peak kN | K' kN/mm corrected (raw) [model] | K'' kN/mm corrected (raw) [model] | loss angle deg corrected (raw) [model] |"
    );
    let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|---:|");
    for c in cycles {
        for (side, cylinder) in CYLINDERS.iter().enumerate() {
            let (m, _) = split(&c.measured[side]);
            let (k, _) = split(&c.corrected[side]);
            let (p, _) = split(&c.model[side]);
            let _ = writeln!(
                s,
                "| {} | {:.3} | {} | {:.3} | {:.2} | {:.3} ({:.3}) [{:.3}] | {:.3} ({:.3}) [{:.3}] | {:.1} ({:.1}) [{:.1}] |",
                c.motion,
                c.freq_hz,
                cylinder,
                k.amplitude_m * 1e3,
                k.peak_force_n / 1e3,
                k.k_storage_n_per_m / 1e6,
                m.k_storage_n_per_m / 1e6,
                p.k_storage_n_per_m / 1e6,
                k.k_loss_n_per_m / 1e6,
                m.k_loss_n_per_m / 1e6,
                p.k_loss_n_per_m / 1e6,
                k.loss_angle_deg,
                m.loss_angle_deg,
                p.loss_angle_deg
            );
        }
    }
}

fn us(s: f64) -> String {
    format!("{:.1}", s * 1e6)
}

/// The report as Markdown: what was run, the characterisation, timing and events.
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    let log = &r.log;
    let meta = |rec: &str, key: &str| log.meta(rec, key).unwrap_or("?").to_string();
    let _ = writeln!(s, "# hisrig run report\n");
    let _ = writeln!(s, "- recording: `{}`", r.source.display());
    let _ = writeln!(s, "- command: `{}`", meta("hisrig", "command"));
    let _ = writeln!(
        s,
        "- hisrig {} on host `{}`",
        meta("hisrig", "version"),
        meta("hisrig", "host")
    );
    let _ = writeln!(s, "- outcome: {}", r.outcome);
    if let Some(d) = &log.damaged {
        let _ = writeln!(
            s,
            "- **the recording is damaged or cut short** (read up to it): {d}"
        );
    }
    let _ = writeln!(
        s,
        "\n## Characterisation\n\nFrom the measured positions and forces (applied force = minus the \
         rod force the load cell reads) at the times they were measured on the device, first \
         harmonic over the last full-amplitude cycle of each frequency (for a chirp, one cycle \
         around each analysis frequency). **Corrected** figures have the sensors' known dynamics \
         (`[sensors]`) undone; raw ones are as read. The model columns are the numerical HIS model \
         driven by the same measured positions. All rows, both cylinders, raw and corrected: \
         `summary.csv`; loops: `hysteresis.png`; against frequency: `dynamic_stiffness.png`.\n"
    );
    let tests = test_order(r);
    for (test, kind) in &tests {
        let cycles: Vec<&Analysed> = r
            .characterisation
            .cycles
            .iter()
            .filter(|c| &c.test == test)
            .collect();
        if tests.len() > 1 {
            let _ = writeln!(s, "\n### Test \"{test}\" ({})\n", kind.name());
        }
        match kind {
            TestKind::Rest(d) => {
                let _ = writeln!(s, "at rest at zero stroke for {d} s");
                continue;
            }
            TestKind::Multisine => {
                let _ = writeln!(s, "a multisine: see the Multisine section below");
                continue;
            }
            _ if cycles.is_empty() => {
                let _ = writeln!(s, "no cycle analysed (see the missing cycles below)");
                continue;
            }
            _ => {}
        }
        stiffness_table(&mut s, &cycles);
        s.push_str(&super::fv::markdown(&cycles));
    }
    s.push_str(&super::sensors::markdown(
        r.characterisation.sensors.as_ref(),
        &r.characterisation.time_source,
    ));
    for m in &r.characterisation.missing {
        let _ = writeln!(
            s,
            "\n- test \"{}\": {} {:.3} Hz: {}",
            m.test, m.motion, m.freq_hz, m.reason
        );
    }
    s.push_str(&super::multisine::markdown(r));
    let t = &r.timing;
    let _ = writeln!(s, "\n## Loop timing\n");
    let _ = writeln!(s, "| | p50 us | p99 us | p99.9 us | max us |");
    let _ = writeln!(s, "|---|---:|---:|---:|---:|");
    for (name, x) in [
        ("wake-up latency", &t.wake_latency),
        ("compute", &t.compute),
    ] {
        let _ = writeln!(
            s,
            "| {name} | {} | {} | {} | {} |",
            us(x.p50_s),
            us(x.p99_s),
            us(x.p999_s),
            us(x.max_s)
        );
    }
    let _ = writeln!(
        s,
        "\n- cycles recorded: {}; missing between first and last: {}; recorder queue drops: {}",
        t.cycles, t.missing_cycles, t.queue_full_drops
    );
    let _ = writeln!(s, "- deadline overruns: {}", t.overruns);
    let _ = writeln!(
        s,
        "- CAN frames accepted {}, refused {}, lost {}; sends refused by a full queue {}",
        t.rx_accepted, t.rx_refused, t.rx_lost, t.tx_queue_full
    );
    let _ = writeln!(s, "- over time: `timing.png`");
    let _ = writeln!(s, "\n## Safety and run events\n");
    if log.events.is_empty() {
        let _ = writeln!(s, "none recorded");
    } else {
        let _ = writeln!(s, "| t s | cycle | kind | text |");
        let _ = writeln!(s, "|---:|---:|---|---|");
        for e in &log.events {
            let _ = writeln!(
                s,
                "| {:.3} | {} | {} | {} |",
                e.t_s,
                e.cycle,
                e.kind,
                e.text.as_str().replace('|', "/")
            );
        }
    }
    s
}
