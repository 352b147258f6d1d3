//! The rig's CAN message set, as data: every message and signal with its layout,
//! scaling, range and timing. The single source of truth from which frames are
//! packed and unpacked, the DBC file is written and the bus load is computed.
//!
//! Layout convention: little-endian (Intel) signals, `start_bit` counting from bit 0
//! of byte 0 (the DBC `@1` convention). Every message carries the E2E CRC in byte 0
//! and the alive counter in the low nibble of byte 1 (see `e2e`).

/// Which node sends a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Node {
    /// The rig controller (`hisrig`).
    Controller,
    /// The HIS prototype's actuator drive (or `hisrig simdev`).
    Device,
}

impl Node {
    /// Name as used in the DBC.
    pub fn name(self) -> &'static str {
        match self {
            Node::Controller => "Controller",
            Node::Device => "Device",
        }
    }

    /// The other node.
    pub fn peer(self) -> Node {
        match self {
            Node::Controller => Node::Device,
            Node::Device => Node::Controller,
        }
    }
}

/// When a message is sent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Timing {
    /// Once per control cycle (the loop rate).
    EveryCycle,
    /// At a fixed period (ms), whatever the loop rate.
    Period(f64),
    /// On events, at most once per `budget_ms` (the bus-load budget reserves that).
    Event {
        /// Shortest interval between two frames (ms).
        budget_ms: f64,
    },
}

/// One signal of a message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalDef {
    /// Name (unique within its message).
    pub name: &'static str,
    /// Position of the least significant bit, counted from bit 0 of byte 0.
    pub start_bit: u16,
    /// Width in bits (1..=32).
    pub len: u8,
    /// Two's-complement signed raw value.
    pub signed: bool,
    /// physical = raw * factor + offset.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
    /// Smallest valid physical value.
    pub min: f64,
    /// Largest valid physical value.
    pub max: f64,
    /// Physical unit.
    pub unit: &'static str,
    /// What it means.
    pub comment: &'static str,
}

impl SignalDef {
    /// Smallest and largest raw value the bits can hold.
    pub fn raw_range(&self) -> (i64, i64) {
        if self.signed {
            (-(1i64 << (self.len - 1)), (1i64 << (self.len - 1)) - 1)
        } else {
            (0, (1i64 << self.len) - 1)
        }
    }
}

/// One message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageDef {
    /// Name as in the DBC.
    pub name: &'static str,
    /// 11-bit identifier; lower wins arbitration.
    pub id: u16,
    /// Payload length (bytes).
    pub dlc: u8,
    /// Sender.
    pub sender: Node,
    /// When it is sent.
    pub timing: Timing,
    /// Signals, CRC and counter first.
    pub signals: &'static [SignalDef],
    /// What it is for.
    pub comment: &'static str,
}

const fn flag(name: &'static str, start_bit: u16, comment: &'static str) -> SignalDef {
    SignalDef {
        name,
        start_bit,
        len: 1,
        signed: false,
        factor: 1.0,
        offset: 0.0,
        min: 0.0,
        max: 1.0,
        unit: "",
        comment,
    }
}

const fn raw(
    name: &'static str,
    start_bit: u16,
    len: u8,
    max: f64,
    comment: &'static str,
) -> SignalDef {
    SignalDef {
        name,
        start_bit,
        len,
        signed: false,
        factor: 1.0,
        offset: 0.0,
        min: 0.0,
        max,
        unit: "",
        comment,
    }
}

/// E2E CRC-8 SAE J1850 over the data id (CAN id, little-endian) and bytes 1..len.
pub const CRC: SignalDef = raw(
    "crc",
    0,
    8,
    255.0,
    "E2E CRC-8 SAE J1850 over CAN id (LE) and bytes 1..len",
);
/// E2E alive counter, +1 per frame of this message, modulo 16.
pub const COUNTER: SignalDef = raw(
    "counter",
    8,
    4,
    15.0,
    "E2E alive counter, +1 per frame modulo 16",
);

// Positions: 1 um over +-65.5 mm (17 bits). Velocities: 10 um/s over +-0.65 m/s.
// Forces: 1 N over +-65.5 kN. Pressures: 1 kPa over 0-32.7 MPa (absolute).

