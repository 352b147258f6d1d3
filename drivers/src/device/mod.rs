//! The device the control loop talks to: send setpoints, commands and heartbeats,
//! poll measurements. `CanDevice` implements it over any transport with the rig's
//! protocol; the loop never sees frames.

use std::time::SystemTime;

use crate::protocol::catalog::Node;
use crate::protocol::e2e::CounterSender;
use crate::protocol::{
    catalog::MESSAGES, Actuator, CommandCode, ControllerState, Message, Receiver, RxError, RxStats,
    Status,
};
use crate::transport::{BusEvent, SendError, Transport};

/// One actuator's setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorSetpoint {
    /// Position (m, HIS convention: positive up).
    pub position_m: f64,
    /// Velocity feed-forward (m/s), if used.
    pub velocity_m_s: Option<f64>,
}

/// The latest of one kind of measurement, with when it arrived.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stamped<T> {
    /// The value.
    pub value: T,
    /// The caller's monotonic time (s) of the poll that received it.
    pub received_s: f64,
    /// The transport's receive timestamp (kernel timestamp on SocketCAN).
    pub timestamp: SystemTime,
}

/// One actuator's feedback.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorFeedback {
    /// Measured position (m), when the device marks it valid.
    pub position_m: Option<f64>,
    /// Measured force (N), when valid.
    pub force_n: Option<f64>,
}

/// Everything the controller knows about the device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Latest feedback per actuator (left, right).
    pub feedback: [Option<Stamped<ActuatorFeedback>>; 2],
    /// Latest pressures p_ul, p_ll, p_ur, p_lr, p_g1, p_g2 (Pa), each group stamped.
    pub pressures_pa: [f64; 6],
    /// When each pressure group (A, B) last arrived (caller's time, s).
    pub pressures_received_s: [Option<f64>; 2],
    /// Latest device status.
    pub status: Option<Stamped<Status>>,
    /// Receive statistics (accepted, refused by reason, lost).
    pub rx: RxStats,
    /// Bus error frames seen.
    pub bus_errors: u64,
    /// Frames outside the protocol (extended ids, remote, FD).
    pub foreign_frames: u64,
    /// Frames dropped because the transmit queue was full.
    pub tx_queue_full: u64,
    /// Frames lost to other send errors.
    pub tx_errors: u64,
}

/// Why the device could not be talked to.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// A value outside the protocol's range (the safety layer should have caught it).
    #[error(transparent)]
    Encode(#[from] crate::protocol::codec::EncodeError),
    /// The bus is gone or failed.
    #[error("bus: {0}")]
    Bus(String),
}

/// The device interface of the control loop.
pub trait Device {
    /// Drains every pending frame; `now_s` is the caller's monotonic time.
    fn poll(&mut self, now_s: f64) -> &Measurements;
    /// Sends both actuators' setpoints (a full transmit queue is counted, not an error).
    fn send_setpoints(&mut self, setpoints: &[ActuatorSetpoint; 2]) -> Result<(), DeviceError>;
    /// Sends a command.
    fn command(&mut self, command: CommandCode) -> Result<(), DeviceError>;
    /// Sends the controller heartbeat.
    fn heartbeat(&mut self, state: ControllerState) -> Result<(), DeviceError>;
    /// The latest measurements without polling.
    fn measurements(&self) -> &Measurements;
}

/// A device reached over a transport with the rig's CAN protocol.
pub struct CanDevice<T: Transport> {
    transport: T,
    rx: Receiver,
    counters: [CounterSender; MESSAGES.len()],
    meas: Measurements,
}

impl<T: Transport> CanDevice<T> {
    /// Talks to the device on `transport`.
    pub fn new(transport: T) -> Self {
        CanDevice {
            transport,
            rx: Receiver::new(Node::Controller),
            counters: [CounterSender::default(); MESSAGES.len()],
            meas: Measurements::default(),
        }
    }

