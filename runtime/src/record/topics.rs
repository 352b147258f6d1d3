//! The recorded topics: their JSON Schemas (built from one field table per topic) and the
//! JSON messages written for a [`Sample`] or an [`Event`].

use hisrig_drivers::device::{BusState, ControllerState, DeviceFaults, DeviceState};
use serde::ser::{SerializeMap, SerializeSeq, Serializer};
use serde::Serialize;
use serde_json::{json, Value};

use super::sample::{Event, Sample};

/// JSON type of a recorded field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldType {
    /// A float; left out of the message when unknown (`NaN` in the [`Sample`]), so not
    /// `required` in the schema.
    Number,
    /// A non-negative integer.
    Integer,
    /// A string.
    String,
    /// An array of strings.
    StringArray,
}

/// One field of a topic's messages.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// JSON key (with the unit as suffix where it has one).
    pub name: &'static str,
    /// JSON type.
    pub ty: FieldType,
    /// What it is (the schema's `description`).
    pub description: &'static str,
}

/// One recorded topic.
#[derive(Clone, Copy, Debug)]
pub struct Topic {
    /// MCAP topic name.
    pub topic: &'static str,
    /// MCAP schema name (also the JSON Schema `title`).
    pub schema_name: &'static str,
    /// What the topic holds.
    pub description: &'static str,
    /// Every field of its messages, in the order they are written.
    pub fields: &'static [Field],
}

const fn f(name: &'static str, ty: FieldType, description: &'static str) -> Field {
    Field {
        name,
        ty,
        description,
    }
}

use FieldType::{Integer as I, Number as N, String as S, StringArray as SA};

const CYCLE: Field = f("cycle", I, "control cycle number since the loop started");
const T_S: Field = f("t_s", N, "loop time since start (monotonic clock), s");

/// `/rig/setpoint`.
#[rustfmt::skip]
pub const SETPOINT: Topic = Topic {
    topic: "/rig/setpoint",
    schema_name: "hisrig.Setpoint",
    description: "Actuator positions asked for, and those the safety layer let through and sent",
    fields: &[
        CYCLE,
        T_S,
        f("requested_left_m", N, "left actuator position the test program asked for, m"),
        f("requested_right_m", N, "right actuator position the test program asked for, m"),
        f("setpoint_left_m", N, "left actuator position sent (after the safety layer), m"),
        f("setpoint_right_m", N, "right actuator position sent (after the safety layer), m"),
        f("setpoint_velocity_left_m_s", N, "velocity of the left setpoint sent, m/s"),
        f("setpoint_velocity_right_m_s", N, "velocity of the right setpoint sent, m/s"),
        f("limited_left_m", N, "setpoint_left_m - requested_left_m (safety layer), m"),
        f("limited_right_m", N, "setpoint_right_m - requested_right_m (safety layer), m"),
    ],
};

/// `/rig/measured`.
#[rustfmt::skip]
pub const MEASURED: Topic = Topic {
    topic: "/rig/measured",
    schema_name: "hisrig.Measured",
    description: "Actuator feedback: positions, forces, feedback ages (left out when no feedback)",
    fields: &[
        CYCLE,
        T_S,
        f("position_left_m", N, "measured left actuator position, m"),
        f("position_right_m", N, "measured right actuator position, m"),
        f("force_left_n", N, "measured left actuator force, N"),
        f("force_right_n", N, "measured right actuator force, N"),
        f("feedback_age_left_s", N, "age of the left feedback used this cycle, s"),
        f("feedback_age_right_s", N, "age of the right feedback used this cycle, s"),
        f("tracking_error_left_m", N, "setpoint_left_m - position_left_m, m"),
        f("tracking_error_right_m", N, "setpoint_right_m - position_right_m, m"),
    ],
};

