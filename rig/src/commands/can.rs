//! `hisrig can ...`: facts about the CAN message set (bus load of the hisrig
//! protocol or of the configured CANopen PDO set, the DBC).

use std::path::{Path, PathBuf};

use hisrig_drivers::canopen::master::busload::canopen_busload;
use hisrig_drivers::canopen::master::CanopenConfig;
use hisrig_drivers::protocol::busload::busload;
use hisrig_drivers::protocol::catalog::Timing;
use hisrig_drivers::protocol::dbc::dbc_text;
use hisrig_runtime::config::RigConfig;

use clap::{Subcommand, ValueEnum};

use crate::exit::CommandError;

/// Largest share of the bus the message set may take (the budget).
pub const BUSLOAD_BUDGET: f64 = 0.5;

/// Prints the worst-case bus load per message and in total, computed from the
/// message definitions; fails (exit 1) when it exceeds the 50 % budget.
pub fn busload_command(rate_hz: f64, bitrate_bps: f64) -> Result<(), CommandError> {
    check_rate_hz(rate_hz)?;
    if !(bitrate_bps.is_finite() && (10_000.0..=1_000_000.0).contains(&bitrate_bps)) {
        return Err(CommandError::Usage(format!(
            "--bitrate = {bitrate_bps}: must be in [10000, 1000000] bit/s (classical CAN)"
        )));
    }
    let load = busload(rate_hz, bitrate_bps);
    println!(
        "worst-case bus load at a {rate_hz} Hz loop on a {} kbit/s classical CAN bus (11-bit ids, worst-case bit stuffing)",
        bitrate_bps / 1e3
    );
    println!(
        "{:<12} {:>6} {:>4} {:>10} {:>9} {:>8}  timing",
        "message", "id", "dlc", "period_ms", "bits", "load_%"
    );
    for m in &load.messages {
        let timing = match m.def.timing {
            Timing::EveryCycle => "every cycle",
            Timing::Period(_) => "periodic",
            Timing::Event { .. } => "event (budget)",
        };
        println!(
            "{:<12} 0x{:03X} {:>4} {:>10.3} {:>9} {:>8.2}  {timing}",
            m.def.name,
            m.def.id,
            m.def.dlc,
            m.period_s * 1e3,
            m.frame_bits,
            m.load * 100.0
        );
    }
    println!(
        "total: {:.2} % (budget {:.0} %)",
        load.total * 100.0,
        BUSLOAD_BUDGET * 100.0
    );
    if load.total > BUSLOAD_BUDGET {
        return Err(CommandError::Failed(anyhow::anyhow!(
            "bus load {:.2} % exceeds the {:.0} % budget at {rate_hz} Hz",
            load.total * 100.0,
            BUSLOAD_BUDGET * 100.0
        )));
    }
    Ok(())
}

/// Which protocol's bus load `hisrig can busload` computes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum BusloadProtocol {
    /// The hisrig CAN protocol (drivers/can-protocol.md), budget 50 %.
    #[default]
    HisrigCan,
    /// The CANopen PDO set of `[canopen]` (SYNC, RPDOs, TPDOs, heartbeats),
    /// budget canopen.busload_budget (70 % by default).
    Canopen,
}

/// The loop rate a bus-load figure is computed at, checked.
fn check_rate_hz(rate_hz: f64) -> Result<(), CommandError> {
    if rate_hz.is_finite() && (1.0..=10_000.0).contains(&rate_hz) {
        Ok(())
    } else {
        Err(CommandError::Usage(format!(
            "--rate-hz = {rate_hz}: must be in [1, 10000] Hz"
        )))
    }
}

/// The `[canopen]` table (and `[rig] rate_hz`) of the rig config at `path`.
///
/// Only `[canopen]` is validated: the full `RigConfig::validate` refuses a
/// CANopen config whose PDO set exceeds its budget at `rig.rate_hz`, which is
/// exactly what this command is there to show.
fn canopen_config(path: &Path) -> Result<(CanopenConfig, f64), CommandError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CommandError::Usage(format!("--config {}: cannot read: {e}", path.display()))
    })?;
    let cfg: RigConfig = toml::from_str(&text)
        .map_err(|e| CommandError::Usage(format!("--config {}: {e}", path.display())))?;
    cfg.canopen
        .validate()
        .map_err(|e| CommandError::Usage(format!("--config {}: {e}", path.display())))?;
    Ok((cfg.canopen, cfg.rig.rate_hz))
}

