//! Scenario 1: the car at speed on a straight track with ERRI B176 irregularities;
//! N_MV at every floor point of the layout, computed while the run goes.

use crate::comfort::{mean_comfort, FloorLayout, MeanComfort, NmvOptions, NmvResult, NmvStream};
use crate::track::{Track, TrackSpec};
use crate::vehicle::{Vehicle, VehicleConfig, VehicleInput, VehicleParams, WheelsetTrack};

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

/// Runs the ride scenario; `progress` is called now and then with the fraction done.
pub fn run_ride(
    params: &VehicleParams,
    config: &VehicleConfig,
    settings: &RideSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<RideResult, ScenarioError> {
    settings.validate()?;
    let track = ride_track(params, settings)?;
    let mut vehicle =
        Vehicle::new(params, config).map_err(|e| ScenarioError::Model(e.to_string()))?;
    let layout = FloorLayout::standard();
    let points: Vec<_> = layout
        .points()
        .iter()
        .map(|p| vehicle.floor_point(p.x_m, p.y_m))
        .collect();
    let centre = vehicle.floor_point(0.0, 0.0);
    let positions = wheelset_positions_m(params);
    let front = vehicle.floor_point(params.bogie_semi_spacing_m, 0.0);
    let dt = settings.step_s;
    let fs = 1.0 / dt;
    let steps = (settings.duration_s / dt).round() as usize;
    let options = NmvOptions {
        wb: settings.wb,
        discard_s: settings.discard_s,
    };
    let mut streams = points
        .iter()
        .map(|_| NmvStream::new(fs, &options, steps))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| ScenarioError::Model(e.to_string()))?;
    let every = (settings.history_interval_s / dt).round().max(1.0) as usize;
    let mut history = RideHistory::default();
    let v = params.speed_m_s();
    let s0 = positions[0] - positions[3];
    let mut input = VehicleInput::default();
    for k in 1..=steps {
        let t = k as f64 * dt;
        input.track = track_under_wheelsets(&track, &positions, s0 + v * t, v);
        let out = vehicle.step(&input, dt);
        if out.input_rejected {
            return Err(ScenarioError::Model(format!(
                "the vehicle model refused its input at t = {t} s (not finite)"
            )));
        }
        let roll = out.car_body_roll_rad;
        for (point, stream) in points.iter().zip(&mut streams) {
            let [ax, ay, az] = vehicle.floor_acceleration(point);
            stream.push([ax, lateral_specific_force_mps2(ay, roll), az]);
        }
        if k % every == 0 {
            let [_, ay, az] = vehicle.floor_acceleration(&centre);
            history.t_s.push(t);
            history.roll_rad.push(roll);
            history
                .ay_centre_mps2
                .push(lateral_specific_force_mps2(ay, roll));
            history.az_centre_mps2.push(az);
            history
                .az_front_mps2
                .push(vehicle.floor_acceleration(&front)[2]);
        }
        if k % 10_000 == 0 {
            progress(k as f64 / steps as f64);
        }
    }
    let nmv_per_point = streams
        .iter()
        .map(NmvStream::result)
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| ScenarioError::Model(format!("comfort: {e}")))?;
    let comfort =
        mean_comfort(&layout, &nmv_per_point).map_err(|e| ScenarioError::Model(e.to_string()))?;
    progress(1.0);
    Ok(RideResult {
        layout,
        nmv_per_point,
        comfort,
        history,
        steps,
        track: *track.spec(),
    })
}
