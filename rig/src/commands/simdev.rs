//! `hisrig simdev`: the simulated HIS prototype as a separate process on a CAN
//! interface, behaving like the physical rig (see `drivers/can-protocol.md`).

use std::path::{Path, PathBuf};

use clap::ValueEnum;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hisrig_drivers::simdev::{runner, SimDevice, SimDeviceConfig};
use hisrig_drivers::transport::socketcan::SocketCanTransport;

use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::protocol::{Message, SimFaultKind};

use crate::exit::CommandError;

/// Loads the `[simdev]` and `[his]` tables of `path` (defaults without a file).
pub fn load_config(
    path: Option<&Path>,
) -> Result<(SimDeviceConfig, hisrig_model::his::HisParams), CommandError> {
    match path {
        None => Ok((SimDeviceConfig::default(), Default::default())),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| {
                CommandError::Usage(format!("--config {}: cannot read: {e}", p.display()))
            })?;
            SimDeviceConfig::from_toml_str(&text)
                .map_err(|e| CommandError::Usage(format!("--config {}: {e}", p.display())))
        }
    }
}

/// Runs the device on `iface` until SIGINT or SIGTERM.
/// Arguments of `hisrig simdev`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// CAN interface to serve (e.g. vcan0, can0).
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// TOML file with a [simdev] table (actuators, load cells, watchdog, faults)
    /// and a [his] table; missing keys take their defaults.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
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

/// Runs `hisrig simdev`.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let iface = args.can.as_str();
    let config = args.config.as_deref();
    let (cfg, his) = load_config(config)?;
    let device =
        SimDevice::new(cfg.clone(), his).map_err(|e| CommandError::Usage(e.to_string()))?;
    let mut transport =
        SocketCanTransport::open(iface).map_err(|e| CommandError::Failed(e.into()))?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CommandError::Failed(e.into()))?;
    }
    tracing::info!(
        "simdev on {iface}: actuators {} Hz / zeta {} / delay {} ms, internal rate {} Hz, feedback {} Hz; \
         SIGINT or SIGTERM stops",
        cfg.natural_freq_hz,
        cfg.damping_ratio,
        cfg.delay_s * 1e3,
        cfg.internal_rate_hz,
        cfg.feedback_rate_hz
    );
    let mut device = device;
    let report = runner::run(&mut device, &mut transport, &stop)
        .map_err(|e| CommandError::Failed(e.into()))?;
    let rx = device.rx_stats();
    tracing::info!(
        "simdev stopped: {} cycles ({} late), {} frames in, {} out, {} tx queue full, {} bus events; \
         rx accepted {}, bad CRC {}, repeated {}, lost {}; final state {:?}",
        report.cycles,
        report.late_cycles,
        report.frames_received,
        report.frames_sent,
        report.tx_queue_full,
        report.bus_events,
        rx.accepted,
        rx.bad_crc,
        rx.repeated,
        rx.lost,
        device.state()
    );
    Ok(())
}

/// Sends one SIM_FAULT frame on `iface`.
pub fn sim_fault_command(
    iface: &str,
    kind: SimFaultChoice,
    value: i32,
    active: bool,
) -> Result<(), CommandError> {
    let kind = match kind {
        SimFaultChoice::DropFrames => SimFaultKind::DropFrames,
        SimFaultChoice::AddLatency => SimFaultKind::AddLatency,
        SimFaultChoice::FreezeSensor => SimFaultKind::FreezeSensor,
        SimFaultChoice::ForceBias => SimFaultKind::ForceBias,
        SimFaultChoice::Silence => SimFaultKind::Silence,
        SimFaultChoice::CorruptCrc => SimFaultKind::CorruptCrc,
    };
    let transport = SocketCanTransport::open(iface).map_err(|e| CommandError::Failed(e.into()))?;
    let mut dev = HisrigCanDevice::new(transport);
    dev.send_message(&Message::SimFault {
        kind,
        active,
        value,
    })
    .map_err(|e| CommandError::Failed(e.into()))?;
    println!(
        "sent SIM_FAULT {kind:?} {} value {value} on {iface}",
        if active { "on" } else { "off" }
    );
    Ok(())
}
