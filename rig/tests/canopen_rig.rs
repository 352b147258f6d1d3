//! `hisrig sweep` on the simulated CANopen rig in-process (`--device sim:canopen`):
//! the master's start-up, the CiA 402 state machine and the PDO cycle against the
//! same physics as the hisrig protocol's simulated device, and the start-up
//! failures that end in exit 6 before anything moves.

use std::collections::HashMap;
use std::path::Path;

mod sweep_support;
use sweep_support::{hisrig, machine_stalled, TOLERANT};

/// TOLERANT, plus CANopen supervision wide enough for this shared machine's stalls
/// (the defaults are what a rig PC should meet).
const CANOPEN_TOLERANT: &str = "[canopen]\nmaster_heartbeat_timeout_ms = 2000\n\
                                node_heartbeat_timeout_ms = 2000\npdo_timeout_cycles = 100\n";

/// K' and K'' (N/m) of one row of summary.csv.
type Stiffness = (f64, f64);

/// One row: as measured (sensors corrected) and the HIS model's for the same
/// measured motion.
#[derive(Debug, Clone, Copy)]
struct Row {
    corrected: Stiffness,
    model: Stiffness,
}

/// Runs a sweep (with `extra` arguments, e.g. `--synthetic-clock`) until the
/// machine did not stall; returns the stdout and the (motion, freq, cylinder) ->
/// row map of summary.csv.
fn sweep(dir: &Path, device: &str, args: &[&str]) -> (String, HashMap<String, Row>) {
    let name = format!("{}{}", device.replace(':', "-"), args.len());
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(&cfg, format!("{TOLERANT}{CANOPEN_TOLERANT}")).unwrap();
    for attempt in 1..=3 {
        let out = dir.join(format!("{name}-{attempt}"));
        let mut all = vec![
            "sweep",
            "--config",
            cfg.to_str().unwrap(),
            "--device",
            device,
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        let o = hisrig(&all);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() == Some(4) && attempt < 3 && machine_stalled(&stdout) {
            eprintln!("attempt {attempt}: the machine stalled; repeating\n{stdout}");
            continue;
        }
        assert!(
            o.status.success(),
            "{device}: {stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        let mut r = csv::Reader::from_path(out.join("summary.csv")).unwrap();
        let head = r.headers().unwrap().clone();
        let col = |name: &str| head.iter().position(|h| h == name).unwrap();
        let rows = r
            .records()
            .map(|rec| {
                let rec = rec.unwrap();
                let num = |name: &str| rec[col(name)].parse::<f64>().unwrap();
                (
                    format!(
                        "{} {} Hz {}",
                        &rec[col("motion")],
                        &rec[col("freq_hz")],
                        &rec[col("cylinder")]
                    ),
                    Row {
                        corrected: (
                            num("corrected_k_storage_n_per_m"),
                            num("corrected_k_loss_n_per_m"),
                        ),
                        model: (num("model_k_storage_n_per_m"), num("model_k_loss_n_per_m")),
                    },
                )
            })
            .collect();
        return (stdout, rows);
    }
    unreachable!()
}

/// The difference of `a` from `b` as fractions of `b`'s |K*| (heave's K' is near
/// zero: a relative error of K' alone would mean nothing there).
fn difference(a: Stiffness, b: Stiffness) -> (f64, f64) {
    let k = b.0.hypot(b.1);
    ((a.0 - b.0) / k, (a.1 - b.1) / k)
}

/// The sweep through the CANopen master in real time characterises the unit as
/// the hisrig device does on the synthetic clock: the difference is printed as a
/// measurement (0.16 % of |K*| at worst on a quiet machine), and asserted only
/// against a broken path (10 %: a wrong scaling, sign or mapping is tens of per
/// cent). Also printed: each row against the HIS model for the motion it measured.
/// Neither is a 2 % bar here, because a real-time run on a loaded two-core machine
/// moves them: compared between two real-time runs, one read 28 % low in roll K''
/// at 4 Hz; against its own model, one run's model (driven by the measured motion
/// at the drives' SYNC sampling times) read 13 % off in heave K'' at 1 Hz while its
/// measurement was 1.8 % from the reference. The 2 % bar is measured over
/// vcan in the VM against the synthetic clock (tests/tests/vcan_canopen_faults.rs).
#[test]
fn a_sweep_through_the_canopen_master_characterises_the_unit_as_the_hisrig_device_does() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--motion", "both", "--freqs", "1,4,8", "--cycles", "3"];
    let (so, canopen) = sweep(dir.path(), "sim:canopen", &args);
    assert!(so.contains("run: Completed"), "{so}");
    assert!(so.contains("(0 dropped)"), "{so}");
    let mut synthetic_args = args.to_vec();
    synthetic_args.push("--synthetic-clock");
    let (_, reference) = sweep(dir.path(), "sim", &synthetic_args);
    assert_eq!(canopen.len(), 12, "{canopen:?}");
    let mut worst = (0.0f64, 0.0f64);
    for (row, r) in &canopen {
        let (mks, mkl) = difference(r.corrected, r.model);
        let (dks, dkl) = difference(r.corrected, reference[row].corrected);
        eprintln!(
            "{row}: against its model K' {:+.2} %, K'' {:+.2} % of |K*|; against the hisrig \
             device on the synthetic clock K' {:+.2} %, K'' {:+.2} %",
            mks * 100.0,
            mkl * 100.0,
            dks * 100.0,
            dkl * 100.0
        );
        worst = (worst.0.max(dks.abs()), worst.1.max(dkl.abs()));
        assert!(
            dks.abs() < 0.1 && dkl.abs() < 0.1,
            "{row}: the CANopen path is broken"
        );
    }
    eprintln!(
        "worst against the synthetic-clock reference: K' {:.2} %, K'' {:.2} % of |K*|",
        worst.0 * 100.0,
        worst.1 * 100.0
    );
}

/// Runs `hisrig sweep --device sim:canopen` with `config`; returns the exit code,
/// stderr, and whether a recording was made.
fn failed_start(config: &str) -> (Option<i32>, String, bool) {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("rig.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = dir.path().join("run");
    let o = hisrig(&[
        "sweep",
        "--config",
        cfg.to_str().unwrap(),
        "--device",
        "sim:canopen",
        "--motion",
        "roll",
        "--freqs",
        "2",
        "--cycles",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out.join("run.mcap").exists(),
    )
}

#[test]
fn an_sdo_abort_at_start_up_is_exit_6_naming_the_node_the_object_and_the_code() {
    // The left axis's DCF asks for mode 3 (profile velocity): the drive refuses it.
    let dir = tempfile::tempdir().unwrap();
    let dcf = hisrig_drivers::canopen::master::config::builtin_file("hisrig-sim-left.dcf")
        .unwrap()
        .replace(
            "[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=rw\nDefaultValue=0\nPDOMapping=0\nParameterValue=8",
            "[6060]\nParameterName=Modes of operation\nObjectType=0x7\nDataType=0x0002\nAccessType=rw\nDefaultValue=0\nPDOMapping=0\nParameterValue=3",
        );
    assert!(
        dcf.contains("ParameterValue=3"),
        "the DCF changed: update the test"
    );
    let path = dir.path().join("left.dcf");
    std::fs::write(&path, dcf).unwrap();
    let (code, stderr, recorded) = failed_start(&format!(
        "[canopen.left]\nnode = 1\ndcf = \"{}\"\n",
        path.display()
    ));
    assert_eq!(code, Some(6), "{stderr}");
    for part in ["left axis", "node 1", "0x6060:00", "0x06090030"] {
        assert!(stderr.contains(part), "{part}: {stderr}");
    }
    assert!(!recorded, "nothing may be recorded as a run");
}

#[test]
fn a_rig_that_never_boots_is_exit_6_naming_the_node() {
    let (code, stderr, recorded) =
        failed_start("[simdev]\nsilence = true\n[canopen]\nboot_timeout_s = 0.5\n");
    assert_eq!(code, Some(6), "{stderr}");
    assert!(stderr.contains("no boot-up"), "{stderr}");
    assert!(stderr.contains("left axis (node 1)"), "{stderr}");
    assert!(!recorded);
}

#[test]
fn a_pdo_set_beyond_the_bus_budget_is_refused_before_the_bus_is_opened() {
    let (code, stderr, recorded) = failed_start("[rig]\nrate_hz = 2000.0\n");
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("canopen.busload_budget"), "{stderr}");
    assert!(!recorded);
}
