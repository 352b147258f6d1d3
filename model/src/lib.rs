//! hisrig physics and signal processing: HIS hydraulics, the vehicle, track, wind,
//! comfort and safety indices, the offline scenarios, excitation signals and
//! characterisation. Pure computation: no I/O, no threads, no allocation in `step`.
//! The actuator delay compensators of the hardware-in-the-loop co-simulation
//! (polynomial and adaptive) are in [`compensation`].

pub mod characterise;
pub mod comfort;
pub mod compensation;
pub mod force_velocity;
pub mod his;
pub mod identify;
pub mod multisine;
pub mod sample_clock;
pub mod scenario;
pub mod sensors;
pub mod signals;
pub mod stroke;
pub mod track;
pub mod vehicle;
pub mod wind;

pub use stroke::Strokes;
