//! `hisrig sweep --multisine` on the synthetic clock: the report's multisine
//! figures against the stepped sine at the same frequencies and RMS stroke, the
//! files it writes, and the bad input it refuses.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod sweep_support;
use sweep_support::hisrig;

/// The bar's multisine: 8 lines, 0.5 to 8 Hz, 10 s of periods, 2 mm RMS.
const MULTISINE: &str = "0.5:8:8:10";
const RMS_MM: f64 = 2.0;

/// Runs `hisrig sweep --synthetic-clock ARGS --out DIR/name`; returns the run
/// folder and the standard output.
fn synthetic(dir: &Path, name: &str, args: &[&str]) -> (PathBuf, String) {
    let out = dir.join(name);
    let mut all = vec!["sweep", "--synthetic-clock"];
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
    row[key].parse().unwrap()
}

/// (motion, freq) -> (K', K'') of the left cylinder, sensors corrected, N/m.
fn left_stiffness(rows: &[BTreeMap<String, String>]) -> BTreeMap<(String, u64), (f64, f64)> {
    rows.iter()
        .filter(|r| r["cylinder"] == "left")
        .map(|r| {
            (
                (
                    r["motion"].clone(),
                    (num(r, "freq_hz") * 1000.0).round() as u64,
                ),
                (
                    num(r, "corrected_k_storage_n_per_m"),
                    num(r, "corrected_k_loss_n_per_m"),
                ),
            )
        })
        .collect()
}

/// The bar: a 10 s multisine (0.5-8 Hz, 2 mm RMS) against the stepped sine at
/// the same frequencies (the multisine's lines) and the same RMS stroke (2.83 mm
/// peak). Heave, where the unit is a near-linear damper, must agree within 3 %;
/// roll, where the default unit's damping depends on the amplitude, is measured
/// and printed, and the report's distortion estimate must flag it.
#[test]
fn multisine_against_the_stepped_sine_at_the_same_rms_stroke() {
    let dir = tempfile::tempdir().unwrap();
    let (ms_dir, ms_out) = synthetic(
        dir.path(),
        "multisine",
        &["--multisine", MULTISINE, "--multisine-rms-mm", "2"],
    );
    assert!(
        ms_out.contains("multisine roll: 5 periods of 2.000 s"),
        "{ms_out}"
    );
    let ms_rows = read_csv(&ms_dir.join("multisine.csv"));
    assert_eq!(
        ms_rows.len(),
        2 * 2 * 8,
        "2 motions x 2 cylinders x 8 lines"
    );
    let ms = left_stiffness(&ms_rows);
    let freqs: Vec<f64> = ms_rows
        .iter()
        .filter(|r| r["motion"] == "roll" && r["cylinder"] == "left")
        .map(|r| num(r, "freq_hz"))
        .collect();
    assert_eq!(freqs, [0.5, 1.0, 1.5, 2.0, 2.5, 3.5, 5.5, 8.0]);
    let list = freqs
        .iter()
        .map(f64::to_string)
        .collect::<Vec<_>>()
        .join(",");
    let peak_mm = (RMS_MM * 2f64.sqrt()).to_string();
    let (ss_dir, _) = synthetic(
        dir.path(),
        "stepped",
        &["--freqs", &list, "--amplitude-mm", &peak_mm],
    );
    let ss = left_stiffness(&read_csv(&ss_dir.join("summary.csv")));

    println!(
        "multisine {MULTISINE} at {RMS_MM} mm RMS against the stepped sine at {peak_mm} mm peak \
         (left cylinder, sensors corrected)"
    );
    println!(
        "{:<6} {:>7} {:>11} {:>11} {:>8} {:>11} {:>11} {:>8} {:>9}",
        "motion", "freq", "K' ms", "K' ss", "dK' %", "K'' ms", "K'' ss", "dK'' %", "dK/|K| %"
    );
    let mut worst = BTreeMap::new();
    for motion in ["roll", "heave"] {
        for &f in &freqs {
            let key = (motion.to_string(), (f * 1000.0).round() as u64);
            let (a, b) = (ms[&key], ss[&key]);
            let d_storage = (a.0 - b.0) / b.0;
            let d_loss = (a.1 - b.1) / b.1;
            // Against |K*|: the fair measure for a component near zero (heave K').
            let d_abs = (a.0 - b.0).hypot(a.1 - b.1) / b.0.hypot(b.1);
            println!(
                "{motion:<6} {f:>7.3} {:>11.4} {:>11.4} {:>8.2} {:>11.4} {:>11.4} {:>8.2} {:>9.2}",
                a.0 / 1e6,
                b.0 / 1e6,
                100.0 * d_storage,
                a.1 / 1e6,
                b.1 / 1e6,
                100.0 * d_loss,
                100.0 * d_abs
            );
            let w: &mut (f64, f64) = worst.entry(motion).or_default();
            w.0 = w.0.max(d_loss.abs());
            w.1 = w.1.max(d_abs);
        }
    }
    println!("worst |dK''| and |dK*|/|K*|: {worst:?}");
    // Heave: a near-linear damper, so the best linear approximation is the
    // describing function: within the 3 % bar (K'' itself, and K* as a whole).
    let heave = worst["heave"];
    assert!(heave.0 < 0.03 && heave.1 < 0.03, "heave: {heave:?}");
    // Roll: the default unit's damping depends on the amplitude, so a line of a
    // multisine (whose damping is set by the whole signal's velocity) is not a
    // sine of the same frequency alone. The report must say the unit is
    // nonlinear there: force at the non-excited bins well above heave's.
    let md = std::fs::read_to_string(ms_dir.join("report.md")).unwrap();
    assert!(md.contains("## Multisine"), "{md}");
    let odd = |motion: &str| -> f64 {
        let s = md.split(&format!("### {motion} (")).nth(1).unwrap();
        let s = s.split("odd bins ").nth(1).unwrap();
        s.split_whitespace().next().unwrap().parse().unwrap()
    };
    println!(
        "force at the non-excited odd bins: roll {} %, heave {} %",
        odd("roll"),
        odd("heave")
    );
    assert!(odd("roll") > 5.0 * odd("heave"), "{md}");
    assert!(ms_dir.join("multisine.png").metadata().unwrap().len() > 10_000);
}

