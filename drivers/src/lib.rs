//! hisrig hardware boundary: the CAN message set, transports (SocketCAN, in-memory),
//! the simulated HIS device and the serial side of the rig (the HPU over Modbus RTU).

pub mod clock;
pub mod device;
pub mod hpu;
pub mod protocol;
pub mod simdev;
pub mod transport;
