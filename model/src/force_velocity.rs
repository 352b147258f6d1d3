//! The force-velocity characteristic of one sinusoidal cycle, as damper test
//! practice reads it (EN 13802): the peak velocity of the stroke and the force at
//! the instants of peak velocity, in extension (+v) and in compression (-v).
//!
//! The peak velocity is that of the displacement's first harmonic, `2 pi f |Z1|`,
//! and its instants are where that harmonic's velocity peaks (the stroke passes
//! zero there): robust to noise and to uneven sampling, where differencing the
//! readings is not. The force at those instants is interpolated linearly between
//! the samples on either side. Forces are those applied *to* the unit along the
//! stroke, as in [`crate::characterise`]: a damper `F = c v` gives `+c v` in
//! extension and `-c v` in compression.

use std::f64::consts::{PI, TAU};

use crate::characterise::CharacteriseError;
use crate::sensors::SensorResponse;

/// The force-velocity figures of one cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FvPoint {
    /// Frequency of the cycle (Hz).
    pub freq_hz: f64,
    /// First-harmonic displacement amplitude (m).
    pub amplitude_m: f64,
    /// Peak velocity, `2 pi f |Z1|` (m/s, positive): reached at `+v` in extension
    /// and at `-v` in compression.
    pub peak_velocity_m_s: f64,
    /// Force at the instant of peak extension velocity (N).
    pub force_extension_n: f64,
    /// Force at the instant of peak compression velocity (N).
    pub force_compression_n: f64,
    /// That instant of peak extension velocity (the input's time base, s).
    pub t_extension_s: f64,
    /// That instant of peak compression velocity (s).
    pub t_compression_s: f64,
}

impl FvPoint {
    /// Every figure unknown (`NaN`), for tables that keep their rows.
    pub const NAN: FvPoint = FvPoint {
        freq_hz: f64::NAN,
        amplitude_m: f64::NAN,
        peak_velocity_m_s: f64::NAN,
        force_extension_n: f64::NAN,
        force_compression_n: f64::NAN,
        t_extension_s: f64::NAN,
        t_compression_s: f64::NAN,
    };
}

/// The force-velocity point of the last full period of a record (`t_s` increasing,
/// possibly uneven; `z_m` the stroke, `force_n` the applied force), at `freq_hz`.
/// The force is read `force_shift_s` after each instant of peak velocity (0 for the
/// readings as they are; see [`fv_point_corrected`]).
pub fn fv_point(
    t_s: &[f64],
    z_m: &[f64],
    force_n: &[f64],
    freq_hz: f64,
    force_shift_s: f64,
) -> Result<FvPoint, CharacteriseError> {
    crate::characterise::check_record(t_s, z_m, force_n, freq_hz)?;
    let period_s = 1.0 / freq_hz;
    let n = t_s.len();
    let t_end = t_s[n - 1];
    let t_start = (t_end - period_s).max(t_s[0]);
    let w = TAU * freq_hz;
    // First harmonic of the stroke over [t_start, t_end] (trapezoids; the start
    // interpolated), Z1 = (2/T) * integral of z e^{-iwt}.
    let first = t_s.partition_point(|&t| t <= t_start);
    let start = if first == 0 {
        (t_s[0], z_m[0])
    } else {
        let i = first - 1;
        let frac = (t_start - t_s[i]) / (t_s[first] - t_s[i]);
        (t_start, z_m[i] + frac * (z_m[first] - z_m[i]))
    };
    let (mut zc, mut zs) = (0.0, 0.0);
    let mut prev = start;
    for i in first..n {
        let (t0, z0) = prev;
        let (t1, z1) = (t_s[i], z_m[i]);
        let dt = t1 - t0;
        let (s0, c0) = (w * t0).sin_cos();
        let (s1, c1) = (w * t1).sin_cos();
        zc += 0.5 * dt * (z0 * c0 + z1 * c1);
        zs += 0.5 * dt * (z0 * s0 + z1 * s1);
        prev = (t1, z1);
    }
    let scale = 2.0 / period_s;
    let (z_re, z_im) = (scale * zc, -scale * zs);
    let amplitude_m = z_re.hypot(z_im);
    if amplitude_m == 0.0 {
        return Err(CharacteriseError::NoMotion { freq_hz });
    }
    // z = |Z| cos(wt + phi), v = -w |Z| sin(wt + phi): +v peaks at wt + phi = -pi/2.
    let phi = z_im.atan2(z_re);
    let in_window = |t: f64| {
        // The instant of that phase inside the analysed period.
        let k = ((t_start - t) / period_s).ceil();
        t + k * period_s
    };
    let t_ext = in_window((-0.5 * PI - phi) / w);
    let t_comp = in_window((0.5 * PI - phi) / w);
    let force = |t: f64| interpolate(t_s, force_n, t + force_shift_s, period_s);
    Ok(FvPoint {
        freq_hz,
        amplitude_m,
        peak_velocity_m_s: w * amplitude_m,
        force_extension_n: force(t_ext),
        force_compression_n: force(t_comp),
        t_extension_s: t_ext,
        t_compression_s: t_comp,
    })
}

