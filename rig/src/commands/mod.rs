//! One module per command of `hisrig`: its clap arguments beside its handler.

pub mod bench;
pub mod can;
pub mod comfort;
pub mod hil;
pub mod hpu;
pub mod model_sweep;
pub mod report;
pub mod sim;
pub mod simdev;
pub mod sweep;
pub mod track;
pub mod vehicle;
