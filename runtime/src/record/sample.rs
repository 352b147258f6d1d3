//! The fixed-size, `Copy` records the real-time loop hands to the recorder: [`Sample`], [`Event`].

use std::fmt;

/// One control cycle, fixed size and `Copy`: everything the loop knows at the end of a tick.
///
/// Pairs are `[left, right]`. Quantities that are not known this cycle are `NaN`; they are
/// left out of the recorded JSON message (Foxglove shows a gap in a plot).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Cycle number since the loop started (0, 1, 2, ...).
    pub cycle: u64,
    /// Loop time since start (monotonic clock), seconds.
    pub t_s: f64,
    /// Actuator positions the test program asked for, `[left, right]`, metres.
    pub requested_m: [f64; 2],
    /// Actuator positions the safety layer let through and sent, `[left, right]`, metres.
    pub setpoint_m: [f64; 2],
    /// Velocities of the sent setpoints, `[left, right]`, metres per second.
    pub setpoint_velocity_m_s: [f64; 2],
    /// Measured actuator positions, `[left, right]`, metres (`NaN` when no feedback yet).
    pub measured_position_m: [f64; 2],
    /// Measured actuator forces, `[left, right]`, newtons (`NaN` when no feedback yet).
    pub measured_force_n: [f64; 2],
    /// Age of the feedback used this cycle, `[left, right]`, seconds (`NaN` when none).
    pub feedback_age_s: [f64; 2],
    /// HIS pressures `[p_ul, p_ll, p_ur, p_lr, p_g1, p_g2]` (the order of
    /// `hisrig_model::his::Pressures`), pascals absolute (`NaN` when unknown).
    pub pressures_pa: [f64; 6],
    /// Controller run state (`hisrig_drivers::device::ControllerState` as a number).
    pub run_state: u8,
    /// Device state reported by the device (`hisrig_drivers::device::DeviceState`).
    pub device_state: u8,
    /// Device fault bits (`hisrig_drivers::device::DeviceFaults`).
    pub device_faults: u16,
    /// Motion of the present segment: 0 none, 1 roll, 2 heave.
    pub motion: u8,
    /// Index of the test program's present segment.
    pub segment: u32,
    /// Excitation frequency of the present segment, hertz (0 when none).
    pub freq_hz: f64,
    /// Time into the present segment of the test program, seconds (`NaN` when none).
    pub segment_t_s: f64,
    /// How late the loop woke up against its deadline this cycle, seconds.
    pub wake_latency_s: f64,
    /// Time the loop spent computing this cycle, seconds.
    pub compute_s: f64,
    /// Deadline overruns so far.
    pub overruns: u64,
    /// CAN frames accepted so far.
    pub rx_accepted: u64,
    /// CAN frames refused so far (CRC, alive counter, range).
    pub rx_refused: u64,
    /// CAN frames lost so far (gaps in the alive counter).
    pub rx_lost: u64,
    /// Sends refused because the transmit queue was full, so far.
    pub tx_queue_full: u64,
    /// Sends that failed otherwise, so far.
    pub tx_errors: u64,
    /// Receives that failed, so far.
    pub rx_errors: u64,
    /// Error frames the bus controller reported, so far.
    pub error_frames: u64,
    /// Frames outside the protocol, so far.
    pub foreign_frames: u64,
    /// Bus state (`hisrig_drivers::device::BusState` as a number).
    pub bus_state: u8,
    /// HPU supply pressure, pascals (`NaN` without an HPU or before its first status).
    pub hpu_supply_pressure_pa: f64,
    /// HPU return pressure, pascals (`NaN` as above).
    pub hpu_return_pressure_pa: f64,
    /// HPU oil temperature, degrees Celsius (`NaN` as above).
    pub hpu_oil_temperature_c: f64,
    /// Age of the HPU status used this cycle, seconds (`NaN` as above).
    pub hpu_status_age_s: f64,
    /// HPU alarm bits (`hisrig_drivers::hpu::registers`).
    pub hpu_alarms: u16,
    /// HPU interlock bits.
    pub hpu_interlock: u16,
    /// HPU pump state code.
    pub hpu_pump: u8,
    /// HPU polls that failed so far.
    pub hpu_polls_failed: u32,
    /// Samples the recorder queue refused so far (the loop's copy of
    /// [`RecorderProducer::dropped`](super::RecorderProducer::dropped)).
    pub queue_full_drops: u64,
    /// The hardware-in-the-loop co-simulation's cycle (`/hil/state`; `NaN` outside
    /// a HIL run).
    pub hil: HilSample,
}

