//! Command-line interface: argument definitions, dispatch and exit codes.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand, ValueEnum};

use crate::{bench_cmd, can_cmd, model_sweep, report, sim, simdev_cmd, sweep, track_cmd};

/// Exit code for a run that completed.
pub const EXIT_OK: u8 = 0;
/// Exit code for a failure while running (I/O, an internal error).
pub const EXIT_FAILED: u8 = 1;
/// Exit code for bad input (arguments, configuration files): nothing was run.
pub const EXIT_USAGE: u8 = 2;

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
    Sweep(SweepCliArgs),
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
    Hil(HilCliArgs),
    /// Report of a recorded run: characterisation from the measured signals with the
    /// HIS model's prediction for the same motion, loop timing, safety events.
    ///
    /// Writes summary.csv, events.csv, report.md, hysteresis.png,
    /// dynamic_stiffness.png and timing.png. `hisrig sweep` writes this report into
    /// its run folder by itself; use this command on a copy, or a run cut short.
    Report {
        /// The recording (run.mcap in a run folder).
        #[arg(value_name = "RUN.mcap")]
        mcap: PathBuf,
        /// Folder for the report [default: the recording's folder].
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Work with the numerical HIS model (no rig, no hardware).
    #[command(subcommand)]
    Model(ModelCommand),
    /// Work with the rail vehicle model (no rig, no hardware).
    #[command(subcommand)]
    Vehicle(crate::vehicle_cmd::VehicleCommand),
    /// Facts about the rig's CAN message set.
    #[command(subcommand)]
    Can(CanCommand),
    /// Benchmarks of the real-time parts.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Run the simulated HIS prototype on a CAN interface, as a separate process.
    ///
    /// Two servo-hydraulic actuators driving the HIS model, load cells, travel
    /// limits, its own state machine and watchdog, fault injection: it behaves like
    /// the physical rig (see drivers/can-protocol.md).
    Simdev {
        /// CAN interface to serve (e.g. vcan0, can0).
        #[arg(long, value_name = "IFACE")]
        can: String,
        /// TOML file with a [simdev] table (actuators, load cells, watchdog, faults)
        /// and a [his] table; missing keys take their defaults.
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
    },
    /// EN 12299 ride comfort of measured car-body floor accelerations.
    #[command(subcommand)]
    Comfort(crate::comfort_cmd::ComfortCommand),
    /// Offline scenario of the study on the vehicle model (no rig): ride comfort on
    /// an irregular track, or a crosswind gust. Writes indices.json, history.csv and
    /// the plots that matter into the run folder.
    Sim {
        /// Which scenario.
        #[arg(value_enum)]
        scenario: sim::Scenario,
        /// Train configuration: 1..9 (the study's types; 5 is the standard car) or
        /// his (soft springs as Type 1, one HIS unit per wheelset).
        #[arg(long = "type", value_name = "1..9|his")]
        train: String,
        /// TOML file with any of [vehicle], [his], [ride], [crosswind], [gust],
        /// [aero]; missing tables and keys take their defaults.
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
        /// Simulated time [default: 300 s ride, 20 s crosswind].
        #[arg(long, value_name = "S")]
        duration_s: Option<f64>,
        /// Run folder [default: runs/sim-<scenario>-<type>-<time>].
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// The design study: Types 1-9 and the HIS layout through both scenarios, in
    /// parallel over the CPUs; study.csv (changes against Type 5) and plots.
    Study {
        /// Run folder [default: runs/study-<time>].
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Scenario file, as for `hisrig sim`.
        #[arg(long, value_name = "FILE.toml")]
        config: Option<PathBuf>,
        /// Simulated time of each ride run [default: the file's, 300 s].
        #[arg(long, value_name = "S")]
        ride_duration_s: Option<f64>,
        /// Runs at a time [default: one per CPU].
        #[arg(long, value_name = "N")]
        jobs: Option<usize>,
    },
    /// Track irregularities after ERRI B176 (no rig, no hardware).
    #[command(subcommand)]
    Track(track_cmd::TrackCommand),
    /// The hydraulic power unit over RS-485 / Modbus RTU: status, pump start/stop
    /// (register map: drivers/hpu-registers.md).
    #[command(subcommand)]
    Hpu(crate::hpu_cmd::HpuCommand),
    /// Run the simulated HPU on a serial port (same register map, fault injection).
    Simhpu {
        #[command(flatten)]
        port: crate::hpu_cmd::PortArgs,
        /// Switch a fault on a given time after the pump first runs: KIND@SECONDS,
        /// KIND one of filter-alarm, level-alarm, temperature-alarm, pressure-loss,
        /// estop-open, door-open, or silence:MS (repeatable).
        #[arg(long, value_name = "KIND@S")]
        fault_after: Vec<String>,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// Run the real-time loop against the in-process simulated device and print its
    /// wake-up latency distribution, compute time and overruns (compare with
    /// cyclictest run the same way: see the README).
    Loop {
        /// How long to run (s).
        #[arg(long, default_value_t = 60.0, value_name = "S")]
        duration_s: f64,
        /// Loop rate (Hz).
        #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
        rate_hz: f64,
        /// CPU to pin the loop to [default: the last one].
        #[arg(long, value_name = "N")]
        cpu: Option<usize>,
    },
}

#[derive(Debug, Subcommand)]
enum CanCommand {
    /// Worst-case bus load of the message set, computed from its definitions;
    /// exits 1 if it exceeds 50 % of the bus.
    Busload {
        /// Control loop rate (Hz): every-cycle messages are sent at this rate.
        #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
        rate_hz: f64,
        /// Bus bit rate (bit/s).
        #[arg(long, default_value_t = 1_000_000.0, value_name = "BPS")]
        bitrate: f64,
    },
    /// Print the message set as a DBC file (what drivers/hisrig.dbc holds).
    Dbc,
    /// Switch a fault of a running `hisrig simdev` on or off at run time (sends one
    /// SIM_FAULT frame; a real device ignores it).
    SimFault {
        /// CAN interface the simulated device listens on.
        #[arg(long, value_name = "IFACE")]
        can: String,
        /// Which fault.
        #[arg(long, value_enum)]
        kind: SimFaultChoice,
        /// Magnitude: drop-frames and corrupt-crc in parts per million, add-latency in
        /// microseconds, freeze-sensor a mask (1 left, 2 right, 3 both), force-bias in N.
        #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
        value: i32,
        /// Switch the fault off instead of on.
        #[arg(long)]
        off: bool,
    },
}

/// Fault kinds of the simulated device, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SimFaultChoice {
    /// Drop received and sent frames (value: ppm).
    DropFrames,
    /// Delay sent frames (value: us).
    AddLatency,
    /// Freeze sensors (value: mask).
    FreezeSensor,
    /// Bias the measured forces (value: N).
    ForceBias,
    /// Send nothing.
    Silence,
    /// Corrupt the CRC of sent frames (value: ppm).
    CorruptCrc,
}

#[derive(Debug, Subcommand)]
enum ModelCommand {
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

/// Arguments of `hisrig sweep`; each overrides the rig config.
#[derive(Debug, Clone, Args)]
#[command(allow_negative_numbers = true)]
pub struct SweepCliArgs {
    /// Rig config (TOML: [rig], [sweep], [safety], [simdev], [his]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// sim (in-process simulated device) or can:IFACE (e.g. can:vcan0).
    #[arg(long, value_name = "sim|can:IFACE")]
    pub device: Option<String>,
    /// roll, heave or both [default: both].
    #[arg(long, value_name = "roll|heave|both")]
    pub motion: Option<String>,
    /// Stroke amplitude (mm, peak) [default: 2].
    #[arg(long, value_name = "MM")]
    pub amplitude_mm: Option<f64>,
    /// Stepped-sine frequencies, comma-separated (Hz) [default: 0.5,1,2,4,8].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with = "chirp"
    )]
    pub freqs: Option<Vec<f64>>,
    /// A logarithmic chirp instead: F0:F1:DURATION (Hz, Hz, s).
    #[arg(long, value_name = "F0:F1:DURATION")]
    pub chirp: Option<String>,
    /// Full-amplitude cycles per frequency [default: 5].
    #[arg(long, value_name = "N")]
    pub cycles: Option<u32>,
    /// Loop rate (Hz) [default: 1000].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Run folder to create (must not exist or be empty) [default: runs/sweep-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Arguments of `hisrig hil`; each overrides the rig config.
#[derive(Debug, Clone, Args)]
pub struct HilCliArgs {
    /// Which scenario.
    #[arg(value_enum)]
    pub scenario: sim::Scenario,
    /// Rig config (TOML: [rig], [safety], [simdev], [his], [hil]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// Scenario file ([vehicle], [his] of the numerical wheelsets, [ride],
    /// [crosswind], [gust], [aero]; as `hisrig sim --config`) [default: built-in defaults].
    #[arg(long, value_name = "FILE")]
    pub vehicle: Option<PathBuf>,
    /// sim (in-process simulated device) or can:IFACE (e.g. can:vcan0) [default: sim].
    #[arg(long, value_name = "sim|can:IFACE")]
    pub device: Option<String>,
    /// The wheelset on the rig, 1 (leading) to 4 [default: 1].
    #[arg(long, value_name = "1..4")]
    pub physical_wheelset: Option<u8>,
    /// Delay compensation [default: ats].
    #[arg(long, value_name = "none|poly|ats")]
    pub compensation: Option<String>,
    /// Simulated (and real) time of the scenario, a shorter window for quick checks
    /// (s) [default: the scenario file's, 300 for ride, 20 for crosswind].
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Loop rate (Hz) [default: 1000; the model steps once per cycle].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Run folder to create (must not exist or be empty) [default: runs/hil-<scenario>-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// A failure with the exit code it maps to.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    /// Bad input: nothing was run (exit code 2).
    #[error("{0}")]
    Usage(String),
    /// The run failed (exit code 1).
    #[error(transparent)]
    Failed(#[from] anyhow::Error),
    /// The run ended in a way with its own exit code.
    #[error("{1}")]
    Exit(u8, String),
}

impl CliError {
    /// The process exit code for this failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Usage(_) => EXIT_USAGE,
            CliError::Failed(_) => EXIT_FAILED,
            CliError::Exit(code, _) => *code,
        }
    }
}

/// Parses the process arguments, runs the command and returns its exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    init_logging();
    match run(cli) {
        Ok(()) => ExitCode::from(EXIT_OK),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(e.exit_code())
        }
    }
}

