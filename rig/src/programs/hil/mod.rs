//! `hisrig hil ride|crosswind`: hardware-in-the-loop co-simulation. The vehicle
//! model runs in the real-time loop; one wheelset's HIS is the prototype on the
//! rig (or the simulated device), fed with the model's strokes through a delay
//! compensator and the safety layer, its measured forces fed back into the model;
//! the other wheelsets use the numerical HIS (substructuring).

pub mod prediction;
pub mod program;
pub mod quality;
pub mod report;
pub mod state;

pub use state::HilState;

use hisrig_model::compensation::CompensationKind;
use hisrig_runtime::record::log::RunLog;

pub use program::HilProgram;

use crate::scenario::Scenario;

/// Name of the recording's metadata record of a HIL run.
pub const METADATA: &str = "hil";

/// A HIL run's settings as its recording keeps them (the `hil` metadata record).
#[derive(Debug, Clone)]
pub struct HilMeta {
    /// The scenario.
    pub scenario: Scenario,
    /// Its simulated duration in this run (s).
    pub duration_s: f64,
    /// The scenario file's own duration (s).
    pub default_duration_s: f64,
    /// The scenario file's text ("" for the defaults).
    pub scenario_toml: String,
    /// Where it came from.
    pub scenario_source: String,
    /// 1 (leading) to 4.
    pub physical_wheelset: u8,
    /// none, poly or ats.
    pub compensation: String,
    /// The device (`sim`, `can:IFACE`).
    pub device: String,
}

impl HilMeta {
    /// The record's entries, as the recording keeps them.
    pub fn entries(&self) -> Vec<(String, String)> {
        vec![
            ("scenario".into(), self.scenario.name().into()),
            ("duration_s".into(), self.duration_s.to_string()),
            (
                "default_duration_s".into(),
                self.default_duration_s.to_string(),
            ),
            ("scenario_toml".into(), self.scenario_toml.clone()),
            ("scenario_source".into(), self.scenario_source.clone()),
            (
                "physical_wheelset".into(),
                self.physical_wheelset.to_string(),
            ),
            ("compensation".into(), self.compensation.clone()),
            ("device".into(), self.device.clone()),
        ]
    }

    /// Reads the record back from a recording.
    pub fn from_log(log: &RunLog) -> anyhow::Result<HilMeta> {
        let get = |k: &str| {
            log.meta(METADATA, k)
                .ok_or_else(|| anyhow::anyhow!("the recording's hil metadata has no {k}"))
        };
        let num = |k: &str| -> anyhow::Result<f64> {
            get(k)?
                .parse()
                .map_err(|e| anyhow::anyhow!("hil metadata {k}: {e}"))
        };
        let scenario = match get("scenario")? {
            "ride" => Scenario::Ride,
            "crosswind" => Scenario::Crosswind,
            other => anyhow::bail!("hil metadata scenario = {other}: not ride or crosswind"),
        };
        Ok(HilMeta {
            scenario,
            duration_s: num("duration_s")?,
            default_duration_s: num("default_duration_s")?,
            scenario_toml: get("scenario_toml")?.to_string(),
            scenario_source: get("scenario_source")?.to_string(),
            physical_wheelset: num("physical_wheelset")? as u8,
            compensation: get("compensation")?.to_string(),
            device: get("device")?.to_string(),
        })
    }
}

/// The name of a compensation kind, as `--compensation` and the recording spell it.
pub fn kind_name(k: CompensationKind) -> &'static str {
    match k {
        CompensationKind::None => "none",
        CompensationKind::Poly => "poly",
        CompensationKind::Ats => "ats",
    }
}
