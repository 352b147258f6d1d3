//! The identification excitation: one period of a periodic multisine
//! ([`crate::multisine::MultisineDesign`]) per actuator, with lines on whole
//! FFT bins of the period, log-spaced over the band, Schroeder phases (a low
//! crest factor), and the left and right actuators on interleaved lines, so
//! each side's response is read on lines the other side does not excite.
//! What is particular to the identification is here: the choice and sharing
//! out of the lines, their amplitude shape, and the scaling to a peak command.

use crate::multisine::{invalid, log_spaced, schroeder_phases, Level, MultisineDesign, Phases};
use crate::signals::SignalError;

/// Displacement amplitude of a line relative to the low-frequency ones: flat up
/// to this corner (Hz), then falling as 1/f^2, i.e. equal acceleration per line
/// above it, so the high lines do not use up the envelope's acceleration limit.
/// Not lower: a line must stay well above the protocol's 1 um position
/// resolution after the actuator's roll-off (at a 15 Hz corner the 120 Hz lines
/// of a 0.5 mm multisine were under 1 um and the fitted f_n 2 % low).
pub const ACCELERATION_CORNER_HZ: f64 = 50.0;

/// Relative displacement amplitude of a line at `freq_hz`: flat below
/// [`ACCELERATION_CORNER_HZ`], 1/f^2 above.
pub fn line_shape(freq_hz: f64) -> f64 {
    1.0 / (1.0 + (freq_hz / ACCELERATION_CORNER_HZ).powi(2))
}

/// One period of the identification multisine of both actuators.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentMultisine {
    rate_hz: f64,
    /// Samples per period.
    period_samples: usize,
    /// Each side's design `[left, right]`, one period.
    designs: [MultisineDesign; 2],
    /// Excited FFT bins per side `[left, right]`, increasing (the designs' bins).
    bins: [Vec<usize>; 2],
    /// One period of each side's signal at the loop's samples, peak |x| = `amplitude_m`.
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
    ) -> Result<IdentMultisine, SignalError> {
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(invalid("rate_hz", rate_hz, "must be positive"));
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
            return Err(invalid("lines", lines, "must be in [4, 2000]"));
        }
        if !(amplitude_m.is_finite() && amplitude_m > 0.0 && amplitude_m <= 0.065) {
            return Err(invalid(
                "amplitude_m",
                amplitude_m,
                "must be in (0, 0.065] m",
            ));
        }
        let mut all: Vec<usize> = log_spaced(f0_hz, f1_hz, lines)
            .map(|f| ((f / df).round() as usize).max(1))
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
        let design = |ks: &[usize]| {
            let shape: Vec<f64> = ks.iter().map(|&k| line_shape(k as f64 * df)).collect();
            // Schroeder's classic phases, by line index as for equal consecutive
            // lines: the excitation identify was validated with. On these sparse,
            // shaped lines they leave a crest factor near 3.4; the phases for the
            // actual bins and shape (Phases::Schroeder) give about 2.5, refined
            // (Phases::Refined) about 1.8, for more RMS at the same peak.
            let index: Vec<usize> = (1..=ks.len()).collect();
            let phases = schroeder_phases(&index, &vec![1.0; ks.len()]);
            // One period: the program repeats it.
            MultisineDesign::from_bins(
                n as f64 / rate_hz,
                1,
                ks,
                &shape,
                Phases::Given(phases),
                Level::Peak {
                    peak_m: amplitude_m,
                    samples: n,
                },
            )
        };
        let designs = [design(&bins[0])?, design(&bins[1])?];
        let [left, right] = [0, 1].map(|s| designs[s].stroke_table(n));
        Ok(IdentMultisine {
            rate_hz,
            period_samples: n,
            table: left.into_iter().zip(right).map(|(l, r)| [l, r]).collect(),
            designs,
            bins,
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

    /// The design of `side` (0 left, 1 right): its lines, amplitudes and phases.
    pub fn design(&self, side: usize) -> &MultisineDesign {
        &self.designs[side.min(1)]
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
    fn each_side_is_a_shared_design_shaped_flat_then_as_one_over_f_squared() {
        let s = IdentMultisine::new(1000.0, 1.0, 2.0, 120.0, 40, 5e-4).unwrap();
        for side in 0..2 {
            let d = s.design(side);
            assert_eq!(d.period_s(), s.period_s());
            let l = d.lines();
            let bins: Vec<usize> = l.iter().map(|l| l.bin).collect();
            assert_eq!(bins, s.bins(side));
            for x in l {
                // 1 / (1 + (f / 50)^2) relative to the first line's.
                let want =
                    (1.0 + (l[0].freq_hz / 50.0).powi(2)) / (1.0 + (x.freq_hz / 50.0).powi(2));
                assert!((x.amplitude_m / l[0].amplitude_m - want).abs() < 1e-12);
            }
            for m in 0..1000 {
                let t = m as f64 / 1000.0;
                assert!((s.sample(m)[side] - d.sample(t).z_m).abs() < 1e-15);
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
