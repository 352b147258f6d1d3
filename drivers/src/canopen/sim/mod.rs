//! The simulated CANopen rig (being written).
