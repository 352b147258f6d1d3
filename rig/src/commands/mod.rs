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

use std::path::Path;

use hisrig_runtime::config::RigConfig;

use crate::exit::CommandError;

/// The rig config of a run: the file `--config` names (or the defaults) with
/// `--device` on top; the caller adds its own flags and validates.
pub fn rig_config(config: Option<&Path>, device: Option<&str>) -> Result<RigConfig, CommandError> {
    let mut cfg = match config {
        Some(p) => RigConfig::load(p).map_err(|e| CommandError::Usage(e.0))?,
        None => RigConfig::default(),
    };
    if let Some(d) = device {
        cfg.rig.device = d
            .parse()
            .map_err(|e| CommandError::Usage(format!("--device = {e}")))?;
    }
    Ok(cfg)
}
