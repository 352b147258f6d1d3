//! CANopen (CiA 301 communication, CiA 402 drives, CiA 404 measuring devices):
//! the protocol pieces (NMT, SDO, PDO, EMCY, object dictionary and EDS/DCF
//! files), the rig's master for two drive axes and an optional force / pressure
//! node (`master`), and a simulated CiA 402 rig behind the same object
//! dictionaries (`sim`). Everything runs on the crate's [`Transport`]
//! (crate::transport::Transport), so the in-memory bus and SocketCAN carry it
//! alike.

pub mod bus_lock;
pub mod cia402;
pub mod eds;
pub mod emcy;
pub mod master;
pub mod nmt;
pub mod od;
pub mod pdo;
pub mod sdo;
pub mod sim;

use std::fmt;

/// A CANopen node id, 1..=127.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(u8);

impl NodeId {
    /// `id` when it is a valid node id (1..=127).
    pub const fn new(id: u8) -> Option<NodeId> {
        if id >= 1 && id <= 127 {
            Some(NodeId(id))
        } else {
            None
        }
    }

    /// The id as a number.
    pub const fn get(self) -> u8 {
        self.0
    }
}

impl fmt::Display for NodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "node {}", self.0)
    }
}

/// The predefined connection set of CiA 301: COB-IDs by function.
pub mod cob {
    use super::NodeId;

    /// NMT commands (master to all).
    pub const NMT: u16 = 0x000;
    /// SYNC (default 0x1005 value).
    pub const SYNC: u16 = 0x080;
    /// EMCY of `node`.
    pub const fn emcy(node: NodeId) -> u16 {
        0x080 + node.get() as u16
    }
    /// TPDO `n` (1..=4) of `node`.
    pub const fn tpdo(n: u8, node: NodeId) -> u16 {
        0x080 + 0x100 * n as u16 + node.get() as u16
    }
    /// RPDO `n` (1..=4) of `node`.
    pub const fn rpdo(n: u8, node: NodeId) -> u16 {
        0x100 + 0x100 * n as u16 + node.get() as u16
    }
    /// SDO server to client (response) of `node`.
    pub const fn sdo_tx(node: NodeId) -> u16 {
        0x580 + node.get() as u16
    }
    /// SDO client to server (request) of `node`.
    pub const fn sdo_rx(node: NodeId) -> u16 {
        0x600 + node.get() as u16
    }
    /// NMT error control (boot-up, heartbeat) of `node`.
    pub const fn heartbeat(node: NodeId) -> u16 {
        0x700 + node.get() as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_ids_are_1_to_127_and_cob_ids_follow_the_predefined_set() {
        assert!(NodeId::new(0).is_none());
        assert!(NodeId::new(128).is_none());
        let n = NodeId::new(5).unwrap();
        assert_eq!(cob::tpdo(1, n), 0x185);
        assert_eq!(cob::tpdo(4, n), 0x485);
        assert_eq!(cob::rpdo(1, n), 0x205);
        assert_eq!(cob::rpdo(4, n), 0x505);
        assert_eq!(cob::sdo_tx(n), 0x585);
        assert_eq!(cob::sdo_rx(n), 0x605);
        assert_eq!(cob::heartbeat(n), 0x705);
        assert_eq!(cob::emcy(n), 0x085);
    }
}
