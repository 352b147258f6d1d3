//! What every vcan test binary needs: the interface, the `hisrig` binary, and
//! the lock by which the tests of one binary take turns on the one bus.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

static BUS: Mutex<()> = Mutex::new(());

/// Every test of a binary runs its own device or nodes on the one interface;
/// two at once would answer each other's controllers, so they take turns.
pub fn bus() -> MutexGuard<'static, ()> {
    BUS.lock().unwrap_or_else(|e| e.into_inner())
}

/// The CAN interface of the tests: `HISRIG_VCAN`, or `vcan0`.
pub fn iface() -> String {
    std::env::var("HISRIG_VCAN").unwrap_or_else(|_| "vcan0".into())
}

/// The `hisrig` binary: `HISRIG_BIN`, or beside the test's target directory.
pub fn hisrig_bin() -> PathBuf {
    if let Ok(p) = std::env::var("HISRIG_BIN") {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> -> target/<profile>/hisrig
    let bin = exe
        .parent()
        .and_then(|d| d.parent())
        .map(|d| d.join("hisrig"));
    match bin {
        Some(b) if b.exists() => b,
        _ => panic!("hisrig binary not found next to {}: build it first (cargo build -p hisrig) or set HISRIG_BIN", exe.display()),
    }
}