/// Setpoint position (in the HIS stroke convention: positive up).
pub const SETPOINT_POSITION: SignalDef = SignalDef {
    name: "position",
    start_bit: 14,
    len: 17,
    signed: true,
    factor: 1e-6,
    offset: 0.0,
    min: -0.065536,
    max: 0.065535,
    unit: "m",
    comment: "actuator position setpoint, positive up",
};
/// Velocity feed-forward.
pub const SETPOINT_VELOCITY: SignalDef = SignalDef {
    name: "velocity",
    start_bit: 31,
    len: 17,
    signed: true,
    factor: 1e-5,
    offset: 0.0,
    min: -0.65536,
    max: 0.65535,
    unit: "m/s",
    comment: "velocity feed-forward; used only when velocity_valid = 1",
};
/// Whether the feed-forward is meant to be used.
pub const SETPOINT_VELOCITY_VALID: SignalDef =
    flag("velocity_valid", 12, "1 = apply the velocity feed-forward");

/// Measured position.
pub const FEEDBACK_POSITION: SignalDef = SignalDef {
    comment: "measured actuator position, positive up",
    ..SETPOINT_POSITION
};
/// Measured force on the unit (load cell).
pub const FEEDBACK_FORCE: SignalDef = SignalDef {
    name: "force",
    start_bit: 31,
    len: 17,
    signed: true,
    factor: 1.0,
    offset: 0.0,
    min: -65536.0,
    max: 65535.0,
    unit: "N",
    comment: "load-cell force on the unit's rod, HIS convention F = A (p_lower - p_upper)",
};
/// Position measurement valid.
pub const FEEDBACK_POSITION_VALID: SignalDef =
    flag("position_valid", 12, "1 = position measurement valid");
/// Force measurement valid.
pub const FEEDBACK_FORCE_VALID: SignalDef = flag("force_valid", 13, "1 = force measurement valid");

const fn pressure(name: &'static str, start_bit: u16, comment: &'static str) -> SignalDef {
    SignalDef {
        name,
        start_bit,
        len: 15,
        signed: false,
        factor: 1000.0,
        offset: 0.0,
        min: 0.0,
        max: 32_767_000.0,
        unit: "Pa",
        comment,
    }
}

/// Pressure group A: upper-left, lower-left, upper-right chambers.
pub const PRESSURES_A_SIGNALS: [SignalDef; 5] = [
    CRC,
    COUNTER,
    pressure("p_ul", 12, "upper-left chamber, absolute"),
    pressure("p_ll", 27, "lower-left chamber, absolute"),
    pressure("p_ur", 42, "upper-right chamber, absolute"),
];
/// Pressure group B: lower-right chamber and both accumulators' gas.
pub const PRESSURES_B_SIGNALS: [SignalDef; 5] = [
    CRC,
    COUNTER,
    pressure("p_lr", 12, "lower-right chamber, absolute"),
    pressure("p_g1", 27, "accumulator 1 gas (line 1, UL end), absolute"),
    pressure("p_g2", 42, "accumulator 2 gas (line 2, UR end), absolute"),
];

/// Device state in STATUS.
pub const STATUS_STATE: SignalDef = raw(
    "state",
    12,
    4,
    3.0,
    "0 disabled, 1 enabled, 2 fault, 3 e-stop",
);
/// Device fault bits in STATUS.
pub const STATUS_FAULTS: SignalDef = raw(
    "faults",
    16,
    16,
    65535.0,
    "fault bits, see the protocol document",
);
/// Count of setpoint frames refused for a bad CRC (modulo 256).
pub const STATUS_RX_CRC_ERRORS: SignalDef = raw(
    "rx_crc_errors",
    32,
    8,
    255.0,
    "received frames with a bad CRC, modulo 256",
);
/// Count of setpoint frames out of sequence (modulo 256).
pub const STATUS_RX_SEQUENCE_ERRORS: SignalDef = raw(
    "rx_sequence_errors",
    40,
    8,
    255.0,
    "received frames repeated or after a gap, modulo 256",
);
/// Age of the last valid setpoint.
pub const STATUS_SETPOINT_AGE: SignalDef = SignalDef {
    unit: "ms",
    ..raw(
        "setpoint_age",
        48,
        8,
        255.0,
        "time since the last valid setpoint, saturating at 255 ms",
    )
};

/// Controller state in HEARTBEAT.
pub const HEARTBEAT_STATE: SignalDef = raw(
    "controller_state",
    12,
    4,
    15.0,
    "0 idle, 1 armed, 2 running, 3 stopping, 4 fault, 5 e-stop",
);

