//! How well the loop reproduces the model's wish, accumulated cycle by cycle
//! without allocating: tracking error against the desired strokes, and the energy
//! indicator (the energy the loop's lag adds to the model).
//!
//! Forces are rod forces in the HIS convention (F = A (p2 - p1), negative resists
//! compression), so the prototype absorbs -F dx. The model applies the measured
//! force F as if the prototype had moved as it asked (x_d); the prototype really
//! moved x_m. So the model sees the prototype absorb -F dx_d while it absorbed
//! -F dx_m: the difference, summed, is energy the loop put into the model. A pure delay against a spring k gives
//! pi k A^2 sin(omega tau) per cycle of amplitude A: positive, the negative
//! damping of the vehicle reference. It is judged against what the prototype
//! absorbed (sum of -F dx_m: dissipated plus stored).

/// Tracking and energy sums over the scenario (both actuators).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Quality {
    cycles: u64,
    sum_error_sq_m2: f64,
    sum_desired_sq_m2: f64,
    peak_error_m: f64,
    energy_added_j: f64,
    energy_absorbed_j: f64,
    previous: Option<([f64; 2], [f64; 2])>,
}

impl Quality {
    /// Takes one cycle: the strokes the model wanted now, the measured strokes and
    /// the measured forces (model units). Non-finite values are left out.
    pub fn observe(&mut self, desired_m: [f64; 2], measured_m: [f64; 2], force_n: [f64; 2]) {
        let finite = desired_m
            .iter()
            .chain(&measured_m)
            .chain(&force_n)
            .all(|x| x.is_finite());
        if !finite {
            self.previous = None;
            return;
        }
        self.cycles += 1;
        for i in 0..2 {
            let e = desired_m[i] - measured_m[i];
            self.sum_error_sq_m2 += e * e;
            self.sum_desired_sq_m2 += desired_m[i] * desired_m[i];
            self.peak_error_m = self.peak_error_m.max(e.abs());
        }
        if let Some((d0, m0)) = self.previous {
            for i in 0..2 {
                let dm = measured_m[i] - m0[i];
                let dd = desired_m[i] - d0[i];
                self.energy_added_j -= force_n[i] * (dm - dd);
                self.energy_absorbed_j -= force_n[i] * dm;
            }
        }
        self.previous = Some((desired_m, measured_m));
    }

    /// Cycles taken in.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// RMS of the tracking error over RMS of the desired stroke (NaN before any).
    pub fn rms_error_ratio(&self) -> f64 {
        (self.sum_error_sq_m2 / self.sum_desired_sq_m2).sqrt()
    }

    /// Largest tracking error over RMS of the desired stroke.
    pub fn peak_error_ratio(&self) -> f64 {
        let n = 2.0 * self.cycles as f64;
        self.peak_error_m / (self.sum_desired_sq_m2 / n).sqrt()
    }

    /// Energy the loop added to the model so far (J).
    pub fn energy_added_j(&self) -> f64 {
        self.energy_added_j
    }

    /// Energy the prototype absorbed so far (J).
    pub fn energy_absorbed_j(&self) -> f64 {
        self.energy_absorbed_j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sine against a spring with the measured motion `lag_s` behind.
    fn spring(lag_s: f64) -> Quality {
        let (k, a, f, dt) = (2e6, 0.002, 2.0, 1e-3);
        let w = 2.0 * std::f64::consts::PI * f;
        let mut q = Quality::default();
        for n in 0..1000 {
            let t = n as f64 * dt;
            let d = a * (w * t).sin();
            let m = a * (w * (t - lag_s)).sin();
            q.observe([d, -d], [m, -m], [-k * m, k * m]);
        }
        q
    }

    #[test]
    fn perfect_tracking_adds_no_energy() {
        let q = spring(0.0);
        assert_eq!(q.rms_error_ratio(), 0.0);
        assert!(q.energy_added_j().abs() < 1e-9, "{}", q.energy_added_j());
    }

    #[test]
    fn a_lag_against_a_spring_adds_the_energy_of_negative_damping() {
        let tau = 0.005;
        let q = spring(tau);
        let (k, a, w) = (2e6, 0.002, 2.0 * std::f64::consts::PI * 2.0);
        // Two cycles (1 s at 2 Hz), two sides.
        let want = 2.0 * 2.0 * std::f64::consts::PI * k * a * a * (w * tau).sin();
        let got = q.energy_added_j();
        assert!((got / want - 1.0).abs() < 0.02, "{got} vs {want}");
        // Tracking error of a lag: |1 - e^{-i w tau}| = 2 sin(w tau / 2).
        let ratio = 2.0 * (w * tau / 2.0).sin();
        assert!((q.rms_error_ratio() / ratio - 1.0).abs() < 0.01);
        assert!((q.peak_error_ratio() / (ratio * 2f64.sqrt()) - 1.0).abs() < 0.02);
    }
}
