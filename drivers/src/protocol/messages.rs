//! The message set as typed Rust values, each encoded to and decoded from frames
//! through the catalog.

use super::catalog::*;
use super::codec::{DecodeError, EncodeError, FrameReader, FrameWriter};
use super::frame::Frame;
pub use crate::device::{ControllerState, DeviceFaults, DeviceState};

/// Which of the prototype's two actuators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Actuator {
    /// Left cylinder (z_L).
    Left,
    /// Right cylinder (z_R).
    Right,
}

impl Actuator {
    /// Both, left first.
    pub const BOTH: [Actuator; 2] = [Actuator::Left, Actuator::Right];

    /// 0 for left, 1 for right.
    pub fn index(self) -> usize {
        match self {
            Actuator::Left => 0,
            Actuator::Right => 1,
        }
    }
}

/// Commands from controller to device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandCode {
    /// Enable the actuators (from disabled, without fault).
    Enable = 1,
    /// Ramp to zero and disable.
    Disable = 2,
    /// Emergency stop: immediate hold and latch.
    EStop = 3,
    /// Clear latched faults (and an e-stop) once their cause is gone.
    ClearFault = 4,
    /// Take the present load-cell readings as zero (disabled, at rest).
    ZeroLoadCells = 5,
}

impl CommandCode {
    fn from_raw(raw: i64) -> Option<CommandCode> {
        Some(match raw {
            1 => CommandCode::Enable,
            2 => CommandCode::Disable,
            3 => CommandCode::EStop,
            4 => CommandCode::ClearFault,
            5 => CommandCode::ZeroLoadCells,
            _ => return None,
        })
    }
}

impl DeviceState {
    fn from_raw(raw: i64) -> Option<DeviceState> {
        Some(match raw {
            0 => DeviceState::Disabled,
            1 => DeviceState::Enabled,
            2 => DeviceState::Fault,
            3 => DeviceState::EStop,
            _ => return None,
        })
    }
}

impl ControllerState {
    fn from_raw(raw: i64) -> Option<ControllerState> {
        Some(match raw {
            0 => ControllerState::Idle,
            1 => ControllerState::Armed,
            2 => ControllerState::Running,
            3 => ControllerState::Stopping,
            4 => ControllerState::Fault,
            5 => ControllerState::EStop,
            _ => return None,
        })
    }
}

/// Faults the simulated device can inject (SIM_FAULT.fault).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimFaultKind {
    /// Drop received and sent frames with a probability (value: parts per million).
    DropFrames = 1,
    /// Add latency to the device's answers (value: microseconds).
    AddLatency = 2,
    /// Freeze sensor readings (value: actuator mask, bit 0 left, bit 1 right).
    FreezeSensor = 3,
    /// Add a bias to the measured forces (value: newtons).
    ForceBias = 4,
    /// Stop sending anything.
    Silence = 5,
    /// Corrupt the CRC of sent frames with a probability (value: ppm).
    CorruptCrc = 6,
}

impl SimFaultKind {
    fn from_raw(raw: i64) -> Option<SimFaultKind> {
        Some(match raw {
            1 => SimFaultKind::DropFrames,
            2 => SimFaultKind::AddLatency,
            3 => SimFaultKind::FreezeSensor,
            4 => SimFaultKind::ForceBias,
            5 => SimFaultKind::Silence,
            6 => SimFaultKind::CorruptCrc,
            _ => return None,
        })
    }
}

/// Device status report.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    /// Device state.
    pub state: DeviceState,
    /// Latched faults.
    pub faults: DeviceFaults,
    /// Received frames with a bad CRC, modulo 256.
    pub rx_crc_errors: u8,
    /// Received frames repeated or after a gap, modulo 256.
    pub rx_sequence_errors: u8,
    /// Time since the last valid setpoint (ms, saturating at 255).
    pub setpoint_age_ms: u8,
}

