//! `hisrig model sweep` as a user runs it: files, headers, physics of the summary,
//! and refusals of bad input (exit code 2, nothing written).

use std::path::Path;
use std::process::{Command, Output};

fn hisrig(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn is_png(path: &Path) -> bool {
    std::fs::read(path)
        .map(|b| b.len() > 10_000 && b.starts_with(b"\x89PNG\r\n\x1a\n"))
        .unwrap_or(false)
}

/// Reads a CSV into its header and rows of fields.
fn read_csv(path: &Path) -> (String, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_sweep_writes_histories_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let o = hisrig(&[
        "model",
        "sweep",
        "--freqs",
        "0.5,2,8",
        "--cycles",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));

    let (header, rows) = read_csv(&out.join("timeseries.csv"));
    assert_eq!(
        header,
        "motion,freq_hz,t_s,z_l_m,z_r_m,f_l_n,f_r_n,p_ul_pa,p_ll_pa,p_ur_pa,p_lr_pa,p_g1_pa,p_g2_pa"
    );
    // Both motions, each frequency; time restarts at zero for each.
    for motion in ["roll", "heave"] {
        for freq in ["0.5", "2.0", "8.0"] {
            let seg: Vec<&Vec<String>> = rows
                .iter()
                .filter(|r| r[0] == motion && r[1] == freq)
                .collect();
            assert!(!seg.is_empty(), "{motion} {freq}");
            assert!(
                seg[0][2].parse::<f64>().unwrap() < 1e-3,
                "{motion} {freq} starts at {}",
                seg[0][2]
            );
        }
    }
    // Roll moves the sides in opposition, heave together.
    let roll = rows
        .iter()
        .find(|r| r[0] == "roll" && r[3].parse::<f64>().unwrap() > 1e-3)
        .unwrap();
    assert_eq!(
        roll[4].parse::<f64>().unwrap(),
        -roll[3].parse::<f64>().unwrap()
    );

    let (header, summary) = read_csv(&out.join("summary.csv"));
    assert_eq!(
        header,
        "motion,freq_hz,amplitude_m,peak_force_n,k_storage_n_per_m,k_loss_n_per_m,loss_angle_deg,energy_per_cycle_j"
    );
    assert_eq!(summary.len(), 6);
    let get = |motion: &str, freq: &str, col: usize| -> f64 {
        summary
            .iter()
            .find(|r| r[0] == motion && r[1] == freq)
            .unwrap()[col]
            .parse()
            .unwrap()
    };
    // Linearised per-side roll stiffness 4 gamma p_m A^2 / V_Gm for the defaults.
    let v_gm = 5.0e-4 * (4.0e6f64 / 6.5e6).powf(1.0 / 1.4);
    let k_roll = 4.0 * 1.4 * 6.5e6 * 4.32e-3f64.powi(2) / v_gm;
    assert!((get("roll", "0.5", 4) / k_roll - 1.0).abs() < 0.05);
    assert!(get("roll", "0.5", 6) < 20.0, "roll is elastic");
    assert!(get("heave", "2.0", 6) > 80.0, "heave is dissipative");
    for r in &summary {
        assert!((r[2].parse::<f64>().unwrap() - 0.002).abs() < 1e-6);
        assert!(r[7].parse::<f64>().unwrap() > 0.0, "passive: {r:?}");
    }

    for png in ["hysteresis.png", "first_cycle.png", "dynamic_stiffness.png"] {
        assert!(is_png(&out.join(png)), "{png}");
    }
    // The parameters used are recorded, and load back.
    let params = std::fs::read_to_string(out.join("params.toml")).unwrap();
    assert!(hisrig_model::his::HisParams::from_toml_str(&params).is_ok());
    assert!(String::from_utf8_lossy(&o.stdout).contains("run folder:"));
}

#[test]
fn a_parameter_file_changes_the_unit() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("soft.toml");
    // Twice the gas volume: half the roll stiffness.
    std::fs::write(&params, "[his]\ngas_volume_m3 = 1.0e-3\n").unwrap();
    let out = dir.path().join("run");
    let o = hisrig(&[
        "model",
        "sweep",
        "--motion",
        "roll",
        "--freqs",
        "0.5",
        "--cycles",
        "1",
        "--params",
        params.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (_, summary) = read_csv(&out.join("summary.csv"));
    assert_eq!(summary.len(), 1);
    let k: f64 = summary[0][4].parse().unwrap();
    let v_gm = 1.0e-3 * (4.0e6f64 / 6.5e6).powf(1.0 / 1.4);
    let k_roll = 4.0 * 1.4 * 6.5e6 * 4.32e-3f64.powi(2) / v_gm;
    assert!((k / k_roll - 1.0).abs() < 0.05, "{k} vs {k_roll}");
}

/// Bad input exits with 2, says which field, value and range, and writes nothing.
fn refused(args: &[&str], expect: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let mut all: Vec<&str> = vec!["model", "sweep"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = hisrig(&all);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    let err = stderr(&o);
    for e in expect {
        assert!(err.contains(e), "{args:?}: expected {e:?} in {err}");
    }
    assert!(!out.exists(), "{args:?} created the run folder");
}

#[test]
fn bad_arguments_name_the_field_value_and_range() {
    refused(
        &["--amplitude-mm", "-1"],
        &["--amplitude-mm = -1", "must be in (0,"],
    );
    refused(
        &["--amplitude-mm", "80"],
        &["--amplitude-mm = 80", "chamber"],
    );
    refused(&["--freqs", "0.5,600"], &["--freqs[1] = 600", "(0, 50] Hz"]);
    refused(&["--freqs", "1,nan"], &["--freqs[1] = NaN"]);
    refused(&["--cycles", "0"], &["--cycles = 0", "[1, 1000]"]);
    refused(&["--rate-hz", "10"], &["--rate-hz = 10", "[100, 20000]"]);
    refused(&["--fade-cycles", "0"], &["--fade-cycles = 0"]);
    refused(&["--motion", "pitch"], &["pitch"]);
}

#[test]
fn bad_parameter_files_name_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("[his]\npiston_area = 4e-3\n", "piston_area"),
        (
            "[his]\nbulk_modulus_pa = -1.5e9\n",
            "his.bulk_modulus_pa = -1.5e9: must be positive",
        ),
        (
            "[his]\ngas_precharge_pa = 7e6\n",
            "his.gas_precharge_pa = 7e6",
        ),
        (
            "[his]\nbulk_modulus_pa = nan\n",
            "his.bulk_modulus_pa = NaN",
        ),
        ("[rig]\n", "no [his] table"),
        ("[his\n", "TOML"),
    ];
    for (i, (text, expect)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("p{i}.toml"));
        std::fs::write(&path, text).unwrap();
        refused(
            &["--params", path.to_str().unwrap()],
            &[expect, path.to_str().unwrap()],
        );
    }
    refused(&["--params", "/nonexistent/his.toml"], &["cannot read"]);
}

