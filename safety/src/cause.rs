//! Why the safety layer raised a fault, an e-stop, or failed a pre-run check: one
//! small `Copy` value with the measured value and the limit, so the per-cycle
//! paths can report it without allocating.

use crate::list::FixedList;
use crate::observation::{DeviceState, NodeAlarm, Side};

/// The causes found in one check, in the order found (at most 16; more are counted
/// as dropped).
pub type Causes = FixedList<Cause, 16>;

/// Which sensor a [`Cause::SensorInvalid`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Sensor {
    /// An actuator's position sensor.
    Position(Side),
    /// An actuator's load cell.
    Force(Side),
    /// A pressure channel (index into `Observation::pressures_pa`).
    Pressure(u8),
}

impl std::fmt::Display for Sensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Sensor::Position(s) => write!(f, "{s} position"),
            Sensor::Force(s) => write!(f, "{s} force"),
            Sensor::Pressure(c) => write!(f, "pressure channel {c}"),
        }
    }
}

/// A reason the supervisor latched a fault or an e-stop, or a pre-run check
/// failed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cause {
    /// An actuator's feedback is older than `feedback_timeout_s` (infinite age:
    /// never received).
    FeedbackStale {
        /// Which actuator.
        side: Side,
        /// Its age (s).
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// The device status is older than `status_timeout_s`.
    StatusStale {
        /// Its age (s).
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// The pressures are older than `status_timeout_s`.
    PressuresStale {
        /// Their age (s).
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// A reading is missing (marked invalid) or not a finite number.
    SensorInvalid {
        /// Which sensor.
        sensor: Sensor,
    },
    /// A measured position beyond the stroke plus its margin.
    StrokeExceeded {
        /// Which actuator.
        side: Side,
        /// The measured position (m).
        position_m: f64,
        /// The limit |z| (m).
        limit_m: f64,
    },
    /// A measured force beyond the force limit.
    ForceExceeded {
        /// Which actuator.
        side: Side,
        /// The measured force (N).
        force_n: f64,
        /// The limit |F| (N).
        limit_n: f64,
    },
    /// A measured pressure outside `[pressure_min_pa, pressure_max_pa]`.
    PressureOutOfRange {
        /// The channel.
        channel: u8,
        /// The measured pressure (Pa).
        pressure_pa: f64,
        /// The lower limit (Pa).
        min_pa: f64,
        /// The upper limit (Pa).
        max_pa: f64,
    },
    /// CRC errors (controller and device side together) above the tolerated rate.
    CrcErrors {
        /// Errors beyond the tolerated rate (the leaky bucket's level).
        excess: f64,
        /// The tolerated burst.
        limit: f64,
    },
    /// Alive-counter errors (repeated or lost frames) above the tolerated rate.
    SequenceErrors {
        /// Errors beyond the tolerated rate.
        excess: f64,
        /// The tolerated burst.
        limit: f64,
    },
    /// The device's bus interface is down or gone (unplugged, `ip link set down`).
    BusDown,
    /// The bus controller went bus-off.
    BusOff,
    /// Error frames on the bus above the tolerated rate.
    BusErrors {
        /// Errors beyond the tolerated rate.
        excess: f64,
        /// The tolerated burst.
        limit: f64,
    },
    /// Sends refused on a full transmit queue above the tolerated rate (frames
    /// to the device were dropped).
    SendsRefused {
        /// Refusals beyond the tolerated rate.
        excess: f64,
        /// The tolerated burst.
        limit: f64,
    },
    /// Sends or receives failing with I/O errors above the tolerated rate.
    LinkIoErrors {
        /// Errors beyond the tolerated rate.
        excess: f64,
        /// The tolerated burst.
        limit: f64,
    },
    /// The device reports a fault: its state is Fault, or a bit of
    /// `device_fault_mask` is set.
    DeviceFault {
        /// The device state.
        state: DeviceState,
        /// Its fault bits (all of them, masked or not).
        bits: u16,
    },
    /// The device is not enabled when it should be (did not enable in time after
    /// arming, or disabled itself while in use).
    DeviceNotEnabled {
        /// The state it reports (`None`: no status at all).
        state: Option<DeviceState>,
    },
    /// The program asked for a position that is not a finite number.
    NonFiniteRequest {
        /// Which actuator.
        side: Side,
    },
    /// A measured force too large for "no load" (pre-run check only).
    LoadNotNearZero {
        /// Which actuator.
        side: Side,
        /// The measured force (N).
        force_n: f64,
        /// The tolerance (N).
        tolerance_n: f64,
    },
    /// An actuator is moving (pre-run and reset checks only).
    NotAtRest {
        /// Which actuator.
        side: Side,
    },
    /// The device is not ready to be enabled: no status, or its state is not
    /// Disabled or Enabled (pre-run check only).
    DeviceNotReady {
        /// The state it reports (`None`: no status at all).
        state: Option<DeviceState>,
    },
    /// An e-stop was requested (operator, signal).
    EStopRequested,
    /// The device reports that it is emergency-stopped.
    DeviceEStop,
    /// The HPU status is older than `hpu.link_timeout_s` (infinite: never read).
    HpuLinkLost {
        /// Its age (s).
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// The e-stop chain or the door interlock is open.
    HpuInterlockOpen,
    /// The HPU reports an alarm.
    HpuAlarm {
        /// Its alarm bits (see the HPU register map).
        bits: u16,
    },
    /// The HPU supply pressure is below `hpu.min_supply_pressure_pa`, or the pump
    /// is not running.
    HpuPressureLow {
        /// The supply pressure (Pa).
        pressure_pa: f64,
        /// The minimum (Pa).
        min_pa: f64,
    },
    /// The program's request would have left the envelope (a supervisor built
    /// with [`strict_envelope`](crate::Supervisor::strict_envelope) refuses to
    /// shape it): the run stops instead of clipping silently.
    EnvelopeLeft {
        /// Which actuator.
        side: Side,
        /// Which limits the request broke.
        flags: crate::limit_flags::LimitFlags,
        /// The request (m).
        requested_m: f64,
    },
    /// A node of a multi-node device (a CANopen drive or measuring node) reports
    /// or shows a condition: heartbeat lost, process data stale, emergency,
    /// drive fault, following error, or it left OPERATIONAL (never a warning).
    Node(NodeAlarm),
    /// The test program stopped the run for its own reason (see [`AbortReason`]).
    ProgramAbort {
        /// Why.
        reason: AbortReason,
        /// The value that passed its limit.
        value: f64,
        /// The limit.
        limit: f64,
    },
}

/// Why a test program aborted a run ([`Cause::ProgramAbort`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum AbortReason {
    /// The hardware-in-the-loop energy indicator: the loop added more energy to the
    /// model than allowed (value and limit as fractions of the energy the
    /// specimen dissipated).
    EnergyAdded,
    /// The tracking error between desired and measured displacement passed its
    /// limit (value and limit as fractions of the desired RMS).
    TrackingError,
    /// The numerical model refused its input or went non-finite (value: the
    /// simulated time, s; limit: NaN).
    ModelFailed,
}

impl std::fmt::Display for AbortReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AbortReason::EnergyAdded => "the loop added energy",
            AbortReason::TrackingError => "tracking error",
            AbortReason::ModelFailed => "the model failed",
        })
    }
}

