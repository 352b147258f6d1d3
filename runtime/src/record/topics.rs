//! The recorded topics, one Rust type each: the loop fills them, the writer
//! serialises them as JSON messages (numbers not known this cycle left out),
//! the reports deserialise them through the same types, and each one's JSON
//! Schema is generated from it ([`Topic`], [`TopicInfo`]). A test program adds
//! its own topic types (`ProgramTopics`); these are the ones every run records.
//! Pairs are written as `_left` / `_right` fields; the constructors take them as
//! `[left, right]` arrays and the accessors give them back that way.

use std::fmt;

use hisrig_drivers::device::{ControllerState, DeviceFaults, DeviceState, LinkDiagnostics};
use schemars::{json_schema, JsonSchema, Schema, SchemaGenerator};
use serde::de::{Deserializer, SeqAccess, Visitor};
use serde::ser::{SerializeSeq, Serializer};
use serde::{Deserialize, Serialize};

pub use super::topic::{nan, unknown, FieldInfo, FieldType, Topic, TopicInfo};

/// A state's or kind's name as recorded: one of a fixed set of words, so the
/// loop copies it without allocating; read back, a word outside the set is
/// `unknown`.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Label(&'static str);

/// Every word a [`Label`] can hold.
const LABELS: [&str; 19] = [
    "idle",
    "armed",
    "running",
    "stopping",
    "fault",
    "estop",
    "disabled",
    "enabled",
    "none",
    "roll",
    "heave",
    "active",
    "warning",
    "passive",
    "bus-off",
    "down",
    "unknown",
    "info",
    "state_change",
];

impl Label {
    /// The label of `word` (`unknown` for a word outside the set).
    pub fn of(word: &str) -> Label {
        Label(
            LABELS
                .iter()
                .find(|w| **w == word)
                .copied()
                .unwrap_or("unknown"),
        )
    }

    /// The word.
    pub fn as_str(&self) -> &'static str {
        self.0
    }
}

impl Default for Label {
    fn default() -> Self {
        Label("unknown")
    }
}

impl fmt::Debug for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.0, f)
    }
}

impl PartialEq<&str> for Label {
    fn eq(&self, other: &&str) -> bool {
        self.0 == *other
    }
}

impl Serialize for Label {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for Label {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let word = String::deserialize(d)?;
        Ok(Label::of(&word))
    }
}

impl JsonSchema for Label {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Label".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "string"})
    }
}

/// The device's fault bits, recorded as the names of the set ones (bits without
/// a name as `bit N`) and read back into bits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultNames(pub u16);

const UNKNOWN_BITS: [&str; 16] = [
    "bit 0", "bit 1", "bit 2", "bit 3", "bit 4", "bit 5", "bit 6", "bit 7", "bit 8", "bit 9",
    "bit 10", "bit 11", "bit 12", "bit 13", "bit 14", "bit 15",
];

impl Serialize for FaultNames {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        let known: u16 = DeviceFaults::NAMES.iter().fold(0, |acc, (b, _)| acc | b);
        let mut seq = serializer.serialize_seq(None)?;
        for name in DeviceFaults(self.0).names() {
            seq.serialize_element(name)?;
        }
        for (bit, name) in UNKNOWN_BITS.iter().enumerate() {
            let mask = 1u16 << bit;
            if self.0 & mask != 0 && known & mask == 0 {
                seq.serialize_element(name)?;
            }
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for FaultNames {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Names;
        impl<'de> Visitor<'de> for Names {
            type Value = FaultNames;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an array of fault names")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<FaultNames, A::Error> {
                let mut bits = 0u16;
                while let Some(name) = seq.next_element::<String>()? {
                    let known = DeviceFaults::NAMES.iter().find(|(_, n)| *n == name);
                    let unknown = UNKNOWN_BITS.iter().position(|n| *n == name);
                    bits |= match (known, unknown) {
                        (Some((b, _)), _) => *b,
                        (None, Some(i)) => 1 << i,
                        (None, None) => 0,
                    };
                }
                Ok(FaultNames(bits))
            }
        }
        d.deserialize_seq(Names)
    }
}

