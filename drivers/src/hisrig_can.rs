//! The hisrig CAN protocol's device: [`HisrigCanDevice`] speaks the rig's message
//! set over any transport and implements the device-neutral
//! [`Device`](crate::device::Device); the loop never sees frames.

use std::time::SystemTime;

use crate::device::{
    ActuatorFeedback, ActuatorSetpoint, ControllerState, Device, DeviceCommand, DeviceError,
    DeviceStatus, Measurements, Outputs, Stamped,
};
use crate::protocol::catalog::Node;
use crate::protocol::e2e::CounterSender;
use crate::protocol::{
    catalog::MESSAGES, Actuator, CommandCode, Message, Receiver, RxError, RxStats, Status,
};
use crate::transport::{BusEvent, LinkAccounting, Transport};

/// Controller heartbeats per second (the device's heartbeat timeout is 0.1 s).
pub const HEARTBEAT_HZ: f64 = 50.0;

/// A device reached over a transport with the rig's CAN protocol.
pub struct HisrigCanDevice<T: Transport> {
    transport: T,
    rx: Receiver,
    counters: [CounterSender; MESSAGES.len()],
    meas: Measurements,
    /// The latest STATUS as the protocol has it (with its setpoint age).
    protocol_status: Option<Stamped<Status>>,
    /// When each pressure group (A, B) last arrived.
    pressures_received_s: [Option<f64>; 2],
    /// Time of the last heartbeat sent (NaN: none yet).
    last_heartbeat_s: f64,
    /// FEEDBACK_L/R frames the device has numbered up to the latest received (its
    /// alive counter unwrapped: lost frames counted; 0 before the first).
    feedback_seq: [u64; 2],
}

/// The protocol's command for a device-neutral one.
pub fn command_code(c: DeviceCommand) -> CommandCode {
    match c {
        DeviceCommand::Enable => CommandCode::Enable,
        DeviceCommand::Disable => CommandCode::Disable,
        DeviceCommand::EStop => CommandCode::EStop,
        DeviceCommand::ClearFault => CommandCode::ClearFault,
    }
}

impl<T: Transport> HisrigCanDevice<T> {
    /// Talks to the device on `transport`.
    pub fn new(transport: T) -> Self {
        HisrigCanDevice {
            transport,
            rx: Receiver::new(Node::Controller),
            counters: [CounterSender::default(); MESSAGES.len()],
            meas: Measurements::default(),
            protocol_status: None,
            pressures_received_s: [None; 2],
            last_heartbeat_s: f64::NAN,
            feedback_seq: [0; 2],
        }
    }

    /// Sends any message of the controller's (e.g. SIM_FAULT to a simulated
    /// device). A full transmit queue is counted and reported as
    /// [`DeviceError::QueueFull`]; every other failure is counted as well.
    pub fn send_message(&mut self, msg: &Message) -> Result<(), DeviceError> {
        let index = msg.catalog_index();
        let frame = msg
            .encode(self.counters[index].advance())
            .map_err(|_| DeviceError::OutOfRange)?;
        let sent = self.transport.send(&frame);
        self.meas.link.on_send(sent)
    }

    /// Drains every pending frame (what [`Device::read`] does).
    pub fn poll(&mut self, now_s: f64) -> &Measurements {
        // Bounded: a babbling bus cannot keep the loop here forever.
        for _ in 0..256 {
            match self.transport.try_recv() {
                Ok(Some(BusEvent::Frame(r))) => match self.rx.accept(&r.frame) {
                    Ok((msg, lost)) => self.absorb(msg, lost, now_s, r.timestamp),
                    // Counted in the receiver's statistics.
                    Err(RxError::Decode(_) | RxError::Repeated(_) | RxError::WrongDirection(_)) => {
                    }
                },
                Ok(Some(BusEvent::Error(e))) => self.meas.link.on_bus_error(e),
                Ok(Some(BusEvent::Foreign { .. })) => self.meas.link.foreign_frames += 1,
                Ok(None) => break,
                Err(e) => {
                    self.meas.link.on_recv_error(e);
                    break;
                }
            }
        }
        self.take_rx_stats(self.rx.stats());
        &self.meas
    }

    /// Sends both actuators' setpoints.
    pub fn send_setpoints(&mut self, setpoints: &[ActuatorSetpoint; 2]) -> Result<(), DeviceError> {
        let mut first = Ok(());
        for actuator in Actuator::BOTH {
            let sp = setpoints[actuator.index()];
            let r = self.send_message(&Message::Setpoint {
                actuator,
                position_m: sp.position_m,
                velocity_m_s: sp.velocity_m_s,
            });
            first = first.and(r);
        }
        first
    }

    /// Sends a command of the protocol.
    pub fn command(&mut self, command: CommandCode) -> Result<(), DeviceError> {
        self.send_message(&Message::Command(command))
    }

    /// Sends the controller heartbeat.
    pub fn heartbeat(&mut self, state: ControllerState) -> Result<(), DeviceError> {
        self.send_message(&Message::Heartbeat(state))
    }

    /// The latest STATUS with the protocol's own fields (`setpoint_age_ms`).
    pub fn protocol_status(&self) -> Option<Stamped<Status>> {
        self.protocol_status
    }

    /// The transport, e.g. to close it.
    pub fn into_transport(self) -> T {
        self.transport
    }

    fn take_rx_stats(&mut self, rx: RxStats) {
        let link = &mut self.meas.link;
        link.rx_accepted = rx.accepted;
        link.rx_refused = rx.refused();
        link.rx_bad_crc = rx.bad_crc;
        link.rx_sequence_errors = rx.lost + rx.repeated;
        link.rx_lost = rx.lost;
    }

