//! The recorder thread's side: an MCAP writer that turns samples and events into JSON
//! messages, closes a chunk and flushes the file every chunk interval, and writes the
//! summary at the end.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};

use serde::Serialize;

use super::event::Event;
use super::sample::{ProgramTopics, Sample};
use super::topics::{self, TopicInfo};
use super::RecordError;

/// The per-cycle topics every run records, before the events' channel.
const CYCLE_TOPICS: usize = 5;

/// Where the MCAP `library` header field names us.
const LIBRARY: &str = concat!("hisrig/", env!("CARGO_PKG_VERSION"));

/// The topics of a recording, in channel order, with their schemas.
pub(crate) struct Topics {
    /// The rig's per-cycle topics, then the events.
    pub(crate) core: Vec<TopicInfo>,
    /// `/hpu/status`, when the run watches an HPU.
    pub(crate) hpu: Option<TopicInfo>,
    /// The program's own.
    pub(crate) program: Vec<TopicInfo>,
}

impl Topics {
    /// The topics of a program with topics `X`, with or without the HPU's.
    pub(crate) fn of<X: ProgramTopics>(hpu: bool) -> Topics {
        Topics {
            core: topics::core(),
            hpu: hpu.then(topics::hpu),
            program: X::topics(),
        }
    }

    /// Every topic's name, in channel order.
    pub(crate) fn names(&self) -> Vec<&'static str> {
        self.core
            .iter()
            .chain(&self.hpu)
            .chain(&self.program)
            .map(|t| t.name)
            .collect()
    }
}

/// An open recording of a program with topics `X`.
pub(crate) struct McapSink<X> {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    sample_channels: [u16; CYCLE_TOPICS],
    /// `/hpu/status`, when the run watches an HPU.
    hpu_channel: Option<u16>,
    /// The program's own topics.
    program_channels: Vec<u16>,
    event_channel: u16,
    _program: std::marker::PhantomData<X>,
    buf: Vec<u8>,
    run_start_unix_ns: u64,
    chunk_interval_s: f64,
    /// Loop time of the last chunk close (None before the first sample).
    last_close_t_s: Option<f64>,
    /// Loop time of the last sample written.
    last_t_s: Option<f64>,
    /// Wall time of the last chunk close.
    last_close_wall: Instant,
    /// Messages written since the last chunk close.
    dirty: bool,
    pub(crate) samples_written: u64,
    pub(crate) events_written: u64,
    pub(crate) first_cycle: Option<u64>,
    pub(crate) last_cycle: Option<u64>,
    /// Places where a cycle number did not follow the one before.
    pub(crate) cycle_gaps: u64,
    /// Cycles missing at those places (forward jumps only).
    pub(crate) missing_cycles: u64,
}

