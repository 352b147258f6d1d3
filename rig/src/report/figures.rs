//! The report's figures: measured hysteresis loops and dynamic stiffness with the HIS
//! model's prediction dashed in the same colour, the dynamic stiffness against the
//! amplitude (when the stepped sine ran at several), and the loop timing over the
//! run. The force-velocity test's figures are in `report::fv`.

use std::path::Path;

use hisrig_model::characterise::CycleCharacteristics;
use hisrig_model::signals::Motion;

use super::analysis::{Analysed, Characterisation, CYLINDERS};
use crate::plot::{write_png, Panel, Series};
use hisrig_runtime::config::TestKind;
use hisrig_runtime::record::log::RunLog;

/// Writes `hysteresis.png`, `dynamic_stiffness.png`, `amplitude_dependence.png`
/// (with several stepped-sine amplitudes of one motion) and `timing.png` into `dir`.
pub fn write_all(dir: &Path, log: &RunLog, ch: &Characterisation) -> anyhow::Result<()> {
    if stiffness_cycles(ch).next().is_some() {
        hysteresis(dir, log, ch)?;
        dynamic_stiffness(dir, ch)?;
    }
    if motions(ch).into_iter().any(|m| amplitudes(ch, m).len() > 1) {
        amplitude_dependence(dir, ch)?;
    }
    timing(dir, log)?;
    Ok(())
}

/// The cycles of the stiffness tests (stepped sines, chirps), not the
/// force-velocity test's.
fn stiffness_cycles(ch: &Characterisation) -> impl Iterator<Item = &Analysed> {
    ch.cycles.iter().filter(|c| c.kind != TestKind::Fv)
}

fn motions(ch: &Characterisation) -> Vec<Motion> {
    let mut out: Vec<Motion> = Vec::new();
    for c in stiffness_cycles(ch) {
        if !out.contains(&c.motion) {
            out.push(c.motion);
        }
    }
    out
}