    /// Takes a message accepted after `lost` missing frames of its kind.
    fn absorb(&mut self, msg: Message, lost: u8, now_s: f64, timestamp: SystemTime) {
        match msg {
            Message::Feedback {
                actuator,
                position_m,
                force_n,
            } => {
                let i = actuator.index();
                self.feedback_seq[i] += 1 + u64::from(lost);
                self.meas.feedback[i] = Some(Stamped {
                    value: ActuatorFeedback {
                        position_m,
                        force_n,
                    },
                    received_s: now_s,
                    timestamp,
                    sampled_s: None,
                    sequence: Some(self.feedback_seq[i]),
                });
            }
            Message::Status(status) => {
                self.protocol_status = Some(Stamped {
                    value: status,
                    received_s: now_s,
                    timestamp,
                    sampled_s: None,
                    sequence: None,
                });
                self.meas.status = Some(Stamped {
                    value: DeviceStatus {
                        state: status.state,
                        faults: status.faults,
                        peer_crc_errors: status.rx_crc_errors,
                        peer_sequence_errors: status.rx_sequence_errors,
                    },
                    received_s: now_s,
                    timestamp,
                    sampled_s: None,
                    sequence: None,
                });
            }
            Message::PressuresA(p) => {
                self.meas.pressures_pa[..3].copy_from_slice(&p);
                self.pressures_received_s[0] = Some(now_s);
            }
            Message::PressuresB(p) => {
                self.meas.pressures_pa[3..].copy_from_slice(&p);
                self.pressures_received_s[1] = Some(now_s);
            }
            // The receiver only lets the device's messages through.
            _ => {}
        }
        self.meas.pressures_received_s = match self.pressures_received_s {
            [Some(a), Some(b)] => Some(a.min(b)),
            _ => None,
        };
    }
}

impl<T: Transport> Device for HisrigCanDevice<T> {
    fn read(&mut self, now_s: f64) -> &Measurements {
        self.poll(now_s)
    }

    fn write(&mut self, now_s: f64, outputs: &Outputs) -> Result<(), DeviceError> {
        let mut first = Ok(());
        if let Some(c) = outputs.command {
            first = first.and(self.command(command_code(c)));
        }
        if let Some(sp) = &outputs.setpoints {
            first = first.and(self.send_setpoints(sp));
        }
        // The heartbeat at its own rate, from the first write on (NaN: none yet).
        let since_s = now_s - self.last_heartbeat_s;
        let due = since_s.is_nan() || since_s >= 1.0 / HEARTBEAT_HZ - 1e-9;
        if due {
            self.last_heartbeat_s = now_s;
            first = first.and(self.heartbeat(outputs.state));
        }
        first
    }

    fn measurements(&self) -> &Measurements {
        &self.meas
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{DeviceFaults, DeviceState};
    use crate::transport::memory;

    #[test]
    fn setpoints_go_out_and_measurements_come_in() {
        let (ctrl, mut dev) = memory::pair(64);
        let mut d = HisrigCanDevice::new(ctrl);
        d.send_setpoints(&[
            ActuatorSetpoint {
                position_m: 0.001,
                velocity_m_s: None,
            },
            ActuatorSetpoint {
                position_m: -0.001,
                velocity_m_s: Some(0.01),
            },
        ])
        .unwrap();
        let mut dev_rx = Receiver::new(Node::Device);
        let mut got = Vec::new();
        while let Some(BusEvent::Frame(r)) = dev.try_recv().unwrap() {
            got.push(dev_rx.accept(&r.frame).unwrap().0);
        }
        assert_eq!(got.len(), 2);
        assert!(matches!(
            got[1],
            Message::Setpoint {
                actuator: Actuator::Right,
                velocity_m_s: Some(_),
                ..
            }
        ));

        let mut c = CounterSender::default();
        for msg in [
            Message::Feedback {
                actuator: Actuator::Left,
                position_m: Some(0.001),
                force_n: Some(-250.0),
            },
            Message::Status(Status {
                state: DeviceState::Enabled,
                faults: DeviceFaults(0),
                rx_crc_errors: 0,
                rx_sequence_errors: 0,
                setpoint_age_ms: 1,
            }),
            Message::PressuresB([6.4e6, 6.5e6, 6.6e6]),
        ] {
            dev.send(&msg.encode(c.advance()).unwrap()).unwrap();
        }
        dev.send(&crate::protocol::Frame::new(0x555, &[0; 8]).unwrap())
            .unwrap();
        let m = *d.poll(3.0);
        let fb = m.feedback[0].unwrap();
        assert_eq!(fb.value.force_n, Some(-250.0));
        assert_eq!(fb.received_s, 3.0);
        assert!(m.feedback[1].is_none());
        assert_eq!(m.status.unwrap().value.state, DeviceState::Enabled);
        assert_eq!(m.pressures_pa[5], 6.6e6);
        assert_eq!(m.link.rx_refused, 1);
        assert_eq!(m.link.rx_accepted, 3);
    }

    #[test]
    fn a_full_queue_is_counted_not_fatal() {
        let (ctrl, _dev) = memory::pair(1);
        let mut d = HisrigCanDevice::new(ctrl);
        d.command(CommandCode::Enable).unwrap();
        assert_eq!(d.command(CommandCode::Enable), Err(DeviceError::QueueFull));
        assert_eq!(d.measurements().link.tx_queue_full, 1);
    }
}
