//! CiA 402 device control (controlword 0x6040, statusword 0x6041), both sides.
//!
//! The drive states, the commands and the transition table; the drive's
//! machine for the simulated axes ([`DriveStateMachine`]); the master's
//! per-axis [`Sequencer`] for the real-time loop.
//!
//! Pure logic written from the CiA 402 state machine: no I/O, no allocation,
//! every type `Copy`. The transition numbers in the comments are those of the
//! standard's state diagram (0 and 1 at power-on, 2 to 12 and 16 commanded,
//! 13 and 14 on a fault, 15 on a fault reset).

use std::fmt;

/// Statusword (0x6041) bits.
pub mod statusword {
    /// Bit 0: ready to switch on.
    pub const READY_TO_SWITCH_ON: u16 = 1 << 0;
    /// Bit 1: switched on.
    pub const SWITCHED_ON: u16 = 1 << 1;
    /// Bit 2: operation enabled.
    pub const OPERATION_ENABLED: u16 = 1 << 2;
    /// Bit 3: fault.
    pub const FAULT: u16 = 1 << 3;
    /// Bit 4: voltage enabled (high-level power applied).
    pub const VOLTAGE_ENABLED: u16 = 1 << 4;
    /// Bit 5: quick stop, active low (0 = the drive reacts to a quick stop request).
    pub const QUICK_STOP: u16 = 1 << 5;
    /// Bit 6: switch on disabled.
    pub const SWITCH_ON_DISABLED: u16 = 1 << 6;
    /// Bit 7: warning.
    pub const WARNING: u16 = 1 << 7;
    /// Bit 9: remote (the controlword is processed).
    pub const REMOTE: u16 = 1 << 9;
    /// Bit 10: target reached.
    pub const TARGET_REACHED: u16 = 1 << 10;
    /// Bit 11: internal limit active.
    pub const INTERNAL_LIMIT: u16 = 1 << 11;
    /// Bit 12 in cyclic synchronous position mode: the drive follows the command value.
    pub const CSP_FOLLOWS_TARGET: u16 = 1 << 12;
    /// Bit 13 in cyclic synchronous position mode: following error.
    pub const CSP_FOLLOWING_ERROR: u16 = 1 << 13;

    /// Bit 4: high-level power is applied.
    pub const fn voltage_enabled(sw: u16) -> bool {
        sw & VOLTAGE_ENABLED != 0
    }

    /// Bit 5 is low. The state decides what it means: in the states whose mask
    /// covers bit 5 (ready to switch on, switched on, operation enabled, quick
    /// stop active) low means a quick stop is being executed or held.
    pub const fn quick_stop_low(sw: u16) -> bool {
        sw & QUICK_STOP == 0
    }

    /// Bit 7: warning.
    pub const fn warning(sw: u16) -> bool {
        sw & WARNING != 0
    }

    /// Bit 9: remote.
    pub const fn remote(sw: u16) -> bool {
        sw & REMOTE != 0
    }

    /// Bit 10: target reached.
    pub const fn target_reached(sw: u16) -> bool {
        sw & TARGET_REACHED != 0
    }

    /// Bit 11: internal limit active.
    pub const fn internal_limit(sw: u16) -> bool {
        sw & INTERNAL_LIMIT != 0
    }

    /// Bit 12 (CSP): the drive follows the command value.
    pub const fn follows_target(sw: u16) -> bool {
        sw & CSP_FOLLOWS_TARGET != 0
    }

    /// Bit 13 (CSP): following error.
    pub const fn following_error(sw: u16) -> bool {
        sw & CSP_FOLLOWING_ERROR != 0
    }
}

/// Controlword (0x6040) bits.
pub mod controlword {
    /// Bit 0: switch on.
    pub const SWITCH_ON: u16 = 1 << 0;
    /// Bit 1: enable voltage.
    pub const ENABLE_VOLTAGE: u16 = 1 << 1;
    /// Bit 2: quick stop, active low (0 = quick stop).
    pub const QUICK_STOP: u16 = 1 << 2;
    /// Bit 3: enable operation.
    pub const ENABLE_OPERATION: u16 = 1 << 3;
    /// Bit 7: fault reset (acts on its rising edge).
    pub const FAULT_RESET: u16 = 1 << 7;
    /// Bit 8: halt.
    pub const HALT: u16 = 1 << 8;
    /// Bits 4 to 6 (operation mode specific) and 8 (halt): unused in cyclic
    /// synchronous position mode, the [`Sequencer`](super::Sequencer) keeps them 0.
    pub const CSP_UNUSED: u16 = 0x0070 | HALT;
}

/// A state of the CiA 402 drive state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum State {
    /// Not ready to switch on: power-on self test, left automatically.
    NotReadyToSwitchOn,
    /// Switch on disabled: no power to the motor, the drive accepts commands.
    SwitchOnDisabled,
    /// Ready to switch on.
    ReadyToSwitchOn,
    /// Switched on: high-level power applied, drive function disabled.
    SwitchedOn,
    /// Operation enabled: the drive follows its command values.
    OperationEnabled,
    /// Quick stop active: the quick stop reaction is executed or held.
    QuickStopActive,
    /// Fault reaction active: the drive reacts to a fault, left automatically.
    FaultReactionActive,
    /// Fault: left only by a fault reset.
    Fault,
}

/// Statusword mask of the states that ignore bit 5.
const MASK_4F: u16 = 0x4F;
/// Statusword mask of the states that include bit 5.
const MASK_6F: u16 = 0x6F;

impl State {
    /// Every state, in the order of the standard's table.
    pub const ALL: [State; 8] = [
        State::NotReadyToSwitchOn,
        State::SwitchOnDisabled,
        State::ReadyToSwitchOn,
        State::SwitchedOn,
        State::OperationEnabled,
        State::QuickStopActive,
        State::FaultReactionActive,
        State::Fault,
    ];

    /// The state a statusword shows, by the masks of the table (0x4F for not
    /// ready, switch on disabled, fault reaction active and fault; 0x6F for the
    /// others); `None` for a word matching no state.
    pub const fn from_statusword(sw: u16) -> Option<State> {
        match sw & MASK_4F {
            0x00 => return Some(State::NotReadyToSwitchOn),
            0x40 => return Some(State::SwitchOnDisabled),
            0x0F => return Some(State::FaultReactionActive),
            0x08 => return Some(State::Fault),
            _ => {}
        }
        match sw & MASK_6F {
            0x21 => Some(State::ReadyToSwitchOn),
            0x23 => Some(State::SwitchedOn),
            0x27 => Some(State::OperationEnabled),
            0x07 => Some(State::QuickStopActive),
            _ => None,
        }
    }

    /// The statusword mask that identifies this state (0x4F or 0x6F).
    pub const fn statusword_mask(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn
            | State::SwitchOnDisabled
            | State::FaultReactionActive
            | State::Fault => MASK_4F,
            State::ReadyToSwitchOn
            | State::SwitchedOn
            | State::OperationEnabled
            | State::QuickStopActive => MASK_6F,
        }
    }

    /// The canonical statusword of this state: the table's bits under its mask
    /// (bit 5 = 1 in ready to switch on, switched on and operation enabled),
    /// every other bit 0.
    pub const fn statusword(self) -> u16 {
        match self {
            State::NotReadyToSwitchOn => 0x00,
            State::SwitchOnDisabled => 0x40,
            State::ReadyToSwitchOn => 0x21,
            State::SwitchedOn => 0x23,
            State::OperationEnabled => 0x27,
            State::QuickStopActive => 0x07,
            State::FaultReactionActive => 0x0F,
            State::Fault => 0x08,
        }
    }

    /// The standard's name of the state.
    pub const fn name(self) -> &'static str {
        match self {
            State::NotReadyToSwitchOn => "not ready to switch on",
            State::SwitchOnDisabled => "switch on disabled",
            State::ReadyToSwitchOn => "ready to switch on",
            State::SwitchedOn => "switched on",
            State::OperationEnabled => "operation enabled",
            State::QuickStopActive => "quick stop active",
            State::FaultReactionActive => "fault reaction active",
            State::Fault => "fault",
        }
    }

    /// Fault reaction active or fault.
    pub const fn is_fault(self) -> bool {
        matches!(self, State::FaultReactionActive | State::Fault)
    }

    /// High-level power is applied (statusword bit 4 of the simulated drive):
    /// switched on, operation enabled, quick stop active, fault reaction active.
    pub const fn voltage_enabled(self) -> bool {
        matches!(
            self,
            State::SwitchedOn
                | State::OperationEnabled
                | State::QuickStopActive
                | State::FaultReactionActive
        )
    }

    /// The drive function is enabled (the drive controls the motor): operation
    /// enabled, and the stopping reactions of quick stop active and fault
    /// reaction active.
    pub const fn drive_function_enabled(self) -> bool {
        matches!(
            self,
            State::OperationEnabled | State::QuickStopActive | State::FaultReactionActive
        )
    }

    /// The command a master keeps sending to stay in this state: it causes no
    /// transition here (disable voltage where the drive needs no command).
    pub const fn holding_command(self) -> Command {
        match self {
            State::ReadyToSwitchOn => Command::Shutdown,
            State::SwitchedOn => Command::SwitchOn,
            State::OperationEnabled => Command::EnableOperation,
            State::QuickStopActive => Command::QuickStop,
            State::NotReadyToSwitchOn
            | State::SwitchOnDisabled
            | State::FaultReactionActive
            | State::Fault => Command::DisableVoltage,
        }
    }
}

