//! The force-velocity test's report: `fv.csv`, its section of `report.md`,
//! `force_velocity.png` (force at peak velocity against the peak velocity, both
//! directions) and `fv_loops.png` (the force-displacement loops of its cycles).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use hisrig_model::force_velocity::FvPoint;
use hisrig_model::signals::Motion;
use hisrig_runtime::record::log::RunLog;
use serde::Serialize;

use super::analysis::{Analysed, Characterisation, FvFigures, CYLINDERS};
use super::Report;
use crate::plot::{write_png, Panel, Series};

#[derive(Serialize)]
struct FvRow {
    test: String,
    motion: &'static str,
    cylinder: &'static str,
    freq_hz: f64,
    nominal_amplitude_m: f64,
    target_velocity_m_s: f64,
    peak_velocity_m_s: f64,
    force_extension_n: f64,
    force_compression_n: f64,
    corrected_peak_velocity_m_s: f64,
    corrected_force_extension_n: f64,
    corrected_force_compression_n: f64,
    model_peak_velocity_m_s: f64,
    model_force_extension_n: f64,
    model_force_compression_n: f64,
    note: String,
}

fn split(r: &Result<FvPoint, String>) -> (FvPoint, Option<&str>) {
    match r {
        Ok(p) => (*p, None),
        Err(e) => (FvPoint::NAN, Some(e.as_str())),
    }
}

/// The analysed cycles that carry force-velocity figures.
fn fv_cycles(ch: &Characterisation) -> impl Iterator<Item = (&Analysed, &FvFigures)> {
    ch.cycles
        .iter()
        .filter_map(|c| c.fv.as_ref().map(|f| (c, f)))
}

