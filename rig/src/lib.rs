//! hisrig rig library: commands, outputs and reports of the `hisrig` binary.

pub mod bench_cmd;
pub mod can_cmd;
pub mod cli;
pub mod comfort_cmd;
pub mod hil;
pub mod hpu_cmd;
pub mod model_sweep;
pub mod plot;
pub mod record;
pub mod report;
pub mod rt;
pub mod run_dir;
pub mod session;
pub mod sim;
pub mod simdev_cmd;
pub mod sweep;
pub mod track_cmd;
pub mod vehicle_cmd;
