//! ERRI B176 (DT 290) track irregularity spectra and their exact band integrals.
//!
//! Convention (as the reference defines it): spatial angular frequency Omega in
//! rad/m, one-sided spectra, so the variance over a band is the integral of S over
//! positive Omega only: sigma^2 = int_{Omega_1}^{Omega_2} S(Omega) dOmega.
//! Units: vertical, lateral and gauge in m^2/(rad/m), cross-level (an angle) in
//! rad^2/(rad/m).

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use super::TrackError;

/// Cut-off frequency Omega_c (rad/m).
pub const OMEGA_C_RAD_PER_M: f64 = 0.8246;
/// Cut-off frequency Omega_r (rad/m).
pub const OMEGA_R_RAD_PER_M: f64 = 0.0206;
/// Cut-off frequency Omega_s (rad/m) of the cross-level and gauge spectra.
pub const OMEGA_S_RAD_PER_M: f64 = 0.438;
/// Half the contact-point spacing b (m): the cross-level spectrum is the vertical
/// constant over b^2, and a cross-level angle theta is a rail height difference of
/// theta * 2b (b = 0.75 m: 1.5 m between the contact points of standard gauge).
pub const CONTACT_HALF_SPACING_M: f64 = 0.75;

/// Track quality level of ERRI B176: low irregularity (good track) or high.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Level {
    /// Low level (good track; close to UIC 518 QN1 over 3-25 m).
    Low,
    /// High level.
    High,
}

impl Level {
    /// Vertical profile constant A_v (m rad).
    pub fn a_v(self) -> f64 {
        match self {
            Level::Low => 4.032e-7,
            Level::High => 1.080e-6,
        }
    }

    /// Lateral alignment constant A_a (m rad).
    pub fn a_a(self) -> f64 {
        match self {
            Level::Low => 2.119e-7,
            Level::High => 6.125e-7,
        }
    }

    /// Gauge constant A_g (m rad).
    pub fn a_g(self) -> f64 {
        match self {
            Level::Low => 5.32e-8,
            Level::High => 1.032e-7,
        }
    }

    /// Name as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Level::Low => "low",
            Level::High => "high",
        }
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Level {
    type Err = TrackError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "low" => Ok(Level::Low),
            "high" => Ok(Level::High),
            other => Err(TrackError::invalid("level", other, "must be low or high")),
        }
    }
}

/// One of the four irregularities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Vertical profile, mean of the two rails (m, up positive).
    Vertical,
    /// Lateral alignment, mean of the two rails (m).
    Lateral,
    /// Cross-level as an angle (rad): rail height difference / (2b).
    CrossLevel,
    /// Gauge deviation from nominal (m).
    Gauge,
}

impl Channel {
    /// All four, in the order of the CSV columns (and of the random phases drawn).
    pub const ALL: [Channel; 4] = [
        Channel::Vertical,
        Channel::Lateral,
        Channel::CrossLevel,
        Channel::Gauge,
    ];

    /// Column name with unit, as in the CSV.
    pub fn column(self) -> &'static str {
        match self {
            Channel::Vertical => "vertical_m",
            Channel::Lateral => "lateral_m",
            Channel::CrossLevel => "cross_level_rad",
            Channel::Gauge => "gauge_m",
        }
    }

    /// Unit of the signal.
    pub fn unit(self) -> &'static str {
        match self {
            Channel::CrossLevel => "rad",
            _ => "m",
        }
    }
}

/// The spectrum as `k * u^m / prod_i (u + p_i)` with u = Omega^2: the gain k, the
/// power m of u in the numerator (0 or 1) and the squared corner frequencies p_i.
/// Both the point value and the exact band integral come from this one form.
fn rational_form(level: Level, channel: Channel) -> (f64, i32, &'static [f64]) {
    const VA: [f64; 2] = [
        OMEGA_R_RAD_PER_M * OMEGA_R_RAD_PER_M,
        OMEGA_C_RAD_PER_M * OMEGA_C_RAD_PER_M,
    ];
    const CG: [f64; 3] = [
        OMEGA_R_RAD_PER_M * OMEGA_R_RAD_PER_M,
        OMEGA_C_RAD_PER_M * OMEGA_C_RAD_PER_M,
        OMEGA_S_RAD_PER_M * OMEGA_S_RAD_PER_M,
    ];
    let wc2 = OMEGA_C_RAD_PER_M * OMEGA_C_RAD_PER_M;
    match channel {
        Channel::Vertical => (level.a_v() * wc2, 0, &VA),
        Channel::Lateral => (level.a_a() * wc2, 0, &VA),
        Channel::CrossLevel => (
            level.a_v() * wc2 / (CONTACT_HALF_SPACING_M * CONTACT_HALF_SPACING_M),
            1,
            &CG,
        ),
        Channel::Gauge => (level.a_g() * wc2, 1, &CG),
    }
}

/// One-sided PSD S(Omega) of `channel` at `omega_rad_per_m` (m^2/(rad/m), or
/// rad^2/(rad/m) for cross-level).
pub fn psd(level: Level, channel: Channel, omega_rad_per_m: f64) -> f64 {
    let (k, m, poles) = rational_form(level, channel);
    let u = omega_rad_per_m * omega_rad_per_m;
    k * u.powi(m) / poles.iter().map(|p| u + p).product::<f64>()
}