/// `/his/pressures`.
#[rustfmt::skip]
pub const PRESSURES: Topic = Topic {
    topic: "/his/pressures",
    schema_name: "hisrig.HisPressures",
    description: "HIS pressures, absolute, as hisrig_model::his::Pressures (left out when unknown)",
    fields: &[
        CYCLE,
        T_S,
        f("p_ul_pa", N, "upper-left chamber pressure p1 (line 1), Pa absolute"),
        f("p_ll_pa", N, "lower-left chamber pressure p2 (line 2), Pa absolute"),
        f("p_ur_pa", N, "upper-right chamber pressure p3 (line 2), Pa absolute"),
        f("p_lr_pa", N, "lower-right chamber pressure p4 (line 1), Pa absolute"),
        f("p_g1_pa", N, "gas pressure of accumulator 1 (line 1), Pa absolute"),
        f("p_g2_pa", N, "gas pressure of accumulator 2 (line 2), Pa absolute"),
    ],
};

/// `/rig/state`.
#[rustfmt::skip]
pub const STATE: Topic = Topic {
    topic: "/rig/state",
    schema_name: "hisrig.RigState",
    description: "Run state, device state and fault bits (numbers and names), program position",
    fields: &[
        CYCLE,
        T_S,
        f("run_state", I, "run state (0 idle, 1 armed, 2 running, 3 stopping, 4 fault, 5 estop)"),
        f("run_state_name", S, "controller run state, name"),
        f("device_state", I, "device state (0 disabled, 1 enabled, 2 fault, 3 estop)"),
        f("device_state_name", S, "device state, name"),
        f("device_faults", I, "device fault bits (STATUS.faults)"),
        f("device_fault_names", SA, "names of the set device fault bits"),
        f("motion", I, "motion of the present segment (0 none, 1 roll, 2 heave)"),
        f("motion_name", S, "motion of the present segment, name"),
        f("segment", I, "index of the test program's present segment"),
        f("freq_hz", N, "excitation frequency of the present segment, Hz"),
        f("segment_t_s", N, "time into the present segment of the test program, s"),
    ],
};

/// `/hpu/status`: recorded only when the run watches an HPU
/// ([`RecorderConfig::with_hpu`](super::RecorderConfig::with_hpu)).
#[rustfmt::skip]
pub const HPU: Topic = Topic {
    topic: "/hpu/status",
    schema_name: "hisrig.HpuStatus",
    description: "Hydraulic power unit: pressures, oil temperature, alarms, interlocks, pump (left out until its first status)",
    fields: &[
        CYCLE,
        T_S,
        f("supply_pressure_pa", N, "HPU supply pressure, Pa"),
        f("return_pressure_pa", N, "HPU return pressure, Pa"),
        f("oil_temperature_c", N, "HPU oil temperature, degrees Celsius"),
        f("status_age_s", N, "age of the HPU status used this cycle, s"),
        f("alarms", I, "HPU alarm bits (drivers/hpu-registers.md)"),
        f("interlock", I, "HPU interlock bits (drivers/hpu-registers.md)"),
        f("pump", I, "HPU pump state code (drivers/hpu-registers.md)"),
        f("polls_failed", I, "HPU polls that failed so far"),
    ],
};

