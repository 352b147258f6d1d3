//! `hisrig sim` and `hisrig study` as a user runs them: the files, their keys, the
//! study's table, and bad input refused with exit code 2 before anything runs.

use std::process::Command;

fn hisrig(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

fn json(path: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn a_ride_run_writes_its_indices_history_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ride");
    let o = hisrig(&[
        "sim",
        "ride",
        "--type",
        "5",
        "--duration-s",
        "20",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = json(&out.join("indices.json"));
    let mean = v["nmv_mean_mps2"].as_f64().unwrap();
    let points = v["nmv_per_point_mps2"].as_array().unwrap();
    assert_eq!(points.len(), 33);
    let avg = points.iter().map(|p| p.as_f64().unwrap()).sum::<f64>() / 33.0;
    assert!((avg - mean).abs() < 1e-9 && mean > 0.0, "{mean} {avg}");
    assert_eq!(v["settings"]["duration_s"].as_f64(), Some(20.0));
    assert_eq!(v["config"], "type5");
    assert!(out.join("history.csv").exists());
    assert!(out.join("nmv_floor.png").exists());
}

#[test]
fn a_crosswind_run_writes_its_indices_history_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cw");
    let o = hisrig(&[
        "sim",
        "crosswind",
        "--type",
        "his",
        "--duration-s",
        "12",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v = json(&out.join("indices.json"));
    let ui = v["ui_max"].as_f64().unwrap();
    let roll = v["roll_max_deg"].as_f64().unwrap();
    assert!(ui > 0.0 && ui < 1.0 && roll > 0.0, "{v}");
    assert_eq!(v["settings"]["load_form"], "crosswind_speed");
    let history = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(history.starts_with("t_s,wind_mps,side_force_n,roll_rad,ui\n"));
    assert!(out.join("crosswind.png").exists());
}

#[test]
fn bad_input_is_refused_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x");
    for (args, needle) in [
        (vec!["sim", "ride", "--type", "10"], "--type = 10"),
        (
            vec!["sim", "ride", "--type", "5", "--duration-s", "3"],
            "ride.duration_s = 3",
        ),
        (vec!["study", "--jobs", "0"], "--jobs = 0"),
    ] {
        let mut all = args.clone();
        all.extend(["--out", out.to_str().unwrap()]);
        let o = hisrig(&all);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!out.exists());
    }
    let cfg = dir.path().join("bad.toml");
    std::fs::write(&cfg, "[ride]\nseed = 1\nlevel = \"medium\"\n").unwrap();
    let o = hisrig(&[
        "sim",
        "ride",
        "--type",
        "5",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("[ride]"));
}

#[test]
fn the_study_compares_every_type_with_type_5() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("short.toml");
    std::fs::write(&cfg, "[crosswind]\nduration_s = 12.0\n").unwrap();
    let out = dir.path().join("study");
    let o = hisrig(&[
        "study",
        "--ride-duration-s",
        "16",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(out.join("study.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some(
            "config,nmv_mean_mps2,ui_max,roll_max_deg,nmv_change_pct,ui_change_pct,roll_change_pct"
        )
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let names: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(
        names,
        ["type1", "type2", "type3", "type4", "type5", "type6", "type7", "type8", "type9", "his"]
    );
    let type5 = &rows[4];
    for c in 4..7 {
        assert_eq!(type5[c].parse::<f64>().unwrap(), 0.0, "{type5:?}");
    }
    // The HIS layout rolls less than the standard car (its purpose).
    assert!(rows[9][6].parse::<f64>().unwrap() < 0.0, "{:?}", rows[9]);
    for f in [
        "study_grid.png",
        "study_comparison.png",
        "study_nmv_floor.png",
        "study_roll.png",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    assert!(out.join("runs/his-ride/indices.json").exists());
}