impl JsonSchema for FaultNames {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "FaultNames".into()
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({"type": "array", "items": {"type": "string"}})
    }
}

/// The name of a controller run state code.
pub fn run_state_name(code: u8) -> &'static str {
    ControllerState::ALL
        .iter()
        .find(|s| **s as u8 == code)
        .map_or("unknown", |s| s.name())
}

/// The name of a device state code.
pub fn device_state_name(code: u8) -> &'static str {
    DeviceState::ALL
        .iter()
        .find(|s| **s as u8 == code)
        .map_or("unknown", |s| s.name())
}

/// The name of a motion code.
pub fn motion_name(code: u8) -> &'static str {
    match code {
        0 => "none",
        1 => "roll",
        2 => "heave",
        _ => "unknown",
    }
}

/// `/rig/setpoint`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Setpoint {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// left actuator position the test program asked for, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub requested_left_m: f64,
    /// right actuator position the test program asked for, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub requested_right_m: f64,
    /// left actuator position sent (after the safety layer), m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub setpoint_left_m: f64,
    /// right actuator position sent (after the safety layer), m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub setpoint_right_m: f64,
    /// velocity of the left setpoint sent, m/s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub setpoint_velocity_left_m_s: f64,
    /// velocity of the right setpoint sent, m/s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub setpoint_velocity_right_m_s: f64,
    /// setpoint_left_m - requested_left_m (safety layer), m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub limited_left_m: f64,
    /// setpoint_right_m - requested_right_m (safety layer), m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub limited_right_m: f64,
}

impl Topic for Setpoint {
    const NAME: &'static str = "/rig/setpoint";
    const SCHEMA_NAME: &'static str = "hisrig.Setpoint";
    const DESCRIPTION: &'static str =
        "Actuator positions asked for, and those the safety layer let through and sent";
}

impl Setpoint {
    /// The setpoints of `cycle` at loop time `t_s`: what the program asked, what
    /// was sent and its velocity (`[left, right]`, m and m/s).
    pub fn new(
        cycle: u64,
        t_s: f64,
        requested_m: [f64; 2],
        sent_m: [f64; 2],
        velocity_m_s: [f64; 2],
    ) -> Self {
        Setpoint {
            cycle,
            t_s,
            requested_left_m: requested_m[0],
            requested_right_m: requested_m[1],
            setpoint_left_m: sent_m[0],
            setpoint_right_m: sent_m[1],
            setpoint_velocity_left_m_s: velocity_m_s[0],
            setpoint_velocity_right_m_s: velocity_m_s[1],
            limited_left_m: sent_m[0] - requested_m[0],
            limited_right_m: sent_m[1] - requested_m[1],
        }
    }

    /// What the program asked, `[left, right]` (m).
    pub fn requested_m(&self) -> [f64; 2] {
        [self.requested_left_m, self.requested_right_m]
    }

    /// What was sent, `[left, right]` (m).
    pub fn setpoint_m(&self) -> [f64; 2] {
        [self.setpoint_left_m, self.setpoint_right_m]
    }

    /// The velocities sent, `[left, right]` (m/s).
    pub fn velocity_m_s(&self) -> [f64; 2] {
        [
            self.setpoint_velocity_left_m_s,
            self.setpoint_velocity_right_m_s,
        ]
    }
}

/// `/rig/measured`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Measured {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// measured left actuator position, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub position_left_m: f64,
    /// measured right actuator position, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub position_right_m: f64,
    /// measured left actuator force, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub force_left_n: f64,
    /// measured right actuator force, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub force_right_n: f64,
    /// age of the left feedback used this cycle, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub feedback_age_left_s: f64,
    /// age of the right feedback used this cycle, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub feedback_age_right_s: f64,
    /// setpoint_left_m - position_left_m, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub tracking_error_left_m: f64,
    /// setpoint_right_m - position_right_m, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub tracking_error_right_m: f64,
    /// time since the device sampled the left feedback (CANopen: since its SYNC), s; left out where the device does not say
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub sample_age_left_s: f64,
    /// time since the device sampled the right feedback, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub sample_age_right_s: f64,
    /// the device's number of the left feedback (hisrig CAN: its alive counter unwrapped, lost frames counted); with its fixed period it dates the sample; left out where the device does not number them
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub feedback_seq_left: f64,
    /// the device's number of the right feedback
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub feedback_seq_right: f64,
}

