//! The known dynamics of a measurement channel (a position or force sensor with
//! its conditioning: gain, offset, a first- or second-order low-pass, a pure
//! delay), as a frequency response, and the correction of a cycle's first
//! harmonic and dynamic stiffness by the responses of its two channels.
//!
//! Convention: a signal `x(t) = Re(X e^{iwt})` (the phasor of
//! [`crate::characterise`]); a channel reads `y = gain * (L * x)(t - delay) +
//! offset`, so at `f > 0` its reading's phasor is `Y = H(f) X` with `H(f) = gain
//! L(iw) e^{-iw delay}`. The offset has no first harmonic.

use std::f64::consts::{PI, TAU};

use rustfft::num_complex::Complex64;

use crate::characterise::CycleCharacteristics;

/// The low-pass of a channel (its sensor and conditioning amplifier).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LowPass {
    /// No filtering.
    None,
    /// `1 / (1 + s / wc)`, `wc = 2 pi cutoff_hz`.
    FirstOrder {
        /// -3 dB frequency (Hz).
        cutoff_hz: f64,
    },
    /// `wn^2 / (s^2 + 2 zeta wn s + wn^2)`, `wn = 2 pi natural_freq_hz`.
    SecondOrder {
        /// Natural frequency (Hz).
        natural_freq_hz: f64,
        /// Damping ratio zeta.
        damping_ratio: f64,
    },
}

impl LowPass {
    /// The filter's response at `freq_hz` (unit gain at 0 Hz).
    pub fn response(&self, freq_hz: f64) -> Complex64 {
        let w = TAU * freq_hz;
        match *self {
            LowPass::None => Complex64::new(1.0, 0.0),
            LowPass::FirstOrder { cutoff_hz } => {
                Complex64::new(1.0, 0.0) / Complex64::new(1.0, w / (TAU * cutoff_hz))
            }
            LowPass::SecondOrder {
                natural_freq_hz,
                damping_ratio,
            } => {
                let wn = TAU * natural_freq_hz;
                Complex64::new(wn * wn, 0.0)
                    / Complex64::new(wn * wn - w * w, 2.0 * damping_ratio * wn * w)
            }
        }
    }
}

/// A channel's known transfer function from the true quantity to its reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorResponse {
    /// Static gain: reading units per true unit (1 for a calibrated channel).
    pub gain: f64,
    /// Reading at a true zero (the channel's unit: m or N).
    pub offset: f64,
    /// Its low-pass.
    pub low_pass: LowPass,
    /// Pure delay between the quantity and its reading (s).
    pub delay_s: f64,
}

impl SensorResponse {
    /// A perfect channel: the reading is the quantity.
    pub const IDENTITY: SensorResponse = SensorResponse {
        gain: 1.0,
        offset: 0.0,
        low_pass: LowPass::None,
        delay_s: 0.0,
    };

    /// `H(f)` = reading phasor / true phasor at `freq_hz` (> 0), gain included.
    pub fn response(&self, freq_hz: f64) -> Complex64 {
        self.dynamics(freq_hz) * self.gain
    }

    /// The dynamic part of `H(f)` (low-pass and delay; unit gain at 0 Hz).
    pub fn dynamics(&self, freq_hz: f64) -> Complex64 {
        let phase = -TAU * freq_hz * self.delay_s;
        self.low_pass.response(freq_hz) * Complex64::from_polar(1.0, phase)
    }

    /// The quantity a static reading stands for: `(reading - offset) / gain`.
    pub fn true_value(&self, reading: f64) -> f64 {
        (reading - self.offset) / self.gain
    }

    /// Whether the channel changes nothing (gain 1, no offset, filter or delay).
    pub fn is_identity(&self) -> bool {
        *self == SensorResponse::IDENTITY
    }
}

/// The true first-harmonic phasor from a reading's (`H` undone).
pub fn correct_phasor(reading: Complex64, sensor: &SensorResponse, freq_hz: f64) -> Complex64 {
    reading / sensor.response(freq_hz)
}

/// The true dynamic stiffness `K* = F / Z` from the one computed from the readings
/// (`F_read / Z_read = K* H_force / H_position`): `K*_raw H_position / H_force`.
pub fn correct_stiffness(
    k_raw: Complex64,
    position: &SensorResponse,
    force: &SensorResponse,
    freq_hz: f64,
) -> Complex64 {
    k_raw * position.response(freq_hz) / force.response(freq_hz)
}

