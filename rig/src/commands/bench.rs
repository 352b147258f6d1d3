//! `hisrig bench loop`: the real-time loop against the in-process simulated device,
//! reporting the wake-up latency distribution and compute time, for comparison
//! with `cyclictest` run the same way on the same machine.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use hisrig_drivers::device::{ActuatorSetpoint, Device, DeviceError, Outputs};
use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::protocol::ControllerState;
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::{SimDevice, SimDeviceConfig};
use hisrig_drivers::transport::memory::{self, MemoryPort};
use indicatif::{ProgressBar, ProgressStyle};

use clap::Subcommand;

use crate::exit::CommandError;
use hisrig_runtime::rt::cycle::{self, Control, CycleTiming, LoopReport, Task};
use hisrig_runtime::rt::sched;

/// SCHED_FIFO priority of the loop thread (the same as cyclictest's -p in docs/src/dev/performance.md).
pub const LOOP_PRIORITY: i32 = 80;

/// The benchmark's tick: what the rig's tick does with the device (read every
/// pending frame, write both setpoints and the heartbeat at its rate), with a
/// constant program. Failed writes are counted and reported after the run.
struct HoldZero {
    device: HisrigCanDevice<MemoryPort>,
    end_cycle: u64,
    failed_writes: u64,
    first_failure: Option<DeviceError>,
}

impl Task for HoldZero {
    fn tick(&mut self, t: &CycleTiming) -> Control {
        self.device.read(t.t_s);
        let outputs = Outputs {
            command: None,
            setpoints: Some([ActuatorSetpoint::default(); 2]),
            state: ControllerState::Idle,
        };
        if let Err(e) = self.device.write(t.t_s, &outputs) {
            self.failed_writes += 1;
            self.first_failure.get_or_insert(e);
        }
        if t.cycle + 1 >= self.end_cycle {
            Control::Stop
        } else {
            Control::Continue
        }
    }
}

/// Runs the benchmark and prints the figures.
pub fn loop_command(duration_s: f64, rate_hz: f64, cpu: Option<usize>) -> Result<(), CommandError> {
    if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
        return Err(CommandError::Usage(format!(
            "--duration-s = {duration_s}: must be in (0, 3600] s"
        )));
    }
    if !(rate_hz.is_finite() && (100.0..=5000.0).contains(&rate_hz)) {
        return Err(CommandError::Usage(format!(
            "--rate-hz = {rate_hz}: must be in [100, 5000] Hz"
        )));
    }
    let ncpu = sched::cpu_count();
    if let Some(c) = cpu {
        if c >= ncpu {
            return Err(CommandError::Usage(format!(
                "--cpu = {c}: must be in [0, {}] (this machine has {ncpu})",
                ncpu - 1
            )));
        }
    }
    // The last CPU by default: on a two-core machine the device thread and the OS
    // keep the other.
    let cpu = cpu.or(Some(ncpu - 1));

    let latency_hold = sched::hold_cpu_wakeup_latency();
    if let Err(w) = &latency_hold {
        eprintln!("{w}");
    }
    let (ctrl, dev_port) = memory::pair(4096);
    let sim = SimDevice::new(SimDeviceConfig::default(), Default::default())
        .map_err(|e| CommandError::Failed(e.into()))?;
    // The simulated device on another CPU when there is one: on the loop's CPU its
    // wake-ups (at the same millisecond boundaries) would be counted as the loop's
    // latency, which is what the benchmark is meant to compare with cyclictest.
    let device_cpu = cpu.filter(|_| ncpu > 1).map(|c| (c + 1) % ncpu);
    let device_thread = RunningDevice::spawn_pinned(sim, dev_port, None, device_cpu)
        .map_err(|e| CommandError::Failed(e.into()))?;
    let cycles = (duration_s * rate_hz).round() as u64;
    let mut task = HoldZero {
        device: HisrigCanDevice::new(ctrl),
        end_cycle: cycles,
        failed_writes: 0,
        first_failure: None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CommandError::Failed(e.into()))?;
    }
    let flag = stop.clone();
    let loop_thread = std::thread::Builder::new()
        .name("rt-loop".into())
        .spawn(move || {
            let setup = sched::setup_current_thread(LOOP_PRIORITY, cpu);
            let report = cycle::run(1.0 / rate_hz, &mut task, &flag);
            (setup, report, task)
        })
        .map_err(|e| CommandError::Failed(e.into()))?;

    let bar = ProgressBar::new((duration_s * 10.0) as u64);
    bar.set_style(
        ProgressStyle::with_template("loop at {msg} [{bar:40}] {elapsed}/{duration}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar.set_message(format!("{rate_hz} Hz"));
    while !loop_thread.is_finished() {
        std::thread::sleep(Duration::from_millis(100));
        bar.inc(1);
    }
    bar.finish_and_clear();
    let (setup, report, task) = loop_thread
        .join()
        .map_err(|_| CommandError::Failed(anyhow::anyhow!("the loop thread panicked")))?;
    stop.store(true, Ordering::Relaxed);
    drop(device_thread);
    drop(latency_hold);
    for w in &setup.warnings {
        eprintln!("{w}");
    }
    print_report(&report, &setup);
    match task.first_failure {
        None => println!("device writes failed: 0"),
        Some(e) => println!(
            "device writes failed: {} (the first: {e})",
            task.failed_writes
        ),
    }
    Ok(())
}

fn print_report(r: &LoopReport, setup: &sched::RtSetup) {
    let period_us = r.period_s * 1e6;
    println!(
        "loop: {} cycles at {:.0} Hz; SCHED_FIFO {}, memory locked {}, CPU {}",
        r.cycles,
        1.0 / r.period_s,
        if setup.fifo { "yes" } else { "no" },
        if setup.memory_locked { "yes" } else { "no" },
        setup
            .pinned_cpu
            .map_or("not pinned".to_string(), |c| c.to_string())
    );
    println!("wake-up latency: {}", r.wake_latency);
    println!(
        "compute time:    {} -> p99 is {:.2} % of the {:.0} us period",
        r.compute,
        r.compute.p99_s * 1e6 / period_us * 100.0,
        period_us
    );
    println!(
        "overruns: {} ({:.3} % of cycles)",
        r.overruns,
        r.overruns as f64 / r.cycles.max(1) as f64 * 100.0
    );
}

#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Run the real-time loop against the in-process simulated device and print its
    /// wake-up latency distribution, compute time and overruns (compare with
    /// cyclictest run the same way: see docs/src/dev/performance.md).
    Loop {
        /// How long to run (s).
        #[arg(long, default_value_t = 60.0, value_name = "S")]
        duration_s: f64,
        /// Loop rate (Hz).
        #[arg(long, default_value_t = 1000.0, value_name = "HZ")]
        rate_hz: f64,
        /// CPU to pin the loop to [default: the last one].
        #[arg(long, value_name = "N")]
        cpu: Option<usize>,
    },
}

/// Runs `hisrig bench ...`.
pub fn command(cmd: &BenchCommand) -> Result<(), CommandError> {
    match cmd {
        BenchCommand::Loop {
            duration_s,
            rate_hz,
            cpu,
        } => loop_command(*duration_s, *rate_hz, *cpu),
    }
}
