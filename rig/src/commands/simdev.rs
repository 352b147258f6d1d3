//! `hisrig simdev`: the simulated HIS prototype as a separate process on a CAN
//! interface, behaving like the physical rig: the hisrig CAN protocol (see
//! `drivers/can-protocol.md`), or with `--protocol canopen` the same physics
//! behind two CiA 402 axes and a CiA 404 force / pressure node.

use std::path::{Path, PathBuf};

use clap::ValueEnum;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use hisrig_drivers::canopen::master::CanopenConfig;
use hisrig_drivers::canopen::sim::{SimCanopenRig, AXIS_EDS, FORCES_EDS};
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

/// Loads the `[canopen]` table of `path` (defaults without a file or without the
/// table; other tables are ignored), validated as the master validates it.
pub fn load_canopen_config(path: Option<&Path>) -> Result<CanopenConfig, CommandError> {
    let Some(p) = path else {
        return Ok(CanopenConfig::default());
    };
    let usage = |e: String| CommandError::Usage(format!("--config {}: {e}", p.display()));
    let text = std::fs::read_to_string(p).map_err(|e| usage(format!("cannot read: {e}")))?;
    let doc: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| usage(e.to_string()))?;
    let cfg: CanopenConfig = match doc.get("canopen") {
        Some(table) => table
            .clone()
            .try_into()
            .map_err(|e: toml::de::Error| usage(format!("in [canopen]: {e}")))?,
        None => CanopenConfig::default(),
    };
    cfg.validate().map_err(|e| usage(e.to_string()))?;
    Ok(cfg)
}

/// The protocol the simulated rig speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum Protocol {
    /// The hisrig CAN protocol: one node, drivers/can-protocol.md.
    #[default]
    HisrigCan,
    /// CANopen: the left and right CiA 402 axes and the CiA 404 force / pressure
    /// node, node ids from [canopen] of --config (default 1, 2, 3).
    Canopen,
}

/// Arguments of `hisrig simdev`.
#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    /// CAN interface to serve (e.g. vcan0, can0).
    #[arg(long, value_name = "IFACE")]
    pub can: String,
    /// TOML file with a [simdev] table (actuators, load cells, watchdog, faults)
    /// and a [his] table, and for `--protocol canopen` a [canopen] table (node
    /// ids); missing keys take their defaults, other tables are ignored.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// The protocol to speak on the bus.
    #[arg(long, value_enum, default_value_t = Protocol::HisrigCan)]
    pub protocol: Protocol,
}

/// Opens `iface` and a stop flag raised by SIGINT or SIGTERM.
fn open_with_stop(iface: &str) -> Result<(SocketCanTransport, Arc<AtomicBool>), CommandError> {
    let transport = SocketCanTransport::open(iface).map_err(|e| CommandError::Failed(e.into()))?;
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CommandError::Failed(e.into()))?;
    }
    Ok((transport, stop))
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

/// Runs `hisrig simdev` until SIGINT or SIGTERM.
pub fn command(args: &Args) -> Result<(), CommandError> {
    match args.protocol {
        Protocol::HisrigCan => hisrig_can_command(args),
        Protocol::Canopen => canopen_command(args),
    }
}

/// The simulated CANopen rig on `--can`.
fn canopen_command(args: &Args) -> Result<(), CommandError> {
    let iface = args.can.as_str();
    let config = args.config.as_deref();
    let (cfg, his) = load_config(config)?;
    let nodes = load_canopen_config(config)?;
    let mut rig = SimCanopenRig::new(cfg.clone(), his, &nodes)
        .map_err(|e| CommandError::Usage(e.to_string()))?;
    let (mut transport, stop) = open_with_stop(iface)?;
    let (left, right, forces) = rig.node_ids();
    println!(
        "simdev (CANopen) on {iface}: internal rate {} Hz, actuators {} Hz / zeta {} / delay {} ms, \
         RPDO watchdog {} ms",
        cfg.internal_rate_hz,
        cfg.natural_freq_hz,
        cfg.damping_ratio,
        cfg.delay_s * 1e3,
        cfg.watchdog_s * 1e3
    );
    println!(
        "  node {}: left axis, CiA 402 (CSP), builtin:{AXIS_EDS}",
        left.get()
    );
    println!(
        "  node {}: right axis, CiA 402 (CSP), builtin:{AXIS_EDS}",
        right.get()
    );
    match forces {
        Some(f) => println!(
            "  node {}: forces and pressures, CiA 404, builtin:{FORCES_EDS}",
            f.get()
        ),
        None => println!("  no force / pressure node ([canopen] has no forces table)"),
    }
    println!(
        "  PDOs on SYNC (0x1005), heartbeats (0x1017) and the master's heartbeat (0x1016) \
         as the master configures them; fault injection in 0x2100; SIGINT or SIGTERM stops"
    );
    let report =
        runner::run(&mut rig, &mut transport, &stop).map_err(|e| CommandError::Failed(e.into()))?;
    let states = rig.axis_states();
    tracing::info!(
        "simdev (CANopen) stopped: {} cycles ({} late), {} frames in, {} out, {} tx queue full, \
         {} bus events, {} receive overruns; axes {} / {}",
        report.cycles,
        report.late_cycles,
        report.frames_received,
        report.frames_sent,
        report.tx_queue_full,
        report.bus_events,
        rig.rx_overruns(),
        states[0],
        states[1]
    );
    for id in [Some(left), Some(right), forces].into_iter().flatten() {
        if let (Some(nmt), Some(s)) = (rig.nmt_state(id), rig.stats(id)) {
            tracing::info!(
                "  {id}: {nmt}, {} frames handled, {} TPDOs, {} RPDOs applied, {} EMCY",
                s.frames_handled,
                s.tpdos_sent,
                s.rpdos_applied,
                s.emcy_sent
            );
        }
    }
    Ok(())
}

/// The hisrig CAN simulated device on `--can`.
fn hisrig_can_command(args: &Args) -> Result<(), CommandError> {
    let iface = args.can.as_str();
    let config = args.config.as_deref();
    let (cfg, his) = load_config(config)?;
    let device =
        SimDevice::new(cfg.clone(), his).map_err(|e| CommandError::Usage(e.to_string()))?;
    let (mut transport, stop) = open_with_stop(iface)?;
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
