//! The hisrig CAN protocol: message catalog, E2E protection, encoding and
//! decoding, the DBC export and the bus-load computation. No I/O: the device that
//! speaks it over a transport is `crate::hisrig_can::HisrigCanDevice`.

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
