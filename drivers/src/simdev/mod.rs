//! The simulated HIS device (`hisrig simdev`): two delayed second-order
//! servo-hydraulic actuators driving the nonlinear HIS model, load cells with
//! noise, the device side of the CAN protocol and fault injection. Transport
//! agnostic and clock driven: no I/O, no threads, no sleeping. The physics is a
//! `Plant` (for any simulated device to share), the protocol and behaviour
//! front end is `SimDevice`, and `runner` runs any `SimBusDevice` on a bus in real
//! time. See `Plant` and `SimDevice` for the behaviour they guarantee.

mod config;
mod device;
mod injection;
mod load_cell;
mod plant;
pub mod runner;
mod servo;
mod tx_queue;

#[cfg(test)]
mod tests;

pub use config::{ConfigError, SimDeviceConfig};
pub use device::SimDevice;
pub use injection::MAX_ADDED_LATENCY_S;
pub use plant::{Motion, Plant};
pub use runner::SimBusDevice;