/// Variance of `channel` between two spatial frequencies (rad/m, lo <= hi): the
/// exact integral of [`psd`], by partial fractions
/// u^m / prod (u + p_i) = sum_i r_i / (u + p_i) and
/// int dOmega / (Omega^2 + p) = atan(Omega / sqrt p) / sqrt p.
pub fn band_variance(level: Level, channel: Channel, lo_rad_per_m: f64, hi_rad_per_m: f64) -> f64 {
    let (k, m, poles) = rational_form(level, channel);
    let mut sum = 0.0;
    for (i, &p) in poles.iter().enumerate() {
        let denom: f64 = poles
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, &q)| q - p)
            .product();
        let r = (-p).powi(m) / denom;
        let s = p.sqrt();
        sum += r * ((hi_rad_per_m / s).atan() - (lo_rad_per_m / s).atan()) / s;
    }
    k * sum
}

/// Wavelength band of a generated track (m): only irregularities with wavelengths
/// in `[min_wavelength_m, max_wavelength_m]` are synthesised. The reference gives
/// no band; 3-150 m covers car body bounce near 1 Hz at 350 km/h. It changes ride
/// comfort results, so runs record it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Band {
    /// Shortest wavelength (m).
    pub min_wavelength_m: f64,
    /// Longest wavelength (m).
    pub max_wavelength_m: f64,
}

impl Default for Band {
    fn default() -> Self {
        Band {
            min_wavelength_m: 3.0,
            max_wavelength_m: 150.0,
        }
    }
}

impl Band {
    /// Lowest spatial frequency of the band, 2 pi / max wavelength (rad/m).
    pub fn omega_min_rad_per_m(&self) -> f64 {
        TAU / self.max_wavelength_m
    }

    /// Highest spatial frequency of the band, 2 pi / min wavelength (rad/m).
    pub fn omega_max_rad_per_m(&self) -> f64 {
        TAU / self.min_wavelength_m
    }

    /// Variance of `channel` over the whole band (the target of the synthesis).
    pub fn variance(&self, level: Level, channel: Channel) -> f64 {
        band_variance(
            level,
            channel,
            self.omega_min_rad_per_m(),
            self.omega_max_rad_per_m(),
        )
    }

    /// Checks 0 < min < max, both finite.
    pub fn validate(&self) -> Result<(), TrackError> {
        let (lo, hi) = (self.min_wavelength_m, self.max_wavelength_m);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return Err(TrackError::invalid(
                "band_m",
                self,
                "needs 0 < min < max wavelength (m), e.g. 3:150",
            ));
        }
        Ok(())
    }
}

impl fmt::Display for Band {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.min_wavelength_m, self.max_wavelength_m)
    }
}

impl FromStr for Band {
    type Err = TrackError;
    /// Parses `MIN:MAX` in metres and validates it.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad =
            || TrackError::invalid("band_m", s, "must be MIN:MAX wavelengths in m, e.g. 3:150");
        let (lo, hi) = s.split_once(':').ok_or_else(bad)?;
        let band = Band {
            min_wavelength_m: lo.trim().parse().map_err(|_| bad())?,
            max_wavelength_m: hi.trim().parse().map_err(|_| bad())?,
        };
        band.validate()?;
        Ok(band)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson integration, independent of the partial fractions.
    fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let n = n + n % 2;
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * h);
        }
        s * h / 3.0
    }

    #[test]
    fn formulas_are_the_reference_ones() {
        // Written out independently of the rational form.
        let (wc, wr, ws, b) = (0.8246_f64, 0.0206_f64, 0.438_f64, 0.75_f64);
        for level in [Level::Low, Level::High] {
            for w in [0.01, 0.05, 0.3, 1.0, 2.0] {
                let w2 = w * w;
                let base = wc * wc / ((w2 + wr * wr) * (w2 + wc * wc));
                let cg = base * w2 / (w2 + ws * ws);
                let expect = [
                    (Channel::Vertical, level.a_v() * base),
                    (Channel::Lateral, level.a_a() * base),
                    (Channel::CrossLevel, level.a_v() / (b * b) * cg),
                    (Channel::Gauge, level.a_g() * cg),
                ];
                for (c, e) in expect {
                    let got = psd(level, c, w);
                    assert!(
                        (got / e - 1.0).abs() < 1e-12,
                        "{level} {c:?} {w}: {got} vs {e}"
                    );
                }
            }
        }
    }

    #[test]
    fn band_variance_matches_numerical_integration() {
        for level in [Level::Low, Level::High] {
            for c in Channel::ALL {
                let (lo, hi) = (TAU / 150.0, TAU / 3.0);
                let exact = band_variance(level, c, lo, hi);
                let num = simpson(|w| psd(level, c, w), lo, hi, 200_000);
                assert!(
                    (exact / num - 1.0).abs() < 1e-9,
                    "{level} {c:?}: {exact} vs {num}"
                );
            }
        }
    }

    #[test]
    fn low_level_std_over_3_to_25_m_is_the_reference_check() {
        // Reference: about 0.98 mm vertical, 0.71 mm lateral (UIC 518 QN1 scale).
        let (lo, hi) = (TAU / 25.0, TAU / 3.0);
        let v = band_variance(Level::Low, Channel::Vertical, lo, hi).sqrt();
        let a = band_variance(Level::Low, Channel::Lateral, lo, hi).sqrt();
        assert!((v * 1e3 - 0.98).abs() < 0.01, "vertical {v}");
        assert!((a * 1e3 - 0.71).abs() < 0.01, "lateral {a}");
    }

    #[test]
    fn band_parses_and_refuses_bad_input() {
        assert_eq!(
            "3:150".parse::<Band>().unwrap(),
            Band {
                min_wavelength_m: 3.0,
                max_wavelength_m: 150.0
            }
        );
        for bad in ["150:3", "3", "0:10", "a:b", "3:inf", "5:5"] {
            let e = bad.parse::<Band>().unwrap_err().to_string();
            assert!(e.starts_with("band_m = "), "{bad}: {e}");
        }
        assert!("medium".parse::<Level>().is_err());
        assert_eq!("high".parse::<Level>().unwrap(), Level::High);
    }
}
