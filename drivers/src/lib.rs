//! hisrig hardware boundary: the CAN message set, transports (SocketCAN, in-memory),
//! the simulated HIS device and the serial side of the rig.

pub mod clock;
pub mod device;
pub mod protocol;
pub mod simdev;
pub mod transport;
