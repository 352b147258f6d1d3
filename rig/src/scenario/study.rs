//! `hisrig study`: the nine train types and the HIS layout through both scenarios,
//! in parallel over the CPUs, with the table and the plots that compare them.

use std::path::Path;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};

use super::run::{indices_json, run_one, write_run, RunOutcome, Scenario};
use super::{figures, ScenarioFile, TrainChoice};
use crate::exit::CommandError;
use crate::run_dir;

pub use super::StudyRow;

/// The configurations shown side by side.
pub const FOUR_WAY: [&str; 4] = ["type1", "type5", "type9", "his"];

/// `hisrig study --out DIR`.
pub fn command(
    config: Option<&Path>,
    out: Option<&Path>,
    ride_duration_s: Option<f64>,
    jobs: Option<usize>,
) -> Result<(), CommandError> {
    let mut file = ScenarioFile::load(config)?;
    if let Some(d) = ride_duration_s {
        file.set_duration(Scenario::Ride, d)
            .map_err(|e| CommandError::Usage(format!("--ride-duration-s: {e}")))?;
    }
    let cpus = hisrig_runtime::rt::sched::cpu_count();
    let jobs = match jobs {
        Some(0) => return Err(CommandError::Usage("--jobs = 0: must be at least 1".into())),
        Some(j) => j,
        None => cpus,
    };
    let out = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| run_dir::default_path("study"));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;

    let trains = TrainChoice::all();
    let work: Vec<(TrainChoice, Scenario)> = trains
        .iter()
        .flat_map(|&t| [(t, Scenario::Ride), (t, Scenario::Crosswind)])
        .collect();
    // Progress in simulated milliseconds, summed over the runs.
    let total_ms: f64 = work.iter().map(|w| file.duration_s(w.1) * 1000.0).sum();
    let done_ms: Vec<AtomicU64> = work.iter().map(|_| AtomicU64::new(0)).collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<(RunOutcome, f64)>>> =
        Mutex::new(work.iter().map(|_| None).collect());
    let failure: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    let bar = ProgressBar::new(total_ms as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "study: {msg} [{bar:40}] {percent:>3}% of the simulated time, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let start = Instant::now();
    std::thread::scope(|scope| {
        let workers: Vec<_> = (0..jobs.min(work.len()))
            .map(|_| {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(train, scenario)) = work.get(i) else {
                        break;
                    };
                    // After a failure the rest would be wasted work.
                    if failure.lock().map(|f| f.is_some()).unwrap_or(true) {
                        break;
                    }
                    let ms = file.duration_s(scenario) * 1000.0;
                    let t0 = Instant::now();
                    let r = run_one(&file, scenario, train, &mut |f| {
                        done_ms[i].store((f * ms) as u64, Ordering::Relaxed)
                    });
                    match r {
                        Ok(o) => {
                            if let Ok(mut v) = results.lock() {
                                v[i] = Some((o, t0.elapsed().as_secs_f64()));
                            }
                        }
                        Err(e) => {
                            if let Ok(mut f) = failure.lock() {
                                *f = Some(e.context(format!(
                                    "{} {}",
                                    train.name(),
                                    scenario.name()
                                )));
                            }
                        }
                    }
                })
            })
            .collect();
        while !workers.iter().all(|w| w.is_finished()) {
            let started = next.load(Ordering::Relaxed).min(work.len());
            bar.set_message(format!(
                "{started}/{} runs started, {jobs} at a time",
                work.len()
            ));
            bar.set_position(done_ms.iter().map(|d| d.load(Ordering::Relaxed)).sum());
            std::thread::sleep(Duration::from_millis(200));
        }
    });
    bar.finish_and_clear();
    let wall_s = start.elapsed().as_secs_f64();
    if let Some(e) = failure.into_inner().ok().flatten() {
        return Err(CommandError::Failed(e));
    }
    let results: Vec<(RunOutcome, f64)> = results
        .into_inner()
        .map_err(|_| CommandError::Failed(anyhow::anyhow!("a study worker panicked")))?
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| CommandError::Failed(anyhow::anyhow!("a study run did not finish")))?;

    run_dir::create(&out)?;
    write_all(&out, &file, &trains, &work, &results, wall_s, jobs).map_err(CommandError::Failed)?;
    println!(
        "study: {} runs ({} ride of {} s, {} crosswind of {} s) in {:.1} s on {jobs} threads",
        work.len(),
        trains.len(),
        file.ride.duration_s,
        trains.len(),
        file.crosswind.duration_s,
        wall_s
    );
    println!("run folder: {}", out.display());
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn write_all(
    out: &Path,
    file: &ScenarioFile,
    trains: &[TrainChoice],
    work: &[(TrainChoice, Scenario)],
    results: &[(RunOutcome, f64)],
    wall_s: f64,
    jobs: usize,
) -> anyhow::Result<()> {
    let runs = out.join("runs");
    for ((train, scenario), (outcome, run_wall_s)) in work.iter().zip(results) {
        let dir = runs.join(format!("{}-{}", train.name(), scenario.name()));
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create {}", dir.display()))?;
        write_run(&dir, file, *scenario, *train, outcome, *run_wall_s)?;
    }
    let pick = |train: &TrainChoice| {
        let mut nmv = f64::NAN;
        let (mut ui, mut roll) = (f64::NAN, f64::NAN);
        for ((t, _), (o, _)) in work.iter().zip(results) {
            if t == train {
                match o {
                    RunOutcome::Ride(r) => nmv = r.comfort.nmv_mean,
                    RunOutcome::Crosswind(r) => {
                        ui = r.ui_max;
                        roll = r.roll_max_deg;
                    }
                }
            }
        }
        (nmv, ui, roll)
    };
    let base = trains
        .iter()
        .find(|t| t.name() == "type5")
        .map(pick)
        .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let change = |v: f64, b: f64| (v / b - 1.0) * 100.0;
    let rows: Vec<StudyRow> = trains
        .iter()
        .map(|t| {
            let (nmv, ui, roll) = pick(t);
            StudyRow {
                config: t.name(),
                nmv_mean: nmv,
                ui_max: ui,
                roll_max_deg: roll,
                nmv_change_pct: change(nmv, base.0),
                ui_change_pct: change(ui, base.1),
                roll_change_pct: change(roll, base.2),
            }
        })
        .collect();
    let path = out.join("study.csv");
    let mut w = csv::Writer::from_path(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for r in &rows {
        w.serialize(r)?;
    }
    w.flush()?;
    let summary = serde_json::json!({
        "wall_s": wall_s,
        "jobs": jobs,
        "runs": work.iter().zip(results).map(|((t, s), (o, run_wall))| {
            indices_json(file, *s, *t, o, *run_wall)
        }).collect::<Vec<_>>(),
    });
    std::fs::write(
        out.join("study.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;

    figures::study_grid(&out.join("study_grid.png"), &rows)?;
    figures::study_comparison(&out.join("study_comparison.png"), &rows, &FOUR_WAY)?;
    let ride_of = |name: &str| {
        work.iter()
            .zip(results)
            .find_map(|((t, _), (o, _))| match o {
                RunOutcome::Ride(r) if t.name() == name => Some((name.to_string(), r.as_ref())),
                _ => None,
            })
    };
    let cross_of = |name: &str| {
        work.iter()
            .zip(results)
            .find_map(|((t, _), (o, _))| match o {
                RunOutcome::Crosswind(r) if t.name() == name => {
                    Some((name.to_string(), r.as_ref()))
                }
                _ => None,
            })
    };
    let rides: Vec<_> = FOUR_WAY.iter().filter_map(|n| ride_of(n)).collect();
    figures::nmv_floor(&out.join("study_nmv_floor.png"), &rides)?;
    let crosses: Vec<_> = FOUR_WAY.iter().filter_map(|n| cross_of(n)).collect();
    figures::crosswind(&out.join("study_roll.png"), &crosses)?;
    Ok(())
}