/// `/hil/state`: recorded only in a hardware-in-the-loop run
/// ([`RecorderConfig::with_hil`](super::RecorderConfig::with_hil)). Model units and
/// the HIS sign convention (compression positive).
#[rustfmt::skip]
pub const HIL: Topic = Topic {
    topic: "/hil/state",
    schema_name: "hisrig.HilState",
    description: "Hardware in the loop: the model's desired strokes, the compensated commands, the measured strokes and forces handed to the model, compensator estimates, energy indicator and the vehicle states of the indices",
    fields: &[
        CYCLE,
        T_S,
        f("model_t_s", N, "simulated time of the vehicle model, s"),
        f("desired_left_m", N, "stroke the model wants now, left, m (compression positive)"),
        f("desired_right_m", N, "stroke the model wants now, right, m"),
        f("desired_velocity_left_m_s", N, "its rate, left, m/s"),
        f("desired_velocity_right_m_s", N, "its rate, right, m/s"),
        f("measured_left_m", N, "measured stroke in model units, left, m"),
        f("measured_right_m", N, "measured stroke in model units, right, m"),
        f("command_left_m", N, "compensated command in model units, left, m"),
        f("command_right_m", N, "compensated command in model units, right, m"),
        f("model_force_left_n", N, "force handed to the model, left, N"),
        f("model_force_right_n", N, "force handed to the model, right, N"),
        f("twin_force_left_n", N, "force of the numerical twin (HIS model on the desired strokes), left, N"),
        f("twin_force_right_n", N, "force of the numerical twin, right, N"),
        f("tracking_error_left_m", N, "desired - measured, left, m"),
        f("tracking_error_right_m", N, "desired - measured, right, m"),
        f("estimated_delay_left_s", N, "compensator's delay estimate, left, s"),
        f("estimated_delay_right_s", N, "compensator's delay estimate, right, s"),
        f("amplitude_left", N, "compensator's amplitude factor, left"),
        f("amplitude_right", N, "compensator's amplitude factor, right"),
        f("energy_added_j", N, "energy the loop added to the model so far, J"),
        f("energy_dissipated_j", N, "energy the prototype dissipated so far, J"),
        f("roll_rad", N, "car body roll angle, rad (left side up)"),
        f("ay_centre_mps2", N, "lateral specific force at the floor's centre, m/s^2 (ride)"),
        f("az_centre_mps2", N, "vertical acceleration at the floor's centre, m/s^2 (ride)"),
        f("wind_mps", N, "wind speed the car body sees, m/s (crosswind)"),
        f("ui", N, "unloading index of the front bogie, larger side (crosswind)"),
    ],
};

/// `/loop/timing`.
#[rustfmt::skip]
pub const TIMING: Topic = Topic {
    topic: "/loop/timing",
    schema_name: "hisrig.LoopTiming",
    description: "Real-time loop timing and communication counters (counters are totals so far)",
    fields: &[
        CYCLE,
        T_S,
        f("wake_latency_s", N, "how late the loop woke up against its deadline, s"),
        f("compute_s", N, "time the loop spent computing this cycle, s"),
        f("overruns", I, "deadline overruns so far"),
        f("rx_accepted", I, "CAN frames accepted so far"),
        f("rx_refused", I, "CAN frames refused so far (CRC, alive counter, range)"),
        f("rx_lost", I, "CAN frames lost so far (alive-counter gaps)"),
        f("tx_queue_full", I, "sends refused because the transmit queue was full, so far"),
        f("tx_errors", I, "sends that failed otherwise (bus down, I/O error), so far"),
        f("rx_errors", I, "receives that failed (bus down, I/O error), so far"),
        f("error_frames", I, "error frames the bus controller reported, so far"),
        f("foreign_frames", I, "frames outside the protocol (extended, remote, FD), so far"),
        f("bus_state", I, "bus state (0 active, 1 warning, 2 passive, 3 bus-off, 4 down)"),
        f("bus_state_name", S, "bus state, name"),
        f("queue_full_drops", I, "samples the recorder queue refused so far (loop's count)"),
        f("recorder_backlog_samples", I, "samples queued behind this one when it was written"),
    ],
};

/// `/safety/events`.
#[rustfmt::skip]
pub const EVENTS: Topic = Topic {
    topic: "/safety/events",
    schema_name: "hisrig.SafetyEvent",
    description: "Safety and run events (state changes, faults, limits applied, safe stops)",
    fields: &[
        CYCLE,
        T_S,
        f("kind", S, "event kind: info, state_change, limit_applied, warning, fault, safe_stop"),
        f("kind_code", I, "event kind as a number (0 info .. 5 safe_stop)"),
        f("text", S, "description"),
    ],
};

/// Every topic, in channel order (the five sample topics, then events).
pub const TOPICS: [Topic; 6] = [SETPOINT, MEASURED, PRESSURES, STATE, TIMING, EVENTS];

/// The five topics written once per [`Sample`], in write order.
pub const SAMPLE_TOPICS: [Topic; 5] = [SETPOINT, MEASURED, PRESSURES, STATE, TIMING];

