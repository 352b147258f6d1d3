//! Reading a run's MCAP recording back into one row per control cycle, its events
//! and its metadata: the input of the reports.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use serde::Deserialize;

use crate::record::{topics, Sample};

/// When the feedback of `side` used in cycle `s` was received (loop time, s): the
/// instant its position and force belong to, give or take the bus latency.
pub fn measured_at_s(s: &Sample, side: usize) -> f64 {
    s.t_s - s.feedback_age_s[side]
}

/// One `/safety/events` message.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct EventRow {
    /// Cycle of the event.
    pub cycle: u64,
    /// Loop time (s).
    #[serde(default = "nan")]
    pub t_s: f64,
    /// Kind name (`state_change`, `fault`, ...).
    pub kind: String,
    /// What happened.
    pub text: String,
}

/// A recording, read back.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The recorded cycles, joined back into the loop's samples, in cycle order
    /// (quantities a recording does not hold, such as the pressures, are `NaN`).
    pub rows: Vec<Sample>,
    /// Events in recording order.
    pub events: Vec<EventRow>,
    /// Set when the file ends early or is damaged: what was wrong (everything before it
    /// was read).
    pub damaged: Option<String>,
}

/// Why a recording cannot be read at all.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// Not an MCAP file, or not one hisrig wrote.
    #[error("{path} is not a hisrig recording: {reason}")]
    NotARecording {
        /// The file.
        path: String,
        /// What is missing.
        reason: String,
    },
}

fn nan() -> f64 {
    f64::NAN
}

#[derive(Deserialize)]
struct SetpointMsg {
    cycle: u64,
    #[serde(default = "nan")]
    t_s: f64,
    #[serde(default = "nan")]
    requested_left_m: f64,
    #[serde(default = "nan")]
    requested_right_m: f64,
    #[serde(default = "nan")]
    setpoint_left_m: f64,
    #[serde(default = "nan")]
    setpoint_right_m: f64,
    #[serde(default = "nan")]
    setpoint_velocity_left_m_s: f64,
    #[serde(default = "nan")]
    setpoint_velocity_right_m_s: f64,
}

#[derive(Deserialize)]
struct MeasuredMsg {
    cycle: u64,
    #[serde(default = "nan")]
    position_left_m: f64,
    #[serde(default = "nan")]
    position_right_m: f64,
    #[serde(default = "nan")]
    force_left_n: f64,
    #[serde(default = "nan")]
    force_right_n: f64,
    #[serde(default = "nan")]
    feedback_age_left_s: f64,
    #[serde(default = "nan")]
    feedback_age_right_s: f64,
}

#[derive(Deserialize)]
struct StateMsg {
    cycle: u64,
    #[serde(default)]
    run_state: u8,
    #[serde(default)]
    motion: u8,
    #[serde(default)]
    segment: u32,
    #[serde(default = "nan")]
    freq_hz: f64,
    #[serde(default = "nan")]
    segment_t_s: f64,
}

#[derive(Deserialize)]
struct TimingMsg {
    cycle: u64,
    #[serde(default = "nan")]
    wake_latency_s: f64,
    #[serde(default = "nan")]
    compute_s: f64,
    #[serde(default)]
    overruns: u64,
    #[serde(default)]
    rx_accepted: u64,
    #[serde(default)]
    rx_refused: u64,
    #[serde(default)]
    rx_lost: u64,
    #[serde(default)]
    tx_queue_full: u64,
    #[serde(default)]
    queue_full_drops: u64,
}

