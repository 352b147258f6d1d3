//! The `hisrig` binary's library: the command line (`cli`, `commands`, `exit`),
//! the test programs (`programs`: the sweep, the hardware-in-the-loop
//! co-simulation), the sweep's report (`report`), the offline scenarios
//! (`scenario`), plotting (`plot`) and run folders (`run_dir`). The real-time
//! loop, the recorder, the rig config and the session are in `hisrig-runtime`.

pub mod cli;
pub mod commands;
pub mod exit;
pub mod plot;
pub mod programs;
pub mod reference;
pub mod report;
pub mod run_dir;
pub mod scenario;
