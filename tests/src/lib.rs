//! Cross-crate integration tests of hisrig and the independent reference solutions
//! they compare against.

pub mod his_harness;
pub mod his_reference;
pub mod vcan;
