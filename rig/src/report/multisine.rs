//! The multisine parts of a recorded sweep: K', K'' and the loss angle at every
//! line from the FFT of whole periods (`hisrig_model::multisine::analyse`),
//! measured and for the HIS model driven by the measured motion, with the noise
//! and nonlinear distortion estimates; written as `multisine.csv`, a section of
//! `report.md`, `multisine.png` and lines on standard output.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use hisrig_model::characterise::CycleCharacteristics;
use hisrig_model::multisine::{self, LineResult, Multisine, MultisineAnalysis};
use hisrig_model::sensors::SensorResponse;
use hisrig_model::signals::{Excitation, Motion};
use hisrig_runtime::config::TestKind;
use hisrig_runtime::record::log::{measured_at_s, Row};
use serde::Serialize;

use super::analysis::{Characterisation, CYLINDERS};
use super::Report;
use crate::plot::{write_png, Panel, Series};
use crate::programs::sweep::Program;

/// One multisine part of the program, analysed.
#[derive(Debug, Clone, PartialEq)]
pub struct MultisineResult {
    /// The test it belongs to (a plan's name, or `multisine`).
    pub test: String,
    /// Roll or heave.
    pub motion: Motion,
    /// Period of the multisine (s).
    pub period_s: f64,
    /// Whole periods run (the first is discarded).
    pub periods: usize,
    /// Length of each fade (s).
    pub fade_s: f64,
    /// Rig time of the part, fades included (s).
    pub duration_s: f64,
    /// Designed RMS stroke (m).
    pub rms_m: f64,
    /// Measured, per cylinder `[left, right]` (applied force = minus the rod
    /// force), as read.
    pub measured: [Result<MultisineAnalysis, String>; 2],
    /// The same with the channels' known dynamics (`[sensors]`) undone at each
    /// line: `K* H_position / H_force`, amplitude `|Z| / |H_position|`.
    pub corrected: [Result<MultisineAnalysis, String>; 2],
    /// The HIS model driven by the measured positions, per cylinder.
    pub model: [Result<MultisineAnalysis, String>; 2],
}

/// Analyses every multisine part of `program` in `rows`, at the times of
/// measurement, with the model forces and the channels' transfer functions of
/// the stepped-sine analysis `ch` (each where it has them: the loop's receive
/// times less the feedback's age, no model, no correction otherwise).
pub fn analyse(
    program: &Program,
    rows: &[Row],
    ch: &Characterisation,
    rate_hz: f64,
) -> Vec<MultisineResult> {
    let model_force_n = &ch.model_force_n;
    let times = |i: usize, side: usize| -> f64 {
        match ch.measured_at_s.get(i) {
            Some(t) if ch.measured_at_s.len() == rows.len() => t[side],
            _ => measured_at_s(&rows[i], side),
        }
    };
    let sensors = ch.sensors;
    let identity = [SensorResponse::IDENTITY; 2];
    let (pos_sensor, force_sensor) =
        sensors.map_or((identity, identity), |s| (s.position, s.force));
    program
        .multisines()
        .map(|(part, m)| {
            let segment = (part * 1000) as u32;
            let sel: Vec<usize> = (0..rows.len())
                .filter(|&i| {
                    let s = &rows[i].state;
                    s.segment == segment && s.motion != 0 && s.segment_t_s.is_finite()
                })
                .collect();
            let d = m.design();
            let measured = [0, 1].map(|side| {
                one_side(
                    m,
                    rows,
                    &sel,
                    &|i| times(i, side),
                    rate_hz,
                    |i| rows[i].measured.position_m()[side],
                    |i| -rows[i].measured.force_n()[side],
                )
            });
            let corrected = [0, 1].map(|side| {
                measured[side]
                    .clone()
                    .map(|a| a.corrected(&pos_sensor[side], &force_sensor[side]))
            });
            let model = [0, 1].map(|side| {
                if model_force_n.len() != rows.len() {
                    return Err("no model forces".to_string());
                }
                // The model ran on the statically corrected positions, at side 0's times.
                one_side(
                    m,
                    rows,
                    &sel,
                    &|i| times(i, 0),
                    rate_hz,
                    |i| pos_sensor[side].true_value(rows[i].measured.position_m()[side]),
                    |i| -model_force_n[i][side],
                )
            });
            MultisineResult {
                test: program.tags[part].test.clone(),
                motion: m.motion(),
                period_s: d.period_s(),
                periods: d.periods(),
                fade_s: m.fade_s(),
                duration_s: m.duration_s(),
                rms_m: d.rms_m(),
                measured,
                corrected,
                model,
            }
        })
        .collect()
}

