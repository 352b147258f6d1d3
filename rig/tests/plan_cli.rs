//! `hisrig sweep --amplitudes-mm` and `--plan` on the synthetic clock: the stepped
//! sine at several amplitudes against `hisrig model sweep`, a plan's tests run in
//! one folder and reported each in its own section, the example plan, and the
//! plans and amplitudes refused before anything moves.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hisrig_runtime::config::plan::{KEYS, KINDS};
use hisrig_runtime::config::{PlanFile, SweepSection};

mod sweep_support;
use sweep_support::hisrig;

/// Runs `hisrig sweep --synthetic-clock ARGS --out DIR/name`, which must complete.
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

/// Runs `hisrig sweep --synthetic-clock ARGS --out DIR/name`, which must be
/// refused (exit 2, nothing written); returns the standard error.
fn refused(dir: &Path, name: &str, args: &[&str]) -> String {
    let out = dir.join(name);
    let mut all = vec!["sweep", "--synthetic-clock"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = hisrig(&all);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
    assert!(!out.exists(), "{args:?} wrote {}", out.display());
    stderr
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

/// The stepped sine at 1, 2 and 5 mm in roll: one row per amplitude, frequency
/// and cylinder, each agreeing with `hisrig model sweep` at that amplitude, and
/// the nonlinearity showing in K'' (amplitude_dependence.png).
#[test]
fn amplitudes_agree_with_the_model_sweep_at_each_amplitude() {
    let dir = tempfile::tempdir().unwrap();
    let amplitudes = [1.0, 2.0, 5.0];
    let (out, stdout) = synthetic(
        dir.path(),
        "amps",
        &[
            "--motion",
            "roll",
            "--amplitudes-mm",
            "1,2,5",
            "--freqs",
            "1,4",
            "--cycles",
            "2",
        ],
    );
    assert!(out.join("amplitude_dependence.png").is_file(), "{stdout}");
    let rows = read_csv(&out.join("summary.csv"));
    assert_eq!(rows.len(), 12, "{rows:?}");
    let mut k_loss_4hz = Vec::new();
    for a in amplitudes {
        let model_out = dir.path().join(format!("model{a}"));
        let o = hisrig(&[
            "model",
            "sweep",
            "--motion",
            "roll",
            "--amplitude-mm",
            &a.to_string(),
            "--freqs",
            "1,4",
            "--cycles",
            "2",
            "--out",
            model_out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for m in read_csv(&model_out.join("summary.csv")) {
            let f = num(&m, "freq_hz");
            let r = rows
                .iter()
                .find(|r| {
                    r["cylinder"] == "left"
                        && num(r, "freq_hz") == f
                        && (num(r, "nominal_amplitude_m") - a * 1e-3).abs() < 1e-12
                })
                .unwrap_or_else(|| panic!("no row at {a} mm {f} Hz"));
            assert_eq!(r["test"], "stepped");
            assert!((num(r, "corrected_amplitude_m") - a * 1e-3).abs() < 0.01 * a * 1e-3);
            for key in ["k_storage_n_per_m", "k_loss_n_per_m"] {
                let (x, y) = (num(r, &format!("corrected_{key}")), num(&m, key));
                let d = (x - y).abs() / y.abs();
                eprintln!(
                    "{a} mm {f} Hz {key}: rig {x:.0}, model sweep {y:.0} ({:.3} %)",
                    d * 100.0
                );
                // Measured here: at most 0.10 % (K'' at 2 mm, 1 Hz).
                assert!(d < 0.005, "{a} mm {f} Hz {key}: {x} against {y}");
            }
            if f == 4.0 {
                k_loss_4hz.push(num(r, "corrected_k_loss_n_per_m"));
            }
        }
    }
    // The default unit's roll damping grows with the velocity: K'' at 4 Hz
    // roughly doubles from 1 to 5 mm.
    assert!(k_loss_4hz[2] > 1.5 * k_loss_4hz[0], "{k_loss_4hz:?}");
}

#[test]
fn amplitudes_beyond_the_unit_or_the_envelope_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let e = refused(
        dir.path(),
        "force",
        &[
            "--motion",
            "roll",
            "--amplitudes-mm",
            "1,12",
            "--freqs",
            "4",
        ],
    );
    assert!(e.contains("roll 12.000 mm at 4.000 Hz"), "{e}");
    assert!(e.contains("safety.left.force_n = 40000"), "{e}");
    let e = refused(
        dir.path(),
        "stroke",
        &[
            "--motion",
            "heave",
            "--amplitudes-mm",
            "2,20",
            "--freqs",
            "0.5",
        ],
    );
    assert!(e.contains("heave 20.000 mm at 0.500 Hz"), "{e}");
    assert!(e.contains("safety.left.stroke_m = 0.015"), "{e}");
    let e = refused(dir.path(), "zero", &["--amplitudes-mm", "1,0"]);
    assert!(
        e.contains("sweep.amplitudes_mm[1] (--amplitudes-mm) = 0: must be positive"),
        "{e}"
    );
}

/// A plan of a rest, a stepped sine at two amplitudes, a chirp, a multisine and
/// an fv test:
/// one run folder, each test's rows tagged with its name, each its own section of
/// report.md, in order.
#[test]
fn a_plan_runs_its_tests_in_one_folder() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.toml");
    std::fs::write(
        &plan,
        "[[test]]\nname = \"settle\"\nkind = \"rest\"\nduration_s = 0.5\n\
         [[test]]\nname = \"k\"\nkind = \"stepped\"\nmotion = \"heave\"\namplitudes_mm = [1.0, 3.0]\nfreqs_hz = [2.0]\ncycles = 2\n\
         [[test]]\nname = \"chirp\"\nkind = \"chirp\"\nmotion = \"heave\"\nchirp = \"1:4:4\"\n\
         [[test]]\nname = \"ms\"\nkind = \"multisine\"\nmotion = \"heave\"\nmultisine = \"0.5:4:4:6\"\n\
         [[test]]\nname = \"damper\"\nkind = \"fv\"\nmotion = \"heave\"\nfv_velocities_m_s = [0.05, 0.1]\ncycles = 2\n",
    )
    .unwrap();
    let (out, stdout) = synthetic(dir.path(), "plan", &["--plan", plan.to_str().unwrap()]);
    let rows = read_csv(&out.join("summary.csv"));
    let count = |t: &str| rows.iter().filter(|r| r["test"] == t).count();
    assert_eq!(count("k"), 4, "{stdout}");
    assert!(count("chirp") >= 2, "{stdout}");
    assert_eq!(count("damper"), 4, "{stdout}");
    assert_eq!(rows.len(), count("k") + count("chirp") + count("damper"));
    let ms = read_csv(&out.join("multisine.csv"));
    assert!(
        !ms.is_empty() && ms.iter().all(|r| r["test"] == "ms"),
        "{ms:?}"
    );
    let fv = read_csv(&out.join("fv.csv"));
    assert_eq!(fv.len(), 4);
    assert!(fv.iter().all(|r| r["test"] == "damper"));
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    let at = |s: &str| {
        report
            .find(s)
            .unwrap_or_else(|| panic!("no {s} in\n{report}"))
    };
    let sections = [
        "### Test \"settle\" (rest)",
        "### Test \"k\" (stepped)",
        "### Test \"chirp\" (chirp)",
        "### Test \"ms\" (multisine)",
        "### Test \"damper\" (fv)",
    ];
    for w in sections.windows(2) {
        assert!(at(w[0]) < at(w[1]), "{w:?} out of order");
    }
    assert!(report.contains("at rest at zero stroke for 0.5 s"));
    // The plan is in the run's config: `hisrig report` rebuilds the same program.
    let config = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(config.contains("[[sweep.plan]]"), "{config}");
}

#[test]
fn plans_the_rig_cannot_follow_are_refused_naming_the_test() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        (
            "[[test]]\nname = \"ok\"\nkind = \"rest\"\nduration_s = 1\n\
             [[test]]\nname = \"too fast\"\nkind = \"fv\"\nmotion = \"roll\"\nfv_velocities_m_s = [0.1, 0.3]\n",
            "test \"too fast\" (fv): roll 5.000 mm at 9.549 Hz: the HIS model ([his]) predicts",
        ),
        (
            "[[test]]\nname = \"high\"\nkind = \"stepped\"\nfreqs_hz = [1.0, 80.0]\n",
            "plan test \"high\": freqs_hz = 80: must be in (0, 50] Hz",
        ),
        (
            "[[test]]\nname = \"typo\"\nkind = \"stepped\"\nfreq_hz = [1.0]\n",
            "unknown field `freq_hz`",
        ),
        (
            "[[test]]\nname = \"wrong key\"\nkind = \"rest\"\nduration_s = 1\namplitude_mm = 2\n",
            "plan test 1 (\"wrong key\"): amplitude_mm does not apply to kind = \"rest\"",
        ),
        (
            "[[test]]\nname = \"nochirp\"\nkind = \"chirp\"\n",
            "plan test 1 (\"nochirp\"): chirp = \"F0:F1:DURATION\" is required",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let plan = dir.path().join(format!("plan{i}.toml"));
        std::fs::write(&plan, text).unwrap();
        let e = refused(
            dir.path(),
            &format!("run{i}"),
            &["--plan", plan.to_str().unwrap()],
        );
        assert!(e.contains(want), "{text}\n{e}");
        assert!(
            e.contains(plan.to_str().unwrap()) || !want.contains("field"),
            "{e}"
        );
    }
    let e = refused(
        dir.path(),
        "both",
        &["--plan", "/nonexistent.toml", "--freqs", "1"],
    );
    assert!(e.contains("cannot be used with"), "{e}");
}

/// The shipped example plan parses, resolves over the default `[sweep]`, uses
/// every key a test may set, and the sweep guide documents each of them.
#[test]
fn the_example_plan_parses_and_every_key_is_documented() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("plan.example.toml")).unwrap();
    let plan = PlanFile::from_toml_str(&text).unwrap();
    let section = SweepSection {
        plan: plan.test,
        ..SweepSection::default()
    };
    let tests = section.tests().unwrap();
    let kinds: Vec<&str> = tests.iter().map(|t| t.kind.name()).collect();
    for k in KINDS {
        assert!(kinds.contains(&k), "the example has no {k} test");
    }
    let guide = std::fs::read_to_string(root.join("../docs/src/guide/sweep.md")).unwrap();
    for key in ["name", "kind"]
        .into_iter()
        .chain(KEYS.iter().map(|(k, _)| *k))
    {
        assert!(
            text.lines()
                .any(|l| l.trim_start().starts_with(&format!("{key} ="))),
            "the example plan does not set {key}"
        );
        assert!(
            guide.contains(&format!("| `{key}` |")),
            "docs/src/guide/sweep.md does not document the plan key {key}"
        );
    }
}