impl Topic {
    /// The topic's JSON Schema (draft 2020-12, schema encoding `jsonschema`) as written
    /// to the file: properties in field order, so Foxglove lists them in that order.
    pub fn json_schema_bytes(&self) -> Vec<u8> {
        serde_json::to_vec(&SchemaDoc(self)).expect("a schema always serializes")
    }

    /// The topic's JSON Schema, parsed.
    pub fn json_schema(&self) -> Value {
        serde_json::from_slice(&self.json_schema_bytes()).expect("the schema is JSON")
    }
}

/// A [`Topic`]'s JSON Schema document.
struct SchemaDoc<'a>(&'a Topic);

impl Serialize for SchemaDoc<'_> {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        let t = self.0;
        // Numbers may be left out (unknown); everything else is always there.
        let required: Vec<&str> = t
            .fields
            .iter()
            .filter(|f| f.ty != FieldType::Number)
            .map(|f| f.name)
            .collect();
        let mut map = serializer.serialize_map(Some(7))?;
        map.serialize_entry("$schema", "https://json-schema.org/draft/2020-12/schema")?;
        map.serialize_entry("title", t.schema_name)?;
        map.serialize_entry("description", t.description)?;
        map.serialize_entry("type", "object")?;
        map.serialize_entry("properties", &Properties(t.fields))?;
        map.serialize_entry("required", &required)?;
        map.serialize_entry("additionalProperties", &false)?;
        map.end()
    }
}

/// The `properties` of a schema, in field order.
struct Properties(&'static [Field]);

impl Serialize for Properties {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for field in self.0 {
            map.serialize_entry(field.name, &Property(field))?;
        }
        map.end()
    }
}

/// One property: one type per field (Foxglove's JSON Schema parser takes no type lists).
struct Property(&'static Field);

impl Serialize for Property {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        let mut map = serializer.serialize_map(None)?;
        match self.0.ty {
            FieldType::Number => map.serialize_entry("type", "number")?,
            FieldType::Integer => {
                map.serialize_entry("type", "integer")?;
                map.serialize_entry("minimum", &0)?;
            }
            FieldType::String => map.serialize_entry("type", "string")?,
            FieldType::StringArray => {
                map.serialize_entry("type", "array")?;
                map.serialize_entry("items", &json!({"type": "string"}))?;
            }
        }
        map.serialize_entry("description", self.0.description)?;
        map.end()
    }
}

/// Name of a controller run state number.
pub fn run_state_name(code: u8) -> &'static str {
    ControllerState::ALL
        .iter()
        .find(|s| **s as u8 == code)
        .map_or("unknown", |s| s.name())
}

/// Name of a device state number.
pub fn device_state_name(code: u8) -> &'static str {
    DeviceState::ALL
        .iter()
        .find(|s| **s as u8 == code)
        .map_or("unknown", |s| s.name())
}

/// Name of a bus state number.
pub fn bus_state_name(code: u8) -> &'static str {
    BusState::ALL
        .iter()
        .find(|s| **s as u8 == code)
        .map_or("unknown", |s| s.name())
}

/// Name of a motion number.
pub fn motion_name(code: u8) -> &'static str {
    match code {
        0 => "none",
        1 => "roll",
        2 => "heave",
        _ => "unknown",
    }
}

/// The set fault bits' names, serialized as an array without collecting.
struct FaultNames(u16);

impl Serialize for FaultNames {
    fn serialize<Z: Serializer>(&self, serializer: Z) -> Result<Z::Ok, Z::Error> {
        let faults = DeviceFaults(self.0);
        let known: u16 = DeviceFaults::NAMES.iter().fold(0, |acc, (b, _)| acc | b);
        let mut seq = serializer.serialize_seq(None)?;
        for name in faults.names() {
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

const UNKNOWN_BITS: [&str; 16] = [
    "bit 0", "bit 1", "bit 2", "bit 3", "bit 4", "bit 5", "bit 6", "bit 7", "bit 8", "bit 9",
    "bit 10", "bit 11", "bit 12", "bit 13", "bit 14", "bit 15",
];

/// Unknown (`NaN`) and infinite values are left out of the message: JSON has no NaN, and
/// Foxglove's JSON Schema support takes one type per field (no `["number", "null"]`).
fn not_finite(x: &f64) -> bool {
    !x.is_finite()
}

#[derive(Serialize)]
struct SetpointMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    requested_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    requested_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    setpoint_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    setpoint_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    setpoint_velocity_left_m_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    setpoint_velocity_right_m_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    limited_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    limited_right_m: f64,
}

#[derive(Serialize)]
struct MeasuredMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    position_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    position_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    force_left_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    force_right_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    feedback_age_left_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    feedback_age_right_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    tracking_error_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    tracking_error_right_m: f64,
}

#[derive(Serialize)]
struct PressuresMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_ul_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_ll_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_ur_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_lr_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_g1_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    p_g2_pa: f64,
}

