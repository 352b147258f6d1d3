//! `hisrig sweep` end to end on the in-process simulated device: the loop, the
//! safety layer and the MCAP recording, read back by Python's `mcap` package.

use std::process::Command;

fn hisrig(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

/// Timeouts wide enough for the multi-millisecond stalls of a shared virtual
/// machine (cyclictest sees up to ~100 ms here); the defaults (5 ms feedback,
/// 20 ms device watchdog) are what a rig PC should meet.
const TOLERANT: &str = "[safety]\nfeedback_timeout_s = 0.1\n\
                        [simdev]\nwatchdog_s = 0.5\nheartbeat_timeout_s = 2.0\n";

#[test]
fn a_short_sweep_runs_safely_and_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, TOLERANT).unwrap();
    // A stall of the whole machine longer than the timeouts (seen here, rarely) is
    // a fault the safety layer must catch; then the run is repeated, at most twice.
    let mut attempt = 0;
    let (out, stdout) = loop {
        attempt += 1;
        let out = dir.path().join(format!("run{attempt}"));
        let o = hisrig(&[
            "sweep",
            "--config",
            cfg.to_str().unwrap(),
            "--motion",
            "roll",
            "--freqs",
            "2",
            "--cycles",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() == Some(4) && attempt < 3 && machine_stalled(&stdout) {
            eprintln!("attempt {attempt}: the machine stalled and the run faulted safely; repeating\n{stdout}");
            continue;
        }
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        break (out, stdout);
    };
    assert!(stdout.contains("run: Completed"), "{stdout}");
    assert!(stdout.contains("wake-up latency: p50"), "{stdout}");
    assert!(stdout.contains("(0 dropped)"), "{stdout}");

    let mcap = out.join("run.mcap");
    let r = Command::new("python3")
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/read_mcap.py"))
        .arg(&mcap)
        .output()
        .expect("python3 with mcap is needed (./run-tests installs it)");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&r.stdout).unwrap();
    let topics = &summary["topics"];
    let n = topics["/rig/measured"]["count"].as_u64().unwrap();
    // 2 Hz, 1 cycle plus fades = 1.5 s of program, plus arming and the stop.
    assert!(n > 1500, "{n} samples");
    for t in [
        "/rig/setpoint",
        "/his/pressures",
        "/rig/state",
        "/loop/timing",
    ] {
        assert_eq!(topics[t]["count"].as_u64(), Some(n), "{t}");
    }
    // Every safety event, read with the mcap package's own reader.
    let events = Command::new("python3")
        .args([
            "-c",
            "import sys, json\nfrom mcap.reader import make_reader\n\
             r = make_reader(open(sys.argv[1], 'rb'))\n\
             [print(json.loads(m.data)['text']) for _, _, m in r.iter_messages(topics=['/safety/events'])]",
        ])
        .arg(&mcap)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&events.stdout);
    for step in [
        "idle -> armed",
        "armed -> running",
        "running -> stopping",
        "run ended: Completed",
    ] {
        assert!(
            text.contains(step),
            "no '{step}' event in the recording:\n{text}"
        );
    }
    assert!(out.join("config.toml").exists());
}

/// Whether the run's wake-up latency shows a stall beyond the tolerant timeouts.
fn machine_stalled(stdout: &str) -> bool {
    stdout
        .lines()
        .find(|l| l.starts_with("wake-up latency"))
        .and_then(|l| l.split("max ").nth(1))
        .and_then(|m| m.split_whitespace().next())
        .and_then(|us| us.parse::<f64>().ok())
        .is_some_and(|us| us > 90_000.0)
}

#[test]
fn a_sweep_the_envelope_cannot_follow_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // 10 mm at 8 Hz needs 0.5 m/s and 25 m/s^2... beyond the default 0.5 m/s.
    let o = hisrig(&[
        "sweep",
        "--amplitude-mm",
        "12",
        "--freqs",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("safety.left.velocity_m_s"), "{err}");
    assert!(!out.exists());
    let o = hisrig(&["sweep", "--device", "usb0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("rig.device = usb0"));
    assert!(!out.exists());
}