impl fmt::Display for State {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A device control command of the controlword.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Command {
    /// Shutdown (0x06).
    Shutdown,
    /// Switch on (0x07, same word as disable operation).
    SwitchOn,
    /// Disable voltage (0x00).
    DisableVoltage,
    /// Quick stop (0x02).
    QuickStop,
    /// Disable operation (0x07, same word as switch on).
    DisableOperation,
    /// Enable operation (0x0F).
    EnableOperation,
    /// Fault reset (0x80): acts on a rising edge of bit 7.
    FaultReset,
}

impl Command {
    /// Every command.
    pub const ALL: [Command; 7] = [
        Command::Shutdown,
        Command::SwitchOn,
        Command::DisableVoltage,
        Command::QuickStop,
        Command::DisableOperation,
        Command::EnableOperation,
        Command::FaultReset,
    ];

    /// The controlword of the command, bits 4 to 6 and 8 (halt) 0. A fault
    /// reset acts only when the previous word had bit 7 clear.
    pub const fn controlword(self) -> u16 {
        match self {
            Command::Shutdown => 0x06,
            Command::SwitchOn => 0x07,
            Command::DisableVoltage => 0x00,
            Command::QuickStop => 0x02,
            Command::DisableOperation => 0x07,
            Command::EnableOperation => 0x0F,
            Command::FaultReset => 0x80,
        }
    }

    /// The command a controlword carries, by the masks of the table: shutdown
    /// (cw & 0x87) == 0x06, switch on (cw & 0x8F) == 0x07, enable operation
    /// (cw & 0x8F) == 0x0F, disable voltage (cw & 0x82) == 0, quick stop
    /// (cw & 0x86) == 0x02, fault reset bit 7 set (the level: the rising edge is
    /// the drive's to detect, see [`DriveStateMachine::decode_controlword`]).
    ///
    /// 0x07 decodes as [`Command::SwitchOn`]: it means disable operation in
    /// operation enabled, which [`Command::decode_in`] resolves. The masks
    /// cover every 16-bit word, so the result is `Some` for every word today;
    /// `None` is kept for words a future table leaves undefined.
    pub const fn decode(cw: u16) -> Option<Command> {
        if cw & controlword::FAULT_RESET != 0 {
            Some(Command::FaultReset)
        } else if cw & 0x82 == 0 {
            Some(Command::DisableVoltage)
        } else if cw & 0x86 == 0x02 {
            Some(Command::QuickStop)
        } else if cw & 0x87 == 0x06 {
            Some(Command::Shutdown)
        } else if cw & 0x8F == 0x07 {
            Some(Command::SwitchOn)
        } else if cw & 0x8F == 0x0F {
            Some(Command::EnableOperation)
        } else {
            None
        }
    }

    /// [`Command::decode`] as a drive in `state` reads it: 0x07 is disable
    /// operation in operation enabled and switch on everywhere else.
    pub const fn decode_in(cw: u16, state: State) -> Option<Command> {
        match Command::decode(cw) {
            Some(Command::SwitchOn) if matches!(state, State::OperationEnabled) => {
                Some(Command::DisableOperation)
            }
            other => other,
        }
    }

    /// The standard's name of the command.
    pub const fn name(self) -> &'static str {
        match self {
            Command::Shutdown => "shutdown",
            Command::SwitchOn => "switch on",
            Command::DisableVoltage => "disable voltage",
            Command::QuickStop => "quick stop",
            Command::DisableOperation => "disable operation",
            Command::EnableOperation => "enable operation",
            Command::FaultReset => "fault reset",
        }
    }
}

impl fmt::Display for Command {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The quick-stop option code (object 0x605A): how the drive stops on a quick
/// stop and whether it then stays in quick stop active.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct QuickStopOptionCode(pub i16);

impl QuickStopOptionCode {
    /// 2: stop on the quick stop ramp, then switch on disabled (the simulated
    /// axes' EDS default).
    pub const DEFAULT: QuickStopOptionCode = QuickStopOptionCode(2);

    /// Codes 5 to 8: the drive stays in quick stop active once stopped, and
    /// enable operation there returns to operation enabled (transition 16).
    /// Every other code leaves quick stop active for switch on disabled by
    /// itself once the stop is done (transition 12).
    pub const fn stays_in_quick_stop(self) -> bool {
        matches!(self.0, 5..=8)
    }
}

impl Default for QuickStopOptionCode {
    fn default() -> Self {
        QuickStopOptionCode::DEFAULT
    }
}

/// The drive's transition table: the state `command` leads to from `state`,
/// `None` where the table has no transition for it (the drive stays).
///
/// 2 switch on disabled -> ready to switch on on shutdown; 3 ready -> switched
/// on on switch on; 4 switched on -> operation enabled on enable operation;
/// 5 operation enabled -> switched on on disable operation; 6 switched on ->
/// ready on shutdown; 7 ready -> switch on disabled on disable voltage or quick
/// stop; 8 operation enabled -> ready on shutdown; 9 operation enabled ->
/// switch on disabled on disable voltage; 10 switched on -> switch on disabled
/// on disable voltage or quick stop; 11 operation enabled -> quick stop active
/// on quick stop; 12 quick stop active -> switch on disabled on disable
/// voltage; 15 fault -> switch on disabled on fault reset; 16 quick stop active
/// -> operation enabled on enable operation, only when `quick_stop` stays in
/// quick stop active (codes 5 to 8).
///
/// The commands are taken by meaning: 0x07 in operation enabled is disable
/// operation, see [`Command::decode_in`].
pub const fn transition(
    state: State,
    command: Command,
    quick_stop: QuickStopOptionCode,
) -> Option<State> {
    use Command as C;
    use State as S;
    match (state, command) {
        (S::SwitchOnDisabled, C::Shutdown) => Some(S::ReadyToSwitchOn), // 2
        (S::ReadyToSwitchOn, C::SwitchOn) => Some(S::SwitchedOn),       // 3
        (S::SwitchedOn, C::EnableOperation) => Some(S::OperationEnabled), // 4
        (S::OperationEnabled, C::DisableOperation) => Some(S::SwitchedOn), // 5
        (S::SwitchedOn, C::Shutdown) => Some(S::ReadyToSwitchOn),       // 6
        (S::ReadyToSwitchOn, C::DisableVoltage | C::QuickStop) => Some(S::SwitchOnDisabled), // 7
        (S::OperationEnabled, C::Shutdown) => Some(S::ReadyToSwitchOn), // 8
        (S::OperationEnabled, C::DisableVoltage) => Some(S::SwitchOnDisabled), // 9
        (S::SwitchedOn, C::DisableVoltage | C::QuickStop) => Some(S::SwitchOnDisabled), // 10
        (S::OperationEnabled, C::QuickStop) => Some(S::QuickStopActive), // 11
        (S::QuickStopActive, C::DisableVoltage) => Some(S::SwitchOnDisabled), // 12
        (S::Fault, C::FaultReset) => Some(S::SwitchOnDisabled),         // 15
        (S::QuickStopActive, C::EnableOperation) if quick_stop.stays_in_quick_stop() => {
            Some(S::OperationEnabled) // 16
        }
        _ => None,
    }
}

/// Automatic transition 1: not ready to switch on -> switch on disabled once
/// the drive has initialised (transition 0, start -> not ready, is the power-on).
pub const fn power_on_done_transition(state: State) -> Option<State> {
    match state {
        State::NotReadyToSwitchOn => Some(State::SwitchOnDisabled),
        _ => None,
    }
}

/// Automatic transition 13: any state -> fault reaction active when a fault
/// occurs (`None` when already fault reaction active or fault).
pub const fn fault_transition(state: State) -> Option<State> {
    match state {
        State::FaultReactionActive | State::Fault => None,
        _ => Some(State::FaultReactionActive),
    }
}

/// Automatic transition 14: fault reaction active -> fault once the reaction is done.
pub const fn fault_reaction_done_transition(state: State) -> Option<State> {
    match state {
        State::FaultReactionActive => Some(State::Fault),
        _ => None,
    }
}

/// Automatic transition 12: quick stop active -> switch on disabled once the
/// quick stop is done, for the option codes that do not stay in quick stop
/// active (every code but 5 to 8).
pub const fn quick_stop_done_transition(
    state: State,
    quick_stop: QuickStopOptionCode,
) -> Option<State> {
    match state {
        State::QuickStopActive if !quick_stop.stays_in_quick_stop() => {
            Some(State::SwitchOnDisabled)
        }
        _ => None,
    }
}

/// The statusword bits a drive sets besides those of its state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ExtraBits {
    /// Bit 7: warning.
    pub warning: bool,
    /// Bit 9: remote.
    pub remote: bool,
    /// Bit 10: target reached.
    pub target_reached: bool,
    /// Bit 11: internal limit active.
    pub internal_limit: bool,
    /// Bit 12 (CSP): the drive follows the command value (shown in operation enabled only).
    pub follows_target: bool,
    /// Bit 13 (CSP): following error.
    pub following_error: bool,
}

impl ExtraBits {
    /// No extra bit set.
    pub const NONE: ExtraBits = ExtraBits {
        warning: false,
        remote: false,
        target_reached: false,
        internal_limit: false,
        follows_target: false,
        following_error: false,
    };

    /// The bits as a statusword fragment.
    pub const fn bits(self) -> u16 {
        let mut sw = 0;
        if self.warning {
            sw |= statusword::WARNING;
        }
        if self.remote {
            sw |= statusword::REMOTE;
        }
        if self.target_reached {
            sw |= statusword::TARGET_REACHED;
        }
        if self.internal_limit {
            sw |= statusword::INTERNAL_LIMIT;
        }
        if self.follows_target {
            sw |= statusword::CSP_FOLLOWS_TARGET;
        }
        if self.following_error {
            sw |= statusword::CSP_FOLLOWING_ERROR;
        }
        sw
    }
}

