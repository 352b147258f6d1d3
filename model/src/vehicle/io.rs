//! What the vehicle model takes each step and what it reports.

use crate::his::LimitFlags;
use crate::Strokes;

/// Track geometry under one wheelset at the end of the step (the caller delays each
/// wheelset by its position along the car). Vertical z up, lateral y left,
/// cross-level roll left rail up.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WheelsetTrack {
    /// Vertical track displacement (m).
    pub z_m: f64,
    /// Its rate (m/s).
    pub v_z_m_s: f64,
    /// Lateral track displacement (alignment) (m).
    pub y_m: f64,
    /// Its rate (m/s).
    pub v_y_m_s: f64,
    /// Cross-level angle (rad).
    pub roll_rad: f64,
    /// Its rate (rad/s).
    pub roll_rate_rad_s: f64,
}

/// Resultant external loads on the car body (e.g. crosswind), about its centre of
/// mass. They are taken as spread along the car like the wind, so they drive the
/// rigid motions only (a uniform load does no work on the free-free modes).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarBodyLoads {
    /// Lateral force (N, to the left).
    pub fy_n: f64,
    /// Vertical force (N, up; lift is positive).
    pub fz_n: f64,
    /// Roll moment (N m, left side up).
    pub mx_nm: f64,
    /// Pitch moment (N m, front down).
    pub my_nm: f64,
    /// Yaw moment (N m, front to the left).
    pub mz_nm: f64,
}

/// One step's input.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleInput {
    /// Track under wheelsets 0 (leading) to 3.
    pub track: [WheelsetTrack; 4],
    /// Loads on the car body.
    pub car_body_loads: CarBodyLoads,
}

/// What one step reports (all at the end of the step).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleOutput {
    /// Vertical wheel forces [Q_L, Q_R] per wheelset (N, static load included).
    pub wheel_forces_n: [[f64; 2]; 4],
    /// Car body (rigid) roll angle (rad, left side up).
    pub car_body_roll_rad: f64,
    /// Primary strokes per wheelset in the HIS sign convention.
    pub strokes: [Strokes; 4],
    /// HIS forces [F_L, F_R] per wheelset that acted over the step (N, HIS sign
    /// convention: negative opposes a positive stroke); zero without HIS.
    pub his_forces_n: [[f64; 2]; 4],
    /// Physical limits the numerical HIS units reached during the step.
    pub his_limits: [LimitFlags; 4],
    /// The input or step was not finite (or dt <= 0): the state was left unchanged.
    pub input_rejected: bool,
}
