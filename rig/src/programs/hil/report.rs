//! The report of a hardware-in-the-loop run, from its recording alone: the
//! vehicle model is replayed with the recorded forces of the physical wheelset
//! (the same code, the same inputs: the loop's model states again), which gives
//! the run's indices; next to them the all-numerical prediction, the tracking
//! quality, the delay estimate over time, the energy indicator and the plots of
//! the offline scenario. Writes indices.json, prediction.json, history.csv,
//! report.md and the plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hisrig_model::scenario::Step;
use hisrig_model::vehicle::Vehicle;
use serde_json::json;

use super::prediction::{predict, scenario_run, vehicle_config};
use super::state::HilState;
use super::HilMeta;
use crate::plot::{self, Panel, Series};
use crate::scenario::{self, RunOutcome, Scenario, ScenarioFile, TrainChoice};
use hisrig_runtime::record::log::RunLog;
use hisrig_runtime::record::EventKind;

/// Width of the windows the delay is estimated over (s).
const DELAY_WINDOW_S: f64 = 2.0;

/// What the report says about a HIL run.
pub struct HilReport {
    /// The run's settings as recorded.
    pub meta: HilMeta,
    /// The indices of the run (replayed).
    pub hil: RunOutcome,
    /// The all-numerical prediction.
    pub prediction: RunOutcome,
    /// The run's indices.json.
    pub indices: serde_json::Value,
    /// Notes: what the report could not do, or a mismatch with the loop.
    pub notes: Vec<String>,
    /// Where it was written.
    pub out: PathBuf,
}

/// The scenario cycles of the run (`/hil/state` with a model time), in order.
fn scenario_rows(log: &RunLog) -> anyhow::Result<Vec<HilState>> {
    let mut rows: Vec<HilState> = log
        .topic::<HilState>()
        .map_err(|e| anyhow::anyhow!("/hil/state does not read back: {e}"))?
        .into_iter()
        .filter(|r| r.model_t_s.is_finite())
        .collect();
    rows.sort_by_key(|r| r.cycle);
    Ok(rows)
}

/// The delay of `measured` behind `command` (s): the lag that maximises the
/// cross-correlation of their increments (sharper than of the signals, which a
/// slow motion makes flat), refined by a parabola through its neighbours; `None`
/// when the command barely moves.
pub fn delay_by_correlation(command: &[f64], measured: &[f64], dt_s: f64) -> Option<f64> {
    let diff = |x: &[f64]| x.windows(2).map(|w| w[1] - w[0]).collect::<Vec<f64>>();
    let (command, measured) = (&diff(command)[..], &diff(measured)[..]);
    let n = command.len().min(measured.len());
    let max_lag = ((0.05 / dt_s) as usize).min(n / 2);
    if n < 20 || max_lag < 2 {
        return None;
    }
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (mc, mm) = (mean(&command[..n]), mean(&measured[..n]));
    let var: f64 = command[..n].iter().map(|c| (c - mc).powi(2)).sum();
    if !(var.is_finite() && var / n as f64 > 1e-18) {
        return None;
    }
    let corr = |lag: usize| -> f64 {
        (lag..n)
            .map(|k| (command[k - lag] - mc) * (measured[k] - mm))
            .sum::<f64>()
            / (n - lag) as f64
    };
    let c: Vec<f64> = (0..=max_lag).map(corr).collect();
    let (best, _) =
        c.iter().enumerate().fold(
            (0, f64::MIN),
            |(bi, bv), (i, &v)| if v > bv { (i, v) } else { (bi, bv) },
        );
    let frac = if best > 0 && best < max_lag {
        let (a, b, d) = (c[best - 1], c[best], c[best + 1]);
        let den = a - 2.0 * b + d;
        if den.abs() > 0.0 {
            0.5 * (a - d) / den
        } else {
            0.0
        }
    } else {
        0.0
    };
    Some((best as f64 + frac) * dt_s)
}

