//! A pure delay + second-order model of an actuator, and its fit to a measured
//! frequency response: a coarse grid over natural frequency and damping (gain
//! and delay from each grid point's residual in closed form), then
//! Levenberg-Marquardt on the relative complex error.

use std::f64::consts::TAU;

use nalgebra::{Matrix4, Vector4};

use super::{Complex, FrfPoint};

/// Command to measured position of a servo-hydraulic actuator:
/// `H(f) = gain e^(-j 2 pi f delay_s) / (1 - (f/f_n)^2 + j 2 zeta f/f_n)`
/// (the model of `[simdev]`, with its gain).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorModel {
    /// Pure transport delay (s).
    pub delay_s: f64,
    /// Natural frequency f_n (Hz).
    pub natural_freq_hz: f64,
    /// Damping ratio zeta.
    pub damping_ratio: f64,
    /// Static gain (position per command).
    pub gain: f64,
}

impl ActuatorModel {
    /// The response at `freq_hz`.
    pub fn response(&self, freq_hz: f64) -> Complex {
        let r = freq_hz / self.natural_freq_hz;
        let second = Complex::new(1.0 - r * r, 2.0 * self.damping_ratio * r);
        Complex::from_polar(self.gain, -TAU * freq_hz * self.delay_s) / second
    }

    /// The delay the model shows at low frequency (s): the pure delay plus the
    /// second-order lag's group delay at zero frequency, 2 zeta / omega_n. This is
    /// the delay a compensator that extrapolates the command must look ahead.
    pub fn low_frequency_delay_s(&self) -> f64 {
        self.delay_s + 2.0 * self.damping_ratio / (TAU * self.natural_freq_hz)
    }
}

/// The fitted model and how well it fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorFit {
    /// The model.
    pub model: ActuatorModel,
    /// RMS over the lines used of |H_model - H| / |H|.
    pub rms_relative_error: f64,
    /// Largest |H_model - H| / |H| over the lines used.
    pub max_relative_error: f64,
    /// Lines used (coherence at least the minimum).
    pub lines_used: usize,
}

/// Why no model could be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// Too few lines with enough coherence.
    #[error("only {used} lines have a coherence of at least {min_coherence} (4 needed): raise the amplitude, or check that the actuator moves")]
    TooFewLines {
        /// Lines that qualified.
        used: usize,
        /// The coherence asked for.
        min_coherence: f64,
    },
    /// The measured response is not finite or is zero somewhere.
    #[error("the measured response is not finite or is zero at {freq_hz} Hz")]
    BadResponse {
        /// The line at fault.
        freq_hz: f64,
    },
}

/// The longest delay the starting grid looks at (s): the compensator's own
/// bound (`compensation.delay_s` is at most 0.05).
const MAX_DELAY_S: f64 = 0.05;

/// Steps of the starting grid's delays (1 ms apart).
const GRID_DELAYS: usize = 50;

/// One line of the fit: frequency, measurement, weight.
#[derive(Clone, Copy)]
struct Line {
    f_hz: f64,
    h: Complex,
    w: f64,
}

/// Parameters in the solver's form: delay (s), ln f_n, ln zeta, gain.
fn model_of(p: &Vector4<f64>) -> ActuatorModel {
    ActuatorModel {
        delay_s: p[0],
        natural_freq_hz: p[1].exp(),
        damping_ratio: p[2].exp(),
        gain: p[3],
    }
}

/// The weighted relative residual of `model` at each line (real, imaginary).
fn residuals(lines: &[Line], model: &ActuatorModel, out: &mut Vec<f64>) {
    out.clear();
    for l in lines {
        let e = (model.response(l.f_hz) - l.h) / l.h.norm() * l.w;
        out.push(e.re);
        out.push(e.im);
    }
}

fn cost(lines: &[Line], model: &ActuatorModel) -> f64 {
    lines
        .iter()
        .map(|l| ((model.response(l.f_hz) - l.h) / l.h.norm()).norm_sqr() * l.w * l.w)
        .sum()
}

/// The best gain and delay for a given f_n and zeta: the measurement over the
/// second-order part should be gain e^(-j omega delay); its mean magnitude and
/// the slope of its unwrapped phase through the origin.
fn gain_and_delay(lines: &[Line], fn_hz: f64, zeta: f64) -> (f64, f64) {
    let unit = ActuatorModel {
        delay_s: 0.0,
        natural_freq_hz: fn_hz,
        damping_ratio: zeta,
        gain: 1.0,
    };
    let (mut g, mut wsum, mut num, mut den) = (0.0, 0.0, 0.0, 0.0);
    let mut prev = 0.0;
    for l in lines {
        let r = l.h / unit.response(l.f_hz);
        let mut phase = r.arg();
        // Unwrap along increasing frequency.
        while phase - prev > std::f64::consts::PI {
            phase -= TAU;
        }
        while phase - prev < -std::f64::consts::PI {
            phase += TAU;
        }
        prev = phase;
        let omega = TAU * l.f_hz;
        g += l.w * r.norm();
        wsum += l.w;
        num += l.w * omega * phase;
        den += l.w * omega * omega;
    }
    (g / wsum, -num / den)
}

