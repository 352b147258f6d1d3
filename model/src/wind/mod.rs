//! Crosswind scenario: a parametric 'Chinese hat' gust (EN 14067-6 style), the
//! aerodynamic loads on the car body, and the wheel unloading index with its 2 Hz
//! low-pass filter.

mod aero;
mod gust;
mod unloading;

pub use aero::{AeroLoads, AeroParams, LoadForm};
pub use gust::{Gust, GustParams};
pub use unloading::{
    unloading_index, LowPass2, UnloadingIndex, STATIC_WHEEL_FORCE_N, UNLOADING_FILTER_CUTOFF_HZ,
    UNLOADING_INDEX_LIMIT,
};

use std::fmt;

use serde::{Deserialize, Serialize};

/// A crosswind definition (or filter) that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WindError {
    /// A field is out of its range.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// Which field (the TOML key).
        field: &'static str,
        /// Its value as given.
        value: String,
        /// Why, with the allowed range.
        reason: String,
    },
    /// The TOML text does not parse or has unknown keys.
    #[error("crosswind config: {0}")]
    Toml(String),
}

impl WindError {
    fn invalid(field: &'static str, value: impl fmt::Display, reason: impl Into<String>) -> Self {
        WindError::Invalid {
            field,
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// The `[gust]` and `[aero]` tables of a scenario file; missing tables or keys take
/// the defaults, other tables of the file are ignored (they belong to others).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct CrosswindConfig {
    /// The gust.
    pub gust: GustParams,
    /// Aerodynamic coefficients and the load form.
    pub aero: AeroParams,
}

impl CrosswindConfig {
    /// Parses and validates; errors name the table and key.
    pub fn from_toml_str(text: &str) -> Result<CrosswindConfig, WindError> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| WindError::Toml(e.to_string()))?;
        let mut cfg = CrosswindConfig::default();
        if let Some(t) = doc.get("gust").cloned() {
            cfg.gust = t
                .try_into()
                .map_err(|e: toml::de::Error| WindError::Toml(format!("in [gust]: {e}")))?;
        }
        if let Some(t) = doc.get("aero").cloned() {
            cfg.aero = t
                .try_into()
                .map_err(|e: toml::de::Error| WindError::Toml(format!("in [aero]: {e}")))?;
        }
        cfg.gust.validate()?;
        cfg.aero.validate()?;
        Ok(cfg)
    }

    /// The config as TOML, to record what a run used.
    pub fn to_toml_string(&self) -> String {
        // Plain finite floats and an enum always serialise.
        toml::to_string(self).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn toml_round_trip_defaults_and_unknown_keys() {
        let cfg = CrosswindConfig::from_toml_str("[his]\nx = 1\n").unwrap();
        assert_eq!(cfg, CrosswindConfig::default());
        let text = "[gust]\npeak_wind_mps = 40.0\n[aero]\nload_form = \"literal\"\n";
        let cfg = CrosswindConfig::from_toml_str(text).unwrap();
        assert_eq!(cfg.gust.peak_wind_mps, 40.0);
        assert_eq!(cfg.aero.load_form, LoadForm::Literal);
        let back = CrosswindConfig::from_toml_str(&cfg.to_toml_string()).unwrap();
        assert_eq!(back, cfg);
        let e = CrosswindConfig::from_toml_str("[gust]\npeak_wind = 40.0\n").unwrap_err();
        assert!(e.to_string().contains("[gust]"), "{e}");
        let e = CrosswindConfig::from_toml_str("[gust]\npeak_wind_mps = 10.0\n").unwrap_err();
        assert!(e.to_string().starts_with("peak_wind_mps = 10"), "{e}");
    }
}