/// Command code in COMMAND.
pub const COMMAND_CODE: SignalDef = raw(
    "command",
    16,
    8,
    5.0,
    "1 enable, 2 disable, 3 e-stop, 4 clear fault, 5 zero load cells",
);
/// Command argument.
pub const COMMAND_ARGUMENT: SignalDef = raw("argument", 24, 8, 255.0, "reserved, 0");

/// Fault kind in SIM_FAULT.
pub const SIM_FAULT_KIND: SignalDef = raw(
    "fault",
    16,
    8,
    6.0,
    "1 frame drop (value ppm), 2 added latency (us), 3 frozen sensor (actuator mask), 4 force bias (N), 5 silence, 6 corrupt CRC (ppm)",
);
/// Whether the fault is switched on.
pub const SIM_FAULT_ACTIVE: SignalDef = flag("active", 24, "1 = switch the fault on, 0 = off");
/// The fault's magnitude, in the kind's unit.
pub const SIM_FAULT_VALUE: SignalDef = SignalDef {
    name: "value",
    start_bit: 32,
    len: 32,
    signed: true,
    factor: 1.0,
    offset: 0.0,
    min: -2_147_483_648.0,
    max: 2_147_483_647.0,
    unit: "",
    comment: "magnitude in the unit of the fault kind",
};

const SETPOINT_SIGNALS: [SignalDef; 5] = [
    CRC,
    COUNTER,
    SETPOINT_VELOCITY_VALID,
    SETPOINT_POSITION,
    SETPOINT_VELOCITY,
];
const FEEDBACK_SIGNALS: [SignalDef; 6] = [
    CRC,
    COUNTER,
    FEEDBACK_POSITION_VALID,
    FEEDBACK_FORCE_VALID,
    FEEDBACK_POSITION,
    FEEDBACK_FORCE,
];

/// Controller to device: commands. Lowest id, so an e-stop wins arbitration.
pub const COMMAND: MessageDef = MessageDef {
    name: "COMMAND",
    id: 0x010,
    dlc: 4,
    sender: Node::Controller,
    timing: Timing::Event { budget_ms: 20.0 },
    signals: &[CRC, COUNTER, COMMAND_CODE, COMMAND_ARGUMENT],
    comment: "commands to the device; e-stop has the highest priority on the bus",
};
/// Controller to device: left actuator setpoint, every cycle.
pub const SETPOINT_L: MessageDef = MessageDef {
    name: "SETPOINT_L",
    id: 0x100,
    dlc: 6,
    sender: Node::Controller,
    timing: Timing::EveryCycle,
    signals: &SETPOINT_SIGNALS,
    comment: "left actuator position setpoint and velocity feed-forward",
};
/// Controller to device: right actuator setpoint, every cycle.
pub const SETPOINT_R: MessageDef = MessageDef {
    name: "SETPOINT_R",
    id: 0x101,
    comment: "right actuator position setpoint and velocity feed-forward",
    ..SETPOINT_L
};
/// Device to controller: left actuator measurement, every cycle.
pub const FEEDBACK_L: MessageDef = MessageDef {
    name: "FEEDBACK_L",
    id: 0x180,
    dlc: 6,
    sender: Node::Device,
    timing: Timing::EveryCycle,
    signals: &FEEDBACK_SIGNALS,
    comment: "left actuator measured position and force",
};
/// Device to controller: right actuator measurement, every cycle.
pub const FEEDBACK_R: MessageDef = MessageDef {
    name: "FEEDBACK_R",
    id: 0x181,
    comment: "right actuator measured position and force",
    ..FEEDBACK_L
};
/// Controller to device: heartbeat.
pub const HEARTBEAT: MessageDef = MessageDef {
    name: "HEARTBEAT",
    id: 0x300,
    dlc: 4,
    sender: Node::Controller,
    timing: Timing::Period(20.0),
    signals: &[CRC, COUNTER, HEARTBEAT_STATE],
    comment: "controller alive and its run state",
};
/// Device to controller: status and heartbeat.
pub const STATUS: MessageDef = MessageDef {
    name: "STATUS",
    id: 0x310,
    dlc: 8,
    sender: Node::Device,
    timing: Timing::Period(20.0),
    signals: &[
        CRC,
        COUNTER,
        STATUS_STATE,
        STATUS_FAULTS,
        STATUS_RX_CRC_ERRORS,
        STATUS_RX_SEQUENCE_ERRORS,
        STATUS_SETPOINT_AGE,
    ],
    comment: "device state, fault bits and receive diagnostics; also the device heartbeat",
};
/// Device to controller: chamber pressures, group A.
pub const PRESSURES_A: MessageDef = MessageDef {
    name: "PRESSURES_A",
    id: 0x320,
    dlc: 8,
    sender: Node::Device,
    timing: Timing::Period(20.0),
    signals: &PRESSURES_A_SIGNALS,
    comment: "HIS pressures: upper-left, lower-left, upper-right chambers",
};
/// Device to controller: chamber and gas pressures, group B.
pub const PRESSURES_B: MessageDef = MessageDef {
    name: "PRESSURES_B",
    id: 0x321,
    signals: &PRESSURES_B_SIGNALS,
    comment: "HIS pressures: lower-right chamber, accumulator gases",
    ..PRESSURES_A
};
/// Test tool to simulated device only: fault injection. A real device ignores it.
pub const SIM_FAULT: MessageDef = MessageDef {
    name: "SIM_FAULT",
    id: 0x7F0,
    dlc: 8,
    sender: Node::Controller,
    timing: Timing::Event { budget_ms: 100.0 },
    signals: &[
        CRC,
        COUNTER,
        SIM_FAULT_KIND,
        SIM_FAULT_ACTIVE,
        SIM_FAULT_VALUE,
    ],
    comment: "fault injection for the simulated device (hisrig simdev); ignored by real devices",
};

