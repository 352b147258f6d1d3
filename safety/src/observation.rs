//! What the safety layer is told each cycle: the latest measurements and device
//! status with their receive times. Plain values, filled in by the loop from the
//! device's measurements (this crate does not depend on the drivers).

use serde::{Deserialize, Serialize};

/// Which of the prototype's two actuators.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    /// Left cylinder (z_L).
    Left,
    /// Right cylinder (z_R).
    Right,
}

impl Side {
    /// Both, left first (the order of every `[_; 2]` in this crate).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// 0 for left, 1 for right.
    pub fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// "left" or "right", for messages.
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Number of pressure channels of the HIS unit (p_ul, p_ll, p_ur, p_lr, p_g1, p_g2).
pub const PRESSURE_CHANNELS: usize = 6;

/// The latest feedback of one actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorObservation {
    /// Measured position (m, positive up), `None` when the device marks it invalid.
    pub position_m: Option<f64>,
    /// Measured load-cell force (N), `None` when invalid.
    pub force_n: Option<f64>,
    /// When this feedback arrived (the loop's monotonic clock, s); `None` if never.
    pub received_s: Option<f64>,
}

/// The device's own state, as its status reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceState {
    /// Actuators off (or holding), accepting enable.
    Disabled,
    /// Following setpoints.
    Enabled,
    /// A fault is latched in the device.
    Fault,
    /// The device is emergency-stopped (commanded or its own button).
    EStop,
}

/// The latest device status.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeviceStatus {
    /// The device state.
    pub state: DeviceState,
    /// The device's fault bits (see `Limits::device_fault_mask`).
    pub fault_bits: u16,
    /// Frames with a bad CRC the device received, modulo 256.
    pub crc_errors: u8,
    /// Frames the device received repeated or after a gap, modulo 256.
    pub sequence_errors: u8,
    /// When this status arrived (s).
    pub received_s: f64,
}

/// The state of the bus the device is on, as its transport reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum BusState {
    /// Error-active: all well.
    #[default]
    Active,
    /// An error counter passed the warning level.
    Warning,
    /// Error-passive.
    Passive,
    /// Bus-off: the controller left the bus.
    BusOff,
    /// The interface is down or gone.
    Down,
}

/// The controller's own link counters, cumulative since start, and the bus state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LinkCounters {
    /// Frames refused for a bad CRC.
    pub crc_errors: u64,
    /// Frames repeated or lost (alive-counter errors).
    pub sequence_errors: u64,
    /// Error frames the bus controller reported.
    pub error_frames: u64,
    /// Sends refused because the transmit queue was full.
    pub tx_queue_full: u64,
    /// Sends and receives that failed otherwise (I/O errors).
    pub io_errors: u64,
    /// The bus state now.
    pub bus: BusState,
}

/// Everything the supervisor is told about the device in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Observation {
    /// Latest feedback per actuator (left, right).
    pub actuators: [ActuatorObservation; 2],
    /// Latest pressures (Pa), in the order of [`PRESSURE_CHANNELS`].
    pub pressures_pa: [f64; PRESSURE_CHANNELS],
    /// When the oldest of the pressure groups arrived (s); `None` if any never did.
    pub pressures_received_s: Option<f64>,
    /// The device measures no pressures (a CANopen rig without pressure
    /// channels): their freshness and range are not checked.
    pub pressures_absent: bool,
    /// Latest device status; `None` before the first one.
    pub device: Option<DeviceStatus>,
    /// The controller's receive-error counters.
    pub link: LinkCounters,
    /// What the nodes of a multi-node device (CANopen drives and measuring
    /// nodes) report or show now, at most [`MAX_NODE_ALARMS`]; empty for a
    /// single-node device.
    pub node_alarms: NodeAlarms,
}

/// The most node alarms one observation carries.
pub const MAX_NODE_ALARMS: usize = 8;

/// The node alarms of one observation.
pub type NodeAlarms = crate::list::FixedList<NodeAlarm, MAX_NODE_ALARMS>;

/// A condition of one node of a multi-node device, present while it lasts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeAlarm {
    /// The node id (CANopen: 1..=127).
    pub node: u8,
    /// What the node is on the rig ("left axis", "forces"), for messages.
    pub role: &'static str,
    /// The condition.
    pub condition: NodeCondition,
}