/// Prints the worst-case bus load of the CANopen PDO set of `config`'s
/// `[canopen]` table (the defaults without one) at `rate_hz` (default: the
/// config's `rig.rate_hz`, else 1000 Hz), frame by frame and in total; fails
/// (exit 1) when it exceeds `canopen.busload_budget`.
pub fn canopen_busload_command(
    rate_hz: Option<f64>,
    bitrate_bps: Option<f64>,
    config: Option<&Path>,
) -> Result<(), CommandError> {
    let (mut cfg, config_rate_hz) = match config {
        Some(p) => canopen_config(p)?,
        None => (CanopenConfig::default(), 1000.0),
    };
    let rate_hz = rate_hz.unwrap_or(config_rate_hz);
    check_rate_hz(rate_hz)?;
    if let Some(b) = bitrate_bps {
        if !(b.is_finite() && b.fract() == 0.0 && (10_000.0..=1_000_000.0).contains(&b)) {
            return Err(CommandError::Usage(format!(
                "--bitrate = {b}: must be a whole number in [10000, 1000000] bit/s (classical CAN)"
            )));
        }
        cfg.bitrate_bps = b as u32;
    }
    let load = canopen_busload(&cfg, rate_hz);
    println!(
        "worst-case CANopen bus load at a {rate_hz} Hz SYNC on a {} kbit/s classical CAN bus (11-bit ids, worst-case bit stuffing)",
        load.bitrate_bps / 1e3
    );
    let width = load
        .frames
        .iter()
        .map(|f| f.name.len())
        .max()
        .unwrap_or(0)
        .max("frame".len());
    println!(
        "{:<width$} {:>6} {:>4} {:>10} {:>9} {:>8}",
        "frame", "cob_id", "dlc", "period_ms", "bits", "load_%"
    );
    for f in &load.frames {
        println!(
            "{:<width$}  0x{:03X} {:>4} {:>10.3} {:>9} {:>8.2}",
            f.name,
            f.cob_id,
            f.dlc,
            f.period_s * 1e3,
            f.frame_bits,
            f.load * 100.0
        );
    }
    println!(
        "total: {:.2} % (budget {:.0} %, canopen.busload_budget)",
        load.total * 100.0,
        load.budget * 100.0
    );
    if !load.within_budget() {
        return Err(CommandError::Failed(anyhow::anyhow!(
            "CANopen bus load {:.2} % exceeds the {:.0} % budget (canopen.busload_budget) at {rate_hz} Hz: \
             lower the rate, map fewer objects or raise the bit rate",
            load.total * 100.0,
            load.budget * 100.0
        )));
    }
    Ok(())
}

/// Prints the DBC of the message set (the source of `drivers/hisrig.dbc`).
pub fn dbc_command() -> Result<(), CommandError> {
    print!("{}", dbc_text(1));
    Ok(())
}

#[derive(Debug, Subcommand)]
pub enum CanCommand {
    /// Worst-case bus load of the message set, computed from its definitions;
    /// exits 1 if it exceeds the budget.
    ///
    /// `--protocol hisrig-can` (the default): the hisrig CAN protocol's
    /// messages, budget 50 % of the bus. `--protocol canopen`: the PDO set the
    /// CANopen master configures for the `[canopen]` table of `--config` (the
    /// defaults without it): SYNC, each axis's RPDOs and TPDOs, the force node's
    /// TPDOs, every heartbeat. Its budget is canopen.busload_budget, 70 % by
    /// default: the rest of the bus is needed for SDO transfers, EMCY messages,
    /// heartbeats and the retransmissions after error frames. A `[rig]` with
    /// `device = "canopen:IFACE"` is refused at start-up when its PDO set
    /// exceeds the budget at rig.rate_hz.
    Busload {
        /// Which protocol's traffic to compute.
        #[arg(long, value_enum, default_value_t = BusloadProtocol::HisrigCan)]
        protocol: BusloadProtocol,
        /// Control loop rate (Hz), 1..=10000: every-cycle messages (for CANopen the
        /// SYNC and the cyclic PDOs) are sent at this rate. Default 1000, or
        /// rig.rate_hz of --config for `--protocol canopen`.
        #[arg(long, value_name = "HZ")]
        rate_hz: Option<f64>,
        /// Bus bit rate (bit/s), 10000..=1000000. Default 1000000, or
        /// canopen.bitrate_bps of --config for `--protocol canopen`.
        #[arg(long, value_name = "BPS")]
        bitrate: Option<f64>,
        /// Rig config (TOML) whose `[canopen]` table sets the nodes, PDOs,
        /// heartbeats, bit rate and budget (`--protocol canopen` only).
        #[arg(long, value_name = "RIG.toml")]
        config: Option<PathBuf>,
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
        kind: super::simdev::SimFaultChoice,
        /// Magnitude: drop-frames and corrupt-crc in parts per million, add-latency in
        /// microseconds, freeze-sensor a mask (1 left, 2 right, 3 both), force-bias in N.
        #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
        value: i32,
        /// Switch the fault off instead of on.
        #[arg(long)]
        off: bool,
    },
}

/// Runs `hisrig can ...`.
pub fn command(cmd: &CanCommand) -> Result<(), CommandError> {
    match cmd {
        CanCommand::Busload {
            protocol: BusloadProtocol::HisrigCan,
            rate_hz,
            bitrate,
            config,
        } => {
            if config.is_some() {
                return Err(CommandError::Usage(
                    "--config: only `--protocol canopen` reads a rig config (the hisrig CAN message set is fixed)"
                        .into(),
                ));
            }
            busload_command(rate_hz.unwrap_or(1000.0), bitrate.unwrap_or(1_000_000.0))
        }
        CanCommand::Busload {
            protocol: BusloadProtocol::Canopen,
            rate_hz,
            bitrate,
            config,
        } => canopen_busload_command(*rate_hz, *bitrate, config.as_deref()),
        CanCommand::Dbc => dbc_command(),
        CanCommand::SimFault {
            can,
            kind,
            value,
            off,
        } => super::simdev::sim_fault_command(can, *kind, *value, !off),
    }
}
