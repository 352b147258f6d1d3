//! The MCAP recorder end to end: a clean 10 s run at 1 kHz in real time read back by the
//! Python `mcap` package and the Rust `mcap` crate (topics, schemas, counts, values,
//! metadata, zero drops), a faster-than-real-time push of 600,000 samples (10 minutes of
//! 1 kHz) that measures the write rate, and an empty recording.

mod record_support;

use std::time::Instant;

use hisrig_runtime::record::{self, RecorderConfig};
use record_support::{
    assert_message_matches, read_linear, read_with_python, synth, synth_event, wait_for_cycle,
    SAMPLE_TOPICS,
};
use serde_json::Value;

const RUN_START_UNIX_NS: u64 = 1_767_225_600_000_000_000; // 2026-01-01T00:00:00Z

fn config(path: &std::path::Path) -> RecorderConfig {
    let mut cfg = RecorderConfig::new(path)
        .with_metadata(
            "hisrig",
            [
                ("version", env!("CARGO_PKG_VERSION")),
                ("host", "test-host"),
                ("command_line", "hisrig run --program roll.toml"),
            ],
        )
        .with_metadata("config", [("toml", "[loop]\nrate_hz = 1000\n")])
        .with_metadata("his", [("toml", "[circuit]\nname = \"test\"\n")]);
    cfg.run_start_unix_ns = Some(RUN_START_UNIX_NS);
    cfg
}

fn meta<'a>(report: &'a Value, name: &str, key: &str) -> &'a str {
    report["metadata"][name][key]
        .as_str()
        .unwrap_or_else(|| panic!("metadata {name}.{key} missing: {}", report["metadata"]))
}

#[test]
fn realtime_1khz_for_10_s_drops_nothing_and_reads_back_in_python_and_rust() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let (mut tx, rec) = record::start::<()>(config(&path)).unwrap();
    let n: u64 = 10_000;
    let mut events = 0u64;
    let mut push_ns = Vec::with_capacity(n as usize);
    let t0 = Instant::now();
    for cycle in 0..n {
        wait_for_cycle(t0, cycle);
        if let Some(e) = synth_event(cycle) {
            assert!(tx.event(&e), "event queue full at cycle {cycle}");
            events += 1;
        }
        let s = synth(cycle).sample();
        let t = Instant::now();
        tx.push(&s);
        push_ns.push(t.elapsed().as_nanos() as u64);
    }
    let late_s = t0.elapsed().as_secs_f64() - (n - 1) as f64 * 1e-3;
    drop(tx);
    let sum = rec.finish().unwrap();
    push_ns.sort_unstable();
    println!(
        "1 kHz real time: {} samples in {:.2} s (ended {:.1} ms late), dropped {}, peak queue \
         {} samples, recorder busy {:.3} s = {:.1} % of the run, sustainable {:.0} samples/s, \
         push median {} ns, 99.9 % {} ns, longest {} ns (a shared machine), file {} bytes = \
         {:.2} MB per minute at 1 kHz",
        sum.samples_written,
        sum.elapsed_s,
        late_s * 1e3,
        sum.dropped,
        sum.peak_queue_samples,
        sum.busy_s,
        100.0 * sum.busy_s / sum.elapsed_s,
        sum.write_rate_samples_per_s(),
        push_ns[push_ns.len() / 2],
        push_ns[push_ns.len() * 999 / 1000],
        push_ns[push_ns.len() - 1],
        sum.bytes,
        sum.bytes as f64 / 1e6 / (n as f64 / 60_000.0),
    );
    assert_eq!(sum.dropped, 0, "the recorder fell behind at 1 kHz");
    assert_eq!(sum.samples_written, n);
    assert_eq!(sum.events_written, events);
    assert_eq!(sum.bytes, std::fs::metadata(&path).unwrap().len());

    // The Python mcap package, through the summary and index.
    let py = read_with_python(&path);
    assert_eq!(py["complete"], true, "{py}");
    assert_eq!(py["reader"], "SeekingReader");
    assert!(py["header"]["library"]
        .as_str()
        .unwrap()
        .starts_with("hisrig/"));
    let stats = &py["statistics"];
    assert_eq!(stats["message_count"].as_u64(), Some(5 * n + events));
    assert_eq!(stats["metadata_count"].as_u64(), Some(5));
    // A chunk closed every 0.5 s of loop time (plus the one with the channels).
    let chunks = stats["chunk_count"].as_u64().unwrap();
    assert!((19..=23).contains(&chunks), "{chunks} chunks for 10 s");
    assert_eq!(
        stats["message_start_time_ns"].as_u64(),
        Some(RUN_START_UNIX_NS)
    );
    assert_eq!(
        stats["message_end_time_ns"].as_u64(),
        Some(RUN_START_UNIX_NS + (n - 1) * 1_000_000)
    );
    for (topic, schema) in SAMPLE_TOPICS {
        let t = &py["topics"][topic];
        assert_eq!(t["count"].as_u64(), Some(n), "{topic}");
        assert_eq!(stats["channel_message_counts"][topic].as_u64(), Some(n));
        assert_eq!(t["schema_name"], schema);
        assert_eq!(t["schema_title"], schema);
        assert_eq!(t["schema_encoding"], "jsonschema");
        assert_eq!(t["message_encoding"], "json");
        assert_eq!(
            t["schema_violations"], 0,
            "{topic}: {}",
            t["violation_examples"]
        );
        assert_eq!(t["sequence_gaps"], 0, "{topic}");
        assert_eq!(t["log_time_backwards"], 0, "{topic}");
        assert_eq!(t["log_time_ne_publish_time"], 0, "{topic}");
        assert_eq!(t["first_sequence"], 0);
        assert_eq!(t["last_sequence"].as_u64(), Some(n - 1));
        assert_message_matches(topic, &t["first"], &synth(0));
        assert_message_matches(topic, &t["last"], &synth(n - 1));
        assert!(t["schema_fields"].as_array().unwrap().len() >= 8, "{topic}");
    }
    let ev = &py["topics"]["/safety/events"];
    assert_eq!(ev["count"].as_u64(), Some(events));
    assert_eq!(ev["schema_name"], "hisrig.SafetyEvent");
    assert_eq!(ev["schema_violations"], 0, "{}", ev["violation_examples"]);
    assert_eq!(ev["first"]["kind"], "info");
    assert_eq!(ev["first"]["text"], "segment 0 at 0.000 s");
    assert_eq!(ev["last"]["text"], "segment 4 at 9.000 s");
    assert_eq!(ev["last"]["cycle"], 9000);

    assert_eq!(meta(&py, "hisrig", "host"), "test-host");
    assert_eq!(
        meta(&py, "hisrig", "command_line"),
        "hisrig run --program roll.toml"
    );
    assert_eq!(meta(&py, "config", "toml"), "[loop]\nrate_hz = 1000\n");
    assert!(meta(&py, "his", "toml").contains("[circuit]"));
    assert_eq!(meta(&py, "recording", "samples_written"), n.to_string());
    assert_eq!(meta(&py, "recording", "events_written"), events.to_string());
    assert_eq!(meta(&py, "recording", "dropped"), "0");
    assert_eq!(meta(&py, "recording", "chunk_interval_s"), "0.5");
    assert_eq!(meta(&py, "recording", "missing_cycles"), "0");
    assert_eq!(
        meta(&py, "recording_start", "run_start_unix_ns"),
        RUN_START_UNIX_NS.to_string()
    );

    // The Rust mcap crate's linear reader.
    let lin = read_linear(&path);
    assert_eq!(lin.error, None);
    for (topic, _) in SAMPLE_TOPICS {
        assert_eq!(lin.counts.get(topic), Some(&n), "{topic}");
        assert_eq!(lin.gaps.get(topic), None, "{topic}");
    }
    assert_eq!(lin.counts.get("/safety/events"), Some(&events));
}

