//! Rail vehicle parameters: the `[vehicle]` TOML table, its defaults and its validation.
//!
//! Every default is either *given* (the study's parameter table in
//! `vehicle-and-scenarios.md`) or *assumed* (the reference's table of proposed
//! defaults, or a plausible value chosen here); each field's doc says which and why.

use serde::{Deserialize, Serialize};

/// Standard gravity (m/s^2).
pub const GRAVITY_M_S2: f64 = 9.81;

/// Parameters of the car, its two bogies and four wheelsets. SI units as the names
/// say; rotations in rad. Loaded from a TOML file's `[vehicle]` table; unknown keys
/// are rejected, missing keys take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    // ---- car body -------------------------------------------------------------
    /// Car body mass (kg). Given.
    pub car_body_mass_kg: f64,
    /// Car body roll inertia Ix about its centre of mass (kg m^2). Given.
    pub car_body_ix_kg_m2: f64,
    /// Car body pitch inertia Iy (kg m^2). Given.
    pub car_body_iy_kg_m2: f64,
    /// Car body yaw inertia Iz (kg m^2). Given.
    pub car_body_iz_kg_m2: f64,
    /// Car body length (m); sets the flexible mode shapes (uniform beam). Given.
    pub car_body_length_m: f64,
    /// Car body height (m). Given; for the record: the dynamics do not use it, and the crosswind loads take their reference height from `[aero]`.
    pub car_body_height_m: f64,
    /// Car body width (m). Given; for the record: the dynamics do not use it, and the crosswind loads take their reference width from `[aero]`.
    pub car_body_width_m: f64,
    /// Height of the car body centre of mass above rail (m). Assumed: the reference
    /// proposes 1.8 and says 1.9-2.0 fits the lateral modes best; 2.0 is taken
    /// (sway +4 %, roll -1 % against Table 1; 1.9 gives +7 % and -3 %).
    pub car_body_com_height_m: f64,
    /// Height of the passenger floor above rail (m), where floor accelerations are
    /// evaluated. Assumed: a typical high-speed car floor, 1.25 m.
    pub floor_height_m: f64,

    // ---- flexible car body modes ---------------------------------------------
    /// Free-free first vertical bending frequency (Hz). Given (Table 1): with the
    /// uniform beam of 1345 kg/m this is EI of about 6.0e9 N m^2.
    pub vertical_bending_hz: f64,
    /// Free-free first torsion frequency (Hz). Given (Table 1): GJ of about 9.3e8.
    pub torsion_hz: f64,
    /// Free-free first lateral bending frequency (Hz). Given (Table 1): lateral EI
    /// of about 8.2e9 N m^2.
    pub lateral_bending_hz: f64,
    /// Modal damping ratio of the flexible modes (-). Assumed: about 2 % (reference).
    pub flexible_damping_ratio: f64,

    // ---- bogies and wheelsets ------------------------------------------------
    /// Bogie frame mass (kg). Given.
    pub bogie_mass_kg: f64,
    /// Bogie roll inertia Ix (kg m^2). Given.
    pub bogie_ix_kg_m2: f64,
    /// Bogie pitch inertia Iy (kg m^2). Given.
    pub bogie_iy_kg_m2: f64,
    /// Bogie yaw inertia Iz (kg m^2). Given.
    pub bogie_iz_kg_m2: f64,
    /// Wheelset mass (kg). Given.
    pub wheelset_mass_kg: f64,
    /// Wheelset roll inertia Ix (kg m^2); enters the wheel-force formula. Given.
    pub wheelset_ix_kg_m2: f64,
    /// Wheelset spin inertia Iy (kg m^2). Given; the gyroscopic yaw-roll coupling it
    /// causes is neglected (wheelset roll is prescribed by the track).
    pub wheelset_iy_kg_m2: f64,
    /// Wheelset yaw inertia Iz (kg m^2). Given.
    pub wheelset_iz_kg_m2: f64,
    /// Wheel rolling radius r0 (m); also the axle height. Given.
    pub wheel_radius_m: f64,
    /// Half the lateral spacing of the wheel-rail contact points b0 (m). Assumed:
    /// about 0.75 m for standard gauge (reference).
    pub contact_semi_spacing_m: f64,

    // ---- geometry ---------------------------------------------------------------
    /// Half the distance between the bogie centres (m). Assumed: the reference says
    /// 8.7-8.9 and that pitch at 1.04 Hz needs about 8.8 m.
    pub bogie_semi_spacing_m: f64,
    /// Half the bogie wheelbase (m). Assumed: 1.25 m (reference).
    pub semi_wheelbase_m: f64,
    /// Lateral semi-spacing of the primary suspension, also the HIS arm (m).
    /// Assumed: 1.0 m (reference).
    pub primary_semi_spacing_m: f64,
    /// Lateral semi-spacing of the air springs (m). Assumed: the reference gives
    /// 1.0-1.23; 1.0 is taken (softer roll, closer to the Table 1 sway modes).
    pub secondary_semi_spacing_m: f64,
    /// Height above rail of the secondary suspension (air springs, lateral damper,
    /// bump stop, yaw dampers) (m). Assumed: 0.85-0.9 (reference); 0.85 is taken.
    pub secondary_height_m: f64,
    /// Height above rail of the bogie centre of mass (m). Assumed: 0.6 (reference).
    pub bogie_com_height_m: f64,
    /// Lateral semi-spacing of the yaw dampers (m). Assumed: 1.2 m, on the frame's
    /// side beams. The hunting frequency is sensitive to it (1.35 m: 3.3 and 3.1 Hz;
    /// 1.2 m: 3.6 and 3.5 Hz against Table 1's 3.57 Hz).
    pub yaw_damper_semi_spacing_m: f64,

    // ---- primary suspension (per axle box, 8 of them) --------------------------
    /// Primary spring vertical stiffness k1z (N/m). Given. Scaled by the train type.
    pub k1z_n_per_m: f64,
    /// Primary coil spring lateral (shear) stiffness (N/m). Given; acts in parallel
    /// with the lateral guidance below.
    pub k1y_coil_n_per_m: f64,
    /// Primary coil spring longitudinal (shear) stiffness (N/m). Given; acts in
    /// parallel with the longitudinal guidance below.
    pub k1x_coil_n_per_m: f64,
    /// Primary lateral guidance stiffness (N/m). Assumed: 6.5 MN/m (reference: the
    /// coil shear alone would let the bogie hunt near 110 km/h).
    pub k1y_guidance_n_per_m: f64,
    /// Primary longitudinal guidance stiffness (N/m). Assumed: 14.7 MN/m (reference).
    pub k1x_guidance_n_per_m: f64,
    /// Primary vertical damper ('std' curve) slope below the knee (N s/m). Assumed:
    /// 10 kN s/m (reference; reproduces the 5.40 Hz bogie bounce).
    pub primary_damper_c1_n_s_per_m: f64,
    /// Primary vertical damper knee velocity (m/s). Assumed: 0.1 m/s (reference).
    pub primary_damper_knee_m_s: f64,
    /// Primary vertical damper slope above the knee (N s/m). Assumed: 3 kN s/m.
    pub primary_damper_c2_n_s_per_m: f64,
    /// Force factor of the 'low' damper curve against 'std' (-). Assumed: 0.5 (-50 %).
    pub primary_damper_low_factor: f64,
    /// Force factor of the 'high' damper curve against 'std' (-). Assumed: 1.5 (+50 %).
    pub primary_damper_high_factor: f64,

    // ---- secondary suspension (per air spring, 4 of them) -------------------------
    /// Air spring vertical stiffness k2z (N/m). Given.
    pub k2z_n_per_m: f64,
    /// Air spring lateral stiffness k2y (N/m). Given.
    pub k2y_n_per_m: f64,
    /// Air spring longitudinal stiffness k2x (N/m). Given.
    pub k2x_n_per_m: f64,
    /// Anti-roll bar stiffness per bogie (N m/rad). Given (4.1e6, units taken as N m/rad).
    pub anti_roll_n_m_per_rad: f64,
    /// Secondary vertical damper per side of each bogie (N s/m). Assumed: 20 kN s/m.
    pub secondary_vertical_damper_n_s_per_m: f64,
    /// Secondary lateral damper (one per bogie) slope below the knee (N s/m).
    /// Assumed: 40 kN s/m (reference).
    pub secondary_lateral_damper_c1_n_s_per_m: f64,
    /// Secondary lateral damper knee velocity (m/s). Assumed: 0.15 m/s (reference).
    pub secondary_lateral_damper_knee_m_s: f64,
    /// Secondary lateral damper slope above the knee (N s/m). Assumed: 6 kN s/m.
    pub secondary_lateral_damper_c2_n_s_per_m: f64,
    /// Yaw damper (2 per bogie) series stiffness (N/m). Assumed: 10 MN/m (reference).
    pub yaw_damper_series_stiffness_n_per_m: f64,
    /// Yaw damper damping below blow-off (N s/m). Assumed: 400 kN s/m (reference).
    pub yaw_damper_n_s_per_m: f64,
    /// Yaw damper blow-off force (N). Assumed: about 10 kN (reference).
    pub yaw_damper_blowoff_n: f64,
    /// Yaw damper damping beyond blow-off (N s/m). Assumed: 5 % of the slope below
    /// it, the usual shape of a relief-valve characteristic.
    pub yaw_damper_blowoff_slope_n_s_per_m: f64,
    /// Lateral bump stop free gap (m). Assumed: 20 mm (reference).
    pub bump_stop_gap_m: f64,
    /// Deflection (from centre) at which the bump stop force is the reference
    /// force below (m). Assumed: 45 mm (reference).
    pub bump_stop_reference_deflection_m: f64,
    /// Bump stop force at the reference deflection (N); it grows with the square of
    /// the penetration beyond the gap. Assumed: 30 kN (reference).
    pub bump_stop_reference_force_n: f64,

    // ---- wheel-rail contact ---------------------------------------------------------
    /// Equivalent conicity lambda (-). Assumed: 0.10 (reference: 0.07-0.10 is
    /// consistent with 3.57 Hz hunting).
    pub conicity: f64,
    /// Kalker longitudinal creep coefficient f11 at the reference wheel load (N).
    /// Assumed: 10.0 MN at Q0 = 57.2 kN (reference).
    pub kalker_f11_n: f64,
    /// Kalker lateral creep coefficient f22 at the reference wheel load (N).
    /// Assumed: 9.1 MN (reference).
    pub kalker_f22_n: f64,
    /// Kalker lateral/spin creep coefficient f23 at the reference wheel load (N m).
    /// Assumed: 21 kN m (reference).
    pub kalker_f23_n_m: f64,
    /// Wheel load at which the Kalker coefficients above hold (N). The model scales
    /// them with (Q0/Q_ref)^(2/3), Q0 the static wheel load from the masses. Assumed:
    /// 57.2 kN (reference).
    pub kalker_reference_load_n: f64,

    // ---- operation ----------------------------------------------------------------
    /// Running speed (km/h). Given: 350 km/h.
    pub speed_km_h: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        VehicleParams {
            car_body_mass_kg: 33630.0,
            car_body_ix_kg_m2: 8.6e4,
            car_body_iy_kg_m2: 1.9e6,
            car_body_iz_kg_m2: 1.9e6,
            car_body_length_m: 25.0,
            car_body_height_m: 3.89,
            car_body_width_m: 3.26,
            car_body_com_height_m: 2.0,
            floor_height_m: 1.25,
            vertical_bending_hz: 12.07,
            torsion_hz: 10.40,
            lateral_bending_hz: 14.06,
            flexible_damping_ratio: 0.02,
            bogie_mass_kg: 3500.0,
            bogie_ix_kg_m2: 2.0e3,
            bogie_iy_kg_m2: 2.0e3,
            bogie_iz_kg_m2: 3.6e3,
            wheelset_mass_kg: 1500.0,
            wheelset_ix_kg_m2: 1.0e3,
            wheelset_iy_kg_m2: 0.1e3,
            wheelset_iz_kg_m2: 1.0e3,
            wheel_radius_m: 0.46,
            contact_semi_spacing_m: 0.75,
            bogie_semi_spacing_m: 8.8,
            semi_wheelbase_m: 1.25,
            primary_semi_spacing_m: 1.0,
            secondary_semi_spacing_m: 1.0,
            secondary_height_m: 0.85,
            bogie_com_height_m: 0.6,
            yaw_damper_semi_spacing_m: 1.2,
            k1z_n_per_m: 1.0e6,
            k1y_coil_n_per_m: 0.3e6,
            k1x_coil_n_per_m: 0.3e6,
            k1y_guidance_n_per_m: 6.5e6,
            k1x_guidance_n_per_m: 14.7e6,
            primary_damper_c1_n_s_per_m: 10.0e3,
            primary_damper_knee_m_s: 0.1,
            primary_damper_c2_n_s_per_m: 3.0e3,
            primary_damper_low_factor: 0.5,
            primary_damper_high_factor: 1.5,
            k2z_n_per_m: 0.3e6,
            k2y_n_per_m: 0.3e6,
            k2x_n_per_m: 0.3e6,
            anti_roll_n_m_per_rad: 4.1e6,
            secondary_vertical_damper_n_s_per_m: 20.0e3,
            secondary_lateral_damper_c1_n_s_per_m: 40.0e3,
            secondary_lateral_damper_knee_m_s: 0.15,
            secondary_lateral_damper_c2_n_s_per_m: 6.0e3,
            yaw_damper_series_stiffness_n_per_m: 10.0e6,
            yaw_damper_n_s_per_m: 400.0e3,
            yaw_damper_blowoff_n: 10.0e3,
            yaw_damper_blowoff_slope_n_s_per_m: 20.0e3,
            bump_stop_gap_m: 0.020,
            bump_stop_reference_deflection_m: 0.045,
            bump_stop_reference_force_n: 30.0e3,
            conicity: 0.10,
            kalker_f11_n: 10.0e6,
            kalker_f22_n: 9.1e6,
            kalker_f23_n_m: 21.0e3,
            kalker_reference_load_n: 57.2e3,
            speed_km_h: 350.0,
        }
    }
}

