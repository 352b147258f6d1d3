//! Characterisation of one steady cycle: peak force, complex dynamic stiffness from
//! the first harmonic, and the energy dissipated (hysteresis loop area).
//!
//! Works on measured or simulated histories alike, sampled uniformly or not. The
//! force is the one applied *to* the unit along the stroke (what an actuator's load
//! cell reads), so a spring has positive storage stiffness and a damper positive
//! loss stiffness and dissipated energy. For the HIS, that is minus the rod force.

use std::f64::consts::TAU;

/// The figures of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleCharacteristics {
    /// Frequency of the cycle (Hz).
    pub freq_hz: f64,
    /// First-harmonic displacement amplitude (m).
    pub amplitude_m: f64,
    /// Largest absolute force over the cycle (N).
    pub peak_force_n: f64,
    /// Storage stiffness K' = Re(F1/Z1) (N/m).
    pub k_storage_n_per_m: f64,
    /// Loss stiffness K'' = Im(F1/Z1) (N/m).
    pub k_loss_n_per_m: f64,
    /// Loss angle atan2(K'', K') (degrees): 0 for a spring, 90 for a damper.
    pub loss_angle_deg: f64,
    /// Work done on the unit over the cycle, the loop area (J); positive when it dissipates.
    pub energy_per_cycle_j: f64,
}

impl CycleCharacteristics {
    /// Every figure unknown (`NaN`): the placeholder of a cycle that could not be
    /// characterised, so tables keep their rows.
    pub const NAN: CycleCharacteristics = CycleCharacteristics {
        freq_hz: f64::NAN,
        amplitude_m: f64::NAN,
        peak_force_n: f64::NAN,
        k_storage_n_per_m: f64::NAN,
        k_loss_n_per_m: f64::NAN,
        loss_angle_deg: f64::NAN,
        energy_per_cycle_j: f64::NAN,
    };
}

/// Why a cycle cannot be characterised.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CharacteriseError {
    /// Histories of different lengths.
    #[error("histories differ in length: t {t}, z {z}, force {f}")]
    LengthMismatch {
        /// Samples of time.
        t: usize,
        /// Samples of displacement.
        z: usize,
        /// Samples of force.
        f: usize,
    },
    /// Frequency not positive and finite.
    #[error("freq_hz = {0}: must be a positive finite number")]
    BadFrequency(f64),
    /// The record does not cover one full period.
    #[error("record of {record_s} s is shorter than one cycle at {freq_hz} Hz ({period_s} s)")]
    TooShort {
        /// Duration of the record (s).
        record_s: f64,
        /// Frequency asked for (Hz).
        freq_hz: f64,
        /// Its period (s).
        period_s: f64,
    },
    /// A sample is not finite, or time does not increase.
    #[error("sample {index} is not usable: {reason}")]
    BadSample {
        /// Index into the histories.
        index: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// No displacement in the cycle: stiffness undefined.
    #[error("the displacement has no first harmonic at {freq_hz} Hz: stiffness is undefined")]
    NoMotion {
        /// Frequency asked for (Hz).
        freq_hz: f64,
    },
}

/// Checks a one-cycle record before its analysis: equal lengths, a positive finite
/// frequency, at least three samples over one period, finite samples and
/// increasing time. Shared by every cycle analysis of this crate.
pub(crate) fn check_record(
    t_s: &[f64],
    z_m: &[f64],
    force_n: &[f64],
    freq_hz: f64,
) -> Result<(), CharacteriseError> {
    if t_s.len() != z_m.len() || t_s.len() != force_n.len() {
        return Err(CharacteriseError::LengthMismatch {
            t: t_s.len(),
            z: z_m.len(),
            f: force_n.len(),
        });
    }
    if !(freq_hz.is_finite() && freq_hz > 0.0) {
        return Err(CharacteriseError::BadFrequency(freq_hz));
    }
    let period_s = 1.0 / freq_hz;
    let n = t_s.len();
    let record_s = if n > 1 { t_s[n - 1] - t_s[0] } else { 0.0 };
    // Allow for the rounding of sample instants when the record is exactly a period.
    if n < 3 || record_s < period_s * (1.0 - 1e-9) {
        return Err(CharacteriseError::TooShort {
            record_s,
            freq_hz,
            period_s,
        });
    }
    for i in 0..n {
        if !(t_s[i].is_finite() && z_m[i].is_finite() && force_n[i].is_finite()) {
            return Err(CharacteriseError::BadSample {
                index: i,
                reason: "not a finite number",
            });
        }
        if i > 0 && t_s[i] <= t_s[i - 1] {
            return Err(CharacteriseError::BadSample {
                index: i,
                reason: "time does not increase",
            });
        }
    }
    Ok(())
}

