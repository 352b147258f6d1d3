//! A test plan: named tests (stepped sine, chirp, multisine, force-velocity, rest)
//! run one after the other in one run (`hisrig sweep --plan PLAN.toml`, whose
//! `[[test]]` tables are the config's `[[sweep.plan]]`).

use serde::{Deserialize, Serialize};

use super::ConfigError;

/// Longest rest of a plan (s).
pub const MAX_REST_S: f64 = 3600.0;

/// One `[[test]]` of a plan: its name and kind, and the `[sweep]` keys of that
/// kind it sets (the others come from `[sweep]`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanTest {
    /// Name, unique in the plan: the report's section and the CSV rows' `test`.
    pub name: String,
    /// `stepped`, `chirp`, `multisine`, `fv` or `rest`.
    pub kind: String,
    /// `roll`, `heave` or `both` (not for `rest`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion: Option<String>,
    /// Stroke amplitude (mm, peak): `stepped`, `chirp`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitude_mm: Option<f64>,
    /// Several amplitudes (mm, peak), one after the other: `stepped`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub amplitudes_mm: Option<Vec<f64>>,
    /// Frequencies (Hz): `stepped`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub freqs_hz: Option<Vec<f64>>,
    /// Full-amplitude cycles per frequency: `stepped`, `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cycles: Option<u32>,
    /// Fade cycles: `stepped`, `chirp`, `multisine`, `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fade_cycles: Option<f64>,
    /// `"F0:F1:DURATION"`: `chirp` (required).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chirp: Option<String>,
    /// `"F0:F1:N:DURATION"`: `multisine` (required).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multisine: Option<String>,
    /// RMS stroke (mm): `multisine`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub multisine_rms_mm: Option<f64>,
    /// `freq` or `amp`: `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fv_mode: Option<String>,
    /// Target peak velocities (m/s): `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fv_velocities_m_s: Option<Vec<f64>>,
    /// Amplitude in `freq` mode (mm): `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fv_amplitude_mm: Option<f64>,
    /// Frequency in `amp` mode (Hz): `fv`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fv_freq_hz: Option<f64>,
    /// Duration at rest (s): `rest` (required).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
}

/// A plan file: `[[test]]` tables.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanFile {
    /// The tests, in order.
    #[serde(default)]
    pub test: Vec<PlanTest>,
}

impl PlanFile {
    /// Parses a plan (errors name the line, the key and what it must be).
    pub fn from_toml_str(text: &str) -> Result<PlanFile, ConfigError> {
        let plan: PlanFile = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        if plan.test.is_empty() {
            return Err(ConfigError(
                "the plan has no [[test]] table: it must list at least one test".into(),
            ));
        }
        Ok(plan)
    }
}

/// Kinds a test may have.
pub const KINDS: [&str; 5] = ["stepped", "chirp", "multisine", "fv", "rest"];

/// Every key a test may set, and the kinds it applies to.
pub const KEYS: [(&str, &[&str]); 14] = [
    ("motion", &["stepped", "chirp", "multisine", "fv"]),
    ("amplitude_mm", &["stepped", "chirp"]),
    ("amplitudes_mm", &["stepped"]),
    ("freqs_hz", &["stepped"]),
    ("cycles", &["stepped", "fv"]),
    ("fade_cycles", &["stepped", "chirp", "multisine", "fv"]),
    ("chirp", &["chirp"]),
    ("multisine", &["multisine"]),
    ("multisine_rms_mm", &["multisine"]),
    ("fv_mode", &["fv"]),
    ("fv_velocities_m_s", &["fv"]),
    ("fv_amplitude_mm", &["fv"]),
    ("fv_freq_hz", &["fv"]),
    ("duration_s", &["rest"]),
];

impl PlanTest {
    /// The optional keys this test sets.
    pub fn keys_set(&self) -> Vec<&'static str> {
        let set = [
            self.motion.is_some(),
            self.amplitude_mm.is_some(),
            self.amplitudes_mm.is_some(),
            self.freqs_hz.is_some(),
            self.cycles.is_some(),
            self.fade_cycles.is_some(),
            self.chirp.is_some(),
            self.multisine.is_some(),
            self.multisine_rms_mm.is_some(),
            self.fv_mode.is_some(),
            self.fv_velocities_m_s.is_some(),
            self.fv_amplitude_mm.is_some(),
            self.fv_freq_hz.is_some(),
            self.duration_s.is_some(),
        ];
        KEYS.iter()
            .zip(set)
            .filter(|(_, s)| *s)
            .map(|((k, _), _)| *k)
            .collect()
    }
}

/// A `[sweep]` check's message as a plan test's: `sweep.KEY (--option)` becomes
/// `KEY`, the test's own key.
pub(crate) fn as_plan_key(message: &str) -> String {
    let s = message.replacen("sweep.", "", 1);
    match (s.find(" (--"), s.find(") ")) {
        (Some(a), Some(b)) if a < b => format!("{}{}", &s[..a], &s[b + 1..]),
        _ => s,
    }
}