/// Every message of the set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// A command.
    Command(CommandCode),
    /// A position setpoint with optional velocity feed-forward.
    Setpoint {
        /// Which actuator.
        actuator: Actuator,
        /// Position (m, HIS convention).
        position_m: f64,
        /// Velocity feed-forward (m/s), when used.
        velocity_m_s: Option<f64>,
    },
    /// A measurement.
    Feedback {
        /// Which actuator.
        actuator: Actuator,
        /// Measured position (m), when valid.
        position_m: Option<f64>,
        /// Measured force (N), when valid.
        force_n: Option<f64>,
    },
    /// Controller heartbeat.
    Heartbeat(ControllerState),
    /// Device status.
    Status(Status),
    /// Pressures p_ul, p_ll, p_ur (Pa).
    PressuresA([f64; 3]),
    /// Pressures p_lr, p_g1, p_g2 (Pa).
    PressuresB([f64; 3]),
    /// Fault injection for the simulated device.
    SimFault {
        /// Which fault.
        kind: SimFaultKind,
        /// On or off.
        active: bool,
        /// Magnitude in the kind's unit.
        value: i32,
    },
}

fn pick(
    actuator: Actuator,
    left: &'static MessageDef,
    right: &'static MessageDef,
) -> &'static MessageDef {
    match actuator {
        Actuator::Left => left,
        Actuator::Right => right,
    }
}

impl Message {
    /// The message's place in the catalog (`catalog::MESSAGES`), e.g. to keep one
    /// alive counter per message.
    pub fn catalog_index(&self) -> usize {
        let id = self.def().id;
        MESSAGES.iter().position(|m| m.id == id).unwrap_or(0)
    }

