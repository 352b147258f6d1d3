//! An advisory exclusive lock per CAN interface, so that a commissioning
//! command that writes (an SDO download, an NMT command) cannot disturb a run
//! that drives the same bus. It is an `flock` on the file
//! `hisrig-canbus-IFACE.lock` in the lock directory ([`lock_dir`]), released
//! when the [`BusLock`] is dropped or the process ends (a crashed run leaves no
//! stale lock). The file holds the pid and command line of the holder, to say
//! who it is.

use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};

/// The environment variable that overrides the lock directory.
pub const LOCK_DIR_ENV: &str = "HISRIG_LOCK_DIR";

/// The system lock directory, used when writable.
pub const SYSTEM_LOCK_DIR: &str = "/run/lock";

/// Why a bus lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum BusLockError {
    /// Another process (or another lock in this one) holds the bus.
    #[error("CAN interface {iface} is in use by {}: refusing to disturb it (wait until it ends, or stop it first)", .holder.as_deref().unwrap_or("another hisrig process"))]
    BusBusy {
        /// The interface.
        iface: String,
        /// Who holds it, as the lock file says (pid and command line), if it says.
        holder: Option<String>,
    },
    /// The interface name cannot name a lock file.
    #[error(
        "CAN interface name {iface:?}: must be 1 to 15 characters without '/', NUL or whitespace"
    )]
    InvalidIface {
        /// The name given.
        iface: String,
    },
    /// The lock file could not be opened or locked.
    #[error("bus lock {}: {error}", .path.display())]
    Io {
        /// The lock file.
        path: PathBuf,
        /// What failed.
        #[source]
        error: io::Error,
    },
}

/// The directory of the lock files: `$HISRIG_LOCK_DIR` when set and not empty,
/// else `/run/lock` when it is a writable directory, else the temporary
/// directory (`std::env::temp_dir()`).
pub fn lock_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os(LOCK_DIR_ENV).filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    let system = Path::new(SYSTEM_LOCK_DIR);
    if system.is_dir() && writable(system) {
        return system.to_path_buf();
    }
    std::env::temp_dir()
}

fn writable(dir: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else {
        return false;
    };
    // SAFETY: `c` is a valid NUL-terminated path for the duration of the call.
    unsafe { libc::access(c.as_ptr(), libc::W_OK | libc::X_OK) == 0 }
}

/// The lock file of `iface` in `dir`.
pub fn lock_path_in(dir: &Path, iface: &str) -> Result<PathBuf, BusLockError> {
    let valid = !iface.is_empty()
        && iface.len() < 16
        && iface != "."
        && iface != ".."
        && !iface
            .chars()
            .any(|c| c == '/' || c == '\0' || c.is_whitespace());
    if !valid {
        return Err(BusLockError::InvalidIface {
            iface: iface.to_string(),
        });
    }
    Ok(dir.join(format!("hisrig-canbus-{iface}.lock")))
}

/// Opens (creating if needed) the lock file: read-write when allowed, else
/// read-only (an flock works on either; only the holder note needs writing).
/// Never opens an existing file with `O_CREAT`, which a sticky world-writable
/// directory refuses for another user's file (`fs.protected_regular`).
fn open_lock_file(path: &Path) -> io::Result<(File, bool)> {
    for _ in 0..8 {
        match OpenOptions::new().read(true).write(true).open(path) {
            Ok(f) => return Ok((f, true)),
            Err(e) if e.kind() == io::ErrorKind::PermissionDenied => {
                return File::open(path).map(|f| (f, false));
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => {}
            Err(e) => return Err(e),
        }
        match OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .mode(0o666)
            .open(path)
        {
            Ok(f) => {
                // Past the umask, so that other users' commands can note themselves.
                let _ = f.set_permissions(std::fs::Permissions::from_mode(0o666));
                return Ok((f, true));
            }
            // Someone else created it meanwhile: open theirs.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Err(io::Error::other(
        "the lock file keeps appearing and vanishing",
    ))
}

/// `flock(LOCK_EX | LOCK_NB)`: `Ok(true)` when taken, `Ok(false)` when held elsewhere.
fn try_lock(file: &File) -> io::Result<bool> {
    loop {
        // SAFETY: flock on a file descriptor this `File` owns.
        let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if r == 0 {
            return Ok(true);
        }
        let e = io::Error::last_os_error();
        match e.raw_os_error() {
            Some(libc::EWOULDBLOCK) => return Ok(false),
            Some(libc::EINTR) => continue,
            _ => return Err(e),
        }
    }
}

fn read_holder(file: &mut File) -> Option<String> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.take(4096).read_to_string(&mut text).ok()?;
    let t = text.trim();
    (!t.is_empty()).then(|| t.to_string())
}