/// The drive side of the state machine, for the simulated axes: the state, the
/// previous controlword (for the fault reset edge), the quick-stop option code
/// and whether a fault's cause is still present.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DriveStateMachine {
    state: State,
    previous_controlword: u16,
    quick_stop: QuickStopOptionCode,
    fault_cause_present: bool,
}

impl DriveStateMachine {
    /// A drive at power-on (transition 0): not ready to switch on, previous
    /// controlword 0.
    pub const fn new(quick_stop: QuickStopOptionCode) -> Self {
        DriveStateMachine {
            state: State::NotReadyToSwitchOn,
            previous_controlword: 0,
            quick_stop,
            fault_cause_present: false,
        }
    }

    /// The current state.
    pub const fn state(&self) -> State {
        self.state
    }

    /// In operation enabled: the drive follows its command values.
    pub const fn is_operation_enabled(&self) -> bool {
        matches!(self.state, State::OperationEnabled)
    }

    /// The drive holds high-level power (statusword bit 4), see [`State::voltage_enabled`].
    pub const fn voltage_enabled(&self) -> bool {
        self.state.voltage_enabled()
    }

    /// The last controlword received.
    pub const fn previous_controlword(&self) -> u16 {
        self.previous_controlword
    }

    /// The quick-stop option code in use (0x605A).
    pub const fn quick_stop_option(&self) -> QuickStopOptionCode {
        self.quick_stop
    }

    /// Sets the quick-stop option code (a write of 0x605A).
    pub fn set_quick_stop_option(&mut self, quick_stop: QuickStopOptionCode) {
        self.quick_stop = quick_stop;
    }

    /// Whether a fault's cause is still present: while it is, a fault reset
    /// leaves the drive in fault.
    pub fn set_fault_cause_present(&mut self, present: bool) {
        self.fault_cause_present = present;
    }

    /// The command this drive reads in `cw` now: fault reset only on a rising
    /// edge of bit 7 (`None` while bit 7 stays high), otherwise
    /// [`Command::decode_in`] in the current state.
    pub const fn decode_controlword(&self, cw: u16) -> Option<Command> {
        if cw & controlword::FAULT_RESET != 0 {
            if self.previous_controlword & controlword::FAULT_RESET == 0 {
                Some(Command::FaultReset)
            } else {
                None
            }
        } else {
            Command::decode_in(cw, self.state)
        }
    }

    /// Applies a received controlword: at most one table transition. Returns
    /// (from, to) when the state changed.
    pub fn on_controlword(&mut self, cw: u16) -> Option<(State, State)> {
        let command = self.decode_controlword(cw);
        self.previous_controlword = cw;
        let to = transition(self.state, command?, self.quick_stop)?;
        if self.state == State::Fault && self.fault_cause_present {
            return None;
        }
        self.change(to)
    }

    /// Transition 1: initialisation done (not ready -> switch on disabled).
    pub fn power_on_done(&mut self) -> Option<(State, State)> {
        self.change(power_on_done_transition(self.state)?)
    }

    /// Transition 13: a fault occurred (-> fault reaction active). Raising a
    /// fault does not mark its cause as present: a drive whose cause persists
    /// also calls [`DriveStateMachine::set_fault_cause_present`].
    pub fn fault(&mut self) -> Option<(State, State)> {
        self.change(fault_transition(self.state)?)
    }

    /// Transition 14: the fault reaction is done (-> fault).
    pub fn fault_reaction_done(&mut self) -> Option<(State, State)> {
        self.change(fault_reaction_done_transition(self.state)?)
    }

    /// Transition 12 (automatic): the quick stop is done; -> switch on disabled
    /// unless the option code stays in quick stop active.
    pub fn quick_stop_done(&mut self) -> Option<(State, State)> {
        self.change(quick_stop_done_transition(self.state, self.quick_stop)?)
    }

    /// The statusword: the state's canonical bits, bit 4 when the drive holds
    /// power, and `extra` (bit 12 only in operation enabled).
    pub const fn statusword(&self, extra: ExtraBits) -> u16 {
        let mut sw = self.state.statusword() | extra.bits();
        if self.state.voltage_enabled() {
            sw |= statusword::VOLTAGE_ENABLED;
        }
        if !self.is_operation_enabled() {
            sw &= !statusword::CSP_FOLLOWS_TARGET;
        }
        sw
    }

    fn change(&mut self, to: State) -> Option<(State, State)> {
        if to == self.state {
            return None;
        }
        let from = self.state;
        self.state = to;
        Some((from, to))
    }
}

impl Default for DriveStateMachine {
    fn default() -> Self {
        DriveStateMachine::new(QuickStopOptionCode::DEFAULT)
    }
}

/// What the master's [`Sequencer`] drives an axis to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Goal {
    /// Operation enabled (shutdown, switch on, enable operation as needed).
    Enabled,
    /// Ready to switch on: from operation enabled through disable operation,
    /// then shutdown.
    Disabled,
    /// Switch on disabled through disable voltage.
    Off,
    /// The rig's e-stop: quick stop from operation enabled (the drive's quick
    /// stop reaction), then disable voltage, to switch on disabled.
    QuickStopped,
    /// From fault, a fault reset edge (0x00 for one cycle, then 0x80), to
    /// switch on disabled. The only goal that sends bit 7.
    FaultReset,
}

impl Goal {
    /// Every goal.
    pub const ALL: [Goal; 5] = [
        Goal::Enabled,
        Goal::Disabled,
        Goal::Off,
        Goal::QuickStopped,
        Goal::FaultReset,
    ];

    /// The state the goal ends in.
    pub const fn target(self) -> State {
        match self {
            Goal::Enabled => State::OperationEnabled,
            Goal::Disabled => State::ReadyToSwitchOn,
            Goal::Off | Goal::QuickStopped | Goal::FaultReset => State::SwitchOnDisabled,
        }
    }

    /// A short name for logs.
    pub const fn name(self) -> &'static str {
        match self {
            Goal::Enabled => "enabled",
            Goal::Disabled => "disabled",
            Goal::Off => "off",
            Goal::QuickStopped => "quick stopped",
            Goal::FaultReset => "fault reset",
        }
    }
}

impl fmt::Display for Goal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// How far a [`Sequencer`] got.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// Walking to the goal; the last state the statusword showed (`None`
    /// before any valid statusword).
    InProgress {
        /// The last state seen.
        state: Option<State>,
    },
    /// The drive shows the goal's state.
    Reached,
    /// The statusword did not show the next state within the step timeout.
    /// Latched until the next [`Sequencer::set_goal`].
    TimedOut {
        /// The goal being walked to.
        goal: Goal,
        /// The state the drive was stuck in (`None`: no valid statusword seen).
        state: Option<State>,
    },
    /// The drive reports fault or fault reaction active while the goal is not
    /// a fault reset, or after any goal was reached. Latched until the next
    /// [`Sequencer::set_goal`]; a reset is the rig's decision.
    Faulted,
    /// The goal cannot be walked to from the drive's state (enabled or
    /// disabled from quick stop active: go off first; fault reset when there is
    /// no fault). Latched until the next [`Sequencer::set_goal`].
    Refused,
    /// The goal was reached, then the drive left its state by itself (not for
    /// a fault). The sequencer does not walk back on its own (no automatic
    /// re-enable). Latched until the next [`Sequencer::set_goal`].
    Dropped {
        /// The state the drive went to.
        state: State,
    },
}

/// One cycle's output of a [`Sequencer`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Step {
    /// The controlword to send this cycle.
    pub controlword: u16,
    /// Where the sequence stands.
    pub progress: Progress,
}

/// [`Sequencer`] settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SequencerConfig {
    /// How long one step may wait for the statusword to show the next state.
    pub step_timeout_s: f64,
}

impl SequencerConfig {
    /// The default step timeout, 0.5 s.
    pub const DEFAULT_STEP_TIMEOUT_S: f64 = 0.5;
}

impl Default for SequencerConfig {
    fn default() -> Self {
        SequencerConfig {
            step_timeout_s: SequencerConfig::DEFAULT_STEP_TIMEOUT_S,
        }
    }
}

/// Where the sequencer is.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Walking,
    Reached,
    Latched(Progress),
}

/// What to do from a state for a goal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    Done,
    Send(Command),
    Wait,
    Faulted,
    Refused,
}

/// The next table step from `state` towards `goal`.
const fn plan(goal: Goal, state: Option<State>) -> Plan {
    use Command as C;
    use Goal as G;
    use State as S;
    let Some(state) = state else {
        return Plan::Wait;
    };
    match (goal, state) {
        (_, S::NotReadyToSwitchOn) => Plan::Wait,
        (G::FaultReset, S::FaultReactionActive) => Plan::Wait,
        (G::FaultReset, S::Fault) => Plan::Send(C::FaultReset),
        (G::FaultReset, S::SwitchOnDisabled) => Plan::Done,
        (G::FaultReset, _) => Plan::Refused,
        (_, S::FaultReactionActive | S::Fault) => Plan::Faulted,

        (G::Enabled, S::SwitchOnDisabled) => Plan::Send(C::Shutdown),
        (G::Enabled, S::ReadyToSwitchOn) => Plan::Send(C::SwitchOn),
        (G::Enabled, S::SwitchedOn) => Plan::Send(C::EnableOperation),
        (G::Enabled, S::OperationEnabled) => Plan::Done,
        (G::Enabled, S::QuickStopActive) => Plan::Refused,

        (G::Disabled, S::SwitchOnDisabled | S::SwitchedOn) => Plan::Send(C::Shutdown),
        (G::Disabled, S::ReadyToSwitchOn) => Plan::Done,
        (G::Disabled, S::OperationEnabled) => Plan::Send(C::DisableOperation),
        (G::Disabled, S::QuickStopActive) => Plan::Refused,

        (G::Off, S::SwitchOnDisabled) => Plan::Done,
        (G::Off, _) => Plan::Send(C::DisableVoltage),

        (G::QuickStopped, S::SwitchOnDisabled) => Plan::Done,
        (G::QuickStopped, S::QuickStopActive) => Plan::Send(C::DisableVoltage),
        (G::QuickStopped, _) => Plan::Send(C::QuickStop),
    }
}

