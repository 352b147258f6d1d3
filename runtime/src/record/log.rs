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
/// s): when the loop read it, which trails the instant its position and force
/// belong to by the bus latency and by however long the loop took to read it (a
/// stall of the loop, the phase between the device's and the loop's periods). The
/// analysis uses [`measurement_times`].
pub fn measured_at_s(r: &Row, side: usize) -> f64 {
    r.t_s() - r.measured.feedback_age_s()[side]
}

/// Where the measurement times of one side come from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum TimeSource {
    /// The device's own sample times (`sample_age_*_s`: CANopen's SYNC).
    DeviceTimestamp,
    /// The device's frame numbers and its fixed period, measured on the loop's
    /// clock (s) from the frames received soonest after they were sent.
    FrameNumbers {
        /// The device's feedback period as fitted (s).
        period_s: f64,
    },
    /// When the loop received the feedback (an older recording, or a device that
    /// neither numbers nor dates it).
    #[default]
    ReceiveTime,
}

/// The instant each row's feedback was measured on the device, per side.
#[derive(Debug, Clone, PartialEq)]
pub struct MeasurementTimes {
    /// `[left, right]` per row (loop time, s; NaN where a row has no feedback).
    pub t_s: Vec<[f64; 2]>,
    /// How each side's times were found.
    pub source: [TimeSource; 2],
}

/// When each row's feedback was measured on the device (loop time, s), per side:
/// the device's own timestamp where it gives one; else its frame number on the
/// sample clock fitted to the numbers and the receive times
/// (`hisrig_model::sample_clock`: the device's fixed period, anchored by the
/// frames that arrived soonest); else the receive time ([`measured_at_s`]). A
/// stall of the loop delays when frames are read, not these times.
pub fn measurement_times(rows: &[Row]) -> MeasurementTimes {
    let mut t_s: Vec<[f64; 2]> = rows
        .iter()
        .map(|r| [measured_at_s(r, 0), measured_at_s(r, 1)])
        .collect();
    let mut source = [TimeSource::ReceiveTime; 2];
    for side in 0..2 {
        if rows
            .iter()
            .any(|r| r.measured.sample_age_s()[side].is_finite())
        {
            for (t, r) in t_s.iter_mut().zip(rows) {
                let age = r.measured.sample_age_s()[side];
                if age.is_finite() {
                    t[side] = r.t_s() - age;
                }
            }
            source[side] = TimeSource::DeviceTimestamp;
            continue;
        }
        // One point per frame: the first row that used it (read soonest).
        let (mut seq, mut received) = (Vec::new(), Vec::new());
        let mut last = f64::NEG_INFINITY;
        for r in rows {
            let (k, rx) = (r.measured.feedback_seq()[side], measured_at_s(r, side));
            if k.is_finite() && rx.is_finite() && k > last {
                seq.push(k);
                received.push(rx);
                last = k;
            }
        }
        let Ok(Some(clock)) = hisrig_model::sample_clock::fit(&seq, &received) else {
            continue;
        };
        for (t, r) in t_s.iter_mut().zip(rows) {
            let k = r.measured.feedback_seq()[side];
            if k.is_finite() && t[side].is_finite() {
                t[side] = clock.time_s(k);
            }
        }
        source[side] = TimeSource::FrameNumbers {
            period_s: clock.period_s,
        };
    }
    MeasurementTimes { t_s, source }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows of a loop at 1 kHz reading a device that samples frame k at k ms, just
    /// before the loop's tick reads it; the loop stalls at cycle 50, waking 4.5 ms
    /// late (reading frame 55 half a millisecond after its sample), and skips the
    /// deadlines it missed, as the real loop does.
    fn rows(seq: bool, sampled: bool) -> Vec<Row> {
        let mut out = Vec::new();
        for cycle in 0..100u64 {
            let t = match cycle {
                0..50 => (cycle + 1) as f64 * 1e-3,
                50 => 55.5e-3,
                _ => (cycle + 6) as f64 * 1e-3,
            };
            // The latest frame sampled by t.
            let k = (t * 1e3 + 1e-9).floor();
            let mut m = Measured::new(cycle, t, [k * 1e-6; 2], [0.0; 2], [0.0; 2], [0.0; 2]);
            if seq {
                m = m.with_feedback_seq([k; 2]);
            }
            if sampled {
                m = m.with_sample_age_s([t - k * 1e-3; 2]);
            }
            let mut r = Row::unknown(cycle);
            r.measured = m;
            out.push(r);
        }
        out
    }

    #[test]
    fn measurement_times_come_from_the_device_where_it_says() {
        let times = measurement_times(&rows(true, false));
        for source in times.source {
            assert!(
                matches!(source, TimeSource::FrameNumbers { period_s } if (period_s - 1e-3).abs() < 1e-12),
                "{source:?}"
            );
        }
        let r = rows(true, false);
        for (row, t) in r.iter().zip(&times.t_s) {
            let k = row.measured.feedback_seq()[0];
            assert!((t[0] - k * 1e-3).abs() < 1e-9, "{} {}", row.cycle(), t[0]);
        }
        // The stalled tick's frame, read late, is dated by its number.
        assert_eq!(r[50].measured.feedback_seq()[0], 55.0);
        assert!((measured_at_s(&r[50], 0) - times.t_s[50][0] - 0.5e-3).abs() < 1e-9);

        let times = measurement_times(&rows(true, true));
        assert_eq!(times.source, [TimeSource::DeviceTimestamp; 2]);
        assert!((times.t_s[50][1] - r[50].measured.feedback_seq()[1] * 1e-3).abs() < 1e-9);

        let plain = rows(false, false);
        let times = measurement_times(&plain);
        assert_eq!(times.source, [TimeSource::ReceiveTime; 2]);
        assert_eq!(times.t_s[50][0], measured_at_s(&plain[50], 0));
    }
}
