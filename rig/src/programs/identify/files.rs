//! What `hisrig identify` writes into the run folder: `identify.csv` (the
//! response line by line, with the fitted model), `identify.toml` (the snippet
//! for `[hil.compensation]` and `[simdev]`) and `bode.png`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use hisrig_drivers::simdev::SimDeviceConfig;
use hisrig_model::identify::{ActuatorFit, ActuatorModel};

use super::analysis::{Identification, SIDES};
use crate::plot::{write_png, Panel, Series};

/// Writes `identify.csv`, `identify.toml` and `bode.png` into `dir`.
pub fn write_all(dir: &Path, id: &Identification, header: &str) -> anyhow::Result<()> {
    write_csv(&dir.join("identify.csv"), id)?;
    let toml_path = dir.join("identify.toml");
    std::fs::write(&toml_path, snippet(id, header))
        .with_context(|| format!("cannot write {}", toml_path.display()))?;
    write_bode(&dir.join("bode.png"), id)?;
    Ok(())
}

#[derive(serde::Serialize)]
struct CsvRow {
    side: &'static str,
    freq_hz: f64,
    gain: f64,
    phase_deg: f64,
    coherence: f64,
    model_gain: f64,
    model_phase_deg: f64,
    actuator_model_gain: f64,
    actuator_model_phase_deg: f64,
}

/// Unwraps a sequence of phases (rad) along its order, in degrees.
fn unwrap_deg(phases: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for p in phases {
        let mut q = p;
        if let Some(&prev) = out.last() {
            let prev = prev.to_radians();
            while q - prev > std::f64::consts::PI {
                q -= std::f64::consts::TAU;
            }
            while q - prev < -std::f64::consts::PI {
                q += std::f64::consts::TAU;
            }
        }
        out.push(q.to_degrees());
    }
    out
}

fn model_curve(fit: Option<&ActuatorModel>, freqs: &[f64]) -> (Vec<f64>, Vec<f64>) {
    match fit {
        Some(m) => (
            freqs.iter().map(|&f| m.response(f).norm()).collect(),
            unwrap_deg(freqs.iter().map(|&f| m.response(f).arg())),
        ),
        None => (vec![f64::NAN; freqs.len()], vec![f64::NAN; freqs.len()]),
    }
}