/// Writes `fv.csv` into `dir` when the run had a force-velocity test.
pub fn write_csv(dir: &Path, r: &Report) -> anyhow::Result<()> {
    if fv_cycles(&r.characterisation).next().is_none() {
        return Ok(());
    }
    let path = dir.join("fv.csv");
    let mut w = csv::Writer::from_path(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for (c, fv) in fv_cycles(&r.characterisation) {
        for (side, cylinder) in CYLINDERS.iter().enumerate() {
            let (m, m_err) = split(&fv.measured[side]);
            let (k, _) = split(&fv.corrected[side]);
            let (p, p_err) = split(&fv.model[side]);
            let note = [
                m_err.map(|e| format!("measured: {e}")),
                p_err.map(|e| format!("model: {e}")),
            ]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
            w.serialize(FvRow {
                test: c.test.clone(),
                motion: c.motion.name(),
                cylinder,
                freq_hz: c.freq_hz,
                nominal_amplitude_m: c.nominal_amplitude_m,
                target_velocity_m_s: fv.target_velocity_m_s,
                peak_velocity_m_s: m.peak_velocity_m_s,
                force_extension_n: m.force_extension_n,
                force_compression_n: m.force_compression_n,
                corrected_peak_velocity_m_s: k.peak_velocity_m_s,
                corrected_force_extension_n: k.force_extension_n,
                corrected_force_compression_n: k.force_compression_n,
                model_peak_velocity_m_s: p.peak_velocity_m_s,
                model_force_extension_n: p.force_extension_n,
                model_force_compression_n: p.force_compression_n,
                note,
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// The force-velocity table of some analysed cycles (empty without fv figures).
pub fn markdown(cycles: &[&Analysed]) -> String {
    let mut s = String::new();
    let fv: Vec<(&Analysed, &FvFigures)> = cycles
        .iter()
        .filter_map(|c| c.fv.as_ref().map(|f| (*c, f)))
        .collect();
    if fv.is_empty() {
        return s;
    }
    let _ = writeln!(
        s,
        "\nForce-velocity characteristic: the force applied at the instants of peak \
         velocity of the analysed cycle (the stroke's first harmonic gives the velocity and \
         its instants; the force is interpolated there), in extension (+v) and compression \
         (-v). **Corrected**: gain and offset undone, the force read later by the force \
         channel's phase lag and earlier by the position channel's at the cycle's \
         frequency, both divided by the channels' dynamic gain. All rows: `fv.csv`; \
         against velocity: `force_velocity.png`; loops: `fv_loops.png`.\n"
    );
    let _ = writeln!(
        s,
        "| motion | cylinder | freq Hz | peak velocity m/s corrected (raw) [model] | force extension kN corrected (raw) [model] | force compression kN corrected (raw) [model] |"
    );
    let _ = writeln!(s, "|---|---|---:|---:|---:|---:|");
    for (c, f) in fv {
        for (side, cylinder) in CYLINDERS.iter().enumerate() {
            let (m, _) = split(&f.measured[side]);
            let (k, _) = split(&f.corrected[side]);
            let (p, _) = split(&f.model[side]);
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} | {:.4} ({:.4}) [{:.4}] | {:.3} ({:.3}) [{:.3}] | {:.3} ({:.3}) [{:.3}] |",
                c.motion,
                cylinder,
                c.freq_hz,
                k.peak_velocity_m_s,
                m.peak_velocity_m_s,
                p.peak_velocity_m_s,
                k.force_extension_n / 1e3,
                m.force_extension_n / 1e3,
                p.force_extension_n / 1e3,
                k.force_compression_n / 1e3,
                m.force_compression_n / 1e3,
                p.force_compression_n / 1e3,
            );
        }
    }
    s
}

/// Prints the left cylinder's force-velocity points (corrected, raw in brackets,
/// model in square brackets).
pub fn print(r: &Report) {
    if fv_cycles(&r.characterisation).next().is_none() {
        return;
    }
    println!(
        "{:<6} {:>8} {:>10} {:>29} {:>29}",
        "fv", "freq_hz", "v_m/s", "F_ext_kN corr (raw) [model]", "F_comp_kN corr (raw) [model]"
    );
    for (c, f) in fv_cycles(&r.characterisation) {
        let (m, _) = split(&f.measured[0]);
        let (k, _) = split(&f.corrected[0]);
        let (p, _) = split(&f.model[0]);
        println!(
            "{:<6} {:>8.3} {:>10.4} {:>8.3} ({:>7.3}) [{:>7.3}] {:>8.3} ({:>7.3}) [{:>7.3}]",
            c.motion.name(),
            c.freq_hz,
            k.peak_velocity_m_s,
            k.force_extension_n / 1e3,
            m.force_extension_n / 1e3,
            p.force_extension_n / 1e3,
            k.force_compression_n / 1e3,
            m.force_compression_n / 1e3,
            p.force_compression_n / 1e3,
        );
    }
}

/// The motions with force-velocity figures, in order of appearance.
fn motions(ch: &Characterisation) -> Vec<Motion> {
    let mut out = Vec::new();
    for (c, _) in fv_cycles(ch) {
        if !out.contains(&c.motion) {
            out.push(c.motion);
        }
    }
    out
}

/// The F-v curve of some points: compression points (at -v) then extension
/// ones, by velocity (m/s, kN).
fn curve(points: &[FvPoint]) -> (Vec<f64>, Vec<f64>) {
    let mut pts: Vec<(f64, f64)> = points
        .iter()
        .flat_map(|p| {
            [
                (-p.peak_velocity_m_s, p.force_compression_n / 1e3),
                (p.peak_velocity_m_s, p.force_extension_n / 1e3),
            ]
        })
        .filter(|(v, f)| v.is_finite() && f.is_finite())
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    pts.into_iter().unzip()
}

/// Writes `force_velocity.png` and `fv_loops.png` into `dir` when the run had a
/// force-velocity test.
pub fn write_figures(dir: &Path, log: &RunLog, ch: &Characterisation) -> anyhow::Result<()> {
    if fv_cycles(ch).next().is_none() {
        return Ok(());
    }
    let mut fv_panels = Vec::new();
    let mut loop_panels = Vec::new();
    for motion in motions(ch) {
        let mut tests: Vec<&str> = Vec::new();
        for (c, _) in fv_cycles(ch).filter(|(c, _)| c.motion == motion) {
            if !tests.contains(&c.test.as_str()) {
                tests.push(&c.test);
            }
        }
        for (side, name) in CYLINDERS.iter().enumerate() {
            let mut series = Vec::new();
            for (k, test) in tests.iter().enumerate() {
                let of = |pick: fn(&FvFigures) -> &[Result<FvPoint, String>; 2]| {
                    let pts: Vec<FvPoint> = fv_cycles(ch)
                        .filter(|(c, _)| c.motion == motion && c.test == *test)
                        .filter_map(|(_, f)| pick(f)[side].as_ref().ok().copied())
                        .collect();
                    curve(&pts)
                };
                let label = |what: &str| {
                    if tests.len() > 1 {
                        format!("{test} {what}")
                    } else {
                        what.to_string()
                    }
                };
                let (x, y) = of(|f| &f.corrected);
                series.push(Series {
                    label: label("corrected"),
                    x,
                    y,
                    colour: Some(k),
                    ..Default::default()
                });
                let (x, y) = of(|f| &f.measured);
                series.push(Series {
                    label: label("raw"),
                    x,
                    y,
                    colour: Some(k),
                    line_width_px: Some(1),
                    ..Default::default()
                });
                let (x, y) = of(|f| &f.model);
                series.push(Series {
                    label: label("model"),
                    x,
                    y,
                    colour: Some(k),
                    dashed: true,
                    ..Default::default()
                });
            }
            fv_panels.push(Panel {
                title: format!("{motion}: {name} cylinder"),
                x_label: "peak velocity [m/s] (compression < 0 < extension)".into(),
                y_label: "force at peak velocity [kN]".into(),
                series,
                log_x: false,
            });
            let mut series = Vec::new();
            for (k, (c, f)) in fv_cycles(ch)
                .filter(|(c, _)| c.motion == motion)
                .enumerate()
            {
                let rows = &log.rows[c.rows.clone()];
                let x: Vec<f64> = rows
                    .iter()
                    .map(|r| r.measured.position_m()[side] * 1e3)
                    .collect();
                let v = f.target_velocity_m_s;
                series.push(Series {
                    label: format!("{v:.3} m/s"),
                    x: x.clone(),
                    y: rows
                        .iter()
                        .map(|r| -r.measured.force_n()[side] / 1e3)
                        .collect(),
                    colour: Some(k),
                    ..Default::default()
                });
                series.push(Series {
                    label: format!("{v:.3} m/s model"),
                    x,
                    y: ch.model_force_n[c.rows.clone()]
                        .iter()
                        .map(|f| -f[side] / 1e3)
                        .collect(),
                    colour: Some(k),
                    dashed: true,
                    ..Default::default()
                });
            }
            loop_panels.push(Panel {
                title: format!("{motion}: {name} cylinder (measured solid, model dashed)"),
                x_label: format!("measured position {name} [mm]"),
                y_label: "applied force (minus rod force) [kN]".into(),
                series,
                log_x: false,
            });
        }
    }
    let rows = fv_panels.len().div_ceil(2).max(1) as u32;
    write_png(
        &dir.join("force_velocity.png"),
        "Force at peak velocity: corrected (solid), raw (thin), HIS model (dashed)",
        &fv_panels,
        2,
        1600,
        120 + 650 * rows,
    )?;
    write_png(
        &dir.join("fv_loops.png"),
        "Force-displacement loops of the force-velocity test, by target peak velocity",
        &loop_panels,
        2,
        1600,
        120 + 700 * rows,
    )?;
    Ok(())
}