impl<X: ProgramTopics> McapSink<X> {
    /// Creates the file, writes the header, the caller's metadata and the channels, and
    /// flushes, so even a recording killed right away has them.
    pub(crate) fn create(
        path: &Path,
        run_start_unix_ns: u64,
        chunk_interval_s: f64,
        metadata: &[(String, BTreeMap<String, String>)],
        start_metadata: BTreeMap<String, String>,
        topics: &Topics,
    ) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| RecordError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let opts = WriteOptions::new()
            .profile("")
            .library(LIBRARY)
            .compression(Some(Compression::Zstd))
            // zstd level 1: on these float-heavy JSON messages levels 3 and 9 made files no
            // smaller (12.7 MB per minute at 1 kHz) and the writer 1.5-2.6 times slower.
            .compression_level(1)
            // No compression worker threads: the recorder stays one thread, next to the
            // real-time loop on a two-core machine.
            .compression_threads(0)
            // Chunks are closed by time (chunk_interval_s); this is only a ceiling.
            .chunk_size(Some(16 * 1024 * 1024))
            // Chunks are built in memory and written whole: the file never holds a
            // half-written chunk, so a killed recording ends on a record boundary.
            .disable_seeking(true);
        let mut writer = opts
            .create(BufWriter::with_capacity(256 * 1024, file))
            .map_err(mcap_err)?;
        for (name, map) in metadata {
            writer
                .write_metadata(&Metadata {
                    name: name.clone(),
                    metadata: map.clone(),
                })
                .map_err(mcap_err)?;
        }
        writer
            .write_metadata(&Metadata {
                name: "recording_start".into(),
                metadata: start_metadata,
            })
            .map_err(mcap_err)?;
        let mut channel = |topic: &TopicInfo| -> Result<u16, RecordError> {
            let schema_id = writer
                .add_schema(topic.schema_name, "jsonschema", &topic.schema)
                .map_err(mcap_err)?;
            let mut meta = BTreeMap::new();
            meta.insert("description".to_string(), topic.description.to_string());
            writer
                .add_channel(schema_id, topic.name, "json", &meta)
                .map_err(mcap_err)
        };
        let mut sample_channels = [0u16; CYCLE_TOPICS];
        for (id, topic) in sample_channels.iter_mut().zip(topics.core.iter()) {
            *id = channel(topic)?;
        }
        let event_channel = channel(&topics.core[CYCLE_TOPICS])?;
        let hpu_channel = match &topics.hpu {
            Some(t) => Some(channel(t)?),
            None => None,
        };
        let mut program_channels = Vec::new();
        for topic in &topics.program {
            program_channels.push(channel(topic)?);
        }
        writer.flush().map_err(mcap_err)?;
        Ok(McapSink {
            path: path.to_path_buf(),
            writer,
            sample_channels,
            hpu_channel,
            program_channels,
            event_channel,
            _program: std::marker::PhantomData,
            buf: Vec::with_capacity(1024),
            run_start_unix_ns,
            chunk_interval_s,
            last_close_t_s: None,
            last_t_s: None,
            last_close_wall: Instant::now(),
            dirty: false,
            samples_written: 0,
            events_written: 0,
            first_cycle: None,
            last_cycle: None,
            cycle_gaps: 0,
            missing_cycles: 0,
        })
    }

    fn mcap_err(&self, source: mcap::McapError) -> RecordError {
        RecordError::Mcap {
            path: self.path.clone(),
            source,
        }
    }

    /// Writes the message in `buf` to `channel_id`.
    fn write_buf(
        &mut self,
        channel_id: u16,
        sequence: u32,
        log_time: u64,
    ) -> Result<(), RecordError> {
        let header = MessageHeader {
            channel_id,
            sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| self.mcap_err(e))
    }

    /// Log time of loop time `t_s`: ns since the Unix epoch (the run start plus `t_s`).
    fn log_time_ns(&self, t_s: f64) -> u64 {
        let offset_ns = if t_s.is_finite() && t_s > 0.0 {
            (t_s * 1e9).round() as u64
        } else {
            0
        };
        self.run_start_unix_ns.saturating_add(offset_ns)
    }

    /// Serialises `msg` into the message buffer.
    fn encode(&mut self, msg: &impl Serialize) {
        self.buf.clear();
        // Plain structs of numbers and fixed texts into a Vec: cannot fail.
        let r = serde_json::to_writer(&mut self.buf, msg);
        debug_assert!(r.is_ok());
    }

    /// Writes the messages of `s`; `backlog` is what still waits in the queue.
    pub(crate) fn write_sample(&mut self, s: &Sample<X>, backlog: u64) -> Result<(), RecordError> {
        let cycle = s.cycle();
        let t_s = s.t_s();
        let log_time = self.log_time_ns(t_s);
        // MCAP sequences are 32 bits: wraps after 49 days at 1 kHz.
        let sequence = cycle as u32;
        let mut timing = s.timing;
        timing.recorder_backlog_samples = backlog;
        let ch = self.sample_channels;
        self.encode(&s.setpoint);
        self.write_buf(ch[0], sequence, log_time)?;
        self.encode(&s.measured);
        self.write_buf(ch[1], sequence, log_time)?;
        self.encode(&s.pressures);
        self.write_buf(ch[2], sequence, log_time)?;
        self.encode(&s.state);
        self.write_buf(ch[3], sequence, log_time)?;
        self.encode(&timing);
        self.write_buf(ch[4], sequence, log_time)?;
        // The HPU's status from its first reading on.
        if let (Some(channel_id), Some(h)) = (self.hpu_channel, &s.hpu) {
            self.encode(h);
            self.write_buf(channel_id, sequence, log_time)?;
        }
        for i in 0..self.program_channels.len() {
            if s.program.write_json(i, &mut self.buf) {
                self.write_buf(self.program_channels[i], sequence, log_time)?;
            }
        }
        self.dirty = true;
        self.samples_written += 1;
        if let Some(last) = self.last_cycle {
            if cycle != last.wrapping_add(1) {
                self.cycle_gaps += 1;
                self.missing_cycles += cycle.saturating_sub(last.wrapping_add(1));
            }
        }
        self.first_cycle.get_or_insert(cycle);
        self.last_cycle = Some(cycle);
        self.last_t_s = Some(t_s);
        match self.last_close_t_s {
            None => self.last_close_t_s = Some(t_s),
            Some(t) if t_s - t >= self.chunk_interval_s => self.close_chunk()?,
            Some(_) => {}
        }
        Ok(())
    }

    /// Writes one `/safety/events` message.
    pub(crate) fn write_event(&mut self, e: &Event) -> Result<(), RecordError> {
        let log_time = self.log_time_ns(e.t_s);
        self.encode(e);
        self.write_buf(self.event_channel, self.events_written as u32, log_time)?;
        self.dirty = true;
        self.events_written += 1;
        Ok(())
    }

    /// Closes the chunk when messages have waited in it longer than the chunk interval of
    /// wall time (the loop stalled or stopped pushing).
    pub(crate) fn close_if_stale(&mut self) -> Result<(), RecordError> {
        if self.dirty
            && self.last_close_wall.elapsed() >= Duration::from_secs_f64(self.chunk_interval_s)
        {
            self.close_chunk()?;
        }
        Ok(())
    }

    /// Ends the current chunk and hands the file's buffer to the OS; the next interval
    /// (loop time and wall time) starts now.
    fn close_chunk(&mut self) -> Result<(), RecordError> {
        if let Err(e) = self.writer.flush() {
            return Err(self.mcap_err(e));
        }
        if self.last_t_s.is_some() {
            self.last_close_t_s = self.last_t_s;
        }
        self.last_close_wall = Instant::now();
        self.dirty = false;
        Ok(())
    }

    /// Writes the `recording` metadata and the summary (index, statistics), syncs the file
    /// and returns its size in bytes.
    pub(crate) fn finish(
        mut self,
        recording: BTreeMap<String, String>,
    ) -> Result<u64, RecordError> {
        let meta = Metadata {
            name: "recording".into(),
            metadata: recording,
        };
        if let Err(e) = self.writer.write_metadata(&meta) {
            return Err(self.mcap_err(e));
        }
        if let Err(e) = self.writer.finish() {
            return Err(self.mcap_err(e));
        }
        let io_err = |source| RecordError::Io {
            path: self.path.clone(),
            source,
        };
        let mut buffered = self.writer.into_inner();
        buffered.flush().map_err(io_err)?;
        let file = buffered.get_ref();
        file.sync_all().map_err(io_err)?;
        Ok(file.metadata().map_err(io_err)?.len())
    }
}
