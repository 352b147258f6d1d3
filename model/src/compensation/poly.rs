//! Polynomial extrapolation of the desired displacement a fixed delay ahead
//! (Horiuchi et al. 1999), in Lagrange form on the loop's uniform grid.
//!
//! Only displacement samples are used, not the model's exact velocity: the
//! classical scheme, the same for every order, and nothing to choose between
//! when the velocity disagrees with the displacement history.

/// Highest supported order.
pub const MAX_ORDER: usize = 3;

/// The extrapolator: the last `order + 1` desired samples and the Lagrange
/// weights for each order up to `order`, precomputed.
#[derive(Debug, Clone)]
pub(crate) struct Poly {
    /// `weights[n][i]`: weight of the sample `i` cycles old in the order-`n` fit.
    weights: [[f64; MAX_ORDER + 1]; MAX_ORDER + 1],
    /// Newest first.
    history_m: [f64; MAX_ORDER + 1],
    /// Valid samples in `history_m` (at most `order + 1`).
    filled: usize,
    order: usize,
}

impl Poly {
    /// `ahead` is the delay in cycles (`delay_s / dt_s`, need not be whole).
    pub(crate) fn new(order: usize, ahead: f64) -> Poly {
        let order = order.clamp(1, MAX_ORDER);
        let mut weights = [[0.0; MAX_ORDER + 1]; MAX_ORDER + 1];
        for (n, w) in weights.iter_mut().enumerate() {
            // Nodes at t = 0, -1, ..., -n cycles; evaluate at t = ahead.
            for (i, wi) in w.iter_mut().enumerate().take(n + 1) {
                *wi = (0..=n)
                    .filter(|&j| j != i)
                    .map(|j| (ahead + j as f64) / (j as f64 - i as f64))
                    .product();
            }
        }
        Poly {
            weights,
            history_m: [0.0; MAX_ORDER + 1],
            filled: 0,
            order,
        }
    }

    /// Takes this cycle's desired displacement, returns the extrapolation. Until
    /// `order + 1` samples have arrived the order is what they support (order 0
    /// on the first cycle: the sample itself). A non-finite sample restarts the
    /// history, so it never enters a later fit, and returns NaN.
    pub(crate) fn command(&mut self, desired_m: f64) -> f64 {
        if !desired_m.is_finite() {
            self.reset();
            return f64::NAN;
        }
        self.history_m.copy_within(0..MAX_ORDER, 1);
        self.history_m[0] = desired_m;
        self.filled = (self.filled + 1).min(self.order + 1);
        let w = &self.weights[self.filled - 1];
        w.iter()
            .zip(&self.history_m)
            .take(self.filled)
            .map(|(w, x)| w * x)
            .sum()
    }

    /// Forgets the history.
    pub(crate) fn reset(&mut self) {
        self.filled = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one_and_reproduce_a_line() {
        let p = Poly::new(3, 7.5);
        for n in 0..=MAX_ORDER {
            let s: f64 = p.weights[n].iter().take(n + 1).sum();
            assert!((s - 1.0).abs() < 1e-12, "order {n}: {s}");
        }
        // First-order weights at 7.5 cycles ahead: 8.5 x0 - 7.5 x1.
        assert!((p.weights[1][0] - 8.5).abs() < 1e-12);
        assert!((p.weights[1][1] + 7.5).abs() < 1e-12);
    }

    #[test]
    fn no_delay_passes_the_sample_through() {
        let mut p = Poly::new(2, 0.0);
        for k in 0..10 {
            let x = (k as f64 * 0.3).sin();
            assert!((p.command(x) - x).abs() < 1e-15);
        }
    }
}
