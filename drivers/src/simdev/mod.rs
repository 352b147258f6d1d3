//! The simulated HIS device (`hisrig simdev`): two delayed second-order
//! servo-hydraulic actuators driving the nonlinear HIS model, load cells with
//! noise, the device side of the CAN protocol and fault injection. Transport
//! agnostic and clock driven: no I/O, no threads, no sleeping. See `SimDevice`
//! for the behaviour it guarantees.

mod config;
mod device;
mod injection;
mod load_cell;
pub mod runner;
mod servo;
mod tx_queue;

#[cfg(test)]
mod tests;

pub use config::{ConfigError, SimDeviceConfig};
pub use device::SimDevice;
pub use injection::MAX_ADDED_LATENCY_S;
