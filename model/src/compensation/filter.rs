//! The low-pass filter that gives the adaptive compensator smooth derivatives of
//! a noisy signal: a 4th-order Butterworth whose states are the output and its
//! first three derivatives, discretised exactly (zero-order hold).
//!
//! The identification applies the same filter to the commands and to the
//! measured displacement. A linear time-invariant filter commutes with the
//! actuator's (linear) inverse model, so the filtered signals obey the same
//! relation as the raw ones and the fit is not biased by the filter's lag; the
//! derivatives are states of the filter, not finite differences, so they are
//! exact derivatives of its output. Fourth order, because the second derivative
//! of a 2nd-order filter's output still carries white measurement noise at full
//! high-frequency gain.

use nalgebra::{SMatrix, SVector};

/// Cutoff of the identification filter (Hz): above the 0.5-8 Hz the rig drives
/// and far below the 1 kHz loop, low enough that 2 um of measurement noise leaves
/// a few mm/s^2 in the second derivative.
pub const IDENTIFICATION_FILTER_HZ: f64 = 20.0;

/// Coefficients of the normalised 4th-order Butterworth denominator
/// p^4 + C3 p^3 + C2 p^2 + C1 p + 1.
const C1: f64 = 2.613_125_929_752_753;
const C2: f64 = 3.414_213_562_373_095;
const C3: f64 = C1;

/// One filter: states scaled by the cutoff (`z_i = y^(i) / w^i`) so the
/// transition matrix is well conditioned.
#[derive(Debug, Clone)]
pub(crate) struct DerivativeFilter {
    phi: SMatrix<f64, 4, 4>,
    gamma: SVector<f64, 4>,
    z: SVector<f64, 4>,
    w_rad_s: f64,
    started: bool,
}

impl DerivativeFilter {
    /// The filter at [`IDENTIFICATION_FILTER_HZ`] for the loop step `dt_s`.
    pub(crate) fn new(dt_s: f64) -> DerivativeFilter {
        let w = std::f64::consts::TAU * IDENTIFICATION_FILTER_HZ;
        // Continuous system dz/dt = w (A z + B x) in the scaled states; the input
        // is held over the step, so exp of the augmented matrix gives both parts.
        let mut aug = SMatrix::<f64, 5, 5>::zeros();
        aug[(0, 1)] = 1.0;
        aug[(1, 2)] = 1.0;
        aug[(2, 3)] = 1.0;
        aug[(3, 0)] = -1.0;
        aug[(3, 1)] = -C1;
        aug[(3, 2)] = -C2;
        aug[(3, 3)] = -C3;
        aug[(3, 4)] = 1.0;
        let e = (aug * (w * dt_s)).exp();
        DerivativeFilter {
            phi: e.fixed_view::<4, 4>(0, 0).into_owned(),
            gamma: e.fixed_view::<4, 1>(0, 4).into_owned(),
            z: SVector::zeros(),
            w_rad_s: w,
            started: false,
        }
    }

    /// Feeds one sample; returns the filtered value and its first and second
    /// derivatives (units of the input, per s, per s^2). The first sample sets the
    /// filter at rest on it, so a signal that starts away from zero gives no step
    /// transient. Returns `None` (and restarts) if the state is no longer finite.
    pub(crate) fn push(&mut self, x: f64) -> Option<[f64; 3]> {
        if !self.started {
            self.z = SVector::from([x, 0.0, 0.0, 0.0]);
            self.started = true;
        } else {
            self.z = self.phi * self.z + self.gamma * x;
        }
        if !self.z.iter().all(|v| v.is_finite()) {
            self.reset();
            return None;
        }
        let w = self.w_rad_s;
        Some([self.z[0], self.z[1] * w, self.z[2] * w * w])
    }

    /// Forgets the signal: the next sample starts the filter afresh.
    pub(crate) fn reset(&mut self) {
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Far below the cutoff the outputs are the signal delayed by the filter's
    /// group delay and its exact derivatives. The state returned by a push is the
    /// one a step later, with the sample held over that step: half a step less lag.
    #[test]
    fn derivatives_of_a_slow_sine_are_the_sines_derivatives() {
        let dt = 1e-3;
        let w = std::f64::consts::TAU * 0.5;
        let mut f = DerivativeFilter::new(dt);
        let lag = C1 / (std::f64::consts::TAU * IDENTIFICATION_FILTER_HZ) - 0.5 * dt;
        let mut worst = [0.0f64; 3];
        for k in 0..6000 {
            let t = k as f64 * dt;
            let [y, yd, ydd] = f.push((w * t).sin()).unwrap();
            if k > 2000 {
                let tl = t - lag;
                worst[0] = worst[0].max((y - (w * tl).sin()).abs());
                worst[1] = worst[1].max((yd - w * (w * tl).cos()).abs() / w);
                worst[2] = worst[2].max((ydd + w * w * (w * tl).sin()).abs() / (w * w));
            }
        }
        assert!(worst.iter().all(|&e| e < 2e-3), "{worst:?}");
    }

    #[test]
    fn steady_input_stays_put_and_overflow_restarts() {
        let mut f = DerivativeFilter::new(1e-3);
        for _ in 0..100 {
            let [y, yd, ydd] = f.push(0.004).unwrap();
            assert!((y - 0.004).abs() < 1e-15 && yd.abs() < 1e-12 && ydd.abs() < 1e-9);
        }
        assert!(f.push(f64::INFINITY).is_none());
        assert_eq!(f.push(1.0).unwrap(), [1.0, 0.0, 0.0]);
    }
}
