//! The object dictionary of a simulated node as its SDO server (and
//! `SimCanopenRig::set_injection`) writes it: the checks a CiA 301 / 402 device
//! makes on top of the dictionary's own (PDO remapping rules, the one mode of
//! operation the axes have, clearing the error history), and the side effects a
//! write has on the node, collected for the node to act on afterwards.

use crate::canopen::od::ObjectDictionary;
use crate::canopen::pdo::{MappedObject, PdoDirection, COB_ID_INVALID, MAX_MAPPED, MAX_PDO_BITS};
use crate::canopen::sdo::{AbortCode, ObjectAccess};

/// Index of the fault injection record (manufacturer specific).
pub(super) const INJECTION: u16 = 0x2100;

/// Bit 29 of a PDO COB-ID: a 29-bit identifier (not supported by the rig).
const COB_ID_EXTENDED: u32 = 1 << 29;

/// What the writes of one request asked the node to do.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(super) struct Effects {
    /// The controlword 0x6040 or the target position 0x607A was written: the
    /// drive acts on them at once (as on an event-driven RPDO).
    pub outputs: bool,
    /// A fault injection (0x2100 sub 1..=7) was written.
    pub injection: bool,
    /// 0x2100 sub 8 was written with this code: raise it (0: clear).
    pub raise_emcy: Option<u16>,
}

/// The dictionary of one node with the device's write rules.
pub(super) struct Access<'a> {
    /// The node's dictionary.
    pub od: &'a mut ObjectDictionary,
    /// What the writes asked for.
    pub effects: &'a mut Effects,
}

/// Checks one mapping entry: the object exists, may be mapped in this direction
/// (readable for a TPDO, writable for an RPDO) and is mapped with its own size.
/// Returns its length in bits (0 for an empty entry).
fn check_mapped(od: &ObjectDictionary, dir: PdoDirection, raw: u32) -> Result<u16, AbortCode> {
    if raw == 0 {
        return Ok(0);
    }
    let m = MappedObject::from_raw(raw);
    let e = od
        .get(m.index, m.sub)
        .ok_or(AbortCode::OBJECT_DOES_NOT_EXIST)?;
    let direction_ok = match dir {
        PdoDirection::Transmit => e.access.readable(),
        PdoDirection::Receive => e.access.writable(),
    };
    if !e.pdo_mappable || !direction_ok || e.bits() != Some(u16::from(m.bits)) {
        return Err(AbortCode::CANNOT_BE_MAPPED);
    }
    Ok(u16::from(m.bits))
}

/// The CiA 301 rules for writing a PDO's communication or mapping parameter:
/// a valid PDO keeps its CAN id (set bit 31 first), transmission types 241..=251
/// (reserved) and 252/253 (RTR only) are refused, a mapping changes only while
/// the PDO is invalid and its entries only while sub 0 is 0, and sub 0 = n needs
/// n entries that fit one frame.
fn check_pdo(
    od: &ObjectDictionary,
    dir: PdoDirection,
    n: u8,
    mapping: bool,
    sub: u8,
    data: &[u8],
) -> Result<(), AbortCode> {
    let cob = od.u32(dir.comm_index(n), 1).unwrap_or(COB_ID_INVALID);
    let valid = cob & COB_ID_INVALID == 0;
    if !mapping {
        match (sub, data) {
            (1, &[a, b, c, d]) => {
                let new = u32::from_le_bytes([a, b, c, d]);
                if new & COB_ID_EXTENDED != 0 {
                    return Err(AbortCode::INVALID_VALUE);
                }
                if valid && new & COB_ID_INVALID == 0 && new & 0x7FF != cob & 0x7FF {
                    return Err(AbortCode::INVALID_VALUE);
                }
            }
            // 241..=251 reserved, 252 / 253 RTR only.
            (2, &[241..=253]) => return Err(AbortCode::INVALID_VALUE),
            _ => {}
        }
        return Ok(());
    }
    if valid {
        return Err(AbortCode::UNSUPPORTED_ACCESS);
    }
    let index = dir.mapping_index(n);
    match (sub, data) {
        (0, &[count]) if count > 0 => {
            if count as usize > MAX_MAPPED {
                return Err(AbortCode::PDO_LENGTH_EXCEEDED);
            }
            let mut bits = 0u16;
            for s in 1..=count {
                let raw = od
                    .u32(index, s)
                    .map_err(|_| AbortCode::PDO_LENGTH_EXCEEDED)?;
                bits += check_mapped(od, dir, raw)?;
            }
            if bits > MAX_PDO_BITS {
                return Err(AbortCode::PDO_LENGTH_EXCEEDED);
            }
            Ok(())
        }
        (0, _) => Ok(()),
        (_, data) => {
            if od.u8(index, 0).unwrap_or(0) != 0 {
                return Err(AbortCode::UNSUPPORTED_ACCESS);
            }
            if let &[a, b, c, d] = data {
                check_mapped(od, dir, u32::from_le_bytes([a, b, c, d]))?;
            }
            Ok(())
        }
    }
}

impl ObjectAccess for Access<'_> {
    fn read(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, AbortCode> {
        self.od.read(index, sub, out)
    }

    /// The dictionary's checks (existence, access, length, limits), and: 0x6060
    /// takes only 8 (cyclic synchronous position; 0x06090030 otherwise) and sets
    /// 0x6061; 0x1003 sub 0 takes only 0, which clears the history; the PDO
    /// rules of `check_pdo`.
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        // A missing object or a wrong length gets the dictionary's own answer.
        let sized = self
            .od
            .get(index, sub)
            .is_some_and(|e| e.data_type.size_bytes() == Some(data.len()));
        if sized {
            match (index, sub, data) {
                (0x6060, 0, &[mode]) if mode as i8 != 8 => return Err(AbortCode::INVALID_VALUE),
                (0x1003, 0, &[count]) if count != 0 => return Err(AbortCode::INVALID_VALUE),
                _ => {}
            }
            if let Some((dir, n, mapping)) = PdoDirection::of_index(index) {
                if self.od.get(index, sub).is_some_and(|e| e.access.writable()) {
                    check_pdo(self.od, dir, n, mapping, sub, data)?;
                }
            }
        }
        self.od.write(index, sub, data)?;
        match (index, sub) {
            (0x6060, 0) => {
                // The mode is taken at once: the display follows.
                let _ = self.od.set_value_unchecked(0x6061, 0, data);
            }
            (0x1003, 0) => {
                for s in 1..=u8::MAX {
                    if self.od.set_value_unchecked(0x1003, s, &[0; 4]).is_err() {
                        break;
                    }
                }
            }
            (0x6040 | 0x607A, 0) => self.effects.outputs = true,
            (INJECTION, 8) => {
                if let &[a, b] = data {
                    self.effects.raise_emcy = Some(u16::from_le_bytes([a, b]));
                }
            }
            (INJECTION, 1..=7) => self.effects.injection = true,
            _ => {}
        }
        Ok(())
    }
}