#[derive(Deserialize)]
struct HilMsg {
    cycle: u64,
    #[serde(default = "nan")]
    model_t_s: f64,
    #[serde(default = "nan")]
    desired_left_m: f64,
    #[serde(default = "nan")]
    desired_right_m: f64,
    #[serde(default = "nan")]
    desired_velocity_left_m_s: f64,
    #[serde(default = "nan")]
    desired_velocity_right_m_s: f64,
    #[serde(default = "nan")]
    measured_left_m: f64,
    #[serde(default = "nan")]
    measured_right_m: f64,
    #[serde(default = "nan")]
    command_left_m: f64,
    #[serde(default = "nan")]
    command_right_m: f64,
    #[serde(default = "nan")]
    model_force_left_n: f64,
    #[serde(default = "nan")]
    model_force_right_n: f64,
    #[serde(default = "nan")]
    twin_force_left_n: f64,
    #[serde(default = "nan")]
    twin_force_right_n: f64,
    #[serde(default = "nan")]
    tracking_error_left_m: f64,
    #[serde(default = "nan")]
    tracking_error_right_m: f64,
    #[serde(default = "nan")]
    estimated_delay_left_s: f64,
    #[serde(default = "nan")]
    estimated_delay_right_s: f64,
    #[serde(default = "nan")]
    amplitude_left: f64,
    #[serde(default = "nan")]
    amplitude_right: f64,
    #[serde(default = "nan")]
    energy_added_j: f64,
    #[serde(default = "nan")]
    energy_dissipated_j: f64,
    #[serde(default = "nan")]
    roll_rad: f64,
    #[serde(default = "nan")]
    ay_centre_mps2: f64,
    #[serde(default = "nan")]
    az_centre_mps2: f64,
    #[serde(default = "nan")]
    wind_mps: f64,
    #[serde(default = "nan")]
    ui: f64,
}

#[derive(Clone, Copy)]
enum Kind {
    Setpoint,
    Measured,
    State,
    Timing,
    Events,
    Hil,
    Other,
}

/// The row of `cycle`, created with every value unknown on its first message.
fn row(rows: &mut HashMap<u64, Sample>, cycle: u64) -> &mut Sample {
    rows.entry(cycle)
        .or_insert_with(|| Sample::unknown(cycle, f64::NAN))
}

