//! The hydraulic interconnected suspension (HIS) of one wheelset: parameters,
//! the nonlinear six-state model and its stepping API.

mod model;
mod output;
mod params;
pub mod rosenbrock;
mod run;

pub use model::{HisModel, DEFAULT_MAX_SUBSTEP_S};
pub use output::{Flows, HisOutput, LimitFlags, Pressures};
pub use params::{
    HisParams, ParamsError, DESIGN_STROKE_M, MIN_RESIDUAL_VOLUME_FRACTION, VAPOUR_PRESSURE_PA,
};
pub use run::RunSample;
