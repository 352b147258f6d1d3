//! The run folder's PNG figures: hysteresis loops, first-cycle force histories and
//! dynamic stiffness against frequency.

use std::path::Path;

use hisrig_model::signals::Motion;

use super::{CycleResult, SweepResult};
use crate::plot::{write_png, Panel, Series};

/// Writes `hysteresis.png`, `first_cycle.png` and `dynamic_stiffness.png` into `dir`.
pub fn write_all(dir: &Path, result: &SweepResult) -> anyhow::Result<()> {
    hysteresis(dir, result)?;
    first_cycle(dir, result)?;
    dynamic_stiffness(dir, result)?;
    Ok(())
}

fn freq_label(f: f64) -> String {
    format!("{f} Hz")
}

fn record_of(result: &SweepResult, motion: Motion) -> Option<&super::MotionRecord> {
    result.records.iter().find(|r| r.signal.motion() == motion)
}

fn hysteresis(dir: &Path, result: &SweepResult) -> anyhow::Result<()> {
    let mut panels = Vec::new();
    for record in &result.records {
        let motion = record.signal.motion();
        let series = result
            .cycles
            .iter()
            .filter(|c| c.motion == motion)
            .map(|c| {
                let cyc = &record.samples[c.last_cycle.clone()];
                Series {
                    label: freq_label(c.freq_hz),
                    x: cyc.iter().map(|s| s.input.strokes.z_l_m * 1e3).collect(),
                    y: cyc.iter().map(|s| -s.output.f_l_n / 1e3).collect(),
                    ..Default::default()
                }
            })
            .collect();
        panels.push(Panel {
            title: format!("{motion}: left cylinder, last full cycle"),
            x_label: "stroke z_L [mm]".into(),
            y_label: "applied force -F_L [kN]".into(),
            series,
            log_x: false,
        });
    }
    let cols = panels.len();
    write_png(
        &dir.join("hysteresis.png"),
        "Force-displacement hysteresis loops",
        &panels,
        cols,
        800 * cols as u32,
        700,
    )?;
    Ok(())
}

fn first_cycle(dir: &Path, result: &SweepResult) -> anyhow::Result<()> {
    let first_motion = result.records.first().map(|r| r.signal.motion());
    let freqs: Vec<f64> = result
        .cycles
        .iter()
        .filter(|c| Some(c.motion) == first_motion)
        .map(|c| c.freq_hz)
        .collect();
    let panels: Vec<Panel> = freqs
        .iter()
        .enumerate()
        .map(|(i, &f)| {
            let series = Motion::ALL
                .iter()
                .filter_map(|&m| {
                    let record = record_of(result, m)?;
                    let c: &CycleResult = result.cycles.iter().filter(|c| c.motion == m).nth(i)?;
                    let cyc = &record.samples[c.first_cycle.clone()];
                    let t0 = cyc.first()?.input.segment_t_s;
                    Some(Series {
                        label: m.name().into(),
                        x: cyc.iter().map(|s| (s.input.segment_t_s - t0) * f).collect(),
                        y: cyc.iter().map(|s| -s.output.f_l_n / 1e3).collect(),
                        ..Default::default()
                    })
                })
                .collect();
            Panel {
                title: freq_label(f),
                x_label: "time in cycle [periods]".into(),
                y_label: "applied force -F_L [kN]".into(),
                series,
                log_x: false,
            }
        })
        .collect();
    let cols = panels.len().clamp(1, 3);
    let rows = panels.len().div_ceil(cols).max(1);
    write_png(
        &dir.join("first_cycle.png"),
        "First full-amplitude cycle: roll (elastic) against heave (dissipative), left cylinder",
        &panels,
        cols,
        560 * cols as u32,
        120 + 420 * rows as u32,
    )?;
    Ok(())
}

fn dynamic_stiffness(dir: &Path, result: &SweepResult) -> anyhow::Result<()> {
    type Pick = fn(&CycleResult) -> f64;
    let quantities: [(&str, &str, Pick); 4] = [
        ("Storage stiffness K'", "K' [kN/mm]", |c| {
            c.left.k_storage_n_per_m / 1e6
        }),
        ("Loss stiffness K''", "K'' [kN/mm]", |c| {
            c.left.k_loss_n_per_m / 1e6
        }),
        ("Loss angle", "loss angle [deg]", |c| c.left.loss_angle_deg),
        ("Energy dissipated per cycle", "energy [J]", |c| {
            c.left.energy_per_cycle_j
        }),
    ];
    let panels: Vec<Panel> = quantities
        .iter()
        .map(|(title, y_label, pick)| Panel {
            title: (*title).into(),
            x_label: "frequency [Hz]".into(),
            y_label: (*y_label).into(),
            series: result
                .records
                .iter()
                .map(|r| {
                    let m = r.signal.motion();
                    let mut cs: Vec<&CycleResult> =
                        result.cycles.iter().filter(|c| c.motion == m).collect();
                    // Frequencies may have been given in any order.
                    cs.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
                    Series {
                        label: m.name().into(),
                        x: cs.iter().map(|c| c.freq_hz).collect(),
                        y: cs.iter().map(|c| pick(c)).collect(),
                        ..Default::default()
                    }
                })
                .collect(),
            log_x: true,
        })
        .collect();
    write_png(
        &dir.join("dynamic_stiffness.png"),
        "Dynamic stiffness of the left cylinder (first harmonic, last full cycle)",
        &panels,
        2,
        1400,
        1000,
    )?;
    Ok(())
}
