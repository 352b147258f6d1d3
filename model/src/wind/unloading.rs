//! Wheel unloading index of a bogie, from 2 Hz low-passed wheel forces, and the
//! 2nd-order Butterworth low-pass it uses.

use std::f64::consts::{PI, SQRT_2};

use super::WindError;

/// Static vertical wheel force Q0 of the test car (N): (33630 + 2 x 3500 +
/// 4 x 1500) kg x g / 8 wheels.
pub const STATIC_WHEEL_FORCE_N: f64 = 57_200.0;
/// The usual limit of the unloading index.
pub const UNLOADING_INDEX_LIMIT: f64 = 0.9;
/// Cut-off of the wheel-force low-pass before the index (Hz).
pub const UNLOADING_FILTER_CUTOFF_HZ: f64 = 2.0;

/// UI = 1 - (Q_1 + Q_2) / (2 Q0): `q_unloaded_n` are the vertical forces of the
/// unloaded-side (windward) wheels of the bogie's two wheelsets, already
/// filtered. 0 at the static load, 1 when both wheels lift.
pub fn unloading_index(q_unloaded_n: [f64; 2], q0_n: f64) -> f64 {
    1.0 - (q_unloaded_n[0] + q_unloaded_n[1]) / (2.0 * q0_n)
}

/// 2nd-order Butterworth low-pass, bilinear transform prewarped at the cut-off,
/// one f64 biquad (transposed direct form II). Causal: it lags (90 degrees at the
/// cut-off); filter forwards and backwards offline for zero phase. The one filter
/// type used for unloading everywhere, so results are comparable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass2 {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    z1: f64,
    z2: f64,
}

impl LowPass2 {
    /// A filter with cut-off `cutoff_hz` (-3 dB) at `sample_rate_hz`, at rest at 0.
    pub fn new(cutoff_hz: f64, sample_rate_hz: f64) -> Result<LowPass2, WindError> {
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(WindError::invalid(
                "sample_rate_hz",
                sample_rate_hz,
                "must be a positive finite number",
            ));
        }
        if !(cutoff_hz.is_finite() && cutoff_hz > 0.0 && cutoff_hz < 0.5 * sample_rate_hz) {
            return Err(WindError::invalid(
                "cutoff_hz",
                cutoff_hz,
                format!(
                    "must be in (0, {}) Hz (below Nyquist)",
                    0.5 * sample_rate_hz
                ),
            ));
        }
        // Prewarping puts the analogue -3 dB point exactly at the cut-off.
        let k = (PI * cutoff_hz / sample_rate_hz).tan();
        let k2 = k * k;
        let norm = 1.0 / (1.0 + SQRT_2 * k + k2);
        let b0 = k2 * norm;
        Ok(LowPass2 {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k2 - 1.0) * norm,
            a2: (1.0 - SQRT_2 * k + k2) * norm,
            z1: 0.0,
            z2: 0.0,
        })
    }

    /// Sets the state to a steady input `x` (output `x`), so a signal that starts
    /// at a static value, like a wheel force at Q0, has no start-up transient.
    pub fn reset(&mut self, x: f64) {
        self.z1 = x * (1.0 - self.b0);
        self.z2 = x * (self.b2 - self.a2);
    }

    /// Filters one sample.
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.z1;
        self.z1 = self.b1 * x - self.a1 * y + self.z2;
        self.z2 = self.b2 * x - self.a2 * y;
        y
    }
}

/// Running unloading index of one bogie: filters the two unloaded-side wheel
/// forces at 2 Hz and tracks the maximum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnloadingIndex {
    q0_n: f64,
    filters: [LowPass2; 2],
    max: f64,
}

impl UnloadingIndex {
    /// For wheel forces sampled at `sample_rate_hz` around the static force `q0_n`;
    /// the filters start at rest at Q0.
    pub fn new(q0_n: f64, sample_rate_hz: f64) -> Result<UnloadingIndex, WindError> {
        if !(q0_n.is_finite() && q0_n > 0.0) {
            return Err(WindError::invalid(
                "q0_n",
                q0_n,
                "must be a positive finite number",
            ));
        }
        let mut f = LowPass2::new(UNLOADING_FILTER_CUTOFF_HZ, sample_rate_hz)?;
        f.reset(q0_n);
        Ok(UnloadingIndex {
            q0_n,
            filters: [f, f],
            max: f64::NEG_INFINITY,
        })
    }

