//! `hisrig model sweep`: virtual roll/heave characterisation of an HIS unit on the
//! numerical model, as the rig will do it physically.

mod figures;
mod files;
mod plan;
mod simulate;

pub use plan::SweepPlan;
pub use simulate::{simulate, CycleResult, MotionRecord, SweepResult};

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};

use crate::exit::CommandError;
use crate::run_dir;

/// Runs `hisrig model ...`.
pub fn command(cmd: &ModelCommand) -> Result<(), CommandError> {
    match cmd {
        ModelCommand::Sweep(args) => sweep_command(args),
    }
}

/// Runs the command: validates everything first (nothing is written on bad input),
/// then simulates, writes the run folder and prints the summary.
pub fn sweep_command(args: &SweepArgs) -> Result<(), CommandError> {
    let plan = SweepPlan::from_args(args)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("model-sweep"));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;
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

#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Characterise an HIS unit virtually: roll and heave stepped-sine sweeps on the
    /// numerical model, written as CSV histories, a summary and PNG plots.
    Sweep(SweepArgs),
}

/// Which motions a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MotionChoice {
    /// Roll only (z_R = -z_L).
    Roll,
    /// Heave only (z_R = z_L).
    Heave,
    /// Roll, then heave.
    Both,
}

/// Arguments of `hisrig model sweep`.
#[derive(Debug, Clone, Args)]
// Negative values must reach validation (and its clear message), not clap's
// "unexpected argument".
#[command(allow_negative_numbers = true)]
pub struct SweepArgs {
    /// Motion: roll (z_R = -z_L), heave (z_R = z_L) or both (roll, then heave).
    #[arg(long, value_enum, default_value_t = MotionChoice::Both)]
    pub motion: MotionChoice,
    /// Stroke amplitude of each side (mm, peak).
    #[arg(long, default_value_t = 2.0, value_name = "MM")]
    pub amplitude_mm: f64,
    /// Frequencies of the stepped sine, comma-separated (Hz), run in the order given.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0.5,1,2,4,8",
        value_name = "LIST"
    )]
    pub freqs: Vec<f64>,
    /// Full-amplitude cycles per frequency; the last one is analysed.
    #[arg(long, default_value_t = 5, value_name = "N")]
    pub cycles: u32,
    /// Cycles of the smooth fade-in and fade-out around each frequency's full cycles.
    #[arg(long, default_value_t = 1.0, value_name = "N")]
    pub fade_cycles: f64,
    /// HIS parameters: a TOML file with a [his] table (missing keys take the defaults).
    #[arg(long, value_name = "FILE.toml")]
    pub params: Option<PathBuf>,
    /// Step rate of the model (Hz), as the real-time loop would run it.
    #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
    pub rate_hz: f64,
    /// Run folder to create (must not exist or be empty) [default: runs/model-sweep-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}