    /// The message's definition in the catalog.
    pub fn def(&self) -> &'static MessageDef {
        match self {
            Message::Command(_) => &COMMAND,
            Message::Setpoint { actuator, .. } => pick(*actuator, &SETPOINT_L, &SETPOINT_R),
            Message::Feedback { actuator, .. } => pick(*actuator, &FEEDBACK_L, &FEEDBACK_R),
            Message::Heartbeat(_) => &HEARTBEAT,
            Message::Status(_) => &STATUS,
            Message::PressuresA(_) => &PRESSURES_A,
            Message::PressuresB(_) => &PRESSURES_B,
            Message::SimFault { .. } => &SIM_FAULT,
        }
    }

    /// Encodes with the given alive counter (0..=15); out-of-range values are refused.
    pub fn encode(&self, counter: u8) -> Result<Frame, EncodeError> {
        let mut w = FrameWriter::new(self.def());
        match *self {
            Message::Command(code) => {
                w.put(&COMMAND_CODE, code as u8 as f64)?;
            }
            Message::Setpoint {
                position_m,
                velocity_m_s,
                ..
            } => {
                w.put(&SETPOINT_POSITION, position_m)?;
                w.put(&SETPOINT_VELOCITY, velocity_m_s.unwrap_or(0.0))?;
                w.put_flag(&SETPOINT_VELOCITY_VALID, velocity_m_s.is_some());
            }
            Message::Feedback {
                position_m,
                force_n,
                ..
            } => {
                w.put(&FEEDBACK_POSITION, position_m.unwrap_or(0.0))?;
                w.put(&FEEDBACK_FORCE, force_n.unwrap_or(0.0))?;
                w.put_flag(&FEEDBACK_POSITION_VALID, position_m.is_some());
                w.put_flag(&FEEDBACK_FORCE_VALID, force_n.is_some());
            }
            Message::Heartbeat(state) => {
                w.put(&HEARTBEAT_STATE, state as u8 as f64)?;
            }
            Message::Status(s) => {
                w.put(&STATUS_STATE, s.state as u8 as f64)?;
                w.put(&STATUS_FAULTS, s.faults.0 as f64)?;
                w.put(&STATUS_RX_CRC_ERRORS, s.rx_crc_errors as f64)?;
                w.put(&STATUS_RX_SEQUENCE_ERRORS, s.rx_sequence_errors as f64)?;
                w.put(&STATUS_SETPOINT_AGE, s.setpoint_age_ms as f64)?;
            }
            Message::PressuresA(p) => {
                for (sig, v) in PRESSURES_A_SIGNALS[2..].iter().zip(p) {
                    w.put(sig, v)?;
                }
            }
            Message::PressuresB(p) => {
                for (sig, v) in PRESSURES_B_SIGNALS[2..].iter().zip(p) {
                    w.put(sig, v)?;
                }
            }
            Message::SimFault {
                kind,
                active,
                value,
            } => {
                w.put(&SIM_FAULT_KIND, kind as u8 as f64)?;
                w.put_flag(&SIM_FAULT_ACTIVE, active);
                w.put(&SIM_FAULT_VALUE, value as f64)?;
            }
        }
        Ok(w.finish(counter))
    }

    /// Decodes any frame: the message and its alive counter, or why it is unusable.
    /// Never panics, whatever the frame holds.
    pub fn decode(frame: &Frame) -> Result<(Message, u8), DecodeError> {
        let def = message(frame.id()).ok_or(DecodeError::UnknownId { id: frame.id() })?;
        let r = FrameReader::new(def, frame)?;
        let msg = match def.id {
            id if id == COMMAND.id => {
                let raw = r.raw(&COMMAND_CODE);
                Message::Command(
                    CommandCode::from_raw(raw).ok_or(r.out_of_range(&COMMAND_CODE, raw as f64))?,
                )
            }
            id if id == SETPOINT_L.id || id == SETPOINT_R.id => Message::Setpoint {
                actuator: if id == SETPOINT_L.id {
                    Actuator::Left
                } else {
                    Actuator::Right
                },
                position_m: r.get(&SETPOINT_POSITION)?,
                velocity_m_s: if r.flag(&SETPOINT_VELOCITY_VALID) {
                    Some(r.get(&SETPOINT_VELOCITY)?)
                } else {
                    None
                },
            },
            id if id == FEEDBACK_L.id || id == FEEDBACK_R.id => Message::Feedback {
                actuator: if id == FEEDBACK_L.id {
                    Actuator::Left
                } else {
                    Actuator::Right
                },
                position_m: if r.flag(&FEEDBACK_POSITION_VALID) {
                    Some(r.get(&FEEDBACK_POSITION)?)
                } else {
                    None
                },
                force_n: if r.flag(&FEEDBACK_FORCE_VALID) {
                    Some(r.get(&FEEDBACK_FORCE)?)
                } else {
                    None
                },
            },
            id if id == HEARTBEAT.id => {
                let raw = r.raw(&HEARTBEAT_STATE);
                Message::Heartbeat(
                    ControllerState::from_raw(raw)
                        .ok_or(r.out_of_range(&HEARTBEAT_STATE, raw as f64))?,
                )
            }
            id if id == STATUS.id => {
                let raw = r.raw(&STATUS_STATE);
                Message::Status(Status {
                    state: DeviceState::from_raw(raw)
                        .ok_or(r.out_of_range(&STATUS_STATE, raw as f64))?,
                    faults: DeviceFaults(r.raw(&STATUS_FAULTS) as u16),
                    rx_crc_errors: r.raw(&STATUS_RX_CRC_ERRORS) as u8,
                    rx_sequence_errors: r.raw(&STATUS_RX_SEQUENCE_ERRORS) as u8,
                    setpoint_age_ms: r.raw(&STATUS_SETPOINT_AGE) as u8,
                })
            }
            id if id == PRESSURES_A.id => {
                let s = &PRESSURES_A_SIGNALS;
                Message::PressuresA([r.get(&s[2])?, r.get(&s[3])?, r.get(&s[4])?])
            }
            id if id == PRESSURES_B.id => {
                let s = &PRESSURES_B_SIGNALS;
                Message::PressuresB([r.get(&s[2])?, r.get(&s[3])?, r.get(&s[4])?])
            }
            _ => {
                let raw = r.raw(&SIM_FAULT_KIND);
                Message::SimFault {
                    kind: SimFaultKind::from_raw(raw)
                        .ok_or(r.out_of_range(&SIM_FAULT_KIND, raw as f64))?,
                    active: r.flag(&SIM_FAULT_ACTIVE),
                    value: r.raw(&SIM_FAULT_VALUE) as i32,
                }
            }
        };
        Ok((msg, r.counter()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn examples() -> Vec<Message> {
        vec![
            Message::Command(CommandCode::EStop),
            Message::Command(CommandCode::ZeroLoadCells),
            Message::Setpoint {
                actuator: Actuator::Left,
                position_m: 0.012345,
                velocity_m_s: Some(-0.31415),
            },
            Message::Setpoint {
                actuator: Actuator::Right,
                position_m: -0.05,
                velocity_m_s: None,
            },
            Message::Feedback {
                actuator: Actuator::Right,
                position_m: Some(-0.000001),
                force_n: Some(-59_999.0),
            },
            Message::Feedback {
                actuator: Actuator::Left,
                position_m: None,
                force_n: Some(12.0),
            },
            Message::Heartbeat(ControllerState::Running),
            Message::Status(Status {
                state: DeviceState::Fault,
                faults: DeviceFaults(DeviceFaults::WATCHDOG | DeviceFaults::ESTOP),
                rx_crc_errors: 3,
                rx_sequence_errors: 250,
                setpoint_age_ms: 21,
            }),
            Message::PressuresA([6.5e6, 25.0e6, 2.0e3]),
            Message::PressuresB([0.0, 32.767e6, 4.0e6]),
            Message::SimFault {
                kind: SimFaultKind::ForceBias,
                active: true,
                value: -1500,
            },
        ]
    }

    #[test]
    fn every_message_round_trips() {
        for (i, m) in examples().into_iter().enumerate() {
            let counter = (i % 16) as u8;
            let f = m.encode(counter).unwrap();
            assert_eq!(f.data().len(), m.def().dlc as usize);
            let (back, c) = Message::decode(&f).unwrap();
            assert_eq!(c, counter);
            // Values come back to within their resolution, so re-encoding the decoded
            // message reproduces the frame bit for bit.
            assert_eq!(back.encode(counter).unwrap(), f, "{m:?} -> {back:?}");
            assert_eq!(std::mem::discriminant(&back), std::mem::discriminant(&m));
        }
    }

    #[test]
    fn physical_values_survive_within_resolution() {
        let m = Message::Setpoint {
            actuator: Actuator::Left,
            position_m: 0.0123456,
            velocity_m_s: Some(-0.314159),
        };
        let (back, _) = Message::decode(&m.encode(0).unwrap()).unwrap();
        match back {
            Message::Setpoint {
                actuator: Actuator::Left,
                position_m,
                velocity_m_s: Some(v),
            } => {
                assert!((position_m - 0.0123456).abs() <= 0.5e-6);
                assert!((v + 0.314159).abs() <= 0.5e-5);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn undefined_enumerations_are_out_of_range() {
        let mut w = FrameWriter::new(&COMMAND);
        w.put(&COMMAND_CODE, 0.0).unwrap();
        assert!(matches!(
            Message::decode(&w.finish(0)),
            Err(DecodeError::OutOfRange { .. })
        ));
        let f = Frame::new(0x123, &[0; 8]).unwrap();
        assert_eq!(
            Message::decode(&f),
            Err(DecodeError::UnknownId { id: 0x123 })
        );
        let f = Frame::new(SETPOINT_L.id, &[0; 8]).unwrap();
        assert!(matches!(
            Message::decode(&f),
            Err(DecodeError::WrongLength { len: 8, .. })
        ));
    }
}
