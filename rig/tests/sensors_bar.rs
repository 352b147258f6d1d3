//! The sensor correction's bar (issue 14): on the simulated device, swept on the
//! synthetic clock, the corrected K' and K'' of every roll and heave row from 0.5
//! to 10 Hz are within 1 % of `hisrig model sweep` for the same motion (the unit's
//! truth) and the loss angle within 0.5 deg; with the sensors as shipped and with
//! a 5 ms skew between force and position configured on the device and in
//! `[sensors]`. Each test prints the raw and corrected errors of every row.
//!
//! Heave K' is the exception measured and said here: the unit's heave stiffness is
//! almost pure loss (K' is 0.01 to 1 % of |K*|), so 1 % of K' is a phase of
//! 1e-4 to 1e-6 rad, below what 5 N of load-cell noise allows. Heave K' is held to
//! 1 % of |K*| instead (and its error relative to K' itself printed).

use std::collections::HashMap;
use std::path::Path;

use hisrig::commands::model_sweep::{simulate, MotionChoice, SweepArgs, SweepPlan};

mod sweep_support;
use sweep_support::hisrig;

const FREQS: &str = "0.5,1,2,4,8,10";

/// (motion, freq) -> (K', K'', loss angle deg) of the unit (model sweep, left).
fn truth() -> HashMap<(String, String), (f64, f64, f64)> {
    let args = SweepArgs {
        motion: MotionChoice::Both,
        amplitude_mm: 2.0,
        freqs: FREQS.split(',').map(|f| f.parse().unwrap()).collect(),
        cycles: 5,
        fade_cycles: 1.0,
        params: None,
        rate_hz: 1000.0,
        out: None,
    };
    let plan = SweepPlan::from_args(&args).unwrap();
    let result = simulate(&plan, false).unwrap();
    result
        .cycles
        .iter()
        .map(|c| {
            (
                (c.motion.name().to_string(), format!("{:.1}", c.freq_hz)),
                (
                    c.left.k_storage_n_per_m,
                    c.left.k_loss_n_per_m,
                    c.left.loss_angle_deg,
                ),
            )
        })
        .collect()
}

/// Sweeps on the synthetic clock with `config` and returns summary.csv's rows as
/// name -> value maps.
fn sweep(dir: &Path, config: &str) -> Vec<HashMap<String, String>> {
    let cfg = dir.join("rig.toml");
    std::fs::write(&cfg, config).unwrap();
    let out = dir.join("run");
    let o = hisrig(&[
        "sweep",
        "--synthetic-clock",
        "--config",
        cfg.to_str().unwrap(),
        "--freqs",
        FREQS,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let mut r = csv::Reader::from_path(out.join("summary.csv")).unwrap();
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

/// Prints raw and corrected errors of every row against the truth and checks the
/// bar on the corrected ones.
fn check_bar(case: &str, config: &str) {
    let dir = tempfile::tempdir().unwrap();
    let rows = sweep(dir.path(), config);
    let truth = truth();
    assert_eq!(rows.len(), 2 * 6 * 2, "{rows:?}");
    eprintln!(
        "{case}\n{:<6} {:>5} {:<5} | {:>9} {:>9} {:>8} | {:>9} {:>9} {:>8} | {:>9}",
        "motion",
        "Hz",
        "side",
        "raw K' %",
        "K'' %",
        "loss deg",
        "corr K' %",
        "K'' %",
        "loss deg",
        "K' % |K*|"
    );
    let mut failures = Vec::new();
    for row in &rows {
        let num = |k: &str| row[k].parse::<f64>().unwrap();
        let motion = row["motion"].clone();
        let freq = format!("{:.1}", num("freq_hz"));
        let (k1, k2, loss) = truth[&(motion.clone(), freq.clone())];
        let mag = k1.hypot(k2);
        let pct = |x: f64, t: f64| (x / t - 1.0) * 100.0;
        let (r1, r2, rl) = (
            num("k_storage_n_per_m"),
            num("k_loss_n_per_m"),
            num("loss_angle_deg"),
        );
        let (c1, c2, cl) = (
            num("corrected_k_storage_n_per_m"),
            num("corrected_k_loss_n_per_m"),
            num("corrected_loss_angle_deg"),
        );
        let of_mag = (c1 - k1) / mag * 100.0;
        eprintln!(
            "{motion:<6} {freq:>5} {:<5} | {:>9.2} {:>9.2} {:>8.2} | {:>9.2} {:>9.2} {:>8.2} | {:>9.3}",
            row["cylinder"],
            pct(r1, k1),
            pct(r2, k2),
            rl - loss,
            pct(c1, k1),
            pct(c2, k2),
            cl - loss,
            of_mag
        );
        let k1_ok = if motion == "heave" {
            of_mag.abs() < 1.0
        } else {
            pct(c1, k1).abs() < 1.0
        };
        if !(k1_ok && pct(c2, k2).abs() < 1.0 && (cl - loss).abs() < 0.5) {
            failures.push(format!("{motion} {freq} Hz {}", row["cylinder"]));
        }
    }
    assert!(failures.is_empty(), "{case}: outside the bar: {failures:?}");
}

#[test]
fn corrected_figures_meet_the_bar_with_the_sensors_as_shipped() {
    check_bar("sensors as shipped", "");
}

#[test]
fn corrected_figures_meet_the_bar_with_a_5_ms_force_skew() {
    check_bar(
        "force read 5 ms late (device and [sensors])",
        "[simdev]\nforce_delay_s = 0.005\n\
         [sensors.force_left]\ndelay_s = 0.005\n[sensors.force_right]\ndelay_s = 0.005\n",
    );
}

#[test]
fn corrected_figures_meet_the_bar_with_a_5_ms_position_skew() {
    check_bar(
        "position read 5 ms late (device and [sensors])",
        "[simdev]\nposition_delay_s = 0.005\n\
         [sensors.position_left]\ndelay_s = 0.005\n[sensors.position_right]\ndelay_s = 0.005\n",
    );
}
