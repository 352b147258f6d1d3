//! `hisrig can ...`: facts about the CAN message set (bus load, the DBC).

use hisrig_drivers::protocol::busload::busload;
use hisrig_drivers::protocol::catalog::Timing;
use hisrig_drivers::protocol::dbc::dbc_text;

use clap::Subcommand;

use crate::exit::CommandError;

/// Largest share of the bus the message set may take (the budget).
pub const BUSLOAD_BUDGET: f64 = 0.5;

/// Prints the worst-case bus load per message and in total, computed from the
/// message definitions; fails (exit 1) when it exceeds the 50 % budget.
pub fn busload_command(rate_hz: f64, bitrate_bps: f64) -> Result<(), CommandError> {
    if !(rate_hz.is_finite() && (1.0..=10_000.0).contains(&rate_hz)) {
        return Err(CommandError::Usage(format!(
            "--rate-hz = {rate_hz}: must be in [1, 10000] Hz"
        )));
    }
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

/// Prints the DBC of the message set (the source of `drivers/hisrig.dbc`).
pub fn dbc_command() -> Result<(), CommandError> {
    print!("{}", dbc_text(1));
    Ok(())
}

#[derive(Debug, Subcommand)]
pub enum CanCommand {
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
        CanCommand::Busload { rate_hz, bitrate } => busload_command(*rate_hz, *bitrate),
        CanCommand::Dbc => dbc_command(),
        CanCommand::SimFault {
            can,
            kind,
            value,
            off,
        } => super::simdev::sim_fault_command(can, *kind, *value, !off),
    }
}
