//! hisrig hardware boundary: the device seam (`device`: the `Device` trait in
//! device-neutral terms and the `DeviceSpec` naming a run's device), the hisrig
//! CAN protocol and its device, transports (SocketCAN, in-memory), the simulated
//! HIS device and the serial side of the rig (the HPU over Modbus RTU).

pub mod canopen;
pub mod clock;
pub mod device;
pub mod hisrig_can;
pub mod hpu;
pub mod protocol;
pub mod simdev;
pub mod transport;
