//! A run on the rig, whatever the test program: [`Session::open`] sets up the
//! supervisor, the HPU poller, the device and the recorder (with the run's
//! metadata) in the run folder; [`Session::run`] runs a [`TestProgram`] on the
//! real-time loop thread with its scheduling and a progress bar, and returns
//! what happened ([`Finished`]).

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use hisrig_drivers::hpu::{HpuPoller, HpuShared, HpuSnapshot};
use hisrig_safety::Supervisor;
use indicatif::{ProgressBar, ProgressStyle};

use crate::config::RigConfig;
use crate::device::{self, OpenDevice};
use crate::record::{
    self, ProgramTopics, RecordSummary, RecorderConfig, RecorderProducer, RecorderThread,
};
use crate::rt::cycle::{self, LoopReport};
use crate::rt::sched::{self, RtSetup};
use crate::task::{Outcome, RigTask, Shared, TestProgram};
use crate::RuntimeError;

/// What a session records besides the loop's topics.
#[derive(Debug, Clone, Default)]
pub struct SessionOptions {
    /// More metadata records: (name, key-value pairs).
    pub metadata: Vec<(String, Vec<(String, String)>)>,
    /// A request the envelope would shape is a fault (programs whose motion is
    /// the experiment: hardware in the loop).
    pub strict_envelope: bool,
}

/// An open session: device, supervisor, HPU poller and recorder (for a program
/// whose own topics are `X`), ready to run.
pub struct Session<X: ProgramTopics = ()> {
    cfg: RigConfig,
    supervisor: Supervisor,
    hpu: Option<HpuPoller>,
    device: OpenDevice,
    producer: RecorderProducer<X>,
    recorder: RecorderThread,
    shared: Arc<Shared>,
    mcap: PathBuf,
}

/// How a run went.
pub struct Finished<P> {
    /// How it ended.
    pub outcome: Outcome,
    /// What the loop thread's real-time set-up achieved.
    pub setup: RtSetup,
    /// The loop's timing.
    pub report: LoopReport,
    /// What the recording holds.
    pub record: RecordSummary,
    /// Samples the recorder's queue refused.
    pub dropped: u64,
    /// The program, after the run.
    pub program: P,
    /// With an HPU: its poller's last word (`None` inside: no status ever).
    pub hpu: Option<Option<HpuSnapshot>>,
    /// Run on the synthetic clock ([`crate::synthetic`]): no timing measured.
    pub synthetic_clock: bool,
}