/// What a hardware-in-the-loop cycle adds to its [`Sample`]: the model's side of the
/// loop, in the model's units and the HIS sign convention (compression positive),
/// and the compensator's and quality indicators' state. Pairs are `[left, right]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HilSample {
    /// Simulated time of the vehicle model at the end of this cycle's step, s
    /// (`NaN` before the scenario starts and after it ends).
    pub model_t_s: f64,
    /// Strokes the model wants the prototype to have now (its previous step's
    /// result), m.
    pub desired_m: [f64; 2],
    /// Rates of the desired strokes, m/s.
    pub desired_velocity_m_s: [f64; 2],
    /// Measured strokes in model units, m (rig positions through the mapping).
    pub measured_m: [f64; 2],
    /// The compensated commands in model units, m (before the mapping to the rig).
    pub command_m: [f64; 2],
    /// Forces handed to the model for the physical wheelset (the measured force
    /// through the mapping, split with the twin's above `hil.force_split_hz`), N.
    pub model_force_n: [f64; 2],
    /// Forces of the numerical twin of the prototype (the HIS model on the model's
    /// own strokes), N.
    pub twin_force_n: [f64; 2],
    /// desired - measured, m.
    pub tracking_error_m: [f64; 2],
    /// The compensators' delay estimates, s.
    pub estimated_delay_s: [f64; 2],
    /// The compensators' amplitude factors (1: no amplitude error).
    pub amplitude: [f64; 2],
    /// Energy the loop has added to the model so far (both sides), J.
    pub energy_added_j: f64,
    /// Energy the prototype has dissipated so far (both sides), J.
    pub energy_dissipated_j: f64,
    /// Car body roll angle, rad (left side up).
    pub roll_rad: f64,
    /// Lateral specific force at the floor's centre, m/s^2 (ride).
    pub ay_centre_mps2: f64,
    /// Vertical acceleration at the floor's centre, m/s^2 (ride).
    pub az_centre_mps2: f64,
    /// Wind speed the car body sees, m/s (crosswind).
    pub wind_mps: f64,
    /// Unloading index of the front bogie, larger side (crosswind).
    pub ui: f64,
}

impl HilSample {
    /// Everything unknown.
    pub const UNKNOWN: HilSample = HilSample {
        model_t_s: f64::NAN,
        desired_m: [f64::NAN; 2],
        desired_velocity_m_s: [f64::NAN; 2],
        measured_m: [f64::NAN; 2],
        command_m: [f64::NAN; 2],
        model_force_n: [f64::NAN; 2],
        twin_force_n: [f64::NAN; 2],
        tracking_error_m: [f64::NAN; 2],
        estimated_delay_s: [f64::NAN; 2],
        amplitude: [f64::NAN; 2],
        energy_added_j: f64::NAN,
        energy_dissipated_j: f64::NAN,
        roll_rad: f64::NAN,
        ay_centre_mps2: f64::NAN,
        az_centre_mps2: f64::NAN,
        wind_mps: f64::NAN,
        ui: f64::NAN,
    };
}

impl Default for HilSample {
    fn default() -> Self {
        HilSample::UNKNOWN
    }
}

impl Sample {
    /// A sample of `cycle` at loop time `t_s` (s) with every measured quantity unknown
    /// (`NaN`: feedback, feedback ages, pressures) and everything else zero: what the loop
    /// fills in before it knows more.
    pub fn unknown(cycle: u64, t_s: f64) -> Self {
        Sample {
            cycle,
            t_s,
            measured_position_m: [f64::NAN; 2],
            measured_force_n: [f64::NAN; 2],
            feedback_age_s: [f64::NAN; 2],
            pressures_pa: [f64::NAN; 6],
            segment_t_s: f64::NAN,
            hpu_supply_pressure_pa: f64::NAN,
            hpu_return_pressure_pa: f64::NAN,
            hpu_oil_temperature_c: f64::NAN,
            hpu_status_age_s: f64::NAN,
            ..Sample::default()
        }
    }
}

/// What an [`Event`] reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum EventKind {
    /// Something worth noting, nothing wrong.
    #[default]
    Info = 0,
    /// The run state or the device state changed.
    StateChange = 1,
    /// A safety limit clipped or refused what the program asked.
    LimitApplied = 2,
    /// Something unexpected that the run survives.
    Warning = 3,
    /// A fault was detected (device fault bit, watchdog, lost feedback, ...).
    Fault = 4,
    /// A safe stop started.
    SafeStop = 5,
}

impl EventKind {
    /// Every kind, in code order.
    pub const ALL: [EventKind; 6] = [
        EventKind::Info,
        EventKind::StateChange,
        EventKind::LimitApplied,
        EventKind::Warning,
        EventKind::Fault,
        EventKind::SafeStop,
    ];

