//! The identification excitation: one period of a periodic multisine per
//! actuator, with lines on whole FFT bins of the period, log-spaced over the
//! band, Schroeder phases (a low crest factor), and the left and right
//! actuators on interleaved lines, so each side's response is read on lines the
//! other side does not excite.

use std::f64::consts::{PI, TAU};

/// Why an identification multisine cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MultisineError {
    /// A parameter out of range: its name, value and what is allowed.
    #[error("{key} = {value}: {allowed}")]
    Invalid {
        /// The parameter.
        key: &'static str,
        /// Its value as given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

fn invalid(key: &'static str, value: impl std::fmt::Display, allowed: String) -> MultisineError {
    MultisineError::Invalid {
        key,
        value: value.to_string(),
        allowed,
    }
}

/// Displacement amplitude of a line relative to the low-frequency ones: flat up
/// to this corner (Hz), then falling as 1/f^2, i.e. equal acceleration per line
/// above it, so the high lines do not use up the envelope's acceleration limit.
/// Not lower: a line must stay well above the protocol's 1 um position
/// resolution after the actuator's roll-off (at a 15 Hz corner the 120 Hz lines
/// of a 0.5 mm multisine were under 1 um and the fitted f_n 2 % low).
pub const ACCELERATION_CORNER_HZ: f64 = 50.0;

/// One period of the identification multisine of both actuators.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentMultisine {
    rate_hz: f64,
    /// Samples per period.
    period_samples: usize,
    /// Excited FFT bins per side `[left, right]`, increasing.
    bins: [Vec<usize>; 2],
    /// One period of each side's signal, peak |x| = `amplitude_m`.
    table: Vec<[f64; 2]>,
}

