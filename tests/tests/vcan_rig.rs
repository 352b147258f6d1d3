//! The CAN path for real: a controller (this test, through `HisrigCanDevice` on a
//! SocketCAN socket) and `hisrig simdev` as a separate process on vcan. Enabling,
//! streaming setpoints, forces against the HIS model, the device watchdog, e-stop,
//! fault injection, and a `candump` capture decoded by `cantools` with the DBC.
//!
//! Needs vcan: run through `tests/vcan-vm/run` (`./run-tests` does), which runs
//! these natively on a host with vcan and in a QEMU guest otherwise. The guest is
//! 20-35x slower and stalls now and then, so the checks are on behaviour, with
//! generous time limits, never on per-cycle timing.

use hisrig_tests::vcan::{bus, hisrig_bin, iface};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use hisrig_drivers::clock;
use hisrig_drivers::device::{ActuatorSetpoint, Device, Measurements};
use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::protocol::{
    CommandCode, ControllerState, DeviceFaults, DeviceState, Message, SimFaultKind,
};
use hisrig_drivers::transport::socketcan::SocketCanTransport;
use hisrig_model::his::{HisModel, HisParams};
use hisrig_model::signals::{Excitation, Motion, SteppedSine};
use hisrig_model::Strokes;

/// Device watchdogs wide enough for the guest's stalls, for tests of behaviour
/// other than the watchdogs themselves (those run with the defaults).
const WIDE_WATCHDOGS: &str = "[simdev]\nwatchdog_s = 0.5\nheartbeat_timeout_s = 2.0\n";

/// `hisrig simdev` on the test interface, stopped (SIGTERM) when dropped.
struct Simdev {
    child: Child,
}

impl Simdev {
    fn start(config: Option<&str>) -> Simdev {
        let mut cmd = Command::new(hisrig_bin());
        cmd.args(["simdev", "--can", &iface()])
            .stdout(Stdio::null())
            .stderr(Stdio::inherit());
        let dir = tempfile_dir();
        if let Some(text) = config {
            let path = dir.join(format!("simdev-{}.toml", std::process::id()));
            std::fs::write(&path, text).unwrap();
            cmd.arg("--config").arg(path);
        }
        Simdev {
            child: cmd.spawn().expect("hisrig simdev starts"),
        }
    }
}

impl Drop for Simdev {
    fn drop(&mut self) {
        // SAFETY: sending a signal to our own child process.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let _ = self.child.wait();
    }
}

fn tempfile_dir() -> PathBuf {
    std::env::temp_dir()
}

fn controller() -> HisrigCanDevice<SocketCanTransport> {
    HisrigCanDevice::new(SocketCanTransport::open(&iface()).expect("vcan interface opens"))
}

/// Polls (sending heartbeats every 20 ms and holding setpoints if given) until
/// `done` says so or `timeout_s` passes; returns the last measurements.
fn wait_until(
    dev: &mut HisrigCanDevice<SocketCanTransport>,
    hold: Option<[ActuatorSetpoint; 2]>,
    timeout_s: f64,
    done: impl Fn(&Measurements) -> bool,
) -> Option<Measurements> {
    let start = clock::now_s();
    let mut next_heartbeat = start;
    let mut t = start;
    while t - start < timeout_s {
        t += 0.001;
        clock::sleep_until(t);
        let now = clock::now_s();
        if now >= next_heartbeat {
            dev.heartbeat(ControllerState::Running).unwrap();
            next_heartbeat = now + 0.02;
        }
        if let Some(sp) = hold {
            dev.send_setpoints(&sp).unwrap();
        }
        let m = *dev.poll(now);
        if done(&m) {
            return Some(m);
        }
    }
    None
}

fn state(m: &Measurements) -> Option<DeviceState> {
    m.status.map(|s| s.value.state)
}

fn zero() -> [ActuatorSetpoint; 2] {
    [ActuatorSetpoint::default(); 2]
}

