//! EN 12299 / ISO 8041-1 frequency weightings Wd and Wb: analogue response and
//! cascaded-biquad digital filters.
//!
//! Each weighting is H = Hh Hl Ht Hs (ISO 8041-1 form, s = j 2 pi f, w_i = 2 pi f_i):
//! - band-limiting high-pass Hh = 1 / (1 + w1/(Q1 s) + w1^2/s^2),
//! - band-limiting low-pass Hl = 1 / (1 + s/(Q2 w2) + s^2/w2^2), Q1 = Q2 = 1/sqrt(2),
//! - a-v transition Ht = K (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2),
//! - upward step Hs = (w5/w6)^2 (1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)
//!   (Wb only).
//!
//! The digital filter is one f64 biquad per analogue section, each discretised by
//! the bilinear transform prewarped at its own natural frequency, and cascaded.
//! The sections are never multiplied into one 8th-order polynomial: its
//! coefficients are ill-conditioned at high sample rates and the filter loses
//! stability.

use std::f64::consts::{FRAC_1_SQRT_2, PI, TAU};

use nalgebra::Complex;

use super::ComfortError;

/// Lowest sample rate (Hz) the digital weightings accept. The 100 Hz band limit
/// must lie well below Nyquist. Measured worst errors against the analogue
/// response (all three weightings, 1/3-octave frequencies):
///
/// | rate | to 10 Hz | to 20 Hz | to 31.5 Hz | to 80 Hz |
/// |---|---|---|---|---|
/// | 400 Hz | 0.20 % | 0.77 % | 1.8 % | 9.0 % |
/// | 500 Hz | 0.13 % | 0.49 % | 1.1 % | 5.7 % |
/// | 1 kHz | 0.03 % | 0.12 % | 0.27 % | 1.4 % |
///
/// 500 Hz is the lowest rate that holds 0.5 % to 20 Hz (where ride comfort
/// lives), and stays well inside the ISO 8041-1 instrument tolerance (+12/-11 %)
/// up to 80 Hz. At 200 Hz the band limit sits at Nyquist and the filters fail
/// above about 40 Hz; resample such records first.
pub const MIN_SAMPLE_RATE_HZ: f64 = 500.0;

/// Highest sample rate (Hz) accepted: far above any floor accelerometer, and a
/// bound beyond which the 0.4 Hz high-pass coefficients lose digits.
pub const MAX_SAMPLE_RATE_HZ: f64 = 100_000.0;

/// Which parameter set of the vertical weighting Wb. The sources disagree on which
/// one EN 12299 prints (they differ by -7.5 % at 4 Hz to +13 % at 16 Hz), so it is
/// selectable and a result records which one it used.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum WbSet {
    /// The EN 12299 set (Q4 0.63, Q5 0.8, Q6 0.8): the default.
    #[default]
    En,
    /// The ISO 2631-4 / ISO 8041-1 set (Q4 0.55, Q5 0.9, Q6 0.95).
    Iso,
}

impl WbSet {
    /// Name as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            WbSet::En => "en",
            WbSet::Iso => "iso",
        }
    }
}

/// A frequency weighting of EN 12299.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Weighting {
    /// Horizontal (longitudinal x and lateral y) weighting.
    Wd,
    /// Vertical (z) weighting, with its parameter set.
    Wb(WbSet),
}

/// The upward step section of a weighting (Wb only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpwardStep {
    /// Natural frequency of the numerator f5 (Hz).
    pub f5_hz: f64,
    /// Quality factor of the numerator Q5.
    pub q5: f64,
    /// Natural frequency of the denominator f6 (Hz).
    pub f6_hz: f64,
    /// Quality factor of the denominator Q6.
    pub q6: f64,
}

/// Parameters of one weighting (ISO 8041-1 form, see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightingParams {
    /// Band-limiting high-pass corner f1 (Hz).
    pub f1_hz: f64,
    /// Band-limiting low-pass corner f2 (Hz).
    pub f2_hz: f64,
    /// Transition numerator corner f3 (Hz).
    pub f3_hz: f64,
    /// Transition denominator natural frequency f4 (Hz).
    pub f4_hz: f64,
    /// Transition quality factor Q4.
    pub q4: f64,
    /// Upward step, if the weighting has one.
    pub step: Option<UpwardStep>,
    /// Gain K of the transition.
    pub k: f64,
}