impl Topic for Measured {
    const NAME: &'static str = "/rig/measured";
    const SCHEMA_NAME: &'static str = "hisrig.Measured";
    const DESCRIPTION: &'static str =
        "Actuator feedback: positions, forces, feedback ages (left out when no feedback)";
}

impl Measured {
    /// The feedback of `cycle` (`[left, right]`; `NaN` where there is none) and the
    /// tracking error against the setpoints sent.
    pub fn new(
        cycle: u64,
        t_s: f64,
        position_m: [f64; 2],
        force_n: [f64; 2],
        age_s: [f64; 2],
        setpoint_m: [f64; 2],
    ) -> Self {
        Measured {
            cycle,
            t_s,
            position_left_m: position_m[0],
            position_right_m: position_m[1],
            force_left_n: force_n[0],
            force_right_n: force_n[1],
            feedback_age_left_s: age_s[0],
            feedback_age_right_s: age_s[1],
            tracking_error_left_m: setpoint_m[0] - position_m[0],
            tracking_error_right_m: setpoint_m[1] - position_m[1],
            sample_age_left_s: f64::NAN,
            sample_age_right_s: f64::NAN,
            feedback_seq_left: f64::NAN,
            feedback_seq_right: f64::NAN,
        }
    }

    /// The same, with the time since the device sampled each feedback
    /// (`[left, right]`, s; NaN where the device does not say).
    pub fn with_sample_age_s(mut self, age_s: [f64; 2]) -> Self {
        self.sample_age_left_s = age_s[0];
        self.sample_age_right_s = age_s[1];
        self
    }

    /// The same, with the device's number of each feedback (`[left, right]`; NaN
    /// where the device does not number them; exact as a float up to 2^53).
    pub fn with_feedback_seq(mut self, seq: [f64; 2]) -> Self {
        self.feedback_seq_left = seq[0];
        self.feedback_seq_right = seq[1];
        self
    }

    /// The device's numbers of the feedback, `[left, right]` (NaN: not numbered).
    pub fn feedback_seq(&self) -> [f64; 2] {
        [self.feedback_seq_left, self.feedback_seq_right]
    }

    /// Times since the device sampled each feedback, `[left, right]` (s; NaN: the
    /// device does not say).
    pub fn sample_age_s(&self) -> [f64; 2] {
        [self.sample_age_left_s, self.sample_age_right_s]
    }

    /// Positions, `[left, right]` (m).
    pub fn position_m(&self) -> [f64; 2] {
        [self.position_left_m, self.position_right_m]
    }

    /// Forces, `[left, right]` (N).
    pub fn force_n(&self) -> [f64; 2] {
        [self.force_left_n, self.force_right_n]
    }

    /// Feedback ages, `[left, right]` (s).
    pub fn feedback_age_s(&self) -> [f64; 2] {
        [self.feedback_age_left_s, self.feedback_age_right_s]
    }
}

/// `/his/pressures`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HisPressures {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// upper-left chamber pressure p1 (line 1), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_ul_pa: f64,
    /// lower-left chamber pressure p2 (line 2), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_ll_pa: f64,
    /// upper-right chamber pressure p3 (line 2), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_ur_pa: f64,
    /// lower-right chamber pressure p4 (line 1), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_lr_pa: f64,
    /// gas pressure of accumulator 1 (line 1), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_g1_pa: f64,
    /// gas pressure of accumulator 2 (line 2), Pa absolute
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub p_g2_pa: f64,
}

impl Topic for HisPressures {
    const NAME: &'static str = "/his/pressures";
    const SCHEMA_NAME: &'static str = "hisrig.HisPressures";
    const DESCRIPTION: &'static str =
        "HIS pressures, absolute, as hisrig_model::his::Pressures (left out when unknown)";
}