impl IdentMultisine {
    /// The multisine at loop rate `rate_hz` with period `period_s` (rounded to
    /// whole samples), `lines` log-spaced lines in all (shared out left, right,
    /// left, ...) between `f0_hz` and `f1_hz` (rounded to bins of `1 / period`,
    /// duplicates dropped), and peak command `amplitude_m` per side.
    pub fn new(
        rate_hz: f64,
        period_s: f64,
        f0_hz: f64,
        f1_hz: f64,
        lines: usize,
        amplitude_m: f64,
    ) -> Result<IdentMultisine, MultisineError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(invalid("rate_hz", rate_hz, "must be positive".into()));
        }
        if !(period_s.is_finite() && period_s * rate_hz >= 64.0 && period_s <= 100.0) {
            return Err(invalid(
                "period_s",
                period_s,
                format!("must be in [64 samples = {} s, 100] s", 64.0 / rate_hz),
            ));
        }
        let n = (period_s * rate_hz).round() as usize;
        let df = rate_hz / n as f64;
        if !(f0_hz.is_finite() && f0_hz >= df * 0.999) {
            return Err(invalid(
                "f0_hz",
                f0_hz,
                format!("must be at least 1 / period = {df} Hz"),
            ));
        }
        if !(f1_hz.is_finite() && f1_hz > f0_hz && f1_hz <= rate_hz / 8.0) {
            return Err(invalid(
                "f1_hz",
                f1_hz,
                format!(
                    "must be above f0_hz = {f0_hz} Hz and at most rate / 8 = {} Hz",
                    rate_hz / 8.0
                ),
            ));
        }
        if !(4..=2000).contains(&lines) {
            return Err(invalid("lines", lines, "must be in [4, 2000]".into()));
        }
        if !(amplitude_m.is_finite() && amplitude_m > 0.0 && amplitude_m <= 0.065) {
            return Err(invalid(
                "amplitude_m",
                amplitude_m,
                "must be in (0, 0.065] m".into(),
            ));
        }
        let mut all: Vec<usize> = (0..lines)
            .map(|i| {
                let f = f0_hz * (f1_hz / f0_hz).powf(i as f64 / (lines - 1) as f64);
                ((f / df).round() as usize).max(1)
            })
            .collect();
        all.dedup();
        if all.len() < 4 {
            return Err(invalid(
                "lines",
                lines,
                format!(
                    "only {} distinct bins of {df} Hz in the band: widen it or lengthen the period",
                    all.len()
                ),
            ));
        }
        let mut bins = [Vec::new(), Vec::new()];
        for (i, &k) in all.iter().enumerate() {
            bins[i % 2].push(k);
        }
        let mut table = vec![[0.0; 2]; n];
        for (side, ks) in bins.iter().enumerate() {
            let count = ks.len() as f64;
            for (i, &k) in ks.iter().enumerate() {
                let f = k as f64 * df;
                let a = 1.0 / (1.0 + (f / ACCELERATION_CORNER_HZ).powi(2));
                // Schroeder's phases for a flat spectrum; low enough a crest
                // factor for the shaped one too.
                let j = (i + 1) as f64;
                let phase = -PI * j * (j - 1.0) / count;
                for (m, row) in table.iter_mut().enumerate() {
                    // The bin index times the sample index, reduced first: exact phase.
                    let turns = ((k * m) % n) as f64 / n as f64;
                    row[side] += a * (TAU * turns + phase).cos();
                }
            }
            let peak = table.iter().map(|r| r[side].abs()).fold(0.0, f64::max);
            for row in &mut table {
                row[side] *= amplitude_m / peak;
            }
        }
        Ok(IdentMultisine {
            rate_hz,
            period_samples: n,
            bins,
            table,
        })
    }

    /// Samples per period.
    pub fn period_samples(&self) -> usize {
        self.period_samples
    }

    /// The period (s).
    pub fn period_s(&self) -> f64 {
        self.period_samples as f64 / self.rate_hz
    }

    /// Line spacing: 1 / period (Hz).
    pub fn resolution_hz(&self) -> f64 {
        self.rate_hz / self.period_samples as f64
    }

    /// The excited FFT bins of `side` (0 left, 1 right).
    pub fn bins(&self, side: usize) -> &[usize] {
        &self.bins[side.min(1)]
    }

    /// Sample `m` of the periodic signal (any `m`: it repeats), `[left, right]` (m).
    pub fn sample(&self, m: u64) -> [f64; 2] {
        self.table[(m % self.period_samples as u64) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_in_the_band_interleaved_and_the_peak_is_the_amplitude() {
        let s = IdentMultisine::new(1000.0, 1.0, 2.0, 120.0, 40, 2e-4).unwrap();
        assert_eq!(s.period_samples(), 1000);
        assert_eq!(s.resolution_hz(), 1.0);
        let (l, r) = (s.bins(0), s.bins(1));
        assert!(l.iter().all(|k| !r.contains(k)));
        assert!(l.len() + r.len() >= 30);
        assert!(l.iter().chain(r).all(|&k| (2..=120).contains(&k)));
        for side in 0..2 {
            let peak = (0..1000)
                .map(|m| s.sample(m)[side].abs())
                .fold(0.0, f64::max);
            assert!((peak - 2e-4).abs() < 1e-15);
            assert_eq!(s.sample(7)[side], s.sample(1007)[side]);
        }
    }

    #[test]
    fn each_side_has_power_on_its_own_lines_only() {
        use rustfft::FftPlanner;
        let s = IdentMultisine::new(1000.0, 0.5, 4.0, 100.0, 20, 1e-3).unwrap();
        let n = s.period_samples();
        let fft = FftPlanner::new().plan_fft_forward(n);
        for side in 0..2 {
            let mut x: Vec<super::super::Complex> = (0..n as u64)
                .map(|m| super::super::Complex::new(s.sample(m)[side], 0.0))
                .collect();
            fft.process(&mut x);
            for (k, v) in x.iter().enumerate().take(n / 2).skip(1) {
                let excited = s.bins(side).contains(&k);
                assert_eq!(v.norm() > 1e-9, excited, "side {side} bin {k}");
            }
        }
    }

    #[test]
    fn bad_parameters_are_named() {
        let e = IdentMultisine::new(1000.0, 1.0, 2.0, 400.0, 40, 1e-4).unwrap_err();
        assert!(e.to_string().starts_with("f1_hz = 400: "), "{e}");
        let e = IdentMultisine::new(1000.0, 1.0, 0.1, 100.0, 40, 1e-4).unwrap_err();
        assert!(e.to_string().starts_with("f0_hz = 0.1"), "{e}");
        let e = IdentMultisine::new(1000.0, 1.0, 2.0, 100.0, 40, 0.0).unwrap_err();
        assert!(e.to_string().starts_with("amplitude_m = 0"), "{e}");
    }
}
