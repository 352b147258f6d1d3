//! `hisrig sweep --test fv` on the synthetic clock: the force-velocity
//! characteristic of the simulated unit against the HIS model's for the same
//! measured motion and against `hisrig model sweep`, both modes, and the bad
//! input it refuses before anything moves.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod sweep_support;
use sweep_support::hisrig;

/// Runs `hisrig sweep --synthetic-clock --test fv ARGS --out DIR/name`.
fn fv_run(dir: &Path, name: &str, args: &[&str]) -> (PathBuf, String) {
    let out = dir.join(name);
    let mut all = vec!["sweep", "--synthetic-clock", "--test", "fv"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = hisrig(&all);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    (out, stdout)
}

/// Rows of a CSV file as maps from the header's names.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    r.records()
        .map(|x| {
            header
                .iter()
                .cloned()
                .zip(x.unwrap().iter().map(str::to_string))
                .collect()
        })
        .collect()
}

fn num(row: &BTreeMap<String, String>, key: &str) -> f64 {
    row[key]
        .parse()
        .unwrap_or_else(|_| panic!("{key} = {} in {row:?}", row[key]))
}

/// Largest relative difference between the measured (sensors corrected) force at
/// peak velocity and the model's for the same measured motion, both directions,
/// with a floor of `floor_n` for the small forces at low velocity.
fn worst_against_model(rows: &[BTreeMap<String, String>], floor_n: f64) -> f64 {
    let mut worst = 0.0f64;
    for r in rows {
        for dir in ["extension", "compression"] {
            let m = num(r, &format!("corrected_force_{dir}_n"));
            let p = num(r, &format!("model_force_{dir}_n"));
            let d = (m - p).abs() / p.abs().max(floor_n);
            eprintln!(
                "{} {} {:.4} m/s {dir}: measured {m:.1} N, model {p:.1} N ({:.2} %)",
                r["motion"],
                r["cylinder"],
                num(r, "corrected_peak_velocity_m_s"),
                d * 100.0
            );
            worst = worst.max(d);
        }
    }
    worst
}