/// Characterises the last full period (1/freq_hz, ending at the last sample) of a
/// record of time `t_s`, displacement `z_m` and applied force `force_n`.
pub fn characterise_cycle(
    t_s: &[f64],
    z_m: &[f64],
    force_n: &[f64],
    freq_hz: f64,
) -> Result<CycleCharacteristics, CharacteriseError> {
    check_record(t_s, z_m, force_n, freq_hz)?;
    let period_s = 1.0 / freq_hz;
    let n = t_s.len();
    let t_end = t_s[n - 1];
    let t_start = (t_end - period_s).max(t_s[0]);
    // First sample strictly after the window start; the start itself is interpolated.
    let first = t_s.partition_point(|&t| t <= t_start);
    let start_point = if first == 0 {
        (t_s[0], z_m[0], force_n[0])
    } else {
        let i = first - 1;
        let frac = (t_start - t_s[i]) / (t_s[first] - t_s[i]);
        (
            t_start,
            z_m[i] + frac * (z_m[first] - z_m[i]),
            force_n[i] + frac * (force_n[first] - force_n[i]),
        )
    };
    let points =
        std::iter::once(start_point).chain((first..n).map(|i| (t_s[i], z_m[i], force_n[i])));

    let w = TAU * freq_hz;
    // Trapezoidal sums of z e^{-iwt}, F e^{-iwt} and of F dz along the loop.
    let (mut zc, mut zs, mut fc, mut fs, mut energy, mut peak) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0f64);
    let mut prev: Option<(f64, f64, f64)> = None;
    for (t, z, f) in points {
        peak = peak.max(f.abs());
        if let Some((t0, z0, f0)) = prev {
            let dt = t - t0;
            let (s0, c0) = (w * t0).sin_cos();
            let (s1, c1) = (w * t).sin_cos();
            zc += 0.5 * dt * (z0 * c0 + z * c1);
            zs += 0.5 * dt * (z0 * s0 + z * s1);
            fc += 0.5 * dt * (f0 * c0 + f * c1);
            fs += 0.5 * dt * (f0 * s0 + f * s1);
            energy += 0.5 * (f0 + f) * (z - z0);
        }
        prev = Some((t, z, f));
    }
    // First-harmonic phasors X1 = (2/T) * integral of x e^{-iwt} = (2/T)(xc - i xs).
    let scale = 2.0 / period_s;
    let (z_re, z_im) = (scale * zc, -scale * zs);
    let (f_re, f_im) = (scale * fc, -scale * fs);
    let z_abs2 = z_re * z_re + z_im * z_im;
    if z_abs2 == 0.0 {
        return Err(CharacteriseError::NoMotion { freq_hz });
    }
    // K* = F1 / Z1.
    let k_storage = (f_re * z_re + f_im * z_im) / z_abs2;
    let k_loss = (f_im * z_re - f_re * z_im) / z_abs2;
    Ok(CycleCharacteristics {
        freq_hz,
        amplitude_m: z_abs2.sqrt(),
        peak_force_n: peak,
        k_storage_n_per_m: k_storage,
        k_loss_n_per_m: k_loss,
        loss_angle_deg: k_loss.atan2(k_storage).to_degrees(),
        energy_per_cycle_j: energy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A Kelvin-Voigt element F = k z + c v driven by z = a sin(wt + phi), sampled at `rate_hz`.
    fn kelvin_voigt(
        k: f64,
        c: f64,
        a: f64,
        f: f64,
        phi: f64,
        rate_hz: f64,
        cycles: f64,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = (cycles * rate_hz / f).round() as usize;
        let w = TAU * f;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / rate_hz).collect();
        let z = t.iter().map(|t| a * (w * t + phi).sin()).collect();
        let force = t
            .iter()
            .map(|t| k * a * (w * t + phi).sin() + c * a * w * (w * t + phi).cos())
            .collect();
        (t, z, force)
    }

    #[test]
    fn recovers_spring_and_damper_of_a_linear_element() {
        let (k, c, a, f) = (1.9e6, 1.6e4, 0.002, 2.0);
        let (t, z, force) = kelvin_voigt(k, c, a, f, 0.3, 1000.0, 3.0);
        let r = characterise_cycle(&t, &z, &force, f).unwrap();
        let w = TAU * f;
        assert!((r.k_storage_n_per_m / k - 1.0).abs() < 1e-6, "{r:?}");
        assert!((r.k_loss_n_per_m / (c * w) - 1.0).abs() < 1e-6, "{r:?}");
        assert!((r.amplitude_m / a - 1.0).abs() < 1e-6);
        // Loop area of a linear element: pi c w a^2.
        let e = std::f64::consts::PI * c * w * a * a;
        assert!(
            (r.energy_per_cycle_j / e - 1.0).abs() < 1e-4,
            "{} vs {e}",
            r.energy_per_cycle_j
        );
        let peak = a * (k * k + (c * w).powi(2)).sqrt();
        assert!((r.peak_force_n / peak - 1.0).abs() < 1e-3);
        assert!((r.loss_angle_deg - (c * w / k).atan().to_degrees()).abs() < 1e-6);
    }

    #[test]
    fn pure_spring_has_no_loss_and_pure_damper_a_right_angle() {
        let (t, z, f) = kelvin_voigt(1e6, 0.0, 0.001, 1.0, 0.0, 1000.0, 1.0);
        let r = characterise_cycle(&t, &z, &f, 1.0).unwrap();
        assert!(r.loss_angle_deg.abs() < 1e-6 && r.energy_per_cycle_j.abs() < 1e-6);
        let (t, z, f) = kelvin_voigt(0.0, 1e4, 0.001, 1.0, 0.0, 1000.0, 1.0);
        let r = characterise_cycle(&t, &z, &f, 1.0).unwrap();
        assert!((r.loss_angle_deg - 90.0).abs() < 1e-6);
    }

    #[test]
    fn uses_only_the_last_period_even_when_it_is_not_a_whole_number_of_samples() {
        // 3 Hz at 1 kHz: 333.3 samples per period. Earlier cycles carry a different
        // element; only the last period may count.
        let (k, c, a, f) = (2e6, 5e3, 0.002, 3.0);
        let (t, z, mut force) = kelvin_voigt(k, c, a, f, 0.0, 1000.0, 4.0);
        let cut = t.len() - 400;
        for x in &mut force[..cut] {
            *x *= 3.0;
        }
        let r = characterise_cycle(&t, &z, &force, f).unwrap();
        assert!((r.k_storage_n_per_m / k - 1.0).abs() < 1e-4, "{r:?}");
        assert!(
            (r.k_loss_n_per_m / (c * TAU * f) - 1.0).abs() < 1e-3,
            "{r:?}"
        );
    }

    #[test]
    fn refuses_records_it_cannot_use() {
        let (t, z, f) = kelvin_voigt(1e6, 0.0, 0.001, 1.0, 0.0, 1000.0, 0.5);
        assert!(matches!(
            characterise_cycle(&t, &z, &f, 1.0),
            Err(CharacteriseError::TooShort { .. })
        ));
        assert!(matches!(
            characterise_cycle(&t, &z[1..], &f, 1.0),
            Err(CharacteriseError::LengthMismatch { .. })
        ));
        assert!(matches!(
            characterise_cycle(&t, &z, &f, -1.0),
            Err(CharacteriseError::BadFrequency(_))
        ));
        let (t, mut z, f) = kelvin_voigt(1e6, 0.0, 0.001, 1.0, 0.0, 1000.0, 1.0);
        z[10] = f64::NAN;
        assert!(matches!(
            characterise_cycle(&t, &z, &f, 1.0),
            Err(CharacteriseError::BadSample { index: 10, .. })
        ));
        let zeros = vec![0.0; t.len()];
        assert!(matches!(
            characterise_cycle(&t, &zeros, &f, 1.0),
            Err(CharacteriseError::NoMotion { .. })
        ));
    }

    proptest! {
        /// For any linear element, phase and (non-integer) sampling rate, the first
        /// harmonic recovers k and c, and the loop area is pi c w a^2.
        #[test]
        fn linear_elements_are_recovered(
            k in 0.0f64..5e6, c in 0.0f64..5e4, a in 1e-4f64..1e-2,
            f in 0.1f64..10.0, phi in 0.0f64..TAU, rate in 500.0f64..5000.0,
        ) {
            let (t, z, force) = kelvin_voigt(k, c, a, f, phi, rate, 2.0);
            let r = characterise_cycle(&t, &z, &force, f).unwrap();
            let w = TAU * f;
            let scale = (k * k + (c * w).powi(2)).sqrt().max(1.0);
            prop_assert!((r.k_storage_n_per_m - k).abs() < 2e-3 * scale);
            prop_assert!((r.k_loss_n_per_m - c * w).abs() < 2e-3 * scale);
            let e = std::f64::consts::PI * c * w * a * a;
            // The loop area is summed over the samples (trapezoids): for n samples a
            // cycle, an ellipse's inscribed polygon is short of it by about
            // (2 pi / n)^2 / 6 (0.23 % at 54 samples a cycle).
            let polygon_deficit = (TAU * f / rate).powi(2) / 6.0;
            prop_assert!(
                (r.energy_per_cycle_j - e).abs()
                    < 2e-3 * scale * a * a * 3.2 + e * polygon_deficit
            );
        }
    }
}