/// What is wrong with a node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NodeCondition {
    /// Its heartbeat is older than its consumer time (infinite: never heard).
    HeartbeatLost {
        /// Its age (s), on the transport's receive timestamps.
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// Its process data (a cyclic PDO) is older than the limit.
    PdoStale {
        /// Its age (s).
        age_s: f64,
        /// The limit (s).
        limit_s: f64,
    },
    /// It sent an emergency message that no error reset has cleared.
    Emergency {
        /// The emergency error code.
        code: u16,
        /// The error register (0x1001) it sent with it.
        register: u8,
        /// What the code means.
        text: &'static str,
    },
    /// Its drive state machine is in Fault or Fault reaction active.
    DriveFault {
        /// The statusword (0x6041).
        statusword: u16,
    },
    /// Its drive reports a following error (statusword bit 13 in CSP).
    FollowingError {
        /// The statusword.
        statusword: u16,
    },
    /// Its drive sets the statusword's warning bit (7): recorded, the run goes
    /// on.
    Warning {
        /// The statusword.
        statusword: u16,
    },
    /// It left the NMT state OPERATIONAL on its own (or was told to by another
    /// master).
    LeftOperational {
        /// The NMT state it reports now.
        state: &'static str,
    },
}

impl NodeCondition {
    /// True for what stops a run (all but a drive's warning).
    pub fn is_fault(&self) -> bool {
        !matches!(self, NodeCondition::Warning { .. })
    }

    /// True for what the node latches itself and a fault reset clears (its
    /// emergency, its drive fault); the others must be gone before a reset.
    pub fn is_device_side(&self) -> bool {
        matches!(
            self,
            NodeCondition::Emergency { .. }
                | NodeCondition::DriveFault { .. }
                | NodeCondition::FollowingError { .. }
        )
    }

    /// True when `other` is the same kind of condition, whatever the values.
    pub fn same_kind(&self, other: &NodeCondition) -> bool {
        std::mem::discriminant(self) == std::mem::discriminant(other)
    }
}

impl std::fmt::Display for NodeAlarm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} (node {}): ", self.role, self.node)?;
        match self.condition {
            NodeCondition::HeartbeatLost { age_s, limit_s } if age_s.is_finite() => write!(
                f,
                "heartbeat lost, last {:.1} ms ago (limit {:.1} ms)",
                age_s * 1e3,
                limit_s * 1e3
            ),
            NodeCondition::HeartbeatLost { .. } => write!(f, "no heartbeat"),
            NodeCondition::PdoStale { age_s, limit_s } if age_s.is_finite() => write!(
                f,
                "process data {:.1} ms old (limit {:.1} ms)",
                age_s * 1e3,
                limit_s * 1e3
            ),
            NodeCondition::PdoStale { .. } => write!(f, "no process data"),
            NodeCondition::Emergency {
                code,
                register,
                text,
            } => write!(
                f,
                "emergency 0x{code:04X} ({text}), error register 0x{register:02X}"
            ),
            NodeCondition::DriveFault { statusword } => {
                write!(f, "drive fault (statusword 0x{statusword:04X})")
            }
            NodeCondition::FollowingError { statusword } => {
                write!(f, "following error (statusword 0x{statusword:04X})")
            }
            NodeCondition::Warning { statusword } => {
                write!(f, "drive warning (statusword 0x{statusword:04X})")
            }
            NodeCondition::LeftOperational { state } => {
                write!(f, "left OPERATIONAL (now {state})")
            }
        }
    }
}

impl Observation {
    /// The feedback of `side`.
    pub fn actuator(&self, side: Side) -> &ActuatorObservation {
        &self.actuators[side.index()]
    }
}

/// Age (s) of something received at `received_s`, seen at `now_s`: infinite when
/// it never arrived or either time is not finite, so that comparisons against a
/// timeout treat it as stale.
pub fn age_s(received_s: Option<f64>, now_s: f64) -> f64 {
    match received_s {
        Some(t) if t.is_finite() && now_s.is_finite() => now_s - t,
        _ => f64::INFINITY,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_index_the_arrays_left_first() {
        assert_eq!(Side::BOTH.map(Side::index), [0, 1]);
        assert_eq!(Side::Right.to_string(), "right");
    }

    #[test]
    fn ages_of_missing_or_non_finite_times_are_infinite() {
        assert_eq!(age_s(Some(1.0), 1.25), 0.25);
        assert_eq!(age_s(None, 1.0), f64::INFINITY);
        assert_eq!(age_s(Some(f64::NAN), 1.0), f64::INFINITY);
        assert_eq!(age_s(Some(f64::INFINITY), 1.0), f64::INFINITY);
        assert_eq!(age_s(Some(1.0), f64::NAN), f64::INFINITY);
        let o = Observation::default();
        assert_eq!(o.actuator(Side::Right).received_s, None);
    }
}
