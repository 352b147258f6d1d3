//! `/hil/state`: the hardware-in-the-loop program's own topic. The model's side
//! of the loop in model units and the HIS sign convention (compression
//! positive), the compensator's and quality indicators' state. Every field but
//! the cycle and time is unknown (left out) before and after the scenario.

use hisrig_runtime::record::topics::{nan, unknown, Topic, TopicInfo};
use hisrig_runtime::record::ProgramTopics;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// `/hil/state`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HilState {
    /// control cycle number since the loop started
    pub cycle: u64,
    /// loop time since start (monotonic clock), s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub t_s: f64,
    /// simulated time of the vehicle model, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub model_t_s: f64,
    /// stroke the model wants now, left, m (compression positive)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub desired_left_m: f64,
    /// stroke the model wants now, right, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub desired_right_m: f64,
    /// its rate, left, m/s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub desired_velocity_left_m_s: f64,
    /// its rate, right, m/s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub desired_velocity_right_m_s: f64,
    /// measured stroke in model units, left, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub measured_left_m: f64,
    /// measured stroke in model units, right, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub measured_right_m: f64,
    /// compensated command in model units, left, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub command_left_m: f64,
    /// compensated command in model units, right, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub command_right_m: f64,
    /// force handed to the model, left, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub model_force_left_n: f64,
    /// force handed to the model, right, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub model_force_right_n: f64,
    /// force of the numerical twin (HIS model on the desired strokes), left, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub twin_force_left_n: f64,
    /// force of the numerical twin, right, N
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub twin_force_right_n: f64,
    /// desired - measured, left, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub tracking_error_left_m: f64,
    /// desired - measured, right, m
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub tracking_error_right_m: f64,
    /// compensator's delay estimate, left, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub estimated_delay_left_s: f64,
    /// compensator's delay estimate, right, s
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub estimated_delay_right_s: f64,
    /// compensator's amplitude factor, left
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub amplitude_left: f64,
    /// compensator's amplitude factor, right
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub amplitude_right: f64,
    /// energy the loop added to the model so far, J
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub energy_added_j: f64,
    /// energy the prototype dissipated so far, J
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub energy_dissipated_j: f64,
    /// car body roll angle, rad (left side up)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub roll_rad: f64,
    /// lateral specific force at the floor's centre, m/s^2 (ride)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub ay_centre_mps2: f64,
    /// vertical acceleration at the floor's centre, m/s^2 (ride)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub az_centre_mps2: f64,
    /// wind speed the car body sees, m/s (crosswind)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub wind_mps: f64,
    /// unloading index of the front bogie, larger side (crosswind)
    #[serde(default = "nan", skip_serializing_if = "unknown")]
    pub ui: f64,
}

impl Default for HilState {
    /// Every value zero: the shape of the message (its field order for the schema).
    fn default() -> Self {
        HilState::UNKNOWN.with_all(0.0)
    }
}

impl HilState {
    /// Every value unknown.
    pub const UNKNOWN: HilState = HilState {
        cycle: 0,
        t_s: f64::NAN,
        model_t_s: f64::NAN,
        desired_left_m: f64::NAN,
        desired_right_m: f64::NAN,
        desired_velocity_left_m_s: f64::NAN,
        desired_velocity_right_m_s: f64::NAN,
        measured_left_m: f64::NAN,
        measured_right_m: f64::NAN,
        command_left_m: f64::NAN,
        command_right_m: f64::NAN,
        model_force_left_n: f64::NAN,
        model_force_right_n: f64::NAN,
        twin_force_left_n: f64::NAN,
        twin_force_right_n: f64::NAN,
        tracking_error_left_m: f64::NAN,
        tracking_error_right_m: f64::NAN,
        estimated_delay_left_s: f64::NAN,
        estimated_delay_right_s: f64::NAN,
        amplitude_left: f64::NAN,
        amplitude_right: f64::NAN,
        energy_added_j: f64::NAN,
        energy_dissipated_j: f64::NAN,
        roll_rad: f64::NAN,
        ay_centre_mps2: f64::NAN,
        az_centre_mps2: f64::NAN,
        wind_mps: f64::NAN,
        ui: f64::NAN,
    };

    fn with_all(mut self, x: f64) -> Self {
        self.model_t_s = x;
        self.desired_left_m = x;
        self.desired_right_m = x;
        self.desired_velocity_left_m_s = x;
        self.desired_velocity_right_m_s = x;
        self.measured_left_m = x;
        self.measured_right_m = x;
        self.command_left_m = x;
        self.command_right_m = x;
        self.model_force_left_n = x;
        self.model_force_right_n = x;
        self.twin_force_left_n = x;
        self.twin_force_right_n = x;
        self.tracking_error_left_m = x;
        self.tracking_error_right_m = x;
        self.estimated_delay_left_s = x;
        self.estimated_delay_right_s = x;
        self.amplitude_left = x;
        self.amplitude_right = x;
        self.energy_added_j = x;
        self.energy_dissipated_j = x;
        self.roll_rad = x;
        self.ay_centre_mps2 = x;
        self.az_centre_mps2 = x;
        self.wind_mps = x;
        self.ui = x;
        self.t_s = x;
        self
    }

    /// Desired strokes, `[left, right]` (m).
    pub fn desired_m(&self) -> [f64; 2] {
        [self.desired_left_m, self.desired_right_m]
    }

    /// Measured strokes in model units, `[left, right]` (m).
    pub fn measured_m(&self) -> [f64; 2] {
        [self.measured_left_m, self.measured_right_m]
    }

    /// Compensated commands, `[left, right]` (m).
    pub fn command_m(&self) -> [f64; 2] {
        [self.command_left_m, self.command_right_m]
    }

    /// Forces handed to the model, `[left, right]` (N).
    pub fn model_force_n(&self) -> [f64; 2] {
        [self.model_force_left_n, self.model_force_right_n]
    }

    /// The twin's forces, `[left, right]` (N).
    pub fn twin_force_n(&self) -> [f64; 2] {
        [self.twin_force_left_n, self.twin_force_right_n]
    }

    /// Tracking errors, `[left, right]` (m).
    pub fn tracking_error_m(&self) -> [f64; 2] {
        [self.tracking_error_left_m, self.tracking_error_right_m]
    }

    /// The compensators' delay estimates, `[left, right]` (s).
    pub fn estimated_delay_s(&self) -> [f64; 2] {
        [self.estimated_delay_left_s, self.estimated_delay_right_s]
    }
}

impl Topic for HilState {
    const NAME: &'static str = "/hil/state";
    const SCHEMA_NAME: &'static str = "hisrig.HilState";
    const DESCRIPTION: &'static str = "Hardware in the loop: the model's desired strokes, the compensated commands, the measured strokes and forces handed to the model, compensator estimates, energy indicator and the vehicle states of the indices";
}

impl ProgramTopics for HilState {
    fn topics() -> Vec<TopicInfo> {
        vec![TopicInfo::of::<HilState>()]
    }

    fn write_json(&self, index: usize, out: &mut Vec<u8>) -> bool {
        out.clear();
        // A struct of numbers into a Vec: cannot fail.
        index == 0 && serde_json::to_writer(&mut *out, self).is_ok()
    }
}