#[derive(Serialize)]
struct StateMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    run_state: u8,
    run_state_name: &'static str,
    device_state: u8,
    device_state_name: &'static str,
    device_faults: u16,
    device_fault_names: FaultNames,
    motion: u8,
    motion_name: &'static str,
    segment: u32,
    #[serde(skip_serializing_if = "not_finite")]
    freq_hz: f64,
    #[serde(skip_serializing_if = "not_finite")]
    segment_t_s: f64,
}

#[derive(Serialize)]
struct HpuMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    supply_pressure_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    return_pressure_pa: f64,
    #[serde(skip_serializing_if = "not_finite")]
    oil_temperature_c: f64,
    #[serde(skip_serializing_if = "not_finite")]
    status_age_s: f64,
    alarms: u16,
    interlock: u16,
    pump: u8,
    polls_failed: u32,
}

/// Writes the `/hpu/status` message of `s` into `out` (cleared first).
pub fn hpu_json(s: &Sample, out: &mut Vec<u8>) {
    out.clear();
    // Plain numbers always serialise.
    let _ = serde_json::to_writer(
        &mut *out,
        &HpuMsg {
            cycle: s.cycle,
            t_s: s.t_s,
            supply_pressure_pa: s.hpu_supply_pressure_pa,
            return_pressure_pa: s.hpu_return_pressure_pa,
            oil_temperature_c: s.hpu_oil_temperature_c,
            status_age_s: s.hpu_status_age_s,
            alarms: s.hpu_alarms,
            interlock: s.hpu_interlock,
            pump: s.hpu_pump,
            polls_failed: s.hpu_polls_failed,
        },
    );
}

#[derive(Serialize)]
struct HilMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    model_t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    desired_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    desired_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    desired_velocity_left_m_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    desired_velocity_right_m_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    measured_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    measured_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    command_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    command_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    model_force_left_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    model_force_right_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    twin_force_left_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    twin_force_right_n: f64,
    #[serde(skip_serializing_if = "not_finite")]
    tracking_error_left_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    tracking_error_right_m: f64,
    #[serde(skip_serializing_if = "not_finite")]
    estimated_delay_left_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    estimated_delay_right_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    amplitude_left: f64,
    #[serde(skip_serializing_if = "not_finite")]
    amplitude_right: f64,
    #[serde(skip_serializing_if = "not_finite")]
    energy_added_j: f64,
    #[serde(skip_serializing_if = "not_finite")]
    energy_dissipated_j: f64,
    #[serde(skip_serializing_if = "not_finite")]
    roll_rad: f64,
    #[serde(skip_serializing_if = "not_finite")]
    ay_centre_mps2: f64,
    #[serde(skip_serializing_if = "not_finite")]
    az_centre_mps2: f64,
    #[serde(skip_serializing_if = "not_finite")]
    wind_mps: f64,
    #[serde(skip_serializing_if = "not_finite")]
    ui: f64,
}

