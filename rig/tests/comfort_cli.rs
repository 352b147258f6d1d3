//! `hisrig comfort nmv` as a user runs it on measured floor accelerations: the
//! figures of a known signal, the JSON output, and refusals of bad files (exit
//! code 2, a message naming the problem).

use std::f64::consts::{SQRT_2, TAU};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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

/// Rows of (t, ax, ay, az): 1 Hz sines of peak 0.3, 0.5 and 0.8 m/s^2 at `fs`
/// for `duration_s`, the vertical one on top of gravity as an accelerometer
/// reads it.
fn sine_rows(fs: f64, duration_s: f64) -> Vec<[f64; 4]> {
    (0..(fs * duration_s).round() as usize)
        .map(|i| {
            let t = i as f64 / fs;
            let s = (TAU * t).sin();
            [t, 0.3 * s, 0.5 * s, 9.81 + 0.8 * s]
        })
        .collect()
}

fn csv_text(header: &str, rows: &[[f64; 4]]) -> String {
    let mut text = format!("{header}\n");
    for r in rows {
        writeln!(text, "{:.6},{:.9},{:.9},{:.9}", r[0], r[1], r[2], r[3]).unwrap();
    }
    text
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const HEADER: &str = "t_s,ax_mps2,ay_mps2,az_mps2";

/// Expected figures of [`sine_rows`], by hand: at exactly 1 Hz the standards
/// reference tabulates |Wd| = 1.011, |Wb-EN| = 0.3911, |Wb-ISO| = 0.3853; a sine
/// of peak A has RMS A / sqrt 2 in every whole-cycle 5 s block, so a_95 = |W| A /
/// sqrt 2, and gravity is removed by the 0.4 Hz high-pass.
fn expected(wb_factor: f64) -> [f64; 4] {
    let ax = 1.011 * 0.3 / SQRT_2;
    let ay = 1.011 * 0.5 / SQRT_2;
    let az = wb_factor * 0.8 / SQRT_2;
    [6.0 * (ax * ax + ay * ay + az * az).sqrt(), ax, ay, az]
}

fn json_figures(o: &Output) -> (serde_json::Value, [f64; 4]) {
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is JSON");
    let get = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("key {k} in {v}"));
    let figures = [
        get("nmv"),
        get("ax95_mps2"),
        get("ay95_mps2"),
        get("az95_mps2"),
    ];
    (v, figures)
}

fn assert_close(got: [f64; 4], want: [f64; 4]) {
    for (g, w) in got.iter().zip(want) {
        // The table's 4 figures: 0.1 %; the CSV's 9 decimals add nothing visible.
        assert!((g / w - 1.0).abs() < 1e-3, "{got:?} vs {want:?}");
    }
}