/// The word that keeps a drive where it is (disable voltage when unknown).
const fn hold_word(state: Option<State>) -> u16 {
    match state {
        Some(s) => s.holding_command().controlword(),
        None => Command::DisableVoltage.controlword(),
    }
}

/// The master side for one axis, called once per cycle by the real-time loop:
/// walks the drive to a [`Goal`] one table transition at a time. It sends the
/// next command and holds it until the statusword shows the state that command
/// leads to, checks every step, and restarts the step timer whenever the
/// drive shows a new state. Bits 4 to 6 and 8 of its controlwords are always
/// 0 and bit 7 is sent only for [`Goal::FaultReset`]. Starts with goal
/// [`Goal::Off`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sequencer {
    config: SequencerConfig,
    goal: Goal,
    phase: Phase,
    last_state: Option<State>,
    step_from: Option<State>,
    step_expect: Option<State>,
    step_started_s: Option<f64>,
    confirmed_steps: u32,
    reset_low_sent: bool,
}

impl Sequencer {
    /// A sequencer with goal [`Goal::Off`] and no state seen yet.
    pub const fn new(config: SequencerConfig) -> Self {
        Sequencer {
            config,
            goal: Goal::Off,
            phase: Phase::Walking,
            last_state: None,
            step_from: None,
            step_expect: None,
            step_started_s: None,
            confirmed_steps: 0,
            reset_low_sent: false,
        }
    }

    /// The settings.
    pub const fn config(&self) -> SequencerConfig {
        self.config
    }

    /// The current goal.
    pub const fn goal(&self) -> Goal {
        self.goal
    }

    /// The last state a valid statusword showed.
    pub const fn last_state(&self) -> Option<State> {
        self.last_state
    }

    /// The steps confirmed since the last [`Sequencer::set_goal`]: the
    /// statusword showed the state the command sent leads to.
    pub const fn confirmed_steps(&self) -> u32 {
        self.confirmed_steps
    }

    /// Walks to `goal` from now on (also restarts a latched failure); the step
    /// timer starts at `now_s`.
    pub fn set_goal(&mut self, goal: Goal, now_s: f64) {
        self.goal = goal;
        self.phase = Phase::Walking;
        self.step_from = self.last_state;
        self.step_expect = None;
        self.step_started_s = Some(now_s);
        self.confirmed_steps = 0;
        self.reset_low_sent = false;
    }

    /// One cycle: `statusword` is this cycle's fresh statusword (`None` when
    /// none arrived; an invalid word counts as none). Returns the controlword
    /// to send and the progress.
    pub fn update(&mut self, now_s: f64, statusword: Option<u16>) -> Step {
        if let Some(state) = statusword.and_then(State::from_statusword) {
            self.last_state = Some(state);
        }
        let state = self.last_state;
        match self.phase {
            Phase::Latched(progress) => return self.latched(progress),
            Phase::Reached => {
                return match state {
                    Some(s) if s == self.goal.target() => Step {
                        controlword: hold_word(state),
                        progress: Progress::Reached,
                    },
                    Some(s) if s.is_fault() => self.latched(Progress::Faulted),
                    Some(s) => self.latched(Progress::Dropped { state: s }),
                    None => Step {
                        controlword: hold_word(Some(self.goal.target())),
                        progress: Progress::Reached,
                    },
                };
            }
            Phase::Walking => {}
        }

        // A new step begins whenever the drive shows a new state; it confirms
        // the previous one when it is the state the command sent leads to.
        if state != self.step_from {
            if state.is_some() && state == self.step_expect {
                self.confirmed_steps += 1;
            }
            self.step_from = state;
            self.step_expect = None;
            self.step_started_s = Some(now_s);
        }
        let started_s = *self.step_started_s.get_or_insert(now_s);

        let command = match plan(self.goal, state) {
            Plan::Done => {
                self.phase = Phase::Reached;
                return Step {
                    controlword: hold_word(state),
                    progress: Progress::Reached,
                };
            }
            Plan::Faulted => return self.latched(Progress::Faulted),
            Plan::Refused => return self.latched(Progress::Refused),
            Plan::Wait => None,
            Plan::Send(command) => Some(command),
        };
        if now_s - started_s > self.config.step_timeout_s {
            return self.latched(Progress::TimedOut {
                goal: self.goal,
                state,
            });
        }
        let mut cw = match command {
            Some(c) => c.controlword(),
            None => Command::DisableVoltage.controlword(),
        };
        if self.goal == Goal::FaultReset {
            if cw & controlword::FAULT_RESET == 0 {
                self.reset_low_sent = true;
            } else if !self.reset_low_sent {
                // Bit 7 low for one cycle first, so the reset has its rising edge.
                cw = Command::DisableVoltage.controlword();
                self.reset_low_sent = true;
            }
        }
        self.step_expect = match (state, command) {
            (Some(s), Some(c)) => transition(s, c, QuickStopOptionCode::DEFAULT),
            _ => None,
        };
        Step {
            controlword: cw,
            progress: Progress::InProgress { state },
        }
    }

    fn latched(&mut self, progress: Progress) -> Step {
        self.phase = Phase::Latched(progress);
        Step {
            controlword: hold_word(self.last_state),
            progress,
        }
    }
}

