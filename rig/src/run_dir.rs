//! Run folders: where a run writes its results, created so nothing recorded is lost.

use std::path::{Path, PathBuf};

use anyhow::Context;

/// Default location of a run of `kind`: `runs/<kind>-<local time>`.
pub fn default_path(kind: &str) -> PathBuf {
    let stamp = chrono::Local::now().format("%Y%m%d-%H%M%S");
    PathBuf::from("runs").join(format!("{kind}-{stamp}"))
}

/// Why a run folder cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// The folder exists and holds files from an earlier run.
    #[error("--out {0}: folder exists and is not empty; refusing to overwrite an earlier run (choose another --out)")]
    NotEmpty(PathBuf),
    /// The path exists and is a file.
    #[error("--out {0}: exists and is not a folder")]
    NotADirectory(PathBuf),
}

/// Checks that `path` can become a run folder (absent, or an empty folder) without
/// creating anything, so a command can refuse bad input before it runs.
pub fn check_usable(path: &Path) -> Result<(), RunDirError> {
    if !path.exists() {
        return Ok(());
    }
    if !path.is_dir() {
        return Err(RunDirError::NotADirectory(path.to_path_buf()));
    }
    let empty = std::fs::read_dir(path)
        .map(|mut entries| entries.next().is_none())
        .unwrap_or(false);
    if empty {
        Ok(())
    } else {
        Err(RunDirError::NotEmpty(path.to_path_buf()))
    }
}

/// Creates the run folder (and its parents).
pub fn create(path: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(path)
        .with_context(|| format!("cannot create run folder {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_a_folder_with_files_and_accepts_an_empty_one() {
        let dir = tempfile::tempdir().unwrap();
        assert!(check_usable(&dir.path().join("new")).is_ok());
        assert!(check_usable(dir.path()).is_ok());
        std::fs::write(dir.path().join("x.csv"), "a").unwrap();
        assert!(matches!(
            check_usable(dir.path()),
            Err(RunDirError::NotEmpty(_))
        ));
        assert!(matches!(
            check_usable(&dir.path().join("x.csv")),
            Err(RunDirError::NotADirectory(_))
        ));
    }

    #[test]
    fn default_path_is_under_runs() {
        let p = default_path("model-sweep");
        assert!(p.starts_with("runs"));
        assert!(p
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("model-sweep-"));
    }
}