/// What the lock file says about this process: its pid and command line.
fn this_process() -> String {
    let args: Vec<String> = std::env::args().collect();
    format!("pid {} ({})", std::process::id(), args.join(" "))
}

/// An exclusive advisory lock on one CAN interface, held until dropped.
///
/// A run holds it for its whole duration; commissioning commands that write
/// to the bus take it too, so they refuse while a run drives the bus, and
/// read-only ones check [`BusLock::holder`] to warn. The lock is per open file
/// description: two `acquire`s in one process conflict like two processes do.
#[derive(Debug)]
pub struct BusLock {
    file: File,
    writable: bool,
    iface: String,
    path: PathBuf,
}

impl BusLock {
    /// Takes the lock of `iface` in [`lock_dir`] without waiting: fails with
    /// [`BusLockError::BusBusy`] (naming the holder) when it is held.
    pub fn acquire(iface: &str) -> Result<BusLock, BusLockError> {
        BusLock::acquire_in(&lock_dir(), iface)
    }

    /// Takes the lock of `iface` in `dir` without waiting.
    pub fn acquire_in(dir: &Path, iface: &str) -> Result<BusLock, BusLockError> {
        let path = lock_path_in(dir, iface)?;
        let io_err = |error| BusLockError::Io {
            path: path.clone(),
            error,
        };
        let (mut file, writable) = open_lock_file(&path).map_err(io_err)?;
        if !try_lock(&file).map_err(io_err)? {
            return Err(BusLockError::BusBusy {
                iface: iface.to_string(),
                holder: read_holder(&mut file),
            });
        }
        if writable {
            // Best effort: the note only tells others who holds the bus.
            let note = this_process();
            let _ = file
                .set_len(0)
                .and_then(|()| file.seek(SeekFrom::Start(0)))
                .and_then(|_| file.write_all(format!("{note}\n").as_bytes()))
                .and_then(|()| file.flush());
        }
        Ok(BusLock {
            file,
            writable,
            iface: iface.to_string(),
            path,
        })
    }

    /// Who holds the lock of `iface` in [`lock_dir`] (pid and command line, or
    /// "unknown process" when the file does not say); `None` when it is free.
    pub fn holder(iface: &str) -> Option<String> {
        BusLock::holder_in(&lock_dir(), iface)
    }

    /// Who holds the lock of `iface` in `dir`; `None` when it is free (or the
    /// file cannot be read at all).
    pub fn holder_in(dir: &Path, iface: &str) -> Option<String> {
        let path = lock_path_in(dir, iface).ok()?;
        let mut file = File::open(&path).ok()?;
        match try_lock(&file) {
            // Free: our probe lock goes away with `file`.
            Ok(true) => None,
            Ok(false) => Some(read_holder(&mut file).unwrap_or_else(|| "unknown process".into())),
            Err(_) => None,
        }
    }