/// Resamples the stroke `z_m` and force `force_n` (by row) from their times of
/// measurement `time_s` (loop time, by row), put on the program's time axis,
/// onto whole periods at the loop rate, and analyses them.
fn one_side(
    m: &Multisine,
    rows: &[Row],
    sel: &[usize],
    time_s: &dyn Fn(usize) -> f64,
    rate_hz: f64,
    z_m: impl Fn(usize) -> f64,
    force_n: impl Fn(usize) -> f64,
) -> Result<MultisineAnalysis, String> {
    let d = m.design();
    // Program time at which each fresh value was measured: the row's program
    // time less the feedback's age (rows repeating the previous feedback add nothing).
    let (mut t, mut z, mut f) = (Vec::new(), Vec::new(), Vec::new());
    for &i in sel {
        let r = &rows[i];
        let tm = r.state.segment_t_s - (r.t_s() - time_s(i));
        let (zi, fi) = (z_m(i), force_n(i));
        if tm.is_finite()
            && zi.is_finite()
            && fi.is_finite()
            && t.last().is_none_or(|&last| tm > last)
        {
            t.push(tm);
            z.push(zi);
            f.push(fi);
        }
    }
    let per_period = (d.period_s() * rate_hz).round() as usize;
    let n = per_period * d.periods();
    let dt = d.period_s() / per_period as f64;
    let t0 = m.period_start_s(0);
    let incomplete = || {
        format!(
            "the recording does not cover the {} periods of {:.3} s (the run ended before, or the feedback stopped)",
            d.periods(),
            d.period_s()
        )
    };
    let zr = multisine::resample(&t, &z, t0, dt, n).ok_or_else(incomplete)?;
    let fr = multisine::resample(&t, &f, t0, dt, n).ok_or_else(incomplete)?;
    // A long gap would be bridged by a straight line: refuse it as the stepped
    // sine does (a tenth of the top line's period).
    let top_hz = d.lines().last().map_or(1.0, |l| l.freq_hz);
    let limit_s = super::analysis::MAX_GAP_FRACTION / top_hz;
    let gap_s = t
        .windows(2)
        .filter(|w| w[1] >= t0 && w[0] <= t0 + d.duration_s())
        .map(|w| w[1] - w[0])
        .fold(0.0, f64::max);
    if gap_s > limit_s {
        return Err(format!(
            "a gap of {:.1} ms in the feedback (more than {} of the {:.1} ms period of the top line)",
            gap_s * 1e3,
            super::analysis::MAX_GAP_FRACTION,
            1e3 / top_hz
        ));
    }
    multisine::analyse(d, &zr, &fr, per_period).map_err(|e| e.to_string())
}

#[derive(Serialize)]
struct CsvRow {
    test: String,
    motion: &'static str,
    cylinder: &'static str,
    freq_hz: f64,
    bin: usize,
    amplitude_m: f64,
    k_storage_n_per_m: f64,
    k_loss_n_per_m: f64,
    loss_angle_deg: f64,
    corrected_amplitude_m: f64,
    corrected_k_storage_n_per_m: f64,
    corrected_k_loss_n_per_m: f64,
    corrected_loss_angle_deg: f64,
    noise_rel: f64,
    distortion_rel: f64,
    model_k_storage_n_per_m: f64,
    model_k_loss_n_per_m: f64,
    model_loss_angle_deg: f64,
    note: String,
}

type Pick = fn(&LineResult) -> f64;

/// Line `i` of `a`'s figure `f` (`NaN` when not analysed).
fn at(a: &Result<MultisineAnalysis, String>, i: usize, f: Pick) -> f64 {
    a.as_ref()
        .ok()
        .and_then(|a| a.lines.get(i))
        .map_or(f64::NAN, f)
}

