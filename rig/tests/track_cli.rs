//! `hisrig track generate` as a user runs it: the CSV and its plot, the
//! variance of the written track, reproducibility, and refusals of bad input
//! (exit code 2, the option named, nothing written).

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

fn generate(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "track",
        "generate",
        "--length-m",
        "300",
        "--dx-m",
        "0.25",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    hisrig(&args)
}

#[test]
fn generate_writes_the_csv_and_the_psd_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("track.csv");
    let o = generate(
        &out,
        &["--level", "low", "--seed", "3", "--band-m", "3:150"],
    );
    assert!(o.status.success(), "{}", stderr(&o));

    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "x_m,vertical_m,lateral_m,cross_level_rad,gauge_m"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    // 0, 0.25, ..., 300 m.
    assert_eq!(rows.len(), 1201);
    assert!(rows.iter().all(|r| r.len() == 5));
    assert_eq!(rows[0][0], 0.0);
    assert_eq!(rows[1200][0], 300.0);
    assert_eq!(rows[4][0], 1.0);

    // Standard deviation of the vertical profile: ERRI low over 3-150 m, one-sided
    // PSD per rad/m integrated by Simpson's rule outside this project: 2.8633 mm.
    let n = rows.len() as f64;
    let std_v = (rows.iter().map(|r| r[1] * r[1]).sum::<f64>() / n).sqrt();
    assert!((std_v / 2.8633e-3 - 1.0).abs() < 1e-3, "{std_v}");

    let png = dir.path().join("track_psd.png");
    let bytes = std::fs::read(&png).unwrap();
    assert!(bytes.len() > 10_000 && bytes.starts_with(b"\x89PNG\r\n\x1a\n"));
}

#[test]
fn same_seed_same_file_other_seed_other_file() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, c) = (
        dir.path().join("a.csv"),
        dir.path().join("b.csv"),
        dir.path().join("c.csv"),
    );
    for (path, seed) in [(&a, "11"), (&b, "11"), (&c, "12")] {
        let o = generate(path, &["--level", "high", "--seed", seed]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let read = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(read(&a), read(&b));
    assert_ne!(read(&a), read(&c));
}

#[test]
fn bad_input_exits_2_naming_the_option_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.csv");
    let o = out.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--length-m", "0", "--out", o], "--length-m"),
        (vec!["--length-m", "-5", "--out", o], "--length-m"),
        (vec!["--length-m", "1e9", "--out", o], "--length-m"),
        (vec!["--length-m", "100", "--out", o], "--length-m"),
        (
            vec!["--length-m", "300", "--dx-m", "1", "--out", o],
            "--dx-m",
        ),
        (
            vec!["--length-m", "300", "--dx-m", "0", "--out", o],
            "--dx-m",
        ),
        (
            vec!["--length-m", "300", "--band-m", "150:3", "--out", o],
            "--band-m",
        ),
        (
            vec!["--length-m", "300", "--band-m", "three", "--out", o],
            "--band-m",
        ),
        (
            vec!["--length-m", "300", "--level", "medium", "--out", o],
            "--level",
        ),
        (
            vec!["--length-m", "300", "--seed", "-1", "--out", o],
            "--seed",
        ),
        (
            vec!["--length-m", "300", "--out", "/nonexistent-dir/t.csv"],
            "--out",
        ),
        (
            vec!["--length-m", "300", "--out", dir.path().to_str().unwrap()],
            "--out",
        ),
    ];
    for (extra, option) in cases {
        let mut args = vec!["track", "generate"];
        args.extend_from_slice(&extra);
        let r = hisrig(&args);
        let err = stderr(&r);
        assert_eq!(r.status.code(), Some(2), "{extra:?}: {err}");
        assert!(err.contains(option), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?} wrote a file");
    }
}