impl Default for Sequencer {
    fn default() -> Self {
        Sequencer::new(SequencerConfig::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::VecDeque;

    use Command as C;
    use State as S;

    const STAY: QuickStopOptionCode = QuickStopOptionCode(6);
    const LEAVE: QuickStopOptionCode = QuickStopOptionCode::DEFAULT;

    /// The table of the reference note and the standard: (number, from,
    /// command, to, needs an option code that stays in quick stop active).
    const TABLE: [(u8, State, Command, State, bool); 15] = [
        (
            2,
            S::SwitchOnDisabled,
            C::Shutdown,
            S::ReadyToSwitchOn,
            false,
        ),
        (3, S::ReadyToSwitchOn, C::SwitchOn, S::SwitchedOn, false),
        (
            4,
            S::SwitchedOn,
            C::EnableOperation,
            S::OperationEnabled,
            false,
        ),
        (
            5,
            S::OperationEnabled,
            C::DisableOperation,
            S::SwitchedOn,
            false,
        ),
        (6, S::SwitchedOn, C::Shutdown, S::ReadyToSwitchOn, false),
        (
            7,
            S::ReadyToSwitchOn,
            C::DisableVoltage,
            S::SwitchOnDisabled,
            false,
        ),
        (
            7,
            S::ReadyToSwitchOn,
            C::QuickStop,
            S::SwitchOnDisabled,
            false,
        ),
        (
            8,
            S::OperationEnabled,
            C::Shutdown,
            S::ReadyToSwitchOn,
            false,
        ),
        (
            9,
            S::OperationEnabled,
            C::DisableVoltage,
            S::SwitchOnDisabled,
            false,
        ),
        (
            10,
            S::SwitchedOn,
            C::DisableVoltage,
            S::SwitchOnDisabled,
            false,
        ),
        (10, S::SwitchedOn, C::QuickStop, S::SwitchOnDisabled, false),
        (
            11,
            S::OperationEnabled,
            C::QuickStop,
            S::QuickStopActive,
            false,
        ),
        (
            12,
            S::QuickStopActive,
            C::DisableVoltage,
            S::SwitchOnDisabled,
            false,
        ),
        (15, S::Fault, C::FaultReset, S::SwitchOnDisabled, false),
        (
            16,
            S::QuickStopActive,
            C::EnableOperation,
            S::OperationEnabled,
            true,
        ),
    ];

    fn drive_in(state: State, quick_stop: QuickStopOptionCode) -> DriveStateMachine {
        DriveStateMachine {
            state,
            previous_controlword: 0,
            quick_stop,
            fault_cause_present: false,
        }
    }

    /// One row: `transition` gives it, and a drive in `from` receiving the
    /// command's controlword makes exactly that transition.
    fn check_row(number: u8, from: State, command: Command, to: State, needs_stay: bool) {
        let options: &[QuickStopOptionCode] = if needs_stay { &[STAY] } else { &[LEAVE, STAY] };
        for &qs in options {
            assert_eq!(transition(from, command, qs), Some(to), "row {number}");
            let mut drive = drive_in(from, qs);
            assert_eq!(
                drive.on_controlword(command.controlword()),
                Some((from, to)),
                "row {number} on the drive"
            );
            assert_eq!(drive.state(), to);
            // Holding the word leaves the drive in the new state.
            assert_eq!(drive.on_controlword(command.controlword()), None);
        }
    }

    macro_rules! row_tests {
        ($($name:ident: $number:literal, $from:ident, $command:ident, $to:ident, $stay:literal;)*) => {
            $(
                #[test]
                fn $name() {
                    check_row($number, S::$from, C::$command, S::$to, $stay);
                }
            )*
        };
    }

    row_tests! {
        t02_shutdown_switch_on_disabled_to_ready: 2, SwitchOnDisabled, Shutdown, ReadyToSwitchOn, false;
        t03_switch_on_ready_to_switched_on: 3, ReadyToSwitchOn, SwitchOn, SwitchedOn, false;
        t04_enable_operation_switched_on_to_enabled: 4, SwitchedOn, EnableOperation, OperationEnabled, false;
        t05_disable_operation_enabled_to_switched_on: 5, OperationEnabled, DisableOperation, SwitchedOn, false;
        t06_shutdown_switched_on_to_ready: 6, SwitchedOn, Shutdown, ReadyToSwitchOn, false;
        t07_disable_voltage_ready_to_switch_on_disabled: 7, ReadyToSwitchOn, DisableVoltage, SwitchOnDisabled, false;
        t07_quick_stop_ready_to_switch_on_disabled: 7, ReadyToSwitchOn, QuickStop, SwitchOnDisabled, false;
        t08_shutdown_enabled_to_ready: 8, OperationEnabled, Shutdown, ReadyToSwitchOn, false;
        t09_disable_voltage_enabled_to_switch_on_disabled: 9, OperationEnabled, DisableVoltage, SwitchOnDisabled, false;
        t10_disable_voltage_switched_on_to_switch_on_disabled: 10, SwitchedOn, DisableVoltage, SwitchOnDisabled, false;
        t10_quick_stop_switched_on_to_switch_on_disabled: 10, SwitchedOn, QuickStop, SwitchOnDisabled, false;
        t11_quick_stop_enabled_to_quick_stop_active: 11, OperationEnabled, QuickStop, QuickStopActive, false;
        t12_disable_voltage_quick_stop_active_to_switch_on_disabled: 12, QuickStopActive, DisableVoltage, SwitchOnDisabled, false;
        t15_fault_reset_fault_to_switch_on_disabled: 15, Fault, FaultReset, SwitchOnDisabled, false;
        t16_enable_operation_quick_stop_active_to_enabled: 16, QuickStopActive, EnableOperation, OperationEnabled, true;
    }

    #[test]
    fn row_tests_cover_the_whole_table() {
        for (number, from, command, to, stay) in TABLE {
            check_row(number, from, command, to, stay);
        }
    }

    #[test]
    fn t16_is_refused_when_the_option_code_leaves_quick_stop_active() {
        for code in [-1, 0, 1, 2, 3, 4, 9, 100] {
            let qs = QuickStopOptionCode(code);
            assert!(!qs.stays_in_quick_stop());
            assert_eq!(transition(S::QuickStopActive, C::EnableOperation, qs), None);
            let mut drive = drive_in(S::QuickStopActive, qs);
            assert_eq!(drive.on_controlword(0x0F), None);
            assert_eq!(drive.state(), S::QuickStopActive);
        }
        for code in 5..=8 {
            assert!(QuickStopOptionCode(code).stays_in_quick_stop());
        }
    }

    #[test]
    fn every_pair_outside_the_table_is_refused() {
        let mut allowed = 0;
        for qs in [LEAVE, STAY, QuickStopOptionCode(0), QuickStopOptionCode(8)] {
            for state in State::ALL {
                for command in Command::ALL {
                    let expected = TABLE
                        .iter()
                        .find(|row| {
                            row.1 == state
                                && row.2 == command
                                && (!row.4 || qs.stays_in_quick_stop())
                        })
                        .map(|row| row.3);
                    assert_eq!(
                        transition(state, command, qs),
                        expected,
                        "{state} / {command} / option {}",
                        qs.0
                    );
                    allowed += usize::from(expected.is_some());
                }
            }
        }
        // 14 rows for the two leaving codes, 15 for the two staying ones.
        assert_eq!(allowed, 14 * 2 + 15 * 2);
    }

    #[test]
    fn the_holding_command_of_a_state_causes_no_transition() {
        for qs in [LEAVE, STAY] {
            for state in State::ALL {
                let c = state.holding_command();
                assert_eq!(transition(state, c, qs), None, "{state}");
                let mut drive = drive_in(state, qs);
                assert_eq!(drive.on_controlword(c.controlword()), None);
                assert_eq!(drive.state(), state);
            }
        }
    }

    #[test]
    fn t00_t01_power_on_starts_not_ready_then_switch_on_disabled() {
        let mut drive = DriveStateMachine::default();
        assert_eq!(drive.state(), S::NotReadyToSwitchOn);
        // Commands are ignored until initialisation is done.
        for c in Command::ALL {
            assert_eq!(drive.on_controlword(c.controlword()), None);
        }
        assert_eq!(
            drive.power_on_done(),
            Some((S::NotReadyToSwitchOn, S::SwitchOnDisabled))
        );
        assert_eq!(drive.power_on_done(), None);
        for state in State::ALL {
            let expected = (state == S::NotReadyToSwitchOn).then_some(S::SwitchOnDisabled);
            assert_eq!(power_on_done_transition(state), expected);
        }
    }

    #[test]
    fn t13_t14_a_fault_from_any_state_reacts_then_faults() {
        for state in State::ALL {
            let mut drive = drive_in(state, LEAVE);
            if state.is_fault() {
                assert_eq!(fault_transition(state), None);
                assert_eq!(drive.fault(), None);
                continue;
            }
            assert_eq!(fault_transition(state), Some(S::FaultReactionActive));
            assert_eq!(drive.fault(), Some((state, S::FaultReactionActive)));
            // Commands do nothing during the reaction, a reset edge included.
            for c in Command::ALL {
                drive.on_controlword(0);
                assert_eq!(drive.on_controlword(c.controlword()), None);
            }
            assert_eq!(
                drive.fault_reaction_done(),
                Some((S::FaultReactionActive, S::Fault))
            );
            assert_eq!(drive.fault_reaction_done(), None);
            assert_eq!(drive.state(), S::Fault);
        }
        for state in State::ALL {
            let expected = (state == S::FaultReactionActive).then_some(S::Fault);
            assert_eq!(fault_reaction_done_transition(state), expected);
        }
    }

    #[test]
    fn t12_automatic_after_the_quick_stop_by_option_code() {
        let mut drive = drive_in(S::QuickStopActive, LEAVE);
        assert_eq!(
            drive.quick_stop_done(),
            Some((S::QuickStopActive, S::SwitchOnDisabled))
        );
        let mut drive = drive_in(S::QuickStopActive, STAY);
        assert_eq!(drive.quick_stop_done(), None);
        assert_eq!(drive.state(), S::QuickStopActive);
        for state in State::ALL {
            if state != S::QuickStopActive {
                assert_eq!(quick_stop_done_transition(state, LEAVE), None);
            }
        }
        let mut drive = drive_in(S::QuickStopActive, STAY);
        drive.set_quick_stop_option(QuickStopOptionCode(1));
        assert_eq!(drive.quick_stop_option(), QuickStopOptionCode(1));
        assert_eq!(
            drive.quick_stop_done(),
            Some((S::QuickStopActive, S::SwitchOnDisabled))
        );
    }

    #[test]
    fn fault_reset_needs_a_rising_edge_of_bit_7() {
        let mut drive = drive_in(S::Fault, LEAVE);
        drive.on_controlword(0x80);
        // The word before had bit 7 low: that was the edge.
        assert_eq!(drive.state(), S::SwitchOnDisabled);

        let mut drive = drive_in(S::Fault, LEAVE);
        drive.previous_controlword = 0x80;
        assert_eq!(drive.decode_controlword(0x80), None);
        assert_eq!(drive.on_controlword(0x80), None);
        assert_eq!(drive.on_controlword(0x8F), None);
        assert_eq!(drive.state(), S::Fault);
        assert_eq!(drive.on_controlword(0x00), None);
        assert_eq!(drive.previous_controlword(), 0x00);
        // Any other bits with the edge: still a fault reset.
        assert_eq!(
            drive.on_controlword(0x86),
            Some((S::Fault, S::SwitchOnDisabled))
        );
    }

    #[test]
    fn a_fault_reset_while_the_cause_is_present_stays_in_fault() {
        let mut drive = drive_in(S::OperationEnabled, LEAVE);
        drive.fault();
        drive.fault_reaction_done();
        drive.set_fault_cause_present(true);
        drive.on_controlword(0x00);
        assert_eq!(drive.on_controlword(0x80), None);
        assert_eq!(drive.state(), S::Fault);
        drive.set_fault_cause_present(false);
        drive.on_controlword(0x00);
        assert_eq!(
            drive.on_controlword(0x80),
            Some((S::Fault, S::SwitchOnDisabled))
        );
    }

    #[test]
    fn a_fault_reset_outside_fault_changes_nothing() {
        for state in State::ALL {
            if state == S::Fault {
                continue;
            }
            let mut drive = drive_in(state, STAY);
            assert_eq!(drive.on_controlword(0x80), None);
            assert_eq!(drive.state(), state);
        }
    }

    #[test]
    fn the_word_0x07_is_switch_on_or_disable_operation_by_state() {
        for state in State::ALL {
            let expected = if state == S::OperationEnabled {
                C::DisableOperation
            } else {
                C::SwitchOn
            };
            assert_eq!(Command::decode_in(0x07, state), Some(expected));
        }
        let mut drive = drive_in(S::OperationEnabled, LEAVE);
        assert_eq!(
            drive.on_controlword(0x07),
            Some((S::OperationEnabled, S::SwitchedOn))
        );
        // Held: switch on in switched on, no further transition.
        assert_eq!(drive.on_controlword(0x07), None);
        let mut drive = drive_in(S::ReadyToSwitchOn, LEAVE);
        assert_eq!(
            drive.on_controlword(0x07),
            Some((S::ReadyToSwitchOn, S::SwitchedOn))
        );
    }

    #[test]
    fn command_decode_inverts_controlword_but_for_the_0x07_ambiguity() {
        for c in Command::ALL {
            let decoded = Command::decode(c.controlword());
            if c == C::DisableOperation {
                assert_eq!(decoded, Some(C::SwitchOn));
                assert_eq!(
                    Command::decode_in(c.controlword(), S::OperationEnabled),
                    Some(c)
                );
            } else {
                assert_eq!(decoded, Some(c), "{c}");
            }
            // CSP: bits 4 to 6 and 8 are 0 in every command.
            assert_eq!(c.controlword() & controlword::CSP_UNUSED, 0);
        }
        assert_eq!(C::DisableOperation.controlword(), C::SwitchOn.controlword());
    }

    /// The table's command masks, fault reset as bit 7.
    fn command_masks(cw: u16) -> [(Command, bool); 6] {
        [
            (C::Shutdown, cw & 0x87 == 0x06),
            (C::SwitchOn, cw & 0x8F == 0x07),
            (C::EnableOperation, cw & 0x8F == 0x0F),
            (C::DisableVoltage, cw & 0x82 == 0),
            (C::QuickStop, cw & 0x86 == 0x02),
            (C::FaultReset, cw & 0x80 != 0),
        ]
    }

    #[test]
    fn every_controlword_matches_exactly_one_command_mask() {
        for cw in 0..=u16::MAX {
            let masks = command_masks(cw);
            let matching: Vec<_> = masks.iter().filter(|m| m.1).map(|m| m.0).collect();
            assert_eq!(matching.len(), 1, "{cw:#06x}: {matching:?}");
            assert_eq!(Command::decode(cw), Some(matching[0]), "{cw:#06x}");
        }
    }

    #[test]
    fn canonical_statuswords_decode_to_their_state() {
        let expected = [0x00, 0x40, 0x21, 0x23, 0x27, 0x07, 0x0F, 0x08];
        for (state, sw) in State::ALL.into_iter().zip(expected) {
            assert_eq!(state.statusword(), sw);
            assert_eq!(state.statusword() & state.statusword_mask(), sw);
            assert_eq!(State::from_statusword(sw), Some(state), "{state}");
            // Bit 4 (voltage) and the extra bits never change the state.
            assert_eq!(State::from_statusword(sw | 0xFF90), Some(state));
        }
        assert_eq!(S::NotReadyToSwitchOn.statusword_mask(), 0x4F);
        assert_eq!(S::SwitchOnDisabled.statusword_mask(), 0x4F);
        assert_eq!(S::FaultReactionActive.statusword_mask(), 0x4F);
        assert_eq!(S::Fault.statusword_mask(), 0x4F);
        for s in [
            S::ReadyToSwitchOn,
            S::SwitchedOn,
            S::OperationEnabled,
            S::QuickStopActive,
        ] {
            assert_eq!(s.statusword_mask(), 0x6F);
        }
        // Typical drive words: 0x0250 switch on disabled, 0x0237 enabled, 0x0217 quick stop.
        assert_eq!(State::from_statusword(0x0250), Some(S::SwitchOnDisabled));
        assert_eq!(State::from_statusword(0x1637), Some(S::OperationEnabled));
        assert_eq!(State::from_statusword(0x0217), Some(S::QuickStopActive));
        assert_eq!(State::from_statusword(0x0218), Some(S::Fault));
        // No state: bit 6 with low bits set, or bit 5 low with 0x01 / 0x03.
        for sw in [0x41, 0x47, 0x01, 0x03, 0x02, 0x04] {
            assert_eq!(State::from_statusword(sw), None, "{sw:#x}");
        }
    }

    fn matching_states(sw: u16) -> usize {
        State::ALL
            .iter()
            .filter(|s| sw & s.statusword_mask() == s.statusword())
            .count()
    }

    #[test]
    fn every_statusword_matches_at_most_one_state() {
        for sw in 0..=u16::MAX {
            let n = matching_states(sw);
            assert!(n <= 1, "{sw:#06x}");
            assert_eq!(State::from_statusword(sw).is_some(), n == 1, "{sw:#06x}");
        }
    }

    #[test]
    fn statusword_bit_helpers_and_the_drive_statusword() {
        use statusword as sw;
        assert_eq!(sw::VOLTAGE_ENABLED, 0x0010);
        assert_eq!(sw::QUICK_STOP, 0x0020);
        assert_eq!(sw::SWITCH_ON_DISABLED, 0x0040);
        assert_eq!(sw::WARNING, 0x0080);
        assert_eq!(sw::REMOTE, 0x0200);
        assert_eq!(sw::TARGET_REACHED, 0x0400);
        assert_eq!(sw::INTERNAL_LIMIT, 0x0800);
        assert_eq!(sw::CSP_FOLLOWS_TARGET, 0x1000);
        assert_eq!(sw::CSP_FOLLOWING_ERROR, 0x2000);
        assert!(sw::quick_stop_low(S::QuickStopActive.statusword()));
        assert!(!sw::quick_stop_low(S::OperationEnabled.statusword()));

        let all = ExtraBits {
            warning: true,
            remote: true,
            target_reached: true,
            internal_limit: true,
            follows_target: true,
            following_error: true,
        };
        assert_eq!(all.bits(), 0x3E80);
        assert_eq!(ExtraBits::NONE.bits(), 0);
        assert_eq!(ExtraBits::default(), ExtraBits::NONE);

        let drive = drive_in(S::OperationEnabled, LEAVE);
        let word = drive.statusword(all);
        assert_eq!(word, 0x3E80 | 0x27 | 0x10);
        assert!(sw::voltage_enabled(word) && drive.voltage_enabled());
        assert!(sw::warning(word) && sw::remote(word) && sw::target_reached(word));
        assert!(sw::internal_limit(word) && sw::follows_target(word));
        assert!(sw::following_error(word));
        assert!(drive.is_operation_enabled());
        assert_eq!(State::from_statusword(word), Some(S::OperationEnabled));

        for state in State::ALL {
            let drive = drive_in(state, LEAVE);
            let word = drive.statusword(all);
            assert_eq!(State::from_statusword(word), Some(state));
            assert_eq!(sw::voltage_enabled(word), state.voltage_enabled());
            // Following the target only in operation enabled.
            assert_eq!(sw::follows_target(word), state == S::OperationEnabled);
            assert_eq!(drive.is_operation_enabled(), state == S::OperationEnabled);
        }
        assert!(!S::SwitchOnDisabled.voltage_enabled());
        assert!(!S::ReadyToSwitchOn.voltage_enabled());
        assert!(S::SwitchedOn.voltage_enabled());
        assert!(!S::SwitchedOn.drive_function_enabled());
        assert!(S::QuickStopActive.drive_function_enabled());
    }

    #[test]
    fn names_are_the_standards() {
        assert_eq!(S::SwitchOnDisabled.to_string(), "switch on disabled");
        assert_eq!(C::EnableOperation.to_string(), "enable operation");
        assert_eq!(Goal::QuickStopped.to_string(), "quick stopped");
        for s in State::ALL {
            assert!(!s.name().is_empty());
        }
    }

    proptest! {
        #[test]
        fn noise_outside_the_mask_keeps_the_state(index in 0usize..8, noise in any::<u16>()) {
            let state = State::ALL[index];
            let mask = state.statusword_mask();
            let word = (noise & !mask) | state.statusword();
            prop_assert_eq!(State::from_statusword(word), Some(state));
        }

        #[test]
        fn random_statuswords_decode_to_at_most_one_state(word in any::<u16>()) {
            let n = matching_states(word);
            prop_assert!(n <= 1);
            match State::from_statusword(word) {
                Some(s) => prop_assert_eq!(word & s.statusword_mask(), s.statusword()),
                None => prop_assert_eq!(n, 0),
            }
        }
    }

    // ---- master against drive -------------------------------------------

    const DT_S: f64 = 0.001;

    /// A command the drive may receive in `state` without the table forbidding
    /// it: one that makes a table transition, or one that keeps the state.
    fn allowed(state: State, command: Option<Command>, qs: QuickStopOptionCode) -> bool {
        let Some(c) = command else {
            return true; // bit 7 held high: the drive ignores the word
        };
        transition(state, c, qs).is_some()
            || c == state.holding_command()
            || (state == S::SwitchOnDisabled && c == C::QuickStop)
    }

    /// A closed loop: the sequencer reads the drive's statusword each cycle,
    /// its controlword reaches the drive in order after a delay of
    /// `delays[cycle % len]` cycles; the drive's automatic transitions happen
    /// after a few cycles.
    struct Rig {
        drive: DriveStateMachine,
        seq: Sequencer,
        cycle: u64,
        delays: Vec<u64>,
        queue: VecDeque<(u64, u16, u64)>,
        last_ready: u64,
        answering: bool,
        applying: bool,
        entered: u64,
        spontaneous: u64,
        fault_reaction_cycles: u64,
        quick_stop_cycles: u64,
        sent: Vec<(u16, Progress)>,
        transitions: Vec<(State, State)>,
        violations: Vec<String>,
    }

    impl Rig {
        fn new(qs: QuickStopOptionCode, delays: &[u64]) -> Rig {
            let mut drive = DriveStateMachine::new(qs);
            drive.power_on_done();
            Rig {
                drive,
                seq: Sequencer::default(),
                cycle: 0,
                delays: if delays.is_empty() {
                    vec![0]
                } else {
                    delays.to_vec()
                },
                queue: VecDeque::new(),
                last_ready: 0,
                answering: true,
                applying: true,
                entered: 0,
                spontaneous: 0,
                fault_reaction_cycles: 2,
                quick_stop_cycles: 3,
                sent: Vec::new(),
                transitions: Vec::new(),
                violations: Vec::new(),
            }
        }

        fn now_s(&self) -> f64 {
            self.cycle as f64 * DT_S
        }

        fn log(&mut self, change: Option<(State, State)>, spontaneous: bool) {
            if let Some(change) = change {
                self.transitions.push(change);
                self.entered = self.cycle;
                if spontaneous {
                    self.spontaneous = self.cycle;
                }
            }
        }

        fn set_goal(&mut self, goal: Goal) {
            let now_s = self.now_s();
            self.seq.set_goal(goal, now_s);
        }

        fn inject_fault(&mut self) {
            let change = self.drive.fault();
            self.log(change, true);
        }

        fn cycle(&mut self) -> Step {
            let since = self.cycle - self.entered;
            match self.drive.state() {
                S::FaultReactionActive if since >= self.fault_reaction_cycles => {
                    let c = self.drive.fault_reaction_done();
                    self.log(c, true);
                }
                S::QuickStopActive if since >= self.quick_stop_cycles => {
                    let c = self.drive.quick_stop_done();
                    self.log(c, true);
                }
                _ => {}
            }
            let sw = self
                .answering
                .then(|| self.drive.statusword(ExtraBits::NONE));
            let now_s = self.now_s();
            let step = self.seq.update(now_s, sw);
            if step.controlword & controlword::CSP_UNUSED != 0 {
                self.violations
                    .push(format!("CSP bits in {:#06x}", step.controlword));
            }
            if step.controlword & controlword::FAULT_RESET != 0
                && self.seq.goal() != Goal::FaultReset
            {
                self.violations
                    .push("bit 7 without a fault reset goal".into());
            }
            self.sent.push((step.controlword, step.progress));
            let delay = self.delays[(self.cycle as usize) % self.delays.len()];
            let ready = (self.cycle + delay).max(self.last_ready);
            self.last_ready = ready;
            self.queue.push_back((ready, step.controlword, self.cycle));
            while let Some(&(ready, cw, sent)) = self.queue.front() {
                if ready > self.cycle {
                    break;
                }
                self.queue.pop_front();
                if !self.applying {
                    continue;
                }
                let state = self.drive.state();
                let command = self.drive.decode_controlword(cw);
                if sent >= self.spontaneous
                    && !allowed(state, command, self.drive.quick_stop_option())
                {
                    self.violations
                        .push(format!("{command:?} ({cw:#06x}) in {state}"));
                }
                let change = self.drive.on_controlword(cw);
                self.log(change, false);
            }
            self.cycle += 1;
            step
        }

        /// Runs until the progress is no longer in progress (at most `cycles`).
        fn run(&mut self, cycles: u64) -> Progress {
            for _ in 0..cycles {
                let step = self.cycle();
                if !matches!(step.progress, Progress::InProgress { .. }) {
                    return step.progress;
                }
            }
            Progress::InProgress {
                state: self.seq.last_state(),
            }
        }

        /// Runs until reached, then a few cycles more so the queue drains.
        fn reach(&mut self, goal: Goal) {
            self.set_goal(goal);
            let progress = self.run(2000);
            assert_eq!(progress, Progress::Reached, "{goal}");
            for _ in 0..10 {
                assert_eq!(self.cycle().progress, Progress::Reached, "{goal}");
            }
            assert_eq!(self.drive.state(), goal.target(), "{goal}");
            assert!(self.violations.is_empty(), "{:?}", self.violations);
        }
    }

    #[test]
    fn enabled_from_switch_on_disabled_in_exactly_three_confirmed_steps() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.cycle();
        assert_eq!(rig.seq.last_state(), Some(S::SwitchOnDisabled));
        rig.transitions.clear();
        rig.set_goal(Goal::Enabled);
        let start = rig.sent.len();
        assert_eq!(rig.run(100), Progress::Reached);
        assert_eq!(rig.seq.confirmed_steps(), 3);
        assert_eq!(
            rig.transitions,
            [
                (S::SwitchOnDisabled, S::ReadyToSwitchOn),
                (S::ReadyToSwitchOn, S::SwitchedOn),
                (S::SwitchedOn, S::OperationEnabled),
            ]
        );
        let words: Vec<u16> = rig.sent[start..].iter().map(|s| s.0).collect();
        assert_eq!(words, [0x06, 0x07, 0x0F, 0x0F]);
        assert!(rig.violations.is_empty());
        // Reached holds enable operation.
        assert_eq!(
            rig.cycle(),
            Step {
                controlword: 0x0F,
                progress: Progress::Reached
            }
        );
    }

    #[test]
    fn each_step_waits_for_its_state_and_restarts_the_timer() {
        // 0.4 s per command: 1.2 s in all, each step within 0.5 s.
        let mut rig = Rig::new(LEAVE, &[400]);
        rig.cycle();
        rig.set_goal(Goal::Enabled);
        assert_eq!(rig.run(2000), Progress::Reached);
        assert_eq!(rig.seq.confirmed_steps(), 3);
        assert!(rig.now_s() > 1.2);
        // The command changes only after the statusword showed the next state.
        let words: Vec<u16> = rig.sent.iter().map(|s| s.0).collect();
        let first_07 = words.iter().position(|&w| w == 0x07).unwrap();
        assert!(words[1..first_07].iter().all(|&w| w == 0x06));
        assert!(first_07 > 400);
        assert!(rig.violations.is_empty(), "{:?}", rig.violations);
    }

    #[test]
    fn disabled_from_operation_enabled_through_disable_operation_then_shutdown() {
        let mut rig = Rig::new(LEAVE, &[1]);
        rig.reach(Goal::Enabled);
        rig.transitions.clear();
        rig.reach(Goal::Disabled);
        assert_eq!(
            rig.transitions,
            [
                (S::OperationEnabled, S::SwitchedOn),
                (S::SwitchedOn, S::ReadyToSwitchOn),
            ]
        );
        assert_eq!(rig.seq.confirmed_steps(), 2);
        assert_eq!(rig.cycle().controlword, 0x06);
    }

    #[test]
    fn off_from_every_powered_state_is_one_disable_voltage() {
        for goal in [Goal::Enabled, Goal::Disabled] {
            let mut rig = Rig::new(LEAVE, &[0]);
            rig.reach(goal);
            rig.transitions.clear();
            rig.reach(Goal::Off);
            assert_eq!(rig.transitions, [(goal.target(), S::SwitchOnDisabled)]);
            assert_eq!(rig.cycle().controlword, 0x00);
        }
    }

    #[test]
    fn quick_stopped_goes_through_the_quick_stop_reaction() {
        for qs in [LEAVE, STAY] {
            let mut rig = Rig::new(qs, &[0]);
            rig.reach(Goal::Enabled);
            rig.transitions.clear();
            rig.set_goal(Goal::QuickStopped);
            let start = rig.sent.len();
            assert_eq!(rig.run(100), Progress::Reached);
            assert_eq!(
                rig.transitions,
                [
                    (S::OperationEnabled, S::QuickStopActive),
                    (S::QuickStopActive, S::SwitchOnDisabled),
                ]
            );
            let words: Vec<u16> = rig.sent[start..].iter().map(|s| s.0).collect();
            assert_eq!(words[0], 0x02);
            assert_eq!(*words.last().unwrap(), 0x00);
            assert!(words.iter().all(|&w| w == 0x02 || w == 0x00));
            assert!(rig.violations.is_empty(), "{:?}", rig.violations);
        }
    }

    #[test]
    fn quick_stopped_from_an_unpowered_or_switched_on_drive() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.reach(Goal::Disabled);
        rig.transitions.clear();
        rig.reach(Goal::QuickStopped);
        assert_eq!(rig.transitions, [(S::ReadyToSwitchOn, S::SwitchOnDisabled)]);
        rig.transitions.clear();
        rig.reach(Goal::QuickStopped);
        assert!(rig.transitions.is_empty());
        assert_eq!(rig.seq.confirmed_steps(), 0);
    }

