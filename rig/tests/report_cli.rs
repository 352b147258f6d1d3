//! `hisrig report` and the report `hisrig sweep` writes into its run folder: files,
//! figures, the characterisation against the HIS model, damaged and foreign files.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use hisrig_drivers::simdev::SimDeviceConfig;

mod sweep_support;
use sweep_support::{hisrig, sweep_until_not_stalled};

const FREQS_HZ: [f64; 2] = [1.0, 4.0];

/// One short roll + heave sweep shared by the tests (the run folder lives until the
/// test binary exits).
fn run() -> &'static (PathBuf, String) {
    static RUN: OnceLock<(PathBuf, String)> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap().keep();
        sweep_until_not_stalled(&dir, &["--freqs", "1,4", "--cycles", "2"])
    })
}

/// The same sweep on the synthetic clock (`--synthetic-clock`): the figures do not
/// depend on how loaded the machine is.
fn synthetic_run() -> &'static PathBuf {
    static RUN: OnceLock<PathBuf> = OnceLock::new();
    RUN.get_or_init(|| {
        let out = tempfile::tempdir().unwrap().keep().join("run");
        let o = hisrig(&[
            "sweep",
            "--synthetic-clock",
            "--freqs",
            "1,4",
            "--cycles",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(stdout.contains("synthetic clock"), "{stdout}");
        out
    })
}

fn read_summary(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(str::to_string).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(str::to_string).collect())
        .collect();
    (header, rows)
}

#[test]
fn the_sweep_writes_its_report_into_the_run_folder() {
    let (out, stdout) = run();
    for f in [
        "summary.csv",
        "events.csv",
        "report.md",
        "hysteresis.png",
        "dynamic_stiffness.png",
        "timing.png",
    ] {
        let bytes = std::fs::read(out.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        if f.ends_with(".png") {
            assert_eq!(&bytes[1..4], b"PNG", "{f}");
        }
    }
    assert!(stdout.contains("report: "), "{stdout}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("- outcome: Completed"), "{md}");
    assert!(md.contains("## Loop timing"), "{md}");
    assert!(md.contains("run ended: Completed"), "{md}");
    let events = std::fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.starts_with("t_s,cycle,kind,text\n"), "{events}");
    assert!(events.contains("idle -> armed"), "{events}");
}

/// The measured dynamic stiffness is the model's seen through the load cell: the
/// simulated unit runs the same HIS model, and the cell is a first-order low-pass,
/// so K*_measured = K*_model / (1 + j f / f_c). This checks the whole chain (signs,
/// the pairing of positions and forces in time, the analysis windows), with the
/// lag computed here from the cell's bandwidth, not taken from the report. On the
/// synthetic clock, so the record is the same on any machine however loaded.
#[test]
fn measured_stiffness_is_the_model_seen_through_the_load_cell() {
    let out = synthetic_run();
    let (header, rows) = read_summary(&out.join("summary.csv"));
    assert_eq!(
        header,
        [
            "test",
            "kind",
            "motion",
            "freq_hz",
            "cylinder",
            "nominal_amplitude_m",
            "amplitude_m",
            "peak_force_n",
            "k_storage_n_per_m",
            "k_loss_n_per_m",
            "loss_angle_deg",
            "energy_per_cycle_j",
            "corrected_amplitude_m",
            "corrected_peak_force_n",
            "corrected_k_storage_n_per_m",
            "corrected_k_loss_n_per_m",
            "corrected_loss_angle_deg",
            "corrected_energy_per_cycle_j",
            "model_peak_force_n",
            "model_k_storage_n_per_m",
            "model_k_loss_n_per_m",
            "model_loss_angle_deg",
            "model_energy_per_cycle_j",
            "note"
        ]
    );
    assert_eq!(rows.len(), 2 * FREQS_HZ.len() * 2, "{rows:?}");
    let fc = SimDeviceConfig::default().load_cell_bandwidth_hz;
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    for row in &rows {
        let num = |name: &str| row[col(name)].parse::<f64>().unwrap();
        let f = num("freq_hz");
        assert!(FREQS_HZ.contains(&f), "{row:?}");
        assert!(row[col("note")].is_empty(), "{row:?}");
        let amp = num("amplitude_m");
        assert!((amp - 2e-3).abs() < 0.1e-3, "amplitude {amp} m: {row:?}");
        let measured = (num("k_storage_n_per_m"), num("k_loss_n_per_m"));
        let model = (num("model_k_storage_n_per_m"), num("model_k_loss_n_per_m"));
        let mag = |k: (f64, f64)| k.0.hypot(k.1);
        let cell_gain = 1.0 / (1.0 + (f / fc).powi(2)).sqrt();
        let cell_lag_deg = (f / fc).atan().to_degrees();
        let rel = (mag(measured) / (mag(model) * cell_gain) - 1.0).abs();
        let angle = |k: (f64, f64)| k.1.atan2(k.0).to_degrees();
        let d = angle(measured) - (angle(model) - cell_lag_deg);
        eprintln!(
            "{} {f} Hz {}: |K*| off by {:.2} %, loss angle by {d:.2} deg",
            row[0],
            row[2],
            rel * 100.0
        );
        // Seen: at most 0.14 % and 0.1 deg. A wrong model or a missing load-cell
        // lag is several per cent and degrees.
        assert!(rel < 0.01, "|K*| off by {:.2} %: {row:?}", rel * 100.0);
        assert!(d.abs() < 0.5, "loss angle off by {d:.2} deg: {row:?}");
        // The corrected figures undo that lag: they are the model's.
        let corrected = (
            num("corrected_k_storage_n_per_m"),
            num("corrected_k_loss_n_per_m"),
        );
        let rel = (mag(corrected) / mag(model) - 1.0).abs();
        let d = angle(corrected) - angle(model);
        assert!(
            rel < 0.01,
            "corrected |K*| off by {:.2} %: {row:?}",
            rel * 100.0
        );
        assert!(
            d.abs() < 0.5,
            "corrected loss angle off by {d:.2} deg: {row:?}"
        );
    }
}

#[test]
fn a_recording_cut_short_still_gives_a_report_and_says_so() {
    let (out, _) = run();
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(out.join("run.mcap")).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let rep = dir.path().join("rep");
    let o = hisrig(&[
        "report",
        cut.to_str().unwrap(),
        "--out",
        rep.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("cut short"), "{stdout}");
    assert!(stdout.contains("no end-of-run event"), "{stdout}");
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    assert!(md.contains("cut short"), "{md}");
    // The heave part was not recorded: it is reported missing, not made up.
    assert!(stdout.contains("heave"), "{stdout}");
    assert!(rep.join("timing.png").exists());
}

#[test]
fn files_that_are_not_recordings_are_refused_with_exit_code_2() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("junk.mcap");
    std::fs::write(&junk, b"this is not an mcap file at all").unwrap();
    let o = hisrig(&["report", junk.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("not a hisrig recording"), "{err}");
    let o = hisrig(&["report", dir.path().join("none.mcap").to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no such file"));
    assert!(!dir.path().join("report.md").exists());
}