/// Writes `multisine.csv` (one row per motion, cylinder and line) when the
/// program had a multisine.
pub fn write_csv(dir: &Path, r: &Report) -> anyhow::Result<()> {
    if r.multisine.is_empty() {
        return Ok(());
    }
    let path = dir.join("multisine.csv");
    let mut w = csv::Writer::from_path(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for ms in &r.multisine {
        for (side, cylinder) in CYLINDERS.iter().enumerate() {
            let (m, k, p) = (&ms.measured[side], &ms.corrected[side], &ms.model[side]);
            let lines: Vec<(f64, usize)> = match m {
                Ok(a) => a.lines.iter().map(|l| (l.freq_hz, l.bin)).collect(),
                // One row saying why, so the file keeps every motion and cylinder.
                Err(_) => vec![(f64::NAN, 0)],
            };
            let note = [
                m.as_ref().err().map(|e| format!("measured: {e}")),
                p.as_ref().err().map(|e| format!("model: {e}")),
            ]
            .into_iter()
            .flatten()
            .collect::<Vec<_>>()
            .join("; ");
            for (i, (freq_hz, bin)) in lines.into_iter().enumerate() {
                w.serialize(CsvRow {
                    test: ms.test.clone(),
                    motion: ms.motion.name(),
                    cylinder,
                    freq_hz,
                    bin,
                    amplitude_m: at(m, i, |l| l.amplitude_m),
                    k_storage_n_per_m: at(m, i, |l| l.k_storage_n_per_m),
                    k_loss_n_per_m: at(m, i, |l| l.k_loss_n_per_m),
                    loss_angle_deg: at(m, i, |l| l.loss_angle_deg),
                    corrected_amplitude_m: at(k, i, |l| l.amplitude_m),
                    corrected_k_storage_n_per_m: at(k, i, |l| l.k_storage_n_per_m),
                    corrected_k_loss_n_per_m: at(k, i, |l| l.k_loss_n_per_m),
                    corrected_loss_angle_deg: at(k, i, |l| l.loss_angle_deg),
                    noise_rel: at(m, i, |l| l.noise_rel),
                    distortion_rel: at(m, i, |l| l.distortion_rel),
                    model_k_storage_n_per_m: at(p, i, |l| l.k_storage_n_per_m),
                    model_k_loss_n_per_m: at(p, i, |l| l.k_loss_n_per_m),
                    model_loss_angle_deg: at(p, i, |l| l.loss_angle_deg),
                    note: note.clone(),
                })
                .with_context(|| format!("cannot write {}", path.display()))?;
            }
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.2}", 100.0 * x)
    } else {
        "-".into()
    }
}

/// The `report.md` section of the multisine parts (empty without one).
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    if r.multisine.is_empty() {
        return s;
    }
    let _ = writeln!(
        s,
        "\n## Multisine\n\nK*, from the FFT of whole periods of the measured stroke and force \
         (the first period after the fade-in discarded as the transient, the others averaged), at \
         every excited line: the unit's best linear approximation at this RMS stroke. **Corrected** \
         figures have the sensors' known dynamics (`[sensors]`) undone at each line; raw ones are \
         as read. Noise: the period-to-period spread of K* left in the average. Distortion: force \
         and stroke at the nearest bins that were not excited, relative to the line's; the odd and \
         even bins up to three times the top line are summed below each table. The model columns \
         are the HIS model driven by the same measured positions. Both cylinders, raw and \
         corrected: `multisine.csv`; against frequency, beside the stepped sine when the \
         recording has both: `multisine.png`."
    );
    for ms in &r.multisine {
        let _ = writeln!(
            s,
            "\n### {} ({} periods of {:.3} s, {:.2} mm RMS; rig time {:.1} s with {:.2} s fades)\n",
            ms.motion,
            ms.periods,
            ms.period_s,
            ms.rms_m * 1e3,
            ms.duration_s,
            ms.fade_s
        );
        let a = match &ms.measured[0] {
            Ok(a) => a,
            Err(e) => {
                let _ = writeln!(s, "left cylinder not analysed: {e}");
                continue;
            }
        };
        let _ = writeln!(
            s,
            "| freq Hz | amplitude mm | K' kN/mm corrected (raw) [model] | K'' kN/mm corrected (raw) [model] | loss angle deg corrected (raw) [model] | noise % | distortion % |"
        );
        let _ = writeln!(s, "|---:|---:|---:|---:|---:|---:|---:|");
        let (m, k, p) = (&ms.measured[0], &ms.corrected[0], &ms.model[0]);
        for (i, l) in a.lines.iter().enumerate() {
            let _ = writeln!(
                s,
                "| {:.3} | {:.3} | {:.3} ({:.3}) [{:.3}] | {:.3} ({:.3}) [{:.3}] | {:.1} ({:.1}) [{:.1}] | {} | {} |",
                l.freq_hz,
                at(k, i, |l| l.amplitude_m * 1e3),
                at(k, i, |l| l.k_storage_n_per_m / 1e6),
                at(m, i, |l| l.k_storage_n_per_m / 1e6),
                at(p, i, |l| l.k_storage_n_per_m / 1e6),
                at(k, i, |l| l.k_loss_n_per_m / 1e6),
                at(m, i, |l| l.k_loss_n_per_m / 1e6),
                at(p, i, |l| l.k_loss_n_per_m / 1e6),
                at(k, i, |l| l.loss_angle_deg),
                at(m, i, |l| l.loss_angle_deg),
                at(p, i, |l| l.loss_angle_deg),
                pct(l.noise_rel),
                pct(l.distortion_rel)
            );
        }
        let _ = writeln!(
            s,
            "\nLeft cylinder, force at the non-excited bins relative to the excited lines: odd bins \
             {} %, even bins {} %, noise floor {} %.",
            pct(a.distortion_odd_rel),
            pct(a.distortion_even_rel),
            pct(a.noise_floor_rel)
        );
    }
    s
}

