//! `hisrig sim ride|crosswind` and `hisrig study`: the offline scenarios of the
//! research on the vehicle model, one run or all train types in parallel.

pub(crate) mod figures;
pub(crate) mod run;
pub mod study;

use std::path::Path;

use hisrig_model::his::HisParams;
use hisrig_model::scenario::{CrosswindSettings, RideSettings};
use hisrig_model::vehicle::{HisSource, TrainType, VehicleConfig, VehicleParams};
use hisrig_model::wind::CrosswindConfig;
use serde::Deserialize;

use crate::exit::CommandError;
pub use run::{command, indices_json, run_one, RunOutcome, Scenario};

/// Everything a scenario file may hold; every table is optional.
#[derive(Debug, Clone)]
pub struct ScenarioFile {
    /// `[vehicle]`.
    pub vehicle: VehicleParams,
    /// `[his]`: the HIS units of the HIS layout.
    pub his: HisParams,
    /// `[ride]`.
    pub ride: RideSettings,
    /// `[crosswind]`.
    pub crosswind: CrosswindSettings,
    /// `[gust]` and `[aero]`.
    pub wind: CrosswindConfig,
    /// Where it came from, for the record.
    pub source: String,
}

#[derive(Deserialize, Default)]
#[serde(default)]
struct Tables {
    ride: Option<toml::Value>,
    crosswind: Option<toml::Value>,
}

impl ScenarioFile {
    /// The defaults (no file).
    pub fn defaults() -> ScenarioFile {
        ScenarioFile {
            vehicle: VehicleParams::default(),
            his: HisParams::default(),
            ride: RideSettings::default(),
            crosswind: CrosswindSettings::default(),
            wind: CrosswindConfig::default(),
            source: "defaults".into(),
        }
    }

    /// Reads `path`, or gives the defaults; errors name the file, the table and the
    /// key (exit code 2).
    pub fn load(path: Option<&Path>) -> Result<ScenarioFile, CommandError> {
        let Some(path) = path else {
            return Ok(ScenarioFile::defaults());
        };
        let name = path.display();
        let text = std::fs::read_to_string(path)
            .map_err(|e| CommandError::Usage(format!("--config {name}: cannot read: {e}")))?;
        ScenarioFile::from_toml_str(&text, &name.to_string())
            .map_err(|e| CommandError::Usage(format!("--config {name}: {e}")))
    }

    /// Parses the text of a scenario file (`source`: where it came from, for the
    /// record); errors name the table and the key.
    pub fn from_toml_str(text: &str, source: &str) -> Result<ScenarioFile, String> {
        let bad = |e: &dyn std::fmt::Display| e.to_string();
        let has = |table: &str| {
            text.parse::<toml::Table>()
                .map(|t| t.contains_key(table))
                .unwrap_or(false)
        };
        let vehicle = if has("vehicle") {
            VehicleParams::from_toml_str(text).map_err(|e| bad(&e))?
        } else {
            VehicleParams::default()
        };
        let his = if has("his") {
            HisParams::from_toml_str(text).map_err(|e| bad(&e))?
        } else {
            HisParams::default()
        };
        let wind = CrosswindConfig::from_toml_str(text).map_err(|e| bad(&e))?;
        let tables: Tables = toml::from_str(text).map_err(|e| bad(&e))?;
        let ride: RideSettings = match tables.ride {
            Some(v) => v
                .try_into()
                .map_err(|e: toml::de::Error| bad(&format!("in [ride]: {e}")))?,
            None => RideSettings::default(),
        };
        let crosswind: CrosswindSettings = match tables.crosswind {
            Some(v) => v
                .try_into()
                .map_err(|e: toml::de::Error| bad(&format!("in [crosswind]: {e}")))?,
            None => CrosswindSettings::default(),
        };
        ride.validate().map_err(|e| bad(&e))?;
        crosswind.validate().map_err(|e| bad(&e))?;
        Ok(ScenarioFile {
            vehicle,
            his,
            ride,
            crosswind,
            wind,
            source: source.to_string(),
        })
    }
}

impl ScenarioFile {
    /// `scenario`'s simulated time (s).
    pub fn duration_s(&self, scenario: Scenario) -> f64 {
        match scenario {
            Scenario::Ride => self.ride.duration_s,
            Scenario::Crosswind => self.crosswind.duration_s,
        }
    }

    /// `scenario`'s model step (s).
    pub fn step_s(&self, scenario: Scenario) -> f64 {
        match scenario {
            Scenario::Ride => self.ride.step_s,
            Scenario::Crosswind => self.crosswind.step_s,
        }
    }

    /// Sets `scenario`'s simulated time, checked like the file's own value, before
    /// anything runs.
    pub fn set_duration(
        &mut self,
        scenario: Scenario,
        duration_s: f64,
    ) -> Result<(), hisrig_model::scenario::ScenarioError> {
        match scenario {
            Scenario::Ride => {
                let ride = RideSettings {
                    duration_s,
                    ..self.ride
                };
                ride.validate()?;
                self.ride = ride;
            }
            Scenario::Crosswind => {
                let crosswind = CrosswindSettings {
                    duration_s,
                    ..self.crosswind
                };
                crosswind.validate()?;
                self.crosswind = crosswind;
            }
        }
        Ok(())
    }
}

/// A train configuration of the study: Types 1-9 or the HIS layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrainChoice(pub TrainType);

impl TrainChoice {
    /// Every configuration of the study, in its order: Types 1-9, then HIS.
    pub fn all() -> Vec<TrainChoice> {
        (1..=9)
            .filter_map(TrainType::from_number)
            .chain([TrainType::His])
            .map(TrainChoice)
            .collect()
    }

    /// Parses `1`..`9` or `his`.
    pub fn parse(text: &str) -> Result<TrainChoice, CommandError> {
        let t = text.trim();
        if t.eq_ignore_ascii_case("his") {
            return Ok(TrainChoice(TrainType::His));
        }
        t.parse::<u8>()
            .ok()
            .and_then(TrainType::from_number)
            .map(TrainChoice)
            .ok_or_else(|| {
                CommandError::Usage(format!(
                    "--type = {text}: must be 1..9 (the study's train types) or his"
                ))
            })
    }

    /// The name used in files: `type1`..`type9`, `his`.
    pub fn name(self) -> String {
        match self.0 {
            TrainType::His => "his".into(),
            t => format!(
                "type{}",
                (1..=9)
                    .find(|&n| TrainType::from_number(n) == Some(t))
                    .unwrap_or(0)
            ),
        }
    }

    /// The vehicle configuration, with the file's HIS parameters.
    pub fn config(self, his: &HisParams) -> VehicleConfig {
        self.0.config_with_his(HisSource::Numerical, *his)
    }
}

/// One configuration's line of `study.csv`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct StudyRow {
    /// `type1`..`type9`, `his`.
    pub config: String,
    /// Mean N_MV over the floor (ride).
    #[serde(rename = "nmv_mean_mps2")]
    pub nmv_mean: f64,
    /// Largest unloading index (crosswind).
    pub ui_max: f64,
    /// Largest car body roll angle (crosswind, deg).
    pub roll_max_deg: f64,
    /// Change of N_MV against Type 5 (%).
    pub nmv_change_pct: f64,
    /// Change of UI against Type 5 (%).
    pub ui_change_pct: f64,
    /// Change of the roll angle against Type 5 (%).
    pub roll_change_pct: f64,
}
