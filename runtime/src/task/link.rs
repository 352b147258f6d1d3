//! Translation between the device's view (device-neutral measurements and
//! outputs, `hisrig_drivers::device`) and the safety layer's: measurements in,
//! commands out, in the same units and sign convention.

use hisrig_drivers::device::{self as dev, BusState, ControllerState, Measurements};
use hisrig_safety::{
    ActuatorObservation, DeviceCommand, DeviceStatus, LinkCounters, Observation, RunState,
};

/// The safety layer's observation of the latest measurements.
pub fn observation(m: &Measurements) -> Observation {
    let mut actuators = [ActuatorObservation::default(); 2];
    for (a, fb) in actuators.iter_mut().zip(m.feedback.iter()) {
        if let Some(fb) = fb {
            *a = ActuatorObservation {
                position_m: fb.value.position_m,
                force_n: fb.value.force_n,
                received_s: Some(fb.received_s),
            };
        }
    }
    let device = m.status.map(|s| DeviceStatus {
        state: match s.value.state {
            dev::DeviceState::Disabled => hisrig_safety::DeviceState::Disabled,
            dev::DeviceState::Enabled => hisrig_safety::DeviceState::Enabled,
            dev::DeviceState::Fault => hisrig_safety::DeviceState::Fault,
            dev::DeviceState::EStop => hisrig_safety::DeviceState::EStop,
        },
        fault_bits: s.value.faults.0,
        crc_errors: s.value.peer_crc_errors,
        sequence_errors: s.value.peer_sequence_errors,
        received_s: s.received_s,
    });
    let mut node_alarms = hisrig_safety::NodeAlarms::new();
    for a in m.node_alarms.iter() {
        node_alarms.push(node_alarm(a));
    }
    let l = &m.link;
    Observation {
        actuators,
        pressures_pa: m.pressures_pa,
        pressures_received_s: m.pressures_received_s,
        pressures_absent: m.pressures_absent,
        device,
        link: LinkCounters {
            crc_errors: l.rx_bad_crc,
            sequence_errors: l.rx_sequence_errors,
            error_frames: l.error_frames,
            tx_queue_full: l.tx_queue_full,
            io_errors: l.tx_errors + l.rx_errors,
            bus: match l.bus {
                BusState::Active => hisrig_safety::BusState::Active,
                BusState::Warning => hisrig_safety::BusState::Warning,
                BusState::Passive => hisrig_safety::BusState::Passive,
                BusState::BusOff => hisrig_safety::BusState::BusOff,
                BusState::Down => hisrig_safety::BusState::Down,
            },
        },
        node_alarms,
    }
}

/// The safety layer's view of a node alarm.
fn node_alarm(a: &dev::NodeAlarm) -> hisrig_safety::NodeAlarm {
    use dev::NodeCondition as D;
    use hisrig_safety::NodeCondition as S;
    hisrig_safety::NodeAlarm {
        node: a.node,
        role: a.role,
        condition: match a.condition {
            D::HeartbeatLost { age_s, limit_s } => S::HeartbeatLost { age_s, limit_s },
            D::PdoStale { age_s, limit_s } => S::PdoStale { age_s, limit_s },
            D::Emergency {
                code,
                register,
                text,
            } => S::Emergency {
                code,
                register,
                text,
            },
            D::DriveFault { statusword } => S::DriveFault { statusword },
            D::FollowingError { statusword } => S::FollowingError { statusword },
            D::Warning { statusword } => S::Warning { statusword },
            D::LeftOperational { state } => S::LeftOperational { state },
        },
    }
}

/// The device command for a supervisor decision.
pub fn command(c: DeviceCommand) -> dev::DeviceCommand {
    match c {
        DeviceCommand::Enable => dev::DeviceCommand::Enable,
        DeviceCommand::Disable => dev::DeviceCommand::Disable,
        DeviceCommand::EStop => dev::DeviceCommand::EStop,
        DeviceCommand::ClearFault => dev::DeviceCommand::ClearFault,
    }
}

/// The controller state the device is told for a run state.
pub fn controller_state(s: RunState) -> ControllerState {
    match s {
        RunState::Idle => ControllerState::Idle,
        RunState::Armed => ControllerState::Armed,
        RunState::Running => ControllerState::Running,
        RunState::Stopping => ControllerState::Stopping,
        RunState::Fault => ControllerState::Fault,
        RunState::EStop => ControllerState::EStop,
    }
}