#[test]
fn an_earlier_run_is_never_overwritten() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("summary.csv"), "precious").unwrap();
    let o = hisrig(&[
        "model",
        "sweep",
        "--freqs",
        "1",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("refusing to overwrite"));
    assert_eq!(
        std::fs::read_to_string(dir.path().join("summary.csv")).unwrap(),
        "precious"
    );
}

#[test]
fn reaching_a_physical_limit_warns_and_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    // 25 mm of roll empties the expanding side's accumulator (capacity about 17 mm).
    let o = hisrig(&[
        "model",
        "sweep",
        "--motion",
        "roll",
        "--amplitude-mm",
        "25",
        "--freqs",
        "0.5",
        "--cycles",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("exceeds this unit's roll capacity"), "{err}");
    assert!(err.contains("accumulator 2 empty"), "{err}");
    let run = std::fs::read_to_string(out.join("run.toml")).unwrap();
    assert!(
        run.contains("[[limit]]") && run.contains("accumulator 2 empty"),
        "{run}"
    );
}

#[test]
fn help_explains_the_sweep() {
    let o = hisrig(&["model", "sweep", "--help"]);
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    for word in [
        "--motion",
        "--amplitude-mm",
        "--freqs",
        "--cycles",
        "--params",
        "--rate-hz",
        "--out",
        "[his]",
    ] {
        assert!(help.contains(word), "{word} missing from help:\n{help}");
    }
}

/// The analysed cycle is found whatever the loop rate and frequency: found tried
/// as a new user would, 1.5 mm roll at 7 Hz and 5000 Hz once gave a NaN row (the
/// window of segment times fell short of the period by a rounding).
#[test]
fn the_analysed_cycle_is_found_between_samples() {
    let dir = tempfile::tempdir().unwrap();
    for (i, (amp, freq, rate)) in [
        ("1.5", "7", "5000"),
        ("2", "3.3", "3000"),
        ("1", "9.7", "700"),
    ]
    .into_iter()
    .enumerate()
    {
        let out = dir.path().join(format!("run{i}"));
        let o = hisrig(&[
            "model",
            "sweep",
            "--motion",
            "roll",
            "--amplitude-mm",
            amp,
            "--freqs",
            freq,
            "--rate-hz",
            rate,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let (_, rows) = read_csv(&out.join("summary.csv"));
        assert_eq!(rows.len(), 1);
        for field in &rows[0][2..] {
            let x: f64 = field.parse().unwrap();
            assert!(
                x.is_finite(),
                "{amp} mm {freq} Hz at {rate} Hz: {:?}",
                rows[0]
            );
        }
    }
}
