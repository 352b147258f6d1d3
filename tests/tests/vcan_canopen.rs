//! hisrig's CANopen against an independent peer written from the standard on
//! Python's `canopen` package (tests/canopen-peer/), both directions, on a real
//! vcan interface: the Python master commissions and drives `hisrig simdev
//! --protocol canopen`, and `hisrig sweep --device canopen:IFACE` drives the
//! Python drive emulator. The two Python peers also run against each other, over
//! vcan and (on the host, without CAN) on python-can's in-process virtual bus, so a
//! failure against hisrig is not a failure of the peers themselves.
//!
//! Needs vcan: run through `tests/vcan-vm/run` (`./run-tests` does), which runs
//! these natively on a host with vcan and in a QEMU guest otherwise. Needs
//! `python3` with `canopen` 2.4.1 (`./run-tests` installs it). The guest is 20-35x
//! slower, so the Python peers run SYNC at 50-100 Hz, the checks are on
//! behaviour, and the rates and missed TPDOs are printed, never asserted.

use hisrig_tests::vcan::{bus, hisrig_bin, iface};
use std::path::PathBuf;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A script of tests/canopen-peer/.
fn peer(script: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("canopen-peer")
        .join(script)
}

/// `python3 SCRIPT ARGS...`, without writing `__pycache__` into the work tree.
fn python(script: &str, args: &[&str]) -> Command {
    let mut cmd = Command::new("python3");
    cmd.arg(peer(script))
        .args(args)
        .env("PYTHONDONTWRITEBYTECODE", "1")
        .stdin(Stdio::null());
    cmd
}

fn temp_path(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("hisrig-canopen-{}-{name}", std::process::id()))
}

/// A background process (the drive emulator, `hisrig simdev`) whose output goes
/// to a file, stopped with SIGTERM when dropped.
struct Background {
    what: &'static str,
    child: Child,
    log: PathBuf,
}

impl Background {
    fn start(what: &'static str, mut cmd: Command) -> Background {
        let log = temp_path(&format!("{}.log", what.replace(' ', "-")));
        let file = std::fs::File::create(&log).expect("log file");
        let err = file.try_clone().expect("log file");
        let child = cmd
            .stdout(Stdio::from(file))
            .stderr(Stdio::from(err))
            .spawn()
            .unwrap_or_else(|e| panic!("{what} starts: {e}"));
        Background { what, child, log }
    }

