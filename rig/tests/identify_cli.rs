//! `hisrig identify` end to end on the synthetic clock: the identified actuator
//! against the one set in `[simdev]`, the snippet read back as rig config, and
//! bad input refused before anything moves.

use std::path::Path;
use std::process::Command;

use hisrig_runtime::config::RigConfig;

fn hisrig(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hisrig"))
        .args(args)
        .output()
        .expect("hisrig runs")
}

/// Runs `hisrig identify --synthetic-clock` on `[simdev]` `delay_s`,
/// `natural_freq_hz`; returns the snippet, read back and validated as a rig
/// config, and the standard output.
fn identify(dir: &Path, delay_s: f64, natural_freq_hz: f64) -> (RigConfig, String) {
    let name = format!("d{}-f{}", delay_s * 1e3, natural_freq_hz);
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(
        &cfg,
        format!("[simdev]\ndelay_s = {delay_s}\nnatural_freq_hz = {natural_freq_hz}\n"),
    )
    .unwrap();
    let out = dir.join(&name);
    let o = hisrig(&[
        "identify",
        "--synthetic-clock",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in ["identify.csv", "identify.toml", "bode.png", "run.mcap"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let snippet = std::fs::read_to_string(out.join("identify.toml")).unwrap();
    let parsed = RigConfig::from_toml_str(&snippet)
        .unwrap_or_else(|e| panic!("the snippet does not load as rig config: {e}\n{snippet}"));
    (parsed, stdout)
}

/// The (delay_s, natural_freq_hz) of the `actuator` rows of the summary, per side.
fn identified(stdout: &str) -> Vec<(String, f64, f64)> {
    stdout
        .lines()
        .filter_map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            match w[..] {
                [side, "actuator", delay_ms, fn_hz, ..] => Some((
                    side.to_string(),
                    delay_ms.parse::<f64>().ok()? * 1e-3,
                    fn_hz.parse().ok()?,
                )),
                _ => None,
            }
        })
        .collect()
}

#[test]
fn the_simulated_actuators_delay_and_natural_frequency_are_identified() {
    let dir = tempfile::tempdir().unwrap();
    println!(
        "{:>7} {:>7} {:>6} | {:>7} {:>7} {:>7} {:>7} | {:>9} {:>9}",
        "set_ms", "set_Hz", "side", "id_ms", "id_Hz", "err_ms", "err_%", "simdev_ms", "hil_ms"
    );
    let mut worst = (0.0f64, 0.0f64);
    for delay_s in [0.003, 0.005, 0.008] {
        for fn_hz in [30.0, 40.0, 60.0] {
            let (cfg, stdout) = identify(dir.path(), delay_s, fn_hz);
            assert!(stdout.contains("run: Completed"), "{stdout}");
            // Only the snippet's keys differ from the defaults.
            assert_eq!(cfg.rig, RigConfig::default().rig);
            assert_eq!(cfg.safety, RigConfig::default().safety);
            let sides = identified(&stdout);
            assert_eq!(sides.len(), 2, "{stdout}");
            let hil_ms = cfg.hil.compensation.delay_s * 1e3;
            for (side, id_delay_s, id_fn_hz) in &sides {
                let err_ms = (id_delay_s - delay_s) * 1e3;
                let err_pct = (id_fn_hz / fn_hz - 1.0) * 100.0;
                println!(
                    "{:>7.3} {:>7.1} {:>6} | {:>7.3} {:>7.2} {:>7.3} {:>7.2} | {:>9.3} {:>9.3}",
                    delay_s * 1e3,
                    fn_hz,
                    side,
                    id_delay_s * 1e3,
                    id_fn_hz,
                    err_ms,
                    err_pct,
                    cfg.simdev.delay_s * 1e3,
                    hil_ms
                );
                assert!(err_ms.abs() <= 0.5, "delay {delay_s}: {stdout}");
                assert!(err_pct.abs() <= 5.0, "f_n {fn_hz}: {stdout}");
                worst = (worst.0.max(err_ms.abs()), worst.1.max(err_pct.abs()));
            }
            // The snippet's [simdev]: the mean of both sides, clamped to what the
            // simulated device accepts.
            let mean = |k: fn(&(String, f64, f64)) -> f64| 0.5 * (k(&sides[0]) + k(&sides[1]));
            let want_delay = mean(|s| s.1).clamp(0.003, 0.010);
            let want_fn = mean(|s| s.2).clamp(30.0, 60.0);
            assert!(
                (cfg.simdev.delay_s - want_delay).abs() < 2e-6,
                "{}",
                cfg.simdev.delay_s
            );
            assert!((cfg.simdev.natural_freq_hz - want_fn).abs() < 0.01);
            // The compensator's delay: the loop's half cycle, the pure delay and
            // the servo's lag 2 zeta / omega_n (zeta = 0.7, the default).
            let expect_ms = (0.0005 + delay_s + 2.0 * 0.7 / (std::f64::consts::TAU * fn_hz)) * 1e3;
            assert!((hil_ms - expect_ms).abs() < 0.5, "{hil_ms} vs {expect_ms}");
        }
    }
    println!(
        "worst: delay {:.3} ms (bar 0.5), natural frequency {:.2} % (bar 5)",
        worst.0, worst.1
    );
}

#[test]
fn bad_input_is_refused_before_anything_moves() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (&["--band", "2"], "--band = 2: must be F0:F1"),
        (&["--band", "2:400"], "--band F1 = 400"),
        (&["--band", "0.2:100"], "--band F0 = 0.2"),
        (&["--periods", "2"], "--periods = 2"),
        (&["--amplitude-mm", "5"], "safety.left.velocity_m_s = 0.5"),
    ];
    for (i, (args, want)) in cases.iter().enumerate() {
        let out = dir.path().join(format!("run{i}"));
        let mut all = vec![
            "identify",
            "--synthetic-clock",
            "--out",
            out.to_str().unwrap(),
        ];
        all.extend_from_slice(args);
        let o = hisrig(&all);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
        assert!(!out.exists(), "{args:?}: something was written");
    }
}