/// Prints the left cylinder's multisine lines, corrected, the raw figures in
/// brackets and the model's in square brackets, in the layout of the stepped
/// sine's lines.
pub fn print(r: &Report) {
    for ms in &r.multisine {
        println!(
            "multisine {}: {} periods of {:.3} s at {:.2} mm RMS, first discarded; rig time {:.1} s",
            ms.motion,
            ms.periods,
            ms.period_s,
            ms.rms_m * 1e3,
            ms.duration_s
        );
        let a = match &ms.measured[0] {
            Ok(a) => a,
            Err(e) => {
                println!("{:<6}   (not analysed: {e})", ms.motion.name());
                continue;
            }
        };
        println!(
            "{:<6} {:>8} {:>10} {:>27} {:>27} {:>21} {:>7} {:>7}",
            "motion",
            "freq_hz",
            "ampl_mm",
            "K'_kN/mm corr (raw) [model]",
            "K''_kN/mm corr (raw) [model]",
            "loss_deg corr (raw) [model]",
            "noise%",
            "dist%"
        );
        let (m, k, p) = (&ms.measured[0], &ms.corrected[0], &ms.model[0]);
        for (i, l) in a.lines.iter().enumerate() {
            println!(
                "{:<6} {:>8.3} {:>10.3} {:>8.4} ({:>7.4}) [{:>6.4}] {:>8.4} ({:>7.4}) [{:>6.4}] {:>6.1} ({:>5.1}) [{:>5.1}] {:>7} {:>7}",
                ms.motion.name(),
                l.freq_hz,
                at(k, i, |l| l.amplitude_m * 1e3),
                at(k, i, |l| l.k_storage_n_per_m / 1e6),
                at(m, i, |l| l.k_storage_n_per_m / 1e6),
                at(p, i, |l| l.k_storage_n_per_m / 1e6),
                at(k, i, |l| l.k_loss_n_per_m / 1e6),
                at(m, i, |l| l.k_loss_n_per_m / 1e6),
                at(p, i, |l| l.k_loss_n_per_m / 1e6),
                at(k, i, |l| l.loss_angle_deg),
                at(m, i, |l| l.loss_angle_deg),
                at(p, i, |l| l.loss_angle_deg),
                pct(l.noise_rel),
                pct(l.distortion_rel)
            );
        }
    }
}