#[test]
fn faster_than_real_time_600k_samples_write_rate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("ten_minutes.mcap");
    let (mut tx, rec) = record::start::<()>(config(&path)).unwrap();
    let n: u64 = 600_000;
    let mut events = 0u64;
    let t0 = Instant::now();
    for cycle in 0..n {
        if let Some(e) = synth_event(cycle) {
            while !tx.event(&e) {
                std::thread::yield_now();
            }
            events += 1;
        }
        assert!(tx.push_wait(&synth(cycle).sample()));
    }
    drop(tx);
    let sum = rec.finish().unwrap();
    let wall_s = t0.elapsed().as_secs_f64();
    let rate = n as f64 / wall_s;
    println!(
        "recorder write rate: {n} samples (10 min of 1 kHz) in {wall_s:.2} s = {rate:.0} \
         samples/s = {:.0}x real time at 1 kHz (busy-time rate {:.0} samples/s); dropped {}; \
         file {:.1} MB = {:.2} MB per minute at 1 kHz ({} bytes)",
        rate / 1000.0,
        sum.write_rate_samples_per_s(),
        sum.dropped,
        sum.bytes as f64 / 1e6,
        sum.bytes as f64 / 1e6 / 10.0,
        sum.bytes,
    );
    assert_eq!(sum.dropped, 0);
    assert_eq!(sum.samples_written, n);
    assert_eq!(sum.events_written, events);
    assert!(
        rate > 2000.0,
        "the recorder writes {rate:.0} samples/s: less than twice the 1 kHz loop rate"
    );

    let bytes = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, 5 * n + events);
    for (id, count) in &stats.channel_message_counts {
        let topic = &summary.channels[id].topic;
        let want = if topic == "/safety/events" { events } else { n };
        assert_eq!(*count, want, "{topic}");
    }
    // 0.5 s of loop time per chunk: 1200 chunks for 600 s.
    assert!(
        (1199..=1202).contains(&summary.chunk_indexes.len()),
        "{} chunks",
        summary.chunk_indexes.len()
    );
    drop(bytes);
    let lin = read_linear(&path);
    assert_eq!(lin.error, None);
    for (topic, _) in SAMPLE_TOPICS {
        assert_eq!(lin.counts.get(topic), Some(&n), "{topic}");
        assert_eq!(lin.gaps.get(topic), None, "{topic}");
    }
}

#[test]
fn empty_recording_is_a_valid_file_with_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mcap");
    let (tx, rec) = record::start::<()>(config(&path)).unwrap();
    drop(tx);
    let sum = rec.finish().unwrap();
    assert_eq!(sum.samples_written, 0);
    let py = read_with_python(&path);
    assert_eq!(py["complete"], true, "{py}");
    assert_eq!(py["statistics"]["message_count"], 0);
    assert_eq!(py["statistics"]["channel_count"], 6);
    assert_eq!(py["statistics"]["schema_count"], 6);
    assert_eq!(meta(&py, "recording", "samples_written"), "0");
    assert_eq!(meta(&py, "hisrig", "host"), "test-host");
}
