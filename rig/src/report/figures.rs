//! The report's figures: measured hysteresis loops and dynamic stiffness with the HIS
//! model's prediction dashed in the same colour, and the loop timing over the run.

use std::path::Path;

use hisrig_model::characterise::CycleCharacteristics;
use hisrig_model::signals::Motion;

use super::analysis::{Analysed, Characterisation, CYLINDERS};
use crate::plot::{write_png, Panel, Series};
use hisrig_runtime::record::log::RunLog;

/// Writes `hysteresis.png`, `dynamic_stiffness.png` and `timing.png` into `dir`.
pub fn write_all(dir: &Path, log: &RunLog, ch: &Characterisation) -> anyhow::Result<()> {
    if !ch.cycles.is_empty() {
        hysteresis(dir, log, ch)?;
        dynamic_stiffness(dir, ch)?;
    }
    timing(dir, log)?;
    Ok(())
}

fn motions(ch: &Characterisation) -> Vec<Motion> {
    let mut out: Vec<Motion> = Vec::new();
    for c in &ch.cycles {
        if !out.contains(&c.motion) {
            out.push(c.motion);
        }
    }
    out
}

fn hysteresis(dir: &Path, log: &RunLog, ch: &Characterisation) -> anyhow::Result<()> {
    let mut panels = Vec::new();
    for motion in motions(ch) {
        for (side, name) in CYLINDERS.iter().enumerate() {
            let mut series = Vec::new();
            for (k, c) in ch.cycles.iter().filter(|c| c.motion == motion).enumerate() {
                let rows = &log.rows[c.rows.clone()];
                let x: Vec<f64> = rows
                    .iter()
                    .map(|r| r.measured.position_m()[side] * 1e3)
                    .collect();
                series.push(Series {
                    label: format!("{:.3} Hz", c.freq_hz),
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
                    label: format!("{:.3} Hz model", c.freq_hz),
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
            for (k, motion) in motions(ch).into_iter().enumerate() {
                let mut cs: Vec<&Analysed> =
                    ch.cycles.iter().filter(|c| c.motion == motion).collect();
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
        "Dynamic stiffness of the left cylinder: measured, sensors corrected (solid), raw (thin) and HIS model for the measured motion (dashed)",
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
