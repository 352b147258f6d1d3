//! A recording killed with SIGKILL keeps everything but the last chunk interval: a child
//! process (this test binary, re-run with an environment variable) records synthetic
//! samples at 1 kHz in real time and is killed after about 3 s; the truncated file is read
//! back with the Python `mcap` package (NonSeekingReader up to the truncation error) and
//! the Rust `mcap` crate's linear reader.

mod record_support;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hisrig_runtime::record::{self, RecorderConfig};
use record_support::{
    assert_message_matches, read_linear, read_with_python, synth, synth_event, wait_for_cycle,
    SAMPLE_TOPICS,
};

/// Set (to the MCAP path) only in the child process.
const CHILD_ENV: &str = "HISRIG_RECORD_KILL_CHILD";
const READY: &str = "HISRIG_RECORDING_STARTED";

/// The child's side of `sigkill_loses_at_most_the_last_chunk_interval`; returns at once
/// when run as an ordinary test.
#[test]
fn child_records_until_killed() {
    let Ok(path) = std::env::var(CHILD_ENV) else {
        return;
    };
    let cfg = RecorderConfig::new(&path)
        .with_metadata("hisrig", [("command_line", "record_kill child")])
        .with_metadata("config", [("toml", "[loop]\nrate_hz = 1000\n")]);
    let (mut tx, _rec) = record::start::<()>(cfg).unwrap();
    let t0 = Instant::now();
    // Bounded: 30 s if nobody kills us.
    for cycle in 0..30_000 {
        wait_for_cycle(t0, cycle);
        if let Some(e) = synth_event(cycle) {
            tx.event(&e);
        }
        tx.push(&synth(cycle).sample());
        if cycle == 0 {
            println!("{READY}");
            std::io::stdout().flush().unwrap();
        }
    }
    panic!("the child was not killed within 30 s");
}

#[test]
fn sigkill_loses_at_most_the_last_chunk_interval() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("killed.mcap");
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args([
            "child_records_until_killed",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    loop {
        match lines.next() {
            // libtest may print "test NAME ... " ahead of it on the same line.
            Some(Ok(line)) if line.trim_end().ends_with(READY) => break,
            Some(Ok(_)) => {}
            _ => {
                let status = child.wait().unwrap();
                panic!("the child ended before recording: {status}");
            }
        }
    }
    let started = Instant::now();
    // About 3 s, in the middle of a chunk interval (chunks close every 0.5 s from cycle 0).
    std::thread::sleep(Duration::from_millis(3250));
    let elapsed_s = started.elapsed().as_secs_f64();
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(!status.success());
    // At least the samples pushed up to (kill - 1 s) must be in the file.
    let want = ((elapsed_s - 1.0) * 1000.0).floor() as u64;
    let pushed = (elapsed_s * 1000.0) as u64 + 1;

    let bytes = std::fs::read(&path).unwrap();
    assert!(
        !matches!(mcap::Summary::read(&bytes), Ok(Some(_))),
        "the killed recording has a summary: it was not cut short"
    );
    drop(bytes);

    let py = read_with_python(&path);
    assert_eq!(py["complete"], false);
    assert_eq!(py["reader"], "NonSeekingReader");
    assert!(
        py["error"].is_string(),
        "the Python reader met no truncation error"
    );
    let lin = read_linear(&path);
    assert!(lin.error.is_some(), "the Rust linear reader met no error");
    println!(
        "killed after {:.3} s (~{pushed} samples pushed): file {} bytes; Python read {} \
         samples (error: {}); Rust linear read {} samples (error: {}); lost ~{} ms",
        elapsed_s,
        py["bytes"],
        py["topics"]["/rig/setpoint"]["count"],
        py["error"].as_str().unwrap(),
        lin.counts.get("/rig/setpoint").copied().unwrap_or(0),
        lin.error.as_deref().unwrap(),
        pushed.saturating_sub(lin.counts.get("/rig/setpoint").copied().unwrap_or(0)),
    );
    for (topic, schema) in SAMPLE_TOPICS {
        let t = &py["topics"][topic];
        let count = t["count"].as_u64().unwrap_or(0);
        assert!(
            count >= want,
            "{topic}: Python read {count} messages, want at least {want}"
        );
        assert_eq!(t["schema_name"], schema);
        assert_eq!(t["sequence_gaps"], 0);
        assert_eq!(t["schema_violations"], 0, "{}", t["violation_examples"]);
        assert_message_matches(topic, &t["first"], &synth(0));
        let last = t["last_sequence"].as_u64().unwrap();
        assert_eq!(last + 1, count, "{topic}: contiguous from cycle 0");
        assert_message_matches(topic, &t["last"], &synth(last));
        let rust = lin.counts.get(topic).copied().unwrap_or(0);
        assert!(
            rust >= want,
            "{topic}: Rust read {rust} messages, want at least {want}"
        );
        assert_eq!(lin.gaps.get(topic), None);
    }
    assert!(py["topics"]["/safety/events"]["count"].as_u64().unwrap() >= 2);
    let m = &py["metadata"];
    assert_eq!(m["hisrig"]["command_line"], "record_kill child");
    assert_eq!(m["config"]["toml"], "[loop]\nrate_hz = 1000\n");
    assert_eq!(m["recording_start"]["chunk_interval_s"], "0.5");
}