impl HisPressures {
    /// The pressures `[p_ul, p_ll, p_ur, p_lr, p_g1, p_g2]` (Pa; `NaN` unknown).
    pub fn new(cycle: u64, t_s: f64, p: [f64; 6]) -> Self {
        HisPressures {
            cycle,
            t_s,
            p_ul_pa: p[0],
            p_ll_pa: p[1],
            p_ur_pa: p[2],
            p_lr_pa: p[3],
            p_g1_pa: p[4],
            p_g2_pa: p[5],
        }
    }

    /// The pressures in the order of `hisrig_model::his::Pressures` (Pa).
    pub fn pressures_pa(&self) -> [f64; 6] {
        [
            self.p_ul_pa,
            self.p_ll_pa,
            self.p_ur_pa,
            self.p_lr_pa,
            self.p_g1_pa,
            self.p_g2_pa,
        ]
    }
}

/// Where a test program is: what `/rig/state` records of it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProgramPosition {
    /// Motion code (0 none, 1 roll, 2 heave).
    pub motion: u8,
    /// Index of the program's present segment.
    pub segment: u32,
    /// Excitation frequency of the present segment (Hz; 0 when none).
    pub freq_hz: f64,
    /// Time into the present segment (s; `NaN` when none).
    pub segment_t_s: f64,
}

impl ProgramPosition {
    /// No segment (outside Running, or a program without segments).
    pub const NONE: ProgramPosition = ProgramPosition {
        motion: 0,
        segment: 0,
        freq_hz: 0.0,
        segment_t_s: f64::NAN,
    };
}

/// `/rig/state`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RigState {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// run state (0 idle, 1 armed, 2 running, 3 stopping, 4 fault, 5 estop)
    #[serde(default)]
    pub run_state: u8,
    /// controller run state, name
    #[serde(default)]
    pub run_state_name: Label,
    /// device state (0 disabled, 1 enabled, 2 fault, 3 estop)
    #[serde(default)]
    pub device_state: u8,
    /// device state, name
    #[serde(default)]
    pub device_state_name: Label,
    /// device fault bits (STATUS.faults)
    #[serde(default)]
    pub device_faults: u16,
    /// names of the set device fault bits
    #[serde(default)]
    pub device_fault_names: FaultNames,
    /// motion of the present segment (0 none, 1 roll, 2 heave)
    #[serde(default)]
    pub motion: u8,
    /// motion of the present segment, name
    #[serde(default)]
    pub motion_name: Label,
    /// index of the test program's present segment
    #[serde(default)]
    pub segment: u32,
    /// excitation frequency of the present segment, Hz
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub freq_hz: f64,
    /// time into the present segment of the test program, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub segment_t_s: f64,
}

impl Topic for RigState {
    const NAME: &'static str = "/rig/state";
    const SCHEMA_NAME: &'static str = "hisrig.RigState";
    const DESCRIPTION: &'static str =
        "Run state, device state and fault bits (numbers and names), program position";
}

impl RigState {
    /// The state of `cycle`: the run state code, the device's state code and fault
    /// bits (0 without a status) and the program's position.
    pub fn new(
        cycle: u64,
        t_s: f64,
        run_state: u8,
        device_state: u8,
        device_faults: u16,
        p: ProgramPosition,
    ) -> Self {
        RigState {
            cycle,
            t_s,
            run_state,
            run_state_name: Label(run_state_name(run_state)),
            device_state,
            device_state_name: Label(device_state_name(device_state)),
            device_faults,
            device_fault_names: FaultNames(device_faults),
            motion: p.motion,
            motion_name: Label(motion_name(p.motion)),
            segment: p.segment,
            freq_hz: p.freq_hz,
            segment_t_s: p.segment_t_s,
        }
    }
}

