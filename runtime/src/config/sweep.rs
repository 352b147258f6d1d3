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
    /// Stepped-sine frequencies (Hz), in order; ignored when a chirp is given.
    pub freqs_hz: Vec<f64>,
    /// Full-amplitude cycles per frequency.
    pub cycles: u32,
    /// Fade-in and fade-out cycles around each frequency.
    pub fade_cycles: f64,
    /// A chirp instead of stepped sines: `"F0:F1:DURATION"` (Hz, Hz, s), logarithmic.
    pub chirp: Option<String>,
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
        Ok(())
    }
}
