//! hisrig physics and signal processing: HIS hydraulics, excitation signals and
//! characterisation. Pure computation: no I/O, no threads, no allocation in `step`.

pub mod characterise;
pub mod his;
pub mod signals;
pub mod stroke;
pub mod vehicle;

pub use stroke::Strokes;