/// Why a vehicle parameter set was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleParamsError {
    /// A key has a value that cannot work.
    #[error("vehicle.{key} = {value:e}: {reason}")]
    Invalid {
        /// The `[vehicle]` key at fault.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused, with the allowed range.
        reason: String,
    },
    /// The text is not TOML, or the `[vehicle]` table has an unknown key or a wrong type.
    #[error("{0}")]
    Toml(String),
    /// The file has no `[vehicle]` table.
    #[error("no [vehicle] table in the file (expected keys such as car_body_mass_kg)")]
    MissingTable,
}

fn invalid(key: &'static str, value: f64, reason: impl Into<String>) -> VehicleParamsError {
    VehicleParamsError::Invalid {
        key,
        value,
        reason: reason.into(),
    }
}

/// Plausible ranges per key: (key, value, min, max). Keys outside them are refused
/// because the model's assumptions (small angles, the car's proportions) would no
/// longer hold, not because the physics forbids them.
macro_rules! ranges {
    ($p:expr; $($key:ident: $lo:expr, $hi:expr;)*) => {
        [$((stringify!($key), $p.$key, $lo, $hi)),*]
    };
}

impl VehicleParams {
    /// Every key with its value and allowed (inclusive) range, in table order.
    pub fn entries(&self) -> Vec<(&'static str, f64, f64, f64)> {
        ranges!(self;
            car_body_mass_kg: 1e3, 1e5;
            car_body_ix_kg_m2: 1e3, 1e6;
            car_body_iy_kg_m2: 1e4, 1e8;
            car_body_iz_kg_m2: 1e4, 1e8;
            car_body_length_m: 5.0, 40.0;
            car_body_height_m: 1.0, 6.0;
            car_body_width_m: 1.0, 5.0;
            car_body_com_height_m: 0.5, 4.0;
            floor_height_m: 0.2, 4.0;
            vertical_bending_hz: 2.0, 100.0;
            torsion_hz: 2.0, 100.0;
            lateral_bending_hz: 2.0, 100.0;
            flexible_damping_ratio: 0.0, 0.5;
            bogie_mass_kg: 100.0, 2e4;
            bogie_ix_kg_m2: 10.0, 1e5;
            bogie_iy_kg_m2: 10.0, 1e5;
            bogie_iz_kg_m2: 10.0, 1e5;
            wheelset_mass_kg: 100.0, 1e4;
            wheelset_ix_kg_m2: 10.0, 1e4;
            wheelset_iy_kg_m2: 1.0, 1e4;
            wheelset_iz_kg_m2: 10.0, 1e4;
            wheel_radius_m: 0.2, 0.7;
            contact_semi_spacing_m: 0.3, 1.0;
            bogie_semi_spacing_m: 1.0, 20.0;
            semi_wheelbase_m: 0.5, 3.0;
            primary_semi_spacing_m: 0.3, 1.5;
            secondary_semi_spacing_m: 0.3, 1.6;
            secondary_height_m: 0.3, 2.0;
            bogie_com_height_m: 0.2, 1.5;
            yaw_damper_semi_spacing_m: 0.3, 1.6;
            k1z_n_per_m: 1e4, 1e8;
            k1y_coil_n_per_m: 0.0, 1e8;
            k1x_coil_n_per_m: 0.0, 1e8;
            k1y_guidance_n_per_m: 0.0, 1e8;
            k1x_guidance_n_per_m: 0.0, 1e8;
            primary_damper_c1_n_s_per_m: 0.0, 1e6;
            primary_damper_knee_m_s: 1e-3, 10.0;
            primary_damper_c2_n_s_per_m: 0.0, 1e6;
            primary_damper_low_factor: 0.0, 10.0;
            primary_damper_high_factor: 0.0, 10.0;
            k2z_n_per_m: 1e4, 1e8;
            k2y_n_per_m: 1e3, 1e8;
            k2x_n_per_m: 1e3, 1e8;
            anti_roll_n_m_per_rad: 0.0, 1e9;
            secondary_vertical_damper_n_s_per_m: 0.0, 1e6;
            secondary_lateral_damper_c1_n_s_per_m: 0.0, 1e6;
            secondary_lateral_damper_knee_m_s: 1e-3, 10.0;
            secondary_lateral_damper_c2_n_s_per_m: 0.0, 1e6;
            yaw_damper_series_stiffness_n_per_m: 1e4, 1e9;
            yaw_damper_n_s_per_m: 1.0, 1e7;
            yaw_damper_blowoff_n: 1.0, 1e6;
            yaw_damper_blowoff_slope_n_s_per_m: 1.0, 1e7;
            bump_stop_gap_m: 0.0, 0.2;
            bump_stop_reference_deflection_m: 0.0, 0.3;
            bump_stop_reference_force_n: 1.0, 1e7;
            conicity: 0.0, 0.6;
            kalker_f11_n: 1e5, 1e9;
            kalker_f22_n: 1e5, 1e9;
            kalker_f23_n_m: 0.0, 1e8;
            kalker_reference_load_n: 1e3, 1e6;
            speed_km_h: 1.0, 600.0;
        )
        .to_vec()
    }

