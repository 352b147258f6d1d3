//! The runtime's errors, each saying what failed; the binary maps them to its exit
//! statuses.

use std::path::PathBuf;

use crate::record::RecordError;

/// Why a session could not be opened or run.
#[derive(Debug, thiserror::Error)]
pub enum RuntimeError {
    /// The configuration cannot be used (nothing was opened or written).
    #[error("{0}")]
    Config(String),
    /// The device could not be opened.
    #[error("cannot open the device {device}: {reason}")]
    DeviceOpen {
        /// The device (its spec).
        device: String,
        /// Why.
        reason: String,
    },
    /// The device opened but its start-up checks failed (identity, configuration,
    /// boot-up): nothing moved. The message names the node, the object and the
    /// code where the device has them.
    #[error("device start-up failed: {0}")]
    StartUp(String),
    /// The HPU poller could not be started.
    #[error("cannot start the HPU poller: {0}")]
    Hpu(String),
    /// A file of the run folder could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The recorder failed.
    #[error(transparent)]
    Record(#[from] RecordError),
    /// A thread could not be started or panicked.
    #[error("{0}")]
    Thread(String),
}