/// A multisine run: its lines on standard output with the rig time, both
/// cylinders in `multisine.csv` close to the model's, no stepped-sine rows.
#[test]
fn a_multisine_run_writes_its_own_files_and_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let (out, stdout) = synthetic(
        dir.path(),
        "run",
        &["--motion", "heave", "--multisine", "1:8:4:3"],
    );
    // 3 periods of 1 s, 1 s fades: 5 s of rig time.
    assert!(
        stdout.contains(
            "multisine heave: 3 periods of 1.000 s at 2.00 mm RMS, first discarded; rig time 5.0 s"
        ),
        "{stdout}"
    );
    let rows = read_csv(&out.join("multisine.csv"));
    assert_eq!(rows.len(), 2 * 4);
    for r in &rows {
        assert!(num(r, "k_loss_n_per_m") > 0.0, "{r:?}");
        assert!(num(r, "noise_rel").is_finite() && num(r, "distortion_rel").is_finite());
        assert!((num(r, "model_k_loss_n_per_m") / num(r, "k_loss_n_per_m") - 1.0).abs() < 0.05);
    }
    assert_eq!(read_csv(&out.join("summary.csv")).len(), 0);

    // The same recording cut short: the report says the periods are not all
    // there, row by row, instead of making figures up.
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let rep = dir.path().join("rep");
    let o = hisrig(&[
        "report",
        cut.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert!(
        stdout.contains("(not analysed: the recording does not cover the 3 periods"),
        "{stdout}"
    );
    let rows = read_csv(&rep.join("multisine.csv"));
    assert_eq!(rows.len(), 2, "one row per cylinder saying why: {rows:?}");
    assert!(rows
        .iter()
        .all(|r| r["note"].starts_with("measured: the recording does not cover")));
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(
        md.contains("left cylinder not analysed: the recording does not cover"),
        "{md}"
    );
}

#[test]
fn bad_multisines_are_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    for (args, want) in [
        (
            &["--multisine", "0.5:100:8:10"][..],
            "sweep.multisine (--multisine) frequency = 100: must be in (0, 50] Hz",
        ),
        (&["--multisine", "0.5:8:10"][..], "must be F0:F1:N:DURATION"),
        (
            &["--multisine", "0.5:8:x:10"][..],
            "must be F0:F1:N:DURATION",
        ),
        (
            &["--multisine", "0.5:8:8:4"][..],
            "duration_s = 4: must be at least 3 periods",
        ),
        (
            &["--multisine", "0.5:2:8:10"][..],
            "lines = 8: only 4 distinct bins",
        ),
        (
            &["--multisine", "0.5:8:8:10", "--multisine-rms-mm", "0"][..],
            "sweep.multisine_rms_mm = 0: must be positive",
        ),
        (
            &["--multisine", "0.5:8:8:10", "--multisine-rms-mm", "40"][..],
            "safety.left.stroke_m",
        ),
    ] {
        let mut all = vec!["sweep", "--synthetic-clock", "--out", out.to_str().unwrap()];
        all.extend_from_slice(args);
        let o = hisrig(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}");
    }
    let o = hisrig(&[
        "sweep",
        "--multisine",
        "0.5:8:8:10",
        "--freqs",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot be used with"));
    // In a config, a chirp and a multisine together are refused by name.
    let cfg = dir.path().join("rig.toml");
    std::fs::write(
        &cfg,
        "[sweep]\nchirp = \"0.5:8:10\"\nmultisine = \"0.5:8:8:10\"\n",
    )
    .unwrap();
    let o = hisrig(&[
        "sweep",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("sweep.multisine = 0.5:8:8:10: cannot be given with sweep.chirp"),
        "{err}"
    );
    assert!(!out.exists());
}
