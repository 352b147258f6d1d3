//! The rig's CANopen master: the `[canopen]` config, the start-up by SDO and
//! NMT before anything moves, the PDO layout it reads back from the nodes, the
//! real-time device, and the bus-load check of the configured PDO set.

pub mod busload;
pub mod config;
pub mod device;
pub mod layout;
pub mod pdo_set;
pub mod startup;

pub use config::{CanopenConfig, CanopenConfigError};
pub use device::CanopenDevice;
pub use startup::{start_up, Commissioned, StartupError};
