//! The device's state, fault bits and the controller's run state as every device
//! reports or is told them, whatever protocol carries them.

/// The device's own state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceState {
    /// Actuators off (or holding zero), accepting enable.
    Disabled = 0,
    /// Following setpoints.
    Enabled = 1,
    /// A fault is latched; see the fault bits.
    Fault = 2,
    /// Emergency-stopped; latched until cleared.
    EStop = 3,
}

impl DeviceState {
    /// Every state, in code order.
    pub const ALL: [DeviceState; 4] = [
        DeviceState::Disabled,
        DeviceState::Enabled,
        DeviceState::Fault,
        DeviceState::EStop,
    ];

    /// The state's name in recordings and reports.
    pub fn name(self) -> &'static str {
        match self {
            DeviceState::Disabled => "disabled",
            DeviceState::Enabled => "enabled",
            DeviceState::Fault => "fault",
            DeviceState::EStop => "estop",
        }
    }
}

/// Device fault bits. The hisrig CAN protocol carries them as they are
/// (STATUS.faults); another protocol maps its own fault reports onto them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct DeviceFaults(pub u16);

impl DeviceFaults {
    /// No valid setpoint within the device watchdog time.
    pub const WATCHDOG: u16 = 1 << 0;
    /// Left actuator reached a travel limit.
    pub const TRAVEL_LIMIT_LEFT: u16 = 1 << 1;
    /// Right actuator reached a travel limit.
    pub const TRAVEL_LIMIT_RIGHT: u16 = 1 << 2;
    /// E-stop commanded.
    pub const ESTOP: u16 = 1 << 3;
    /// Left load cell above its range.
    pub const FORCE_OVERLOAD_LEFT: u16 = 1 << 4;
    /// Right load cell above its range.
    pub const FORCE_OVERLOAD_RIGHT: u16 = 1 << 5;
    /// Controller heartbeat lost while enabled.
    pub const HEARTBEAT_LOST: u16 = 1 << 6;
    /// The HIS reached a physical limit (accumulator empty, cavitation).
    pub const HYDRAULIC_LIMIT: u16 = 1 << 7;
    /// Internal error of the device.
    pub const INTERNAL: u16 = 1 << 8;

    /// Names of the bits, for reports.
    pub const NAMES: [(u16, &'static str); 9] = [
        (Self::WATCHDOG, "setpoint watchdog"),
        (Self::TRAVEL_LIMIT_LEFT, "left travel limit"),
        (Self::TRAVEL_LIMIT_RIGHT, "right travel limit"),
        (Self::ESTOP, "e-stop"),
        (Self::FORCE_OVERLOAD_LEFT, "left force overload"),
        (Self::FORCE_OVERLOAD_RIGHT, "right force overload"),
        (Self::HEARTBEAT_LOST, "controller heartbeat lost"),
        (Self::HYDRAULIC_LIMIT, "hydraulic limit"),
        (Self::INTERNAL, "internal error"),
    ];

    /// True when `bit` is set.
    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// Names of the set bits.
    pub fn names(self) -> impl Iterator<Item = &'static str> {
        Self::NAMES
            .into_iter()
            .filter(move |(b, _)| self.0 & b != 0)
            .map(|(_, n)| n)
    }
}

/// The controller's run state, as the device is told it each cycle (the hisrig
/// protocol's heartbeat carries it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerState {
    /// Not running.
    Idle = 0,
    /// Pre-run checks passed, ready.
    Armed = 1,
    /// Streaming setpoints.
    Running = 2,
    /// Safe stop in progress.
    Stopping = 3,
    /// Fault latched.
    Fault = 4,
    /// E-stop.
    EStop = 5,
}

impl ControllerState {
    /// Every state, in code order.
    pub const ALL: [ControllerState; 6] = [
        ControllerState::Idle,
        ControllerState::Armed,
        ControllerState::Running,
        ControllerState::Stopping,
        ControllerState::Fault,
        ControllerState::EStop,
    ];

    /// The state's name in recordings and reports.
    pub fn name(self) -> &'static str {
        match self {
            ControllerState::Idle => "idle",
            ControllerState::Armed => "armed",
            ControllerState::Running => "running",
            ControllerState::Stopping => "stopping",
            ControllerState::Fault => "fault",
            ControllerState::EStop => "estop",
        }
    }
}

/// A command the controller gives the device.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceCommand {
    /// Enable the actuators (from disabled, without fault).
    Enable,
    /// Ramp to zero and disable.
    Disable,
    /// Emergency stop: immediate hold and latch.
    EStop,
    /// Clear latched faults (and an e-stop) once their cause is gone.
    ClearFault,
}