    fn output(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Waits until the output holds `text` (the process is ready).
    fn wait_for(&mut self, text: &str, timeout_s: f64) {
        let start = Instant::now();
        while !self.output().contains(text) {
            if let Ok(Some(status)) = self.child.try_wait() {
                panic!(
                    "{} ended ({status}) before saying {text:?}:\n{}",
                    self.what,
                    self.output()
                );
            }
            if start.elapsed().as_secs_f64() > timeout_s {
                panic!(
                    "{} did not say {text:?} within {timeout_s} s:\n{}",
                    self.what,
                    self.output()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Panics with its output if it has ended.
    fn assert_running(&mut self) {
        if let Ok(Some(status)) = self.child.try_wait() {
            panic!("{} ended ({status}):\n{}", self.what, self.output());
        }
    }

    /// Stops it (SIGTERM) and returns everything it printed.
    fn stop(mut self) -> String {
        self.terminate();
        let out = self.output();
        let _ = std::fs::remove_file(&self.log);
        out
    }

    fn terminate(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            // SAFETY: sending a signal to our own child process.
            unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        }
        let _ = self.child.wait();
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        self.terminate();
    }
}

/// tests/canopen-peer/drive_emulator.py on the test interface, once it listens.
fn drive_emulator() -> Background {
    let mut emulator =
        Background::start("drive emulator", python("drive_emulator.py", &[&iface()]));
    // Importing canopen and parsing three EDS files takes seconds in the guest.
    emulator.wait_for("drive emulator: nodes 1, 2, 3 on", 60.0);
    emulator
}

/// The master peer's JSON summary: its last line that is a JSON object.
fn summary_of(o: &Output) -> Option<serde_json::Value> {
    let stdout = String::from_utf8_lossy(&o.stdout);
    let last = stdout.lines().rev().find(|l| l.starts_with('{'))?;
    serde_json::from_str(last).ok()
}

/// Whether a failed master peer run shows the guest stalling rather than a fault
/// of either side: the peer saw a SYNC more than 100 ms (five periods) late, or a
/// drive stopped on a late RPDO (EMCY 0x8250) or on the following error (0x8611)
/// that late setpoints make.
fn peer_stalled(summary: &serde_json::Value) -> bool {
    let late = summary
        .pointer("/master_lag_ms/max")
        .and_then(|v| v.as_f64())
        .is_some_and(|ms| ms > 100.0);
    let emcy = summary["emcy"].as_array().is_some_and(|list| {
        list.iter().any(|e| {
            e.as_str()
                .is_some_and(|t| t.contains("EMCY 0x8250") || t.contains("EMCY 0x8611"))
        })
    });
    late || emcy
}

/// Runs the master peer (`extra` after the usual arguments, SYNC at 50 Hz)
/// against the nodes `start` brings up, up to three times when the guest stalls;
/// returns the successful run's summary and everything both sides printed.
fn master_peer_against(
    start: impl Fn() -> Background,
    extra: &[&str],
) -> (serde_json::Value, String) {
    let mut last = String::new();
    for attempt in 1..=3 {
        let nodes = start();
        let mut args = vec![
            iface(),
            "--sync-hz".into(),
            "50".into(),
            // The guest stalls for tens of ms now and then: the nodes watch the
            // master with a wide consumer time.
            "--consumer-heartbeat-ms".into(),
            "1000".into(),
        ];
        args.extend(extra.iter().map(|a| a.to_string()));
        let o = python(
            "master_peer.py",
            &args.iter().map(String::as_str).collect::<Vec<_>>(),
        )
        .output()
        .expect("python3 runs");
        let what = nodes.what;
        let others = nodes.stop();
        last = format!(
            "{}\n{}\n--- {what} ---\n{others}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        let summary = summary_of(&o);
        if o.status.success() {
            let summary = summary.unwrap_or_else(|| panic!("no JSON summary:\n{last}"));
            assert_eq!(summary["ok"], true, "{last}");
            return (summary, last);
        }
        if summary.as_ref().is_some_and(peer_stalled) {
            eprintln!("attempt {attempt} hit a guest stall:\n{last}");
            continue;
        }
        panic!("the master peer failed ({}):\n{last}", o.status);
    }
    panic!("three master peer runs hit guest stalls; the last:\n{last}");
}

/// The peers against each other in one process on python-can's in-process
/// virtual bus: the host-side check that needs no CAN at all. In the guest, the
/// next test runs the same pair over vcan instead.
#[test]
fn the_python_peers_agree_on_a_virtual_bus() {
    if std::env::var_os("HISRIG_VCAN_GUEST").is_some() {
        println!("runs on the host; the guest runs the peers over vcan instead");
        return;
    }
    let o = python("selftest.py", &[])
        .output()
        .expect("python3 with canopen is needed (./run-tests installs canopen==2.4.1)");
    let all = format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        o.status.success(),
        "the self-test failed ({}):\n{all}",
        o.status
    );
    let summary = summary_of(&o).unwrap_or_else(|| panic!("no JSON summary:\n{all}"));
    assert_eq!(summary["ok"], true, "{all}");
    assert!(
        summary["tpdo1_received"]["3"]
            .as_u64()
            .is_some_and(|n| n > 50),
        "{summary}"
    );
    println!("{all}");
}

/// The Python master against the Python drive emulator, as two processes on vcan:
/// both peers work over SocketCAN in the guest before either meets hisrig.
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn the_python_master_drives_the_python_drive_emulator_over_vcan() {
    let _bus = bus();
    let (summary, all) = master_peer_against(drive_emulator, &[]);
    for line in [
        "drive emulator: ",
        "node 1: 402 switched on -> operation enabled",
        "node 2: 402 switched on -> operation enabled",
        "node 3: NMT OPERATIONAL -> STOPPED",
    ] {
        assert!(all.contains(line), "no {line:?} in the output:\n{all}");
    }
    println!("{all}\nrates: {summary}");
}

/// (a) The Python master (scan, DCF download, PDO mapping read back, NMT, SYNC,
/// CiA 402 through RPDOs, TPDOs read) against `hisrig simdev --protocol canopen`
/// as another process.
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn the_python_master_commissions_and_drives_hisrig_simdev() {
    let _bus = bus();
    let config = temp_path("simdev.toml");
    // The simulated device's own watchdogs, wide enough for the guest's stalls
    // (watchdog_s is the drives' RPDO watchdog; the master's heartbeat is watched
    // per 0x1016, which the master peer widens with --consumer-heartbeat-ms).
    std::fs::write(
        &config,
        "[simdev]\nwatchdog_s = 0.5\nheartbeat_timeout_s = 2.0\n",
    )
    .unwrap();
    let simdev = || {
        let mut cmd = Command::new(hisrig_bin());
        cmd.args([
            "simdev",
            "--protocol",
            "canopen",
            "--can",
            &iface(),
            "--config",
        ])
        .arg(&config);
        let mut sim = Background::start("hisrig simdev", cmd);
        std::thread::sleep(Duration::from_secs(1));
        sim.assert_running();
        sim
    };
    // The master peer scans until every node answers (its --boot-timeout-s).
    let (summary, all) = master_peer_against(simdev, &["--boot-timeout-s", "30"]);
    println!("{all}\nrates: {summary}");
    let _ = std::fs::remove_file(&config);
}

/// Whether a faulted run's output shows the guest stalling rather than a fault of
/// the run itself (as in vcan_rig.rs): a staleness fault or a loop wake-up more
/// than 90 ms late.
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

/// (b) `hisrig sweep --device canopen:IFACE` (start-up by SDO with the master's own
/// PDO mapping, NMT, SYNC, CiA 402, a short roll sweep, the report) against the
/// Python drive emulator, whose spring and damper the report must measure. The
/// loop runs at 100 Hz, the lowest rate the rig config takes, with heartbeat and
/// PDO timeouts wide enough for the guest.
#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn hisrig_sweep_over_canopen_drives_the_python_drive_emulator() {
    let _bus = bus();
    let dir = temp_path("sweep");
    std::fs::create_dir_all(&dir).unwrap();
    let rig = dir.join("rig.toml");
    std::fs::write(
        &rig,
        format!(
            "[rig]\nrate_hz = 100.0\ndevice = \"canopen:{}\"\n\
             [safety]\nfeedback_timeout_s = 0.1\n\
             [canopen]\nmaster_heartbeat_ms = 50\nmaster_heartbeat_timeout_ms = 1000\n\
             node_heartbeat_ms = 100\nnode_heartbeat_timeout_ms = 1000\n\
             pdo_timeout_cycles = 20\nsdo_timeout_s = 2.0\nboot_timeout_s = 10.0\n\
             state_timeout_s = 2.0\n\
             [canopen.left]\nnode = 1\n[canopen.right]\nnode = 2\n[canopen.forces]\nnode = 3\n",
            iface()
        ),
    )
    .unwrap();
    let mut last = String::new();
    for attempt in 1..=3 {
        let emulator = drive_emulator();
        let out = dir.join(format!("run{attempt}"));
        let o = Command::new(hisrig_bin())
            .args(["sweep", "--config"])
            .arg(&rig)
            .args(["--motion", "roll", "--freqs", "1", "--cycles", "2", "--out"])
            .arg(&out)
            .output()
            .expect("hisrig sweep runs");
        let emulated = emulator.stop();
        last = format!(
            "{}\n{}\n--- drive emulator ---\n{emulated}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        if o.status.code() == Some(4) && guest_stalled(&last) {
            eprintln!("attempt {attempt} hit a guest stall:\n{last}");
            continue;
        }
        assert!(o.status.success(), "{last}");
        assert!(last.contains("run: Completed"), "{last}");
        for f in ["summary.csv", "report.md", "run.mcap"] {
            assert!(out.join(f).exists(), "{f} missing\n{last}");
        }
        // The emulator's rods carry a spring of 200 N/mm and a damper of 5 N/(mm/s):
        // at 1 Hz, K' = 200 N/mm and K'' = 5 x 2 pi = 31.4 N/mm, on both sides.
        let summary = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        let mut lines = summary.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
        let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len(), 2, "{summary}");
        for r in &rows {
            let k: f64 = r[col("k_storage_n_per_m")].parse().unwrap();
            let k_loss: f64 = r[col("k_loss_n_per_m")].parse().unwrap();
            assert!(
                (k / 200e3 - 1.0).abs() < 0.05,
                "K' {k} N/m, the emulator's spring is 200e3: {summary}"
            );
            let c = 5e3 * std::f64::consts::TAU;
            assert!(
                (k_loss / c - 1.0).abs() < 0.2,
                "K'' {k_loss} N/m, the emulator's damper gives {c}: {summary}"
            );
        }
        for line in [
            "node 1: 402 switched on -> operation enabled",
            "node 2: 402 switched on -> operation enabled",
            "node 3: NMT PRE-OPERATIONAL -> OPERATIONAL",
        ] {
            assert!(
                last.contains(line),
                "the emulator did not print {line:?}:\n{last}"
            );
        }
        println!("{last}\n{summary}");
        let _ = std::fs::remove_dir_all(&dir);
        return;
    }
    panic!("three sweeps over CANopen faulted on guest stalls; the last:\n{last}");
}
