//! Settings of the two scenarios (`[ride]` and `[crosswind]` tables), validated
//! with errors that name the key, its value and the allowed range.

use serde::{Deserialize, Serialize};

use crate::comfort::WbSet;
use crate::track::{Band, Level};

/// Why a scenario cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// A setting is out of range.
    #[error("{key} = {value}: {allowed}")]
    Invalid {
        /// The key, with its table (`ride.duration_s`).
        key: String,
        /// Its value.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A part of the model refused its inputs.
    #[error("{0}")]
    Model(String),
}

fn invalid(key: &str, value: impl std::fmt::Display, allowed: &str) -> ScenarioError {
    ScenarioError::Invalid {
        key: key.into(),
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// Step of the vehicle model in both scenarios (s): the real-time loop's 1 kHz, so
/// offline and hardware-in-the-loop runs integrate alike.
pub const DEFAULT_STEP_S: f64 = 1e-3;

/// Scenario 1, ride comfort: straight track with ERRI B176 irregularities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RideSettings {
    /// Simulated time (s), default 300 (the study's).
    pub duration_s: f64,
    /// Irregularity level, default low (a high-speed line).
    pub level: Level,
    /// Seed of the track's random phases, default 1.
    pub seed: u64,
    /// Wavelength band of the irregularities, default 3-150 m.
    pub band_m: Band,
    /// Start-up time left out of N_MV (s), default 10 (the weightings settle).
    pub discard_s: f64,
    /// Parameter set of the vertical weighting Wb, default EN.
    pub wb: WbSet,
    /// Model step (s), default 0.001.
    pub step_s: f64,
    /// Spacing of the recorded time history (s), default 0.01.
    pub history_interval_s: f64,
    /// The irregularities fade in over this time from the start (C2 smoothstep,
    /// s), default 2, at most `discard_s`: the car starts at rest on a level track,
    /// and a sudden irregularity would kick the primary strokes (a rig's actuators
    /// cannot follow a velocity jump). Inside the discarded start-up, so N_MV does
    /// not see it.
    pub fade_in_s: f64,
}

impl Default for RideSettings {
    fn default() -> Self {
        RideSettings {
            duration_s: 300.0,
            level: Level::Low,
            seed: 1,
            band_m: Band::default(),
            discard_s: crate::comfort::DEFAULT_DISCARD_S,
            wb: WbSet::En,
            step_s: DEFAULT_STEP_S,
            history_interval_s: 0.01,
            fade_in_s: 2.0,
        }
    }
}

fn check_step(table: &str, step_s: f64, history_s: f64) -> Result<(), ScenarioError> {
    if !(step_s.is_finite() && (1e-4..=2e-3).contains(&step_s)) {
        return Err(invalid(
            &format!("{table}.step_s"),
            step_s,
            "must be in [0.0001, 0.002] s (at least 500 Hz for the comfort weightings)",
        ));
    }
    if !(history_s.is_finite() && history_s >= step_s && history_s <= 1.0) {
        return Err(invalid(
            &format!("{table}.history_interval_s"),
            history_s,
            "must be in [step_s, 1] s",
        ));
    }
    Ok(())
}

impl RideSettings {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let min = self.discard_s + crate::comfort::WINDOW_S;
        if !(self.duration_s.is_finite() && self.duration_s >= min && self.duration_s <= 3600.0) {
            return Err(invalid(
                "ride.duration_s",
                self.duration_s,
                &format!(
                    "must be in [{min}, 3600] s (discard_s plus one 5 s comfort window at least)"
                ),
            ));
        }
        if !(self.discard_s.is_finite() && (0.0..=600.0).contains(&self.discard_s)) {
            return Err(invalid(
                "ride.discard_s",
                self.discard_s,
                "must be in [0, 600] s",
            ));
        }
        if !(self.fade_in_s.is_finite() && (0.0..=self.discard_s).contains(&self.fade_in_s)) {
            return Err(invalid(
                "ride.fade_in_s",
                self.fade_in_s,
                &format!("must be in [0, ride.discard_s = {}] s", self.discard_s),
            ));
        }
        self.band_m
            .validate()
            .map_err(|e| ScenarioError::Model(format!("ride.band_m: {e}")))?;
        check_step("ride", self.step_s, self.history_interval_s)
    }
}

/// Scenario 2, crosswind: straight track without irregularity, a gust (the
/// `[gust]` and `[aero]` tables of the wind module).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CrosswindSettings {
    /// Simulated time (s), default 20 (the gust peaks at 10 s by default).
    pub duration_s: f64,
    /// Model step (s), default 0.001.
    pub step_s: f64,
    /// Spacing of the recorded time history (s), default 0.01.
    pub history_interval_s: f64,
}

impl Default for CrosswindSettings {
    fn default() -> Self {
        CrosswindSettings {
            duration_s: 20.0,
            step_s: DEFAULT_STEP_S,
            history_interval_s: 0.01,
        }
    }
}

impl CrosswindSettings {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if !(self.duration_s.is_finite() && (1.0..=3600.0).contains(&self.duration_s)) {
            return Err(invalid(
                "crosswind.duration_s",
                self.duration_s,
                "must be in [1, 3600] s",
            ));
        }
        check_step("crosswind", self.step_s, self.history_interval_s)
    }
}
