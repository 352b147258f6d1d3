//! Opens the device a run's [`DeviceSpec`] names: the one place that turns a spec
//! into a [`Device`]. Anything that may block (opening a socket, configuring a
//! drive) happens here, before the loop starts.

use hisrig_drivers::canopen::bus_lock::BusLock;
use hisrig_drivers::canopen::master::{start_up, CanopenDevice};
use hisrig_drivers::canopen::sim::SimCanopenRig;
use hisrig_drivers::device::{Device, DeviceSpec};
use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::SimDevice;
use hisrig_drivers::transport::memory;
use hisrig_drivers::transport::socketcan::SocketCanTransport;
use hisrig_drivers::transport::Transport;

use crate::config::RigConfig;
use crate::rt::sched;
use crate::RuntimeError;

/// The device of a run and, for the in-process simulation, its thread (stopped
/// when dropped).
pub struct OpenDevice {
    /// The device the loop talks to.
    pub device: Box<dyn Device>,
    /// What must live as long as the run and end with it: the simulated
    /// device's thread (stopped when dropped), the CAN interface's bus lock.
    pub guards: Vec<Box<dyn Send>>,
}

/// Frames the in-memory bus holds in flight per direction.
const MEMORY_BUS_FRAMES: usize = 4096;

/// Opens `cfg.rig.device`.
pub fn open(cfg: &RigConfig) -> Result<OpenDevice, RuntimeError> {
    let spec = &cfg.rig.device;
    let failed = |reason: String| RuntimeError::DeviceOpen {
        device: spec.to_string(),
        reason,
    };
    Ok(match spec {
        DeviceSpec::HisrigCan { iface } => OpenDevice {
            device: Box::new(HisrigCanDevice::new(
                SocketCanTransport::open(iface).map_err(|e| failed(e.to_string()))?,
            )),
            guards: Vec::new(),
        },
        DeviceSpec::Canopen { iface } => {
            // Held for the whole run: the commissioning commands refuse to write
            // to a bus a run is using.
            let lock = BusLock::acquire(iface).map_err(|e| failed(e.to_string()))?;
            let bus = SocketCanTransport::open(iface).map_err(|e| failed(e.to_string()))?;
            OpenDevice {
                device: canopen(cfg, bus)?,
                guards: vec![Box::new(lock)],
            }
        }
        DeviceSpec::SimCanopen => {
            let (ctrl, dev) = memory::pair(MEMORY_BUS_FRAMES);
            let sim = SimCanopenRig::new(cfg.simdev.clone(), cfg.his, &cfg.canopen)
                .map_err(|e| RuntimeError::Config(e.to_string()))?;
            let cpu = loop_cpu(cfg.rig.cpu);
            let thread = RunningDevice::spawn_pinned(
                sim,
                dev,
                Some((cfg.rig.priority + 5).min(99)),
                Some(cpu),
            )
            .map_err(|e| {
                failed(format!(
                    "cannot start the simulated CANopen rig's thread: {e}"
                ))
            })?;
            OpenDevice {
                device: canopen(cfg, ctrl)?,
                guards: vec![Box::new(thread)],
            }
        }
        DeviceSpec::Sim => {
            let (ctrl, dev) = memory::pair(MEMORY_BUS_FRAMES);
            let sim = SimDevice::new(cfg.simdev.clone(), cfg.his)
                .map_err(|e| RuntimeError::Config(e.to_string()))?;
            // Above the loop's priority on the loop's CPU: after any stall of the
            // machine the simulated drive catches up before the loop polls it.
            let cpu = loop_cpu(cfg.rig.cpu);
            let thread = RunningDevice::spawn_pinned(
                sim,
                dev,
                Some((cfg.rig.priority + 5).min(99)),
                Some(cpu),
            )
            .map_err(|e| failed(format!("cannot start the simulated device's thread: {e}")))?;
            OpenDevice {
                device: Box::new(HisrigCanDevice::new(ctrl)),
                guards: vec![Box::new(thread)],
            }
        }
    })
}

/// Runs the CANopen start-up on `bus` (blocking, before the loop starts) and
/// returns the real-time device. A failed start-up is a pre-run check failure.
fn canopen<T: Transport + 'static>(
    cfg: &RigConfig,
    mut bus: T,
) -> Result<Box<dyn Device>, RuntimeError> {
    let period_s = 1.0 / cfg.rig.rate_hz;
    let commissioned = start_up(&mut bus, &cfg.canopen, period_s, &mut |step| {
        tracing::info!("CANopen start-up: {step}");
    })
    .map_err(|e| RuntimeError::StartUp(e.to_string()))?;
    for (node, role, [vendor, product, revision, serial]) in &commissioned.identities {
        tracing::info!(
            "{role} ({node}): vendor 0x{vendor:08X}, product 0x{product:08X}, revision 0x{revision:08X}, serial {serial}"
        );
    }
    Ok(Box::new(CanopenDevice::new(
        bus,
        &cfg.canopen,
        commissioned,
        period_s,
    )))
}

/// The loop's CPU: the configured one, or the last.
pub fn loop_cpu(configured: i32) -> usize {
    if configured < 0 {
        sched::cpu_count() - 1
    } else {
        configured as usize
    }
}