/// Writes the `/hil/state` message of `s` into `out` (cleared first).
pub fn hil_json(s: &Sample, out: &mut Vec<u8>) {
    out.clear();
    let h = &s.hil;
    // Plain numbers always serialise.
    let _ = serde_json::to_writer(
        &mut *out,
        &HilMsg {
            cycle: s.cycle,
            t_s: s.t_s,
            model_t_s: h.model_t_s,
            desired_left_m: h.desired_m[0],
            desired_right_m: h.desired_m[1],
            desired_velocity_left_m_s: h.desired_velocity_m_s[0],
            desired_velocity_right_m_s: h.desired_velocity_m_s[1],
            measured_left_m: h.measured_m[0],
            measured_right_m: h.measured_m[1],
            command_left_m: h.command_m[0],
            command_right_m: h.command_m[1],
            model_force_left_n: h.model_force_n[0],
            model_force_right_n: h.model_force_n[1],
            twin_force_left_n: h.twin_force_n[0],
            twin_force_right_n: h.twin_force_n[1],
            tracking_error_left_m: h.tracking_error_m[0],
            tracking_error_right_m: h.tracking_error_m[1],
            estimated_delay_left_s: h.estimated_delay_s[0],
            estimated_delay_right_s: h.estimated_delay_s[1],
            amplitude_left: h.amplitude[0],
            amplitude_right: h.amplitude[1],
            energy_added_j: h.energy_added_j,
            energy_dissipated_j: h.energy_dissipated_j,
            roll_rad: h.roll_rad,
            ay_centre_mps2: h.ay_centre_mps2,
            az_centre_mps2: h.az_centre_mps2,
            wind_mps: h.wind_mps,
            ui: h.ui,
        },
    );
}

#[derive(Serialize)]
struct TimingMsg {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    wake_latency_s: f64,
    #[serde(skip_serializing_if = "not_finite")]
    compute_s: f64,
    overruns: u64,
    rx_accepted: u64,
    rx_refused: u64,
    rx_lost: u64,
    tx_queue_full: u64,
    tx_errors: u64,
    rx_errors: u64,
    error_frames: u64,
    foreign_frames: u64,
    bus_state: u8,
    bus_state_name: &'static str,
    queue_full_drops: u64,
    recorder_backlog_samples: u64,
}

#[derive(Serialize)]
struct EventMsg<'a> {
    cycle: u64,
    #[serde(skip_serializing_if = "not_finite")]
    t_s: f64,
    kind: &'static str,
    kind_code: u8,
    text: &'a str,
}

/// Writes the JSON message of `SAMPLE_TOPICS[index]` for `s` into `out` (cleared first).
/// `backlog` is the number of samples still waiting in the queue. Non-finite floats are
/// left out.
pub fn sample_json(index: usize, s: &Sample, backlog: u64, out: &mut Vec<u8>) {
    out.clear();
    let r = match index {
        0 => serde_json::to_writer(
            &mut *out,
            &SetpointMsg {
                cycle: s.cycle,
                t_s: s.t_s,
                requested_left_m: s.requested_m[0],
                requested_right_m: s.requested_m[1],
                setpoint_left_m: s.setpoint_m[0],
                setpoint_right_m: s.setpoint_m[1],
                setpoint_velocity_left_m_s: s.setpoint_velocity_m_s[0],
                setpoint_velocity_right_m_s: s.setpoint_velocity_m_s[1],
                limited_left_m: s.setpoint_m[0] - s.requested_m[0],
                limited_right_m: s.setpoint_m[1] - s.requested_m[1],
            },
        ),
        1 => serde_json::to_writer(
            &mut *out,
            &MeasuredMsg {
                cycle: s.cycle,
                t_s: s.t_s,
                position_left_m: s.measured_position_m[0],
                position_right_m: s.measured_position_m[1],
                force_left_n: s.measured_force_n[0],
                force_right_n: s.measured_force_n[1],
                feedback_age_left_s: s.feedback_age_s[0],
                feedback_age_right_s: s.feedback_age_s[1],
                tracking_error_left_m: s.setpoint_m[0] - s.measured_position_m[0],
                tracking_error_right_m: s.setpoint_m[1] - s.measured_position_m[1],
            },
        ),
        2 => serde_json::to_writer(
            &mut *out,
            &PressuresMsg {
                cycle: s.cycle,
                t_s: s.t_s,
                p_ul_pa: s.pressures_pa[0],
                p_ll_pa: s.pressures_pa[1],
                p_ur_pa: s.pressures_pa[2],
                p_lr_pa: s.pressures_pa[3],
                p_g1_pa: s.pressures_pa[4],
                p_g2_pa: s.pressures_pa[5],
            },
        ),
        3 => serde_json::to_writer(
            &mut *out,
            &StateMsg {
                cycle: s.cycle,
                t_s: s.t_s,
                run_state: s.run_state,
                run_state_name: run_state_name(s.run_state),
                device_state: s.device_state,
                device_state_name: device_state_name(s.device_state),
                device_faults: s.device_faults,
                device_fault_names: FaultNames(s.device_faults),
                motion: s.motion,
                motion_name: motion_name(s.motion),
                segment: s.segment,
                freq_hz: s.freq_hz,
                segment_t_s: s.segment_t_s,
            },
        ),
        _ => serde_json::to_writer(
            &mut *out,
            &TimingMsg {
                cycle: s.cycle,
                t_s: s.t_s,
                wake_latency_s: s.wake_latency_s,
                compute_s: s.compute_s,
                overruns: s.overruns,
                rx_accepted: s.rx_accepted,
                rx_refused: s.rx_refused,
                rx_lost: s.rx_lost,
                tx_queue_full: s.tx_queue_full,
                tx_errors: s.tx_errors,
                rx_errors: s.rx_errors,
                error_frames: s.error_frames,
                foreign_frames: s.foreign_frames,
                bus_state: s.bus_state,
                bus_state_name: bus_state_name(s.bus_state),
                queue_full_drops: s.queue_full_drops,
                recorder_backlog_samples: backlog,
            },
        ),
    };
    // Serializing these plain structs into a Vec cannot fail.
    debug_assert!(r.is_ok());
}

