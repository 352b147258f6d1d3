//! Aerodynamic loads on the car body at its centre of mass, with constant
//! coefficients (source study eqs 26-28).
//!
//! F_y = 1/2 Cy rho h l v_r^2, F_z = 1/2 Cz rho w l v_r^2, M_x = 1/2 Cm rho w l^2 v_r^2.
//! Two readings of v_r^2 (reference, section 3):
//! - [`LoadForm::CrosswindSpeed`] (default): v_r^2 = w^2. Real coefficients depend
//!   on the yaw angle beta = atan(w / v) and vanish at beta = 0; constant ones
//!   only make sense with the crosswind speed, which reproduces the study's
//!   roll-angle ratios between configurations.
//! - [`LoadForm::Literal`]: v_r^2 = v^2 + w^2, as the equations are printed. With
//!   no wind at all it gives about 180 kN of side force at 350 km/h and
//!   overturns the car; kept to compare with the study as written.
//!
//! The two agree when the train stands still.

use serde::{Deserialize, Serialize};

use super::WindError;

/// Which relative wind speed the constant coefficients are applied to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoadForm {
    /// v_r = w, the crosswind speed (default).
    #[default]
    CrosswindSpeed,
    /// v_r^2 = v^2 + w^2, the study's equations taken literally.
    Literal,
}

impl LoadForm {
    /// Name as in TOML and reports.
    pub fn name(self) -> &'static str {
        match self {
            LoadForm::CrosswindSpeed => "crosswind_speed",
            LoadForm::Literal => "literal",
        }
    }
}

/// Coefficients, reference dimensions and the load form: the `[aero]` TOML
/// table. Defaults are the reference's (car 25 m long, 3.89 m high, 3.26 m wide).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AeroParams {
    /// Side force coefficient Cy (0.32).
    pub side_force_coefficient: f64,
    /// Lift coefficient Cz (0.22).
    pub lift_coefficient: f64,
    /// Roll moment coefficient Cm (0.03).
    pub roll_moment_coefficient: f64,
    /// Pitch moment coefficient, same form as the roll moment. The reference gives
    /// none: 0 by default (L).
    pub pitch_moment_coefficient: f64,
    /// Yaw moment coefficient, same form as the roll moment. The reference gives
    /// none: 0 by default (L).
    pub yaw_moment_coefficient: f64,
    /// Air density rho (kg/m^3).
    pub air_density_kg_m3: f64,
    /// Reference height h of the side area h l (m).
    pub reference_height_m: f64,
    /// Reference width w of the plan area w l (m).
    pub reference_width_m: f64,
    /// Reference length l (m).
    pub reference_length_m: f64,
    /// Which relative wind speed the coefficients apply to.
    pub load_form: LoadForm,
}

impl Default for AeroParams {
    fn default() -> Self {
        AeroParams {
            side_force_coefficient: 0.32,
            lift_coefficient: 0.22,
            roll_moment_coefficient: 0.03,
            pitch_moment_coefficient: 0.0,
            yaw_moment_coefficient: 0.0,
            air_density_kg_m3: 1.225,
            reference_height_m: 3.89,
            reference_width_m: 3.26,
            reference_length_m: 25.0,
            load_form: LoadForm::CrosswindSpeed,
        }
    }
}

/// Loads on the car body at its centre of mass, for wind blowing towards +y.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AeroLoads {
    /// The v_r^2 the coefficients were applied to (m^2/s^2).
    pub relative_wind_sq_m2_s2: f64,
    /// Side force, in the direction the wind blows (N).
    pub side_force_n: f64,
    /// Lift force, upwards whichever way the wind blows (N).
    pub lift_force_n: f64,
    /// Roll moment (N m), in the same sense as the side force acting above the
    /// centre of mass (F_y h): it rolls the car to leeward. Apply it with the sign
    /// the vehicle model gives F_y h.
    pub roll_moment_nm: f64,
    /// Pitch moment (N m), nose up positive.
    pub pitch_moment_nm: f64,
    /// Yaw moment (N m), in the same sense as the side force acting ahead of the
    /// centre of mass.
    pub yaw_moment_nm: f64,
}

impl AeroParams {
    /// Checks that coefficients are finite and dimensions and density positive.
    pub fn validate(&self) -> Result<(), WindError> {
        for (field, v) in [
            ("side_force_coefficient", self.side_force_coefficient),
            ("lift_coefficient", self.lift_coefficient),
            ("roll_moment_coefficient", self.roll_moment_coefficient),
            ("pitch_moment_coefficient", self.pitch_moment_coefficient),
            ("yaw_moment_coefficient", self.yaw_moment_coefficient),
        ] {
            if !v.is_finite() {
                return Err(WindError::invalid(field, v, "must be a finite number"));
            }
        }
        for (field, v) in [
            ("air_density_kg_m3", self.air_density_kg_m3),
            ("reference_height_m", self.reference_height_m),
            ("reference_width_m", self.reference_width_m),
            ("reference_length_m", self.reference_length_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(WindError::invalid(
                    field,
                    v,
                    "must be a positive finite number",
                ));
            }
        }
        Ok(())
    }

    /// v_r^2 for a crosswind `wind_mps` and a train at `train_speed_mps`.
    pub fn relative_wind_sq(&self, wind_mps: f64, train_speed_mps: f64) -> f64 {
        match self.load_form {
            LoadForm::CrosswindSpeed => wind_mps * wind_mps,
            LoadForm::Literal => train_speed_mps * train_speed_mps + wind_mps * wind_mps,
        }
    }