    /// Parses the `[vehicle]` table of a TOML document (other tables are ignored,
    /// so a whole rig config can be passed) and validates it.
    pub fn from_toml_str(text: &str) -> Result<VehicleParams, VehicleParamsError> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| VehicleParamsError::Toml(e.to_string()))?;
        let table = doc
            .get("vehicle")
            .ok_or(VehicleParamsError::MissingTable)?
            .clone();
        let params: VehicleParams = table
            .try_into()
            .map_err(|e: toml::de::Error| VehicleParamsError::Toml(format!("in [vehicle]: {e}")))?;
        params.validate()?;
        Ok(params)
    }

    /// The parameters as a `[vehicle]` TOML table, e.g. to record what a run used.
    pub fn to_toml_string(&self) -> String {
        #[derive(Serialize)]
        struct File<'a> {
            vehicle: &'a VehicleParams,
        }
        // Serialising plain finite floats into TOML cannot fail.
        toml::to_string(&File { vehicle: self }).unwrap_or_default()
    }

    /// Checks every key against its range and the combinations that cannot work.
    /// The error names the key, its value and the allowed range or the reason.
    pub fn validate(&self) -> Result<(), VehicleParamsError> {
        for (key, value, lo, hi) in self.entries() {
            if !value.is_finite() {
                return Err(invalid(key, value, "must be a finite number"));
            }
            if value < lo || value > hi {
                return Err(invalid(key, value, format!("must be in [{lo:e}, {hi:e}]")));
            }
        }
        let half_length = 0.5 * self.car_body_length_m;
        if self.bogie_semi_spacing_m + self.semi_wheelbase_m >= half_length {
            return Err(invalid(
                "bogie_semi_spacing_m",
                self.bogie_semi_spacing_m,
                format!(
                    "the outer wheelsets (at bogie_semi_spacing_m + semi_wheelbase_m) must lie \
                     within the car body, half length {half_length} m"
                ),
            ));
        }
        if self.secondary_height_m <= self.bogie_com_height_m {
            return Err(invalid(
                "secondary_height_m",
                self.secondary_height_m,
                format!(
                    "must be above bogie_com_height_m = {} m (the air springs sit on the frame)",
                    self.bogie_com_height_m
                ),
            ));
        }
        if self.car_body_com_height_m <= self.secondary_height_m {
            return Err(invalid(
                "car_body_com_height_m",
                self.car_body_com_height_m,
                format!(
                    "must be above secondary_height_m = {} m",
                    self.secondary_height_m
                ),
            ));
        }
        if self.bump_stop_reference_deflection_m <= self.bump_stop_gap_m {
            return Err(invalid(
                "bump_stop_reference_deflection_m",
                self.bump_stop_reference_deflection_m,
                format!(
                    "must exceed bump_stop_gap_m = {} m (the force is reached after contact)",
                    self.bump_stop_gap_m
                ),
            ));
        }
        if self.primary_damper_c2_n_s_per_m > self.primary_damper_c1_n_s_per_m {
            return Err(invalid(
                "primary_damper_c2_n_s_per_m",
                self.primary_damper_c2_n_s_per_m,
                format!(
                    "must not exceed primary_damper_c1_n_s_per_m = {:e} (a damper softens past its knee)",
                    self.primary_damper_c1_n_s_per_m
                ),
            ));
        }
        if self.primary_damper_low_factor > self.primary_damper_high_factor {
            return Err(invalid(
                "primary_damper_low_factor",
                self.primary_damper_low_factor,
                format!(
                    "must not exceed primary_damper_high_factor = {}",
                    self.primary_damper_high_factor
                ),
            ));
        }
        Ok(())
    }

    /// Running speed (m/s).
    pub fn speed_m_s(&self) -> f64 {
        self.speed_km_h / 3.6
    }

    /// Static vertical load of one wheel Q0 (N): the whole car's weight over 8 wheels.
    pub fn static_wheel_load_n(&self) -> f64 {
        (self.car_body_mass_kg + 2.0 * self.bogie_mass_kg + 4.0 * self.wheelset_mass_kg)
            * GRAVITY_M_S2
            / 8.0
    }

    /// Static downward force of the primary suspension on one axle box P0 (N).
    pub fn static_axle_box_load_n(&self) -> f64 {
        (0.5 * self.car_body_mass_kg + self.bogie_mass_kg) * GRAVITY_M_S2 / 4.0
    }

    /// Factor (Q0 / Q_ref)^(2/3) applied to the Kalker coefficients.
    pub fn kalker_load_factor(&self) -> f64 {
        (self.static_wheel_load_n() / self.kalker_reference_load_n).powf(2.0 / 3.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        VehicleParams::default().validate().unwrap();
    }

    #[test]
    fn the_example_file_is_the_defaults() {
        let text = include_str!("../../vehicle.example.toml");
        assert_eq!(
            VehicleParams::from_toml_str(text).unwrap(),
            VehicleParams::default()
        );
    }

    #[test]
    fn toml_round_trip_keeps_every_value() {
        let p = VehicleParams {
            conicity: 0.07,
            ..VehicleParams::default()
        };
        let back = VehicleParams::from_toml_str(&p.to_toml_string()).unwrap();
        assert_eq!(p, back);
    }

    #[test]
    fn missing_keys_take_defaults_and_other_tables_are_ignored() {
        let p =
            VehicleParams::from_toml_str("[his]\nx = 1\n[vehicle]\nspeed_km_h = 300.0\n").unwrap();
        assert_eq!(p.speed_km_h, 300.0);
        assert_eq!(p.car_body_mass_kg, 33630.0);
    }

    #[test]
    fn unknown_key_and_wrong_type_are_named() {
        let msg = VehicleParams::from_toml_str("[vehicle]\nspeed = 1.0\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("speed"), "{msg}");
        let msg = VehicleParams::from_toml_str("[vehicle]\nconicity = 'x'\n")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("conicity"), "{msg}");
        assert_eq!(
            VehicleParams::from_toml_str("[rig]\n").unwrap_err(),
            VehicleParamsError::MissingTable
        );
    }

    #[test]
    fn out_of_range_and_nan_are_named_with_the_range() {
        let msg = VehicleParams::from_toml_str("[vehicle]\nconicity = 0.9\n")
            .unwrap_err()
            .to_string();
        assert!(
            msg.starts_with("vehicle.conicity = 9e-1: must be in [0e0, 6e-1]"),
            "{msg}"
        );
        let p = VehicleParams {
            k1z_n_per_m: f64::NAN,
            ..VehicleParams::default()
        };
        assert!(p
            .validate()
            .unwrap_err()
            .to_string()
            .contains("k1z_n_per_m"));
    }

    #[test]
    fn impossible_combinations_are_named() {
        let d = VehicleParams::default();
        let cases = [
            (
                VehicleParams {
                    bogie_semi_spacing_m: 12.0,
                    ..d
                },
                "bogie_semi_spacing_m",
            ),
            (
                VehicleParams {
                    car_body_com_height_m: 0.8,
                    ..d
                },
                "car_body_com_height_m",
            ),
            (
                VehicleParams {
                    bump_stop_reference_deflection_m: 0.01,
                    ..d
                },
                "bump_stop_reference_deflection_m",
            ),
        ];
        for (p, key) in cases {
            let msg = p.validate().unwrap_err().to_string();
            assert!(msg.starts_with(&format!("vehicle.{key} = ")), "{msg}");
        }
    }

    #[test]
    fn static_loads_follow_the_masses() {
        let p = VehicleParams::default();
        // (33630 + 7000 + 6000) * 9.81 / 8 = 57.18 kN, the reference's Q0.
        assert!((p.static_wheel_load_n() - 57.18e3).abs() < 10.0);
        assert!((p.kalker_load_factor() - 1.0).abs() < 1e-3);
    }
}