/// Writes the `/safety/events` JSON message of `e` into `out` (cleared first).
pub fn event_json(e: &Event, out: &mut Vec<u8>) {
    out.clear();
    let r = serde_json::to_writer(
        &mut *out,
        &EventMsg {
            cycle: e.cycle,
            t_s: e.t_s,
            kind: e.kind.name(),
            kind_code: e.kind.code(),
            text: e.text.as_str(),
        },
    );
    debug_assert!(r.is_ok());
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::sample::{EventKind, HilSample};

    fn keys(json: &[u8]) -> Vec<String> {
        let v: Value = serde_json::from_slice(json).unwrap();
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    }

    fn field_names(topic: &Topic) -> Vec<String> {
        let mut k: Vec<String> = topic.fields.iter().map(|f| f.name.to_string()).collect();
        k.sort();
        k
    }

    fn check_types(topic: &Topic, json: &[u8]) {
        let v: Value = serde_json::from_slice(json).unwrap();
        for field in topic.fields {
            let Some(x) = v.get(field.name) else {
                assert_eq!(
                    field.ty,
                    FieldType::Number,
                    "{} {}",
                    topic.topic,
                    field.name
                );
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
            assert!(ok, "{} {}: {x}", topic.topic, field.name);
        }
    }

    fn full_sample() -> Sample {
        Sample {
            cycle: 7,
            t_s: 0.007,
            device_faults: DeviceFaults::ESTOP | (1 << 15),
            measured_position_m: [0.001, 0.01],
            hil: HilSample {
                model_t_s: 1.0,
                desired_m: [1e-3; 2],
                desired_velocity_m_s: [1e-2; 2],
                measured_m: [1e-3; 2],
                command_m: [1e-3; 2],
                model_force_n: [1e3; 2],
                twin_force_n: [1e3; 2],
                tracking_error_m: [1e-6; 2],
                estimated_delay_s: [0.011; 2],
                amplitude: [1.0; 2],
                energy_added_j: 0.1,
                energy_dissipated_j: 2.0,
                roll_rad: 0.01,
                ay_centre_mps2: 0.1,
                az_centre_mps2: 0.2,
                wind_mps: 30.0,
                ui: 0.3,
            },
            ..Sample::default()
        }
    }

    #[test]
    fn messages_hold_exactly_the_schema_fields() {
        let mut buf = Vec::new();
        for (i, topic) in SAMPLE_TOPICS.iter().enumerate() {
            sample_json(i, &full_sample(), 3, &mut buf);
            assert_eq!(keys(&buf), field_names(topic), "{}", topic.topic);
            check_types(topic, &buf);
        }
        hpu_json(&full_sample(), &mut buf);
        assert_eq!(keys(&buf), field_names(&HPU));
        check_types(&HPU, &buf);
        hil_json(&full_sample(), &mut buf);
        assert_eq!(keys(&buf), field_names(&HIL));
        check_types(&HIL, &buf);
        let e = Event::new(1.5, 1500, EventKind::Fault, "watchdog");
        event_json(&e, &mut buf);
        assert_eq!(keys(&buf), field_names(&EVENTS));
        check_types(&EVENTS, &buf);
    }

    /// The subset of JSON Schema that Foxglove's `parseJsonSchema` takes: an object with
    /// properties of one type each (no type lists, no `null`), array items of one type.
    #[test]
    fn schemas_are_what_foxglove_parses() {
        for topic in TOPICS.iter().chain([&HPU, &HIL]) {
            let schema = topic.json_schema();
            let order: Vec<&String> = schema["properties"].as_object().unwrap().keys().collect();
            let text = String::from_utf8(topic.json_schema_bytes()).unwrap();
            let mut last = 0;
            for field in topic.fields {
                let at = text.find(&format!("\"{}\":{{", field.name)).unwrap();
                assert!(at > last, "{}: properties in field order", topic.topic);
                last = at;
            }
            assert_eq!(order.len(), topic.fields.len());
            assert_eq!(schema["type"], "object");
            assert_eq!(schema["title"], topic.schema_name);
            let props = schema["properties"].as_object().unwrap();
            assert_eq!(props.len(), topic.fields.len(), "{}", topic.topic);
            for (name, prop) in props {
                let ty = prop["type"].as_str().unwrap_or_else(|| {
                    panic!("{} {name}: one type per field", topic.topic);
                });
                assert!(
                    ["boolean", "string", "number", "integer", "array"].contains(&ty),
                    "{} {name}: {ty}",
                    topic.topic
                );
                if ty == "array" {
                    let item = prop["items"]["type"].as_str().unwrap();
                    assert!(["string", "number", "integer", "boolean"].contains(&item));
                }
                assert!(prop["description"].as_str().is_some_and(|d| !d.is_empty()));
            }
            for required in schema["required"].as_array().unwrap() {
                let name = required.as_str().unwrap();
                let field = topic.fields.iter().find(|f| f.name == name).unwrap();
                assert_ne!(field.ty, FieldType::Number, "numbers may be left out");
            }
        }
    }

    #[test]
    fn unknown_values_are_left_out_and_names_are_given() {
        let s = Sample {
            measured_position_m: [f64::NAN, 0.25],
            measured_force_n: [f64::INFINITY, 1.0],
            run_state: 2,
            device_state: 3,
            device_faults: DeviceFaults::ESTOP | DeviceFaults::WATCHDOG | (1 << 12),
            motion: 1,
            ..Sample::default()
        };
        let mut buf = Vec::new();
        sample_json(1, &s, 0, &mut buf);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert!(v.get("position_left_m").is_none());
        assert!(v.get("tracking_error_left_m").is_none());
        assert!(v.get("force_left_n").is_none());
        assert_eq!(v["position_right_m"], 0.25);
        check_types(&MEASURED, &buf);
        sample_json(3, &s, 0, &mut buf);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["run_state_name"], "running");
        assert_eq!(v["device_state_name"], "estop");
        assert_eq!(v["motion_name"], "roll");
        assert_eq!(
            v["device_fault_names"],
            json!(["setpoint watchdog", "e-stop", "bit 12"])
        );
        assert_eq!(run_state_name(99), "unknown");
        assert_eq!(device_state_name(9), "unknown");
        assert_eq!(motion_name(2), "heave");
    }
}