    /// The name recorded in `/safety/events` (`kind`).
    pub fn name(self) -> &'static str {
        match self {
            EventKind::Info => "info",
            EventKind::StateChange => "state_change",
            EventKind::LimitApplied => "limit_applied",
            EventKind::Warning => "warning",
            EventKind::Fault => "fault",
            EventKind::SafeStop => "safe_stop",
        }
    }

    /// The number recorded in `/safety/events` (`kind_code`).
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// Capacity of a [`FixedText`], bytes.
pub const FIXED_TEXT_CAPACITY: usize = 120;

/// A short UTF-8 text stored inline (no heap): at most [`FIXED_TEXT_CAPACITY`] bytes, longer
/// text is cut at a character boundary. Implements [`fmt::Write`], so `write!` fills it
/// without allocating.
#[derive(Clone, Copy)]
pub struct FixedText {
    bytes: [u8; FIXED_TEXT_CAPACITY],
    len: u8,
}

impl FixedText {
    /// An empty text.
    pub const fn new() -> Self {
        FixedText {
            bytes: [0; FIXED_TEXT_CAPACITY],
            len: 0,
        }
    }

    /// `text`, cut to the capacity at a character boundary.
    pub fn from_str_truncated(text: &str) -> Self {
        let mut t = FixedText::new();
        t.push_str_truncated(text);
        t
    }

    /// Appends as much of `text` as fits (whole characters only); returns false when cut.
    pub fn push_str_truncated(&mut self, text: &str) -> bool {
        let len = self.len as usize;
        let room = FIXED_TEXT_CAPACITY - len;
        let mut take = text.len().min(room);
        while !text.is_char_boundary(take) {
            take -= 1;
        }
        self.bytes[len..len + take].copy_from_slice(&text.as_bytes()[..take]);
        self.len = (len + take) as u8;
        take == text.len()
    }

    /// The text.
    pub fn as_str(&self) -> &str {
        // Only whole characters of `&str`s are ever copied in.
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }

    /// Length, bytes.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// True when empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

impl Default for FixedText {
    fn default() -> Self {
        FixedText::new()
    }
}

impl fmt::Write for FixedText {
    /// Never fails: text past the capacity is dropped.
    fn write_str(&mut self, s: &str) -> fmt::Result {
        self.push_str_truncated(s);
        Ok(())
    }
}

impl fmt::Debug for FixedText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

impl fmt::Display for FixedText {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq for FixedText {
    fn eq(&self, other: &Self) -> bool {
        self.as_str() == other.as_str()
    }
}

impl Eq for FixedText {}

/// A safety or run event (rare). Fixed size and `Copy`, so the loop can push it without
/// allocating: build it with [`Event::new`] or fill [`Event::text`] with `write!`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Event {
    /// Loop time of the event, seconds (same clock as [`Sample::t_s`]).
    pub t_s: f64,
    /// Cycle the event happened in.
    pub cycle: u64,
    /// What happened.
    pub kind: EventKind,
    /// Human-readable description.
    pub text: FixedText,
}

impl Event {
    /// An event with `text` cut to [`FIXED_TEXT_CAPACITY`] bytes.
    pub fn new(t_s: f64, cycle: u64, kind: EventKind, text: &str) -> Self {
        Event {
            t_s,
            cycle,
            kind,
            text: FixedText::from_str_truncated(text),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fmt::Write as _;

    #[test]
    fn fixed_text_cuts_at_a_character_boundary() {
        let long = "é".repeat(100); // 200 bytes
        let t = FixedText::from_str_truncated(&long);
        assert_eq!(t.len(), 120);
        assert_eq!(t.as_str(), "é".repeat(60));
        let mut t = FixedText::from_str_truncated(&"a".repeat(119));
        assert!(!t.push_str_truncated("é"));
        assert_eq!(t.len(), 119);
    }

    #[test]
    fn fixed_text_formats_without_allocating_api() {
        let mut t = FixedText::new();
        let side = "left";
        write!(t, "limit {:.3} m on {side}", 0.0125).unwrap();
        assert_eq!(t.as_str(), "limit 0.013 m on left");
        assert_eq!(format!("{t:?}"), "\"limit 0.013 m on left\"");
    }

    #[test]
    fn unknown_sample_has_nan_measurements_only() {
        let s = Sample::unknown(5, 0.005);
        assert_eq!((s.cycle, s.t_s), (5, 0.005));
        assert!(s.measured_position_m.iter().all(|x| x.is_nan()));
        assert!(s.pressures_pa.iter().all(|x| x.is_nan()));
        assert_eq!(s.setpoint_m, [0.0; 2]);
    }

    #[test]
    fn event_kind_codes_follow_all() {
        for (i, k) in EventKind::ALL.iter().enumerate() {
            assert_eq!(k.code() as usize, i);
        }
    }
}
