//! `[sweep]`: the characterisation sweep's excitation (`hisrig sweep`).

use serde::{Deserialize, Serialize};

use super::{bad, ConfigError};

/// `[sweep]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSection {
    /// `roll`, `heave` or `both` (roll, then heave).
    pub motion: String,
    /// Stroke amplitude (mm, peak).
    pub amplitude_mm: f64,
    /// Stepped-sine frequencies (Hz), in order; ignored when a chirp or a
    /// multisine is given.
    pub freqs_hz: Vec<f64>,
    /// Full-amplitude cycles per frequency.
    pub cycles: u32,
    /// Fade-in and fade-out cycles around each frequency.
    pub fade_cycles: f64,
    /// A chirp instead of stepped sines: `"F0:F1:DURATION"` (Hz, Hz, s), logarithmic.
    pub chirp: Option<String>,
    /// A multisine instead of stepped sines or a chirp: `"F0:F1:N:DURATION"` (Hz,
    /// Hz, lines, s): N log-spaced lines with low-crest-factor phases, periodic
    /// over DURATION (several whole periods, the first discarded by the report).
    pub multisine: Option<String>,
    /// RMS stroke of the multisine, all lines together (mm).
    pub multisine_rms_mm: f64,
}

impl Default for SweepSection {
    fn default() -> Self {
        SweepSection {
            motion: "both".into(),
            amplitude_mm: 2.0,
            freqs_hz: vec![0.5, 1.0, 2.0, 4.0, 8.0],
            cycles: 5,
            fade_cycles: 1.0,
            chirp: None,
            multisine: None,
            multisine_rms_mm: 2.0,
        }
    }
}

impl SweepSection {
    /// Checks the keys that do not need the program built (as `sweep.KEY`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !["roll", "heave", "both"].contains(&self.motion.as_str()) {
            return Err(bad(
                "sweep.motion",
                &self.motion,
                "must be roll, heave or both",
            ));
        }
        if !(self.amplitude_mm.is_finite() && self.amplitude_mm > 0.0) {
            return Err(bad(
                "sweep.amplitude_mm",
                self.amplitude_mm,
                "must be positive",
            ));
        }
        if !(self.multisine_rms_mm.is_finite() && self.multisine_rms_mm > 0.0) {
            return Err(bad(
                "sweep.multisine_rms_mm",
                self.multisine_rms_mm,
                "must be positive",
            ));
        }
        if let (Some(c), Some(m)) = (&self.chirp, &self.multisine) {
            return Err(bad(
                "sweep.multisine",
                m,
                &format!("cannot be given with sweep.chirp = {c}: one excitation at a time"),
            ));
        }
        Ok(())
    }

    /// Checks every excitation frequency against what the loop at `rate_hz` can
    /// represent: positive, and at most [`max_freq_hz`] (stepped-sine
    /// frequencies and both ends of a chirp; a chirp that does not parse is left to
    /// the program's own check, which names its format).
    pub fn check_frequency_bounds(&self, rate_hz: f64) -> Result<(), ConfigError> {
        let max = max_freq_hz(rate_hz);
        let check = |key: &str, f: f64| {
            if f.is_finite() && f > 0.0 && f <= max {
                Ok(())
            } else {
                Err(bad(
                    key,
                    f,
                    &format!(
                        "must be in (0, {max}] Hz (rig.rate_hz = {rate_hz} / \
                         {MIN_SAMPLES_PER_CYCLE}: the loop must sample each cycle at least \
                         {MIN_SAMPLES_PER_CYCLE} times)"
                    ),
                ))
            }
        };
        if let Some(spec) = &self.multisine {
            // Both ends of the band; a spec that does not parse is left to the
            // program's own check, which names its format.
            let ends: Vec<f64> = spec
                .split(':')
                .take(2)
                .filter_map(|x| x.trim().parse().ok())
                .collect();
            for f in ends {
                check("sweep.multisine (--multisine) frequency", f)?;
            }
            return Ok(());
        }
        match &self.chirp {
            Some(spec) => {
                let ends: Vec<f64> = spec
                    .split(':')
                    .take(2)
                    .filter_map(|x| x.trim().parse().ok())
                    .collect();
                for f in ends {
                    check("sweep.chirp (--chirp) frequency", f)?;
                }
            }
            None => {
                if self.freqs_hz.is_empty() {
                    return Err(bad(
                        "sweep.freqs_hz",
                        "[]",
                        "must list at least one frequency",
                    ));
                }
                for &f in &self.freqs_hz {
                    check("sweep.freqs_hz (--freqs)", f)?;
                }
            }
        }
        Ok(())
    }
}

/// Fewest loop samples per cycle of an excitation: below it the first harmonic,
/// the envelope's velocity and acceleration limits and the recorded loops lose
/// the shape of the sine (at 20 samples the sampled peak is within 1.3 % of the
/// true one).
pub const MIN_SAMPLES_PER_CYCLE: f64 = 20.0;

/// Highest excitation frequency (Hz) the loop at `rate_hz` may be asked for.
pub fn max_freq_hz(rate_hz: f64) -> f64 {
    rate_hz / MIN_SAMPLES_PER_CYCLE
}
