//! Recording of a run to an MCAP file that opens in Foxglove.
//!
//! The real-time loop owns a [`RecorderProducer`] and hands it one [`Sample`] per cycle
//! (and an [`Event`] now and then) through lock-free single-producer single-consumer
//! queues ([`rtrb`]): [`RecorderProducer::push`] never blocks, never allocates and never
//! takes a lock; when the queue is full the sample is dropped and counted. A recorder
//! thread ([`RecorderThread`]) drains the queues, writes JSON messages with a JSON Schema
//! per topic (see [`topics`]) into zstd-compressed chunks, closes a chunk and flushes the
//! file to the OS every [`RecorderConfig::chunk_interval_s`] of loop time, so a process
//! killed with SIGKILL loses at most that interval. [`RecorderThread::finish`], called
//! after the producer is dropped, drains what is left and writes the summary and index.
//!
//! Topics (JSON, schema encoding `jsonschema`), one Rust type each ([`topics`]), one
//! message per sample except events: `/rig/setpoint`, `/rig/measured`,
//! `/his/pressures`, `/rig/state`, `/loop/timing`, `/safety/events`, `/hpu/status`
//! with an HPU, and the program's own ([`ProgramTopics`]). Log and publish times are ns since the Unix epoch: the run start
//! ([`RecorderConfig::run_start_unix_ns`]) plus the sample's loop time; the sequence is the
//! cycle number. Unknown values (`NaN`) are left out of a message (JSON has no NaN, and
//! Foxglove takes one type per schema field). Metadata records: the caller's
//! ([`RecorderConfig::metadata`]), `recording_start` at the start and `recording` (counts,
//! drops) at the end. `runtime/tests/read_mcap.py` reads a recording back with Python's `mcap`.

mod event;
pub mod log;
mod sample;
mod topic;
pub mod topics;
mod writer;

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

pub use event::{Event, EventKind, FixedText, FIXED_TEXT_CAPACITY};
pub use sample::{ProgramTopics, Sample};

use writer::McapSink;

/// How long the recorder thread sleeps when both queues are empty.
const IDLE_SLEEP: Duration = Duration::from_millis(1);

/// Errors of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The configuration cannot work.
    #[error("invalid recorder configuration: {0}")]
    InvalidConfig(String),
    /// The MCAP file could not be created.
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Writing the MCAP file failed.
    #[error("writing recording {path}: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        source: mcap::McapError,
    },
    /// Flushing or syncing the file failed.
    #[error("closing recording {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The recorder thread could not be started.
    #[error("cannot start the recorder thread: {0}")]
    Spawn(std::io::Error),
    /// The recorder thread panicked.
    #[error("the recorder thread panicked")]
    Panicked,
}

/// What to record where.
#[derive(Clone, Debug)]
pub struct RecorderConfig {
    /// The MCAP file to create (overwritten if it exists; its folder must exist).
    pub path: PathBuf,
    /// Samples the queue holds (8192 = 8.2 s at 1 kHz): how long the recorder may stall
    /// before samples are dropped.
    pub queue_capacity: usize,
    /// Events the event queue holds.
    pub event_queue_capacity: usize,
    /// Loop time between chunk closes and file flushes, seconds: what a killed process
    /// may lose at most.
    pub chunk_interval_s: f64,
    /// Metadata records written at the start: (name, key-value pairs), e.g. `hisrig`
    /// {version, host, command line}, `config` {toml}, `his` {toml}.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Wall time of loop time 0, ns since the Unix epoch; `None` takes the time of
    /// [`start`].
    pub run_start_unix_ns: Option<u64>,
    /// Record `/hpu/status` too (the run watches a hydraulic power unit).
    pub hpu: bool,
}

impl RecorderConfig {
    /// Default queue capacity, samples (8.2 s at 1 kHz).
    pub const DEFAULT_QUEUE_CAPACITY: usize = 8192;
    /// Default event queue capacity.
    pub const DEFAULT_EVENT_QUEUE_CAPACITY: usize = 1024;
    /// Default chunk interval, seconds.
    pub const DEFAULT_CHUNK_INTERVAL_S: f64 = 0.5;

