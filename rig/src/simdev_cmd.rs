//! `hisrig simdev`: the simulated HIS prototype as a separate process on a CAN
//! interface, behaving like the physical rig (see `drivers/can-protocol.md`).

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hisrig_drivers::simdev::{runner, SimDevice, SimDeviceConfig};
use hisrig_drivers::transport::socketcan::SocketCanTransport;

use hisrig_drivers::device::CanDevice;
use hisrig_drivers::protocol::{Message, SimFaultKind};

use crate::cli::{CliError, SimFaultChoice};

/// Loads the `[simdev]` and `[his]` tables of `path` (defaults without a file).
pub fn load_config(
    path: Option<&Path>,
) -> Result<(SimDeviceConfig, hisrig_model::his::HisParams), CliError> {
    match path {
        None => Ok((SimDeviceConfig::default(), Default::default())),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| {
                CliError::Usage(format!("--config {}: cannot read: {e}", p.display()))
            })?;
            SimDeviceConfig::from_toml_str(&text)
                .map_err(|e| CliError::Usage(format!("--config {}: {e}", p.display())))
        }
    }
}

/// Runs the device on `iface` until SIGINT or SIGTERM.
pub fn command(iface: &str, config: Option<&Path>) -> Result<(), CliError> {
    let (cfg, his) = load_config(config)?;
    let device = SimDevice::new(cfg.clone(), his).map_err(|e| CliError::Usage(e.to_string()))?;
    let mut transport = SocketCanTransport::open(iface).map_err(|e| CliError::Failed(e.into()))?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CliError::Failed(e.into()))?;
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
    let report =
        runner::run(&mut device, &mut transport, &stop).map_err(|e| CliError::Failed(e.into()))?;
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
) -> Result<(), CliError> {
    let kind = match kind {
        SimFaultChoice::DropFrames => SimFaultKind::DropFrames,
        SimFaultChoice::AddLatency => SimFaultKind::AddLatency,
        SimFaultChoice::FreezeSensor => SimFaultKind::FreezeSensor,
        SimFaultChoice::ForceBias => SimFaultKind::ForceBias,
        SimFaultChoice::Silence => SimFaultKind::Silence,
        SimFaultChoice::CorruptCrc => SimFaultKind::CorruptCrc,
    };
    let transport = SocketCanTransport::open(iface).map_err(|e| CliError::Failed(e.into()))?;
    let mut dev = CanDevice::new(transport);
    dev.send_message(&Message::SimFault {
        kind,
        active,
        value,
    })
    .map_err(|e| CliError::Failed(e.into()))?;
    println!(
        "sent SIM_FAULT {kind:?} {} value {value} on {iface}",
        if active { "on" } else { "off" }
    );
    Ok(())
}
