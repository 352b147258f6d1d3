//! Timing statistics of a loop: a fixed histogram (no allocation when recording)
//! from which p50/p99/p99.9/max are read.

/// Histogram of durations at 1 us resolution up to `MAX_US`, plus an overflow count
/// and the exact maximum.
#[derive(Debug, Clone)]
pub struct Histogram {
    bins: Box<[u64]>,
    overflow: u64,
    count: u64,
    max_s: f64,
    sum_s: f64,
}

/// Longest duration binned individually (us); longer ones count as overflow and
/// percentiles falling there report the maximum.
pub const MAX_US: usize = 100_000;

impl Default for Histogram {
    fn default() -> Self {
        Histogram {
            bins: vec![0; MAX_US + 1].into_boxed_slice(),
            overflow: 0,
            count: 0,
            max_s: 0.0,
            sum_s: 0.0,
        }
    }
}

/// The usual summary of a timing distribution (seconds).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_s: f64,
    /// 99th percentile.
    pub p99_s: f64,
    /// 99.9th percentile.
    pub p999_s: f64,
    /// Largest.
    pub max_s: f64,
    /// Mean.
    pub mean_s: f64,
}

impl Histogram {
    /// Records one duration (negative values count as zero). Allocation-free.
    pub fn record(&mut self, d_s: f64) {
        let d_s = if d_s.is_finite() { d_s.max(0.0) } else { 0.0 };
        let us = (d_s * 1e6) as usize;
        match self.bins.get_mut(us) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
        self.count += 1;
        self.sum_s += d_s;
        if d_s > self.max_s {
            self.max_s = d_s;
        }
    }

    /// The duration below which a fraction `q` of samples lie (bin upper edge).
    pub fn quantile_s(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let target = (q * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (us, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= target {
                return ((us + 1) as f64 * 1e-6).min(self.max_s.max(us as f64 * 1e-6));
            }
        }
        self.max_s
    }

    /// p50, p99, p99.9, max and mean.
    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count,
            p50_s: self.quantile_s(0.5),
            p99_s: self.quantile_s(0.99),
            p999_s: self.quantile_s(0.999),
            max_s: self.max_s,
            mean_s: if self.count > 0 {
                self.sum_s / self.count as f64
            } else {
                0.0
            },
        }
    }
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us ({} samples)",
            self.p50_s * 1e6,
            self.p99_s * 1e6,
            self.p999_s * 1e6,
            self.max_s * 1e6,
            self.count
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_distribution() {
        let mut h = Histogram::default();
        for i in 1..=1000 {
            h.record(i as f64 * 1e-6);
        }
        let s = h.summary();
        assert!((s.p50_s - 500e-6).abs() <= 1.5e-6, "{s:?}");
        assert!((s.p99_s - 990e-6).abs() <= 1.5e-6, "{s:?}");
        assert_eq!(s.max_s, 1000e-6);
        assert_eq!(s.count, 1000);
        h.record(1.0);
        assert_eq!(h.summary().max_s, 1.0);
        assert_eq!(Histogram::default().summary().p99_s, 0.0);
    }
}
