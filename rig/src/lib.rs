//! hisrig rig library: commands, outputs and reports of the `hisrig` binary.

pub mod plot;
