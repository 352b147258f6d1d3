//! Scenario 1: the car at speed on a straight track with ERRI B176 irregularities;
//! N_MV at every floor point of the layout, computed while the run goes.

use crate::comfort::{mean_comfort, FloorLayout, MeanComfort, NmvOptions, NmvResult, NmvStream};
use crate::track::{Track, TrackSpec};
use crate::vehicle::{
    FloorPoint, Vehicle, VehicleConfig, VehicleInput, VehicleParams, WheelsetTrack,
};

use super::step::{drive, Signals, Step};
use super::{lateral_specific_force_mps2, wheelset_positions_m, RideSettings, ScenarioError};

/// A few car-body signals at the history interval, for plots and files.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RideHistory {
    /// Time (s).
    pub t_s: Vec<f64>,
    /// Car body roll angle (rad).
    pub roll_rad: Vec<f64>,
    /// Floor acceleration at the floor's centre, lateral specific force (m/s^2).
    pub ay_centre_mps2: Vec<f64>,
    /// Floor acceleration at the floor's centre, vertical (m/s^2).
    pub az_centre_mps2: Vec<f64>,
    /// Floor acceleration above the leading bogie, vertical (m/s^2).
    pub az_front_mps2: Vec<f64>,
}

/// What a ride run gives.
#[derive(Debug, Clone)]
pub struct RideResult {
    /// The floor points, in the order of `nmv_per_point`.
    pub layout: FloorLayout,
    /// N_MV and a_95 per floor point.
    pub nmv_per_point: Vec<NmvResult>,
    /// Mean (the headline index) and worst point.
    pub comfort: MeanComfort,
    /// Time history.
    pub history: RideHistory,
    /// Steps taken.
    pub steps: usize,
    /// The track that was run over.
    pub track: TrackSpec,
}

/// Builds the track for a run of `settings` at the vehicle's speed: long enough for
/// the trailing wheelset to cover the run, which starts with the car on the track.
pub fn ride_track(params: &VehicleParams, settings: &RideSettings) -> Result<Track, ScenarioError> {
    let positions = wheelset_positions_m(params);
    let span = positions[0] - positions[3];
    let spec = TrackSpec {
        level: settings.level,
        // The run, the car's length and a margin of one longest wavelength.
        length_m: params.speed_m_s() * settings.duration_s
            + span
            + settings.band_m.max_wavelength_m,
        dx_m: 0.25_f64.min(settings.band_m.min_wavelength_m / 4.0),
        band_m: settings.band_m,
        seed: settings.seed,
    };
    spec.generate()
        .map_err(|e| ScenarioError::Model(format!("track: {e}")))
}

/// The track under each wheelset at `s_m`, the leading wheelset's distance along
/// the track; each trails it by its distance behind it.
pub fn track_under_wheelsets(
    track: &Track,
    positions_m: &[f64; 4],
    s_m: f64,
    speed_m_s: f64,
) -> [WheelsetTrack; 4] {
    std::array::from_fn(|i| {
        let x = s_m - (positions_m[0] - positions_m[i]);
        let at = track.at(x);
        let slope = track.slope_at(x);
        WheelsetTrack {
            z_m: at.vertical_m,
            v_z_m_s: slope.vertical_m * speed_m_s,
            y_m: at.lateral_m,
            v_y_m_s: slope.lateral_m * speed_m_s,
            roll_rad: at.cross_level_rad,
            roll_rate_rad_s: slope.cross_level_rad * speed_m_s,
        }
    })
}

/// A ride run taken one model step at a time, so the same code runs offline
/// ([`run_ride`]) and in the real-time loop with the measured HIS forces of one
/// wheelset fed in between steps. Everything it needs is allocated in
/// [`RideRun::new`]; [`RideRun::step`] does not allocate.
#[derive(Debug, Clone)]
pub struct RideRun {
    track: Track,
    positions: [f64; 4],
    speed_m_s: f64,
    s0_m: f64,
    layout: FloorLayout,
    points: Vec<FloorPoint>,
    centre: FloorPoint,
    front: FloorPoint,
    streams: Vec<NmvStream>,
    every: usize,
    history: RideHistory,
    input: VehicleInput,
    k: usize,
    steps: usize,
    dt_s: f64,
    fade_in_s: f64,
}

/// The fade-in weight at `t_s` of a fade over `fade_s` and its rate (1/s): C2
/// smoothstep, 0 at the start, 1 from `fade_s` on.
fn fade(t_s: f64, fade_s: f64) -> (f64, f64) {
    if fade_s <= 0.0 || t_s >= fade_s {
        return (1.0, 0.0);
    }
    let (w, dw) = crate::signals::smoothstep(t_s / fade_s);
    (w, dw / fade_s)
}

