//! `hisrig sim ride|crosswind` and `hisrig study`: the study's offline scenarios
//! on the vehicle model (no rig); the scenarios themselves are in `scenario`.

use std::path::PathBuf;

use clap::Args;

use crate::exit::CommandError;
use crate::scenario;

/// Arguments of `hisrig sim`.
#[derive(Debug, Clone, Args)]
pub struct SimArgs {
    /// Which scenario.
    #[arg(value_enum)]
    pub scenario: scenario::Scenario,
    /// Train configuration: 1..9 (the study's types; 5 is the standard car) or
    /// his (soft springs as Type 1, one HIS unit per wheelset).
    #[arg(long = "type", value_name = "1..9|his")]
    pub train: String,
    /// TOML file with any of [vehicle], [his], [ride], [crosswind], [gust],
    /// [aero]; missing tables and keys take their defaults.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Simulated time [default: 300 s ride, 20 s crosswind].
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Run folder [default: runs/sim-<scenario>-<type>-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Arguments of `hisrig study`.
#[derive(Debug, Clone, Args)]
pub struct StudyArgs {
    /// Run folder [default: runs/study-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Scenario file, as for `hisrig sim`.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Simulated time of each ride run [default: the file's, 300 s].
    #[arg(long, value_name = "S")]
    pub ride_duration_s: Option<f64>,
    /// Runs at a time [default: one per CPU].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
}

/// Runs `hisrig sim`.
pub fn sim_command(a: &SimArgs) -> Result<(), CommandError> {
    scenario::command(
        a.scenario,
        a.config.as_deref(),
        &a.train,
        a.duration_s,
        a.out.as_deref(),
    )
}

/// Runs `hisrig study`.
pub fn study_command(a: &StudyArgs) -> Result<(), CommandError> {
    scenario::study::command(
        a.config.as_deref(),
        a.out.as_deref(),
        a.ride_duration_s,
        a.jobs,
    )
}