impl Cause {
    /// True for the causes that put the supervisor in EStop rather than Fault.
    pub fn is_estop(&self) -> bool {
        matches!(self, Cause::EStopRequested | Cause::DeviceEStop)
    }

    /// True for what the device latches itself (its fault, its e-stop, its state):
    /// a reset clears these with the device's ClearFault and waits for its status
    /// to confirm, rather than requiring them gone beforehand.
    pub fn is_device_side(&self) -> bool {
        matches!(
            self,
            Cause::DeviceFault { .. }
                | Cause::DeviceNotEnabled { .. }
                | Cause::DeviceNotReady { .. }
                | Cause::DeviceEStop
        ) || matches!(self, Cause::Node(a) if a.condition.is_device_side())
    }

    /// True when `other` is the same condition: the same kind about the same
    /// actuator, sensor or channel, whatever the values. A reset asks whether a
    /// latched cause is still present this way.
    pub fn same_condition(&self, other: &Cause) -> bool {
        use Cause::*;
        match (self, other) {
            (FeedbackStale { side: a, .. }, FeedbackStale { side: b, .. })
            | (StrokeExceeded { side: a, .. }, StrokeExceeded { side: b, .. })
            | (ForceExceeded { side: a, .. }, ForceExceeded { side: b, .. })
            | (NonFiniteRequest { side: a }, NonFiniteRequest { side: b })
            | (LoadNotNearZero { side: a, .. }, LoadNotNearZero { side: b, .. })
            | (NotAtRest { side: a }, NotAtRest { side: b }) => a == b,
            (SensorInvalid { sensor: a }, SensorInvalid { sensor: b }) => a == b,
            (PressureOutOfRange { channel: a, .. }, PressureOutOfRange { channel: b, .. }) => {
                a == b
            }
            (StatusStale { .. }, StatusStale { .. })
            | (PressuresStale { .. }, PressuresStale { .. })
            | (CrcErrors { .. }, CrcErrors { .. })
            | (SequenceErrors { .. }, SequenceErrors { .. })
            | (BusDown, BusDown)
            | (BusOff, BusOff)
            | (BusErrors { .. }, BusErrors { .. })
            | (SendsRefused { .. }, SendsRefused { .. })
            | (LinkIoErrors { .. }, LinkIoErrors { .. })
            | (DeviceFault { .. }, DeviceFault { .. })
            | (DeviceNotEnabled { .. }, DeviceNotEnabled { .. })
            | (DeviceNotReady { .. }, DeviceNotReady { .. })
            | (EStopRequested, EStopRequested)
            | (HpuLinkLost { .. }, HpuLinkLost { .. })
            | (HpuInterlockOpen, HpuInterlockOpen)
            | (HpuAlarm { .. }, HpuAlarm { .. })
            | (HpuPressureLow { .. }, HpuPressureLow { .. })
            | (DeviceEStop, DeviceEStop) => true,
            (EnvelopeLeft { side: a, .. }, EnvelopeLeft { side: b, .. }) => a == b,
            (Node(a), Node(b)) => a.node == b.node && a.condition.same_kind(&b.condition),
            (ProgramAbort { reason: a, .. }, ProgramAbort { reason: b, .. }) => a == b,
            _ => false,
        }
    }
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Cause::FeedbackStale {
                side,
                age_s,
                limit_s,
            } => {
                if age_s.is_finite() {
                    write!(
                        f,
                        "{side} feedback {:.1} ms old (limit {:.1} ms)",
                        age_s * 1e3,
                        limit_s * 1e3
                    )
                } else {
                    write!(f, "no {side} feedback")
                }
            }
            Cause::StatusStale { age_s, limit_s } => {
                if age_s.is_finite() {
                    write!(
                        f,
                        "device status {:.1} ms old (limit {:.1} ms)",
                        age_s * 1e3,
                        limit_s * 1e3
                    )
                } else {
                    write!(f, "no device status")
                }
            }
            Cause::PressuresStale { age_s, limit_s } => {
                if age_s.is_finite() {
                    write!(
                        f,
                        "pressures {:.1} ms old (limit {:.1} ms)",
                        age_s * 1e3,
                        limit_s * 1e3
                    )
                } else {
                    write!(f, "no pressures")
                }
            }
            Cause::SensorInvalid { sensor } => write!(f, "{sensor} reading invalid"),
            Cause::StrokeExceeded {
                side,
                position_m,
                limit_m,
            } => write!(f, "{side} position {position_m} m beyond +-{limit_m} m"),
            Cause::ForceExceeded {
                side,
                force_n,
                limit_n,
            } => write!(f, "{side} force {force_n} N beyond +-{limit_n} N"),
            Cause::PressureOutOfRange {
                channel,
                pressure_pa,
                min_pa,
                max_pa,
            } => write!(
                f,
                "pressure channel {channel} at {pressure_pa} Pa outside [{min_pa}, {max_pa}] Pa"
            ),
            Cause::CrcErrors { excess, limit } => write!(
                f,
                "CRC errors: {excess:.1} beyond the tolerated rate (burst limit {limit})"
            ),
            Cause::SequenceErrors { excess, limit } => write!(
                f,
                "alive-counter errors: {excess:.1} beyond the tolerated rate (burst limit {limit})"
            ),
            Cause::BusDown => write!(f, "bus down: the device's interface is down or gone"),
            Cause::BusOff => write!(f, "bus off: the CAN controller left the bus"),
            Cause::BusErrors { excess, limit } => write!(
                f,
                "bus error frames: {excess:.1} beyond the tolerated rate (burst limit {limit})"
            ),
            Cause::SendsRefused { excess, limit } => write!(
                f,
                "sends refused (transmit queue full): {excess:.1} beyond the tolerated rate (burst limit {limit})"
            ),
            Cause::LinkIoErrors { excess, limit } => write!(
                f,
                "link I/O errors: {excess:.1} beyond the tolerated rate (burst limit {limit})"
            ),
            Cause::DeviceFault { state, bits } => {
                write!(f, "device fault (state {state:?}, bits {bits:#06x})")
            }
            Cause::DeviceNotEnabled { state } => match state {
                Some(s) => write!(f, "device not enabled (state {s:?})"),
                None => write!(f, "device not enabled (no status)"),
            },
            Cause::NonFiniteRequest { side } => {
                write!(f, "program requested a non-finite {side} position")
            }
            Cause::LoadNotNearZero {
                side,
                force_n,
                tolerance_n,
            } => write!(
                f,
                "{side} load {force_n} N not near zero (tolerance {tolerance_n} N)"
            ),
            Cause::NotAtRest { side } => write!(f, "{side} actuator not at rest"),
            Cause::DeviceNotReady { state } => match state {
                Some(s) => write!(f, "device not ready (state {s:?})"),
                None => write!(f, "device not ready (no status)"),
            },
            Cause::EStopRequested => write!(f, "e-stop requested"),
            Cause::DeviceEStop => write!(f, "device e-stop"),
            Cause::HpuLinkLost { age_s, limit_s } => {
                if age_s.is_finite() {
                    write!(
                        f,
                        "HPU link lost: status {:.1} ms old (limit {:.1} ms)",
                        age_s * 1e3,
                        limit_s * 1e3
                    )
                } else {
                    write!(f, "no HPU status")
                }
            }
            Cause::HpuInterlockOpen => write!(f, "HPU interlock chain open (e-stop or door)"),
            Cause::HpuAlarm { bits } => write!(f, "HPU alarm (bits 0x{bits:04X})"),
            Cause::HpuPressureLow {
                pressure_pa,
                min_pa,
            } => write!(
                f,
                "HPU supply pressure {:.2} MPa below {:.2} MPa",
                pressure_pa / 1e6,
                min_pa / 1e6
            ),
            Cause::EnvelopeLeft {
                side,
                flags,
                requested_m,
            } => write!(
                f,
                "the program left the {side} envelope ({flags}) asking for {:.2} mm",
                requested_m * 1e3
            ),
            Cause::Node(alarm) => write!(f, "{alarm}"),
            Cause::ProgramAbort {
                reason: AbortReason::ModelFailed,
                value,
                ..
            } => write!(f, "{} at t = {value:.3} s", AbortReason::ModelFailed),
            Cause::ProgramAbort {
                reason,
                value,
                limit,
            } => write!(f, "{reason}: {value:.3} past the limit {limit:.3}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_carry_the_value_and_the_limit() {
        let c = Cause::FeedbackStale {
            side: Side::Left,
            age_s: 0.0123,
            limit_s: 0.005,
        };
        assert_eq!(c.to_string(), "left feedback 12.3 ms old (limit 5.0 ms)");
        let c = Cause::FeedbackStale {
            side: Side::Right,
            age_s: f64::INFINITY,
            limit_s: 0.005,
        };
        assert_eq!(c.to_string(), "no right feedback");
        let c = Cause::StrokeExceeded {
            side: Side::Right,
            position_m: -0.02,
            limit_m: 0.017,
        };
        assert_eq!(c.to_string(), "right position -0.02 m beyond +-0.017 m");
        let c = Cause::DeviceFault {
            state: DeviceState::Fault,
            bits: 0x11,
        };
        assert_eq!(c.to_string(), "device fault (state Fault, bits 0x0011)");
        assert_eq!(
            Cause::SensorInvalid {
                sensor: Sensor::Pressure(3)
            }
            .to_string(),
            "pressure channel 3 reading invalid"
        );
        assert!(Cause::DeviceEStop.is_estop() && Cause::EStopRequested.is_estop());
        assert!(!Cause::NonFiniteRequest { side: Side::Left }.is_estop());
    }