/// [`fv_point`] with the channels' known dynamics undone at the cycle's frequency
/// (readings already corrected for gain and offset): the force read later by the
/// force channel's phase lag, earlier by the position channel's (the instant a
/// reading shows is its true instant plus its lag), and both amplitudes divided by
/// the channels' dynamic gains. Exact for a sinusoidal stroke and the force's first
/// harmonic; the force's higher harmonics get the fundamental's correction.
pub fn fv_point_corrected(
    t_s: &[f64],
    z_m: &[f64],
    force_n: &[f64],
    freq_hz: f64,
    position: &SensorResponse,
    force: &SensorResponse,
) -> Result<FvPoint, CharacteriseError> {
    if !(freq_hz.is_finite() && freq_hz > 0.0) {
        return Err(CharacteriseError::BadFrequency(freq_hz));
    }
    let w = TAU * freq_hz;
    let (hp, hf) = (position.dynamics(freq_hz), force.dynamics(freq_hz));
    // Phase lag as time: -arg(H) / w (positive for a low-pass or a delay).
    let lag = |h: rustfft::num_complex::Complex64| -h.arg() / w;
    let p = fv_point(t_s, z_m, force_n, freq_hz, lag(hf) - lag(hp))?;
    let (gp, gf) = (hp.norm(), hf.norm());
    Ok(FvPoint {
        amplitude_m: p.amplitude_m / gp,
        peak_velocity_m_s: p.peak_velocity_m_s / gp,
        force_extension_n: p.force_extension_n / gf,
        force_compression_n: p.force_compression_n / gf,
        t_extension_s: p.t_extension_s - lag(hp),
        t_compression_s: p.t_compression_s - lag(hp),
        ..p
    })
}

