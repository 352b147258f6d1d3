//! Seeded synthesis of a track (random phases, inverse FFT) and its evaluation at
//! any position.

use std::f64::consts::TAU;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};
use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::spectrum::{band_variance, Band, Channel, Level, CONTACT_HALF_SPACING_M};
use super::TrackError;

/// Longest track that can be generated (m): 300 s at 350 km/h is 29 km.
pub const MAX_LENGTH_M: f64 = 200_000.0;
/// Most samples per channel (memory: four channels of f64 plus one FFT buffer).
pub const MAX_SAMPLES: usize = 4_000_000;
/// Fewest samples per shortest wavelength. Two would be Nyquist; four keeps the
/// shortest waves clear of it. The cubic interpolation of [`Track::at`] needs
/// finer sampling for the shortest waves: midway between samples it keeps 88 % of
/// their amplitude at 4 samples per wavelength, 99.8 % at 12 (dx = 0.25 m for
/// 3 m), and the samples themselves are exact.
pub const MIN_SAMPLES_PER_WAVELENGTH: f64 = 4.0;

/// What to generate: level, extent, sampling, band and seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Irregularity level.
    pub level: Level,
    /// Track length (m); samples run from x = 0 to the last multiple of dx <= length.
    pub length_m: f64,
    /// Sample spacing (m).
    pub dx_m: f64,
    /// Wavelength band.
    pub band_m: Band,
    /// Seed of the random phases; the same spec gives the same track, bit for bit.
    pub seed: u64,
}

/// The four irregularities at one position.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Irregularity {
    /// Vertical profile (m, up positive).
    pub vertical_m: f64,
    /// Lateral alignment (m).
    pub lateral_m: f64,
    /// Cross-level angle (rad): (z_left - z_right) / (2b).
    pub cross_level_rad: f64,
    /// Gauge deviation from nominal (m).
    pub gauge_m: f64,
}

impl Irregularity {
    /// The value of one channel.
    pub fn get(&self, channel: Channel) -> f64 {
        match channel {
            Channel::Vertical => self.vertical_m,
            Channel::Lateral => self.lateral_m,
            Channel::CrossLevel => self.cross_level_rad,
            Channel::Gauge => self.gauge_m,
        }
    }
}

/// Rail positions from the irregularities (reference, section 2):
/// z_left/right = z_v +- b theta_c and y_left/right = y_a +- gauge / 2, with
/// b = [`CONTACT_HALF_SPACING_M`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Rails {
    /// Left rail height (m).
    pub z_left_m: f64,
    /// Right rail height (m).
    pub z_right_m: f64,
    /// Left rail lateral position (m).
    pub y_left_m: f64,
    /// Right rail lateral position (m).
    pub y_right_m: f64,
}

impl From<Irregularity> for Rails {
    fn from(i: Irregularity) -> Rails {
        let dz = CONTACT_HALF_SPACING_M * i.cross_level_rad;
        Rails {
            z_left_m: i.vertical_m + dz,
            z_right_m: i.vertical_m - dz,
            y_left_m: i.lateral_m + 0.5 * i.gauge_m,
            y_right_m: i.lateral_m - 0.5 * i.gauge_m,
        }
    }
}

impl TrackSpec {
    /// Number of samples per channel.
    pub fn samples(&self) -> usize {
        // The small allowance keeps L = k dx from losing its last sample to rounding.
        (self.length_m / self.dx_m * (1.0 + 1e-12)).floor() as usize + 1
    }

