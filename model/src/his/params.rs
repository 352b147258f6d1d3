//! HIS unit parameters: the `[his]` TOML table, its defaults and its validation.

use serde::{Deserialize, Serialize};

/// Absolute pressure (Pa) below which a chamber is taken to cavitate. Mineral oil's
/// own vapour pressure is lower still, but dissolved air comes out around here, and
/// the model's incompressible-pipe assumption fails either way.
pub const VAPOUR_PRESSURE_PA: f64 = 2.0e3;

/// Stroke (m, each way from centre) every valid parameter set must accommodate
/// without emptying a chamber: the reference sizes the unit for +-12 mm of roll
/// stroke (a crosswind gust needs about 9 mm).
pub const DESIGN_STROKE_M: f64 = 0.012;

/// Fraction of a chamber's centre volume that must remain at the design stroke.
/// Below this the lumped-chamber model (uniform pressure, constant bulk modulus)
/// stops being credible long before the volume reaches zero.
pub const MIN_RESIDUAL_VOLUME_FRACTION: f64 = 0.1;

/// Parameters of one HIS unit (two cylinders, two cross-connected lines, two
/// accumulators). SI units, as the names say. Defaults are the reference table
/// (`his-model.md`). Loaded from a TOML file's `[his]` table; unknown keys are
/// rejected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HisParams {
    /// Piston annulus area A, the same for all four chamber faces (m^2).
    pub piston_area_m2: f64,
    /// Volume of each chamber with the piston centred (m^3).
    pub chamber_volume_m3: f64,
    /// Oil bulk modulus beta (Pa).
    pub bulk_modulus_pa: f64,
    /// Internal (cross-piston) leakage coefficient c_i (m^3/(s Pa)); zero allowed.
    pub internal_leakage_m3_per_s_pa: f64,
    /// External leakage coefficient c_e (m^3/(s Pa)); zero allowed.
    pub external_leakage_m3_per_s_pa: f64,
    /// Mean static (absolute) pressure p_m, the equilibrium of every volume (Pa).
    pub mean_pressure_pa: f64,
    /// Gas precharge pressure pG0 (Pa); the accumulator holds no oil at this pressure.
    pub gas_precharge_pa: f64,
    /// Gas volume at precharge V_G0, i.e. the accumulator's gas capacity (m^3).
    pub gas_volume_m3: f64,
    /// Polytropic index gamma of the gas (1 isothermal, 1.4 adiabatic nitrogen).
    pub polytropic_index: f64,
    /// Discharge coefficient c_D of the accumulator orifice.
    pub discharge_coefficient: f64,
    /// Accumulator orifice area A_orif (m^2).
    pub orifice_area_m2: f64,
    /// Pressure below which the orifice's square-root law is smoothed, dp_t (Pa).
    pub orifice_transition_pa: f64,
    /// Linear throttling-valve resistance R_V of each line (Pa s/m^3).
    pub valve_resistance_pa_s_per_m3: f64,
    /// Oil density rho (kg/m^3).
    pub oil_density_kg_m3: f64,
    /// Oil kinematic viscosity nu (m^2/s).
    pub oil_kinematic_viscosity_m2_s: f64,
    /// Length of each cross-connecting line (m).
    pub pipe_length_m: f64,
    /// Inner diameter of each cross-connecting line (m).
    pub pipe_diameter_m: f64,
}

impl Default for HisParams {
    fn default() -> Self {
        HisParams {
            piston_area_m2: 4.32e-3,
            chamber_volume_m3: 2.7e-4,
            bulk_modulus_pa: 1.5e9,
            internal_leakage_m3_per_s_pa: 1e-13,
            external_leakage_m3_per_s_pa: 0.0,
            mean_pressure_pa: 6.5e6,
            gas_precharge_pa: 4.0e6,
            gas_volume_m3: 5.0e-4,
            polytropic_index: 1.4,
            discharge_coefficient: 0.7,
            orifice_area_m2: 2.83e-5,
            orifice_transition_pa: 1.0e3,
            valve_resistance_pa_s_per_m3: 7.0e8,
            oil_density_kg_m3: 870.0,
            oil_kinematic_viscosity_m2_s: 4.6e-5,
            pipe_length_m: 2.0,
            pipe_diameter_m: 0.012,
        }
    }
}

