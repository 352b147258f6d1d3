//! Running `hisrig sweep` from tests: the binary, timeouts for a shared machine, and
//! the one repeat allowed when the machine itself stalled.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs the built `hisrig` with `args`.
pub fn hisrig(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

/// Timeouts wide enough for the multi-millisecond stalls of a shared virtual
/// machine (cyclictest sees up to ~100 ms here); the defaults (5 ms feedback,
/// 20 ms device watchdog) are what a rig PC should meet.
pub const TOLERANT: &str = "[safety]\nfeedback_timeout_s = 0.1\n\
                            [simdev]\nwatchdog_s = 0.5\nheartbeat_timeout_s = 2.0\n";

/// Runs `hisrig sweep --config <TOLERANT> <args> --out <dir>/runN` until it completes;
/// a run that faulted because the whole machine stalled beyond the tolerant timeouts
/// (a fault the safety layer must catch) is repeated, at most twice. Returns the run
/// folder and the standard output.
pub fn sweep_until_not_stalled(dir: &Path, args: &[&str]) -> (PathBuf, String) {
    let cfg = dir.join("rig.toml");
    std::fs::write(&cfg, TOLERANT).unwrap();
    let mut attempt = 0;
    loop {
        attempt += 1;
        let out = dir.join(format!("run{attempt}"));
        let mut all = vec!["sweep", "--config", cfg.to_str().unwrap()];
        all.extend_from_slice(args);
        all.extend_from_slice(&["--out", out.to_str().unwrap()]);
        let o = hisrig(&all);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        if o.status.code() == Some(4) && attempt < 3 && machine_stalled(&stdout) {
            eprintln!("attempt {attempt}: the machine stalled and the run faulted safely; repeating\n{stdout}");
            continue;
        }
        assert!(
            o.status.success(),
            "{stdout}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        return (out, stdout);
    }
}

/// Whether the run's wake-up latency shows a stall beyond the tolerant timeouts.
pub fn machine_stalled(stdout: &str) -> bool {
    stdout
        .lines()
        .find(|l| l.starts_with("wake-up latency"))
        .and_then(|l| l.split("max ").nth(1))
        .and_then(|m| m.split_whitespace().next())
        .and_then(|us| us.parse::<f64>().ok())
        .is_some_and(|us| us > 90_000.0)
}