/// `/loop/timing`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct LoopTiming {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// how late the loop woke up against its deadline, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub wake_latency_s: f64,
    /// time the loop spent computing this cycle, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub compute_s: f64,
    /// deadline overruns so far
    #[serde(default)]
    pub overruns: u64,
    /// CAN frames accepted so far
    #[serde(default)]
    pub rx_accepted: u64,
    /// CAN frames refused so far (CRC, alive counter, range)
    #[serde(default)]
    pub rx_refused: u64,
    /// CAN frames lost so far (alive-counter gaps)
    #[serde(default)]
    pub rx_lost: u64,
    /// sends refused because the transmit queue was full, so far
    #[serde(default)]
    pub tx_queue_full: u64,
    /// sends that failed otherwise (bus down, I/O error), so far
    #[serde(default)]
    pub tx_errors: u64,
    /// receives that failed (bus down, I/O error), so far
    #[serde(default)]
    pub rx_errors: u64,
    /// error frames the bus controller reported, so far
    #[serde(default)]
    pub error_frames: u64,
    /// frames outside the protocol (extended, remote, FD), so far
    #[serde(default)]
    pub foreign_frames: u64,
    /// bus state (0 active, 1 warning, 2 passive, 3 bus-off, 4 down)
    #[serde(default)]
    pub bus_state: u8,
    /// bus state, name
    #[serde(default)]
    pub bus_state_name: Label,
    /// samples the recorder queue refused so far (loop's count)
    #[serde(default)]
    pub queue_full_drops: u64,
    /// samples queued behind this one when it was written
    #[serde(default)]
    pub recorder_backlog_samples: u64,
}

impl Topic for LoopTiming {
    const NAME: &'static str = "/loop/timing";
    const SCHEMA_NAME: &'static str = "hisrig.LoopTiming";
    const DESCRIPTION: &'static str =
        "Real-time loop timing and communication counters (counters are totals so far)";
}

impl LoopTiming {
    /// The timing of `cycle` and the link's counters; the recorder fills in its
    /// backlog when it writes the message.
    pub fn new(
        cycle: u64,
        t_s: f64,
        wake_latency_s: f64,
        compute_s: f64,
        overruns: u64,
        link: &LinkDiagnostics,
        queue_full_drops: u64,
    ) -> Self {
        LoopTiming {
            cycle,
            t_s,
            wake_latency_s,
            compute_s,
            overruns,
            rx_accepted: link.rx_accepted,
            rx_refused: link.rx_refused,
            rx_lost: link.rx_lost,
            tx_queue_full: link.tx_queue_full,
            tx_errors: link.tx_errors,
            rx_errors: link.rx_errors,
            error_frames: link.error_frames,
            foreign_frames: link.foreign_frames,
            bus_state: link.bus as u8,
            bus_state_name: Label(link.bus.name()),
            queue_full_drops,
            recorder_backlog_samples: 0,
        }
    }
}

/// `/hpu/status`: recorded only when the run watches an HPU, from its first status.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HpuStatus {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// HPU supply pressure, Pa
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub supply_pressure_pa: f64,
    /// HPU return pressure, Pa
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub return_pressure_pa: f64,
    /// HPU oil temperature, degrees Celsius
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub oil_temperature_c: f64,
    /// age of the HPU status used this cycle, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub status_age_s: f64,
    /// HPU alarm bits (drivers/hpu-registers.md)
    #[serde(default)]
    pub alarms: u16,
    /// HPU interlock bits (drivers/hpu-registers.md)
    #[serde(default)]
    pub interlock: u16,
    /// HPU pump state code (drivers/hpu-registers.md)
    #[serde(default)]
    pub pump: u8,
    /// HPU polls that failed so far
    #[serde(default)]
    pub polls_failed: u32,
}

impl Topic for HpuStatus {
    const NAME: &'static str = "/hpu/status";
    const SCHEMA_NAME: &'static str = "hisrig.HpuStatus";
    const DESCRIPTION: &'static str = "Hydraulic power unit: pressures, oil temperature, alarms, interlocks, pump (left out until its first status)";
}

/// The topics every run records, in channel order: the five per-cycle ones, then
/// the events (`/hpu/status` follows when the run watches an HPU).
pub fn core() -> Vec<TopicInfo> {
    vec![
        TopicInfo::of::<Setpoint>(),
        TopicInfo::of::<Measured>(),
        TopicInfo::of::<HisPressures>(),
        TopicInfo::of::<RigState>(),
        TopicInfo::of::<LoopTiming>(),
        TopicInfo::of::<super::event::Event>(),
    ]
}