/// Quality factor of both band-limiting sections (Butterworth).
const Q_BAND: f64 = FRAC_1_SQRT_2;

impl Weighting {
    /// The parameters of this weighting (standards reference, section 1).
    pub fn params(self) -> WeightingParams {
        match self {
            Weighting::Wd => WeightingParams {
                f1_hz: 0.4,
                f2_hz: 100.0,
                f3_hz: 2.0,
                f4_hz: 2.0,
                q4: 0.63,
                step: None,
                k: 1.0,
            },
            Weighting::Wb(set) => {
                let (q4, q5, q6) = match set {
                    WbSet::En => (0.63, 0.8, 0.8),
                    WbSet::Iso => (0.55, 0.9, 0.95),
                };
                WeightingParams {
                    f1_hz: 0.4,
                    f2_hz: 100.0,
                    f3_hz: 16.0,
                    f4_hz: 16.0,
                    q4,
                    step: Some(UpwardStep {
                        f5_hz: 2.5,
                        q5,
                        f6_hz: 4.0,
                        q6,
                    }),
                    k: 1.024,
                }
            }
        }
    }

    /// |H(j 2 pi f)| of the analogue weighting at `freq_hz`.
    pub fn magnitude(self, freq_hz: f64) -> f64 {
        self.params().response(freq_hz).norm()
    }

    /// Short name for reports ("Wd", "Wb-en", "Wb-iso").
    pub fn name(self) -> &'static str {
        match self {
            Weighting::Wd => "Wd",
            Weighting::Wb(WbSet::En) => "Wb-en",
            Weighting::Wb(WbSet::Iso) => "Wb-iso",
        }
    }
}

/// An analogue second-order section (b0 + b1 s + b2 s^2) / (a0 + a1 s + a2 s^2)
/// with the frequency (rad/s) at which its bilinear transform is prewarped.
#[derive(Debug, Clone, Copy)]
struct AnalogueSection {
    b: [f64; 3],
    a: [f64; 3],
    prewarp_rad_s: f64,
}

impl AnalogueSection {
    fn response(&self, s: Complex<f64>) -> Complex<f64> {
        let num = self.b[0] + s * (self.b[1] + s * self.b[2]);
        let den = self.a[0] + s * (self.a[1] + s * self.a[2]);
        num / den
    }
}

impl WeightingParams {
    /// The analogue sections in cascade order (high-pass, low-pass, transition,
    /// step), each written as a ratio of polynomials in s.
    fn sections(&self) -> Vec<AnalogueSection> {
        let w1 = TAU * self.f1_hz;
        let w2 = TAU * self.f2_hz;
        let w3 = TAU * self.f3_hz;
        let w4 = TAU * self.f4_hz;
        let mut out = vec![
            // Hh = s^2 / (w1^2 + (w1/Q1) s + s^2)
            AnalogueSection {
                b: [0.0, 0.0, 1.0],
                a: [w1 * w1, w1 / Q_BAND, 1.0],
                prewarp_rad_s: w1,
            },
            // Hl = 1 / (1 + s/(Q2 w2) + s^2/w2^2)
            AnalogueSection {
                b: [1.0, 0.0, 0.0],
                a: [1.0, 1.0 / (Q_BAND * w2), 1.0 / (w2 * w2)],
                prewarp_rad_s: w2,
            },
            // Ht = K (1 + s/w3) / (1 + s/(Q4 w4) + s^2/w4^2)
            AnalogueSection {
                b: [self.k, self.k / w3, 0.0],
                a: [1.0, 1.0 / (self.q4 * w4), 1.0 / (w4 * w4)],
                prewarp_rad_s: w4,
            },
        ];
        if let Some(st) = self.step {
            let w5 = TAU * st.f5_hz;
            let w6 = TAU * st.f6_hz;
            let g = (w5 / w6).powi(2);
            // One prewarp frequency serves numerator and denominator: their
            // geometric mean keeps both natural frequencies within a hair of exact.
            out.push(AnalogueSection {
                b: [g, g / (st.q5 * w5), g / (w5 * w5)],
                a: [1.0, 1.0 / (st.q6 * w6), 1.0 / (w6 * w6)],
                prewarp_rad_s: (w5 * w6).sqrt(),
            });
        }
        out
    }