fn init_logging() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    // A second initialisation (tests calling `run` in-process) is harmless.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_target(false)
        .without_time()
        .with_writer(std::io::stderr)
        .try_init();
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Sweep(args) => sweep::command(&args),
        Command::Hil(args) => crate::hil::command(&args),
        Command::Report { mcap, out } => report::command(&mcap, out.as_deref()),
        Command::Model(ModelCommand::Sweep(args)) => model_sweep::command(&args),
        Command::Vehicle(cmd) => crate::vehicle_cmd::command(&cmd),
        Command::Can(CanCommand::Busload { rate_hz, bitrate }) => {
            can_cmd::busload_command(rate_hz, bitrate)
        }
        Command::Can(CanCommand::Dbc) => can_cmd::dbc_command(),
        Command::Bench(BenchCommand::Loop {
            duration_s,
            rate_hz,
            cpu,
        }) => bench_cmd::loop_command(duration_s, rate_hz, cpu),
        Command::Simdev { can, config } => simdev_cmd::command(&can, config.as_deref()),
        Command::Can(CanCommand::SimFault {
            can,
            kind,
            value,
            off,
        }) => simdev_cmd::sim_fault_command(&can, kind, value, !off),
        Command::Comfort(cmd) => crate::comfort_cmd::command(&cmd),
        Command::Track(cmd) => track_cmd::command(&cmd),
        Command::Sim {
            scenario,
            train,
            config,
            duration_s,
            out,
        } => sim::command(
            scenario,
            config.as_deref(),
            &train,
            duration_s,
            out.as_deref(),
        ),
        Command::Study {
            out,
            config,
            ride_duration_s,
            jobs,
        } => sim::study::command(config.as_deref(), out.as_deref(), ride_duration_s, jobs),
        Command::Hpu(cmd) => crate::hpu_cmd::command(&cmd),
        Command::Simhpu { port, fault_after } => {
            crate::hpu_cmd::simhpu_command(&port, &fault_after)
        }
    }
}
