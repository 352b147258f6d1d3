//! The frequency response of a periodic excitation, line by line: the FFT of
//! each whole period of command and response
//! ([`crate::multisine::period_spectra`], as the multisine analysis), averaged
//! over the periods as the H1 estimate, with the coherence of the periods.

use super::Complex;
use crate::multisine::period_spectra;

/// The response at one excited line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrfPoint {
    /// Frequency of the line (Hz).
    pub freq_hz: f64,
    /// Response over command, H1 = sum(Y U*) / sum(|U|^2) over the periods.
    pub response: Complex,
    /// Magnitude-squared coherence over the periods, in [0, 1]:
    /// |sum(Y U*)|^2 / (sum(|U|^2) sum(|Y|^2)). 1 for a linear noiseless system
    /// in steady state; noise, drift and nonlinearity lower it. With a single
    /// period it is 1 whatever the data.
    pub coherence: f64,
}

/// The response `y` to the command `u` (equal lengths, whole periods of
/// `period_samples` from the start of a period, at `rate_hz`) at the FFT
/// `bins` of one period. `None` when there is not one whole period, the
/// lengths differ or a bin is not below the Nyquist one.
pub fn line_response(
    u: &[f64],
    y: &[f64],
    period_samples: usize,
    rate_hz: f64,
    bins: &[usize],
) -> Option<Vec<FrfPoint>> {
    let n = period_samples;
    if n == 0 || u.len() != y.len() || u.len() < n || bins.iter().any(|&k| k == 0 || 2 * k >= n) {
        return None;
    }
    let mut suy = vec![Complex::new(0.0, 0.0); bins.len()];
    let mut suu = vec![0.0; bins.len()];
    let mut syy = vec![0.0; bins.len()];
    for (bu, by) in period_spectra(u, n).iter().zip(&period_spectra(y, n)) {
        for (i, &k) in bins.iter().enumerate() {
            suy[i] += by[k] * bu[k].conj();
            suu[i] += bu[k].norm_sqr();
            syy[i] += by[k].norm_sqr();
        }
    }
    let df = rate_hz / n as f64;
    Some(
        bins.iter()
            .enumerate()
            .map(|(i, &k)| {
                let denom = suu[i] * syy[i];
                FrfPoint {
                    freq_hz: k as f64 * df,
                    response: suy[i] / suu[i],
                    coherence: if denom > 0.0 {
                        (suy[i].norm_sqr() / denom).clamp(0.0, 1.0)
                    } else {
                        0.0
                    },
                }
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A periodic command on `bins` and the steady response of a system `h`
    /// to it, both in closed form (sums of cosines).
    fn periodic(
        n: usize,
        periods: usize,
        bins: &[usize],
        h: impl Fn(usize) -> Complex,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut u = vec![0.0; n * periods];
        let mut y = vec![0.0; n * periods];
        for (i, &k) in bins.iter().enumerate() {
            let a = 1.0 + 0.1 * i as f64;
            let ph = 0.7 * i as f64;
            let g = h(k);
            for m in 0..n * periods {
                let w = TAU * ((k * m) % n) as f64 / n as f64;
                u[m] += a * (w + ph).cos();
                y[m] += a * g.norm() * (w + ph + g.arg()).cos();
            }
        }
        (u, y)
    }

    #[test]
    fn a_linear_noiseless_system_is_read_exactly_with_coherence_one() {
        let bins = [3, 7, 12, 30, 45];
        // A pure delay of 4.3 samples and a gain of 0.8 at 1 kHz, N = 100.
        let h = |k: usize| Complex::from_polar(0.8, -TAU * k as f64 * 4.3 / 100.0);
        let (u, y) = periodic(100, 3, &bins, h);
        let r = line_response(&u, &y, 100, 1000.0, &bins).unwrap();
        for (p, &k) in r.iter().zip(&bins) {
            assert!((p.freq_hz - 10.0 * k as f64).abs() < 1e-12);
            assert!((p.response - h(k)).norm() < 1e-12, "{k}: {:?}", p.response);
            assert!((p.coherence - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn output_noise_leaves_h1_unbiased_and_lowers_the_coherence() {
        use rand::rngs::Xoshiro256PlusPlus;
        use rand::{RngExt, SeedableRng};
        let bins = [5, 11, 23];
        let h = |_: usize| Complex::new(0.5, -0.5);
        let (n, periods) = (256, 40);
        let (u, mut y) = periodic(n, periods, &bins, h);
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        // Uniform noise of RMS sigma on every sample.
        let sigma: f64 = 2.0;
        for v in &mut y {
            *v += sigma * 3f64.sqrt() * (2.0 * rng.random::<f64>() - 1.0);
        }
        let r = line_response(&u, &y, n, 1000.0, &bins).unwrap();
        for (i, p) in r.iter().enumerate() {
            // Per line and period: |U|^2 = (a N / 2)^2, noise E|N|^2 = N sigma^2.
            let a = 1.0 + 0.1 * i as f64;
            let s = (h(0).norm() * a * n as f64 / 2.0).powi(2);
            let noise = n as f64 * sigma * sigma;
            let expected = s / (s + noise);
            assert!((p.response - h(0)).norm() < 0.05, "{:?}", p.response);
            assert!(p.coherence < 1.0);
            assert!(
                (p.coherence - expected).abs() < 0.05,
                "{} vs {expected}",
                p.coherence
            );
        }
    }

    #[test]
    fn bad_shapes_are_refused() {
        assert!(line_response(&[0.0; 10], &[0.0; 10], 100, 1000.0, &[1]).is_none());
        assert!(line_response(&[0.0; 100], &[0.0; 99], 100, 1000.0, &[1]).is_none());
        assert!(line_response(&[0.0; 100], &[0.0; 100], 100, 1000.0, &[50]).is_none());
    }
}
