//! One offline scenario run: the run itself, `indices.json`, the time history and
//! the plots of `hisrig sim`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context;
use hisrig_model::scenario::{run_crosswind, run_ride, CrosswindResult, RideResult};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

use super::{figures, ScenarioFile, TrainChoice};
use crate::exit::CommandError;
use crate::run_dir;

/// The two scenarios.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenario {
    /// Ride comfort on ERRI B176 irregularities (N_MV over the floor).
    Ride,
    /// Crosswind gust (unloading index of the front bogie, car body roll).
    Crosswind,
}

impl Scenario {
    /// Name in files.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::Ride => "ride",
            Scenario::Crosswind => "crosswind",
        }
    }
}

/// What one run gave.
#[derive(Debug, Clone)]
pub enum RunOutcome {
    /// A ride run.
    Ride(Box<RideResult>),
    /// A crosswind run.
    Crosswind(Box<CrosswindResult>),
}

/// Runs `scenario` for `train` with the file's settings; `progress` gets the
/// fraction done.
pub fn run_one(
    file: &ScenarioFile,
    scenario: Scenario,
    train: TrainChoice,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<RunOutcome> {
    let config = train.config(&file.his);
    Ok(match scenario {
        Scenario::Ride => RunOutcome::Ride(Box::new(run_ride(
            &file.vehicle,
            &config,
            &file.ride,
            progress,
        )?)),
        Scenario::Crosswind => RunOutcome::Crosswind(Box::new(run_crosswind(
            &file.vehicle,
            &config,
            &file.wind,
            &file.crosswind,
            progress,
        )?)),
    })
}

/// The indices of a run as `indices.json` holds them.
pub fn indices_json(
    file: &ScenarioFile,
    scenario: Scenario,
    train: TrainChoice,
    outcome: &RunOutcome,
    wall_s: f64,
) -> serde_json::Value {
    let common = json!({
        "scenario": scenario.name(),
        "config": train.name(),
        "speed_km_h": file.vehicle.speed_km_h,
        "config_source": file.source,
        "wall_s": wall_s,
    });
    let mut v = match outcome {
        RunOutcome::Ride(r) => json!({
            "nmv_mean_mps2": r.comfort.nmv_mean,
            "nmv_per_point_mps2": r.nmv_per_point.iter().map(|p| p.nmv).collect::<Vec<_>>(),
            "nmv_max_mps2": r.comfort.nmv_max,
            "points": r.layout.points().iter().zip(&r.nmv_per_point).map(|(p, n)| json!({
                "x_m": p.x_m, "y_m": p.y_m, "nmv": n.nmv,
                "ax95_mps2": n.ax95_mps2, "ay95_mps2": n.ay95_mps2, "az95_mps2": n.az95_mps2,
            })).collect::<Vec<_>>(),
            "settings": {
                "duration_s": r.steps as f64 * file.ride.step_s,
                "step_s": file.ride.step_s,
                "track_level": r.track.level,
                "track_seed": r.track.seed,
                "track_band_m": [r.track.band_m.min_wavelength_m, r.track.band_m.max_wavelength_m],
                "discard_s": file.ride.discard_s,
                "wb": file.ride.wb,
                "comfort_windows": r.nmv_per_point.first().map_or(0, |p| p.windows),
                "floor_points": r.layout.len(),
                "lateral_channel": "specific force: a_y + g sin(roll)",
            },
        }),
        RunOutcome::Crosswind(r) => json!({
            "ui_max": r.ui_max,
            "roll_max_deg": r.roll_max_deg,
            "settings": {
                "duration_s": r.steps as f64 * file.crosswind.step_s,
                "step_s": file.crosswind.step_s,
                "gust": file.wind.gust,
                "aero": file.wind.aero,
                "load_form": file.wind.aero.load_form.name(),
                "ui_filter": "2nd-order Butterworth low-pass at 2 Hz, causal",
                "ui_bogie": "front (wheelsets 1 and 2), windward side",
            },
        }),
    };
    if let (Some(obj), Some(c)) = (v.as_object_mut(), common.as_object()) {
        for (k, x) in c {
            obj.insert(k.clone(), x.clone());
        }
    }
    v
}

/// Writes a run's folder: `indices.json`, `history.csv` and its plots.
pub fn write_run(
    dir: &Path,
    file: &ScenarioFile,
    scenario: Scenario,
    train: TrainChoice,
    outcome: &RunOutcome,
    wall_s: f64,
) -> anyhow::Result<()> {
    let indices = indices_json(file, scenario, train, outcome, wall_s);
    let path = dir.join("indices.json");
    std::fs::write(&path, serde_json::to_string_pretty(&indices)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let path = dir.join("history.csv");
    let mut w = csv::Writer::from_path(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    match outcome {
        RunOutcome::Ride(r) => {
            let h = &r.history;
            w.write_record([
                "t_s",
                "roll_rad",
                "ay_centre_mps2",
                "az_centre_mps2",
                "az_front_mps2",
            ])?;
            for i in 0..h.t_s.len() {
                w.write_record(
                    [
                        h.t_s[i],
                        h.roll_rad[i],
                        h.ay_centre_mps2[i],
                        h.az_centre_mps2[i],
                        h.az_front_mps2[i],
                    ]
                    .map(|x| x.to_string()),
                )?;
            }
            figures::nmv_floor(&dir.join("nmv_floor.png"), &[(train.name(), r.as_ref())])?;
        }
        RunOutcome::Crosswind(r) => {
            let h = &r.history;
            w.write_record(["t_s", "wind_mps", "side_force_n", "roll_rad", "ui"])?;
            for i in 0..h.t_s.len() {
                w.write_record(
                    [
                        h.t_s[i],
                        h.wind_mps[i],
                        h.side_force_n[i],
                        h.roll_rad[i],
                        h.ui[i],
                    ]
                    .map(|x| x.to_string()),
                )?;
            }
            figures::crosswind(&dir.join("crosswind.png"), &[(train.name(), r.as_ref())])?;
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// A progress bar over a fraction (hidden when stderr is not a terminal).
pub fn fraction_bar(message: String) -> ProgressBar {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{msg:<24} [{bar:40}] {percent:>3}%  eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(message);
    bar
}

/// `hisrig sim ride|crosswind`.
pub fn command(
    scenario: Scenario,
    config: Option<&Path>,
    train: &str,
    duration_s: Option<f64>,
    out: Option<&Path>,
) -> Result<(), CommandError> {
    let train = TrainChoice::parse(train)?;
    let mut file = ScenarioFile::load(config)?;
    if let Some(d) = duration_s {
        file.set_duration(scenario, d)
            .map_err(|e| CommandError::Usage(format!("--duration-s: {e}")))?;
    }
    let out: PathBuf = out.map(Path::to_path_buf).unwrap_or_else(|| {
        run_dir::default_path(&format!("sim-{}-{}", scenario.name(), train.name()))
    });
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;
    let bar = fraction_bar(format!("{} {}", scenario.name(), train.name()));
    let start = Instant::now();
    let outcome = run_one(&file, scenario, train, &mut |f| {
        bar.set_position((f * 1000.0) as u64)
    })
    .map_err(CommandError::Failed)?;
    bar.finish_and_clear();
    let wall_s = start.elapsed().as_secs_f64();
    run_dir::create(&out)?;
    write_run(&out, &file, scenario, train, &outcome, wall_s).map_err(CommandError::Failed)?;
    match &outcome {
        RunOutcome::Ride(r) => println!(
            "{} ride: N_MV mean {:.3} (max {:.3} at point {}) over {} floor points, {:.0} s simulated in {:.1} s",
            train.name(),
            r.comfort.nmv_mean,
            r.comfort.nmv_max,
            r.comfort.worst_point,
            r.layout.len(),
            r.steps as f64 * file.ride.step_s,
            wall_s
        ),
        RunOutcome::Crosswind(r) => println!(
            "{} crosswind: UI max {:.3}, roll max {:.3} deg, {:.0} s simulated in {:.1} s",
            train.name(),
            r.ui_max,
            r.roll_max_deg,
            r.steps as f64 * file.crosswind.step_s,
            wall_s
        ),
    }
    println!("run folder: {}", out.display());
    Ok(())
}
