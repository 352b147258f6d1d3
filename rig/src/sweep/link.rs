//! Translation between the drivers' view of the device and the safety layer's:
//! measurements in, commands out, in the same units and sign convention.

use hisrig_drivers::device::Measurements;
use hisrig_drivers::protocol::{CommandCode, ControllerState, DeviceState};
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
    let pressures_received_s = match m.pressures_received_s {
        [Some(a), Some(b)] => Some(a.min(b)),
        _ => None,
    };
    let device = m.status.map(|s| DeviceStatus {
        state: match s.value.state {
            DeviceState::Disabled => hisrig_safety::DeviceState::Disabled,
            DeviceState::Enabled => hisrig_safety::DeviceState::Enabled,
            DeviceState::Fault => hisrig_safety::DeviceState::Fault,
            DeviceState::EStop => hisrig_safety::DeviceState::EStop,
        },
        fault_bits: s.value.faults.0,
        crc_errors: s.value.rx_crc_errors,
        sequence_errors: s.value.rx_sequence_errors,
        received_s: s.received_s,
    });
    Observation {
        actuators,
        pressures_pa: m.pressures_pa,
        pressures_received_s,
        device,
        link: LinkCounters {
            crc_errors: m.rx.bad_crc,
            sequence_errors: m.rx.lost + m.rx.repeated,
        },
    }
}

/// The protocol command for a supervisor decision.
pub fn command(c: DeviceCommand) -> CommandCode {
    match c {
        DeviceCommand::Enable => CommandCode::Enable,
        DeviceCommand::Disable => CommandCode::Disable,
        DeviceCommand::EStop => CommandCode::EStop,
        DeviceCommand::ClearFault => CommandCode::ClearFault,
    }
}

/// The heartbeat's controller state for a run state.
pub fn heartbeat_state(s: RunState) -> ControllerState {
    match s {
        RunState::Idle => ControllerState::Idle,
        RunState::Armed => ControllerState::Armed,
        RunState::Running => ControllerState::Running,
        RunState::Stopping => ControllerState::Stopping,
        RunState::Fault => ControllerState::Fault,
        RunState::EStop => ControllerState::EStop,
    }
}