    /// Checks every field; errors name the field, its value and the allowed range.
    pub fn validate(&self) -> Result<(), TrackError> {
        self.band_m.validate()?;
        let lmax = self.band_m.max_wavelength_m;
        if !(self.length_m.is_finite() && self.length_m > 0.0 && self.length_m <= MAX_LENGTH_M) {
            return Err(TrackError::invalid(
                "length_m",
                self.length_m,
                format!("must be in (0, {MAX_LENGTH_M}] m"),
            ));
        }
        if self.length_m < lmax {
            return Err(TrackError::invalid(
                "length_m",
                self.length_m,
                format!("must be at least the longest wavelength of the band ({lmax} m)"),
            ));
        }
        let dx_max = self.band_m.min_wavelength_m / MIN_SAMPLES_PER_WAVELENGTH;
        if !(self.dx_m.is_finite() && self.dx_m > 0.0 && self.dx_m <= dx_max) {
            return Err(TrackError::invalid(
                "dx_m",
                self.dx_m,
                format!(
                    "must be in (0, {dx_max}] m ({MIN_SAMPLES_PER_WAVELENGTH} samples per shortest \
                     wavelength of the band, {} m)",
                    self.band_m.min_wavelength_m
                ),
            ));
        }
        let n = self.length_m / self.dx_m;
        if n >= MAX_SAMPLES as f64 {
            return Err(TrackError::invalid(
                "dx_m",
                self.dx_m,
                format!(
                    "gives {n:.0} samples over {} m, more than {MAX_SAMPLES}",
                    self.length_m
                ),
            ));
        }
        if self.bins().is_none() {
            return Err(TrackError::invalid(
                "length_m",
                self.length_m,
                format!(
                    "too short: no frequency line 2 pi k / length falls in the band {} m",
                    self.band_m
                ),
            ));
        }
        Ok(())
    }

    /// Period of the generated track, samples * dx (m).
    fn period_m(&self) -> f64 {
        self.samples() as f64 * self.dx_m
    }

    /// First and last FFT line k (Omega_k = 2 pi k / period) inside the band.
    fn bins(&self) -> Option<(usize, usize)> {
        let d_omega = TAU / self.period_m();
        let lo = (self.band_m.omega_min_rad_per_m() / d_omega - 1e-9)
            .ceil()
            .max(1.0) as usize;
        let hi = (self.band_m.omega_max_rad_per_m() / d_omega + 1e-9).floor() as usize;
        (lo <= hi && hi < self.samples().div_ceil(2)).then_some((lo, hi))
    }

    /// Generates the track.
    ///
    /// Each channel is z_n = sum_k a_k cos(Omega_k x_n + phi_k) over the FFT lines
    /// Omega_k = 2 pi k / (N dx) in the band, phi_k uniform in [0, 2 pi) from
    /// Xoshiro256++ seeded with `seed` (phases drawn channel by channel in
    /// [`Channel::ALL`] order, line by line). a_k^2 / 2 is the exact integral of
    /// the PSD over line k's share of the band (midpoints between lines, clipped to
    /// the band edges), so the shares add up to the band integral, and, the lines
    /// being orthogonal over the N samples, the sample variance of every generated
    /// channel equals the band integral up to rounding, for every seed. The PSD
    /// at line k is the mean of S over its share (sum of sinusoids with
    /// deterministic amplitudes, as the reference's synthesis formula).
    pub fn generate(&self) -> Result<Track, TrackError> {
        self.validate()?;
        let n = self.samples();
        let (k_lo, k_hi) = self.bins().ok_or_else(|| {
            TrackError::invalid("length_m", self.length_m, "no frequency line in the band")
        })?;
        let d_omega = TAU / self.period_m();
        let (w_lo, w_hi) = (
            self.band_m.omega_min_rad_per_m(),
            self.band_m.omega_max_rad_per_m(),
        );
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
        let fft = FftPlanner::<f64>::new().plan_fft_inverse(n);
        let mut buf = vec![Complex64::new(0.0, 0.0); n];
        let mut channels: [Vec<f64>; 4] = Default::default();
        for (c, out) in Channel::ALL.iter().zip(channels.iter_mut()) {
            buf.iter_mut().for_each(|b| *b = Complex64::new(0.0, 0.0));
            for (k, b) in buf.iter_mut().enumerate().take(k_hi + 1).skip(k_lo) {
                let lo = if k == k_lo {
                    w_lo
                } else {
                    (k as f64 - 0.5) * d_omega
                };
                let hi = if k == k_hi {
                    w_hi
                } else {
                    (k as f64 + 0.5) * d_omega
                };
                let a = (2.0 * band_variance(self.level, *c, lo, hi)).sqrt();
                // 53 random bits, as f64 in [0, 1): the phase stream is fixed by
                // this code, not by a library's sampling algorithm.
                let phase = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64) * TAU;
                *b = Complex64::from_polar(a, phase);
            }
            // Unnormalised inverse FFT: sum_k X_k e^{+i 2 pi k n / N}; its real part
            // is the sum of cosines.
            fft.process(&mut buf);
            *out = buf.iter().map(|b| b.re).collect();
        }
        let [vertical_m, lateral_m, cross_level_rad, gauge_m] = channels;
        Ok(Track {
            spec: *self,
            vertical_m,
            lateral_m,
            cross_level_rad,
            gauge_m,
        })
    }
}

