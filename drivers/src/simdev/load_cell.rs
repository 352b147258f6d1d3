//! One load cell: the rod force through a first-order low-pass at the cell's
//! bandwidth, plus noise and bias, saturating at its range, minus a zero offset.

/// A load cell stepped at the device's internal rate.
#[derive(Debug, Clone)]
pub struct LoadCell {
    /// Filter coefficient 1 - e^(-2 pi f_c dt): the exact discretisation of a
    /// first-order lag for a force held over the step, stable for any bandwidth.
    alpha: f64,
    filtered_n: f64,
    bias_n: f64,
    raw_n: f64,
    offset_n: f64,
    range_n: f64,
}

impl LoadCell {
    /// A cell of `bandwidth_hz` and `range_n` stepped at `dt_s`, settled at `initial_n`.
    pub fn new(bandwidth_hz: f64, dt_s: f64, range_n: f64, initial_n: f64) -> LoadCell {
        LoadCell {
            alpha: 1.0 - (-2.0 * std::f64::consts::PI * bandwidth_hz * dt_s).exp(),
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
        self.filtered_n += self.alpha * (force_n - self.filtered_n);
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
        // A first-order lag reaches 1 - 1/e after its time constant 1 / (2 pi f_c).
        let tc_steps = (1.0 / (2.0 * std::f64::consts::PI * 100.0) / dt).round() as usize;
        for _ in 0..tc_steps {
            c.step(1000.0, 0.0, 0.0);
        }
        let frac = c.reading_n() / 1000.0;
        assert!((frac - (1.0 - (-1.0f64).exp())).abs() < 0.03, "{frac}");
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
}