/// Freq mode (constant 5 mm, rising frequency), roll and heave: the points reach
/// the target velocities, the unit's force at peak velocity agrees with the HIS
/// model's for the same measured motion, and in heave (a near-linear damper,
/// where the force at peak velocity is K'' A) with `hisrig model sweep`.
#[test]
fn freq_mode_matches_the_model_in_both_motions() {
    let dir = tempfile::tempdir().unwrap();
    let velocities = [0.02, 0.1, 0.2];
    let (out, stdout) = fv_run(
        dir.path(),
        "fv",
        &["--fv-velocities", "0.02,0.1,0.2", "--cycles", "2"],
    );
    for f in [
        "fv.csv",
        "force_velocity.png",
        "fv_loops.png",
        "report.md",
        "summary.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing:\n{stdout}");
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("Force-velocity characteristic"), "{report}");
    let rows = read_csv(&out.join("fv.csv"));
    // 3 velocities x 2 motions x 2 cylinders.
    assert_eq!(rows.len(), 12, "{rows:?}");
    for r in &rows {
        let target = num(r, "target_velocity_m_s");
        assert!(
            velocities.iter().any(|v| (v - target).abs() < 1e-12),
            "{r:?}"
        );
        assert!((num(r, "nominal_amplitude_m") - 0.005).abs() < 1e-12);
        let v = num(r, "corrected_peak_velocity_m_s");
        assert!((v - target).abs() < 0.01 * target, "{r:?}");
        // Extension pushes, compression pulls.
        assert!(num(r, "corrected_force_extension_n") > 0.0, "{r:?}");
        assert!(num(r, "corrected_force_compression_n") < 0.0, "{r:?}");
    }
    // Measured here (synthetic clock, default unit and sensors): at most 1.75 %
    // (heave, right cylinder, 0.02 m/s: 329 N against 323 N), under 0.25 % from
    // 0.1 m/s up; the bar leaves room for the smallest forces.
    let worst = worst_against_model(&rows, 200.0);
    assert!(worst < 0.03, "worst {:.2} %", worst * 100.0);

    // Heave against `hisrig model sweep` at the same amplitude and frequencies:
    // the force at peak velocity of a linear unit is K'' A (the stroke is zero there).
    let freqs: Vec<String> = velocities
        .iter()
        .map(|v| format!("{}", v / (std::f64::consts::TAU * 0.005)))
        .collect();
    let model_out = dir.path().join("model");
    let o = hisrig(&[
        "model",
        "sweep",
        "--motion",
        "heave",
        "--amplitude-mm",
        "5",
        "--freqs",
        &freqs.join(","),
        "--cycles",
        "2",
        "--out",
        model_out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let model = read_csv(&model_out.join("summary.csv"));
    for (m, v) in model.iter().zip(velocities) {
        let k_loss_a = num(m, "k_loss_n_per_m") * num(m, "amplitude_m");
        let r = rows
            .iter()
            .find(|r| {
                r["motion"] == "heave"
                    && r["cylinder"] == "left"
                    && (num(r, "target_velocity_m_s") - v).abs() < 1e-12
            })
            .unwrap();
        for dir in ["extension", "compression"] {
            let f = num(r, &format!("corrected_force_{dir}_n")).abs();
            let d = (f - k_loss_a).abs() / k_loss_a;
            eprintln!(
                "heave {v} m/s {dir}: {f:.1} N against K''A = {k_loss_a:.1} N ({:.2} %)",
                d * 100.0
            );
            // Measured: at most 0.48 % (0.02 m/s compression).
            assert!(
                d < 0.015,
                "{v} m/s {dir}: {f} N against K''A = {k_loss_a} N"
            );
        }
    }
}

/// Amp mode (constant frequency, rising amplitude), heave: one sinusoid per
/// velocity at the frequency, the amplitude rising with the velocity.
#[test]
fn amp_mode_holds_the_frequency_and_raises_the_amplitude() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = fv_run(
        dir.path(),
        "amp",
        &[
            "--fv-mode",
            "amp",
            "--fv-freq-hz",
            "4",
            "--fv-velocities",
            "0.05,0.1,0.2",
            "--motion",
            "heave",
            "--cycles",
            "2",
        ],
    );
    let rows: Vec<_> = read_csv(&out.join("fv.csv"))
        .into_iter()
        .filter(|r| r["cylinder"] == "left")
        .collect();
    assert_eq!(rows.len(), 3);
    let mut last_a = 0.0;
    for r in &rows {
        assert_eq!(num(r, "freq_hz"), 4.0);
        let a = num(r, "nominal_amplitude_m");
        let v = num(r, "target_velocity_m_s");
        assert!(
            (a - v / (std::f64::consts::TAU * 4.0)).abs() < 1e-12,
            "{r:?}"
        );
        assert!(a > last_a);
        last_a = a;
    }
    let worst = worst_against_model(&rows, 200.0);
    assert!(worst < 0.03, "worst {:.2} %", worst * 100.0);
}

/// Bad input: refused with exit 2 before anything moves, naming the key or the
/// limit, and nothing written.
#[test]
fn beyond_the_envelope_or_the_bound_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 5] = [
        // The default unit's roll force passes 40 kN near 0.25 m/s.
        (
            &["--motion", "roll", "--fv-velocities", "0.3"],
            "safety.left.force_n = 40000",
        ),
        // 0.3 m/s at 2 mm is 23.9 Hz: 45 m/s^2.
        (
            &[
                "--motion",
                "heave",
                "--fv-amplitude-mm",
                "2",
                "--fv-velocities",
                "0.3",
            ],
            "safety.left.acceleration_m_s2 = 30",
        ),
        // 5 m/s at 5 mm is 159 Hz: beyond the loop's 50 Hz.
        (
            &["--fv-velocities", "5"],
            "sweep.fv_velocities_m_s[0] (--fv-velocities) = 5",
        ),
        (&["--fv-mode", "fast"], "sweep.fv_mode (--fv-mode) = fast"),
        (
            &["--fv-velocities", "0.1,-1"],
            "sweep.fv_velocities_m_s[1] (--fv-velocities) = -1",
        ),
    ];
    for (i, (args, want)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("bad{i}"));
        let mut all = vec!["sweep", "--synthetic-clock", "--test", "fv"];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = hisrig(&all);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(
            stderr.contains("test \"fv\"") || want.starts_with("sweep."),
            "{stderr}"
        );
        assert!(!out.exists(), "{args:?} wrote {}", out.display());
    }
}