/// Fits [`ActuatorModel`] to the lines of `points` whose coherence is at least
/// `min_coherence`, each weighted by the square root of its coherence, on the
/// relative error (so the small high-frequency responses count as much as the
/// large low-frequency ones).
pub fn fit_actuator(points: &[FrfPoint], min_coherence: f64) -> Result<ActuatorFit, FitError> {
    let mut lines: Vec<Line> = Vec::new();
    for p in points {
        if !(p.response.re.is_finite() && p.response.im.is_finite() && p.response.norm() > 0.0) {
            return Err(FitError::BadResponse { freq_hz: p.freq_hz });
        }
        if p.coherence >= min_coherence {
            lines.push(Line {
                f_hz: p.freq_hz,
                h: p.response,
                w: p.coherence.sqrt(),
            });
        }
    }
    lines.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
    if lines.len() < 4 {
        return Err(FitError::TooFewLines {
            used: lines.len(),
            min_coherence,
        });
    }
    let f_max = lines.last().map_or(1.0, |l| l.f_hz);
    // Coarse grid: f_n from f_max / 20 to 4 f_max, zeta from 0.1 to 2.
    let mut best = (f64::INFINITY, Vector4::zeros());
    for i in 0..40 {
        let fn_hz = f_max / 20.0 * 80f64.powf(i as f64 / 39.0);
        for j in 0..12 {
            let zeta = 0.1 * 20f64.powf(j as f64 / 11.0);
            let (g, d) = gain_and_delay(&lines, fn_hz, zeta);
            // The phase slope, and a grid of delays: where the lines are sparse
            // against a long delay the unwrapped phase can slip a turn.
            let grid = (0..=GRID_DELAYS).map(|k| MAX_DELAY_S * k as f64 / GRID_DELAYS as f64);
            for d in std::iter::once(d).chain(grid) {
                let p = Vector4::new(d, fn_hz.ln(), zeta.ln(), g);
                let c = cost(&lines, &model_of(&p));
                if c < best.0 {
                    best = (c, p);
                }
            }
        }
    }
    let (mut c, mut p) = best;
    let mut lambda = 1e-3;
    let mut r = Vec::with_capacity(2 * lines.len());
    let mut rp = Vec::with_capacity(2 * lines.len());
    let mut rm = Vec::with_capacity(2 * lines.len());
    let steps = [1e-7, 1e-6, 1e-6, 1e-7];
    for _ in 0..200 {
        residuals(&lines, &model_of(&p), &mut r);
        let mut jac = vec![Vector4::zeros(); r.len()];
        for (k, &h) in steps.iter().enumerate() {
            let mut q = p;
            q[k] += h;
            residuals(&lines, &model_of(&q), &mut rp);
            q[k] -= 2.0 * h;
            residuals(&lines, &model_of(&q), &mut rm);
            for (row, (a, b)) in jac.iter_mut().zip(rp.iter().zip(&rm)) {
                row[k] = (a - b) / (2.0 * h);
            }
        }
        let mut jtj = Matrix4::zeros();
        let mut jtr = Vector4::zeros();
        for (row, &ri) in jac.iter().zip(&r) {
            jtj += row * row.transpose();
            jtr += row * ri;
        }
        let mut improved = false;
        while lambda < 1e12 {
            let mut a = jtj;
            for k in 0..4 {
                a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
            }
            let Some(step) = a.lu().solve(&(-jtr)) else {
                lambda *= 10.0;
                continue;
            };
            let q = p + step;
            let cq = cost(&lines, &model_of(&q));
            if cq.is_finite() && cq < c {
                let converged = (c - cq) <= 1e-15 * c.max(1e-30) || step.norm() < 1e-12;
                (p, c) = (q, cq);
                lambda = (lambda / 10.0).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    let model = model_of(&p);
    let errs: Vec<f64> = lines
        .iter()
        .map(|l| ((model.response(l.f_hz) - l.h) / l.h.norm()).norm())
        .collect();
    let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
    Ok(ActuatorFit {
        model,
        rms_relative_error: rms,
        max_relative_error: errs.iter().copied().fold(0.0, f64::max),
        lines_used: lines.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(model: &ActuatorModel, freqs: &[f64]) -> Vec<FrfPoint> {
        freqs
            .iter()
            .map(|&f| FrfPoint {
                freq_hz: f,
                response: model.response(f),
                coherence: 1.0,
            })
            .collect()
    }

    fn log_freqs(f0: f64, f1: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| f0 * (f1 / f0).powf(i as f64 / (n - 1) as f64))
            .collect()
    }

    #[test]
    fn the_closed_form_response_has_the_textbook_values() {
        let m = ActuatorModel {
            delay_s: 0.005,
            natural_freq_hz: 40.0,
            damping_ratio: 0.7,
            gain: 1.0,
        };
        // At f_n: magnitude 1 / (2 zeta), phase -90 deg minus the delay's.
        let h = m.response(40.0);
        assert!((h.norm() - 1.0 / 1.4).abs() < 1e-12);
        let expect = -std::f64::consts::FRAC_PI_2 - TAU * 40.0 * 0.005;
        assert!((h.arg() - expect).abs() < 1e-12);
        assert!((m.response(0.0) - Complex::new(1.0, 0.0)).norm() < 1e-15);
        assert!((m.low_frequency_delay_s() - (0.005 + 1.4 / (TAU * 40.0))).abs() < 1e-15);
    }

    #[test]
    fn an_exact_delay_and_second_order_response_is_recovered() {
        for (d, f, z, g) in [
            (0.003, 30.0, 0.3, 1.0),
            (0.005, 40.0, 0.7, 0.97),
            (0.008, 60.0, 1.5, 1.02),
            (0.010, 60.0, 0.7, 1.0),
        ] {
            let truth = ActuatorModel {
                delay_s: d,
                natural_freq_hz: f,
                damping_ratio: z,
                gain: g,
            };
            let fit = fit_actuator(&lines(&truth, &log_freqs(2.0, 120.0, 20)), 0.5).unwrap();
            let m = fit.model;
            assert!((m.delay_s - d).abs() < 1e-9, "{truth:?} -> {m:?}");
            assert!(
                (m.natural_freq_hz / f - 1.0).abs() < 1e-7,
                "{truth:?} -> {m:?}"
            );
            assert!(
                (m.damping_ratio / z - 1.0).abs() < 1e-6,
                "{truth:?} -> {m:?}"
            );
            assert!((m.gain / g - 1.0).abs() < 1e-8, "{truth:?} -> {m:?}");
            assert!(fit.rms_relative_error < 1e-8);
            assert_eq!(fit.lines_used, 20);
        }
    }

    #[test]
    fn noise_on_the_response_moves_the_fit_little_and_shows_in_the_error() {
        use rand::rngs::Xoshiro256PlusPlus;
        use rand::{RngExt, SeedableRng};
        let truth = ActuatorModel {
            delay_s: 0.005,
            natural_freq_hz: 40.0,
            damping_ratio: 0.7,
            gain: 1.0,
        };
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(11);
        let mut pts = lines(&truth, &log_freqs(2.0, 120.0, 40));
        // 2 % relative complex noise per line.
        for p in &mut pts {
            let e = Complex::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            p.response *= Complex::new(1.0, 0.0) + e * 0.04 * 3f64.sqrt();
        }
        let fit = fit_actuator(&pts, 0.5).unwrap();
        let m = fit.model;
        assert!((m.delay_s - 0.005).abs() < 2e-4, "{m:?}");
        assert!((m.natural_freq_hz / 40.0 - 1.0).abs() < 0.03, "{m:?}");
        assert!((m.damping_ratio / 0.7 - 1.0).abs() < 0.05, "{m:?}");
        assert!(
            fit.rms_relative_error > 0.005 && fit.rms_relative_error < 0.05,
            "{fit:?}"
        );
    }

    #[test]
    fn low_coherence_lines_are_left_out_and_too_few_refused() {
        let truth = ActuatorModel {
            delay_s: 0.004,
            natural_freq_hz: 50.0,
            damping_ratio: 0.6,
            gain: 1.0,
        };
        let mut pts = lines(&truth, &log_freqs(2.0, 120.0, 10));
        // Wild lines, marked incoherent: ignored.
        for p in pts.iter_mut().step_by(3) {
            p.response *= 3.0;
            p.coherence = 0.2;
        }
        let fit = fit_actuator(&pts, 0.5).unwrap();
        assert_eq!(fit.lines_used, 6);
        assert!((fit.model.delay_s - 0.004).abs() < 1e-9);
        let e = fit_actuator(&pts[..4], 0.5).unwrap_err();
        assert!(matches!(e, FitError::TooFewLines { used: 2, .. }), "{e}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Any actuator the rig could have, measured exactly on one side's lines
        /// of the default multisine (17 from 2 to 120 Hz), is recovered.
        #[test]
        fn any_exact_response_in_range_is_recovered(
            d in 0.0..0.04f64,
            f in 20.0..80.0f64,
            z in 0.3..1.5f64,
            g in 0.8..1.2f64,
        ) {
            let truth = ActuatorModel { delay_s: d, natural_freq_hz: f, damping_ratio: z, gain: g };
            let sparse: Vec<f64> = log_freqs(2.0, 120.0, 40).into_iter().step_by(2).collect();
            let m = fit_actuator(&lines(&truth, &sparse), 0.5).unwrap().model;
            proptest::prop_assert!((m.delay_s - d).abs() < 1e-7, "{:?} -> {:?}", truth, m);
            proptest::prop_assert!((m.natural_freq_hz / f - 1.0).abs() < 1e-5, "{:?} -> {:?}", truth, m);
            proptest::prop_assert!((m.damping_ratio / z - 1.0).abs() < 1e-5, "{:?} -> {:?}", truth, m);
        }
    }
}
