//! The offline scenarios of the study, run on the vehicle model as fast as the
//! machine allows: ride comfort on an irregular track (N_MV over the car body
//! floor) and a crosswind gust (wheel unloading and car body roll). Each is a run
//! object stepped one model step at a time ([`RideRun`], [`CrosswindRun`]), so the
//! hardware-in-the-loop program steps exactly the same code between measurements.

mod crosswind;
mod ride;
mod settings;
mod step;

pub use crosswind::{run_crosswind, CrosswindHistory, CrosswindResult, CrosswindRun};
pub use ride::{run_ride, RideHistory, RideResult, RideRun};
pub use settings::{CrosswindSettings, RideSettings, ScenarioError};
pub use step::{Signals, Step};

use crate::vehicle::VehicleParams;

/// Wheelset positions along the car from its centre (m, front positive), leading
/// (wheelset 0) first: bogie centres at +-a, axles at +-b about them.
pub fn wheelset_positions_m(p: &VehicleParams) -> [f64; 4] {
    let (a, b) = (p.bogie_semi_spacing_m, p.semi_wheelbase_m);
    [a + b, a - b, -a + b, -a - b]
}

/// Lateral specific force a floor accelerometer reads (m/s^2): the kinematic
/// lateral acceleration plus the component of gravity along the rolled floor
/// (left side up positive rolls gravity towards +y).
pub fn lateral_specific_force_mps2(ay_mps2: f64, roll_rad: f64) -> f64 {
    ay_mps2 + crate::vehicle::GRAVITY_M_S2 * roll_rad.sin()
}