/// `/hpu/status`'s info.
pub fn hpu() -> TopicInfo {
    TopicInfo::of::<HpuStatus>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::{Event, EventKind, FixedText};
    use hisrig_drivers::device::BusState;
    use serde_json::{json, Value};

    fn keys(json: &[u8]) -> Vec<String> {
        let v: Value = serde_json::from_slice(json).unwrap();
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    }

    fn field_names(t: &TopicInfo) -> Vec<String> {
        let mut k: Vec<String> = t.fields.iter().map(|f| f.name.clone()).collect();
        k.sort();
        k
    }

    fn check_types(t: &TopicInfo, json: &[u8]) {
        let v: Value = serde_json::from_slice(json).unwrap();
        for field in &t.fields {
            let Some(x) = v.get(&field.name) else {
                assert_eq!(field.ty, FieldType::Number, "{} {}", t.name, field.name);
                continue;
            };
            let ok = match field.ty {
                FieldType::Number => x.is_number(),
                FieldType::Integer => x.is_u64(),
                FieldType::String => x.is_string(),
                FieldType::StringArray => x
                    .as_array()
                    .is_some_and(|a| a.iter().all(|s| s.is_string())),
            };
            assert!(ok, "{} {}: {x}", t.name, field.name);
        }
    }

    fn full<T: Topic>() -> Vec<u8> {
        serde_json::to_vec(&T::default()).unwrap()
    }

    #[test]
    fn messages_hold_exactly_the_schema_fields() {
        let infos = core();
        let msgs = [
            full::<Setpoint>(),
            full::<Measured>(),
            full::<HisPressures>(),
            full::<RigState>(),
            full::<LoopTiming>(),
            full::<Event>(),
        ];
        for (t, m) in infos.iter().zip(msgs.iter()) {
            assert_eq!(keys(m), field_names(t), "{}", t.name);
            check_types(t, m);
        }
        let h = hpu();
        assert_eq!(keys(&full::<HpuStatus>()), field_names(&h));
        check_types(&h, &full::<HpuStatus>());
        // Field order and descriptions come from the types.
        assert_eq!(infos[0].fields[0].name, "cycle");
        assert_eq!(infos[0].fields[2].name, "requested_left_m");
        assert_eq!(
            infos[0].fields[2].description,
            "left actuator position the test program asked for, m"
        );
    }

    /// The subset of JSON Schema that Foxglove's `parseJsonSchema` takes: an object with
    /// properties of one type each (no type lists, no `null`), array items of one type.
    #[test]
    fn schemas_are_what_foxglove_parses() {
        for t in core().iter().chain([&hpu()]) {
            let schema = t.json_schema();
            let text = String::from_utf8(t.schema.clone()).unwrap();
            let mut last = 0;
            for field in &t.fields {
                let at = text.find(&format!("\"{}\":{{", field.name)).unwrap();
                assert!(at > last, "{}: properties in field order", t.name);
                last = at;
            }
            assert_eq!(schema["type"], "object");
            assert_eq!(schema["title"], t.schema_name);
            assert_eq!(schema["additionalProperties"], false);
            let props = schema["properties"].as_object().unwrap();
            assert_eq!(props.len(), t.fields.len(), "{}", t.name);
            for (name, prop) in props {
                let ty = prop["type"]
                    .as_str()
                    .unwrap_or_else(|| panic!("{} {name}: one type per field", t.name));
                assert!(
                    ["string", "number", "integer", "array"].contains(&ty),
                    "{} {name}: {ty}",
                    t.name
                );
                if ty == "array" {
                    assert_eq!(prop["items"]["type"], "string");
                }
                assert!(prop["description"].as_str().is_some_and(|d| !d.is_empty()));
            }
            let required: Vec<&str> = schema["required"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r.as_str().unwrap())
                .collect();
            for f in &t.fields {
                // Numbers may be left out; everything else is always there.
                assert_eq!(
                    required.contains(&f.name.as_str()),
                    f.ty != FieldType::Number,
                    "{} {}",
                    t.name,
                    f.name
                );
            }
        }
    }

    #[test]
    fn unknown_values_are_left_out_and_names_are_given() {
        let m = Measured::new(
            1,
            0.001,
            [f64::NAN, 0.25],
            [f64::INFINITY, 1.0],
            [f64::NAN; 2],
            [0.0; 2],
        );
        let buf = serde_json::to_vec(&m).unwrap();
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert!(v.get("position_left_m").is_none());
        assert!(v.get("tracking_error_left_m").is_none());
        assert!(v.get("force_left_n").is_none());
        assert_eq!(v["position_right_m"], 0.25);
        let faults = DeviceFaults::ESTOP | DeviceFaults::WATCHDOG | (1 << 12);
        let p = ProgramPosition {
            motion: 1,
            ..ProgramPosition::NONE
        };
        let s = RigState::new(2, 0.002, 2, 3, faults, p);
        let v = serde_json::to_value(s).unwrap();
        assert_eq!(v["run_state_name"], "running");
        assert_eq!(v["device_state_name"], "estop");
        assert_eq!(v["motion_name"], "roll");
        assert_eq!(
            v["device_fault_names"],
            json!(["setpoint watchdog", "e-stop", "bit 12"])
        );
        assert!(v.get("segment_t_s").is_none());
        assert_eq!(run_state_name(99), "unknown");
        assert_eq!(device_state_name(9), "unknown");
        assert_eq!(motion_name(2), "heave");
    }

    #[test]
    fn every_state_name_is_a_label() {
        let names = ControllerState::ALL
            .iter()
            .map(|s| s.name())
            .chain(DeviceState::ALL.iter().map(|s| s.name()))
            .chain(BusState::ALL.iter().map(|s| s.name()))
            .chain((0..3).map(motion_name));
        for n in names {
            assert_eq!(Label::of(n).as_str(), n);
        }
        assert_eq!(Label::of("no such state").as_str(), "unknown");
    }

    #[test]
    fn messages_read_back_through_their_own_types() {
        let faults = DeviceFaults::HYDRAULIC_LIMIT | (1 << 15);
        let s = RigState::new(7, 0.007, 4, 2, faults, ProgramPosition::NONE);
        let back: RigState = serde_json::from_slice(&serde_json::to_vec(&s).unwrap()).unwrap();
        assert_eq!(back.device_fault_names, FaultNames(faults));
        assert_eq!(
            (back.run_state_name, back.device_state_name),
            (s.run_state_name, s.device_state_name)
        );
        assert!(back.segment_t_s.is_nan() && back.freq_hz == 0.0);
        let sp = Setpoint::new(3, 0.003, [1e-3, -2e-3], [0.9e-3, -2e-3], [0.01, f64::NAN]);
        let back: Setpoint = serde_json::from_slice(&serde_json::to_vec(&sp).unwrap()).unwrap();
        assert_eq!(back.setpoint_m(), sp.setpoint_m());
        assert!(back.setpoint_velocity_right_m_s.is_nan());
        assert!((back.limited_left_m + 1e-4).abs() < 1e-15);
        let mut e = Event::new(1.5, 1500, EventKind::Fault, "watchdog");
        e.text = FixedText::from_str_truncated("bus down");
        let back: Event = serde_json::from_slice(&serde_json::to_vec(&e).unwrap()).unwrap();
        assert_eq!(back, e);
        let v = serde_json::to_value(e).unwrap();
        assert_eq!(
            (v["kind"].as_str(), v["kind_code"].as_u64()),
            (Some("fault"), Some(4))
        );
        let t = LoopTiming::new(
            9,
            0.009,
            1e-5,
            2e-5,
            1,
            &LinkDiagnostics {
                bus: BusState::Passive,
                error_frames: 3,
                ..LinkDiagnostics::default()
            },
            0,
        );
        let v = serde_json::to_value(t).unwrap();
        assert_eq!(v["bus_state_name"], "passive");
        assert_eq!(v["error_frames"], 3);
    }
}
