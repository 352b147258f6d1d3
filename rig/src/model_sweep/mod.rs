//! `hisrig model sweep`: virtual roll/heave characterisation of an HIS unit on the
//! numerical model, as the rig will do it physically.

mod figures;
mod files;
mod plan;
mod simulate;

pub use plan::SweepPlan;
pub use simulate::{simulate, CycleResult, MotionRecord, SweepResult};

use crate::cli::{CliError, SweepArgs};
use crate::run_dir;

/// Runs the command: validates everything first (nothing is written on bad input),
/// then simulates, writes the run folder and prints the summary.
pub fn command(args: &SweepArgs) -> Result<(), CliError> {
    let plan = SweepPlan::from_args(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("model-sweep"));
    run_dir::check_usable(&out).map_err(|e| CliError::Usage(e.to_string()))?;
    for warning in plan.warnings() {
        tracing::warn!("{warning}");
    }

    let result = simulate(&plan, true)?;
    for cycle in &result.cycles {
        for (name, count) in &cycle.limit_counts {
            tracing::warn!(
                "{} {} Hz: {name} in {count} of {} samples; the model clamped there, so \
                 figures at this frequency are beyond its physical range",
                cycle.motion,
                cycle.freq_hz,
                cycle.samples
            );
        }
    }

    run_dir::create(&out)?;
    files::write_all(&out, &plan, &result)?;
    figures::write_all(&out, &result)?;
    print_summary(&result);
    println!("run folder: {}", out.display());
    Ok(())
}

fn print_summary(result: &SweepResult) {
    println!(
        "{:<6} {:>8} {:>12} {:>14} {:>14} {:>10} {:>12}",
        "motion", "freq_hz", "peak_kN", "K'_kN/mm", "K''_kN/mm", "loss_deg", "energy_J"
    );
    for c in &result.cycles {
        let l = &c.left;
        println!(
            "{:<6} {:>8} {:>12.3} {:>14.4} {:>14.4} {:>10.1} {:>12.3}",
            c.motion.name(),
            c.freq_hz,
            l.peak_force_n / 1e3,
            l.k_storage_n_per_m / 1e6,
            l.k_loss_n_per_m / 1e6,
            l.loss_angle_deg,
            l.energy_per_cycle_j
        );
    }
}
