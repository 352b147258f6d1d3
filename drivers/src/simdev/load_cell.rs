//! One load cell: the rod force through a first-order low-pass at the cell's
//! bandwidth, plus noise and bias, saturating at its range, minus a zero offset.
//! The filter is the exact response of the continuous low-pass to the force
//! interpolated linearly between steps (first-order hold), so its frequency
//! response is `1 / (1 + j f / f_c)` to within `(2 pi f dt)^2 / 12` in gain and
//! with no phase error: what `[sensors]` can state as a first-order low-pass. (A
//! force held over the step would lead it by half a step.)

/// A load cell stepped at the device's internal rate.
#[derive(Debug, Clone)]
pub struct LoadCell {
    /// Filter coefficients of `y_k = a y_(k-1) + b0 x_k + b1 x_(k-1)`: with `a =
    /// e^(-dt / tau)`, the exact first-order lag of a force linear over the step,
    /// stable for any bandwidth (`b0 + b1 = 1 - a`: unit gain at rest).
    a: f64,
    b0: f64,
    b1: f64,
    /// The force of the previous step (N).
    last_force_n: f64,
    filtered_n: f64,
    bias_n: f64,
    raw_n: f64,
    offset_n: f64,
    range_n: f64,
}

impl LoadCell {
    /// A cell of `bandwidth_hz` and `range_n` stepped at `dt_s`, settled at `initial_n`.
    pub fn new(bandwidth_hz: f64, dt_s: f64, range_n: f64, initial_n: f64) -> LoadCell {
        let tau_s = 1.0 / (2.0 * std::f64::consts::PI * bandwidth_hz);
        let a = (-dt_s / tau_s).exp();
        let b0 = 1.0 - tau_s / dt_s * (1.0 - a);
        LoadCell {
            a,
            b0,
            b1: 1.0 - a - b0,
            last_force_n: initial_n,
            filtered_n: initial_n,
            bias_n: 0.0,
            raw_n: initial_n,
            offset_n: 0.0,
            range_n,
        }
    }

    /// One step with the true rod force `force_n`, this step's noise sample and
    /// the injected bias.
    pub fn step(&mut self, force_n: f64, noise_n: f64, bias_n: f64) {
        self.filtered_n =
            self.a * self.filtered_n + self.b0 * force_n + self.b1 * self.last_force_n;
        self.last_force_n = force_n;
        self.bias_n = bias_n;
        self.raw_n = self.filtered_n + noise_n + bias_n;
    }

    /// The reading beyond the cell's range (in either direction).
    pub fn overloaded(&self) -> bool {
        // A NaN reading counts as an overload, not as fine.
        self.raw_n.is_nan() || self.raw_n.abs() > self.range_n
    }

    /// The reading the cell reports (N): saturated at its range, less the zero offset.
    pub fn reading_n(&self) -> f64 {
        self.raw_n.clamp(-self.range_n, self.range_n) - self.offset_n
    }

    /// Takes the present reading as zero. The filtered force (plus any bias) is
    /// captured rather than the last noisy sample, as a real zeroing averages.
    pub fn zero(&mut self) {
        self.offset_n = self.filtered_n + self.bias_n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_filter_has_its_bandwidth_and_zeroing_removes_the_offset() {
        let dt = 1.0 / 2000.0;
        let mut c = LoadCell::new(100.0, dt, 60_000.0, 0.0);
        // A first-order lag of time constant tau = 1 / (2 pi f_c) answers a ramp
        // to 1 over the first step dt, then held, with 1 - (tau / dt) (e^(dt / tau)
        // - 1) e^(-t / tau) (about a step half a step late).
        let tau = 1.0 / (2.0 * std::f64::consts::PI * 100.0);
        let tc_steps = (tau / dt).round() as usize;
        for _ in 0..tc_steps {
            c.step(1000.0, 0.0, 0.0);
        }
        let frac = c.reading_n() / 1000.0;
        let t = tc_steps as f64 * dt;
        let expected = 1.0 - tau / dt * ((dt / tau).exp() - 1.0) * (-t / tau).exp();
        assert!((frac - expected).abs() < 1e-9, "{frac} vs {expected}");
        for _ in 0..1000 {
            c.step(1000.0, 0.0, 50.0);
        }
        assert!((c.reading_n() - 1050.0).abs() < 1e-6);
        c.zero();
        assert!(c.reading_n().abs() < 1e-6);
        c.step(1e6, 0.0, 0.0);
        assert!(c.overloaded());
        c.step(f64::NAN, 0.0, 0.0);
        assert!(c.overloaded());
    }

    /// The steady response to a sine is the continuous low-pass's: gain and phase
    /// of `1 / (1 + j f / f_c)` (no half-step lead of a held input).
    #[test]
    fn the_steady_response_is_the_continuous_first_order_one() {
        use std::f64::consts::TAU;
        let (dt, fc, f) = (1.0 / 2000.0, 100.0, 10.0);
        let mut c = LoadCell::new(fc, dt, 60_000.0, 0.0);
        let (mut re, mut im) = (0.0, 0.0);
        let n = (2.0 / f / dt).round() as usize;
        for k in 1..=3 * n {
            let t = k as f64 * dt;
            c.step(1000.0 * (TAU * f * t).sin(), 0.0, 0.0);
            if k > n {
                // First harmonic over the last two periods: y = Re(Y e^{jwt}).
                re += c.reading_n() * (TAU * f * t).cos();
                im -= c.reading_n() * (TAU * f * t).sin();
            }
        }
        let scale = 2.0 / (2 * n) as f64 / 1000.0;
        // Input phasor of 1000 sin(wt) is -1000 j: H = Y / (-1000 j).
        let (y_re, y_im) = (re * scale, im * scale);
        let (h_re, h_im) = (-y_im, y_re);
        let r = f / fc;
        let (e_re, e_im) = (1.0 / (1.0 + r * r), -r / (1.0 + r * r));
        assert!(
            (h_re - e_re).abs() < 2e-4 && (h_im - e_im).abs() < 2e-4,
            "H = {h_re} + {h_im} j, expected {e_re} + {e_im} j"
        );
    }
}