/// Why a parameter set was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamsError {
    /// A key has a value that cannot work.
    #[error("his.{key} = {value:e}: {reason}")]
    Invalid {
        /// The `[his]` key at fault.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused, with the allowed range where there is one.
        reason: String,
    },
    /// The text is not TOML, or the `[his]` table has an unknown key or a wrong type.
    #[error("{0}")]
    Toml(String),
    /// The file has no `[his]` table.
    #[error("no [his] table in the file (expected keys such as piston_area_m2)")]
    MissingTable,
}

fn invalid(key: &'static str, value: f64, reason: impl Into<String>) -> ParamsError {
    ParamsError::Invalid {
        key,
        value,
        reason: reason.into(),
    }
}

impl HisParams {
    /// Every key with its value, in the order of the TOML table.
    pub fn entries(&self) -> [(&'static str, f64); 17] {
        [
            ("piston_area_m2", self.piston_area_m2),
            ("chamber_volume_m3", self.chamber_volume_m3),
            ("bulk_modulus_pa", self.bulk_modulus_pa),
            (
                "internal_leakage_m3_per_s_pa",
                self.internal_leakage_m3_per_s_pa,
            ),
            (
                "external_leakage_m3_per_s_pa",
                self.external_leakage_m3_per_s_pa,
            ),
            ("mean_pressure_pa", self.mean_pressure_pa),
            ("gas_precharge_pa", self.gas_precharge_pa),
            ("gas_volume_m3", self.gas_volume_m3),
            ("polytropic_index", self.polytropic_index),
            ("discharge_coefficient", self.discharge_coefficient),
            ("orifice_area_m2", self.orifice_area_m2),
            ("orifice_transition_pa", self.orifice_transition_pa),
            (
                "valve_resistance_pa_s_per_m3",
                self.valve_resistance_pa_s_per_m3,
            ),
            ("oil_density_kg_m3", self.oil_density_kg_m3),
            (
                "oil_kinematic_viscosity_m2_s",
                self.oil_kinematic_viscosity_m2_s,
            ),
            ("pipe_length_m", self.pipe_length_m),
            ("pipe_diameter_m", self.pipe_diameter_m),
        ]
    }

    /// Parses the `[his]` table of a TOML document (other tables are ignored, so a
    /// whole rig config can be passed) and validates it. Missing keys take their
    /// defaults.
    pub fn from_toml_str(text: &str) -> Result<HisParams, ParamsError> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ParamsError::Toml(e.to_string()))?;
        let table = doc.get("his").ok_or(ParamsError::MissingTable)?.clone();
        let params: HisParams = table
            .try_into()
            .map_err(|e: toml::de::Error| ParamsError::Toml(format!("in [his]: {e}")))?;
        params.validate()?;
        Ok(params)
    }

    /// The parameters as a `[his]` TOML table, e.g. to record what a run used.
    pub fn to_toml_string(&self) -> String {
        #[derive(Serialize)]
        struct File<'a> {
            his: &'a HisParams,
        }
        // Serialising plain finite floats into TOML cannot fail.
        toml::to_string(&File { his: self }).unwrap_or_default()
    }

    /// Checks every key on its own and the combinations that cannot work. The error
    /// names the key, its value, and why.
    pub fn validate(&self) -> Result<(), ParamsError> {
        for (key, value) in self.entries() {
            if !value.is_finite() {
                return Err(invalid(key, value, "must be a finite number"));
            }
            let zero_allowed = key.ends_with("leakage_m3_per_s_pa");
            if zero_allowed && value < 0.0 {
                return Err(invalid(key, value, "must be zero or positive"));
            }
            if !zero_allowed && value <= 0.0 {
                return Err(invalid(key, value, "must be positive"));
            }
        }
        if self.discharge_coefficient > 1.0 {
            return Err(invalid(
                "discharge_coefficient",
                self.discharge_coefficient,
                "must be in (0, 1]",
            ));
        }
        if !(1.0..=2.0).contains(&self.polytropic_index) {
            return Err(invalid(
                "polytropic_index",
                self.polytropic_index,
                "must be in [1.0, 2.0] (1 isothermal, 1.4 adiabatic nitrogen)",
            ));
        }
        if self.mean_pressure_pa <= 10.0 * VAPOUR_PRESSURE_PA {
            return Err(invalid(
                "mean_pressure_pa",
                self.mean_pressure_pa,
                format!(
                    "must exceed {:e} Pa (ten times the vapour pressure); pressures are absolute",
                    10.0 * VAPOUR_PRESSURE_PA
                ),
            ));
        }
        if self.gas_precharge_pa >= self.mean_pressure_pa {
            return Err(invalid(
                "gas_precharge_pa",
                self.gas_precharge_pa,
                format!(
                    "must be below mean_pressure_pa = {:e} Pa, or the accumulators hold no oil at rest",
                    self.mean_pressure_pa
                ),
            ));
        }
        if self.orifice_transition_pa > 0.01 * self.mean_pressure_pa {
            return Err(invalid(
                "orifice_transition_pa",
                self.orifice_transition_pa,
                format!(
                    "must be at most 1 % of mean_pressure_pa ({:e} Pa): it only smooths the \
                     square-root law near zero flow",
                    0.01 * self.mean_pressure_pa
                ),
            ));
        }
        let residual = self.chamber_volume_m3 - self.piston_area_m2 * DESIGN_STROKE_M;
        if residual < MIN_RESIDUAL_VOLUME_FRACTION * self.chamber_volume_m3 {
            return Err(invalid(
                "chamber_volume_m3",
                self.chamber_volume_m3,
                format!(
                    "a +-{} mm stroke would nearly empty a chamber: needs at least {:e} m^3 \
                     with piston_area_m2 = {:e}",
                    DESIGN_STROKE_M * 1e3,
                    self.piston_area_m2 * DESIGN_STROKE_M / (1.0 - MIN_RESIDUAL_VOLUME_FRACTION),
                    self.piston_area_m2
                ),
            ));
        }
        Ok(())
    }

    /// Hagen-Poiseuille loss coefficient of one line, K = 128 mu L / (pi d^4) (Pa s/m^3).
    pub fn pipe_loss_coefficient(&self) -> f64 {
        let mu = self.oil_density_kg_m3 * self.oil_kinematic_viscosity_m2_s;
        128.0 * mu * self.pipe_length_m / (std::f64::consts::PI * self.pipe_diameter_m.powi(4))
    }

    /// Total resistance of one line, R = R_V + K (the corrected form, see the reference).
    pub fn line_resistance(&self) -> f64 {
        self.valve_resistance_pa_s_per_m3 + self.pipe_loss_coefficient()
    }

    /// Gas volume of one accumulator at the mean pressure (m^3).
    pub fn gas_volume_at_mean_m3(&self) -> f64 {
        self.gas_volume_m3
            * (self.gas_precharge_pa / self.mean_pressure_pa).powf(1.0 / self.polytropic_index)
    }

    /// Stroke from centre (m) at which a chamber would be empty: V0 / A.
    pub fn chamber_stroke_capacity_m(&self) -> f64 {
        self.chamber_volume_m3 / self.piston_area_m2
    }

    /// Quasi-static roll stroke (m) at which the expanding side's accumulator runs
    /// out of oil (its gas reaches the precharge volume): (V_G0 - V_Gm) / (2 A).
    pub fn roll_stroke_capacity_m(&self) -> f64 {
        (self.gas_volume_m3 - self.gas_volume_at_mean_m3()) / (2.0 * self.piston_area_m2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        HisParams::default().validate().unwrap();
    }

    #[test]
    fn toml_round_trip_keeps_every_value() {
        let p = HisParams {
            bulk_modulus_pa: 1.2e9,
            ..HisParams::default()
        };
        let back = HisParams::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(p, back);
    }

    #[test]
    fn missing_keys_take_defaults_and_other_tables_are_ignored() {
        let p =
            HisParams::from_toml_str("[rig]\nname = 'x'\n[his]\npipe_length_m = 3.0\n").unwrap();
        assert_eq!(p.pipe_length_m, 3.0);
        assert_eq!(p.piston_area_m2, HisParams::default().piston_area_m2);
    }

    #[test]
    fn unknown_key_is_named() {
        let e = HisParams::from_toml_str("[his]\npiston_area = 1.0\n").unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("piston_area"), "{msg}");
        assert!(matches!(e, ParamsError::Toml(_)));
    }

    #[test]
    fn missing_table_is_reported() {
        assert_eq!(
            HisParams::from_toml_str("[rig]\n").unwrap_err(),
            ParamsError::MissingTable
        );
    }

    #[test]
    fn wrong_type_is_reported_with_the_key() {
        let msg = HisParams::from_toml_str("[his]\nbulk_modulus_pa = 'soft'\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("bulk_modulus_pa"), "{msg}");
    }

    fn key_of(e: ParamsError) -> &'static str {
        match e {
            ParamsError::Invalid { key, .. } => key,
            other => panic!("expected Invalid, got {other:?}"),
        }
    }

    #[test]
    fn every_key_rejects_nan_infinity_and_negative() {
        for (i, (key, _)) in HisParams::default().entries().iter().enumerate() {
            for bad in [f64::NAN, f64::INFINITY, -1.0] {
                let mut p = HisParams::default();
                set_entry(&mut p, i, bad);
                let e = p.validate().unwrap_err();
                assert_eq!(key_of(e), *key, "value {bad}");
            }
        }
    }

    #[test]
    fn zero_is_refused_except_for_leakage() {
        for (i, (key, _)) in HisParams::default().entries().iter().enumerate() {
            let mut p = HisParams::default();
            set_entry(&mut p, i, 0.0);
            let r = p.validate();
            if key.ends_with("leakage_m3_per_s_pa") {
                assert!(r.is_ok(), "{key}: {r:?}");
            } else {
                assert_eq!(key_of(r.unwrap_err()), *key);
            }
        }
    }

    #[test]
    fn impossible_combinations_are_named() {
        let d = HisParams::default();
        let cases = [
            (
                HisParams {
                    gas_precharge_pa: 7.0e6,
                    ..d
                },
                "gas_precharge_pa",
            ),
            (
                HisParams {
                    chamber_volume_m3: 5.0e-5,
                    ..d
                },
                "chamber_volume_m3",
            ),
            (
                HisParams {
                    discharge_coefficient: 1.2,
                    ..d
                },
                "discharge_coefficient",
            ),
            (
                HisParams {
                    polytropic_index: 0.8,
                    ..d
                },
                "polytropic_index",
            ),
            (
                HisParams {
                    orifice_transition_pa: 1.0e6,
                    ..d
                },
                "orifice_transition_pa",
            ),
            (
                HisParams {
                    mean_pressure_pa: 1.0e4,
                    gas_precharge_pa: 5.0e3,
                    ..d
                },
                "mean_pressure_pa",
            ),
        ];
        for (p, key) in cases {
            let e = p.validate().unwrap_err();
            let msg = e.to_string();
            assert!(msg.starts_with(&format!("his.{key} = ")), "{msg}");
            assert_eq!(key_of(e), key);
        }
    }

    #[test]
    fn derived_quantities_follow_the_reference() {
        let p = HisParams::default();
        // K = 128 * (870 * 4.6e-5) * 2 / (pi * 0.012^4)
        let k = 128.0 * 0.04002 * 2.0 / (std::f64::consts::PI * 2.0736e-8);
        assert!((p.pipe_loss_coefficient() / k - 1.0).abs() < 1e-9);
        assert!(p.line_resistance() > p.valve_resistance_pa_s_per_m3);
        // Gas at mean pressure: isentropic compression from precharge.
        let vgm = p.gas_volume_at_mean_m3();
        assert!(
            (p.mean_pressure_pa * vgm.powf(1.4) / (4.0e6 * 5.0e-4f64.powf(1.4)) - 1.0).abs()
                < 1e-12
        );
        assert!(p.roll_stroke_capacity_m() > DESIGN_STROKE_M);
    }

    fn set_entry(p: &mut HisParams, index: usize, value: f64) {
        let fields: [&mut f64; 17] = [
            &mut p.piston_area_m2,
            &mut p.chamber_volume_m3,
            &mut p.bulk_modulus_pa,
            &mut p.internal_leakage_m3_per_s_pa,
            &mut p.external_leakage_m3_per_s_pa,
            &mut p.mean_pressure_pa,
            &mut p.gas_precharge_pa,
            &mut p.gas_volume_m3,
            &mut p.polytropic_index,
            &mut p.discharge_coefficient,
            &mut p.orifice_area_m2,
            &mut p.orifice_transition_pa,
            &mut p.valve_resistance_pa_s_per_m3,
            &mut p.oil_density_kg_m3,
            &mut p.oil_kinematic_viscosity_m2_s,
            &mut p.pipe_length_m,
            &mut p.pipe_diameter_m,
        ];
        *fields.into_iter().nth(index).unwrap() = value;
    }
}
