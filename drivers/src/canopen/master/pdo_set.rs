//! The master's own PDO set: which PDOs each node gets, mapping what and sent
//! how often. The one description of it: start-up writes it to a node that has
//! no DCF, and the bus-load check counts it.

use crate::canopen::pdo::{remap_writes, MappedObject, PdoComm, PdoDirection, PdoMapping};
use crate::canopen::{cob, NodeId};

use super::config::CanopenConfig;

/// One PDO of the set: used (mapped and sent) or switched off.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedPdo {
    /// The node.
    pub node: NodeId,
    /// What the node is ("left axis", "right axis", "forces").
    pub role: &'static str,
    /// RPDO (the master sends) or TPDO (the node sends).
    pub direction: PdoDirection,
    /// 0-based PDO number (0 = PDO1).
    pub number: u8,
    /// What it carries, for people ("controlword, target").
    pub carries: &'static str,
    /// The mapped objects (none when off).
    pub objects: Vec<MappedObject>,
    /// Sent on every n-th SYNC (its transmission type).
    pub every_syncs: u8,
    /// False: the PDO is switched off (COB-ID bit 31), so a mapping the node had
    /// there before does not load the bus.
    pub used: bool,
}

impl PlannedPdo {
    /// Its COB-ID (the CiA 301 default for its node and number).
    pub fn cob_id(&self) -> u16 {
        match self.direction {
            PdoDirection::Receive => cob::rpdo(self.number + 1, self.node),
            PdoDirection::Transmit => cob::tpdo(self.number + 1, self.node),
        }
    }

    /// Data bytes of one frame.
    pub fn dlc(&self) -> u8 {
        let bits: u32 = self.objects.iter().map(|o| o.bits as u32).sum();
        bits.div_ceil(8) as u8
    }

    /// Its name in the bus-load table ("left axis RPDO1 (controlword, target)").
    pub fn name(&self) -> String {
        let kind = match self.direction {
            PdoDirection::Receive => "RPDO",
            PdoDirection::Transmit => "TPDO",
        };
        format!("{} {kind}{} ({})", self.role, self.number + 1, self.carries)
    }

    /// The SDO writes that give the node this PDO, in the safe order of
    /// [`remap_writes`].
    pub fn writes(&self) -> Vec<(u16, u8, Vec<u8>)> {
        let cob_id = self.cob_id() as u32;
        let comm = PdoComm {
            cob_id: if self.used {
                cob_id
            } else {
                0x8000_0000 | cob_id
            },
            transmission_type: self.every_syncs,
            inhibit_100us: 0,
            event_timer_ms: 0,
        };
        let mapping = PdoMapping::new(&self.objects).expect("the master's own PDOs fit 64 bits");
        remap_writes(self.direction, self.number, &comm, &mapping)
    }
}

fn objects(list: &[(u16, u8, u8)]) -> Vec<MappedObject> {
    list.iter()
        .map(|&(index, sub, bits)| MappedObject { index, sub, bits })
        .collect()
}

/// The whole set for `cfg`, for nodes without a DCF: both axes, then the force
/// node if there is one. The axes take controlword + target position (+ velocity
/// offset) and send statusword + position actual (+ force actual without a force
/// node) on every SYNC; the force node sends the forces every SYNC and the
/// pressures every `pressure_every_syncs`. PDOs the set does not use are switched
/// off.
pub fn master_pdos(cfg: &CanopenConfig) -> Vec<PlannedPdo> {
    let mut set = Vec::new();
    let forces = cfg.force_node();
    let mut pdo = |node: u8, role, direction, number, carries, list: &[_], every_syncs, used| {
        // Node ids are checked when the config is read.
        if let Some(node) = NodeId::new(node) {
            set.push(PlannedPdo {
                node,
                role,
                direction,
                number,
                carries,
                objects: objects(list),
                every_syncs,
                used,
            });
        }
    };
    use PdoDirection::{Receive, Transmit};
    for (role, axis) in [("left axis", &cfg.left), ("right axis", &cfg.right)] {
        let n = axis.node;
        pdo(
            n,
            role,
            Receive,
            0,
            "controlword, target",
            &[(0x6040, 0, 16), (0x607A, 0, 32)],
            1,
            true,
        );
        if axis.velocity_offset {
            pdo(
                n,
                role,
                Receive,
                1,
                "velocity offset",
                &[(0x60B1, 0, 32)],
                1,
                true,
            );
        } else {
            pdo(n, role, Receive, 1, "off", &[], 1, false);
        }
        // With a force node the drive's own force would only load the bus.
        if forces.is_some() {
            pdo(
                n,
                role,
                Transmit,
                0,
                "statusword, position",
                &[(0x6041, 0, 16), (0x6064, 0, 32)],
                1,
                true,
            );
        } else {
            pdo(
                n,
                role,
                Transmit,
                0,
                "statusword, position, force",
                &[(0x6041, 0, 16), (0x6064, 0, 32), (0x6077, 0, 16)],
                1,
                true,
            );
        }
        pdo(n, role, Transmit, 1, "off", &[], 1, false);
    }
    if let Some(f) = forces {
        let (n, role) = (f.node, "forces");
        let c = f.force_channels;
        pdo(
            n,
            role,
            Transmit,
            0,
            "two forces",
            &[(0x9130, c[0], 32), (0x9130, c[1], 32)],
            1,
            true,
        );
        let p = &f.pressure_channels;
        if p.len() == 6 {
            let every = f.pressure_every_syncs;
            let four = [
                (0x7130, p[0], 16),
                (0x7130, p[1], 16),
                (0x7130, p[2], 16),
                (0x7130, p[3], 16),
            ];
            pdo(n, role, Transmit, 1, "four pressures", &four, every, true);
            pdo(
                n,
                role,
                Transmit,
                2,
                "two pressures",
                &[(0x7130, p[4], 16), (0x7130, p[5], 16)],
                every,
                true,
            );
        } else {
            pdo(n, role, Transmit, 1, "off", &[], 1, false);
            pdo(n, role, Transmit, 2, "off", &[], 1, false);
        }
    }
    set
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_set_is_two_axes_and_the_force_node() {
        let set = master_pdos(&CanopenConfig::default());
        let used: Vec<String> = set
            .iter()
            .filter(|p| p.used)
            .map(PlannedPdo::name)
            .collect();
        assert_eq!(
            used,
            [
                "left axis RPDO1 (controlword, target)",
                "left axis TPDO1 (statusword, position)",
                "right axis RPDO1 (controlword, target)",
                "right axis TPDO1 (statusword, position)",
                "forces TPDO1 (two forces)",
                "forces TPDO2 (four pressures)",
                "forces TPDO3 (two pressures)",
            ]
        );
        let rpdo1 = &set[0];
        assert_eq!((rpdo1.cob_id(), rpdo1.dlc()), (0x201, 6));
        // Switched off: COB-ID bit 31 set, no objects mapped.
        let off = set.iter().find(|p| !p.used).unwrap();
        let writes = off.writes();
        let cob = writes
            .iter()
            .find(|(index, sub, _)| *index == off.direction.comm_index(off.number) && *sub == 1)
            .expect("the COB-ID is written");
        assert_eq!(u32::from_le_bytes(cob.2[..4].try_into().unwrap()) >> 31, 1);
    }
}
