//! Scenario 2: the car at speed on a smooth straight track through a crosswind
//! gust; the front bogie's wheel unloading index and the car body roll angle.

use crate::vehicle::{CarBodyLoads, Vehicle, VehicleConfig, VehicleInput, VehicleParams};
use crate::wind::{CrosswindConfig, Gust, UnloadingIndex};

use super::step::{drive, Signals, Step};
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

/// A crosswind run taken one model step at a time (see [`super::RideRun`]);
/// [`CrosswindRun::step`] does not allocate.
#[derive(Debug, Clone)]
pub struct CrosswindRun {
    gust: Gust,
    wind: CrosswindConfig,
    ui_sides: [UnloadingIndex; 2],
    roll_max_rad: f64,
    every: usize,
    history: CrosswindHistory,
    input: VehicleInput,
    speed_m_s: f64,
    k: usize,
    steps: usize,
    dt_s: f64,
}

impl CrosswindRun {
    /// A run of `settings` through the gust of `wind` for a vehicle of `params`.
    pub fn new(
        params: &VehicleParams,
        wind: &CrosswindConfig,
        settings: &CrosswindSettings,
    ) -> Result<CrosswindRun, ScenarioError> {
        settings.validate()?;
        let model = |e: &dyn std::fmt::Display| ScenarioError::Model(e.to_string());
        let gust = Gust::new(wind.gust).map_err(|e| model(&e))?;
        let dt_s = settings.step_s;
        let q0 = params.static_wheel_load_n();
        // Both sides are watched; the windward one is the one that unloads.
        let ui_sides = [
            UnloadingIndex::new(q0, 1.0 / dt_s).map_err(|e| model(&e))?,
            UnloadingIndex::new(q0, 1.0 / dt_s).map_err(|e| model(&e))?,
        ];
        let steps = (settings.duration_s / dt_s).round() as usize;
        let every = (settings.history_interval_s / dt_s).round().max(1.0) as usize;
        let n = steps / every + 1;
        let history = CrosswindHistory {
            t_s: Vec::with_capacity(n),
            wind_mps: Vec::with_capacity(n),
            side_force_n: Vec::with_capacity(n),
            roll_rad: Vec::with_capacity(n),
            ui: Vec::with_capacity(n),
        };
        Ok(CrosswindRun {
            gust,
            wind: *wind,
            ui_sides,
            roll_max_rad: 0.0,
            every,
            history,
            input: VehicleInput::default(),
            speed_m_s: params.speed_m_s(),
            k: 0,
            steps,
            dt_s,
        })
    }

    /// Steps in the whole run.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Steps taken so far.
    pub fn steps_taken(&self) -> usize {
        self.k
    }

    /// Takes the next step of `vehicle`; [`Step::Done`] once every step is taken.
    pub fn step(&mut self, vehicle: &mut Vehicle) -> Step {
        if self.k >= self.steps {
            return Step::Done;
        }
        self.k += 1;
        let k = self.k;
        let t = k as f64 * self.dt_s;
        let w = self.gust.wind_mps(t);
        let loads = self.wind.aero.loads(w, self.speed_m_s);
        self.input.car_body_loads = car_body_loads(&loads);
        let out = vehicle.step(&self.input, self.dt_s);
        if out.input_rejected {
            return Step::Rejected { t_s: t };
        }
        let q = out.wheel_forces_n;
        let ui = [
            self.ui_sides[0].step([q[0][0], q[1][0]]),
            self.ui_sides[1].step([q[0][1], q[1][1]]),
        ];
        let roll = out.car_body_roll_rad;
        self.roll_max_rad = self.roll_max_rad.max(roll.abs());
        let ui = ui[0].max(ui[1]);
        if k.is_multiple_of(self.every) {
            let h = &mut self.history;
            h.t_s.push(t);
            h.wind_mps.push(w);
            h.side_force_n.push(loads.side_force_n);
            h.roll_rad.push(roll);
            h.ui.push(ui);
        }
        Step::Stepped(Signals {
            t_s: t,
            roll_rad: roll,
            wind_mps: w,
            ui,
            ..Signals::NAN
        })
    }

    /// The indices of the steps taken (the whole run once done).
    pub fn finish(self) -> CrosswindResult {
        CrosswindResult {
            ui_max: self.ui_sides[0].max().max(self.ui_sides[1].max()),
            roll_max_deg: self.roll_max_rad.to_degrees(),
            history: self.history,
            steps: self.k,
        }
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
    let mut vehicle =
        Vehicle::new(params, config).map_err(|e| ScenarioError::Model(e.to_string()))?;
    let mut run = CrosswindRun::new(params, wind, settings)?;
    let steps = run.steps();
    drive(&mut || run.step(&mut vehicle), steps, 5_000, progress)?;
    Ok(run.finish())
}