/// The distinct stepped-sine amplitudes (m) of `motion`, ascending.
fn amplitudes(ch: &Characterisation, motion: Motion) -> Vec<f64> {
    let mut out: Vec<f64> = stiffness_cycles(ch)
        .filter(|c| c.motion == motion && c.kind == TestKind::Stepped)
        .map(|c| c.nominal_amplitude_m)
        .collect();
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

/// The groups of cycles one line of `dynamic_stiffness.png` joins: one per part
/// (a test, motion and amplitude), labelled.
fn groups(ch: &Characterisation, motion: Motion) -> Vec<(String, Vec<&Analysed>)> {
    let cs: Vec<&Analysed> = stiffness_cycles(ch)
        .filter(|c| c.motion == motion)
        .collect();
    let several_tests = {
        let mut t: Vec<&str> = cs.iter().map(|c| c.test.as_str()).collect();
        t.dedup();
        t.len() > 1
    };
    let several_amplitudes = amplitudes(ch, motion).len() > 1;
    let mut out: Vec<(usize, String, Vec<&Analysed>)> = Vec::new();
    for c in cs {
        match out.iter_mut().find(|(p, _, _)| *p == c.part) {
            Some((_, _, v)) => v.push(c),
            None => {
                let mut label = motion.to_string();
                if several_tests {
                    label = format!("{} {label}", c.test);
                }
                if several_amplitudes && c.nominal_amplitude_m.is_finite() {
                    label = format!("{label} {} mm", c.nominal_amplitude_m * 1e3);
                }
                out.push((c.part, label, vec![c]));
            }
        }
    }
    out.into_iter().map(|(_, l, v)| (l, v)).collect()
}

fn hysteresis(dir: &Path, log: &RunLog, ch: &Characterisation) -> anyhow::Result<()> {
    let mut panels = Vec::new();
    for motion in motions(ch) {
        for (side, name) in CYLINDERS.iter().enumerate() {
            let mut series = Vec::new();
            let several = amplitudes(ch, motion).len() > 1;
            for (k, c) in stiffness_cycles(ch)
                .filter(|c| c.motion == motion)
                .enumerate()
            {
                let rows = &log.rows[c.rows.clone()];
                let name = if several {
                    format!("{} mm {:.3} Hz", c.nominal_amplitude_m * 1e3, c.freq_hz)
                } else {
                    format!("{:.3} Hz", c.freq_hz)
                };
                let x: Vec<f64> = rows
                    .iter()
                    .map(|r| r.measured.position_m()[side] * 1e3)
                    .collect();
                series.push(Series {
                    label: name.clone(),
                    x: x.clone(),
                    y: rows
                        .iter()
                        .map(|r| -r.measured.force_n()[side] / 1e3)
                        .collect(),
                    colour: Some(k),
                    dashed: false,
                    ..Default::default()
                });
                series.push(Series {
                    label: format!("{name} model"),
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
            panels.push(Panel {
                title: format!("{motion}: {name} cylinder (measured solid, model dashed)"),
                x_label: format!("measured position {name} [mm]"),
                y_label: "applied force (minus rod force) [kN]".into(),
                series,
                log_x: false,
            });
        }
    }
    let rows = panels.len().div_ceil(2).max(1) as u32;
    write_png(
        &dir.join("hysteresis.png"),
        "Force-displacement loops of the analysed cycles",
        &panels,
        2,
        1600,
        120 + 700 * rows,
    )?;
    Ok(())
}

type Pick = fn(&CycleCharacteristics) -> f64;

/// K' and K'' of the left cylinder against the stroke amplitude, one line per
/// frequency, per motion: the unit's nonlinearity.
fn amplitude_dependence(dir: &Path, ch: &Characterisation) -> anyhow::Result<()> {
    let quantities: [(&str, &str, Pick); 2] = [
        ("K'", "K' [kN/mm]", |c| c.k_storage_n_per_m / 1e6),
        ("K''", "K'' [kN/mm]", |c| c.k_loss_n_per_m / 1e6),
    ];
    let side = 0;
    let mut panels = Vec::new();
    for motion in motions(ch) {
        if amplitudes(ch, motion).len() < 2 {
            continue;
        }
        let cs: Vec<&Analysed> = stiffness_cycles(ch)
            .filter(|c| c.motion == motion && c.kind == TestKind::Stepped)
            .collect();
        let mut freqs: Vec<f64> = cs.iter().map(|c| c.freq_hz).collect();
        freqs.sort_by(f64::total_cmp);
        freqs.dedup();
        for (title, y_label, pick) in quantities {
            let mut series = Vec::new();
            for (k, &f) in freqs.iter().enumerate() {
                let mut at: Vec<&&Analysed> = cs.iter().filter(|c| c.freq_hz == f).collect();
                at.sort_by(|a, b| a.nominal_amplitude_m.total_cmp(&b.nominal_amplitude_m));
                // The measured first-harmonic amplitude, sensors corrected.
                let point = |r: &Result<CycleCharacteristics, String>| {
                    r.as_ref()
                        .map_or((f64::NAN, f64::NAN), |c| (c.amplitude_m * 1e3, pick(c)))
                };
                let (x, y): (Vec<f64>, Vec<f64>) =
                    at.iter().map(|c| point(&c.corrected[side])).unzip();
                series.push(Series {
                    label: format!("{f} Hz"),
                    x,
                    y,
                    colour: Some(k),
                    ..Default::default()
                });
                let (x, y): (Vec<f64>, Vec<f64>) = at.iter().map(|c| point(&c.model[side])).unzip();
                series.push(Series {
                    label: format!("{f} Hz model"),
                    x,
                    y,
                    colour: Some(k),
                    dashed: true,
                    ..Default::default()
                });
            }
            panels.push(Panel {
                title: format!("{motion}: {title} against amplitude"),
                x_label: "stroke amplitude (first harmonic, corrected) [mm]".into(),
                y_label: y_label.into(),
                series,
                log_x: true,
            });
        }
    }
    let rows = panels.len().div_ceil(2).max(1) as u32;
    write_png(
        &dir.join("amplitude_dependence.png"),
        "Amplitude dependence, left cylinder: corrected (solid), HIS model (dashed)",
        &panels,
        2,
        1400,
        120 + 500 * rows,
    )?;
    Ok(())
}

fn dynamic_stiffness(dir: &Path, ch: &Characterisation) -> anyhow::Result<()> {
    let quantities: [(&str, &str, Pick); 4] = [
        ("Storage stiffness K'", "K' [kN/mm]", |c| {
            c.k_storage_n_per_m / 1e6
        }),
        ("Loss stiffness K''", "K'' [kN/mm]", |c| {
            c.k_loss_n_per_m / 1e6
        }),
        ("Loss angle", "loss angle [deg]", |c| c.loss_angle_deg),
        ("Energy dissipated per cycle", "energy [J]", |c| {
            c.energy_per_cycle_j
        }),
    ];
    let side = 0;
    let panels: Vec<Panel> = quantities
        .iter()
        .map(|(title, y_label, pick)| {
            let mut series = Vec::new();
            let all: Vec<(String, Vec<&Analysed>)> = motions(ch)
                .into_iter()
                .flat_map(|m| groups(ch, m))
                .collect();
            for (k, (motion, mut cs)) in all.into_iter().enumerate() {
                cs.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
                let x: Vec<f64> = cs.iter().map(|c| c.freq_hz).collect();
                let value =
                    |r: &Result<CycleCharacteristics, String>| r.as_ref().map_or(f64::NAN, pick);
                series.push(Series {
                    label: format!("{motion} corrected"),
                    x: x.clone(),
                    y: cs.iter().map(|c| value(&c.corrected[side])).collect(),
                    colour: Some(k),
                    dashed: false,
                    ..Default::default()
                });
                // Raw (sensor dynamics not undone): a thin line in the same colour.
                series.push(Series {
                    label: format!("{motion} raw"),
                    x: x.clone(),
                    y: cs.iter().map(|c| value(&c.measured[side])).collect(),
                    colour: Some(k),
                    dashed: false,
                    line_width_px: Some(1),
                });
                series.push(Series {
                    label: format!("{motion} model"),
                    x,
                    y: cs.iter().map(|c| value(&c.model[side])).collect(),
                    colour: Some(k),
                    dashed: true,
                    ..Default::default()
                });
            }
            Panel {
                title: (*title).into(),
                x_label: "frequency [Hz]".into(),
                y_label: (*y_label).into(),
                series,
                log_x: true,
            }
        })
        .collect();
    write_png(
        &dir.join("dynamic_stiffness.png"),
        "Dynamic stiffness, left cylinder: sensors corrected (solid), raw (thin), HIS model (dashed)",
        &panels,
        2,
        1400,
        1000,
    )?;
    Ok(())
}

/// Per-second figures of a timing quantity: (second, max, p99) over each second.
fn per_second(log: &RunLog, pick: fn(&hisrig_runtime::record::log::Row) -> f64) -> [Vec<f64>; 3] {
    let [mut t, mut max, mut p99] = [Vec::new(), Vec::new(), Vec::new()];
    let mut bucket: Vec<f64> = Vec::new();
    let mut second = f64::NAN;
    let mut flush = |second: f64, bucket: &mut Vec<f64>| {
        if bucket.is_empty() {
            return;
        }
        bucket.sort_by(f64::total_cmp);
        t.push(second);
        max.push(bucket[bucket.len() - 1] * 1e6);
        p99.push(
            bucket[((bucket.len() as f64 * 0.99).ceil() as usize).min(bucket.len()) - 1] * 1e6,
        );
        bucket.clear();
    };
    for r in &log.rows {
        let (v, s) = (pick(r), r.t_s().floor());
        if !(v.is_finite() && s.is_finite()) {
            continue;
        }
        if s != second {
            flush(second, &mut bucket);
            second = s;
        }
        bucket.push(v);
    }
    flush(second, &mut bucket);
    [t, max, p99]
}

/// The fraction of cycles beyond each value, as log10 (the latency tail).
fn tail(log: &RunLog, pick: fn(&hisrig_runtime::record::log::Row) -> f64) -> (Vec<f64>, Vec<f64>) {
    let mut v: Vec<f64> = log
        .rows
        .iter()
        .map(pick)
        .filter(|x| x.is_finite())
        .collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    let (mut x, mut y) = (Vec::new(), Vec::new());
    // About 400 points spread evenly in log10(fraction), from 1 down to 1/n.
    let mut last = usize::MAX;
    for k in 0..=400 {
        let frac = 10f64.powf(-(k as f64) / 400.0 * n.log10());
        let i = ((1.0 - frac) * n).floor() as usize;
        if i < v.len() && i != last {
            x.push(v[i].max(1e-7) * 1e6);
            y.push(frac.log10());
            last = i;
        }
    }
    (x, y)
}

fn timing(dir: &Path, log: &RunLog) -> anyhow::Result<()> {
    let wake = |r: &hisrig_runtime::record::log::Row| r.timing.wake_latency_s;
    let compute = |r: &hisrig_runtime::record::log::Row| {
        if r.cycle() > 0 {
            r.timing.compute_s
        } else {
            f64::NAN
        }
    };
    let [tw, wmax, wp99] = per_second(log, wake);
    let [tc, cmax, cp99] = per_second(log, compute);
    let (xw, yw) = tail(log, wake);
    let (xc, yc) = tail(log, compute);
    let line = |label: &str, x: &[f64], y: &[f64]| Series {
        label: label.into(),
        x: x.to_vec(),
        y: y.to_vec(),
        ..Default::default()
    };
    let panels = [
        Panel {
            title: "Wake-up latency against the absolute deadline, per second".into(),
            x_label: "loop time [s]".into(),
            y_label: "latency [us]".into(),
            series: vec![line("max", &tw, &wmax), line("p99", &tw, &wp99)],
            log_x: false,
        },
        Panel {
            title: "Compute time per cycle, per second".into(),
            x_label: "loop time [s]".into(),
            y_label: "compute [us]".into(),
            series: vec![line("max", &tc, &cmax), line("p99", &tc, &cp99)],
            log_x: false,
        },
        Panel {
            title: "Tail: fraction of cycles beyond a value".into(),
            x_label: "time [us]".into(),
            y_label: "log10(fraction of cycles)".into(),
            series: vec![line("wake-up latency", &xw, &yw), line("compute", &xc, &yc)],
            log_x: true,
        },
    ];
    write_png(
        &dir.join("timing.png"),
        "Real-time loop timing",
        &panels,
        1,
        1400,
        1300,
    )?;
    Ok(())
}
