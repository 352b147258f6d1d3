//! A whole run on the synthetic clock: the rig task and the built-in simulated
//! device stepped in lockstep ([`crate::lockstep`]), as fast as the CPU goes,
//! recorded into a run folder exactly as a real-time run is (the same recorder,
//! topics and metadata, plus a `clock` record saying so).
//!
//! What it is for: checking a test plan, the analysis and the report in seconds,
//! with results that do not depend on how loaded the machine is. What it is not:
//! a timing measurement. The loop's wake-up latency and compute time are zero in
//! the recording, and nothing here runs in real time.

use std::path::Path;

use hisrig_drivers::device::DeviceSpec;

use crate::config::RigConfig;
use crate::lockstep::Lockstep;
use crate::record::ProgramTopics;
use crate::rt::cycle::LoopReport;
use crate::rt::sched::RtSetup;
use crate::rt::stats::Summary;
use crate::session::{self, Finished, SessionOptions};
use crate::task::{Shared, TestProgram};
use crate::RuntimeError;

/// The metadata record that marks a recording made on the synthetic clock.
pub const CLOCK_RECORD: &str = "clock";

/// Cycles between two hand-overs to the recorder (and progress updates).
const BATCH_CYCLES: u64 = 500;

/// Program time allowed beyond the program's own duration (s): arming, the fade
/// out and the safe stop. A run still going after that is stopped safely, as
/// Ctrl-C would.
const SPARE_S: f64 = 120.0;

/// Runs `program` (of `duration_s` program time) on the synthetic clock against
/// the simulated device of `cfg` (`[simdev]`, `[his]`), recording into the run
/// folder `out` (created; `config.toml` and `run.mcap` as a real run). `status`
/// writes the progress bar's message. Refused, before anything is written, for a
/// config whose device is not the built-in simulated one (`sim`) or that has an
/// HPU: neither can follow a synthetic clock.
pub fn run<X: ProgramTopics, P: TestProgram<Topics = X>>(
    cfg: &RigConfig,
    out: &Path,
    opts: SessionOptions,
    program: P,
    duration_s: f64,
    status: &dyn Fn(&Shared) -> String,
) -> Result<Finished<P>, RuntimeError> {
    if cfg.rig.device != DeviceSpec::Sim {
        return Err(RuntimeError::Config(format!(
            "the synthetic clock runs only the built-in simulated device (rig.device = \"sim\"); \
             this run's device is \"{}\": drop the synthetic clock, or use --device sim",
            cfg.rig.device
        )));
    }
    if cfg.hpu.enabled {
        return Err(RuntimeError::Config(
            "the synthetic clock cannot poll an HPU (hpu.enabled = true): a physical unit \
             runs in real time; set hpu.enabled = false or drop the synthetic clock"
                .into(),
        ));
    }
    let mut ls = Lockstep::new(cfg, program, opts.strict_envelope)?;
    std::fs::create_dir_all(out).map_err(|source| RuntimeError::Io {
        path: out.to_path_buf(),
        source,
    })?;
    let mut opts = opts;
    opts.metadata.push((
        CLOCK_RECORD.into(),
        vec![
            ("kind".into(), "synthetic".into()),
            (
                "what".into(),
                "the rig task and the simulated device stepped in lockstep; \
                 no real-time timing was measured"
                    .into(),
            ),
        ],
    ));
    let (mut producer, recorder) = session::start_recorder::<X>(cfg, out, &opts)?;
    let bar = session::progress_bar(duration_s);
    let max_cycles = ((duration_s + SPARE_S) * cfg.rig.rate_hz).ceil() as u64;
    let mut stopped_early = false;
    loop {
        ls.run(BATCH_CYCLES);
        for s in ls.samples.drain(..) {
            producer.push_wait(&s);
        }
        for e in ls.events.drain(..) {
            producer.event_wait(&e);
        }
        let shared = ls.shared();
        bar.set_message(status(shared));
        bar.set_position(shared.program_us.load(std::sync::atomic::Ordering::Relaxed) / 1000);
        if ls.is_done() {
            break;
        }
        if ls.cycles().0 >= max_cycles && !stopped_early {
            // A program that does not end: stop it as an operator would.
            stopped_early = true;
            ls.interrupt();
        }
    }
    bar.finish_and_clear();
    let outcome = ls.shared().outcome();
    let (cycles, overruns) = ls.cycles();
    let dropped = producer.dropped();
    drop(producer);
    let record = recorder.finish()?;
    let period_s = 1.0 / cfg.rig.rate_hz;
    let none = Summary::default();
    Ok(Finished {
        outcome,
        setup: RtSetup {
            fifo: false,
            memory_locked: false,
            pinned_cpu: None,
            warnings: Vec::new(),
        },
        report: LoopReport {
            cycles,
            overruns,
            wake_latency: none,
            compute: none,
            period_s,
        },
        record,
        dropped,
        program: ls.into_program(),
        hpu: None,
        synthetic_clock: true,
    })
}
