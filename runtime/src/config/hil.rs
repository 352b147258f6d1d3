//! The `[hil]` table of the rig config: which wheelset is physical, how model
//! strokes and forces map onto the rig, the delay compensator, and the limits of
//! the loop-quality indicators.

use hisrig_model::compensation::CompensationSettings;
use serde::{Deserialize, Serialize};

use super::{bad, ConfigError};

/// `[hil]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HilSection {
    /// The wheelset whose HIS is the prototype on the rig, 1 (leading) to 4.
    pub physical_wheelset: u8,
    /// Time to move from the position held at arming to the start position before
    /// the scenario starts (s), [0.1, 10].
    pub approach_s: f64,
    /// Warn once when the energy the loop added to the model passes this fraction
    /// of the energy the prototype dissipated, (0, 100].
    pub energy_warn_ratio: f64,
    /// Stop safely when it passes this fraction, [energy_warn_ratio, 100].
    pub energy_stop_ratio: f64,
    /// The ratios are judged only once the prototype has dissipated this much (J):
    /// before that they compare noise with noise. [0, 1e6].
    pub energy_min_dissipated_j: f64,
    /// Crossover of the force split (Hz): below it the model gets the prototype's
    /// measured force, above it the numerical HIS driven by the model's own
    /// strokes (model force = twin + low-pass(measured - twin), 2nd-order
    /// Butterworth). 0: the measured force alone. 0 or [0.5, 50].
    pub force_split_hz: f64,
    /// Band of the delay compensation (Hz): the compensator works on the desired
    /// and measured strokes low-passed here (2nd-order Butterworth), and the rest
    /// of the desired stroke is sent as it is. The ride's strokes reach 28 Hz and
    /// have an acceleration kink at every track sample (3 ms apart at 300 km/h);
    /// extrapolating those 11 ms ahead asked for ten times the stroke
    /// acceleration. 0: compensate the whole band. 0 or [1, 100].
    pub compensation_band_hz: f64,
    /// Model to rig units.
    pub mapping: Mapping,
    /// The delay compensator (both actuators).
    pub compensation: CompensationSettings,
}

impl Default for HilSection {
    fn default() -> Self {
        HilSection {
            physical_wheelset: 1,
            approach_s: 1.0,
            energy_warn_ratio: 0.2,
            energy_stop_ratio: 2.0,
            energy_min_dissipated_j: 1.0,
            force_split_hz: 5.0,
            compensation_band_hz: 25.0,
            mapping: Mapping::default(),
            compensation: CompensationSettings::default(),
        }
    }
}

/// `[hil.mapping]`: how the model's strokes and forces (HIS sign convention:
/// compression positive, forces resisting compression positive) map onto the
/// rig's actuator positions and load-cell forces:
/// `rig position = stroke_offset_m + stroke_scale * model stroke` and
/// `model force = force_scale * (measured force - force_offset_n)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Mapping {
    /// Rig position per model stroke: 1 for a one-to-one mounting, negative when
    /// the actuator's positive direction extends the unit; |scale| in [0.1, 10].
    pub stroke_scale: f64,
    /// Rig position of the model's zero stroke (m), [-0.05, 0.05].
    pub stroke_offset_m: f64,
    /// Model force per measured force: 1 for a full-size prototype, e.g. 4 for one
    /// with half the bore; negative when the load cell reads compression negative;
    /// |scale| in [0.01, 100].
    pub force_scale: f64,
    /// Load-cell reading at zero model force (N), [-1e5, 1e5].
    pub force_offset_n: f64,
}

impl Default for Mapping {
    fn default() -> Self {
        Mapping {
            stroke_scale: 1.0,
            stroke_offset_m: 0.0,
            force_scale: 1.0,
            force_offset_n: 0.0,
        }
    }
}

impl Mapping {
    /// The rig position for a model stroke (m).
    pub fn rig_position_m(&self, model_stroke_m: f64) -> f64 {
        self.stroke_offset_m + self.stroke_scale * model_stroke_m
    }

    /// The model stroke of a rig position (m).
    pub fn model_stroke_m(&self, rig_position_m: f64) -> f64 {
        (rig_position_m - self.stroke_offset_m) / self.stroke_scale
    }

    /// The model force of a load-cell reading (N).
    pub fn model_force_n(&self, measured_n: f64) -> f64 {
        self.force_scale * (measured_n - self.force_offset_n)
    }

    /// The load-cell reading of a model force (N).
    pub fn measured_force_n(&self, model_force_n: f64) -> f64 {
        model_force_n / self.force_scale + self.force_offset_n
    }
}

fn within(x: f64, lo: f64, hi: f64) -> bool {
    x.is_finite() && (lo..=hi).contains(&x)
}