#[test]
fn a_sine_record_gives_the_hand_computed_nmv() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(
        dir.path(),
        "acc.csv",
        &csv_text(HEADER, &sine_rows(1000.0, 30.0)),
    );
    let p = path.to_str().unwrap();

    let o = hisrig(&["comfort", "nmv", "--input", p, "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (v, figures) = json_figures(&o);
    assert_close(figures, expected(0.3911));
    assert_eq!(v["wb"], "en");
    // 30 s less the 10 s discarded: 4 blocks of 5 s.
    assert_eq!(v["windows"], 4);
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 1);

    let o = hisrig(&["comfort", "nmv", "--input", p, "--json", "--wb", "iso"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (v, figures) = json_figures(&o);
    assert_close(figures, expected(0.3853));
    assert_eq!(v["wb"], "iso");

    // Text output: the same N_MV, its verbal class and the three a_95.
    let o = hisrig(&["comfort", "nmv", "--input", p]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains(&format!("N_MV   {:8.3}", expected(0.3911)[0])),
        "{out}"
    );
    for key in ["a_x95", "a_y95", "a_z95", "4 blocks of 5 s", "(medium)"] {
        assert!(out.contains(key), "{key} in {out}");
    }
}

#[test]
fn extra_columns_in_any_order_and_a_500_hz_record_are_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let mut text = String::from("az_mps2, t_s ,speed_kmh,ay_mps2,ax_mps2\n");
    for r in sine_rows(500.0, 20.0) {
        writeln!(text, "{},{},350,{},{}", r[3], r[0], r[2], r[1]).unwrap();
    }
    let path = write(dir.path(), "acc.csv", &text);
    let o = hisrig(&[
        "comfort",
        "nmv",
        "--input",
        path.to_str().unwrap(),
        "--json",
        "--discard-s",
        "5",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (v, figures) = json_figures(&o);
    assert_eq!(v["windows"], 3);
    // At 500 Hz the digital weightings are within 0.13 % of the analogue at 1 Hz.
    let want = expected(0.3911);
    for (g, w) in figures.iter().zip(want) {
        assert!((g / w - 1.0).abs() < 2.5e-3, "{figures:?} vs {want:?}");
    }
}

/// Runs `hisrig comfort nmv` on a file with `text`, expects exit 2 and an error
/// message containing every one of `needles`.
fn refused(text: &str, extra: &[&str], needles: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "acc.csv", text);
    let mut args = vec!["comfort", "nmv", "--input", path.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = hisrig(&args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{needles:?}: {err}");
    assert!(o.stdout.is_empty());
    for n in needles {
        assert!(err.contains(n), "{n:?} in {err}");
    }
}

#[test]
fn a_missing_file_is_refused() {
    let o = hisrig(&["comfort", "nmv", "--input", "/nonexistent/acc.csv"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("/nonexistent/acc.csv") && err.contains("cannot read the file"),
        "{err}"
    );
}

#[test]
fn wrong_or_missing_headers_say_what_was_found_and_expected() {
    let rows = sine_rows(1000.0, 20.0);
    refused(
        &csv_text("time,ax,ay,az", &rows),
        &[],
        &[
            "missing column(s) t_s, ax_mps2, ay_mps2, az_mps2",
            "found columns: time,ax,ay,az",
            "expected a header with t_s,ax_mps2,ay_mps2,az_mps2",
        ],
    );
    // Data without a header: the first row is taken as one, and named.
    let text = csv_text(HEADER, &rows);
    let headerless = text.split_once('\n').unwrap().1;
    refused(
        headerless,
        &[],
        &["missing column(s)", "found columns: 0.000000,"],
    );
    refused("", &[], &["found columns: (none)"]);
    refused(
        "t_s,ax_mps2,ay_mps2,ax_mps2,az_mps2\n0,0,0,0,0\n",
        &[],
        &["column ax_mps2 appears 2 times"],
    );
}

#[test]
fn bad_cells_are_named_by_line_and_column() {
    let rows = sine_rows(1000.0, 20.0);
    let lines: Vec<String> = csv_text(HEADER, &rows)
        .lines()
        .map(str::to_string)
        .collect();
    // Line numbers count the header as line 1.
    let with_line = |n: usize, new: &str| {
        let mut l = lines.clone();
        l[n - 1] = new.to_string();
        l.join("\n") + "\n"
    };
    refused(
        &with_line(1001, "1.0,0.1,abc,9.8"),
        &[],
        &["line 1001, column ay_mps2: \"abc\" is not a number"],
    );
    refused(
        &with_line(7, "0.005,,0.1,9.8"),
        &[],
        &["line 7, column ax_mps2: \"\" is not a number"],
    );
    refused(
        &with_line(50, "0.048,0.1,0.1,NaN"),
        &[],
        &["line 50, column az_mps2: \"NaN\" is not a finite number"],
    );
    refused(
        &with_line(9, "0.007,0.1,0.1"),
        &[],
        &["line: 9", "3 fields"],
    );
}

#[test]
fn time_must_increase_uniformly() {
    let rows = sine_rows(1000.0, 20.0);
    // A gap: 5 samples lost after t = 3 s (data row k, from 0, is on line k + 2).
    let mut gap = rows.clone();
    gap.drain(3001..3006);
    refused(
        &csv_text(HEADER, &gap),
        &[],
        &[
            "line 3003: time step 0.006 s",
            "t_s 3 -> 3.006",
            "+500.0 %",
            "median step 0.001",
            "gap",
        ],
    );
    // A repeated sample.
    let mut repeated = rows.clone();
    repeated.insert(101, repeated[100]);
    refused(
        &csv_text(HEADER, &repeated),
        &[],
        &["line 103: t_s = 0.1 does not increase (previous row t_s = 0.1)"],
    );
    // Going back in time.
    let mut back = rows.clone();
    back.swap(200, 201);
    refused(
        &csv_text(HEADER, &back),
        &[],
        &["line 203: t_s = 0.2 does not increase (previous row t_s = 0.201)"],
    );
    // Jitter of 2 % on one step.
    let mut jitter = rows.clone();
    jitter[400][0] += 0.00002;
    refused(
        &csv_text(HEADER, &jitter),
        &[],
        &["line 402: time step 0.00102", "non-uniform sampling"],
    );
}

#[test]
fn short_records_and_low_rates_are_refused() {
    // 12 s: the 10 s discard leaves less than one 5 s window.
    refused(
        &csv_text(HEADER, &sine_rows(1000.0, 12.0)),
        &[],
        &[
            "too short",
            "10 s are discarded",
            "one 5 s window",
            "--discard-s",
        ],
    );
    // 4 s is short even with nothing discarded.
    refused(
        &csv_text(HEADER, &sine_rows(1000.0, 4.0)),
        &["--discard-s", "0"],
        &["too short", "at least 5000 samples"],
    );
    refused(
        &csv_text(HEADER, &sine_rows(200.0, 30.0)),
        &[],
        &["sample rate 200.000 Hz", "at least 500 Hz"],
    );
    refused(
        &csv_text(HEADER, &sine_rows(1000.0, 20.0)),
        &["--discard-s", "-1"],
        &["--discard-s = -1"],
    );
    refused(&format!("{HEADER}\n0,0,0,0\n"), &[], &["1 data row(s)"]);
}
