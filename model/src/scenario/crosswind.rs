//! Scenario 2: the car at speed on a smooth straight track through a crosswind
//! gust; the front bogie's wheel unloading index and the car body roll angle.

use crate::vehicle::{CarBodyLoads, Vehicle, VehicleConfig, VehicleInput, VehicleParams};
use crate::wind::{CrosswindConfig, Gust, UnloadingIndex};

use super::{CrosswindSettings, ScenarioError};

/// Time histories at the history interval.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CrosswindHistory {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Wind speed, filtered, towards +y (m/s).
    pub wind_mps: Vec<f64>,
    /// Side force on the car body (N).
    pub side_force_n: Vec<f64>,
    /// Car body roll angle (rad, left side up).
    pub roll_rad: Vec<f64>,
    /// Unloading index of the front bogie, windward side (2 Hz filtered forces).
    pub ui: Vec<f64>,
}

/// What a crosswind run gives.
#[derive(Debug, Clone)]
pub struct CrosswindResult {
    /// Largest unloading index of the front bogie over the run.
    pub ui_max: f64,
    /// Largest car body roll angle over the run, either way (deg).
    pub roll_max_deg: f64,
    /// Time histories.
    pub history: CrosswindHistory,
    /// Steps taken.
    pub steps: usize,
}

/// The car body loads of the wind module's loads, in the vehicle's axes. The wind
/// blows towards +y (left); its roll moment rolls the car to leeward, the sense of
/// the side force acting above the centre of mass, which in the vehicle's axes
/// (roll positive left side up) is negative for a force to the left.
pub fn car_body_loads(l: &crate::wind::AeroLoads) -> CarBodyLoads {
    CarBodyLoads {
        fy_n: l.side_force_n,
        fz_n: l.lift_force_n,
        mx_nm: -l.roll_moment_nm,
        my_nm: -l.pitch_moment_nm,
        mz_nm: l.yaw_moment_nm,
    }
}

/// Runs the crosswind scenario; `progress` is called now and then with the
/// fraction done.
pub fn run_crosswind(
    params: &VehicleParams,
    config: &VehicleConfig,
    wind: &CrosswindConfig,
    settings: &CrosswindSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<CrosswindResult, ScenarioError> {
    settings.validate()?;
    let model = |e: &dyn std::fmt::Display| ScenarioError::Model(e.to_string());
    let gust = Gust::new(wind.gust).map_err(|e| model(&e))?;
    let mut vehicle = Vehicle::new(params, config).map_err(|e| model(&e))?;
    let dt = settings.step_s;
    let q0 = params.static_wheel_load_n();
    // Both sides are watched; the windward one is the one that unloads.
    let mut ui_sides = [
        UnloadingIndex::new(q0, 1.0 / dt).map_err(|e| model(&e))?,
        UnloadingIndex::new(q0, 1.0 / dt).map_err(|e| model(&e))?,
    ];
    let steps = (settings.duration_s / dt).round() as usize;
    let every = (settings.history_interval_s / dt).round().max(1.0) as usize;
    let mut history = CrosswindHistory::default();
    let mut roll_max = 0.0f64;
    let mut input = VehicleInput::default();
    let v = params.speed_m_s();
    for k in 1..=steps {
        let t = k as f64 * dt;
        let w = gust.wind_mps(t);
        let loads = wind.aero.loads(w, v);
        input.car_body_loads = car_body_loads(&loads);
        let out = *vehicle.step(&input, dt);
        if out.input_rejected {
            return Err(ScenarioError::Model(format!(
                "the vehicle model refused its input at t = {t} s (not finite)"
            )));
        }
        let q = out.wheel_forces_n;
        let ui = [
            ui_sides[0].step([q[0][0], q[1][0]]),
            ui_sides[1].step([q[0][1], q[1][1]]),
        ];
        roll_max = roll_max.max(out.car_body_roll_rad.abs());
        if k % every == 0 {
            history.t_s.push(t);
            history.wind_mps.push(w);
            history.side_force_n.push(loads.side_force_n);
            history.roll_rad.push(out.car_body_roll_rad);
            history.ui.push(ui[0].max(ui[1]));
        }
        if k % 5_000 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    Ok(CrosswindResult {
        ui_max: ui_sides[0].max().max(ui_sides[1].max()),
        roll_max_deg: roll_max.to_degrees(),
        history,
        steps,
    })
}