/// The figures of a cycle with the channels' dynamics (low-pass, delay) undone,
/// from the figures of the same cycle characterised on readings already corrected
/// statically ([`SensorResponse::true_value`]: gain and offset). The first-harmonic
/// amplitude, K', K'' and the loss angle are exact for a linear channel; the
/// energy has its first harmonic's share (`pi A^2 K''`) replaced by the corrected
/// one (the higher harmonics stay as read); the peak force stays as read (a peak is
/// not a first-harmonic figure).
pub fn correct_cycle(
    statically_corrected: &CycleCharacteristics,
    position: &SensorResponse,
    force: &SensorResponse,
) -> CycleCharacteristics {
    let c = statically_corrected;
    let f = c.freq_hz;
    let (hz, hf) = (position.dynamics(f), force.dynamics(f));
    let k = Complex64::new(c.k_storage_n_per_m, c.k_loss_n_per_m) * hz / hf;
    let amplitude_m = c.amplitude_m / hz.norm();
    let first_raw = PI * c.amplitude_m * c.amplitude_m * c.k_loss_n_per_m;
    let first = PI * amplitude_m * amplitude_m * k.im;
    CycleCharacteristics {
        freq_hz: f,
        amplitude_m,
        peak_force_n: c.peak_force_n,
        k_storage_n_per_m: k.re,
        k_loss_n_per_m: k.im,
        loss_angle_deg: k.im.atan2(k.re).to_degrees(),
        energy_per_cycle_j: c.energy_per_cycle_j - first_raw + first,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::characterise::characterise_cycle;

    fn close(a: Complex64, b: Complex64, tol: f64) -> bool {
        (a - b).norm() <= tol * b.norm().max(1e-300)
    }

    #[test]
    fn a_first_order_low_pass_is_minus_3_db_and_45_degrees_at_its_cutoff() {
        let h = LowPass::FirstOrder { cutoff_hz: 100.0 }.response(100.0);
        assert!((h.norm() - 0.5f64.sqrt()).abs() < 1e-12);
        assert!((h.arg().to_degrees() + 45.0).abs() < 1e-12);
        // The figure: -4.6 deg at 8 Hz.
        let h = LowPass::FirstOrder { cutoff_hz: 100.0 }.response(8.0);
        assert!((h.arg().to_degrees() + (0.08f64).atan().to_degrees()).abs() < 1e-12);
        assert!((h.arg().to_degrees() + 4.574).abs() < 1e-3);
    }

    #[test]
    fn a_second_order_low_pass_is_minus_90_degrees_and_1_over_2_zeta_at_wn() {
        let lp = LowPass::SecondOrder {
            natural_freq_hz: 50.0,
            damping_ratio: 0.4,
        };
        let h = lp.response(50.0);
        assert!((h.norm() - 1.0 / 0.8).abs() < 1e-12);
        assert!((h.arg().to_degrees() + 90.0).abs() < 1e-9);
        assert!(close(lp.response(0.0), Complex64::new(1.0, 0.0), 1e-15));
    }

    #[test]
    fn a_delay_turns_the_phase_by_minus_w_tau_and_gain_scales() {
        let s = SensorResponse {
            gain: 2.0,
            offset: 3.0,
            low_pass: LowPass::None,
            delay_s: 0.005,
        };
        let h = s.response(10.0);
        assert!((h.norm() - 2.0).abs() < 1e-12);
        // 10 Hz * 5 ms = 0.05 of a cycle = 18 degrees late.
        assert!((h.arg().to_degrees() + 18.0).abs() < 1e-9);
        assert_eq!(s.true_value(7.0), 2.0);
        assert!(SensorResponse::IDENTITY.is_identity() && !s.is_identity());
    }

    #[test]
    fn the_stiffness_correction_is_position_over_force() {
        // A spring seen through a force channel delayed by d: F_read = k Z e^{-iwd},
        // so K_raw = k e^{-iwd}; the correction gives k back.
        let (k, f, d) = (2e6, 8.0, 0.005);
        let force = SensorResponse {
            delay_s: d,
            ..SensorResponse::IDENTITY
        };
        let raw = Complex64::from_polar(k, -TAU * f * d);
        let c = correct_stiffness(raw, &SensorResponse::IDENTITY, &force, f);
        assert!(close(c, Complex64::new(k, 0.0), 1e-12), "{c}");
        // The same delay on both channels cancels.
        let c = correct_stiffness(raw, &force, &force, f);
        assert!(close(c, raw, 1e-12));
        // A position channel reading twice the stroke halves the raw stiffness.
        let pos = SensorResponse {
            gain: 2.0,
            ..SensorResponse::IDENTITY
        };
        let c = correct_stiffness(
            Complex64::new(k / 2.0, 0.0),
            &pos,
            &SensorResponse::IDENTITY,
            f,
        );
        assert!(close(c, Complex64::new(k, 0.0), 1e-12));
        let z = Complex64::new(0.0, -0.002);
        assert!(close(
            correct_phasor(z * pos.response(f), &pos, f),
            z,
            1e-12
        ));
    }

    /// A Kelvin-Voigt element (k, c) driven by z = a sin(wt), its force read through
    /// a first-order lag (exact steady-state response) and a delay, its position
    /// through a delay: the corrected cycle recovers k, c w, a and pi c w a^2.
    #[test]
    fn a_cycle_read_through_lags_is_recovered() {
        let (k, c, a, f) = (1.9e6, 2.0e4, 0.002, 8.0);
        let w = TAU * f;
        let force = SensorResponse {
            low_pass: LowPass::FirstOrder { cutoff_hz: 100.0 },
            delay_s: 0.003,
            ..SensorResponse::IDENTITY
        };
        let pos = SensorResponse {
            delay_s: 0.001,
            ..SensorResponse::IDENTITY
        };
        let (hf, hz) = (force.response(f), pos.response(f));
        let z1 = Complex64::new(0.0, -a); // a sin(wt)
        let f1 = Complex64::new(k, c * w) * z1;
        let (zr, fr) = (hz * z1, hf * f1);
        let rate = 2000.0;
        let n = (2.0 * rate / f) as usize;
        let t: Vec<f64> = (0..=n).map(|i| i as f64 / rate).collect();
        let re = |x: Complex64, t: f64| (x * Complex64::from_polar(1.0, w * t)).re;
        let zs: Vec<f64> = t.iter().map(|&t| re(zr, t)).collect();
        let fs: Vec<f64> = t.iter().map(|&t| re(fr, t)).collect();
        let raw = characterise_cycle(&t, &zs, &fs, f).unwrap();
        // The raw figures carry the lags: the loss angle is off by their phases.
        let lag_deg = (hf.arg() - hz.arg()).to_degrees();
        assert!((raw.loss_angle_deg - ((c * w / k).atan().to_degrees() + lag_deg)).abs() < 1e-3);
        let cor = correct_cycle(&raw, &pos, &force);
        assert!((cor.k_storage_n_per_m / k - 1.0).abs() < 1e-4, "{cor:?}");
        assert!((cor.k_loss_n_per_m / (c * w) - 1.0).abs() < 1e-4, "{cor:?}");
        assert!((cor.amplitude_m / a - 1.0).abs() < 1e-6);
        assert!((cor.loss_angle_deg - (c * w / k).atan().to_degrees()).abs() < 1e-3);
        let e = PI * c * w * a * a;
        assert!(
            (cor.energy_per_cycle_j / e - 1.0).abs() < 2e-3,
            "{} vs {e}",
            cor.energy_per_cycle_j
        );
    }

    #[test]
    fn identity_channels_change_nothing() {
        let c = CycleCharacteristics {
            freq_hz: 3.0,
            amplitude_m: 0.002,
            peak_force_n: 4000.0,
            k_storage_n_per_m: 1.9e6,
            k_loss_n_per_m: 0.3e6,
            loss_angle_deg: (0.3f64 / 1.9).atan().to_degrees(),
            energy_per_cycle_j: PI * 0.3e6 * 4e-6,
        };
        let i = SensorResponse::IDENTITY;
        let r = correct_cycle(&c, &i, &i);
        assert!((r.k_storage_n_per_m - c.k_storage_n_per_m).abs() < 1e-6);
        assert!((r.k_loss_n_per_m - c.k_loss_n_per_m).abs() < 1e-6);
        assert!((r.energy_per_cycle_j - c.energy_per_cycle_j).abs() < 1e-9);
        assert_eq!(r.peak_force_n, c.peak_force_n);
    }
}
