//! The device seam: what the control loop asks of any device, in device-neutral
//! terms. A device is read once per cycle ([`Device::read`]: every pending input
//! drained into [`Measurements`]) and written once ([`Device::write`]: this
//! cycle's [`Outputs`]), as in ros2_control's read -> update -> write. Which device
//! a run uses is a [`DeviceSpec`]; the hisrig CAN protocol's device is
//! `crate::hisrig_can::HisrigCanDevice`.
//!
//! Nothing a device does in `read` or `write` may allocate, block or log, and
//! every failure is returned or counted in its [`LinkDiagnostics`], never
//! dropped: the runtime hands both to the supervisor and the recording.

mod alarm;
mod link;
mod spec;
mod state;

use std::time::SystemTime;

pub use alarm::{NodeAlarm, NodeAlarms, NodeCondition, MAX_NODE_ALARMS};
pub use link::{BusState, LinkDiagnostics};
pub use spec::{DeviceSpec, SpecError, FORMS as SPEC_FORMS};
pub use state::{ControllerState, DeviceCommand, DeviceFaults, DeviceState};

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
    /// The caller's monotonic time (s) of the read that received it.
    pub received_s: f64,
    /// The transport's receive timestamp (kernel timestamp on SocketCAN).
    pub timestamp: SystemTime,
    /// When the device sampled it, on the caller's clock, where the protocol
    /// says (CANopen: the SYNC the drive sampled at); `None` otherwise.
    pub sampled_s: Option<f64>,
    /// The device's number of this message, where it numbers a periodic one
    /// (the hisrig CAN FEEDBACK frames: the alive counter unwrapped, frames lost
    /// counted, 1 for the first received); `None` otherwise. With the device's
    /// fixed period it dates the sample (`hisrig_model::sample_clock`).
    pub sequence: Option<u64>,
}

/// One actuator's feedback.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorFeedback {
    /// Measured position (m), when the device marks it valid.
    pub position_m: Option<f64>,
    /// Measured force (N), when valid.
    pub force_n: Option<f64>,
}

/// The device's own report of its state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceStatus {
    /// Its state machine.
    pub state: DeviceState,
    /// Its fault bits.
    pub faults: DeviceFaults,
    /// Frames with a bad CRC the device received, modulo 256 (0 when the device
    /// does not count them).
    pub peer_crc_errors: u8,
    /// Frames the device received repeated or after a gap, modulo 256 (0 when it
    /// does not count them).
    pub peer_sequence_errors: u8,
}

/// Everything the controller knows about the device.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurements {
    /// Latest feedback per actuator (left, right).
    pub feedback: [Option<Stamped<ActuatorFeedback>>; 2],
    /// Latest HIS pressures p_ul, p_ll, p_ur, p_lr, p_g1, p_g2 (Pa).
    pub pressures_pa: [f64; 6],
    /// When the oldest of the pressures arrived (caller's time, s); `None` until
    /// every one has.
    pub pressures_received_s: Option<f64>,
    /// The device measures no pressures (`pressures_pa` is NaN): the safety
    /// layer does not supervise them.
    pub pressures_absent: bool,
    /// Latest device status.
    pub status: Option<Stamped<DeviceStatus>>,
    /// The link's counters and bus state.
    pub link: LinkDiagnostics,
    /// What the nodes of a multi-node device report or show now (empty for a
    /// single-node device).
    pub node_alarms: NodeAlarms,
}

/// What the controller sends the device in one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outputs {
    /// A command, sent before the setpoints.
    pub command: Option<DeviceCommand>,
    /// Both actuators' setpoints, when the safety layer lets them through.
    pub setpoints: Option<[ActuatorSetpoint; 2]>,
    /// The controller's run state: the device's keep-alive (a device that does
    /// not hear it stops safely on its own).
    pub state: ControllerState,
}

/// Why a write did not fully reach the device. Plain data (no text), so the
/// real-time loop can hold and report it without allocating.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// A value outside the protocol's range (the safety layer should have caught
    /// it): nothing was sent.
    #[error("a value outside the protocol's range: not sent")]
    OutOfRange,
    /// The transmit queue was full: a frame was dropped.
    #[error("transmit queue full, frame dropped")]
    QueueFull,
    /// The interface is down or gone.
    #[error("bus down")]
    BusDown,
    /// The bus controller is bus-off.
    #[error("bus off")]
    BusOff,
    /// The other end closed (in-memory bus).
    #[error("bus closed")]
    Closed,
    /// Any other failure of the operating system (errno).
    #[error("send failed (os error {0})")]
    Io(i32),
}

/// The device interface of the control loop.
pub trait Device: Send {
    /// Drains every pending input; `now_s` is the caller's monotonic time, which
    /// stamps what arrives.
    fn read(&mut self, now_s: f64) -> &Measurements;

    /// Sends this cycle's outputs (`now_s` as for [`Device::read`]). Everything is
    /// attempted; the first failure is returned and every one is counted in the
    /// link diagnostics of the next read.
    fn write(&mut self, now_s: f64, outputs: &Outputs) -> Result<(), DeviceError>;

    /// The latest measurements without reading.
    fn measurements(&self) -> &Measurements;
}
