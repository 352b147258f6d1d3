//! Where the master finds each value in each node's PDOs: read back from the
//! nodes at start-up (their mapping is the truth, whether the master's own or a
//! DCF's), used read-only by the real-time device.

use crate::canopen::pdo::PdoMapping;
use crate::canopen::NodeId;

/// One value in a receive PDO (master to node): which of the node's enabled
/// RPDOs, which mapping entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxField {
    /// Index into the node's enabled RPDOs.
    pub pdo: usize,
    /// Index of the mapping entry.
    pub entry: usize,
}

/// One value in a transmit PDO (node to master).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TxField {
    /// Index into the node's enabled TPDOs.
    pub pdo: usize,
    /// Index of the mapping entry.
    pub entry: usize,
}

/// One enabled PDO of a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pdo {
    /// Its COB-ID (11 bits).
    pub cob_id: u16,
    /// Its mapping.
    pub mapping: PdoMapping,
    /// For a synchronous PDO, every how many SYNCs it goes (transmission type
    /// 1..=240); 1 otherwise.
    pub every_syncs: u8,
}

/// A CiA 402 axis's PDOs.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisLayout {
    /// The node.
    pub node: NodeId,
    /// Its enabled RPDOs: COB-ID and mapping.
    pub rpdos: Vec<Pdo>,
    /// Its enabled TPDOs: COB-ID and mapping.
    pub tpdos: Vec<Pdo>,
    /// Controlword 0x6040.
    pub controlword: RxField,
    /// Target position 0x607A.
    pub target: RxField,
    /// Velocity offset 0x60B1, if sent.
    pub velocity_offset: Option<RxField>,
    /// Statusword 0x6041.
    pub statusword: TxField,
    /// Position actual value 0x6064.
    pub position: TxField,
    /// Torque (force) actual value 0x6077, if mapped.
    pub force: Option<TxField>,
}

/// The CiA 404 force / pressure node's PDOs.
#[derive(Debug, Clone, PartialEq)]
pub struct ForceLayout {
    /// The node.
    pub node: NodeId,
    /// Its enabled TPDOs.
    pub tpdos: Vec<Pdo>,
    /// The left and right forces (0x9130).
    pub forces: [TxField; 2],
    /// The six pressures (0x7130), if measured here.
    pub pressures: Option<[TxField; 6]>,
}

/// The whole rig's PDO layout.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Left and right axes.
    pub axes: [AxisLayout; 2],
    /// The force node, if any.
    pub forces: Option<ForceLayout>,
}