fn write_csv(path: &Path, id: &Identification) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_path(path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    for (s, r) in id.sides.iter().enumerate() {
        let freqs: Vec<f64> = r.points.iter().map(|p| p.freq_hz).collect();
        let phase = unwrap_deg(r.points.iter().map(|p| p.response.arg()));
        let (mg, mp) = model_curve(r.chain.as_ref().ok().map(|f| &f.model), &freqs);
        let (ag, ap) = model_curve(r.actuator.as_ref().ok().map(|f| &f.model), &freqs);
        for (i, p) in r.points.iter().enumerate() {
            w.serialize(CsvRow {
                side: SIDES[s],
                freq_hz: p.freq_hz,
                gain: p.response.norm(),
                phase_deg: phase[i],
                coherence: p.coherence,
                model_gain: mg[i],
                model_phase_deg: mp[i],
                actuator_model_gain: ag[i],
                actuator_model_phase_deg: ap[i],
            })
            .with_context(|| format!("cannot write {}", path.display()))?;
        }
    }
    w.flush()
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

fn describe(fit: &ActuatorFit) -> String {
    let m = &fit.model;
    format!(
        "delay {:.3} ms, f_n {:.2} Hz, zeta {:.3}, gain {:.4}; fit error {:.2} % RMS ({:.2} % max) over {} lines",
        m.delay_s * 1e3,
        m.natural_freq_hz,
        m.damping_ratio,
        m.gain,
        fit.rms_relative_error * 100.0,
        fit.max_relative_error * 100.0,
        fit.lines_used
    )
}

/// The mean of both sides' fitted models (`None` unless both fitted).
fn mean_model(
    id: &Identification,
    pick: fn(&super::analysis::SideResult) -> Option<&ActuatorFit>,
) -> Option<ActuatorModel> {
    let [Some(l), Some(r)] = [pick(&id.sides[0]), pick(&id.sides[1])] else {
        return None;
    };
    let (l, r) = (l.model, r.model);
    Some(ActuatorModel {
        delay_s: 0.5 * (l.delay_s + r.delay_s),
        natural_freq_hz: 0.5 * (l.natural_freq_hz + r.natural_freq_hz),
        damping_ratio: 0.5 * (l.damping_ratio + r.damping_ratio),
        gain: 0.5 * (l.gain + r.gain),
    })
}

/// `Ok` when the simulated device accepts `value` for `key`, else the nearest
/// value it accepts and its refusal.
fn simdev_clamp(key: &str, value: f64) -> Result<(), (f64, String)> {
    let mut probe = SimDeviceConfig::default();
    let (lo, hi) = match key {
        "natural_freq_hz" => {
            probe.natural_freq_hz = value;
            SIMDEV_NATURAL_FREQ_HZ
        }
        "damping_ratio" => {
            probe.damping_ratio = value;
            SIMDEV_DAMPING_RATIO
        }
        _ => {
            probe.delay_s = value;
            SIMDEV_DELAY_S
        }
    };
    match probe.validate() {
        Ok(()) => Ok(()),
        Err(e) => Err((value.clamp(lo, hi), e.to_string())),
    }
}

/// The ranges `[simdev]` accepts (drivers/src/simdev/config.rs; the probe's
/// refusal above says the same, these give the nearest value).
const SIMDEV_NATURAL_FREQ_HZ: (f64, f64) = (30.0, 60.0);
const SIMDEV_DAMPING_RATIO: (f64, f64) = (0.3, 1.5);
const SIMDEV_DELAY_S: (f64, f64) = (0.003, 0.010);

/// The TOML snippet: comments with both sides' fits, `[hil.compensation]`
/// `delay_s` (the chain's low-frequency delay, mean of both sides) and
/// `[simdev]` (the actuator's model, mean of both sides; where a value is
/// outside what the simulated device accepts, the nearest one it accepts, with
/// a comment saying so). `header`: comment lines
/// saying where it comes from.
pub fn snippet(id: &Identification, header: &str) -> String {
    let mut t = String::new();
    for line in header.lines() {
        writeln!(t, "# {line}").ok();
    }
    for (s, r) in id.sides.iter().enumerate() {
        match (&r.chain, &r.actuator) {
            (Ok(c), Ok(a)) => {
                writeln!(
                    t,
                    "# {} chain (command -> measurement through the loop): {}",
                    SIDES[s],
                    describe(c)
                )
                .ok();
                writeln!(
                    t,
                    "# {} actuator (loop's {:.3} ms taken out; position dated by {}): {}",
                    SIDES[s],
                    r.loop_delay_s * 1e3,
                    super::analysis::time_source_text(&r.time_source),
                    describe(a)
                )
                .ok();
            }
            (Err(e), _) | (_, Err(e)) => {
                writeln!(t, "# {}: no model fitted: {e}", SIDES[s]).ok();
            }
        }
    }
    let chain = mean_model(id, |r| r.chain.as_ref().ok());
    let actuator = mean_model(id, |r| r.actuator.as_ref().ok());
    writeln!(t).ok();
    writeln!(t, "[hil.compensation]").ok();
    match chain {
        Some(c) => {
            writeln!(
                t,
                "# What the compensator looks ahead: the loop's command -> measurement delay at low\n\
                 # frequency, pure delay {:.3} ms + servo lag 2 zeta / omega_n {:.3} ms (both sides' mean).\n\
                 # The static gain {:.4} is what the ats compensator's amplitude factor estimates (1 / gain).",
                c.delay_s * 1e3,
                (c.low_frequency_delay_s() - c.delay_s) * 1e3,
                c.gain
            )
            .ok();
            writeln!(t, "delay_s = {:.5}", c.low_frequency_delay_s()).ok();
        }
        None => {
            writeln!(t, "# no delay: a side could not be fitted").ok();
        }
    }
    writeln!(t).ok();
    writeln!(t, "[simdev]").ok();
    match actuator {
        Some(a) => {
            writeln!(
                t,
                "# The actuator's model (both sides' mean), for the simulated device."
            )
            .ok();
            let keys = [
                (
                    "natural_freq_hz",
                    a.natural_freq_hz,
                    format!("{:.3}", a.natural_freq_hz),
                ),
                (
                    "damping_ratio",
                    a.damping_ratio,
                    format!("{:.4}", a.damping_ratio),
                ),
                ("delay_s", a.delay_s, format!("{:.6}", a.delay_s)),
            ];
            for (key, value, text) in keys {
                match simdev_clamp(key, value) {
                    Ok(()) => writeln!(t, "{key} = {text}").ok(),
                    Err((allowed, why)) => writeln!(
                        t,
                        "# identified {key} = {text}, but the simulated device refuses it ({why}):\n\
                         # the nearest value it accepts instead\n{key} = {allowed}"
                    )
                    .ok(),
                };
            }
        }
        None => {
            writeln!(t, "# no model: a side could not be fitted").ok();
        }
    }
    t
}

fn write_bode(path: &Path, id: &Identification) -> anyhow::Result<()> {
    let mut gain = Vec::new();
    let mut phase = Vec::new();
    let mut coherence = Vec::new();
    for (s, r) in id.sides.iter().enumerate() {
        let freqs: Vec<f64> = r.points.iter().map(|p| p.freq_hz).collect();
        let db = |g: f64| 20.0 * g.log10();
        gain.push(Series {
            label: format!("{} measured", SIDES[s]),
            x: freqs.clone(),
            y: r.points.iter().map(|p| db(p.response.norm())).collect(),
            colour: Some(s),
            ..Default::default()
        });
        phase.push(Series {
            label: format!("{} measured", SIDES[s]),
            x: freqs.clone(),
            y: unwrap_deg(r.points.iter().map(|p| p.response.arg())),
            colour: Some(s),
            ..Default::default()
        });
        if let Ok(f) = &r.chain {
            // The model on a fine grid: its curve, not only its values at the lines.
            let lo = freqs.first().copied().unwrap_or(1.0);
            let hi = freqs.last().copied().unwrap_or(100.0);
            let fine: Vec<f64> = (0..200)
                .map(|i| lo * (hi / lo).powf(i as f64 / 199.0))
                .collect();
            let (g, p) = model_curve(Some(&f.model), &fine);
            gain.push(Series {
                label: format!("{} fitted model", SIDES[s]),
                x: fine.clone(),
                y: g.into_iter().map(db).collect(),
                colour: Some(s),
                dashed: true,
                ..Default::default()
            });
            phase.push(Series {
                label: format!("{} fitted model", SIDES[s]),
                x: fine,
                y: p,
                colour: Some(s),
                dashed: true,
                ..Default::default()
            });
        }
        coherence.push(Series {
            label: SIDES[s].to_string(),
            x: freqs,
            y: r.points.iter().map(|p| p.coherence).collect(),
            colour: Some(s),
            ..Default::default()
        });
    }
    let panels = [
        Panel {
            title: "Gain, command -> measured position".into(),
            x_label: "frequency [Hz]".into(),
            y_label: "gain [dB]".into(),
            series: gain,
            log_x: true,
        },
        Panel {
            title: "Phase".into(),
            x_label: "frequency [Hz]".into(),
            y_label: "phase [deg]".into(),
            series: phase,
            log_x: true,
        },
        Panel {
            title: "Coherence".into(),
            x_label: "frequency [Hz]".into(),
            y_label: "coherence [-]".into(),
            series: coherence,
            log_x: true,
        },
    ];
    write_png(
        path,
        "Actuator identification: measured (solid) and fitted delay + second-order model (dashed)",
        &panels,
        1,
        1200,
        1300,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::analysis::SideResult;
    use super::*;
    use hisrig_model::identify::{fit_actuator, FrfPoint};
    use hisrig_runtime::config::RigConfig;

    fn side(delay_s: f64) -> SideResult {
        let m = ActuatorModel {
            delay_s,
            natural_freq_hz: 45.0,
            damping_ratio: 0.65,
            gain: 1.0,
        };
        let points: Vec<FrfPoint> = (1..30)
            .map(|i| FrfPoint {
                freq_hz: 4.0 * i as f64,
                response: m.response(4.0 * i as f64),
                coherence: 1.0,
            })
            .collect();
        SideResult {
            chain: fit_actuator(&points, 0.9),
            actuator: fit_actuator(&points, 0.9),
            points,
            loop_delay_s: 0.0005,
            feedback_age_s: 0.0,
            time_source: hisrig_runtime::record::log::TimeSource::ReceiveTime,
            limited_max_m: 0.0,
        }
    }

    #[test]
    fn the_snippet_loads_as_rig_config_and_clamps_what_the_simdev_refuses() {
        let id = Identification {
            sides: [side(0.004), side(0.006)],
            periods: 3,
            resolution_hz: 1.0,
            overruns: 0,
        };
        let text = snippet(&id, "test run");
        let cfg = RigConfig::from_toml_str(&text).unwrap();
        assert!((cfg.simdev.delay_s - 0.005).abs() < 1e-6, "{text}");
        assert!((cfg.simdev.natural_freq_hz - 45.0).abs() < 1e-3);
        assert!((cfg.simdev.damping_ratio - 0.65).abs() < 1e-4);
        let lf = 0.005 + 2.0 * 0.65 / (std::f64::consts::TAU * 45.0);
        assert!((cfg.hil.compensation.delay_s - lf).abs() < 1e-5, "{text}");
        // Everything else stays as it was.
        assert_eq!(
            cfg.hil.compensation.kind,
            RigConfig::default().hil.compensation.kind
        );
        assert_eq!(cfg.rig, RigConfig::default().rig);

        // 2 ms is below what the simulated device accepts: the nearest, said so.
        let id = Identification {
            sides: [side(0.002), side(0.002)],
            periods: 3,
            resolution_hz: 1.0,
            overruns: 0,
        };
        let text = snippet(&id, "test run");
        let cfg = RigConfig::from_toml_str(&text).unwrap();
        assert_eq!(cfg.simdev.delay_s, 0.003);
        assert!(text.contains("# identified delay_s = 0.002000, but the simulated device refuses it (simdev.delay_s = 0.002: must be in [0.003, 0.01] s)"), "{text}");
    }
}