    #[test]
    fn conditions_compare_by_kind_and_subject_not_value() {
        let a = Cause::FeedbackStale {
            side: Side::Left,
            age_s: 0.01,
            limit_s: 0.005,
        };
        let b = Cause::FeedbackStale {
            side: Side::Left,
            age_s: f64::INFINITY,
            limit_s: 0.005,
        };
        let c = Cause::FeedbackStale {
            side: Side::Right,
            age_s: 0.01,
            limit_s: 0.005,
        };
        assert!(a.same_condition(&b) && !a.same_condition(&c));
        assert!(!a.same_condition(&Cause::DeviceEStop));
        let p = |channel| Cause::PressureOutOfRange {
            channel,
            pressure_pa: 0.0,
            min_pa: 1.0,
            max_pa: 2.0,
        };
        assert!(p(1).same_condition(&p(1)) && !p(1).same_condition(&p(2)));
        assert!(Cause::DeviceEStop.is_device_side());
        assert!(!Cause::EStopRequested.is_device_side());
        assert!(Cause::DeviceFault {
            state: DeviceState::Fault,
            bits: 0
        }
        .is_device_side());
    }

    #[test]
    fn every_cause_has_a_message() {
        let all = [
            Cause::StatusStale {
                age_s: 0.2,
                limit_s: 0.1,
            },
            Cause::StatusStale {
                age_s: f64::INFINITY,
                limit_s: 0.1,
            },
            Cause::PressuresStale {
                age_s: 0.2,
                limit_s: 0.1,
            },
            Cause::PressuresStale {
                age_s: f64::INFINITY,
                limit_s: 0.1,
            },
            Cause::SensorInvalid {
                sensor: Sensor::Position(Side::Left),
            },
            Cause::SensorInvalid {
                sensor: Sensor::Force(Side::Left),
            },
            Cause::ForceExceeded {
                side: Side::Left,
                force_n: 5e4,
                limit_n: 4e4,
            },
            Cause::PressureOutOfRange {
                channel: 1,
                pressure_pa: 0.0,
                min_pa: 1e5,
                max_pa: 2e7,
            },
            Cause::CrcErrors {
                excess: 11.0,
                limit: 10.0,
            },
            Cause::SequenceErrors {
                excess: 11.0,
                limit: 10.0,
            },
            Cause::BusDown,
            Cause::BusOff,
            Cause::BusErrors {
                excess: 11.0,
                limit: 10.0,
            },
            Cause::SendsRefused {
                excess: 11.0,
                limit: 10.0,
            },
            Cause::LinkIoErrors {
                excess: 11.0,
                limit: 10.0,
            },
            Cause::DeviceNotEnabled { state: None },
            Cause::DeviceNotEnabled {
                state: Some(DeviceState::Disabled),
            },
            Cause::NonFiniteRequest { side: Side::Left },
            Cause::LoadNotNearZero {
                side: Side::Left,
                force_n: 600.0,
                tolerance_n: 500.0,
            },
            Cause::NotAtRest { side: Side::Left },
            Cause::DeviceNotReady { state: None },
            Cause::DeviceNotReady {
                state: Some(DeviceState::Fault),
            },
            Cause::EStopRequested,
            Cause::DeviceEStop,
            Cause::HpuInterlockOpen,
            Cause::HpuAlarm { bits: 1 },
            Cause::HpuLinkLost {
                age_s: 0.7,
                limit_s: 0.5,
            },
            Cause::HpuPressureLow {
                pressure_pa: 0.0,
                min_pa: 1e7,
            },
            Cause::EnvelopeLeft {
                side: Side::Left,
                flags: crate::limit_flags::LimitFlags::STROKE,
                requested_m: 0.031,
            },
            Cause::ProgramAbort {
                reason: AbortReason::EnergyAdded,
                value: 0.6,
                limit: 0.5,
            },
        ];
        for c in all {
            assert!(!c.to_string().is_empty());
        }
    }
}