impl RideRun {
    /// A run of `settings` for `vehicle` (built from `params`), at its start.
    pub fn new(
        params: &VehicleParams,
        vehicle: &Vehicle,
        settings: &RideSettings,
    ) -> Result<RideRun, ScenarioError> {
        settings.validate()?;
        let track = ride_track(params, settings)?;
        let layout = FloorLayout::standard();
        let points: Vec<_> = layout
            .points()
            .iter()
            .map(|p| vehicle.floor_point(p.x_m, p.y_m))
            .collect();
        let positions = wheelset_positions_m(params);
        let dt_s = settings.step_s;
        let steps = (settings.duration_s / dt_s).round() as usize;
        let options = NmvOptions {
            wb: settings.wb,
            discard_s: settings.discard_s,
        };
        let streams = points
            .iter()
            .map(|_| NmvStream::new(1.0 / dt_s, &options, steps))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ScenarioError::Model(e.to_string()))?;
        let every = (settings.history_interval_s / dt_s).round().max(1.0) as usize;
        let n = steps / every + 1;
        let history = RideHistory {
            t_s: Vec::with_capacity(n),
            roll_rad: Vec::with_capacity(n),
            ay_centre_mps2: Vec::with_capacity(n),
            az_centre_mps2: Vec::with_capacity(n),
            az_front_mps2: Vec::with_capacity(n),
        };
        Ok(RideRun {
            track,
            positions,
            speed_m_s: params.speed_m_s(),
            s0_m: positions[0] - positions[3],
            layout,
            points,
            centre: vehicle.floor_point(0.0, 0.0),
            front: vehicle.floor_point(params.bogie_semi_spacing_m, 0.0),
            streams,
            every,
            history,
            input: VehicleInput::default(),
            k: 0,
            steps,
            dt_s,
            fade_in_s: settings.fade_in_s,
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

    /// Takes the next step of `vehicle` (the one given to [`RideRun::new`]) and the
    /// comfort streams; [`Step::Done`] once every step is taken.
    pub fn step(&mut self, vehicle: &mut Vehicle) -> Step {
        if self.k >= self.steps {
            return Step::Done;
        }
        self.k += 1;
        let k = self.k;
        let t = k as f64 * self.dt_s;
        let v = self.speed_m_s;
        self.input.track =
            track_under_wheelsets(&self.track, &self.positions, self.s0_m + v * t, v);
        let (w, dw) = fade(t, self.fade_in_s);
        if w < 1.0 {
            for wt in &mut self.input.track {
                wt.v_z_m_s = w * wt.v_z_m_s + dw * wt.z_m;
                wt.z_m *= w;
                wt.v_y_m_s = w * wt.v_y_m_s + dw * wt.y_m;
                wt.y_m *= w;
                wt.roll_rate_rad_s = w * wt.roll_rate_rad_s + dw * wt.roll_rad;
                wt.roll_rad *= w;
            }
        }
        let out = vehicle.step(&self.input, self.dt_s);
        if out.input_rejected {
            return Step::Rejected { t_s: t };
        }
        let roll = out.car_body_roll_rad;
        for (point, stream) in self.points.iter().zip(&mut self.streams) {
            let [ax, ay, az] = vehicle.floor_acceleration(point);
            stream.push([ax, lateral_specific_force_mps2(ay, roll), az]);
        }
        let [_, ay, az] = vehicle.floor_acceleration(&self.centre);
        let ay_centre = lateral_specific_force_mps2(ay, roll);
        if k.is_multiple_of(self.every) {
            let h = &mut self.history;
            h.t_s.push(t);
            h.roll_rad.push(roll);
            h.ay_centre_mps2.push(ay_centre);
            h.az_centre_mps2.push(az);
            h.az_front_mps2
                .push(vehicle.floor_acceleration(&self.front)[2]);
        }
        Step::Stepped(Signals {
            t_s: t,
            roll_rad: roll,
            ay_centre_mps2: ay_centre,
            az_centre_mps2: az,
            ..Signals::NAN
        })
    }

    /// The comfort indices of the steps taken (the whole run once done).
    pub fn finish(self) -> Result<RideResult, ScenarioError> {
        let nmv_per_point = self
            .streams
            .iter()
            .map(NmvStream::result)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| ScenarioError::Model(format!("comfort: {e}")))?;
        let comfort = mean_comfort(&self.layout, &nmv_per_point)
            .map_err(|e| ScenarioError::Model(e.to_string()))?;
        Ok(RideResult {
            layout: self.layout,
            nmv_per_point,
            comfort,
            history: self.history,
            steps: self.k,
            track: *self.track.spec(),
        })
    }
}

/// Runs the ride scenario; `progress` is called now and then with the fraction done.
pub fn run_ride(
    params: &VehicleParams,
    config: &VehicleConfig,
    settings: &RideSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<RideResult, ScenarioError> {
    settings.validate()?;
    let mut vehicle =
        Vehicle::new(params, config).map_err(|e| ScenarioError::Model(e.to_string()))?;
    let mut run = RideRun::new(params, &vehicle, settings)?;
    let steps = run.steps();
    drive(&mut || run.step(&mut vehicle), steps, 10_000, progress)?;
    run.finish()
}