/// Every message of the set, by identifier.
pub const MESSAGES: [MessageDef; 10] = [
    COMMAND,
    SETPOINT_L,
    SETPOINT_R,
    FEEDBACK_L,
    FEEDBACK_R,
    HEARTBEAT,
    STATUS,
    PRESSURES_A,
    PRESSURES_B,
    SIM_FAULT,
];

/// The definition of the message with identifier `id`, if it is in the set.
pub fn message(id: u16) -> Option<&'static MessageDef> {
    MESSAGES.iter().find(|m| m.id == id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_are_unique_and_sorted_by_priority() {
        for w in MESSAGES.windows(2) {
            assert!(w[0].id < w[1].id, "{} / {}", w[0].name, w[1].name);
        }
        assert!(MESSAGES.iter().all(|m| m.id <= 0x7FF));
    }

    #[test]
    fn signals_fit_their_frame_and_do_not_overlap() {
        for m in &MESSAGES {
            let mut used = 0u64;
            for s in m.signals {
                assert!((1..=32).contains(&s.len), "{}.{}", m.name, s.name);
                let end = s.start_bit as u32 + s.len as u32;
                assert!(
                    end <= 8 * m.dlc as u32,
                    "{}.{} ends at bit {end}",
                    m.name,
                    s.name
                );
                let mask = (((1u128 << s.len) - 1) << s.start_bit) as u64;
                assert_eq!(used & mask, 0, "{}.{} overlaps", m.name, s.name);
                used |= mask;
            }
            assert_eq!(m.signals[0], CRC);
            assert_eq!(m.signals[1], COUNTER);
        }
    }

    #[test]
    fn ranges_meet_the_resolution_requirements() {
        // Position <= 1 um over at least +-50 mm; force <= 1 N over +-60 kN;
        // pressure <= 1 kPa up to 25 MPa.
        for (s, res, lo, hi) in [
            (SETPOINT_POSITION, 1e-6, -0.05, 0.05),
            (FEEDBACK_POSITION, 1e-6, -0.05, 0.05),
            (FEEDBACK_FORCE, 1.0, -60e3, 60e3),
            (PRESSURES_A_SIGNALS[2], 1e3, 0.0, 25e6),
            (PRESSURES_B_SIGNALS[4], 1e3, 0.0, 25e6),
        ] {
            assert!(s.factor <= res, "{}", s.name);
            let (rmin, rmax) = s.raw_range();
            assert!(s.min <= lo && s.max >= hi, "{}", s.name);
            assert!(
                rmin as f64 * s.factor + s.offset <= s.min + 1e-12
                    && rmax as f64 * s.factor + s.offset >= s.max - 1e-9,
                "{}",
                s.name
            );
        }
    }
}