    /// Takes the raw unloaded-side wheel forces of the two wheelsets (N) and
    /// returns the index from their filtered values.
    pub fn step(&mut self, q_unloaded_n: [f64; 2]) -> f64 {
        let q = [
            self.filters[0].step(q_unloaded_n[0]),
            self.filters[1].step(q_unloaded_n[1]),
        ];
        let ui = unloading_index(q, self.q0_n);
        self.max = self.max.max(ui);
        ui
    }

    /// Largest index so far (-inf before the first step).
    pub fn max(&self) -> f64 {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steady-state gain at `f_hz` of a filter run at `fs_hz`, from a sine.
    fn gain(f_hz: f64, fs_hz: f64) -> f64 {
        let mut lp = LowPass2::new(2.0, fs_hz).unwrap();
        let n = (20.0 * fs_hz) as usize;
        let mut peak = 0.0_f64;
        for i in 0..n {
            let t = i as f64 / fs_hz;
            let y = lp.step((std::f64::consts::TAU * f_hz * t).sin());
            if i > n / 2 {
                peak = peak.max(y.abs());
            }
        }
        peak
    }

    #[test]
    fn butterworth_response_at_dc_cutoff_and_a_decade_above() {
        // |H| = 1 / sqrt(1 + (f / fc)^4) for the analogue prototype.
        assert!((gain(0.05, 1000.0) - 1.0).abs() < 1e-3);
        assert!((gain(2.0, 1000.0) - 0.5f64.sqrt()).abs() < 2e-3);
        let g20 = gain(20.0, 1000.0);
        assert!(
            (g20 / (1.0 / (1.0f64 + 1e4).sqrt()) - 1.0).abs() < 0.05,
            "{g20}"
        );
    }

    #[test]
    fn step_response_overshoots_4_3_percent() {
        // 2nd-order Butterworth (zeta = 1/sqrt 2): overshoot exp(-pi) = 4.32 %.
        let mut lp = LowPass2::new(2.0, 1000.0).unwrap();
        let y = (0..5000).map(|_| lp.step(1.0)).fold(0.0_f64, f64::max);
        assert!((y - 1.0 - (-PI).exp()).abs() < 2e-3, "{y}");
    }

    #[test]
    fn reset_starts_in_steady_state() {
        let mut lp = LowPass2::new(2.0, 500.0).unwrap();
        lp.reset(57_200.0);
        for _ in 0..100 {
            let y = lp.step(57_200.0);
            // The stored coefficients' DC gain is 1 to about 1e-13 (b0 is small,
            // ~ (pi fc / fs)^2), nothing more.
            assert!((y / 57_200.0 - 1.0).abs() < 1e-11, "{y}");
        }
    }

    #[test]
    fn static_wheel_force_is_the_cars_weight_over_eight_wheels() {
        let q0 = (33_630.0 + 2.0 * 3_500.0 + 4.0 * 1_500.0) * 9.81 / 8.0;
        assert!((q0 / STATIC_WHEEL_FORCE_N - 1.0).abs() < 1e-3, "{q0}");
    }

    #[test]
    fn index_is_zero_static_one_lifted_and_lags_a_sudden_unloading() {
        assert_eq!(unloading_index([57_200.0; 2], 57_200.0), 0.0);
        assert_eq!(unloading_index([0.0; 2], 57_200.0), 1.0);
        assert_eq!(unloading_index([28_600.0, 0.0], 57_200.0), 0.75);
        let mut ui = UnloadingIndex::new(STATIC_WHEEL_FORCE_N, 1000.0).unwrap();
        assert!(ui.step([STATIC_WHEEL_FORCE_N; 2]).abs() < 1e-12);
        // A 10 ms spike to zero barely shows through the 2 Hz filter.
        for _ in 0..10 {
            ui.step([0.0; 2]);
        }
        for _ in 0..1000 {
            ui.step([STATIC_WHEEL_FORCE_N; 2]);
        }
        assert!(ui.max() > 0.0 && ui.max() < 0.1, "{}", ui.max());
        // A lasting unloading to 10 % of Q0 settles at 0.9.
        for _ in 0..5000 {
            ui.step([0.1 * STATIC_WHEEL_FORCE_N; 2]);
        }
        assert!((ui.step([0.1 * STATIC_WHEEL_FORCE_N; 2]) - 0.9).abs() < 1e-6);
        assert!(UnloadingIndex::new(0.0, 1000.0).is_err());
        assert!(LowPass2::new(600.0, 1000.0).is_err());
    }
}