    /// Complex analogue response H(j 2 pi f) at `freq_hz`.
    pub fn response(&self, freq_hz: f64) -> Complex<f64> {
        let s = Complex::new(0.0, TAU * freq_hz);
        self.sections()
            .iter()
            .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.response(s))
    }
}

/// One digital second-order section, transposed direct form II (f64).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Biquad {
    /// Numerator b0, b1, b2 (normalised by a0).
    b: [f64; 3],
    /// Denominator a1, a2 (a0 = 1).
    a: [f64; 2],
    /// State s1, s2.
    s: [f64; 2],
}

impl Biquad {
    /// Bilinear transform s = c (1 - z^-1) / (1 + z^-1), c = w0 / tan(w0 T / 2),
    /// which maps the analogue frequency w0 exactly onto the digital one.
    fn bilinear(sec: &AnalogueSection, sample_rate_hz: f64) -> Biquad {
        let w0 = sec.prewarp_rad_s;
        let c = w0 / (w0 / (2.0 * sample_rate_hz)).tan();
        let poly = |p: [f64; 3]| {
            [
                p[0] + p[1] * c + p[2] * c * c,
                2.0 * (p[0] - p[2] * c * c),
                p[0] - p[1] * c + p[2] * c * c,
            ]
        };
        let bz = poly(sec.b);
        let az = poly(sec.a);
        Biquad {
            b: [bz[0] / az[0], bz[1] / az[0], bz[2] / az[0]],
            a: [az[1] / az[0], az[2] / az[0]],
            s: [0.0; 2],
        }
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.s[0];
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        self.s[1] = self.b[2] * x - self.a[1] * y;
        y
    }

    /// Sets the state to the steady state under a constant input `x`; returns the
    /// constant output.
    fn settle(&mut self, x: f64) -> f64 {
        let y = x * self.dc_gain();
        self.s[1] = self.b[2] * x - self.a[1] * y;
        self.s[0] = self.b[1] * x - self.a[0] * y + self.s[1];
        y
    }

    fn dc_gain(&self) -> f64 {
        (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1])
    }

    fn response(&self, z_inv: Complex<f64>) -> Complex<f64> {
        let num = self.b[0] + z_inv * (self.b[1] + z_inv * self.b[2]);
        let den = 1.0 + z_inv * (self.a[0] + z_inv * self.a[1]);
        num / den
    }
}

/// A weighting as a causal digital filter at one sample rate: cascaded biquads,
/// stepped one sample at a time without allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightingFilter {
    weighting: Weighting,
    sample_rate_hz: f64,
    sections: Vec<Biquad>,
}

impl WeightingFilter {
    /// Discretises `weighting` for `sample_rate_hz`, which must lie in
    /// [`MIN_SAMPLE_RATE_HZ`, `MAX_SAMPLE_RATE_HZ`]. The state starts at zero.
    pub fn new(weighting: Weighting, sample_rate_hz: f64) -> Result<Self, ComfortError> {
        if !(sample_rate_hz.is_finite()
            && (MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&sample_rate_hz))
        {
            return Err(ComfortError::BadSampleRate {
                sample_rate_hz,
                min_hz: MIN_SAMPLE_RATE_HZ,
                max_hz: MAX_SAMPLE_RATE_HZ,
            });
        }
        let sections = weighting
            .params()
            .sections()
            .iter()
            .map(|sec| Biquad::bilinear(sec, sample_rate_hz))
            .collect();
        Ok(WeightingFilter {
            weighting,
            sample_rate_hz,
            sections,
        })
    }

    /// The weighting this filter implements.
    pub fn weighting(&self) -> Weighting {
        self.weighting
    }