    #[test]
    fn fault_reset_after_a_fault_with_the_bit_7_edge() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.reach(Goal::Enabled);
        rig.inject_fault();
        assert_eq!(rig.run(10), Progress::Faulted);
        // Faulted latches and sends disable voltage; no reset on its own.
        for _ in 0..20 {
            let step = rig.cycle();
            assert_eq!(step.progress, Progress::Faulted);
            assert_eq!(step.controlword, 0x00);
        }
        assert_eq!(rig.drive.state(), S::Fault);
        rig.transitions.clear();
        rig.set_goal(Goal::FaultReset);
        let start = rig.sent.len();
        assert_eq!(rig.run(20), Progress::Reached);
        let words: Vec<u16> = rig.sent[start..].iter().map(|s| s.0).collect();
        assert_eq!(words, [0x00, 0x80, 0x00]);
        assert_eq!(rig.transitions, [(S::Fault, S::SwitchOnDisabled)]);
        assert_eq!(rig.seq.confirmed_steps(), 1);
        assert!(rig.violations.is_empty(), "{:?}", rig.violations);
        // Then enabled again.
        rig.reach(Goal::Enabled);
    }

    #[test]
    fn fault_reset_asked_during_the_fault_reaction_waits_for_fault() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.fault_reaction_cycles = 20;
        rig.reach(Goal::Enabled);
        rig.inject_fault();
        rig.set_goal(Goal::FaultReset);
        assert_eq!(rig.run(100), Progress::Reached);
        let words: Vec<u16> = rig.sent.iter().rev().take(25).map(|s| s.0).collect();
        // One 0x80 only, after bit 7 low.
        assert_eq!(words.iter().filter(|&&w| w == 0x80).count(), 1);
        assert!(rig.violations.is_empty(), "{:?}", rig.violations);
    }

    #[test]
    fn fault_reset_while_the_cause_stays_times_out_in_fault() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.reach(Goal::Enabled);
        rig.inject_fault();
        rig.drive.set_fault_cause_present(true);
        assert_eq!(rig.run(10), Progress::Faulted);
        rig.set_goal(Goal::FaultReset);
        assert_eq!(
            rig.run(1000),
            Progress::TimedOut {
                goal: Goal::FaultReset,
                state: Some(S::Fault)
            }
        );
        // Latched, bit 7 low again: a new set_goal makes a new edge.
        assert_eq!(rig.cycle().controlword, 0x00);
        rig.drive.set_fault_cause_present(false);
        rig.reach(Goal::FaultReset);
    }

    #[test]
    fn a_drive_that_never_answers_times_out_without_a_state() {
        let mut seq = Sequencer::default();
        seq.set_goal(Goal::Enabled, 10.0);
        let mut t = 10.0;
        while t <= 10.5 {
            let step = seq.update(t, None);
            assert_eq!(step.progress, Progress::InProgress { state: None });
            assert_eq!(step.controlword, 0x00);
            t += DT_S;
        }
        let step = seq.update(10.501, None);
        assert_eq!(
            step.progress,
            Progress::TimedOut {
                goal: Goal::Enabled,
                state: None
            }
        );
        assert_eq!(step.controlword, 0x00);
        // Latched, even when the drive shows up.
        let step = seq.update(10.6, Some(0x40));
        assert!(matches!(step.progress, Progress::TimedOut { .. }));
    }

    #[test]
    fn a_drive_that_ignores_commands_times_out_naming_the_state() {
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.applying = false;
        rig.cycle();
        rig.set_goal(Goal::Enabled);
        let start = rig.cycle;
        let progress = rig.run(1000);
        assert_eq!(
            progress,
            Progress::TimedOut {
                goal: Goal::Enabled,
                state: Some(S::SwitchOnDisabled)
            }
        );
        let elapsed_s = (rig.cycle - start) as f64 * DT_S;
        assert!((0.5..0.51).contains(&elapsed_s), "{elapsed_s}");
        // Stuck mid-sequence: the state it stopped in.
        let mut rig = Rig::new(LEAVE, &[0]);
        rig.reach(Goal::Disabled);
        rig.applying = false;
        rig.set_goal(Goal::Enabled);
        assert_eq!(
            rig.run(1000),
            Progress::TimedOut {
                goal: Goal::Enabled,
                state: Some(S::ReadyToSwitchOn)
            }
        );
        // After a timeout it holds the stuck state.
        assert_eq!(rig.cycle().controlword, 0x06);
    }

    #[test]
    fn a_custom_step_timeout_applies() {
        let mut seq = Sequencer::new(SequencerConfig {
            step_timeout_s: 0.05,
        });
        assert_eq!(seq.config().step_timeout_s, 0.05);
        assert_eq!(SequencerConfig::default().step_timeout_s, 0.5);
        seq.set_goal(Goal::Enabled, 0.0);
        for t in [0.0, 0.04] {
            assert!(matches!(
                seq.update(t, Some(0x40)).progress,
                Progress::InProgress { .. }
            ));
        }
        assert!(matches!(
            seq.update(0.045, Some(0x40)).progress,
            Progress::InProgress { .. }
        ));
        assert_eq!(
            seq.update(0.06, Some(0x40)).progress,
            Progress::TimedOut {
                goal: Goal::Enabled,
                state: Some(S::SwitchOnDisabled)
            }
        );
    }

    #[test]
    fn a_drive_that_faults_mid_sequence_gives_faulted() {
        let mut rig = Rig::new(LEAVE, &[2]);
        rig.cycle();
        rig.set_goal(Goal::Enabled);
        // Until switched on, then the drive faults.
        while rig.drive.state() != S::SwitchedOn {
            assert!(matches!(rig.cycle().progress, Progress::InProgress { .. }));
        }
        rig.inject_fault();
        assert_eq!(rig.run(10), Progress::Faulted);
        for _ in 0..600 {
            let step = rig.cycle();
            assert_eq!(step.progress, Progress::Faulted);
            assert_eq!(step.controlword, 0x00);
        }
        assert_eq!(rig.drive.state(), S::Fault);
        assert!(rig.violations.is_empty(), "{:?}", rig.violations);
    }

    #[test]
    fn goals_the_table_cannot_walk_are_refused() {
        // Enabled and disabled from quick stop active: off first.
        for goal in [Goal::Enabled, Goal::Disabled] {
            let mut seq = Sequencer::default();
            seq.set_goal(goal, 0.0);
            let step = seq.update(0.0, Some(0x07));
            assert_eq!(step.progress, Progress::Refused);
            assert_eq!(step.controlword, 0x02, "holds quick stop");
        }
        // Fault reset without a fault.
        for sw in [0x21, 0x23, 0x27, 0x07] {
            let mut seq = Sequencer::default();
            seq.set_goal(Goal::FaultReset, 0.0);
            let step = seq.update(0.0, Some(sw));
            assert_eq!(step.progress, Progress::Refused, "{sw:#x}");
            assert_eq!(step.controlword & controlword::FAULT_RESET, 0);
            assert_eq!(
                step.controlword,
                State::from_statusword(sw)
                    .unwrap()
                    .holding_command()
                    .controlword()
            );
        }
        // Off, then enabled, from quick stop active works.
        let mut rig = Rig::new(STAY, &[0]);
        rig.reach(Goal::Enabled);
        rig.drive = drive_in(S::QuickStopActive, STAY);
        rig.set_goal(Goal::Enabled);
        assert_eq!(rig.run(10), Progress::Refused);
        rig.reach(Goal::Off);
        rig.reach(Goal::Enabled);
    }

    #[test]
    fn a_fault_reset_goal_without_a_fault_to_reset_is_reached_at_once() {
        let mut seq = Sequencer::default();
        seq.set_goal(Goal::FaultReset, 0.0);
        assert_eq!(
            seq.update(0.0, Some(0x40)),
            Step {
                controlword: 0x00,
                progress: Progress::Reached
            }
        );
    }

    #[test]
    fn leaving_a_reached_goal_is_dropped_or_faulted_and_never_walked_back() {
        let mut seq = Sequencer::default();
        seq.set_goal(Goal::Enabled, 0.0);
        assert_eq!(seq.update(0.0, Some(0x27)).progress, Progress::Reached);
        // Stale feedback keeps the last state.
        assert_eq!(seq.update(0.001, None).progress, Progress::Reached);
        let step = seq.update(0.002, Some(0x250));
        assert_eq!(
            step.progress,
            Progress::Dropped {
                state: S::SwitchOnDisabled
            }
        );
        assert_eq!(step.controlword, 0x00);
        assert_eq!(
            seq.update(0.003, Some(0x250)).progress,
            Progress::Dropped {
                state: S::SwitchOnDisabled
            }
        );
        // A reached fault reset does not reset a new fault by itself.
        let mut seq = Sequencer::default();
        seq.set_goal(Goal::FaultReset, 0.0);
        assert_eq!(seq.update(0.0, Some(0x40)).progress, Progress::Reached);
        for sw in [0x0F, 0x08, 0x08] {
            let step = seq.update(0.01, Some(sw));
            assert_eq!(step.progress, Progress::Faulted);
            assert_eq!(step.controlword, 0x00);
        }
    }

    #[test]
    fn the_default_goal_is_off_and_waits_through_not_ready() {
        let mut seq = Sequencer::default();
        assert_eq!(seq.goal(), Goal::Off);
        let step = seq.update(0.0, Some(0x00));
        assert_eq!(
            step,
            Step {
                controlword: 0x00,
                progress: Progress::InProgress {
                    state: Some(S::NotReadyToSwitchOn)
                }
            }
        );
        // An invalid statusword counts as none.
        assert_eq!(
            seq.update(0.1, Some(0x41)).progress,
            Progress::InProgress {
                state: Some(S::NotReadyToSwitchOn)
            }
        );
        assert_eq!(seq.update(0.2, Some(0x40)).progress, Progress::Reached);
        assert_eq!(seq.last_state(), Some(S::SwitchOnDisabled));
    }

    #[test]
    fn sequencer_and_drive_are_small_copy_values() {
        fn is_copy<T: Copy>() {}
        is_copy::<Sequencer>();
        is_copy::<DriveStateMachine>();
        is_copy::<Step>();
        assert!(std::mem::size_of::<Sequencer>() <= 64);
        assert!(std::mem::size_of::<DriveStateMachine>() <= 8);
    }

    /// What a proptest scenario asks next.
    #[derive(Debug, Clone, Copy)]
    enum Ask {
        Goal(Goal),
        FaultThenReset,
    }

    fn any_ask() -> impl Strategy<Value = Ask> {
        prop_oneof![
            Just(Ask::Goal(Goal::Enabled)),
            Just(Ask::Goal(Goal::Disabled)),
            Just(Ask::Goal(Goal::Off)),
            Just(Ask::Goal(Goal::QuickStopped)),
            Just(Ask::FaultThenReset),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

        /// Any in-order delay of 0 to 5 cycles: every goal is reached, and the
        /// drive never receives a command its table forbids in its state.
        #[test]
        fn random_drive_delays_always_reach_the_goal_with_allowed_commands(
            delays in prop::collection::vec(0u64..=5, 1..32),
            asks in prop::collection::vec(any_ask(), 1..10),
            stay in any::<bool>(),
            boot_cycles in 0u64..5,
        ) {
            let qs = if stay { STAY } else { LEAVE };
            let mut rig = Rig::new(qs, &delays);
            rig.drive = DriveStateMachine::new(qs);
            for _ in 0..boot_cycles {
                rig.cycle();
            }
            let change = rig.drive.power_on_done();
            rig.log(change, true);
            for ask in asks {
                let goal = match ask {
                    Ask::Goal(goal) => goal,
                    Ask::FaultThenReset => {
                        rig.inject_fault();
                        prop_assert_eq!(rig.run(50), Progress::Faulted);
                        Goal::FaultReset
                    }
                };
                rig.set_goal(goal);
                prop_assert_eq!(rig.run(500), Progress::Reached, "{}", goal);
                for _ in 0..8 {
                    prop_assert_eq!(rig.cycle().progress, Progress::Reached);
                }
                prop_assert_eq!(rig.drive.state(), goal.target());
                prop_assert!(rig.violations.is_empty(), "{:?}", rig.violations);
            }
        }
    }
}