    /// A configuration with the defaults and no metadata.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        RecorderConfig {
            path: path.into(),
            queue_capacity: Self::DEFAULT_QUEUE_CAPACITY,
            event_queue_capacity: Self::DEFAULT_EVENT_QUEUE_CAPACITY,
            chunk_interval_s: Self::DEFAULT_CHUNK_INTERVAL_S,
            metadata: Vec::new(),
            run_start_unix_ns: None,
            hpu: false,
        }
    }

    /// Records `/hpu/status` as well.
    pub fn with_hpu(mut self) -> Self {
        self.hpu = true;
        self
    }

    /// Adds a metadata record.
    pub fn with_metadata<K: Into<String>, V: Into<String>>(
        mut self,
        name: impl Into<String>,
        pairs: impl IntoIterator<Item = (K, V)>,
    ) -> Self {
        let map = pairs
            .into_iter()
            .map(|(k, v)| (k.into(), v.into()))
            .collect();
        self.metadata.push((name.into(), map));
        self
    }
}

/// What a finished recording holds.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordSummary {
    /// Samples written (each as five messages).
    pub samples_written: u64,
    /// Events written.
    pub events_written: u64,
    /// Samples the full queue refused.
    pub dropped: u64,
    /// Events the full event queue refused.
    pub events_dropped: u64,
    /// Most samples waiting in the queue at once.
    pub peak_queue_samples: u64,
    /// Wall time from [`start`] to the end of the file, seconds.
    pub elapsed_s: f64,
    /// Wall time the recorder thread spent converting and writing (not sleeping), seconds:
    /// `samples_written / busy_s` is what it could sustain.
    pub busy_s: f64,
    /// The file.
    pub path: PathBuf,
    /// Its size, bytes.
    pub bytes: u64,
}

impl RecordSummary {
    /// Samples per second of busy recorder time: the rate the recorder can sustain.
    pub fn write_rate_samples_per_s(&self) -> f64 {
        if self.busy_s > 0.0 {
            self.samples_written as f64 / self.busy_s
        } else {
            f64::INFINITY
        }
    }
}

/// State shared between producer and recorder thread (atomics only).
#[derive(Debug, Default)]
struct Shared {
    dropped: AtomicU64,
    events_dropped: AtomicU64,
    /// Set by [`RecorderThread::finish`] / drop: drain and close even with a live producer.
    stop: AtomicBool,
    /// Set by the recorder thread when it ends (done or failed).
    ended: AtomicBool,
}

/// The real-time loop's end of the recorder: allocation-free, lock-free, never blocks.
pub struct RecorderProducer<X: ProgramTopics = ()> {
    samples: rtrb::Producer<Sample<X>>,
    events: rtrb::Producer<Event>,
    shared: Arc<Shared>,
}

