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

/// Runs a sweep with `extra` config until the machine did not stall; returns the
/// stdout and the (motion, freq, cylinder) -> (K', K'') rows of summary.csv.
fn sweep(dir: &Path, device: &str, args: &[&str]) -> (String, HashMap<String, (f64, f64)>) {
    let cfg = dir.join(format!("{}.toml", device.replace(':', "-")));
    std::fs::write(&cfg, format!("{TOLERANT}{CANOPEN_TOLERANT}")).unwrap();
    for attempt in 1..=3 {
        let out = dir.join(format!("{}-{attempt}", device.replace(':', "-")));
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
        let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
        let mut lines = csv.lines();
        let head: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
        let (m, f, c, ks, kl) = (
            col("motion"),
            col("freq_hz"),
            col("cylinder"),
            col("k_storage_n_per_m"),
            col("k_loss_n_per_m"),
        );
        let rows = lines
            .map(|l| l.split(',').collect::<Vec<_>>())
            .map(|r| {
                (
                    format!("{} {} Hz {}", r[m], r[f], r[c]),
                    (r[ks].parse().unwrap(), r[kl].parse().unwrap()),
                )
            })
            .collect();
        return (stdout, rows);
    }
    unreachable!()
}

#[test]
fn a_sweep_through_the_canopen_master_characterises_the_unit_as_the_hisrig_device_does() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["--motion", "both", "--freqs", "1,4,8", "--cycles", "3"];
    let (so, canopen) = sweep(dir.path(), "sim:canopen", &args);
    assert!(so.contains("run: Completed"), "{so}");
    assert!(so.contains("(0 dropped)"), "{so}");
    let (_, hisrig_can) = sweep(dir.path(), "sim", &args);
    assert_eq!(canopen.len(), 12, "{canopen:?}");
    // K' and K'' within 2 % of the dynamic stiffness |K*| of the row (heave's K'
    // is near zero: a relative error of K' alone would mean nothing there).
    for (row, (ks, kl)) in &canopen {
        let (ks0, kl0) = hisrig_can[row];
        let k = ks0.hypot(kl0);
        let (dks, dkl) = ((ks - ks0) / k, (kl - kl0) / k);
        eprintln!(
            "{row}: K' {ks:.0} vs {ks0:.0} N/m ({:+.2} % of |K*|), K'' {kl:.0} vs {kl0:.0} ({:+.2} %)",
            dks * 100.0,
            dkl * 100.0
        );
        assert!(dks.abs() < 0.02 && dkl.abs() < 0.02, "{row}");
    }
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