    /// Sends any message of the controller's (e.g. SIM_FAULT to a simulated device).
    pub fn send_message(&mut self, msg: &Message) -> Result<(), DeviceError> {
        let index = MESSAGES
            .iter()
            .position(|m| m.id == msg.def().id)
            .unwrap_or(0);
        let frame = msg.encode(self.counters[index].advance())?;
        match self.transport.send(&frame) {
            Ok(()) => Ok(()),
            Err(SendError::QueueFull) => {
                self.meas.tx_queue_full += 1;
                Ok(())
            }
            Err(e) => {
                self.meas.tx_errors += 1;
                Err(DeviceError::Bus(e.to_string()))
            }
        }
    }

    /// The transport, e.g. to close it.
    pub fn into_transport(self) -> T {
        self.transport
    }

    fn absorb(&mut self, msg: Message, now_s: f64, timestamp: SystemTime) {
        match msg {
            Message::Feedback {
                actuator,
                position_m,
                force_n,
            } => {
                self.meas.feedback[actuator.index()] = Some(Stamped {
                    value: ActuatorFeedback {
                        position_m,
                        force_n,
                    },
                    received_s: now_s,
                    timestamp,
                });
            }
            Message::Status(status) => {
                self.meas.status = Some(Stamped {
                    value: status,
                    received_s: now_s,
                    timestamp,
                });
            }
            Message::PressuresA(p) => {
                self.meas.pressures_pa[..3].copy_from_slice(&p);
                self.meas.pressures_received_s[0] = Some(now_s);
            }
            Message::PressuresB(p) => {
                self.meas.pressures_pa[3..].copy_from_slice(&p);
                self.meas.pressures_received_s[1] = Some(now_s);
            }
            // The receiver only lets the device's messages through.
            _ => {}
        }
    }
}

impl<T: Transport> Device for CanDevice<T> {
    fn poll(&mut self, now_s: f64) -> &Measurements {
        // Bounded: a babbling bus cannot keep the loop here forever.
        for _ in 0..256 {
            match self.transport.try_recv() {
                Ok(Some(BusEvent::Frame(r))) => match self.rx.accept(&r.frame) {
                    Ok((msg, _lost)) => self.absorb(msg, now_s, r.timestamp),
                    Err(RxError::Decode(_) | RxError::Repeated(_) | RxError::WrongDirection(_)) => {
                    }
                },
                Ok(Some(BusEvent::Error(_))) => self.meas.bus_errors += 1,
                Ok(Some(BusEvent::Foreign { .. })) => self.meas.foreign_frames += 1,
                Ok(None) => break,
                Err(_) => {
                    self.meas.bus_errors += 1;
                    break;
                }
            }
        }
        self.meas.rx = self.rx.stats();
        &self.meas
    }

    fn send_setpoints(&mut self, setpoints: &[ActuatorSetpoint; 2]) -> Result<(), DeviceError> {
        for actuator in Actuator::BOTH {
            let sp = setpoints[actuator.index()];
            self.send_message(&Message::Setpoint {
                actuator,
                position_m: sp.position_m,
                velocity_m_s: sp.velocity_m_s,
            })?;
        }
        Ok(())
    }

    fn command(&mut self, command: CommandCode) -> Result<(), DeviceError> {
        self.send_message(&Message::Command(command))
    }

    fn heartbeat(&mut self, state: ControllerState) -> Result<(), DeviceError> {
        self.send_message(&Message::Heartbeat(state))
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
        let mut d = CanDevice::new(ctrl);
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
        assert_eq!(m.rx.unknown_id, 1);
        assert_eq!(m.rx.accepted, 3);
    }

    #[test]
    fn a_full_queue_is_counted_not_fatal() {
        let (ctrl, _dev) = memory::pair(1);
        let mut d = CanDevice::new(ctrl);
        d.command(CommandCode::Enable).unwrap();
        d.command(CommandCode::Enable).unwrap();
        assert_eq!(d.measurements().tx_queue_full, 1);
    }
}
