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
    /// Latest device status; `None` before the first one.
    pub device: Option<DeviceStatus>,
    /// The controller's receive-error counters.
    pub link: LinkCounters,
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
