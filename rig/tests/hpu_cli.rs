//! `hisrig hpu` and `hisrig simhpu` over a pseudo-terminal pair made by socat: the
//! client against the simulated HPU and against an independent Modbus RTU server
//! built on Python's pymodbus (`tests/hpu_server.py`), a link cut detected within
//! the configured timeout, and `hisrig sweep` with `[hpu] enabled`: it arms only
//! with the HPU at pressure, and an HPU alarm mid-run ends in a safe stop.
//!
//! Nothing is skipped: without socat or pymodbus these tests fail, saying what to
//! install (`./run-tests` installs both).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

mod sweep_support;
use sweep_support::{hisrig, TOLERANT};

/// A child process killed when dropped.
struct Guard(Child);

impl Drop for Guard {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// A pseudo-terminal pair: the controller's end `a`, the HPU's end `b`.
struct Pty {
    socat: Guard,
    a: PathBuf,
    b: PathBuf,
}

fn pty(dir: &Path) -> Pty {
    let (a, b) = (dir.join("a"), dir.join("b"));
    let child = Command::new("socat")
        .arg("-d")
        .arg(format!("pty,raw,echo=0,link={}", a.display()))
        .arg(format!("pty,raw,echo=0,link={}", b.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| {
            panic!("socat is needed for the HPU tests ({e}): install it with `apt-get install -y socat` (./run-tests installs it)")
        });
    let socat = Guard(child);
    wait_for(
        Duration::from_secs(5),
        || a.exists() && b.exists(),
        "socat's pty links",
    );
    Pty { socat, a, b }
}

fn wait_for(limit: Duration, mut cond: impl FnMut() -> bool, what: &str) {
    let start = Instant::now();
    while !cond() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn simhpu(port: &Path, extra: &[&str]) -> Guard {
    Guard(
        Command::new(env!("CARGO_BIN_EXE_hisrig"))
            .args(["simhpu", "--port", port.to_str().unwrap()])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("hisrig simhpu runs"),
    )
}

fn pymodbus_server(port: &Path) -> Guard {
    let ok = Command::new("python3")
        .args(["-c", "import pymodbus, serial"])
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "python3 with pymodbus and pyserial is needed: python3 -m pip install 'pymodbus>=3.8,<3.9' pyserial (./run-tests installs them)"
    );
    Guard(
        Command::new("python3")
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/hpu_server.py"))
            .arg(port)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("python3 runs"),
    )
}

/// `hisrig hpu ARGS --port a`: (exit code, stdout + stderr).
fn hpu(pty: &Pty, args: &[&str]) -> (Option<i32>, String) {
    let mut all = vec!["hpu"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--port", pty.a.to_str().unwrap()]);
    let o = hisrig(&all);
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code(), text)
}

/// Polls `hisrig hpu status` until its output contains `what`.
fn status_until(pty: &Pty, what: &str) -> String {
    let start = Instant::now();
    loop {
        let (code, text) = hpu(pty, &["status"]);
        if code == Some(0) && text.contains(what) {
            return text;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no '{what}' in the HPU status:\n{text}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn status_start_stop_and_faults_against_the_simulated_hpu() {
    let dir = tempfile::tempdir().unwrap();
    let p = pty(dir.path());
    let _sim = simhpu(&p.b, &[]);
    let text = status_until(&p, "pump: off");
    assert!(text.contains("interlock: closed"), "{text}");
    assert!(text.contains("alarms: none"), "{text}");
    assert!(text.contains("NOT at pressure"), "{text}");

    let (code, text) = hpu(&p, &["start"]);
    assert_eq!(code, Some(0), "{text}");
    // Running as soon as 95 % is reached, then settling at the high level.
    status_until(&p, "pump: running");
    status_until(&p, "16.00 MPa, at pressure");

    // An open door stops the pump, and a start is refused while it is open.
    let (code, text) = hpu(&p, &["inject", "--fault", "door-open"]);
    assert_eq!(code, Some(0), "{text}");
    let text = status_until(&p, "pump: off");
    assert!(
        text.contains("interlock: OPEN (e-stop chain closed, door open)"),
        "{text}"
    );
    let (code, text) = hpu(&p, &["start"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("refused pump start"), "{text}");
    let (code, _) = hpu(&p, &["inject", "--fault", "filter-alarm"]);
    assert_eq!(code, Some(0));
    status_until(&p, "alarms: filter clogged");
    hpu(&p, &["inject"]);
    status_until(&p, "alarms: none");

    // Low pressure, then stop.
    let (code, text) = hpu(&p, &["start", "--pressure", "low"]);
    assert_eq!(code, Some(0), "{text}");
    status_until(&p, "5.00 MPa, NOT at pressure");
    let (code, text) = hpu(&p, &["stop"]);
    assert_eq!(code, Some(0), "{text}");
    status_until(&p, "pump: off");

    // Another unit id: the HPU stays quiet, the client says so.
    let (code, text) = hpu(&p, &["status", "--unit", "7"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("no reply from unit 7"), "{text}");
    // Bad input: exit 2, naming the option.
    let (code, text) = hpu(&p, &["status", "--baud", "5"]);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("--baud 5: must be in [1200, 921600]"),
        "{text}"
    );
}

#[test]
fn the_client_works_against_an_independent_pymodbus_server() {
    let dir = tempfile::tempdir().unwrap();
    let p = pty(dir.path());
    let _server = pymodbus_server(&p.b);
    let text = status_until(&p, "pump: off");
    assert!(text.contains("oil_temperature_c: 40.5"), "{text}");
    assert!(text.contains("interlock: closed"), "{text}");
    let (code, text) = hpu(&p, &["start"]);
    assert_eq!(code, Some(0), "{text}");
    let text = status_until(&p, "pump: running");
    assert!(text.contains("at pressure"), "{text}");
    assert!(text.contains("return_pressure_pa: 300000"), "{text}");
    let (code, text) = hpu(&p, &["stop"]);
    assert_eq!(code, Some(0), "{text}");
    status_until(&p, "pump: off");
}

/// Runs `hisrig hpu watch` on `port_a` and kills `victim` once it has seen the HPU;
/// returns the time from the kill to the watch's exit, and its output.
fn watch_and_cut(port_a: &Path, cfg: &Path, victim: &mut Guard) -> (Duration, String) {
    let mut watch = Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(["hpu", "watch", "--duration-s", "30", "--config"])
        .arg(cfg)
        .args(["--port", port_a.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(watch.stdout.take().unwrap());
    let mut seen = String::new();
    // The first status line ("t=... pump ...") means the link is up.
    loop {
        let mut line = String::new();
        if out.read_line(&mut line).unwrap() == 0 {
            panic!("watch ended before seeing the HPU: {seen}");
        }
        seen.push_str(&line);
        if line.starts_with("t=") {
            break;
        }
    }
    // Let a few polls go by, then cut the link mid-poll.
    std::thread::sleep(Duration::from_millis(730));
    let _ = victim.0.kill();
    let cut = Instant::now();
    let status = watch.wait().unwrap();
    let elapsed = cut.elapsed();
    let mut err = String::new();
    let _ = std::io::Read::read_to_string(&mut watch.stderr.take().unwrap(), &mut err);
    assert_eq!(status.code(), Some(1), "{seen}{err}");
    (elapsed, format!("{seen}{err}"))
}

#[test]
fn a_link_cut_is_detected_within_the_configured_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("rig.toml");
    std::fs::write(
        &cfg,
        "[hpu]\npoll_hz = 20.0\nreply_timeout_s = 0.1\nlink_timeout_s = 0.5\n",
    )
    .unwrap();
    // The pymodbus server killed mid-run.
    let p = pty(dir.path());
    let mut server = pymodbus_server(&p.b);
    status_until(&p, "pump: off");
    let (elapsed, text) = watch_and_cut(&p.a, &cfg, &mut server);
    assert!(text.contains("HPU link lost"), "{text}");
    eprintln!("pymodbus server killed: link loss reported after {elapsed:?} (timeout 0.5 s)");
    // Detected no earlier than the timeout allows for (the last status was at most
    // one poll period old at the cut), and not much later (the watch checks every 5 ms).
    assert!(elapsed >= Duration::from_millis(400), "{elapsed:?}");
    // Generous on a loaded machine: the age at detection itself is checked tightly
    // in the sweep test below.
    assert!(elapsed <= Duration::from_millis(900), "{elapsed:?}");
    drop(p);

    // socat itself killed under the simulated HPU.
    let dir2 = tempfile::tempdir().unwrap();
    let mut p = pty(dir2.path());
    let _sim = simhpu(&p.b, &[]);
    status_until(&p, "pump: off");
    let (elapsed, text) = watch_and_cut(&p.a.clone(), &cfg, &mut p.socat);
    assert!(text.contains("HPU link lost"), "{text}");
    eprintln!("socat killed: link loss reported after {elapsed:?} (timeout 0.5 s)");
    assert!(elapsed >= Duration::from_millis(400), "{elapsed:?}");
    assert!(elapsed <= Duration::from_millis(900), "{elapsed:?}");
}

fn events_csv(out: &Path) -> String {
    std::fs::read_to_string(out.join("events.csv")).unwrap_or_default()
}

#[test]
fn a_sweep_arms_only_with_hpu_pressure_and_stops_safely_on_an_hpu_alarm() {
    let dir = tempfile::tempdir().unwrap();
    let p = pty(dir.path());
    // The filter alarm 4 s after the pump first runs: mid-way through the 6 s sweep
    // below, which starts about half a second after the pump.
    let _sim = simhpu(&p.b, &["--fault-after", "filter-alarm@4"]);
    status_until(&p, "pump: off");
    let cfg = dir.path().join("rig.toml");
    std::fs::write(
        &cfg,
        format!(
            "{TOLERANT}[hpu]\nenabled = true\nport = \"{}\"\nlink_timeout_s = 0.5\n",
            p.a.display()
        ),
    )
    .unwrap();
    let sweep = |name: &str| {
        let out = dir.path().join(name);
        let o = hisrig(&[
            "sweep",
            "--config",
            cfg.to_str().unwrap(),
            "--motion",
            "roll",
            "--freqs",
            "1",
            "--cycles",
            "4",
            "--out",
            out.to_str().unwrap(),
        ]);
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        (o.status.code(), text, out)
    };

    // Pump off: the pre-run checks never pass, nothing moves; the reason is recorded.
    let (code, text, out) = sweep("off");
    assert_eq!(code, Some(6), "{text}");
    let events = events_csv(&out);
    assert!(
        events.contains("HPU at pressure, interlock closed (first: HPU supply pressure 0.00 MPa below 12.00 MPa)"),
        "{events}\n{text}"
    );
    assert!(!events.contains("idle -> armed"), "{events}");

    // At pressure: it arms and runs, until the alarm stops it safely.
    let (code, text) = hpu(&p, &["start"]);
    assert_eq!(code, Some(0), "{text}");
    status_until(&p, "at pressure");
    let (code, text, out) = sweep("alarm");
    assert_eq!(code, Some(4), "{text}");
    assert!(text.contains("HPU alarm (bits 0x0001)"), "{text}");
    assert!(
        text.contains("polls answered, 0 failed; last: pump running"),
        "{text}"
    );
    let events = events_csv(&out);
    for step in [
        "idle -> armed",
        "armed -> running",
        "running -> fault",
        "HPU alarm (bits 0x0001)",
    ] {
        assert!(events.contains(step), "no '{step}' event:\n{events}");
    }
    // The HPU's state is in the recording, cycle by cycle, read by Python's mcap:
    // it armed at pressure, and the alarm bit is there at the end.
    let py = Command::new("python3")
        .args([
            "-c",
            "import sys, json\nfrom mcap.reader import make_reader\n\
             r = make_reader(open(sys.argv[1], 'rb'))\n\
             m = [json.loads(x.data) for _, _, x in r.iter_messages(topics=['/hpu/status'])]\n\
             print(json.dumps({'n': len(m), 'p_max': max(x['supply_pressure_pa'] for x in m), 'alarms': m[-1]['alarms'], 'age': max(x['status_age_s'] for x in m)}))",
        ])
        .arg(out.join("run.mcap"))
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();
    assert!(v["n"].as_u64().unwrap() > 1000, "{v}");
    assert!(v["p_max"].as_f64().unwrap() > 12e6, "{v}");
    assert_eq!(v["alarms"].as_u64(), Some(1), "{v}");
    assert!(v["age"].as_f64().unwrap() < 0.5, "{v}");
}

#[test]
fn a_link_cut_during_a_sweep_is_a_fault_within_the_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let p = pty(dir.path());
    let mut server = pymodbus_server(&p.b);
    status_until(&p, "pump: off");
    let (code, text) = hpu(&p, &["start"]);
    assert_eq!(code, Some(0), "{text}");
    status_until(&p, "at pressure");
    let cfg = dir.path().join("rig.toml");
    std::fs::write(
        &cfg,
        format!(
            "{TOLERANT}[hpu]\nenabled = true\nport = \"{}\"\nlink_timeout_s = 0.5\n",
            p.a.display()
        ),
    )
    .unwrap();
    let out = dir.path().join("run");
    let sweep = Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(["sweep", "--config", cfg.to_str().unwrap()])
        .args(["--motion", "roll", "--freqs", "1", "--cycles", "3"])
        .args(["--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The run folder appears just before the loop starts; arming takes a few
    // tenths of a second, the program 5 s: cut the link 1.5 s into it.
    wait_for(
        Duration::from_secs(20),
        || out.join("run.mcap").exists(),
        "the sweep's start",
    );
    std::thread::sleep(Duration::from_millis(1500));
    let _ = server.0.kill();
    let o = sweep.wait_with_output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(o.status.code(), Some(4), "{text}");
    let events = events_csv(&out);
    assert!(events.contains("armed -> running"), "{events}");
    // The fault names the link and the status's age when it was seen: the first
    // loop cycle past the timeout (plus a stall of the machine, at most).
    let age_ms: f64 = events
        .split("HPU link lost: status ")
        .nth(1)
        .and_then(|r| r.split(" ms old").next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no HPU link fault in the events:\n{events}"));
    eprintln!("sweep: HPU link loss raised at a status age of {age_ms} ms (limit 500 ms)");
    assert!((500.0..600.0).contains(&age_ms), "{age_ms} ms");
    assert!(text.contains("a fault stopped the run"), "{text}");
}

#[test]
fn simulated_link_silence_is_seen_as_a_lost_link() {
    let dir = tempfile::tempdir().unwrap();
    let p = pty(dir.path());
    let _sim = simhpu(&p.b, &[]);
    status_until(&p, "pump: off");
    let (code, text) = hpu(&p, &["inject", "--silence-ms", "1500"]);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = hpu(&p, &["status"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("no reply from unit 1 within 0.1 s"), "{text}");
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, "[hpu]\nlink_timeout_s = 0.5\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(["hpu", "watch", "--duration-s", "3", "--config"])
        .arg(&cfg)
        .args(["--port", p.a.to_str().unwrap()])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{text}");
    assert!(text.contains("HPU link lost"), "{text}");
    // After the silence the HPU answers again.
    std::thread::sleep(Duration::from_millis(1600));
    status_until(&p, "pump: off");
}