impl<X: ProgramTopics> Session<X> {
    /// Opens everything for a run of `cfg` in the run folder `out` (created;
    /// `config.toml` and `run.mcap` are written there). Nothing is created when
    /// the supervisor, the HPU or the device cannot be opened.
    pub fn open(
        cfg: &RigConfig,
        out: &Path,
        opts: SessionOptions,
    ) -> Result<Session<X>, RuntimeError> {
        let mut supervisor = Supervisor::new(cfg.safety, 1.0 / cfg.rig.rate_hz)
            .map_err(|e| RuntimeError::Config(e.to_string()))?;
        if opts.strict_envelope {
            supervisor = supervisor.strict_envelope();
        }
        let mut hpu = None;
        if cfg.hpu.enabled {
            supervisor = supervisor
                .with_hpu(cfg.hpu.limits())
                .map_err(|e| RuntimeError::Config(e.to_string()))?;
            tracing::info!(
                "HPU on {} (unit {}, {} baud), polled at {} Hz, link timeout {} s",
                cfg.hpu.port,
                cfg.hpu.unit,
                cfg.hpu.baud,
                cfg.hpu.poll_hz,
                cfg.hpu.link_timeout_s
            );
            // Started now, so a status is there by the time the loop tries to arm.
            hpu = Some(
                HpuPoller::spawn(cfg.hpu.port(), cfg.hpu.poll_hz)
                    .map_err(|e| RuntimeError::Hpu(e.to_string()))?,
            );
        }
        let device = device::open(cfg)?;
        std::fs::create_dir_all(out).map_err(|source| RuntimeError::Io {
            path: out.to_path_buf(),
            source,
        })?;
        let (producer, recorder) = start_recorder(cfg, out, &opts)?;
        let shared = Arc::new(Shared::default());
        for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(signal, shared.stop_requested.clone())
                .map_err(|e| RuntimeError::Thread(format!("cannot catch signal {signal}: {e}")))?;
        }
        Ok(Session {
            cfg: cfg.clone(),
            supervisor,
            hpu,
            device,
            producer,
            recorder,
            shared,
            mcap: out.join("run.mcap"),
        })
    }

    /// The recording's path.
    pub fn mcap_path(&self) -> &Path {
        &self.mcap
    }

    /// The HPU poller's hand-over, with an HPU (a display may read it).
    pub fn hpu_shared(&self) -> Option<Arc<HpuShared>> {
        self.hpu.as_ref().map(|p| p.shared())
    }

    /// Runs `program` on the real-time loop thread (SCHED_FIFO, pinned, memory
    /// locked where permitted; a one-line warning printed for each that is not)
    /// with a progress bar over `duration_s` of program time, whose message
    /// `status` writes from the shared atomics. Returns when the run ends: the
    /// recording closed, the device and the HPU poller stopped.
    pub fn run<P: TestProgram<Topics = X> + 'static>(
        self,
        program: P,
        duration_s: f64,
        status: &dyn Fn(&Shared) -> String,
    ) -> Result<Finished<P>, RuntimeError> {
        let Session {
            cfg,
            supervisor,
            hpu,
            device,
            producer,
            recorder,
            shared,
            ..
        } = self;
        let OpenDevice { device, guards } = device;
        let rate_hz = cfg.rig.rate_hz;
        let mut task = RigTask::new(
            device,
            supervisor,
            program,
            producer,
            shared.clone(),
            rate_hz,
        );
        if let Some(p) = &hpu {
            task = task.with_hpu(p.shared());
        }
        let cpu = device::loop_cpu(cfg.rig.cpu);
        let priority = cfg.rig.priority;
        let latency_hold = sched::hold_cpu_wakeup_latency();
        if let Err(w) = &latency_hold {
            eprintln!("{w}");
        }
        let (warn_tx, warn_rx) = std::sync::mpsc::channel();
        let loop_thread = std::thread::Builder::new()
            .name("rt-loop".into())
            .spawn(move || {
                let setup = sched::setup_current_thread(priority, Some(cpu));
                // The receiver may have timed out and gone: the warnings are also in `setup`.
                warn_tx.send(setup.warnings.clone()).ok();
                let never = std::sync::atomic::AtomicBool::new(false);
                let report = cycle::run(1.0 / rate_hz, &mut task, &never);
                (setup, report, task)
            })
            .map_err(|e| RuntimeError::Thread(format!("cannot start the loop thread: {e}")))?;
        if let Ok(warnings) = warn_rx.recv_timeout(Duration::from_secs(2)) {
            for w in warnings {
                eprintln!("{w}");
            }
        }
        let bar = progress_bar(duration_s);
        while !loop_thread.is_finished() {
            std::thread::sleep(Duration::from_millis(100));
            bar.set_message(status(&shared));
            bar.set_position(shared.program_us.load(Ordering::Relaxed) / 1000);
        }
        bar.finish_and_clear();
        let joined = loop_thread
            .join()
            .map_err(|_| RuntimeError::Thread("the loop thread panicked".into()));
        drop(latency_hold);
        let (setup, report, task) = joined?;
        let hpu_last = hpu.as_ref().map(|p| p.shared().read());
        drop(hpu);
        // The device first (a CANopen master puts its nodes back to
        // PRE-OPERATIONAL as it goes), then the simulated device's thread and the
        // bus lock.
        let (producer, program) = task.into_parts();
        drop(guards);
        let dropped = producer.dropped();
        drop(producer);
        let record = recorder.finish()?;
        Ok(Finished {
            outcome: shared.outcome(),
            setup,
            report,
            record,
            dropped,
            program,
            hpu: hpu_last,
            synthetic_clock: false,
        })
    }
}

/// Writes `config.toml` into the run folder `out` and starts the recorder on
/// `out/run.mcap` with the run's metadata.
pub(crate) fn start_recorder<X: ProgramTopics>(
    cfg: &RigConfig,
    out: &Path,
    opts: &SessionOptions,
) -> Result<(RecorderProducer<X>, RecorderThread), RuntimeError> {
    let config_toml = toml::to_string(cfg)
        .map_err(|e| RuntimeError::Config(format!("the rig config does not serialise: {e}")))?;
    let path = out.join("config.toml");
    std::fs::write(&path, &config_toml).map_err(|source| RuntimeError::Io { path, source })?;
    // The host's name is only a label of the recording.
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    let mut rec_cfg = RecorderConfig::new(out.join("run.mcap"))
        .with_metadata(
            "hisrig",
            [
                ("version", env!("CARGO_PKG_VERSION").to_string()),
                ("host", host.trim().to_string()),
                ("command", std::env::args().collect::<Vec<_>>().join(" ")),
            ],
        )
        .with_metadata("config", [("toml", config_toml)])
        .with_metadata("his", [("toml", cfg.his.to_toml_string())]);
    for (name, entries) in &opts.metadata {
        rec_cfg = rec_cfg.with_metadata(name, entries.iter().cloned());
    }
    if cfg.hpu.enabled {
        rec_cfg = rec_cfg.with_hpu();
    }
    Ok(record::start(rec_cfg)?)
}

/// The progress bar of a run over `duration_s` of program time (positions in ms).
pub(crate) fn progress_bar(duration_s: f64) -> ProgressBar {
    let bar = ProgressBar::new((duration_s * 1000.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("{msg:<28} [{bar:40}] {percent:>3}%  eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}
