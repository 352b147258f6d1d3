//! `hisrig sweep` end to end on the in-process simulated device: the loop, the
//! safety layer and the MCAP recording, read back by Python's `mcap` package.

use std::process::Command;

mod sweep_support;
use sweep_support::{hisrig, sweep_until_not_stalled};

#[test]
fn a_short_sweep_runs_safely_and_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let (out, stdout) = sweep_until_not_stalled(
        dir.path(),
        &["--motion", "roll", "--freqs", "2", "--cycles", "1"],
    );
    assert!(stdout.contains("run: Completed"), "{stdout}");
    assert!(stdout.contains("wake-up latency: p50"), "{stdout}");
    assert!(stdout.contains("(0 dropped)"), "{stdout}");

    let mcap = out.join("run.mcap");
    let r = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../runtime/tests/read_mcap.py"
        ))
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
    // Frequencies the loop cannot represent (found tried as a new user would:
    // --freqs 1e9 once completed with an empty report).
    for (args, key) in [
        (
            &["--freqs", "1e9"][..],
            "sweep.freqs_hz (--freqs) = 1000000000",
        ),
        (&["--freqs", "1,60"][..], "sweep.freqs_hz (--freqs) = 60"),
        (&["--freqs", "0"][..], "sweep.freqs_hz (--freqs) = 0"),
        (
            &["--chirp", "0.5:100:10"][..],
            "sweep.chirp (--chirp) frequency = 100",
        ),
    ] {
        let mut all = vec!["sweep", "--out", out.to_str().unwrap()];
        all.extend_from_slice(args);
        let o = hisrig(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(key), "{args:?}: {err}");
        assert!(err.contains("must be in (0, 50] Hz"), "{args:?}: {err}");
        assert!(!out.exists());
    }
    let o = hisrig(&["sweep", "--device", "usb0", "--out", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--device = usb0: must be \"sim\""), "{err}");
    assert!(!out.exists());
}

#[test]
fn the_synthetic_clock_is_refused_for_a_device_that_runs_in_real_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = hisrig(&[
        "sweep",
        "--synthetic-clock",
        "--device",
        "can:vcan0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("rig.device = \"sim\""), "{err}");
    assert!(err.contains("hisrig-can:vcan0"), "{err}");
    assert!(!out.exists());
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, "[hpu]\nenabled = true\nport = \"/dev/ttyUSB0\"\n").unwrap();
    let o = hisrig(&[
        "sweep",
        "--synthetic-clock",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("hpu.enabled = true"), "{err}");
    assert!(!out.exists());
}
