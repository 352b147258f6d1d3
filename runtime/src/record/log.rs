//! Reading a run's MCAP recording back: its metadata, one [`Row`] per control
//! cycle (the rig's topics, joined by cycle), its events, and the raw messages of
//! the program's own topics (decoded on request through their types,
//! [`RunLog::topic`]). Every message is read through the type it was written
//! from. The input of the reports.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;
use serde::de::DeserializeOwned;

use super::topics::{HpuStatus, LoopTiming, Measured, RigState, Setpoint, Topic};
use super::Event;

/// One control cycle as recorded: the rig's per-cycle topics. A message the
/// recording lacks reads as unknown (numbers `NaN`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// `/rig/setpoint`.
    pub setpoint: Setpoint,
    /// `/rig/measured`.
    pub measured: Measured,
    /// `/rig/state`.
    pub state: RigState,
    /// `/loop/timing`.
    pub timing: LoopTiming,
}

/// The message of `cycle` with nothing else known, as a reader of `T` sees a
/// message that holds only its cycle.
fn unknown_message<T: DeserializeOwned + Default>(cycle: u64) -> T {
    serde_json::from_value(serde_json::json!({ "cycle": cycle })).unwrap_or_default()
}

impl Row {
    /// The row of `cycle` with every message unknown.
    pub fn unknown(cycle: u64) -> Row {
        Row {
            setpoint: unknown_message(cycle),
            measured: unknown_message(cycle),
            state: unknown_message(cycle),
            timing: unknown_message(cycle),
        }
    }

    /// The cycle.
    pub fn cycle(&self) -> u64 {
        self.setpoint.cycle
    }

    /// The loop time (s): the setpoint's, else the measurement's.
    pub fn t_s(&self) -> f64 {
        if self.setpoint.t_s.is_finite() {
            self.setpoint.t_s
        } else {
            self.measured.t_s
        }
    }
}

/// When the feedback of `side` used in the cycle of `r` was received (loop time,
/// s): the instant its position and force belong to, give or take the bus latency.
pub fn measured_at_s(r: &Row, side: usize) -> f64 {
    r.t_s() - r.measured.feedback_age_s()[side]
}

/// A recording, read back.
#[derive(Debug, Clone, Default)]
pub struct RunLog {
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// The recorded cycles in cycle order.
    pub rows: Vec<Row>,
    /// `/hpu/status` messages, in recording order.
    pub hpu: Vec<HpuStatus>,
    /// Events in recording order.
    pub events: Vec<Event>,
    /// The messages of every other topic (a program's own), raw, by topic.
    pub other: BTreeMap<String, Vec<Vec<u8>>>,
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

#[derive(Clone, Copy)]
enum Kind {
    Setpoint,
    Measured,
    State,
    Timing,
    Hpu,
    Events,
    Other,
}

fn row(rows: &mut HashMap<u64, Row>, cycle: u64) -> &mut Row {
    rows.entry(cycle).or_insert_with(|| Row::unknown(cycle))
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
        let mut channels: HashMap<u16, (Kind, String)> = HashMap::new();
        let mut rows: HashMap<u64, Row> = HashMap::new();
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
                        Setpoint::NAME => Kind::Setpoint,
                        Measured::NAME => Kind::Measured,
                        RigState::NAME => Kind::State,
                        LoopTiming::NAME => Kind::Timing,
                        HpuStatus::NAME => Kind::Hpu,
                        Event::NAME => Kind::Events,
                        _ => Kind::Other,
                    };
                    channels.insert(c.id, (kind, c.topic.clone()));
                }
                Record::Message { header, data } => {
                    let channel = channels.get(&header.channel_id).cloned();
                    if let Err(e) = log.take(channel, &data, &mut rows) {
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
        let mut rows: Vec<Row> = rows.into_values().collect();
        rows.sort_by_key(Row::cycle);
        log.rows = rows;
        Ok(log)
    }

    fn take(
        &mut self,
        channel: Option<(Kind, String)>,
        data: &[u8],
        rows: &mut HashMap<u64, Row>,
    ) -> Result<(), serde_json::Error> {
        let Some((kind, topic)) = channel else {
            return Ok(());
        };
        match kind {
            Kind::Setpoint => {
                let m: Setpoint = serde_json::from_slice(data)?;
                row(rows, m.cycle).setpoint = m;
            }
            Kind::Measured => {
                let m: Measured = serde_json::from_slice(data)?;
                row(rows, m.cycle).measured = m;
            }
            Kind::State => {
                let m: RigState = serde_json::from_slice(data)?;
                row(rows, m.cycle).state = m;
            }
            Kind::Timing => {
                let m: LoopTiming = serde_json::from_slice(data)?;
                row(rows, m.cycle).timing = m;
            }
            Kind::Hpu => self.hpu.push(serde_json::from_slice(data)?),
            Kind::Events => self.events.push(serde_json::from_slice(data)?),
            Kind::Other => self.other.entry(topic).or_default().push(data.to_vec()),
        }
        Ok(())
    }

    /// The messages of topic `T` (a program's own), decoded through its type, in
    /// recording order; none when the recording has no such topic.
    pub fn topic<T: Topic>(&self) -> Result<Vec<T>, serde_json::Error> {
        self.other.get(T::NAME).map_or(Ok(Vec::new()), |msgs| {
            msgs.iter().map(|m| serde_json::from_slice(m)).collect()
        })
    }

    /// A metadata value, if recorded.
    pub fn meta(&self, record: &str, key: &str) -> Option<&str> {
        self.metadata
            .get(record)
            .and_then(|m| m.get(key))
            .map(String::as_str)
    }
}