impl RunLog {
    /// Reads `path`. A file cut short (a killed run) is read up to the damage, which
    /// is reported in [`RunLog::damaged`]; only a file that is not a recording at all
    /// is an error.
    pub fn read(path: &Path) -> Result<RunLog, LogError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| LogError::Io {
            path: name.clone(),
            source,
        })?;
        let not_rec = |reason: String| LogError::NotARecording {
            path: name.clone(),
            reason,
        };
        let records = ChunkFlattener::new_with_options(&bytes, Options::IgnoreEndMagic.into())
            .map_err(|e| not_rec(e.to_string()))?;
        let mut log = RunLog::default();
        let mut channels: HashMap<u16, Kind> = HashMap::new();
        let mut rows: HashMap<u64, Sample> = HashMap::new();
        let mut saw_header = false;
        for (i, record) in records.enumerate() {
            let record = match record {
                Ok(r) => r,
                Err(e) if i == 0 => return Err(not_rec(e.to_string())),
                Err(e) => {
                    log.damaged = Some(e.to_string());
                    break;
                }
            };
            match record {
                Record::Header(_) => saw_header = true,
                Record::Metadata(m) => {
                    log.metadata.insert(m.name, m.metadata);
                }
                Record::Channel(c) => {
                    let kind = match c.topic.as_str() {
                        t if t == topics::SETPOINT.topic => Kind::Setpoint,
                        t if t == topics::MEASURED.topic => Kind::Measured,
                        t if t == topics::STATE.topic => Kind::State,
                        t if t == topics::TIMING.topic => Kind::Timing,
                        t if t == topics::EVENTS.topic => Kind::Events,
                        t if t == topics::HIL.topic => Kind::Hil,
                        _ => Kind::Other,
                    };
                    channels.insert(c.id, kind);
                }
                Record::Message { header, data } => {
                    let kind = channels.get(&header.channel_id).copied();
                    if let Err(e) = log.take(kind, &data, &mut rows) {
                        log.damaged = Some(format!(
                            "message at {} ns does not match its schema: {e}",
                            header.log_time
                        ));
                        break;
                    }
                }
                _ => {}
            }
        }
        if !saw_header {
            return Err(not_rec("no MCAP header".into()));
        }
        if channels.is_empty() {
            return Err(not_rec("no channels (not written by hisrig sweep?)".into()));
        }
        let mut rows: Vec<Sample> = rows.into_values().collect();
        rows.sort_by_key(|r| r.cycle);
        log.rows = rows;
        Ok(log)
    }

    fn take(
        &mut self,
        kind: Option<Kind>,
        data: &[u8],
        rows: &mut HashMap<u64, Sample>,
    ) -> Result<(), serde_json::Error> {
        match kind {
            Some(Kind::Setpoint) => {
                let m: SetpointMsg = serde_json::from_slice(data)?;
                let r = row(rows, m.cycle);
                r.t_s = m.t_s;
                r.requested_m = [m.requested_left_m, m.requested_right_m];
                r.setpoint_m = [m.setpoint_left_m, m.setpoint_right_m];
                r.setpoint_velocity_m_s =
                    [m.setpoint_velocity_left_m_s, m.setpoint_velocity_right_m_s];
            }
            Some(Kind::Measured) => {
                let m: MeasuredMsg = serde_json::from_slice(data)?;
                let r = row(rows, m.cycle);
                r.measured_position_m = [m.position_left_m, m.position_right_m];
                r.measured_force_n = [m.force_left_n, m.force_right_n];
                r.feedback_age_s = [m.feedback_age_left_s, m.feedback_age_right_s];
            }
            Some(Kind::State) => {
                let m: StateMsg = serde_json::from_slice(data)?;
                let r = row(rows, m.cycle);
                r.run_state = m.run_state;
                r.motion = m.motion;
                r.segment = m.segment;
                r.freq_hz = m.freq_hz;
                r.segment_t_s = m.segment_t_s;
            }
            Some(Kind::Timing) => {
                let m: TimingMsg = serde_json::from_slice(data)?;
                let r = row(rows, m.cycle);
                r.wake_latency_s = m.wake_latency_s;
                r.compute_s = m.compute_s;
                r.overruns = m.overruns;
                r.rx_accepted = m.rx_accepted;
                r.rx_refused = m.rx_refused;
                r.rx_lost = m.rx_lost;
                r.tx_queue_full = m.tx_queue_full;
                r.queue_full_drops = m.queue_full_drops;
            }
            Some(Kind::Events) => self.events.push(serde_json::from_slice(data)?),
            Some(Kind::Hil) => {
                let m: HilMsg = serde_json::from_slice(data)?;
                let h = &mut row(rows, m.cycle).hil;
                h.model_t_s = m.model_t_s;
                h.desired_m = [m.desired_left_m, m.desired_right_m];
                h.desired_velocity_m_s =
                    [m.desired_velocity_left_m_s, m.desired_velocity_right_m_s];
                h.measured_m = [m.measured_left_m, m.measured_right_m];
                h.command_m = [m.command_left_m, m.command_right_m];
                h.model_force_n = [m.model_force_left_n, m.model_force_right_n];
                h.twin_force_n = [m.twin_force_left_n, m.twin_force_right_n];
                h.tracking_error_m = [m.tracking_error_left_m, m.tracking_error_right_m];
                h.estimated_delay_s = [m.estimated_delay_left_s, m.estimated_delay_right_s];
                h.amplitude = [m.amplitude_left, m.amplitude_right];
                h.energy_added_j = m.energy_added_j;
                h.energy_dissipated_j = m.energy_dissipated_j;
                h.roll_rad = m.roll_rad;
                h.ay_centre_mps2 = m.ay_centre_mps2;
                h.az_centre_mps2 = m.az_centre_mps2;
                h.wind_mps = m.wind_mps;
                h.ui = m.ui;
            }
            Some(Kind::Other) | None => {}
        }
        Ok(())
    }

    /// A metadata value, if recorded.
    pub fn meta(&self, record: &str, key: &str) -> Option<&str> {
        self.metadata
            .get(record)
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }
}