/// Replays the model with the recorded forces: the run's indices, and the
/// largest difference of the replayed roll angle from the recorded one (rad).
fn replay(
    file: &ScenarioFile,
    meta: &HilMeta,
    rows: &[HilState],
) -> anyhow::Result<(RunOutcome, f64)> {
    let ws = usize::from(meta.physical_wheelset - 1);
    let mut vehicle = Vehicle::new(&file.vehicle, &vehicle_config(file, Some(ws)))?;
    let mut run = scenario_run(file, meta.scenario, &vehicle)?;
    let mut worst = 0.0f64;
    for r in rows {
        vehicle.set_external_his_forces(ws, r.model_force_n());
        match run.step_vehicle(&mut vehicle) {
            Step::Stepped(s) => {
                if r.roll_rad.is_finite() {
                    worst = worst.max((s.roll_rad - r.roll_rad).abs());
                }
            }
            Step::Done => break,
            Step::Rejected { t_s } => anyhow::bail!("the replay was refused at t = {t_s} s"),
        }
    }
    Ok((run.finish()?, worst))
}

fn headline(o: &RunOutcome) -> Vec<(&'static str, f64)> {
    match o {
        RunOutcome::Ride(r) => vec![
            ("nmv_mean_mps2", r.comfort.nmv_mean),
            ("nmv_max_mps2", r.comfort.nmv_max),
            (
                "roll_max_deg",
                r.history
                    .roll_rad
                    .iter()
                    .fold(0.0f64, |m, x| m.max(x.abs()))
                    .to_degrees(),
            ),
        ],
        RunOutcome::Crosswind(r) => vec![("ui_max", r.ui_max), ("roll_max_deg", r.roll_max_deg)],
    }
}

/// The headline indices of the HIL run next to the prediction's: (key, HIL,
/// numerical).
fn versus(hil: &RunOutcome, prediction: &RunOutcome) -> Vec<(&'static str, f64, f64)> {
    headline(hil)
        .into_iter()
        .zip(headline(prediction))
        .map(|((k, h), (_, p))| (k, h, p))
        .collect()
}