/// `x` at `t` by linear interpolation, moved by whole periods into the record when
/// it falls outside (the cycle is periodic); `NaN` when it cannot be.
fn interpolate(t_s: &[f64], x: &[f64], t: f64, period_s: f64) -> f64 {
    let (a, b) = (t_s[0], t_s[t_s.len() - 1]);
    let mut t = t;
    if t > b {
        t -= ((t - b) / period_s).ceil() * period_s;
    } else if t < a {
        t += ((a - t) / period_s).ceil() * period_s;
    }
    if !(a..=b).contains(&t) {
        return f64::NAN;
    }
    let j = t_s.partition_point(|&s| s <= t);
    if j == 0 {
        return x[0];
    }
    if j == t_s.len() {
        return x[t_s.len() - 1];
    }
    let i = j - 1;
    let frac = (t - t_s[i]) / (t_s[j] - t_s[i]);
    x[i] + frac * (x[j] - x[i])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sensors::LowPass;

    /// A sinusoidal stroke `A sin(wt + phase)` sampled `per_cycle` times a cycle
    /// over `cycles` cycles (with a jitter pattern when `uneven`), and `force(z, v)`.
    fn record(
        a_m: f64,
        f_hz: f64,
        phase: f64,
        per_cycle: usize,
        uneven: bool,
        force: impl Fn(f64, f64) -> f64,
    ) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let w = TAU * f_hz;
        let n = 2 * per_cycle;
        let dt = 1.0 / (f_hz * per_cycle as f64);
        let t: Vec<f64> = (0..=n)
            .map(|k| {
                let j = if uneven {
                    0.3 * ((k * 7919) % 13) as f64 / 13.0
                } else {
                    0.0
                };
                (k as f64 + j) * dt
            })
            .collect();
        let z = t.iter().map(|&t| a_m * (w * t + phase).sin()).collect();
        let f = t
            .iter()
            .map(|&t| force(a_m * (w * t + phase).sin(), a_m * w * (w * t + phase).cos()))
            .collect();
        (t, z, f)
    }

    #[test]
    fn a_linear_damper_gives_its_coefficient_in_both_directions() {
        let c = 20_000.0;
        for (a, f, phase, uneven) in [(0.005, 1.0, 0.0, false), (0.002, 7.3, 1.1, true)] {
            let (t, z, force) = record(a, f, phase, 2000, uneven, |_, v| c * v);
            let p = fv_point(&t, &z, &force, f, 0.0).unwrap();
            let v = TAU * f * a;
            assert!((p.peak_velocity_m_s - v).abs() < 1e-6 * v, "{p:?}");
            assert!((p.force_extension_n / v - c).abs() < 1e-4 * c, "{p:?}");
            assert!((p.force_compression_n / -v - c).abs() < 1e-4 * c, "{p:?}");
        }
    }

    #[test]
    fn a_quadratic_damper_gives_k_v_squared() {
        let k = 1.0e5;
        let (a, f) = (0.004, 3.0);
        let (t, z, force) = record(a, f, 0.4, 4000, true, |_, v| k * v * v.abs());
        let p = fv_point(&t, &z, &force, f, 0.0).unwrap();
        let v = TAU * f * a;
        assert!((p.force_extension_n - k * v * v).abs() < 1e-4 * k * v * v);
        assert!((p.force_compression_n + k * v * v).abs() < 1e-4 * k * v * v);
    }

    #[test]
    fn a_spring_reads_no_force_at_peak_velocity() {
        // The stroke passes zero at peak velocity: a spring's force is zero there.
        let (a, f) = (0.003, 2.0);
        let (t, z, force) = record(a, f, 0.9, 1000, false, |z, _| 5.0e6 * z);
        let p = fv_point(&t, &z, &force, f, 0.0).unwrap();
        let peak = 5.0e6 * a;
        assert!(p.force_extension_n.abs() < 1e-4 * peak, "{p:?}");
        assert!(p.force_compression_n.abs() < 1e-4 * peak, "{p:?}");
    }

    #[test]
    fn the_correction_undoes_a_delay_and_a_low_pass_on_the_force() {
        // A damper read through a delayed, low-passed force channel: the reading of
        // F = c v is c |Hf| v delayed by the channel's phase lag.
        let (c, a, f) = (15_000.0, 0.003, 4.0);
        let force_ch = SensorResponse {
            low_pass: LowPass::FirstOrder { cutoff_hz: 30.0 },
            delay_s: 0.002,
            ..SensorResponse::IDENTITY
        };
        let h = force_ch.dynamics(f);
        let w = TAU * f;
        let (t, z, _) = record(a, f, 0.0, 2000, false, |_, _| 0.0);
        // Reading of c v = c a w cos(wt): |H| c a w cos(wt + arg H).
        let reading: Vec<f64> = t
            .iter()
            .map(|&t| h.norm() * c * a * w * (w * t + h.arg()).cos())
            .collect();
        let raw = fv_point(&t, &z, &reading, f, 0.0).unwrap();
        let v = w * a;
        assert!((raw.force_extension_n / v - c).abs() > 0.02 * c, "{raw:?}");
        let p =
            fv_point_corrected(&t, &z, &reading, f, &SensorResponse::IDENTITY, &force_ch).unwrap();
        assert!((p.force_extension_n / v - c).abs() < 1e-4 * c, "{p:?}");
        assert!((p.force_compression_n / -v - c).abs() < 1e-4 * c, "{p:?}");
    }

    #[test]
    fn bad_records_are_refused() {
        let (t, z, f) = record(0.001, 1.0, 0.0, 100, false, |_, v| v);
        assert!(matches!(
            fv_point(&t[..10], &z[..10], &f[..10], 1.0, 0.0),
            Err(CharacteriseError::TooShort { .. })
        ));
        assert!(matches!(
            fv_point(&t, &z, &f, 0.0, 0.0),
            Err(CharacteriseError::BadFrequency(_))
        ));
        let still = vec![0.0; t.len()];
        assert!(matches!(
            fv_point(&t, &still, &f, 1.0, 0.0),
            Err(CharacteriseError::NoMotion { .. })
        ));
    }
}
