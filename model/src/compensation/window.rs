//! The sliding least-squares window of the adaptive compensator, kept as sums
//! over blocks of one update interval each.
//!
//! Each sample adds to the current block's normal-equation sums; a completed
//! block goes into a ring and the window's sums are the ring's total. That costs
//! a few multiply-adds per cycle, and a sum over the blocks (20 by default) per
//! update, instead of a pass over every sample; nothing is ever subtracted, so
//! rounding does not accumulate over a long run and a bad block leaves the window
//! once it is overwritten.

use nalgebra::{Matrix3, Vector3};

/// Normal-equation sums of the fit u = a . phi over some samples, with the sums
/// of the raw measured displacement for the motion gate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Sums {
    /// Sum of phi phi^T.
    pub phi_phi: Matrix3<f64>,
    /// Sum of phi u.
    pub phi_u: Vector3<f64>,
    /// Sum of the measured displacement (m).
    pub x_m: f64,
    /// Sum of its square (m^2).
    pub x2_m2: f64,
    /// Samples summed.
    pub n: usize,
}

impl Sums {
    const ZERO: Sums = Sums {
        phi_phi: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        phi_u: Vector3::new(0.0, 0.0, 0.0),
        x_m: 0.0,
        x2_m2: 0.0,
        n: 0,
    };

    fn add(&mut self, other: &Sums) {
        self.phi_phi += other.phi_phi;
        self.phi_u += other.phi_u;
        self.x_m += other.x_m;
        self.x2_m2 += other.x2_m2;
        self.n += other.n;
    }

    /// RMS of the measured displacement about its mean (m); NaN if no samples.
    pub(crate) fn rms_about_mean_m(&self) -> f64 {
        let n = self.n as f64;
        let mean = self.x_m / n;
        (self.x2_m2 / n - mean * mean).max(0.0).sqrt()
    }
}

/// The window: `n_blocks` blocks of `block_len` samples.
#[derive(Debug, Clone)]
pub(crate) struct Window {
    blocks: Vec<Sums>,
    /// Where the next completed block goes.
    next: usize,
    /// Blocks completed since the last restart, at most `blocks.len()`.
    complete: usize,
    current: Sums,
    block_len: usize,
}

impl Window {
    /// Allocates the ring (both counts at least 1).
    pub(crate) fn new(block_len: usize, n_blocks: usize) -> Window {
        Window {
            blocks: vec![Sums::ZERO; n_blocks.max(1)],
            next: 0,
            complete: 0,
            current: Sums::ZERO,
            block_len: block_len.max(1),
        }
    }

    /// Adds one sample (regressors `phi`, target `u`, raw measured `x_m`).
    /// Returns the window's sums when this sample completes a block and the
    /// window holds nothing but samples since the last restart.
    pub(crate) fn push(&mut self, phi: Vector3<f64>, u: f64, x_m: f64) -> Option<Sums> {
        let c = &mut self.current;
        c.phi_phi += phi * phi.transpose();
        c.phi_u += phi * u;
        c.x_m += x_m;
        c.x2_m2 += x_m * x_m;
        c.n += 1;
        if c.n < self.block_len {
            return None;
        }
        self.blocks[self.next] = self.current;
        self.current = Sums::ZERO;
        self.next = (self.next + 1) % self.blocks.len();
        self.complete = (self.complete + 1).min(self.blocks.len());
        if self.complete < self.blocks.len() {
            return None;
        }
        let mut total = Sums::ZERO;
        for b in &self.blocks {
            total.add(b);
        }
        Some(total)
    }

    /// Empties the window (the ring is kept, its contents no longer count).
    pub(crate) fn reset(&mut self) {
        self.next = 0;
        self.complete = 0;
        self.current = Sums::ZERO;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_the_last_full_window_once_per_block() {
        let mut w = Window::new(3, 2);
        let mut reports = Vec::new();
        for k in 0..12 {
            let x = k as f64;
            if let Some(s) = w.push(Vector3::new(x, 1.0, 0.0), 2.0 * x, x) {
                reports.push((k, s));
            }
        }
        // First report when 6 samples are in, then every 3.
        assert_eq!(reports.iter().map(|r| r.0).collect::<Vec<_>>(), [5, 8, 11]);
        let (_, s) = reports[2];
        // Samples 6..=11.
        assert_eq!(s.n, 6);
        assert_eq!(s.x_m, (6..12).sum::<i32>() as f64);
        assert_eq!(
            s.phi_phi[(0, 0)],
            (6..12).map(|k| (k * k) as f64).sum::<f64>()
        );
        assert_eq!(s.phi_phi[(0, 1)], s.x_m);
        assert_eq!(s.phi_u[0], 2.0 * s.phi_phi[(0, 0)]);
        assert!((s.rms_about_mean_m() - (35.0f64 / 12.0).sqrt()).abs() < 1e-12);
        w.reset();
        assert!((0..5).all(|_| w.push(Vector3::zeros(), 0.0, 0.0).is_none()));
        assert!(w.push(Vector3::zeros(), 0.0, 0.0).is_some());
    }
}
