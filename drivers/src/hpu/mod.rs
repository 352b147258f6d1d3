//! The hydraulic power unit (HPU) and the interlock chain over RS-485 with Modbus
//! RTU: the register map ([`registers`], documented in `drivers/hpu-registers.md`),
//! the client ([`client`]), the off-loop poll with its lock-free hand-over
//! ([`poller`]) and the simulated HPU ([`sim`]).

pub mod client;
pub mod poller;
pub mod registers;
pub mod sim;

pub use client::{HpuClient, HpuError, HpuPort};
pub use poller::{HpuPoller, HpuShared, HpuSnapshot};
pub use registers::{HpuStatus, PressureMode, PumpState};
pub use sim::{ScheduledFault, SimHpu, SimHpuConfig};