/// Reads the run's settings, replays it, runs the prediction and writes the files.
pub fn write(mcap: &Path, log: &RunLog, out: &Path) -> anyhow::Result<HilReport> {
    let meta = HilMeta::from_log(log)?;
    let mut notes = Vec::new();
    let mut file = ScenarioFile::from_toml_str(&meta.scenario_toml, &meta.scenario_source)
        .map_err(|e| anyhow::anyhow!("the recorded scenario file does not load: {e}"))?;
    file.set_duration(meta.scenario, meta.duration_s)?;
    let rows = scenario_rows(log)?;
    if rows.is_empty() {
        anyhow::bail!("the run never started its scenario (no /hil/state with a model time)");
    }
    let dt = file.step_s(meta.scenario);
    let expected = (meta.duration_s / dt).round() as usize;
    let gaps = rows
        .windows(2)
        .filter(|w| w[1].cycle != w[0].cycle + 1)
        .count();
    if gaps > 0 {
        notes.push(format!(
            "the recording misses {gaps} stretches of scenario cycles: the replayed indices are not the run's"
        ));
    }
    let ran_s = rows.len() as f64 * dt;
    if rows.len() < expected {
        notes.push(format!(
            "the scenario stopped at {ran_s:.2} s of {:.2} s: the indices, and the prediction's, are those of the part that ran",
            meta.duration_s
        ));
    }
    let (hil, roll_diff) = replay(&file, &meta, &rows)?;
    if roll_diff > 1e-12 {
        notes.push(format!(
            "the replay differs from the loop's model by up to {roll_diff:.3e} rad of roll"
        ));
    }
    // The prediction's indices do not depend on the compensation.
    let section = hisrig_runtime::config::HilSection {
        physical_wheelset: meta.physical_wheelset,
        ..hisrig_runtime::config::HilSection::default()
    };
    let (prediction, _) = predict(
        &file,
        meta.scenario,
        &section,
        Some(rows.len()),
        &mut |_| {},
    )?;

    // Tracking over the scenario, both sides together.
    let mut q = super::quality::Quality::default();
    for r in &rows {
        q.observe(r.desired_m(), r.measured_m(), r.model_force_n());
    }
    let side =
        |i: usize, f: fn(&HilState, usize) -> f64| rows.iter().map(|r| f(r, i)).collect::<Vec<_>>();
    let commands = [
        side(0, |r, i| r.command_m()[i]),
        side(1, |r, i| r.command_m()[i]),
    ];
    let measured = [
        side(0, |r, i| r.measured_m()[i]),
        side(1, |r, i| r.measured_m()[i]),
    ];
    let delays: Vec<f64> = (0..2)
        .filter_map(|i| delay_by_correlation(&commands[i], &measured[i], dt))
        .collect();
    let estimated_delay_s = if delays.is_empty() {
        f64::NAN
    } else {
        delays.iter().sum::<f64>() / delays.len() as f64
    };
    let last = rows.last().copied().unwrap_or(HilState::UNKNOWN);
    let train = TrainChoice(hisrig_model::vehicle::TrainType::His);
    let mut indices = scenario::indices_json(&file, meta.scenario, train, &hil, f64::NAN);
    let pred_json = scenario::indices_json(&file, meta.scenario, train, &prediction, f64::NAN);
    let finite = |x: f64| if x.is_finite() { json!(x) } else { json!(null) };
    let mut compare = serde_json::Map::new();
    for (k, h, p) in versus(&hil, &prediction) {
        compare.insert(
            k.into(),
            json!({"hil": finite(h), "numerical": finite(p), "difference_ratio": finite(h / p - 1.0)}),
        );
    }
    if let Some(obj) = indices.as_object_mut() {
        obj.insert("config".into(), json!("hil"));
        obj.insert(
            "tracking_rms_error_ratio".into(),
            finite(q.rms_error_ratio()),
        );
        obj.insert(
            "tracking_peak_error_ratio".into(),
            finite(q.peak_error_ratio()),
        );
        obj.insert("estimated_delay_s".into(), finite(estimated_delay_s));
        obj.insert(
            "compensator_delay_s".into(),
            finite(0.5 * (last.estimated_delay_left_s + last.estimated_delay_right_s)),
        );
        // The loop's own indicator (measured forces), as recorded.
        obj.insert("energy_added_j".into(), finite(last.energy_added_j));
        obj.insert("energy_absorbed_j".into(), finite(last.energy_dissipated_j));
        obj.insert(
            "energy_added_ratio".into(),
            finite(last.energy_added_j / last.energy_dissipated_j),
        );
        obj.insert(
            "hil".into(),
            json!({
                "compensation": meta.compensation,
                "physical_wheelset": meta.physical_wheelset,
                "device": meta.device,
                "window_s": [0.0, ran_s],
                "scenario_duration_s": meta.duration_s,
                "default_duration_s": meta.default_duration_s,
                "replay_roll_difference_rad": roll_diff,
            }),
        );
        obj.insert(
            "versus_numerical".into(),
            serde_json::Value::Object(compare),
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    std::fs::write(
        out.join("indices.json"),
        serde_json::to_string_pretty(&indices)?,
    )?;
    std::fs::write(
        out.join("prediction.json"),
        serde_json::to_string_pretty(&pred_json)?,
    )?;
    figures(out, &meta, &hil, &prediction, &rows, dt)?;
    let report = HilReport {
        meta,
        hil,
        prediction,
        indices,
        notes,
        out: out.to_path_buf(),
    };
    std::fs::write(out.join("report.md"), markdown(&report, mcap, log))?;
    Ok(report)
}

fn figures(
    out: &Path,
    meta: &HilMeta,
    hil: &RunOutcome,
    prediction: &RunOutcome,
    rows: &[HilState],
    dt: f64,
) -> anyhow::Result<()> {
    let label = format!("HIL ({})", meta.compensation);
    match (hil, prediction) {
        (RunOutcome::Ride(h), RunOutcome::Ride(p)) => scenario::figures::nmv_floor(
            &out.join("nmv_floor.png"),
            &[
                ("numerical".into(), p.as_ref()),
                (label.clone(), h.as_ref()),
            ],
        )?,
        (RunOutcome::Crosswind(h), RunOutcome::Crosswind(p)) => scenario::figures::crosswind(
            &out.join("crosswind.png"),
            &[
                ("numerical".into(), p.as_ref()),
                (label.clone(), h.as_ref()),
            ],
        )?,
        _ => {}
    }
    // Tracking and delay over time, decimated to about 5000 points.
    let every = (rows.len() / 5000).max(1);
    let pick = |f: &dyn Fn(&HilState) -> f64| -> (Vec<f64>, Vec<f64>) {
        rows.iter()
            .step_by(every)
            .map(|r| (r.model_t_s, f(r)))
            .unzip()
    };
    let series = |name: &str, f: &dyn Fn(&HilState) -> f64, colour: usize, dashed: bool| {
        let (x, y) = pick(f);
        Series {
            label: name.into(),
            x,
            y,
            colour: Some(colour),
            dashed,
            ..Default::default()
        }
    };
    let mut panels = Vec::new();
    for (i, side) in ["left", "right"].into_iter().enumerate() {
        panels.push(Panel {
            title: format!("{side} stroke: desired and measured"),
            x_label: "model time [s]".into(),
            y_label: "stroke [mm]".into(),
            series: vec![
                series("desired", &|r| r.desired_m()[i] * 1e3, 0, false),
                series("measured", &|r| r.measured_m()[i] * 1e3, 1, true),
            ],
            ..Default::default()
        });
    }
    panels.push(Panel {
        title: "tracking error (desired - measured)".into(),
        x_label: "model time [s]".into(),
        y_label: "error [mm]".into(),
        series: vec![
            series("left", &|r| r.tracking_error_m()[0] * 1e3, 0, false),
            series("right", &|r| r.tracking_error_m()[1] * 1e3, 1, false),
        ],
        ..Default::default()
    });
    // Delay: the compensator's estimate, and the correlation estimate per window.
    let window = ((DELAY_WINDOW_S / dt) as usize).max(20);
    let (mut wx, mut wy) = (Vec::new(), Vec::new());
    for chunk in rows.chunks(window) {
        let c: Vec<f64> = chunk.iter().map(|r| r.command_m()[0]).collect();
        let m: Vec<f64> = chunk.iter().map(|r| r.measured_m()[0]).collect();
        if let Some(d) = delay_by_correlation(&c, &m, dt) {
            wx.push(chunk[chunk.len() / 2].model_t_s);
            wy.push(d * 1e3);
        }
    }
    panels.push(Panel {
        title: "actuator delay estimate (left)".into(),
        x_label: "model time [s]".into(),
        y_label: "delay [ms]".into(),
        series: vec![
            series("compensator", &|r| r.estimated_delay_s()[0] * 1e3, 0, false),
            Series {
                label: format!("correlation over {DELAY_WINDOW_S} s"),
                x: wx,
                y: wy,
                colour: Some(1),
                ..Default::default()
            },
        ],
        ..Default::default()
    });
    panels.push(Panel {
        title: "energy indicator".into(),
        x_label: "model time [s]".into(),
        y_label: "energy [J]".into(),
        series: vec![
            series("added by the loop", &|r| r.energy_added_j, 0, false),
            series(
                "absorbed by the prototype",
                &|r| r.energy_dissipated_j,
                1,
                false,
            ),
        ],
        ..Default::default()
    });
    plot::write_png(
        &out.join("tracking.png"),
        &format!(
            "HIL tracking: {} ({})",
            meta.scenario.name(),
            meta.compensation
        ),
        &panels,
        2,
        1400,
        1200,
    )?;
    Ok(())
}

fn markdown(r: &HilReport, mcap: &Path, log: &RunLog) -> String {
    let mut s = String::new();
    let m = &r.meta;
    let _ = writeln!(s, "# HIL run: {} scenario\n", m.scenario.name());
    let _ = writeln!(s, "Recording: `{}`\n", mcap.display());
    let ran = r
        .indices
        .pointer("/hil/window_s/1")
        .and_then(|v| v.as_f64())
        .unwrap_or(f64::NAN);
    let _ = writeln!(
        s,
        "- physical wheelset {} on `{}`, compensation `{}`\n- window: 0 to {ran:.1} s of simulated time (scenario set to {:.1} s; its default is {:.1} s)\n",
        m.physical_wheelset, m.device, m.compensation, m.duration_s, m.default_duration_s
    );
    let _ = writeln!(s, "## Indices against the all-numerical prediction\n");
    let _ = writeln!(
        s,
        "| index | HIL | numerical | difference |\n|---|---|---|---|"
    );
    for (k, h, p) in versus(&r.hil, &r.prediction) {
        let _ = writeln!(
            s,
            "| {k} | {h:.4} | {p:.4} | {:+.2} % |",
            100.0 * (h / p - 1.0)
        );
    }
    let g = |k: &str| {
        r.indices
            .get(k)
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN)
    };
    let _ = writeln!(s, "\n## Tracking\n");
    let _ = writeln!(
        s,
        "- RMS error / desired RMS: {:.4}\n- peak error / desired RMS: {:.4}\n- actuator delay (command to measured, correlation): {:.2} ms; compensator's last estimate {:.2} ms\n- energy added by the loop: {:.3} J against {:.3} J absorbed by the prototype (ratio {:.3})\n",
        g("tracking_rms_error_ratio"),
        g("tracking_peak_error_ratio"),
        g("estimated_delay_s") * 1e3,
        g("compensator_delay_s") * 1e3,
        g("energy_added_j"),
        g("energy_absorbed_j"),
        g("energy_added_ratio"),
    );
    let _ = writeln!(
        s,
        "Plots: `tracking.png` (strokes, error, delay, energy) and the scenario's `{}`.\n",
        match m.scenario {
            Scenario::Ride => "nmv_floor.png",
            Scenario::Crosswind => "crosswind.png",
        }
    );
    let _ = writeln!(s, "## Safety events\n");
    for e in log
        .events
        .iter()
        .filter(|e| e.kind != EventKind::StateChange)
    {
        let _ = writeln!(s, "- {:.3} s {}: {}", e.t_s, e.kind, e.text);
    }
    if !r.notes.is_empty() {
        let _ = writeln!(s, "\n## Notes\n");
        for n in &r.notes {
            let _ = writeln!(s, "- {n}");
        }
    }
    s
}

/// Prints the indices next to the prediction, and the tracking figures.
pub fn print(r: &HilReport) {
    println!(
        "{:<16} {:>10} {:>10} {:>9}",
        "index", "HIL", "numerical", "diff"
    );
    for (k, h, p) in versus(&r.hil, &r.prediction) {
        println!(
            "{k:<16} {h:>10.4} {p:>10.4} {:>+8.2}%",
            100.0 * (h / p - 1.0)
        );
    }
    let g = |k: &str| {
        r.indices
            .get(k)
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN)
    };
    println!(
        "tracking: RMS error {:.4}, peak {:.4} of the desired RMS; delay {:.2} ms; energy added {:.3} of absorbed",
        g("tracking_rms_error_ratio"),
        g("tracking_peak_error_ratio"),
        g("estimated_delay_s") * 1e3,
        g("energy_added_ratio")
    );
    for n in &r.notes {
        println!("note: {n}");
    }
}