/// Starts a device and brings it to Enabled.
fn enabled(config: Option<&str>) -> (Simdev, HisrigCanDevice<SocketCanTransport>) {
    let sim = Simdev::start(config);
    let mut dev = controller();
    wait_until(&mut dev, None, 20.0, |m| {
        state(m) == Some(DeviceState::Disabled)
    })
    .expect("the simulated device reports Disabled after start");
    dev.command(CommandCode::Enable).unwrap();
    wait_until(&mut dev, Some(zero()), 5.0, |m| {
        state(m) == Some(DeviceState::Enabled)
    })
    .expect("the device enables on command");
    (sim, dev)
}

/// One recorded control cycle.
#[derive(Clone, Copy)]
struct Sample {
    /// Kernel receive time of the left feedback frame (s since the epoch).
    rx_s: f64,
    setpoint: Strokes,
    position_m: [f64; 2],
    force_n: [f64; 2],
}

/// Streams `signal` at 1 kHz and records what comes back.
fn stream(dev: &mut HisrigCanDevice<SocketCanTransport>, signal: &dyn Excitation) -> Vec<Sample> {
    let mut out = Vec::new();
    let start = clock::now_s();
    let mut deadline = start;
    let mut next_heartbeat = start;
    loop {
        deadline += 0.001;
        clock::sleep_until(deadline);
        let now = clock::now_s();
        let t = now - start;
        if t > signal.duration_s() {
            break;
        }
        let s = signal.sample(t).strokes;
        if now >= next_heartbeat {
            dev.heartbeat(ControllerState::Running).unwrap();
            next_heartbeat = now + 0.02;
        }
        dev.send_setpoints(&[
            ActuatorSetpoint {
                position_m: s.z_l_m,
                velocity_m_s: None,
            },
            ActuatorSetpoint {
                position_m: s.z_r_m,
                velocity_m_s: None,
            },
        ])
        .unwrap();
        let m = dev.poll(now);
        if let (Some(l), Some(r)) = (m.feedback[0], m.feedback[1]) {
            if let (Some(pl), Some(pr), Some(fl), Some(fr)) = (
                l.value.position_m,
                r.value.position_m,
                l.value.force_n,
                r.value.force_n,
            ) {
                let rx_s = l
                    .timestamp
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0.0, |d| d.as_secs_f64());
                out.push(Sample {
                    rx_s,
                    setpoint: s,
                    position_m: [pl, pr],
                    force_n: [fl, fr],
                });
            }
        }
    }
    out
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn setpoints_stream_and_forces_match_the_his_model() {
    let _bus = bus();
    // Capture the whole exchange with candump while it runs (can-utils).
    let log = tempfile_dir().join(format!("hisrig-candump-{}.log", std::process::id()));
    let mut candump = Command::new("candump")
        .args(["-L", &iface()])
        .stdout(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("candump (can-utils) is needed: tests/vcan-vm/setup installs it");
    std::thread::sleep(Duration::from_millis(200));

    let (_sim, mut dev) = enabled(Some(WIDE_WATCHDOGS));
    let signal = SteppedSine::new(Motion::Roll, 0.002, &[1.0], 2, 0.5).unwrap();
    let samples = stream(&mut dev, &signal);
    dev.command(CommandCode::Disable).unwrap();
    let received_forces: Vec<f64> = samples.iter().map(|s| s.force_n[0]).collect();
    std::thread::sleep(Duration::from_millis(300));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(candump.id() as i32, libc::SIGINT) };
    let _ = candump.wait();

    assert!(
        samples.len() > 1000,
        "only {} cycles with feedback",
        samples.len()
    );
    // The actuators follow: the position error stays within what 5 ms of delay
    // and a 40 Hz servo allow at 1 Hz, 2 mm (about 0.1 mm natively). The guest is
    // 20-35x slower and, on a loaded host, its simulated device runs late (up to
    // 0.6 mm seen), so this only checks that the actuators follow at all; the forces
    // against the model, below, are the real check.
    let mut errors: Vec<f64> = samples
        .iter()
        .skip(100)
        .map(|s| (s.position_m[0] - s.setpoint.z_l_m).abs())
        .collect();
    errors.sort_by(f64::total_cmp);
    let p95 = errors[errors.len() * 95 / 100];
    let worst_tracking = errors[errors.len() - 1];
    assert!(p95 < 1.0e-3, "position error p95 {p95} m");
    assert!(
        worst_tracking < 1.9e-3,
        "position error up to {worst_tracking} m"
    );
    // Roll: the sides move in opposition.
    let mid = &samples[samples.len() / 2];
    assert!(mid.position_m[0] * mid.position_m[1] <= 0.0);

    // Forces: the HIS model driven by the commanded motion gives the same peak
    // force as the prototype's load cells. At 1 Hz the 40 Hz servo passes the
    // amplitude unchanged and the unit is mostly elastic, so the 5 ms delay and the
    // 100 Hz load-cell filter change the peak by well under the tolerance. (The
    // guest delivers frames in bursts, so velocities rebuilt from received
    // positions would be noise: the commanded signal is the clean input.)
    let mut frames: Vec<(f64, f64)> = Vec::new();
    for s in &samples {
        if frames.last().is_none_or(|f| s.rx_s > f.0) {
            frames.push((s.rx_s, s.force_n[0]));
        }
    }
    let mut model = HisModel::new(&HisParams::default()).unwrap();
    let peak_model = model
        .run(&signal, 1000.0)
        .iter()
        .map(|r| r.output.f_l_n.abs())
        .fold(0.0, f64::max);
    let peak_measured = frames.iter().map(|f| f.1.abs()).fold(0.0, f64::max);
    assert!(
        peak_model > 2000.0,
        "roll at 2 mm should load the unit: model peak {peak_model} N"
    );
    assert!(
        (peak_measured / peak_model - 1.0).abs() < 0.15,
        "measured peak {peak_measured} N vs model {peak_model} N"
    );

    // The capture, decoded by cantools with the DBC, holds the forces we received.
    let out = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/decode_candump.py"
        ))
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../drivers/hisrig.dbc"
        ))
        .arg(&log)
        .output()
        .expect("python3 with cantools is needed (./run-tests installs it)");
    assert!(
        out.status.success(),
        "decoding the capture failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let decoded: Vec<f64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.parse().ok())
        .collect();
    assert!(
        decoded.len() >= received_forces.len() / 2,
        "capture has {} FEEDBACK_L forces",
        decoded.len()
    );
    // Every force the controller used appears in the capture, in order.
    let mut it = decoded.iter();
    let mut matched = 0;
    let mut last = f64::NAN;
    for f in &received_forces {
        if *f == last {
            continue; // the same frame seen by several polls
        }
        last = *f;
        if it.any(|d| d == f) {
            matched += 1;
        }
    }
    let distinct = {
        let mut v = received_forces.clone();
        v.dedup();
        v.len()
    };
    assert!(
        matched as f64 >= 0.99 * distinct as f64,
        "{matched} of {distinct} received forces found in the capture"
    );
    let _ = std::fs::remove_file(&log);
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn the_device_watchdog_trips_when_setpoints_stop() {
    let _bus = bus();
    let (_sim, mut dev) = enabled(None);
    // Heartbeats continue, setpoints stop: the 20 ms watchdog holds, ramps, faults.
    let m = wait_until(&mut dev, None, 5.0, |m| {
        m.status.is_some_and(|s| {
            s.value.state == DeviceState::Fault && s.value.faults.has(DeviceFaults::WATCHDOG)
        })
    })
    .expect("watchdog fault reported");
    assert!(m.status.is_some());
    assert!(dev.protocol_status().unwrap().value.setpoint_age_ms >= 20);
    // The watchdog fault clears only once setpoints flow again (its cause gone).
    wait_until(&mut dev, Some(zero()), 0.2, |_| false);
    dev.command(CommandCode::ClearFault).unwrap();
    let cleared = wait_until(&mut dev, Some(zero()), 5.0, |m| {
        state(m) == Some(DeviceState::Disabled)
    });
    assert!(
        cleared.is_some(),
        "fault did not clear to Disabled: last status {:?}",
        dev.measurements().status
    );
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn estop_wins_and_latches() {
    let _bus = bus();
    let (_sim, mut dev) = enabled(None);
    dev.command(CommandCode::EStop).unwrap();
    wait_until(&mut dev, Some(zero()), 2.0, |m| {
        state(m) == Some(DeviceState::EStop)
    })
    .expect("e-stop reported");
    dev.command(CommandCode::Enable).unwrap();
    let m = wait_until(&mut dev, Some(zero()), 0.5, |m| {
        state(m) != Some(DeviceState::EStop)
    });
    assert!(m.is_none(), "enable must not leave e-stop");
    dev.command(CommandCode::ClearFault).unwrap();
    wait_until(&mut dev, None, 5.0, |m| {
        state(m) == Some(DeviceState::Disabled)
    })
    .expect("clear fault leaves e-stop");
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn injected_faults_are_detected_by_the_controller() {
    let _bus = bus();
    let (_sim, mut dev) = enabled(None);
    let hold = Some(zero());
    let baseline = wait_until(&mut dev, hold, 1.0, |_| false).unwrap_or(*dev.measurements());
    let fault = |dev: &mut HisrigCanDevice<SocketCanTransport>, kind, active, value| {
        dev.send_message(&Message::SimFault {
            kind,
            active,
            value,
        })
        .unwrap();
    };

    // Corrupted CRCs are refused and counted.
    fault(&mut dev, SimFaultKind::CorruptCrc, true, 200_000);
    let m = wait_until(&mut dev, hold, 5.0, |m| {
        m.link.rx_bad_crc > baseline.link.rx_bad_crc + 20
    })
    .expect("bad CRCs counted");
    fault(&mut dev, SimFaultKind::CorruptCrc, false, 0);

    // Dropped frames show as counter gaps.
    fault(&mut dev, SimFaultKind::DropFrames, true, 200_000);
    let m2 = wait_until(&mut dev, hold, 5.0, |x| {
        x.link.rx_lost > m.link.rx_lost + 20
    })
    .expect("lost frames counted");
    fault(&mut dev, SimFaultKind::DropFrames, false, 0);

    // A force bias shows in the measured force at rest.
    let before = m2.feedback[0].and_then(|f| f.value.force_n).unwrap_or(0.0);
    fault(&mut dev, SimFaultKind::ForceBias, true, 2000);
    wait_until(&mut dev, hold, 5.0, |x| {
        x.feedback[0]
            .and_then(|f| f.value.force_n)
            .is_some_and(|f| (f - before - 2000.0).abs() < 300.0)
    })
    .expect("force bias visible");
    fault(&mut dev, SimFaultKind::ForceBias, false, 0);

    // Silence: feedback stops arriving (its receive time stops advancing).
    fault(&mut dev, SimFaultKind::Silence, true, 0);
    std::thread::sleep(Duration::from_millis(200));
    let quiet = wait_until(&mut dev, hold, 0.3, |_| false).unwrap_or(*dev.measurements());
    let last = quiet.feedback[0].unwrap().received_s;
    let later = wait_until(&mut dev, hold, 0.3, |_| false).unwrap_or(*dev.measurements());
    assert_eq!(
        later.feedback[0].unwrap().received_s,
        last,
        "a silent device sent feedback"
    );
}

/// `hisrig sweep --device can:IFACE` against `hisrig simdev` as another process: the
/// product's main job over the real CAN path, ending in a report whose measured
/// roll stiffness agrees with the HIS model (behaviour, not timing: the guest is
/// slow, so its watchdogs are wide and the loop runs at 500 Hz).
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn the_sweep_runs_over_can_against_simdev_and_reports() {
    let _bus = bus();
    let dir = std::env::temp_dir().join(format!("hisrig-vcan-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rig = dir.join("rig.toml");
    std::fs::write(
        &rig,
        format!(
            "[rig]\nrate_hz = 500.0\ndevice = \"can:{}\"\n[safety]\nfeedback_timeout_s = 0.1\n",
            iface()
        ),
    )
    .unwrap();
    let mut last = String::new();
    for attempt in 1..=3 {
        let _sim = Simdev::start(Some(WIDE_WATCHDOGS));
        {
            // Wait until the device answers before the sweep's 3 s arming window.
            let mut dev = controller();
            wait_until(&mut dev, None, 20.0, |m| m.status.is_some())
                .expect("the simulated device reports its status after start");
        }
        let out = dir.join(format!("run{attempt}"));
        let o = Command::new(hisrig_bin())
            .args(["sweep", "--config"])
            .arg(&rig)
            .args(["--motion", "roll", "--freqs", "1", "--cycles", "2", "--out"])
            .arg(&out)
            .output()
            .expect("hisrig sweep runs");
        last = format!(
            "{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        // A fault (4) when the guest stalls beyond the timeouts is the safety layer
        // doing its job, and a stall inside the analysed cycle leaves it without a
        // characterisation (the report says why); try again. Anything else must be
        // a completed run.
        let stalled_in_cycle = std::fs::read_to_string(out.join("summary.csv"))
            .is_ok_and(|s| s.contains("in the feedback"));
        if o.status.code() == Some(4) || (o.status.success() && stalled_in_cycle) {
            eprintln!("attempt {attempt} hit a guest stall:\n{last}");
            continue;
        }
        assert!(o.status.success(), "{last}");
        assert!(last.contains("run: Completed"), "{last}");
        assert!(last.contains("(0 dropped)"), "{last}");
        let summary = std::fs::read_to_string(out.join("summary.csv")).expect("summary.csv");
        let mut lines = summary.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 2, "{summary}");
        for r in &rows {
            assert_eq!(r[col("motion")], "roll");
            let k: f64 = r[col("k_storage_n_per_m")].parse().unwrap();
            let k_model: f64 = r[col("model_k_storage_n_per_m")].parse().unwrap();
            assert!(
                (k / k_model - 1.0).abs() < 0.05,
                "K' {k} against the model's {k_model}: {summary}"
            );
        }
        for f in ["run.mcap", "report.md", "hysteresis.png", "timing.png"] {
            assert!(out.join(f).exists(), "{f} missing");
        }
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    panic!("three sweeps over CAN faulted; the last:\n{last}");
}

/// Whether a faulted run's output shows the guest stalling rather than a fault of
/// the run itself: a staleness fault (feedback, status or pressures older than
/// their timeout) or a loop wake-up more than 90 ms late.
fn guest_stalled(output: &str) -> bool {
    let late_wake_up = output
        .lines()
        .find(|l| l.starts_with("wake-up latency"))
        .and_then(|l| l.split("max ").nth(1))
        .and_then(|m| m.split_whitespace().next())
        .and_then(|us| us.parse::<f64>().ok())
        .is_some_and(|us| us > 90_000.0);
    late_wake_up || output.contains(" ms old (limit ")
}

fn json_number(v: &serde_json::Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(|x| x.as_f64())
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

/// `hisrig hil crosswind --device can:IFACE` against `hisrig simdev` as another
/// process: the vehicle model in the real-time loop, one wheelset's HIS on the
/// simulated device over the real CAN path, reproducing the all-numerical
/// prediction. Behaviour, not timing: the guest runs the loop at 500 Hz with the
/// sweep test's wide watchdogs, and the device sends feedback at the loop's rate
/// (at its default 1 kHz the guest could not keep the device's process fed: its
/// feedback arrived 30-100 ms late and the runs faulted on stale feedback or
/// status). The scenario runs 12 s: past the gust's peak at 10 s, and (as in
/// rig/tests/hil_cli.rs) not 11 s, whose safe stop from the strokes held by the
/// mean wind reaches the 40 kN force limit and faults (natively too).
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn the_hil_crosswind_runs_over_can_against_simdev() {
    let _bus = bus();
    let dir = std::env::temp_dir().join(format!("hisrig-vcan-hil-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let device = format!("can:{}", iface());
    // The crosswind gust needs 16.4 mm of stroke (the front wheelset's right side).
    let rig_text = format!(
        "[rig]\nrate_hz = 500.0\ndevice = \"{device}\"\n\
         [safety]\nfeedback_timeout_s = 0.1\n\
         [safety.left]\nstroke_m = 0.025\n[safety.right]\nstroke_m = 0.025\n\
         {WIDE_WATCHDOGS}feedback_rate_hz = 500.0\n"
    );
    let rig = dir.join("rig.toml");
    std::fs::write(&rig, &rig_text).unwrap();
    // The model steps once per loop cycle: 2 ms for the 500 Hz loop.
    let scenario = dir.join("crosswind.toml");
    std::fs::write(
        &scenario,
        "[crosswind]\nstep_s = 0.002\nhistory_interval_s = 0.01\n",
    )
    .unwrap();
    let mut last = String::new();
    for attempt in 1..=3 {
        // The device gets the rig config's [simdev] and [his] (it ignores the rest).
        let _sim = Simdev::start(Some(&rig_text));
        {
            let mut dev = controller();
            wait_until(&mut dev, None, 20.0, |m| m.status.is_some())
                .expect("the simulated device reports its status after start");
        }
        let out = dir.join(format!("run{attempt}"));
        let started = std::time::Instant::now();
        let o = Command::new(hisrig_bin())
            .args(["hil", "crosswind", "--config"])
            .arg(&rig)
            .arg("--vehicle")
            .arg(&scenario)
            .args(["--device", &device, "--duration-s", "12", "--out"])
            .arg(&out)
            .output()
            .expect("hisrig hil runs");
        let took_s = started.elapsed().as_secs_f64();
        last = format!(
            "{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        eprintln!(
            "attempt {attempt}: hisrig hil took {took_s:.1} s, exit {:?}",
            o.status.code()
        );
        // A fault (4) when the guest stalls beyond the timeouts is the safety layer
        // doing its job; try again. Any other fault, or anything else, must not be.
        if o.status.code() == Some(4) && guest_stalled(&last) {
            eprintln!("attempt {attempt} hit a guest stall:\n{last}");
            continue;
        }
        assert!(o.status.success(), "{last}");
        assert!(last.contains("run: Completed"), "{last}");
        assert!(last.contains("(0 dropped)"), "{last}");
        let read = |name: &str| -> serde_json::Value {
            let text = std::fs::read_to_string(out.join(name))
                .unwrap_or_else(|e| panic!("{name}: {e}\n{last}"));
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"))
        };
        let hil = read("indices.json");
        let prediction = read("prediction.json");
        for key in ["/ui_max", "/roll_max_deg"] {
            let (h, p) = (json_number(&hil, key), json_number(&prediction, key));
            println!(
                "{key}: HIL {h:.4}, prediction {p:.4} ({:+.2} %)",
                (h / p - 1.0) * 100.0
            );
            assert!(
                (h / p - 1.0).abs() < 0.05,
                "{key}: HIL {h} against the prediction's {p}\n{last}"
            );
        }
        let tracking = json_number(&hil, "/tracking_rms_error_ratio");
        println!("tracking RMS error ratio {tracking:.4}; hisrig hil took {took_s:.1} s");
        assert!(
            tracking < 0.1,
            "tracking RMS error ratio {tracking}\n{last}"
        );
        // The recording names the device in its one canonical spelling.
        assert_eq!(
            hil.pointer("/hil/device").and_then(|d| d.as_str()),
            Some(format!("hisrig-can:{}", iface()).as_str()),
            "{hil} (asked for {device})"
        );
        assert!(out.join("run.mcap").is_file(), "run.mcap missing");
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    panic!("three HIL runs over CAN faulted on guest stalls; the last:\n{last}");
}

/// Unplugging the bus mid-sweep: `hisrig sweep --device hisrig-can:IFACE` runs
/// against `hisrig simdev`, the test brings the interface down (`ip link set
/// down`, as pulling the adapter does) while the rig moves, and the run must stop
/// as a fault whose first cause is "bus down": the transport's ENETDOWN reaches
/// the supervisor at once, before the feedback (0.1 s here) could go stale. The
/// recording keeps the bus state and the failed sends in `/loop/timing`.
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn unplugging_the_bus_mid_sweep_stops_the_run_with_bus_down() {
    let _bus = bus();
    let dir = std::env::temp_dir().join(format!("hisrig-vcan-unplug-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let rig = dir.join("rig.toml");
    std::fs::write(
        &rig,
        format!(
            "[rig]\nrate_hz = 500.0\ndevice = \"hisrig-can:{}\"\n[safety]\nfeedback_timeout_s = 0.1\n",
            iface()
        ),
    )
    .unwrap();
    // iproute2's ip where the PATH has it, else busybox's (the guest has both).
    let link = |state: &str| {
        let ok = ["ip", "/usr/sbin/ip", "/sbin/ip", "/bin/ip"]
            .iter()
            .any(|ip| {
                Command::new(ip)
                    .args(["link", "set", &iface(), state])
                    .status()
                    .is_ok_and(|s| s.success())
            })
            || Command::new("busybox")
                .args(["ip", "link", "set", &iface(), state])
                .status()
                .is_ok_and(|s| s.success());
        assert!(ok, "ip link set {} {state}", iface());
    };
    let mut last = String::new();
    for attempt in 1..=3 {
        let _sim = Simdev::start(Some(WIDE_WATCHDOGS));
        {
            let mut dev = controller();
            wait_until(&mut dev, None, 20.0, |m| m.status.is_some())
                .expect("the simulated device reports its status after start");
        }
        let out = dir.join(format!("run{attempt}"));
        let child = Command::new(hisrig_bin())
            .args(["sweep", "--config"])
            .arg(&rig)
            .args([
                "--motion", "roll", "--freqs", "1", "--cycles", "20", "--out",
            ])
            .arg(&out)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("hisrig sweep starts");
        // Arming takes well under a second natively; the guest is far slower.
        let started = clock::now_s();
        while clock::now_s() - started < 8.0 {
            std::thread::sleep(Duration::from_millis(100));
        }
        link("down");
        let o = child.wait_with_output().expect("hisrig sweep ends");
        link("up");
        last = format!(
            "{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let first_fault = last
            .lines()
            .find(|l| l.starts_with("fault at "))
            .unwrap_or("")
            .to_string();
        if !first_fault.contains("bus down") && guest_stalled(&last) {
            eprintln!("attempt {attempt}: the guest stalled before the unplug:\n{last}");
            continue;
        }
        assert_eq!(o.status.code(), Some(4), "{last}");
        assert!(
            first_fault.contains("bus down"),
            "first fault: {first_fault}\n{last}"
        );
        let events = std::fs::read_to_string(out.join("events.csv")).expect("events.csv");
        assert!(events.contains("bus down"), "{events}");
        assert!(out.join("run.mcap").exists());
        std::fs::remove_dir_all(&dir).ok();
        return;
    }
    panic!("three unplugged sweeps stalled first; the last:\n{last}");
}