/// Writes `multisine.png`: K' and K'' of the left cylinder against frequency,
/// per motion, from the multisine (corrected solid, model dashed) and, when the
/// recording also has stepped sines of that motion, their corrected figures in
/// a second colour.
pub fn write_figure(dir: &Path, r: &Report) -> anyhow::Result<()> {
    if r.multisine.is_empty() {
        return Ok(());
    }
    type StepPick = fn(&CycleCharacteristics) -> f64;
    let quantities: [(&str, &str, Pick, StepPick); 2] = [
        (
            "K'",
            "K' [kN/mm]",
            |l| l.k_storage_n_per_m / 1e6,
            |c| c.k_storage_n_per_m / 1e6,
        ),
        (
            "K''",
            "K'' [kN/mm]",
            |l| l.k_loss_n_per_m / 1e6,
            |c| c.k_loss_n_per_m / 1e6,
        ),
    ];
    let mut panels = Vec::new();
    let mut beside = false;
    for ms in &r.multisine {
        for (name, y_label, pick, step_pick) in quantities {
            let mut series = Vec::new();
            for (label, res, dashed) in [
                ("multisine corrected", &ms.corrected[0], false),
                ("multisine model", &ms.model[0], true),
            ] {
                if let Ok(a) = res {
                    series.push(Series {
                        label: label.into(),
                        x: a.lines.iter().map(|l| l.freq_hz).collect(),
                        y: a.lines.iter().map(pick).collect(),
                        colour: Some(0),
                        dashed,
                        ..Default::default()
                    });
                }
            }
            for (k, (label, x, y)) in stepped_series(&r.characterisation, ms.motion, step_pick)
                .into_iter()
                .enumerate()
            {
                beside = true;
                series.push(Series {
                    label,
                    x,
                    y,
                    colour: Some(1 + k),
                    dashed: false,
                    ..Default::default()
                });
            }
            panels.push(Panel {
                title: format!("{}: {name}", ms.motion),
                x_label: "frequency [Hz]".into(),
                y_label: y_label.into(),
                series,
                log_x: true,
            });
        }
    }
    let title = if beside {
        "Dynamic stiffness of the left cylinder from the multisine (model dashed), beside the stepped sine"
    } else {
        "Dynamic stiffness of the left cylinder from the multisine (model dashed)"
    };
    let rows = panels.len().div_ceil(2).max(1) as u32;
    write_png(
        &dir.join("multisine.png"),
        title,
        &panels,
        2,
        1400,
        450 * rows,
    )?;
    Ok(())
}

/// The stepped sines' corrected left-cylinder figures of `motion`, one series per
/// test and amplitude (a chirp's or an fv test's points are other experiments and
/// would zig-zag across the line), by frequency: (label, frequencies, values).
fn stepped_series(
    ch: &Characterisation,
    motion: Motion,
    pick: fn(&CycleCharacteristics) -> f64,
) -> Vec<(String, Vec<f64>, Vec<f64>)> {
    // (test, nominal amplitude, (frequency, value) points)
    type Group = (String, f64, Vec<(f64, f64)>);
    let mut groups: Vec<Group> = Vec::new();
    for c in ch
        .cycles
        .iter()
        .filter(|c| c.motion == motion && c.kind == TestKind::Stepped)
    {
        let Ok(m) = c.corrected[0].as_ref() else {
            continue;
        };
        let at = groups
            .iter()
            .position(|(t, a, _)| *t == c.test && a.to_bits() == c.nominal_amplitude_m.to_bits());
        let i = at.unwrap_or_else(|| {
            groups.push((c.test.clone(), c.nominal_amplitude_m, Vec::new()));
            groups.len() - 1
        });
        groups[i].2.push((c.freq_hz, pick(m)));
    }
    groups
        .into_iter()
        .map(|(test, amplitude_m, mut pts)| {
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (x, y) = pts.into_iter().unzip();
            (
                format!("stepped sine {test} {:.1} mm", amplitude_m * 1e3),
                x,
                y,
            )
        })
        .collect()
}
