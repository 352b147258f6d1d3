//! The rail vehicle: one high-speed car on two bogies and four wheelsets, with the
//! primary vertical positions taking dampers or HIS units (numerical or external).

mod config;
pub mod geometry;
mod io;
mod laws;
mod model;
pub mod modes;
mod params;

pub use config::{DamperCurve, HisSource, PrimaryVertical, TrainType, VehicleConfig};
pub use io::{CarBodyLoads, VehicleInput, VehicleOutput, WheelsetTrack};
pub use model::{FloorPoint, Vehicle, VehicleError, N_STATE, N_YAW_DAMPERS};
pub use params::{VehicleParams, VehicleParamsError, GRAVITY_M_S2};