    /// The sample rate it was discretised for (Hz).
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Filters one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |u, sec| sec.step(u))
    }

    /// Puts the filter in the steady state of a constant input `x` held for ever,
    /// i.e. an infinitely long pre-roll at that value. Started this way on the first
    /// sample, a constant offset (gravity on a vertical accelerometer, a sensor
    /// bias) causes no start-up transient through the 0.4 Hz high-pass.
    pub fn settle(&mut self, x: f64) {
        self.sections.iter_mut().fold(x, |u, sec| sec.settle(u));
    }

    /// Sets the state to zero.
    pub fn reset(&mut self) {
        for sec in &mut self.sections {
            sec.s = [0.0; 2];
        }
    }

    /// |H(e^(j 2 pi f / fs))| of the digital filter at `freq_hz`.
    pub fn magnitude(&self, freq_hz: f64) -> f64 {
        let z_inv = Complex::from_polar(1.0, -2.0 * PI * freq_hz / self.sample_rate_hz);
        self.sections
            .iter()
            .fold(Complex::new(1.0, 0.0), |h, sec| h * sec.response(z_inv))
            .norm()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact 1/3-octave frequencies 10^(n/10) Hz with nominal 0.5 .. 80 Hz.
    const BANDS_N: [i32; 10] = [-3, 0, 3, 6, 8, 9, 12, 15, 18, 19];

    /// The standards reference's table of |H| at those frequencies, as printed
    /// (Wd and Wb-ISO are the ISO 8041-1 Annex B factors). Kept as text so the
    /// tolerance can follow the printed precision.
    const WD: [&str; 10] = [
        "0.854", "1.011", "0.8913", "0.5143", "0.3226", "0.255", "0.1266", "0.06299", "0.02946",
        "0.0213",
    ];
    const WB_ISO: [&str; 10] = [
        "0.3347", "0.3853", "0.4168", "0.885", "1.054", "1.026", "0.8144", "0.4906", "0.2389",
        "0.1734",
    ];
    const WB_EN: [&str; 10] = [
        "0.3359", "0.3911", "0.4362", "0.8183", "1.031", "1.056", "0.9227", "0.5288", "0.2445",
        "0.176",
    ];

    fn tables() -> [(Weighting, [&'static str; 10]); 3] {
        [
            (Weighting::Wd, WD),
            (Weighting::Wb(WbSet::Iso), WB_ISO),
            (Weighting::Wb(WbSet::En), WB_EN),
        ]
    }

    fn band_hz(n: i32) -> f64 {
        10f64.powf(f64::from(n) / 10.0)
    }

    /// A printed factor and the relative error it allows: half a unit of its last
    /// printed digit, plus the 0.05 % by which the formulas are said to reproduce
    /// the Annex B factors.
    fn printed(text: &str) -> (f64, f64) {
        let value: f64 = text.parse().unwrap();
        let decimals = text.split('.').nth(1).map_or(0, str::len) as i32;
        (value, 0.5 * 10f64.powi(-decimals) / value + 5e-4)
    }

    #[test]
    fn analogue_response_reproduces_the_tabulated_factors() {
        for (w, table) in tables() {
            for (n, text) in BANDS_N.iter().zip(table) {
                let f = band_hz(*n);
                let (expected, tol) = printed(text);
                let got = w.magnitude(f);
                let rel = (got / expected - 1.0).abs();
                assert!(
                    rel <= tol,
                    "{} at {f:.3} Hz: {got:.5} vs {expected} ({:.3} %)",
                    w.name(),
                    rel * 100.0
                );
            }
        }
    }

    #[test]
    fn digital_at_1khz_follows_the_analogue_within_half_a_percent_to_20_hz() {
        for (w, table) in tables() {
            let filt = WeightingFilter::new(w, 1000.0).unwrap();
            for (n, text) in BANDS_N.iter().zip(table) {
                let f = band_hz(*n);
                let (expected, print_tol) = printed(text);
                let dig = filt.magnitude(f);
                let ana = w.magnitude(f);
                let vs_analogue = (dig / ana - 1.0).abs();
                let vs_table = (dig / expected - 1.0).abs();
                // The reference's own figures: <= 0.12 % to 20 Hz, 1.4 % at 80 Hz.
                let tol = if f <= 20.0 { 0.005 } else { 0.02 };
                assert!(
                    vs_analogue <= tol && vs_table <= tol + print_tol,
                    "{} at {f:.2} Hz: digital {dig:.5}, analogue {ana:.5}, table {expected}",
                    w.name()
                );
            }
        }
    }

    #[test]
    fn digital_at_the_minimum_rate_follows_the_analogue_and_the_table() {
        for (w, table) in tables() {
            let filt = WeightingFilter::new(w, MIN_SAMPLE_RATE_HZ).unwrap();
            // Every 1/3 octave from 0.25 Hz to 20 Hz: 0.5 %; to 80 Hz: 6 %.
            for n in -6..=19 {
                let f = band_hz(n);
                let rel = (filt.magnitude(f) / w.magnitude(f) - 1.0).abs();
                let tol = if f <= 20.0 { 0.005 } else { 0.06 };
                assert!(
                    rel <= tol,
                    "{} at {f:.2} Hz: {:.3} %",
                    w.name(),
                    rel * 100.0
                );
            }
            for (n, text) in BANDS_N.iter().zip(table).filter(|(n, _)| **n <= 13) {
                let f = band_hz(*n);
                let (expected, print_tol) = printed(text);
                let rel = (filt.magnitude(f) / expected - 1.0).abs();
                assert!(rel <= 0.005 + print_tol, "{} at {f:.2} Hz", w.name());
            }
        }
    }

    #[test]
    fn a_sine_through_the_filter_comes_out_scaled_by_the_tabulated_factor() {
        // Steady-state output amplitude of a 1 Hz sine (exactly 10^0 Hz in the
        // table): the table says Wd 1.011, Wb-EN 0.3911.
        for (w, factor) in [(Weighting::Wd, 1.011), (Weighting::Wb(WbSet::En), 0.3911)] {
            let fs = 1000.0;
            let mut filt = WeightingFilter::new(w, fs).unwrap();
            let mut peak: f64 = 0.0;
            for i in 0..(30.0 * fs) as usize {
                let t = i as f64 / fs;
                let y = filt.step((TAU * t).sin());
                if t >= 20.0 {
                    peak = peak.max(y.abs());
                }
            }
            assert!((peak / factor - 1.0).abs() < 1e-3, "{}: {peak}", w.name());
        }
    }

    #[test]
    fn a_settled_filter_passes_no_transient_from_a_constant_offset() {
        let mut filt = WeightingFilter::new(Weighting::Wb(WbSet::En), 500.0).unwrap();
        filt.settle(9.81);
        // The high-pass blocks DC: the steady output of a constant is zero.
        for _ in 0..5000 {
            assert!(filt.step(9.81).abs() < 1e-9);
        }
        filt.reset();
        // Unsettled, the same offset rings through the 0.4 Hz high-pass.
        let max = (0..5000).map(|_| filt.step(9.81).abs()).fold(0.0, f64::max);
        assert!(max > 0.1, "{max}");
    }

    #[test]
    fn stable_at_high_sample_rates() {
        for fs in [1000.0, 10_000.0, MAX_SAMPLE_RATE_HZ] {
            let mut filt = WeightingFilter::new(Weighting::Wb(WbSet::Iso), fs).unwrap();
            let mut y = filt.step(1.0);
            for _ in 0..(20.0 * fs) as usize {
                y = filt.step(0.0);
            }
            assert!(y.abs() < 1e-6, "fs {fs}: impulse response still {y}");
        }
    }

    #[test]
    fn bad_sample_rates_are_refused() {
        for fs in [0.0, -1000.0, f64::NAN, f64::INFINITY, 200.0, 499.0, 1e6] {
            let err = WeightingFilter::new(Weighting::Wd, fs).unwrap_err();
            assert!(
                matches!(err, ComfortError::BadSampleRate { .. }),
                "{fs}: {err}"
            );
            assert!(err.to_string().contains("[500, 100000] Hz"), "{err}");
        }
    }
}
