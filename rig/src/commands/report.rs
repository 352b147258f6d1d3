//! `hisrig report RUN.mcap`: the report of a recorded run, the sweep's
//! characterisation (`report`) or, for a hardware-in-the-loop run, its own
//! (`programs::hil::report`).

use std::path::{Path, PathBuf};

use clap::Args as ClapArgs;
use hisrig_runtime::record::log::{LogError, RunLog};

use crate::exit::CommandError;
use crate::programs::hil;
use crate::report;

/// Arguments of `hisrig report`.
#[derive(Debug, Clone, ClapArgs)]
pub struct Args {
    /// The recording (run.mcap in a run folder).
    #[arg(value_name = "RUN.mcap")]
    pub mcap: PathBuf,
    /// Folder for the report [default: the recording's folder].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// `hisrig report RUN.mcap [--out DIR]`: the report next to the recording by default.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let mcap = args.mcap.as_path();
    let out = args.out.as_deref();
    if !mcap.is_file() {
        return Err(CommandError::Usage(format!(
            "RUN.mcap = {}: no such file",
            mcap.display()
        )));
    }
    let out = out.map(Path::to_path_buf).unwrap_or_else(|| {
        mcap.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
    });
    let log = RunLog::read(mcap).map_err(|e| match e {
        LogError::NotARecording { .. } => CommandError::Usage(e.to_string()),
        _ => CommandError::Failed(e.into()),
    })?;
    // A hardware-in-the-loop run has its own report.
    if log.metadata.contains_key(hil::METADATA) {
        let r = hil::report::write(mcap, &log, &out).map_err(CommandError::Failed)?;
        hil::report::print(&r);
        println!("report: {}", out.join("report.md").display());
        return Ok(());
    }
    let report = report::write_log(mcap, log, &out).map_err(CommandError::Failed)?;
    report::print_summary(&report);
    println!("report: {}", out.join("report.md").display());
    Ok(())
}
