//! Opens the device a run's [`DeviceSpec`] names: the one place that turns a spec
//! into a [`Device`]. Anything that may block (opening a socket, configuring a
//! drive) happens here, before the loop starts.

use hisrig_drivers::device::{Device, DeviceSpec};
use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::SimDevice;
use hisrig_drivers::transport::memory;
use hisrig_drivers::transport::socketcan::SocketCanTransport;

use crate::config::RigConfig;
use crate::rt::sched;
use crate::RuntimeError;

/// The device of a run and, for the in-process simulation, its thread (stopped
/// when dropped).
pub struct OpenDevice {
    /// The device the loop talks to.
    pub device: Box<dyn Device>,
    /// The simulated device's thread, for `sim`.
    pub sim_thread: Option<RunningDevice>,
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
            sim_thread: None,
        },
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
                sim_thread: Some(thread),
            }
        }
    })
}

/// The loop's CPU: the configured one, or the last.
pub fn loop_cpu(configured: i32) -> usize {
    if configured < 0 {
        sched::cpu_count() - 1
    } else {
        configured as usize
    }
}
