//! Welch PSD estimate of a spatial signal, in the convention of the ERRI spectra
//! (one-sided, per rad/m), to check generated tracks against the formulas.

use std::f64::consts::{PI, TAU};

use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

use super::TrackError;

/// A one-sided PSD estimate per rad/m.
#[derive(Debug, Clone, PartialEq)]
pub struct PsdEstimate {
    /// Spatial frequencies 2 pi k / (segment dx), k = 1 .. segment/2 - 1 (rad/m).
    pub omega_rad_per_m: Vec<f64>,
    /// PSD at each frequency (signal unit^2 per rad/m).
    pub psd: Vec<f64>,
    /// Number of segments averaged.
    pub segments: usize,
}

/// Welch estimate: Hann-windowed segments of `segment_len` samples with 50 %
/// overlap, each with its mean removed, periodograms averaged.
///
/// Scaling: S(Omega_k) = 2 dx |sum_n w_n z_n e^{-i Omega_k x_n}|^2 / (2 pi sum_n w_n^2),
/// so that the sum of S dOmega over the lines is the (windowed) variance: one-sided
/// (factor 2), per rad/m (factor 1 / 2 pi). DC and Nyquist are left out.
///
/// # Errors
/// If `segment_len` is below 8 or above the signal length, or `dx_m` is not a
/// positive finite number.
pub fn welch_psd(
    samples: &[f64],
    dx_m: f64,
    segment_len: usize,
) -> Result<PsdEstimate, TrackError> {
    if !(dx_m.is_finite() && dx_m > 0.0) {
        return Err(TrackError::invalid(
            "dx_m",
            dx_m,
            "must be a positive finite number",
        ));
    }
    if segment_len < 8 || segment_len > samples.len() {
        return Err(TrackError::invalid(
            "segment_len",
            segment_len,
            format!("must be in [8, {}] (the signal length)", samples.len()),
        ));
    }
    let m = segment_len;
    // Periodic Hann: its overlap-added copies at 50 % sum to a constant.
    let window: Vec<f64> = (0..m)
        .map(|i| 0.5 - 0.5 * (TAU * i as f64 / m as f64).cos())
        .collect();
    let w2: f64 = window.iter().map(|w| w * w).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(m);
    let lines = m / 2 - 1;
    let mut acc = vec![0.0; lines];
    let mut buf = vec![Complex64::new(0.0, 0.0); m];
    let step = m / 2;
    let mut segments = 0;
    let mut start = 0;
    while start + m <= samples.len() {
        let seg = &samples[start..start + m];
        let mean = seg.iter().sum::<f64>() / m as f64;
        for ((b, &z), &w) in buf.iter_mut().zip(seg).zip(&window) {
            *b = Complex64::new((z - mean) * w, 0.0);
        }
        fft.process(&mut buf);
        for (a, b) in acc.iter_mut().zip(&buf[1..=lines]) {
            *a += b.norm_sqr();
        }
        segments += 1;
        start += step;
    }
    let scale = 2.0 * dx_m / (2.0 * PI * w2 * segments as f64);
    Ok(PsdEstimate {
        omega_rad_per_m: (1..=lines)
            .map(|k| TAU * k as f64 / (m as f64 * dx_m))
            .collect(),
        psd: acc.into_iter().map(|a| a * scale).collect(),
        segments,
    })
}
