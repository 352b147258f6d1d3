//! hisrig hardware boundary: the CAN message set, transports (SocketCAN, in-memory),
//! the simulated HIS device and the serial side of the rig.
//!
//! Empty until the CAN issue lands; the crate exists so the workspace has its final
//! shape and dependencies point one way from the start.