    /// The loads for a crosswind `wind_mps` (towards +y when positive) on a train
    /// at `train_speed_mps`. Forces and moments that depend on the wind's side
    /// change sign with it (with no wind, the literal form's side force points to
    /// +y).
    pub fn loads(&self, wind_mps: f64, train_speed_mps: f64) -> AeroLoads {
        let v2 = self.relative_wind_sq(wind_mps, train_speed_mps);
        let q = 0.5 * self.air_density_kg_m3 * v2;
        let side = wind_mps.signum();
        let (h, w, l) = (
            self.reference_height_m,
            self.reference_width_m,
            self.reference_length_m,
        );
        AeroLoads {
            relative_wind_sq_m2_s2: v2,
            side_force_n: side * q * self.side_force_coefficient * h * l,
            lift_force_n: q * self.lift_coefficient * w * l,
            roll_moment_nm: side * q * self.roll_moment_coefficient * w * l * l,
            pitch_moment_nm: q * self.pitch_moment_coefficient * w * l * l,
            yaw_moment_nm: side * q * self.yaw_moment_coefficient * w * l * l,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const V_MPS: f64 = 350.0 / 3.6;

    #[test]
    fn loads_at_50_mps_are_the_hand_calculation() {
        let l = AeroParams::default().loads(50.0, V_MPS);
        // 0.5 * 1.225 * 2500 = 1531.25 Pa dynamic pressure.
        assert!((l.side_force_n - 1531.25 * 0.32 * 3.89 * 25.0).abs() < 1e-6);
        assert!((l.side_force_n - 47_652.5).abs() < 1.0);
        assert!((l.lift_force_n - 27_455.3).abs() < 1.0);
        assert!((l.roll_moment_nm - 93_597.7).abs() < 1.0);
        assert_eq!(l.pitch_moment_nm, 0.0);
        assert_eq!(l.yaw_moment_nm, 0.0);
    }

    #[test]
    fn literal_form_without_wind_gives_the_references_180_kn() {
        let p = AeroParams {
            load_form: LoadForm::Literal,
            ..AeroParams::default()
        };
        let l = p.loads(0.0, V_MPS);
        assert!(
            (l.side_force_n / 180e3 - 1.0).abs() < 0.01,
            "{}",
            l.side_force_n
        );
        assert_eq!(
            AeroParams::default().loads(0.0, V_MPS),
            AeroLoads::default()
        );
    }

    #[test]
    fn loads_scale_with_the_square_of_the_relative_wind() {
        let cw = AeroParams::default();
        let lit = AeroParams {
            load_form: LoadForm::Literal,
            ..cw
        };
        let (a, b) = (cw.loads(20.0, V_MPS), cw.loads(40.0, V_MPS));
        for (x, y) in [
            (a.side_force_n, b.side_force_n),
            (a.lift_force_n, b.lift_force_n),
            (a.roll_moment_nm, b.roll_moment_nm),
        ] {
            assert!((y / x - 4.0).abs() < 1e-12);
        }
        let (a, b) = (lit.loads(20.0, V_MPS), lit.loads(40.0, V_MPS));
        let want = (V_MPS * V_MPS + 1600.0) / (V_MPS * V_MPS + 400.0);
        assert!((b.side_force_n / a.side_force_n - want).abs() < 1e-12);
    }

    #[test]
    fn the_two_forms_agree_for_a_standing_train() {
        let cw = AeroParams {
            pitch_moment_coefficient: 0.01,
            yaw_moment_coefficient: 0.02,
            ..AeroParams::default()
        };
        let lit = AeroParams {
            load_form: LoadForm::Literal,
            ..cw
        };
        for w in [-30.0, 0.5, 50.0] {
            assert_eq!(cw.loads(w, 0.0), lit.loads(w, 0.0));
        }
        // Only the crosswind speed matters for the default form.
        assert_eq!(cw.loads(30.0, 0.0), cw.loads(30.0, V_MPS));
    }

    #[test]
    fn wind_from_the_other_side_mirrors_the_loads() {
        let p = AeroParams {
            yaw_moment_coefficient: 0.02,
            pitch_moment_coefficient: 0.01,
            ..AeroParams::default()
        };
        let (a, b) = (p.loads(30.0, V_MPS), p.loads(-30.0, V_MPS));
        assert_eq!(a.side_force_n, -b.side_force_n);
        assert_eq!(a.roll_moment_nm, -b.roll_moment_nm);
        assert_eq!(a.yaw_moment_nm, -b.yaw_moment_nm);
        assert_eq!(a.lift_force_n, b.lift_force_n);
        assert_eq!(a.pitch_moment_nm, b.pitch_moment_nm);
        assert!(a.side_force_n > 0.0 && a.lift_force_n > 0.0 && a.roll_moment_nm > 0.0);
    }

    #[test]
    fn bad_parameters_name_the_key() {
        let p = AeroParams {
            air_density_kg_m3: 0.0,
            ..AeroParams::default()
        };
        match p.validate() {
            Err(WindError::Invalid { field, .. }) => assert_eq!(field, "air_density_kg_m3"),
            other => panic!("{other:?}"),
        }
    }
}
