//! The rig's CAN protocol: message catalog, E2E protection, encoding and decoding,
//! the DBC export and the bus-load computation. No I/O.

pub mod busload;
pub mod catalog;
pub mod codec;
pub mod dbc;
pub mod doc;
pub mod e2e;
mod frame;
pub mod messages;
pub mod rx;

pub use frame::{Frame, MAX_DLC};
pub use messages::{
    Actuator, CommandCode, ControllerState, DeviceFaults, DeviceState, Message, SimFaultKind,
    Status,
};
pub use rx::{Receiver, RxError, RxStats};