/// A generated track: four channels sampled at x = i dx, i = 0..N, periodic with
/// period N dx.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    spec: TrackSpec,
    vertical_m: Vec<f64>,
    lateral_m: Vec<f64>,
    cross_level_rad: Vec<f64>,
    gauge_m: Vec<f64>,
}

impl Track {
    /// What it was generated from.
    pub fn spec(&self) -> &TrackSpec {
        &self.spec
    }

    /// Number of samples per channel.
    pub fn len(&self) -> usize {
        self.vertical_m.len()
    }

    /// Never true: a valid spec gives at least one sample.
    pub fn is_empty(&self) -> bool {
        self.vertical_m.is_empty()
    }

    /// Sample spacing (m).
    pub fn dx_m(&self) -> f64 {
        self.spec.dx_m
    }

    /// Period (m): the track repeats after N dx, one dx beyond the last sample.
    pub fn period_m(&self) -> f64 {
        self.len() as f64 * self.spec.dx_m
    }

    /// Position of sample `i` (m).
    pub fn x_m(&self, i: usize) -> f64 {
        i as f64 * self.spec.dx_m
    }

    /// The samples of one channel.
    pub fn samples(&self, channel: Channel) -> &[f64] {
        match channel {
            Channel::Vertical => &self.vertical_m,
            Channel::Lateral => &self.lateral_m,
            Channel::CrossLevel => &self.cross_level_rad,
            Channel::Gauge => &self.gauge_m,
        }
    }

    /// The four samples at index `i`.
    pub fn sample(&self, i: usize) -> Irregularity {
        Irregularity {
            vertical_m: self.vertical_m[i],
            lateral_m: self.lateral_m[i],
            cross_level_rad: self.cross_level_rad[i],
            gauge_m: self.gauge_m[i],
        }
    }

    /// Irregularities at any position `x_m` (wrapped into one period), by
    /// Catmull-Rom cubic interpolation: exact at the samples, continuous in value
    /// and slope, so the rail velocity V dz/dx a wheel sees does not jump. A
    /// wheelset `offset` ahead of the reference point reads `at(x + offset)`.
    /// Non-finite x gives NaN.
    pub fn at(&self, x_m: f64) -> Irregularity {
        self.interpolate(x_m, false)
    }

    /// Slopes d/dx of the irregularities at `x_m` (per m; rad/m for cross-level),
    /// the derivative of [`Track::at`]. Times the speed they are rates.
    pub fn slope_at(&self, x_m: f64) -> Irregularity {
        self.interpolate(x_m, true)
    }

    /// Rail positions at `x_m`.
    pub fn rails_at(&self, x_m: f64) -> Rails {
        self.at(x_m).into()
    }

    fn interpolate(&self, x_m: f64, slope: bool) -> Irregularity {
        let n = self.len();
        let u = (x_m / self.spec.dx_m).rem_euclid(n as f64);
        // rem_euclid can round up to n itself for tiny negative x.
        let i = (u.floor() as usize).min(n - 1);
        let t = u - i as f64;
        let idx = [(i + n - 1) % n, i, (i + 1) % n, (i + 2) % n];
        let dx = self.spec.dx_m;
        let f = |s: &[f64]| {
            let [p0, p1, p2, p3] = idx.map(|j| s[j]);
            let c1 = p2 - p0;
            let c2 = 2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3;
            let c3 = -p0 + 3.0 * p1 - 3.0 * p2 + p3;
            if slope {
                0.5 * (c1 + t * (2.0 * c2 + 3.0 * t * c3)) / dx
            } else {
                p1 + 0.5 * t * (c1 + t * (c2 + t * c3))
            }
        };
        Irregularity {
            vertical_m: f(&self.vertical_m),
            lateral_m: f(&self.lateral_m),
            cross_level_rad: f(&self.cross_level_rad),
            gauge_m: f(&self.gauge_m),
        }
    }
}
