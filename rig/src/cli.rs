//! The command line: the `hisrig` parser and its dispatch to the commands (each
//! in `commands/`, its arguments beside its handler). Exit statuses: `exit`.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::commands::{
    bench, can, canopen, comfort, hil, hpu, identify, model_sweep, report, sim, simdev, sweep,
    track, vehicle,
};
use crate::exit::{CommandError, ExitStatus};

/// hisrig: hardware-in-the-loop rig controller for hydraulic interconnected
/// suspension (HIS) prototypes.
#[derive(Debug, Parser)]
#[command(
    name = "hisrig",
    version,
    about = "hisrig: hardware-in-the-loop rig controller for hydraulic interconnected suspension (HIS) prototypes"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Roll/heave characterisation sweep through the real-time loop and the safety
    /// layer (simulated device by default, or a rig over CAN), recorded to MCAP.
    ///
    /// The run folder gets config.toml, run.mcap (opens in Foxglove) and the report:
    /// summary.csv, report.md, events.csv, hysteresis.png, dynamic_stiffness.png,
    /// timing.png (see `hisrig report`).
    ///
    /// Exit codes: 0 completed, 1 error, 2 bad input (nothing moved), 3 interrupted
    /// (safe stop done), 4 fault (safe stop done), 5 e-stop, 6 pre-run checks failed
    /// (nothing moved).
    Sweep(Box<sweep::Args>),
    /// Hardware-in-the-loop co-simulation: the vehicle model runs in the real-time
    /// loop, one wheelset's HIS is the prototype on the rig (its measured forces go
    /// into the model, the model's strokes to its actuators, delay-compensated);
    /// the other wheelsets use the numerical HIS.
    ///
    /// Runs the all-numerical prediction first and refuses (nothing moves) when its
    /// strokes or forces leave the rig's envelope; during the run, a command the
    /// envelope would shape, or the energy indicator past
    /// hil.energy_stop_ratio, stops safely (never clipped silently). The run
    /// folder gets config.toml, run.mcap, indices.json (the keys of `hisrig sim`
    /// plus tracking_rms_error_ratio, tracking_peak_error_ratio,
    /// estimated_delay_s), prediction.json, report.md and plots.
    ///
    /// Exit codes as `hisrig sweep`.
    Hil(hil::Args),
    /// Actuator identification: the command -> measured position response of each
    /// actuator (with the specimen mounted) from a low-amplitude multisine, through
    /// the real-time loop, the safety layer and the recorder as `hisrig sweep`,
    /// and a fitted pure delay + second-order model per side (delay, natural
    /// frequency, damping, gain) with its fit error.
    ///
    /// The run folder gets config.toml, run.mcap, identify.csv (gain, phase,
    /// coherence and the fitted model per line and side), identify.toml (a snippet
    /// that `[hil.compensation]` and `[simdev]` take as it is) and bode.png. The
    /// command is the setpoint the safety layer sent; the excitation is checked
    /// against the envelope before anything moves.
    ///
    /// Two models per side: "chain", setpoint sent -> position as the loop sees it
    /// (its low-frequency delay is `[hil.compensation] delay_s`), and "actuator",
    /// the same with the loop's half-cycle hold and the position's age taken out
    /// (`[simdev]`). See docs/src/guide/identify.md.
    ///
    /// Exit codes as `hisrig sweep`; 1 also when a side could not be fitted.
    Identify(identify::Args),
    /// Report of a recorded run: characterisation from the measured signals with the
    /// HIS model's prediction for the same motion, loop timing, safety events.
    ///
    /// Writes summary.csv, events.csv, report.md, hysteresis.png,
    /// dynamic_stiffness.png and timing.png. `hisrig sweep` writes this report into
    /// its run folder by itself; use this command on a copy, or a run cut short.
    Report(report::Args),
    /// Work with the numerical HIS model (no rig, no hardware).
    #[command(subcommand)]
    Model(model_sweep::ModelCommand),
    /// Work with the rail vehicle model (no rig, no hardware).
    #[command(subcommand)]
    Vehicle(vehicle::VehicleCommand),
    /// Facts about the rig's CAN message set.
    #[command(subcommand)]
    Can(can::CanCommand),
    /// Commission a CANopen rig (CiA 301 / 402 / 404 nodes) on a CAN interface:
    /// find the nodes and their identity (`scan`), read or write one object by
    /// SDO (`sdo-read`, `sdo-write`), switch NMT states (`nmt`).
    ///
    /// For bring-up and diagnosis next to the `[canopen]` config; a run does its
    /// own start-up. Commands that write take the interface's bus lock and
    /// refuse (exit 2) while a run holds the bus; read-only ones warn. SDO
    /// failures exit 1 naming the node, the object and the abort code.
    #[command(subcommand)]
    Canopen(canopen::CanopenCommand),
    /// Benchmarks of the real-time parts.
    #[command(subcommand)]
    Bench(bench::BenchCommand),
    /// Run the simulated HIS prototype on a CAN interface, as a separate process.
    ///
    /// Two servo-hydraulic actuators driving the HIS model, load cells, travel
    /// limits, its own state machine and watchdog, fault injection: it behaves like
    /// the physical rig (see drivers/can-protocol.md).
    Simdev(simdev::Args),
    /// EN 12299 ride comfort of measured car-body floor accelerations.
    #[command(subcommand)]
    Comfort(comfort::ComfortCommand),
    /// Offline scenario of the study on the vehicle model (no rig): ride comfort on
    /// an irregular track, or a crosswind gust. Writes indices.json, history.csv and
    /// the plots that matter into the run folder.
    Sim(sim::SimArgs),
    /// The design study: Types 1-9 and the HIS layout through both scenarios, in
    /// parallel over the CPUs; study.csv (changes against Type 5) and plots.
    Study(sim::StudyArgs),
    /// Track irregularities after ERRI B176 (no rig, no hardware).
    #[command(subcommand)]
    Track(track::TrackCommand),
    /// The hydraulic power unit over RS-485 / Modbus RTU: status, pump start/stop
    /// (register map: drivers/hpu-registers.md).
    #[command(subcommand)]
    Hpu(hpu::HpuCommand),
    /// Run the simulated HPU on a serial port (same register map, fault injection).
    Simhpu(hpu::SimhpuArgs),
}

