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

/// Runs `hisrig hil crosswind` for 12 s with `extra` flags into `dir/<name>N`,
/// repeating a run the machine's stall faulted (at most twice); returns its folder.
fn crosswind(dir: &Path, cfg: &Path, name: &str, extra: &[&str]) -> std::path::PathBuf {
    let mut attempt = 0;
    loop {
        attempt += 1;
        let out = dir.join(format!("{name}{attempt}"));
        let mut args = vec![
            "hil",
            "crosswind",
            "--config",
            cfg.to_str().unwrap(),
            "--duration-s",
            "12",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = hisrig(&args);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() == Some(4) && attempt < 3 && machine_stalled(&stdout) {
            continue;
        }
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        return out;
    }
}

fn indices(run: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(run.join("indices.json")).unwrap()).unwrap()
}

#[test]
fn crosswind_in_the_loop_reproduces_the_numerical_run() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = rig_config(dir.path());
    let run = crosswind(dir.path(), &cfg, "ats", &[]);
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

    // Without compensation the actuators lag by the whole 11 ms: the indices of
    // this quasi-static gust hardly move, but the tracking error and the energy
    // the loop adds show it.
    let none = indices(&crosswind(
        dir.path(),
        &cfg,
        "none",
        &["--compensation", "none"],
    ));
    let (t_ats, t_none) = (
        number(&hil, "/tracking_rms_error_ratio"),
        number(&none, "/tracking_rms_error_ratio"),
    );
    assert!(t_none > 5.0 * t_ats, "tracking: none {t_none}, ats {t_ats}");
    let (e_ats, e_none) = (
        number(&hil, "/energy_added_ratio"),
        number(&none, "/energy_added_ratio"),
    );
    assert!(
        e_none > 0.03 && e_none > e_ats + 0.03,
        "energy: none {e_none}, ats {e_ats}"
    );
    assert!(number(&none, "/estimated_delay_s") > 0.009);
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

/// The ride in the loop: the sweep tests' tolerant timeouts, and limits for the
/// ride (its compensated command needs about 55 m/s^2, its biggest track event
/// about 25 kN at the prototype, whose simulated chambers may touch the
/// cavitation floor there).
const RIDE_CONFIG: &str = "[safety]\nfeedback_timeout_s = 0.1\npressure_min_pa = 1000.0\n\
    [safety.left]\nstroke_m = 0.025\nacceleration_m_s2 = 100.0\nforce_n = 60000.0\n\
    [safety.right]\nstroke_m = 0.025\nacceleration_m_s2 = 100.0\nforce_n = 60000.0\n\
    [simdev]\nwatchdog_s = 0.5\nheartbeat_timeout_s = 2.0\n";

#[test]
fn the_ride_in_the_loop_reproduces_the_numerical_comfort() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, RIDE_CONFIG).unwrap();
    let run = |name: &str, extra: &[&str]| -> serde_json::Value {
        let out = dir.path().join(name);
        let mut args = vec![
            "hil",
            "ride",
            "--config",
            cfg.to_str().unwrap(),
            "--duration-s",
            "20",
            // Two runs compared with each other: on the synthetic clock, so a loaded
            // machine cannot favour one (the real-time HIL is crosswind's test).
            "--synthetic-clock",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = hisrig(&args);
        assert!(
            o.status.success(),
            "{name}: {}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
        indices(&out)
    };
    let ats = run("ats", &[]);
    let none = run("none", &["--compensation", "none"]);
    for (name, r) in [("ats", &ats), ("none", &none)] {
        for key in ["nmv_mean_mps2", "roll_max_deg"] {
            let d = number(r, &format!("/versus_numerical/{key}/difference_ratio"));
            assert!(d.abs() < 0.03, "{name} {key}: {d}");
        }
    }
    // Compensation on tracks better and adds less energy.
    let t = |r: &serde_json::Value| number(r, "/tracking_rms_error_ratio");
    let e = |r: &serde_json::Value| number(r, "/energy_added_ratio");
    assert!(
        t(&none) > 1.2 * t(&ats),
        "tracking: none {}, ats {}",
        t(&none),
        t(&ats)
    );
    assert!(
        e(&none) > e(&ats) + 0.1,
        "energy: none {}, ats {}",
        e(&none),
        e(&ats)
    );
}

#[test]
fn the_energy_indicator_stops_the_loop_safely() {
    // Without compensation the ride's loop adds about 0.8 of the energy the
    // prototype absorbs; a stop threshold of 0.3 must end it as a fault.
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("rig.toml");
    let text =
        RIDE_CONFIG.to_string() + "[hil]\nenergy_warn_ratio = 0.1\nenergy_stop_ratio = 0.3\n";
    std::fs::write(&cfg, text).unwrap();
    let out = dir.path().join("run");
    let o = hisrig(&[
        "hil",
        "ride",
        "--config",
        cfg.to_str().unwrap(),
        "--compensation",
        "none",
        "--duration-s",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert_eq!(o.status.code(), Some(4), "{stdout}");
    assert!(
        stdout.contains("the loop added energy") && stdout.contains("past the limit 0.300"),
        "{stdout}"
    );
}

#[test]
fn a_ride_whose_compensated_command_is_too_fast_is_refused() {
    // The ride's strokes need about 30 m/s^2; the compensated command about twice
    // that, which the default limit (30) refuses before anything moves.
    let dir = tempfile::tempdir().unwrap();
    let cfg = rig_config(dir.path());
    let out = dir.path().join("run");
    let o = hisrig(&[
        "hil",
        "ride",
        "--config",
        cfg.to_str().unwrap(),
        "--duration-s",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("compensated command) needs") && err.contains("acceleration_m_s2 = 30"),
        "{err}"
    );
    assert!(!out.exists());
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

/// The commands the README and the book give for the built-in simulated device
/// (`--config rig/hil-sim.toml`) pass the pre-run checks and complete, over the
/// scenarios' full default length (on the synthetic clock: the checks and the
/// run are the same, only faster). With the defaults of a cautious physical rig
/// both were refused (16.4 mm of stroke; 55 m/s^2).
#[test]
fn the_shipped_simulated_rig_config_runs_both_scenarios_in_full() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/hil-sim.toml");
    for scenario in ["crosswind", "ride"] {
        let out = dir.path().join(scenario);
        let o = hisrig(&[
            "hil",
            scenario,
            "--config",
            shipped,
            "--synthetic-clock",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{scenario}: {stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(stdout.contains("run: Completed"), "{stdout}");
    }
}
