//! `hisrig hil` end to end on the in-process simulated device: the crosswind
//! scenario in the loop reproduces the all-numerical prediction, the recording
//! replays to the loop's own model states, and bad input or a scenario beyond the
//! rig's envelope is refused before anything moves.

mod sweep_support;

use std::path::Path;

use sweep_support::{hisrig, machine_stalled, TOLERANT};

/// The tolerant timeouts of the sweep tests, and strokes the crosswind gust needs
/// (the front wheelset's right stroke reaches 16.4 mm).
fn rig_config(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("rig.toml");
    let text =
        format!("{TOLERANT}[safety.left]\nstroke_m = 0.025\n[safety.right]\nstroke_m = 0.025\n");
    std::fs::write(&p, text).unwrap();
    p
}

fn number(v: &serde_json::Value, path: &str) -> f64 {
    v.pointer(path)
        .and_then(|x| x.as_f64())
        .unwrap_or_else(|| panic!("{path} missing in {v}"))
}

#[test]
fn crosswind_in_the_loop_reproduces_the_numerical_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = rig_config(dir.path());
    let mut attempt = 0;
    let run = loop {
        attempt += 1;
        let out = dir.path().join(format!("run{attempt}"));
        let o = hisrig(&[
            "hil",
            "crosswind",
            "--config",
            cfg.to_str().unwrap(),
            "--duration-s",
            "12",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() == Some(4) && attempt < 3 && machine_stalled(&stdout) {
            continue;
        }
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        break out;
    };
    let read = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(run.join(name)).unwrap()).unwrap()
    };
    let hil = read("indices.json");
    let num = read("prediction.json");
    for key in ["/ui_max", "/roll_max_deg"] {
        let (h, n) = (number(&hil, key), number(&num, key));
        assert!(
            (h / n - 1.0).abs() < 0.03,
            "{key}: HIL {h} against numerical {n}"
        );
    }
    // The keys of `hisrig sim`, and the HIL's own.
    for key in [
        "/scenario",
        "/settings/duration_s",
        "/tracking_rms_error_ratio",
        "/tracking_peak_error_ratio",
        "/estimated_delay_s",
    ] {
        assert!(hil.pointer(key).is_some(), "{key} missing");
    }
    assert!(number(&hil, "/tracking_rms_error_ratio") < 0.05);
    // The report's replay of the model with the recorded forces is the loop's model.
    assert!(number(&hil, "/hil/replay_roll_difference_rad") < 1e-12);
    assert_eq!(number(&hil, "/hil/window_s/1"), 12.0);
    for f in ["report.md", "tracking.png", "crosswind.png", "run.mcap"] {
        assert!(run.join(f).is_file(), "{f}");
    }
    // `hisrig report` recognises the run and gives the same indices.
    let again = dir.path().join("again");
    let o = hisrig(&[
        "report",
        run.join("run.mcap").to_str().unwrap(),
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let re: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(again.join("indices.json")).unwrap())
            .unwrap();
    assert_eq!(number(&re, "/ui_max"), number(&hil, "/ui_max"));
}

#[test]
fn a_scenario_beyond_the_envelope_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // The default strokes (15 mm) are too short for the gust.
    let o = hisrig(&[
        "hil",
        "crosswind",
        "--duration-s",
        "12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("safety.right.stroke_m = 0.015") && err.contains("nothing moved"),
        "{err}"
    );
    assert!(!out.exists(), "no run folder for a refused run");
}

#[test]
fn bad_flags_are_named() {
    for (args, want) in [
        (
            vec!["--physical-wheelset", "5"],
            "--physical-wheelset: hil.physical_wheelset = 5",
        ),
        (
            vec!["--compensation", "smith"],
            "--compensation = smith: must be none, poly or ats",
        ),
        (
            vec!["--duration-s", "0.5"],
            "--duration-s: crosswind.duration_s = 0.5",
        ),
    ] {
        let mut all = vec!["hil", "crosswind"];
        all.extend(args);
        let o = hisrig(&all);
        assert_eq!(o.status.code(), Some(2), "{all:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{all:?}: {err}");
    }
}