    /// The interface locked.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for BusLock {
    fn drop(&mut self) {
        if self.writable {
            // Clear the note before the lock goes with the file descriptor.
            let _ = self.file.set_len(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicU32, Ordering};

    /// A fresh directory below the temporary directory, removed when dropped.
    struct TempDir(PathBuf);

    impl TempDir {
        fn new() -> TempDir {
            static N: AtomicU32 = AtomicU32::new(0);
            let p = std::env::temp_dir().join(format!(
                "hisrig-bus-lock-test-{}-{}",
                std::process::id(),
                N.fetch_add(1, Ordering::Relaxed)
            ));
            std::fs::create_dir_all(&p).unwrap();
            TempDir(p)
        }
    }

    impl Drop for TempDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn a_second_acquire_conflicts_and_names_the_holder_until_the_first_is_dropped() {
        let dir = TempDir::new();
        assert_eq!(BusLock::holder_in(&dir.0, "vcan0"), None);
        let first = BusLock::acquire_in(&dir.0, "vcan0").unwrap();
        assert_eq!(first.iface(), "vcan0");
        assert_eq!(first.path(), dir.0.join("hisrig-canbus-vcan0.lock"));
        let pid = format!("pid {}", std::process::id());
        let holder = BusLock::holder_in(&dir.0, "vcan0").unwrap();
        assert!(holder.starts_with(&pid), "{holder}");
        match BusLock::acquire_in(&dir.0, "vcan0") {
            Err(BusLockError::BusBusy { iface, holder }) => {
                assert_eq!(iface, "vcan0");
                assert!(holder.as_deref().unwrap().starts_with(&pid));
            }
            other => panic!("{other:?}"),
        }
        let msg = BusLock::acquire_in(&dir.0, "vcan0")
            .unwrap_err()
            .to_string();
        assert!(msg.contains("vcan0") && msg.contains(&pid), "{msg}");
        // Probing with holder() did not take or break the lock.
        assert!(BusLock::holder_in(&dir.0, "vcan0").is_some());
        // Another interface is independent.
        let other = BusLock::acquire_in(&dir.0, "can1").unwrap();
        drop(first);
        assert_eq!(BusLock::holder_in(&dir.0, "vcan0"), None);
        let again = BusLock::acquire_in(&dir.0, "vcan0").unwrap();
        assert!(BusLock::holder_in(&dir.0, "can1").is_some());
        drop(other);
        drop(again);
        assert_eq!(BusLock::holder_in(&dir.0, "can1"), None);
    }

    #[test]
    fn a_read_only_lock_file_still_locks() {
        let dir = TempDir::new();
        let path = lock_path_in(&dir.0, "can0").unwrap();
        std::fs::write(&path, "pid 1 (somebody else)\n").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o444)).unwrap();
        let a = BusLock::acquire_in(&dir.0, "can0").unwrap();
        let busy = BusLock::acquire_in(&dir.0, "can0").unwrap_err();
        assert!(matches!(busy, BusLockError::BusBusy { .. }), "{busy}");
        drop(a);
        assert!(BusLock::acquire_in(&dir.0, "can0").is_ok());
    }

    #[test]
    fn bad_interface_names_and_directories_are_refused() {
        let dir = TempDir::new();
        for bad in ["", "a/b", "..", "can 0", "averyveryverylongname"] {
            assert!(
                matches!(
                    BusLock::acquire_in(&dir.0, bad),
                    Err(BusLockError::InvalidIface { .. })
                ),
                "{bad:?}"
            );
            assert_eq!(BusLock::holder_in(&dir.0, bad), None);
        }
        let missing = dir.0.join("missing");
        let e = BusLock::acquire_in(&missing, "can0").unwrap_err();
        assert!(matches!(e, BusLockError::Io { .. }), "{e}");
        assert!(e.to_string().contains("hisrig-canbus-can0.lock"), "{e}");
    }

    #[test]
    fn the_lock_directory_is_an_existing_directory() {
        // The environment is not touched here (tests run in parallel); with
        // HISRIG_LOCK_DIR unset it is /run/lock or the temporary directory.
        if std::env::var_os(LOCK_DIR_ENV).is_none() {
            let d = lock_dir();
            assert!(d == Path::new(SYSTEM_LOCK_DIR) || d == std::env::temp_dir());
        }
    }
}