impl<X: ProgramTopics> RecorderProducer<X> {
    /// Queues a sample; false (and counted in [`dropped`](Self::dropped)) when the queue is
    /// full. Never blocks, never allocates.
    #[inline]
    pub fn push(&mut self, s: &Sample<X>) -> bool {
        match self.samples.push(*s) {
            Ok(()) => true,
            Err(_) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Queues an event; false (and counted in [`events_dropped`](Self::events_dropped))
    /// when the event queue is full. Never blocks, never allocates.
    #[inline]
    pub fn event(&mut self, e: &Event) -> bool {
        match self.events.push(*e) {
            Ok(()) => true,
            Err(_) => {
                self.shared.events_dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Samples dropped so far because the queue was full.
    #[inline]
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Events dropped so far because the event queue was full.
    #[inline]
    pub fn events_dropped(&self) -> u64 {
        self.shared.events_dropped.load(Ordering::Relaxed)
    }

    /// True once the recorder thread has ended (an error, or [`RecorderThread::finish`]):
    /// nothing pushed from then on is recorded.
    #[inline]
    pub fn recorder_ended(&self) -> bool {
        self.shared.ended.load(Ordering::Acquire)
    }

    /// Queues a sample, waiting (sleeping 100 µs at a time) while the queue is full: for
    /// producers faster than real time (simulation, replay), never for the real-time loop.
    /// False (and counted as dropped) only when the recorder thread has ended.
    pub fn push_wait(&mut self, s: &Sample<X>) -> bool {
        push_waiting(
            &mut self.samples,
            *s,
            &self.shared.ended,
            &self.shared.dropped,
        )
    }

    /// Queues an event, waiting while the event queue is full, as
    /// [`push_wait`](Self::push_wait) does for samples: never for the real-time loop.
    pub fn event_wait(&mut self, e: &Event) -> bool {
        push_waiting(
            &mut self.events,
            *e,
            &self.shared.ended,
            &self.shared.events_dropped,
        )
    }
}

/// Pushes `item`, sleeping 100 µs at a time while `queue` is full; false (counted
/// in `dropped`) once the recorder has `ended`.
fn push_waiting<T>(
    queue: &mut rtrb::Producer<T>,
    item: T,
    ended: &AtomicBool,
    dropped: &AtomicU64,
) -> bool {
    let mut item = item;
    loop {
        match queue.push(item) {
            Ok(()) => return true,
            Err(rtrb::PushError::Full(back)) => item = back,
        }
        if ended.load(Ordering::Acquire) {
            dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        std::thread::sleep(Duration::from_micros(100));
    }
}

/// The recorder thread; [`finish`](Self::finish) it after dropping the producer.
pub struct RecorderThread {
    handle: Option<JoinHandle<Result<RecordSummary, RecordError>>>,
    shared: Arc<Shared>,
}

impl RecorderThread {
    /// Waits for the recorder to drain both queues and close the file (summary, index,
    /// `recording` metadata). Drop the [`RecorderProducer`] first: if it is still alive,
    /// what is queued now is written and anything pushed later is not.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.join()
    }

    /// True once the recorder thread has ended (it is only expected to end early on an
    /// error, which [`finish`](Self::finish) returns).
    pub fn is_ended(&self) -> bool {
        self.shared.ended.load(Ordering::Acquire)
    }

    fn join(&mut self) -> Result<RecordSummary, RecordError> {
        self.shared.stop.store(true, Ordering::Release);
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| RecordError::Panicked)?,
            None => Err(RecordError::Panicked),
        }
    }
}

impl Drop for RecorderThread {
    /// Closes the file properly even when [`finish`](Self::finish) was not called (an
    /// early return or a panic elsewhere).
    fn drop(&mut self) {
        if self.handle.is_some() {
            let _ = self.join();
        }
    }
}

/// The consuming end of an in-memory recorder ([`queue`]): what a lockstep test
/// reads instead of a file.
pub struct RecorderQueue<X: ProgramTopics = ()> {
    samples: rtrb::Consumer<Sample<X>>,
    events: rtrb::Consumer<Event>,
}

impl<X: ProgramTopics> RecorderQueue<X> {
    /// Moves every queued sample and event into `samples` and `events`.
    pub fn drain_into(&mut self, samples: &mut Vec<Sample<X>>, events: &mut Vec<Event>) {
        while let Ok(s) = self.samples.pop() {
            samples.push(s);
        }
        while let Ok(e) = self.events.pop() {
            events.push(e);
        }
    }
}

/// A producer whose samples and events go to an in-memory [`RecorderQueue`]
/// holding `capacity` samples and `event_capacity` events (no file, no thread).
pub fn queue<X: ProgramTopics>(
    capacity: usize,
    event_capacity: usize,
) -> (RecorderProducer<X>, RecorderQueue<X>) {
    let (samples_tx, samples_rx) = rtrb::RingBuffer::<Sample<X>>::new(capacity.max(1));
    let (events_tx, events_rx) = rtrb::RingBuffer::<Event>::new(event_capacity.max(1));
    (
        RecorderProducer {
            samples: samples_tx,
            events: events_tx,
            shared: Arc::new(Shared::default()),
        },
        RecorderQueue {
            samples: samples_rx,
            events: events_rx,
        },
    )
}

/// Creates the MCAP file (header, metadata, schemas and channels are written and flushed
/// before this returns) and starts the recorder thread.
pub fn start<X: ProgramTopics>(
    cfg: RecorderConfig,
) -> Result<(RecorderProducer<X>, RecorderThread), RecordError> {
    if cfg.queue_capacity == 0 || cfg.event_queue_capacity == 0 {
        return Err(RecordError::InvalidConfig(
            "queue capacities must be at least 1".into(),
        ));
    }
    if !(cfg.chunk_interval_s.is_finite() && cfg.chunk_interval_s > 0.0) {
        return Err(RecordError::InvalidConfig(format!(
            "chunk_interval_s must be a positive number of seconds, not {}",
            cfg.chunk_interval_s
        )));
    }
    let started = Instant::now();
    let run_start_unix_ns = cfg.run_start_unix_ns.unwrap_or_else(|| {
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
    });
    let mut start_meta = BTreeMap::new();
    start_meta.insert(
        "recorder".to_string(),
        env!("CARGO_PKG_VERSION").to_string(),
    );
    start_meta.insert("run_start_unix_ns".into(), run_start_unix_ns.to_string());
    start_meta.insert("chunk_interval_s".into(), cfg.chunk_interval_s.to_string());
    start_meta.insert("queue_capacity".into(), cfg.queue_capacity.to_string());
    // Each schema is generated once, here.
    let topics = writer::Topics::of::<X>(cfg.hpu);
    start_meta.insert("topics".into(), topics.names().join(","));
    let sink = McapSink::<X>::create(
        &cfg.path,
        run_start_unix_ns,
        cfg.chunk_interval_s,
        &cfg.metadata,
        start_meta,
        &topics,
    )?;

    let (mut samples_tx, mut samples_rx) = rtrb::RingBuffer::<Sample<X>>::new(cfg.queue_capacity);
    let (mut events_tx, mut events_rx) = rtrb::RingBuffer::<Event>::new(cfg.event_queue_capacity);
    // Touch every slot once now, so the loop's first pass through the ring takes no page
    // faults.
    while samples_tx.push(Sample::default()).is_ok() {}
    while samples_rx.pop().is_ok() {}
    while events_tx.push(Event::default()).is_ok() {}
    while events_rx.pop().is_ok() {}

    let shared = Arc::new(Shared::default());
    let thread_shared = Arc::clone(&shared);
    let info = RunInfo {
        path: cfg.path.clone(),
        chunk_interval_s: cfg.chunk_interval_s,
        queue_capacity: cfg.queue_capacity,
        run_start_unix_ns,
        started,
    };
    let handle = std::thread::Builder::new()
        .name("hisrig-record".into())
        .spawn(move || {
            let r = run(sink, samples_rx, events_rx, &thread_shared, info);
            thread_shared.ended.store(true, Ordering::Release);
            r
        })
        .map_err(RecordError::Spawn)?;
    Ok((
        RecorderProducer {
            samples: samples_tx,
            events: events_tx,
            shared: Arc::clone(&shared),
        },
        RecorderThread {
            handle: Some(handle),
            shared,
        },
    ))
}

/// What the thread needs to know besides the queues.
struct RunInfo {
    path: PathBuf,
    chunk_interval_s: f64,
    queue_capacity: usize,
    run_start_unix_ns: u64,
    started: Instant,
}

/// The recorder thread: poll, write, flush by interval, close at the end.
fn run<X: ProgramTopics>(
    mut sink: McapSink<X>,
    mut samples: rtrb::Consumer<Sample<X>>,
    mut events: rtrb::Consumer<Event>,
    shared: &Shared,
    info: RunInfo,
) -> Result<RecordSummary, RecordError> {
    let mut peak_queue = 0u64;
    let mut busy = Duration::ZERO;
    loop {
        // Read the end condition before draining, so nothing pushed before the producer
        // went away is left behind.
        let ending = samples.is_abandoned() || shared.stop.load(Ordering::Acquire);
        let waiting = samples.slots();
        if waiting == 0 && events.is_empty() {
            if ending {
                break;
            }
            sink.close_if_stale()?;
            std::thread::sleep(IDLE_SLEEP);
            continue;
        }
        let t0 = Instant::now();
        peak_queue = peak_queue.max(waiting as u64);
        for left in (0..waiting).rev() {
            let Ok(s) = samples.pop() else { break };
            // Events up to this sample's time go first, so the file is in time order.
            while let Ok(e) = events.peek() {
                if e.t_s > s.t_s() {
                    break;
                }
                let e = *e;
                let _ = events.pop();
                sink.write_event(&e)?;
            }
            sink.write_sample(&s, left as u64)?;
        }
        if samples.is_empty() {
            while let Ok(e) = events.pop() {
                sink.write_event(&e)?;
            }
        }
        busy += t0.elapsed();
    }
    let dropped = shared.dropped.load(Ordering::Relaxed);
    let events_dropped = shared.events_dropped.load(Ordering::Relaxed);
    let mut rec = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        rec.insert(k.to_string(), v);
    };
    put("samples_written", sink.samples_written.to_string());
    put("events_written", sink.events_written.to_string());
    put("dropped", dropped.to_string());
    put("events_dropped", events_dropped.to_string());
    put("chunk_interval_s", info.chunk_interval_s.to_string());
    put("queue_capacity", info.queue_capacity.to_string());
    put("peak_queue_samples", peak_queue.to_string());
    put("run_start_unix_ns", info.run_start_unix_ns.to_string());
    put(
        "first_cycle",
        sink.first_cycle.map_or(String::new(), |c| c.to_string()),
    );
    put(
        "last_cycle",
        sink.last_cycle.map_or(String::new(), |c| c.to_string()),
    );
    put("cycle_gaps", sink.cycle_gaps.to_string());
    put("missing_cycles", sink.missing_cycles.to_string());
    put("busy_s", format!("{:.6}", busy.as_secs_f64()));
    let samples_written = sink.samples_written;
    let events_written = sink.events_written;
    let bytes = sink.finish(rec)?;
    Ok(RecordSummary {
        samples_written,
        events_written,
        dropped,
        events_dropped,
        peak_queue_samples: peak_queue,
        elapsed_s: info.started.elapsed().as_secs_f64(),
        busy_s: busy.as_secs_f64(),
        path: info.path,
        bytes,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_configs_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = RecorderConfig::new(dir.path().join("a.mcap"));
        cfg.queue_capacity = 0;
        assert!(matches!(
            start::<()>(cfg),
            Err(RecordError::InvalidConfig(_))
        ));
        let mut cfg = RecorderConfig::new(dir.path().join("a.mcap"));
        cfg.chunk_interval_s = f64::NAN;
        assert!(matches!(
            start::<()>(cfg),
            Err(RecordError::InvalidConfig(_))
        ));
        let cfg = RecorderConfig::new(dir.path().join("no/such/dir/a.mcap"));
        assert!(matches!(start::<()>(cfg), Err(RecordError::Create { .. })));
    }

    #[test]
    fn full_queue_drops_and_counts_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = RecorderConfig::new(dir.path().join("full.mcap"));
        cfg.queue_capacity = 4;
        let (mut tx, rec) = start::<()>(cfg).unwrap();
        // Pushing far faster than anything can drain: some must be refused and counted.
        let mut refused = 0;
        for cycle in 0..10_000 {
            if !tx.push(&Sample::at(cycle, 0.0)) {
                refused += 1;
            }
        }
        assert!(refused > 0);
        assert_eq!(tx.dropped(), refused);
        drop(tx);
        let sum = rec.finish().unwrap();
        assert_eq!(sum.dropped, refused);
        assert_eq!(sum.samples_written + sum.dropped, 10_000);
        assert!(sum.peak_queue_samples <= 4);
    }

    #[test]
    fn dropping_the_thread_handle_still_closes_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("dropped.mcap");
        let (mut tx, rec) = start::<()>(RecorderConfig::new(&path)).unwrap();
        for cycle in 0..100 {
            assert!(tx.push(&Sample::at(cycle, cycle as f64 * 1e-3)));
        }
        drop(rec);
        assert!(tx.recorder_ended());
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().expect("summary");
        assert_eq!(summary.stats.unwrap().message_count, 500);
    }
}