impl Cli {
    /// Parses `args` (the program name first) as the binary would, without
    /// exiting: for tests of documented command lines.
    pub fn try_parse_from_args(args: impl IntoIterator<Item = String>) -> Result<(), clap::Error> {
        Cli::try_parse_from(args).map(|_| ())
    }
}

/// Parses the process arguments, runs the command and returns its exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    match run(cli) {
        Ok(()) => ExitCode::from(ExitStatus::Completed.code()),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // A second initialisation (tests calling `run` in-process) keeps the first.
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(false)
        .without_time()
        .with_writer(std::io::stderr)
        .try_init()
        .ok();
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CommandError> {
    match cli.command {
        Command::Sweep(args) => sweep::command(&args),
        Command::Hil(args) => hil::command(&args),
        Command::Identify(args) => identify::command(&args),
        Command::Report(args) => report::command(&args),
        Command::Model(cmd) => model_sweep::command(&cmd),
        Command::Vehicle(cmd) => vehicle::command(&cmd),
        Command::Can(cmd) => can::command(&cmd),
        Command::Canopen(cmd) => canopen::command(&cmd),
        Command::Bench(cmd) => bench::command(&cmd),
        Command::Simdev(args) => simdev::command(&args),
        Command::Comfort(cmd) => comfort::command(&cmd),
        Command::Track(cmd) => track::command(&cmd),
        Command::Sim(args) => sim::sim_command(&args),
        Command::Study(args) => sim::study_command(&args),
        Command::Hpu(cmd) => hpu::command(&cmd),
        Command::Simhpu(args) => hpu::simhpu_command(&args),
    }
}