impl HilSection {
    /// Checks every key (as `hil.KEY`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(1..=4).contains(&self.physical_wheelset) {
            return Err(bad(
                "hil.physical_wheelset",
                self.physical_wheelset,
                "must be 1 (leading) to 4",
            ));
        }
        if !within(self.approach_s, 0.1, 10.0) {
            return Err(bad(
                "hil.approach_s",
                self.approach_s,
                "must be in [0.1, 10] s",
            ));
        }
        if !(self.energy_warn_ratio.is_finite()
            && self.energy_warn_ratio > 0.0
            && self.energy_warn_ratio <= 100.0)
        {
            return Err(bad(
                "hil.energy_warn_ratio",
                self.energy_warn_ratio,
                "must be in (0, 100]",
            ));
        }
        if !within(self.energy_stop_ratio, self.energy_warn_ratio, 100.0) {
            return Err(bad(
                "hil.energy_stop_ratio",
                self.energy_stop_ratio,
                &format!(
                    "must be in [hil.energy_warn_ratio = {}, 100]",
                    self.energy_warn_ratio
                ),
            ));
        }
        if !within(self.energy_min_dissipated_j, 0.0, 1e6) {
            return Err(bad(
                "hil.energy_min_dissipated_j",
                self.energy_min_dissipated_j,
                "must be in [0, 1e6] J",
            ));
        }
        if !(self.force_split_hz == 0.0 || within(self.force_split_hz, 0.5, 50.0)) {
            return Err(bad(
                "hil.force_split_hz",
                self.force_split_hz,
                "must be 0 (measured force only) or in [0.5, 50] Hz",
            ));
        }
        if !(self.compensation_band_hz == 0.0 || within(self.compensation_band_hz, 1.0, 100.0)) {
            return Err(bad(
                "hil.compensation_band_hz",
                self.compensation_band_hz,
                "must be 0 (the whole band) or in [1, 100] Hz",
            ));
        }
        let m = &self.mapping;
        if !within(m.stroke_scale.abs(), 0.1, 10.0) {
            return Err(bad(
                "hil.mapping.stroke_scale",
                m.stroke_scale,
                "|scale| must be in [0.1, 10]",
            ));
        }
        if !within(m.stroke_offset_m, -0.05, 0.05) {
            return Err(bad(
                "hil.mapping.stroke_offset_m",
                m.stroke_offset_m,
                "must be in [-0.05, 0.05] m",
            ));
        }
        if !within(m.force_scale.abs(), 0.01, 100.0) {
            return Err(bad(
                "hil.mapping.force_scale",
                m.force_scale,
                "|scale| must be in [0.01, 100]",
            ));
        }
        if !within(m.force_offset_n, -1e5, 1e5) {
            return Err(bad(
                "hil.mapping.force_offset_n",
                m.force_offset_n,
                "must be in [-1e5, 1e5] N",
            ));
        }
        self.compensation
            .validate()
            .map_err(|e| ConfigError(format!("hil.{e}")))
    }

    /// The physical wheelset as the model's index (0 leading).
    pub fn wheelset_index(&self) -> usize {
        usize::from(self.physical_wheelset.clamp(1, 4) - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mapping_inverts_itself() {
        let m = Mapping {
            stroke_scale: -2.0,
            stroke_offset_m: 0.003,
            force_scale: 4.0,
            force_offset_n: 120.0,
        };
        for x in [-0.01, 0.0, 0.0042] {
            assert!((m.model_stroke_m(m.rig_position_m(x)) - x).abs() < 1e-15);
        }
        assert_eq!(m.rig_position_m(0.0), 0.003);
        assert_eq!(m.model_force_n(120.0), 0.0);
        assert!((m.model_force_n(m.measured_force_n(5000.0)) - 5000.0).abs() < 1e-9);
    }

    #[test]
    fn bad_keys_are_named_with_the_range() {
        let cases = [
            (
                "physical_wheelset = 5",
                "hil.physical_wheelset = 5: must be 1 (leading) to 4",
            ),
            (
                "energy_stop_ratio = 0.1",
                "hil.energy_stop_ratio = 0.1: must be in [hil.energy_warn_ratio = 0.2, 100]",
            ),
            (
                "[mapping]\nstroke_scale = 0",
                "hil.mapping.stroke_scale = 0: |scale| must be in [0.1, 10]",
            ),
            (
                "[compensation]\ndelay_s = 0.2",
                "hil.compensation.delay_s = 0.2",
            ),
        ];
        for (text, want) in cases {
            let h: HilSection = toml::from_str(text).unwrap();
            let e = h.validate().unwrap_err().0;
            assert!(e.starts_with(want), "{text}: {e}");
        }
        assert!(toml::from_str::<HilSection>("wheelset = 1").is_err());
        HilSection::default().validate().unwrap();
    }
}
