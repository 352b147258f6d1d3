//! PDOs (process data objects, CiA 301 §7.2.2): the mapping of object
//! dictionary entries into one CAN frame, packing and unpacking raw values
//! (little-endian, per cycle, without allocation), the communication
//! parameters, and the SDO writes that remap a PDO in the order a drive accepts.

use thiserror::Error;

/// Sign extension of unpacked values (defined with the data types).
pub use crate::canopen::od::as_i64;

use crate::canopen::od::{ObjectDictionary, OdError};

/// Bit 31 of a PDO COB-ID: the PDO does not exist (is invalid).
pub const COB_ID_INVALID: u32 = 1 << 31;
/// Bit 30 of a PDO COB-ID: no RTR allowed on this PDO.
pub const COB_ID_NO_RTR: u32 = 1 << 30;
/// Most entries in one PDO mapping (CiA 301 allows 64 one-bit entries; this
/// implementation maps whole bytes, so 8 fill a classical frame).
pub const MAX_MAPPED: usize = 8;
/// Most bits in one classical CAN PDO.
pub const MAX_PDO_BITS: u16 = 64;

/// Why a mapping was refused or a frame could not be unpacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum PdoError {
    /// More than [`MAX_MAPPED`] entries.
    #[error("{count} mapped objects, at most {MAX_MAPPED} are supported")]
    TooManyEntries {
        /// Entries asked for.
        count: usize,
    },
    /// The mapped objects do not fit a classical frame.
    #[error("mapping of {bits} bits exceeds the {MAX_PDO_BITS} of a CAN frame")]
    TooLong {
        /// Total bits of the mapping.
        bits: u16,
    },
    /// A mapped length that is zero or not a whole number of bytes.
    #[error("0x{index:04X} sub {sub} mapped with {bits} bits: only multiples of 8 are supported")]
    UnsupportedBits {
        /// Mapped index.
        index: u16,
        /// Mapped sub-index.
        sub: u8,
        /// Mapped length in bits.
        bits: u8,
    },
    /// A frame whose length is not the mapping's.
    #[error("PDO frame of {got} bytes, the mapping needs {expected}")]
    Length {
        /// Bytes the mapping needs.
        expected: usize,
        /// Bytes received.
        got: usize,
    },
    /// Fewer raw values (or room for them) than mapped objects.
    #[error("{got} values given for {expected} mapped objects")]
    ValueCount {
        /// Mapped objects.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A mapped object missing from the object dictionary.
    #[error("mapped object 0x{index:04X} sub {sub} does not exist")]
    MissingObject {
        /// Mapped index.
        index: u16,
        /// Mapped sub-index.
        sub: u8,
    },
    /// A mapped object that is not PDO-mappable.
    #[error("object 0x{index:04X} sub {sub} cannot be mapped into a PDO")]
    NotMappable {
        /// Mapped index.
        index: u16,
        /// Mapped sub-index.
        sub: u8,
    },
    /// A mapped length that differs from the object's size.
    #[error("0x{index:04X} sub {sub} mapped with {bits} bits but has {object_bits}")]
    SizeMismatch {
        /// Mapped index.
        index: u16,
        /// Mapped sub-index.
        sub: u8,
        /// Mapped length in bits.
        bits: u8,
        /// Size of the object in bits (0 for a variable-length type).
        object_bits: u16,
    },
    /// Reading or writing the PDO's own objects failed.
    #[error(transparent)]
    Od(#[from] OdError),
}

/// One mapped object: index, sub-index and length in bits (a mapping entry
/// 0xIIIISSLL of CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MappedObject {
    /// Index of the mapped object.
    pub index: u16,
    /// Sub-index of the mapped object.
    pub sub: u8,
    /// Length in bits.
    pub bits: u8,
}

impl MappedObject {
    /// `index`/`sub` with `bits` bits.
    pub const fn new(index: u16, sub: u8, bits: u8) -> MappedObject {
        MappedObject { index, sub, bits }
    }

    /// Decodes a mapping entry 0xIIIISSLL.
    pub const fn from_raw(raw: u32) -> MappedObject {
        MappedObject {
            index: (raw >> 16) as u16,
            sub: (raw >> 8) as u8,
            bits: raw as u8,
        }
    }

    /// The mapping entry 0xIIIISSLL.
    pub const fn raw(self) -> u32 {
        (self.index as u32) << 16 | (self.sub as u32) << 8 | self.bits as u32
    }
}

/// The mapping of one PDO: up to [`MAX_MAPPED`] whole-byte objects, at most
/// 64 bits, in frame order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PdoMapping {
    entries: [MappedObject; MAX_MAPPED],
    len: u8,
}

impl PdoMapping {
    /// A mapping of nothing (a zero-length PDO).
    pub const fn empty() -> PdoMapping {
        PdoMapping {
            entries: [MappedObject::new(0, 0, 0); MAX_MAPPED],
            len: 0,
        }
    }

    /// The mapping of `objects`, in frame order.
    pub fn new(objects: &[MappedObject]) -> Result<PdoMapping, PdoError> {
        if objects.len() > MAX_MAPPED {
            return Err(PdoError::TooManyEntries {
                count: objects.len(),
            });
        }
        let mut m = PdoMapping::empty();
        for &o in objects {
            m.push(o)?;
        }
        Ok(m)
    }

    /// The mapping of raw entries 0xIIIISSLL, in frame order.
    pub fn from_raw(raw: &[u32]) -> Result<PdoMapping, PdoError> {
        if raw.len() > MAX_MAPPED {
            return Err(PdoError::TooManyEntries { count: raw.len() });
        }
        let mut m = PdoMapping::empty();
        for &r in raw {
            m.push(MappedObject::from_raw(r))?;
        }
        Ok(m)
    }

    /// Appends `object` at the end of the frame.
    pub fn push(&mut self, object: MappedObject) -> Result<(), PdoError> {
        if self.len as usize >= MAX_MAPPED {
            return Err(PdoError::TooManyEntries {
                count: self.len as usize + 1,
            });
        }
        if object.bits == 0 || !object.bits.is_multiple_of(8) {
            return Err(PdoError::UnsupportedBits {
                index: object.index,
                sub: object.sub,
                bits: object.bits,
            });
        }
        let bits = self.total_bits() + object.bits as u16;
        if bits > MAX_PDO_BITS {
            return Err(PdoError::TooLong { bits });
        }
        self.entries[self.len as usize] = object;
        self.len += 1;
        Ok(())
    }

    /// The mapped objects in frame order.
    pub fn entries(&self) -> &[MappedObject] {
        &self.entries[..self.len as usize]
    }

    /// Number of mapped objects.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Nothing mapped.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Total mapped bits.
    pub fn total_bits(&self) -> u16 {
        self.entries().iter().map(|o| o.bits as u16).sum()
    }

    /// Length of the PDO's frame in bytes.
    pub fn frame_len(&self) -> usize {
        self.total_bits() as usize / 8
    }

    /// Packs one raw value per mapped object (its low `bits` are used: a
    /// sign-extended negative value packs as its two's complement) into frame
    /// data and its length. Never allocates.
    pub fn pack(&self, raw_values: &[u64]) -> Result<([u8; 8], usize), PdoError> {
        if raw_values.len() != self.len() {
            return Err(PdoError::ValueCount {
                expected: self.len(),
                got: raw_values.len(),
            });
        }
        let mut data = [0u8; 8];
        let mut at = 0;
        for (o, &v) in self.entries().iter().zip(raw_values) {
            let n = o.bits as usize / 8;
            data[at..at + n].copy_from_slice(&v.to_le_bytes()[..n]);
            at += n;
        }
        Ok((data, at))
    }

    /// Unpacks frame data into one raw (zero-extended) value per mapped object
    /// in `out[..self.len()]`. A frame of another length than the mapping's is
    /// [`PdoError::Length`] (CiA 301: EMCY 0x8210 if shorter, 0x8220 if
    /// longer). Never allocates.
    pub fn unpack(&self, data: &[u8], out: &mut [u64]) -> Result<(), PdoError> {
        if data.len() != self.frame_len() {
            return Err(PdoError::Length {
                expected: self.frame_len(),
                got: data.len(),
            });
        }
        if out.len() < self.len() {
            return Err(PdoError::ValueCount {
                expected: self.len(),
                got: out.len(),
            });
        }
        let mut at = 0;
        for (o, slot) in self.entries().iter().zip(out.iter_mut()) {
            let n = o.bits as usize / 8;
            let mut b = [0u8; 8];
            b[..n].copy_from_slice(&data[at..at + n]);
            *slot = u64::from_le_bytes(b);
            at += n;
        }
        Ok(())
    }

    /// Packs the current values of the mapped objects of `od` (a TPDO as the
    /// device sends it). Never allocates.
    pub fn pack_from(&self, od: &ObjectDictionary) -> Result<([u8; 8], usize), PdoError> {
        let mut raw = [0u64; MAX_MAPPED];
        for (o, slot) in self.entries().iter().zip(raw.iter_mut()) {
            *slot = od.read_raw(o.index, o.sub)?;
        }
        self.pack(&raw[..self.len()])
    }

    /// Unpacks `data` into the mapped objects of `od` (an RPDO as the device
    /// applies it: no SDO access or limit check). Nothing is written when the
    /// length is wrong. Never allocates.
    pub fn unpack_into(&self, data: &[u8], od: &mut ObjectDictionary) -> Result<(), PdoError> {
        let mut raw = [0u64; MAX_MAPPED];
        self.unpack(data, &mut raw)?;
        for (o, &v) in self.entries().iter().zip(raw.iter()) {
            od.set_raw_unchecked(o.index, o.sub, v)?;
        }
        Ok(())
    }

    /// Reads the mapping of PDO `n` (0 = PDO 1) in `direction` out of `od`
    /// (sub 0 = count, subs 1..=count), checking that every mapped object
    /// exists, is PDO-mappable and has the mapped size.
    pub fn read_from(
        od: &ObjectDictionary,
        direction: PdoDirection,
        n: u8,
    ) -> Result<PdoMapping, PdoError> {
        let index = direction.mapping_index(n);
        let count = od.u8(index, 0)? as usize;
        if count > MAX_MAPPED {
            return Err(PdoError::TooManyEntries { count });
        }
        let mut m = PdoMapping::empty();
        for sub in 1..=count as u8 {
            let o = MappedObject::from_raw(od.u32(index, sub)?);
            m.push(o)?;
            let Some(e) = od.get(o.index, o.sub) else {
                return Err(PdoError::MissingObject {
                    index: o.index,
                    sub: o.sub,
                });
            };
            if !e.pdo_mappable {
                return Err(PdoError::NotMappable {
                    index: o.index,
                    sub: o.sub,
                });
            }
            let object_bits = e.bits().unwrap_or(0);
            if object_bits != o.bits as u16 {
                return Err(PdoError::SizeMismatch {
                    index: o.index,
                    sub: o.sub,
                    bits: o.bits,
                    object_bits,
                });
            }
        }
        Ok(m)
    }
}

/// Receive (master to device) or transmit (device to master), as seen from
/// the device that owns the PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PdoDirection {
    /// RPDO: communication 0x1400 + n, mapping 0x1600 + n.
    Receive,
    /// TPDO: communication 0x1800 + n, mapping 0x1A00 + n.
    Transmit,
}

impl PdoDirection {
    /// Index of the communication parameter of PDO `n` (0 = PDO 1).
    pub const fn comm_index(self, n: u8) -> u16 {
        match self {
            PdoDirection::Receive => 0x1400 + n as u16,
            PdoDirection::Transmit => 0x1800 + n as u16,
        }
    }

    /// Index of the mapping parameter of PDO `n` (0 = PDO 1).
    pub const fn mapping_index(self, n: u8) -> u16 {
        match self {
            PdoDirection::Receive => 0x1600 + n as u16,
            PdoDirection::Transmit => 0x1A00 + n as u16,
        }
    }

    /// The direction and PDO number (0 = PDO 1) of a communication or
    /// mapping parameter index, with `true` for a mapping.
    pub const fn of_index(index: u16) -> Option<(PdoDirection, u8, bool)> {
        match index {
            0x1400..=0x14FF => Some((PdoDirection::Receive, (index - 0x1400) as u8, false)),
            0x1600..=0x16FF => Some((PdoDirection::Receive, (index - 0x1600) as u8, true)),
            0x1800..=0x18FF => Some((PdoDirection::Transmit, (index - 0x1800) as u8, false)),
            0x1A00..=0x1AFF => Some((PdoDirection::Transmit, (index - 0x1A00) as u8, true)),
            _ => None,
        }
    }
}

/// The communication parameter of one PDO.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PdoComm {
    /// COB-ID (sub 1): CAN id in bits 0..=10, [`COB_ID_NO_RTR`],
    /// [`COB_ID_INVALID`].
    pub cob_id: u32,
    /// Transmission type (sub 2): 1..=240 = synchronous every n-th SYNC, 254 /
    /// 255 = event-driven.
    pub transmission_type: u8,
    /// Inhibit time (sub 3) in units of 100 us (TPDOs).
    pub inhibit_100us: u16,
    /// Event timer (sub 5) in ms: TPDO period, or RPDO deadline; 0 = off.
    pub event_timer_ms: u16,
}

impl PdoComm {
    /// A valid synchronous PDO (transmission type 1) on `can_id`.
    pub const fn sync(can_id: u16) -> PdoComm {
        PdoComm {
            cob_id: can_id as u32,
            transmission_type: 1,
            inhibit_100us: 0,
            event_timer_ms: 0,
        }
    }

    /// The 11-bit CAN identifier.
    pub const fn can_id(&self) -> u16 {
        (self.cob_id & 0x7FF) as u16
    }

    /// The PDO exists (bit 31 clear).
    pub const fn is_valid(&self) -> bool {
        self.cob_id & COB_ID_INVALID == 0
    }

    /// Reads the communication parameter of PDO `n` out of `od` (subs 3 and
    /// 5 read as 0 where the object does not have them).
    pub fn read_from(
        od: &ObjectDictionary,
        direction: PdoDirection,
        n: u8,
    ) -> Result<PdoComm, PdoError> {
        let index = direction.comm_index(n);
        let optional_u16 = |sub| match od.u16(index, sub) {
            Ok(v) => Ok(v),
            Err(OdError::NoEntry { .. }) => Ok(0),
            Err(e) => Err(e),
        };
        Ok(PdoComm {
            cob_id: od.u32(index, 1)?,
            transmission_type: od.u8(index, 2)?,
            inhibit_100us: optional_u16(3)?,
            event_timer_ms: optional_u16(5)?,
        })
    }
}

/// The SDO writes (index, sub, little-endian bytes) that configure PDO `n` in
/// `direction` to `comm` and `mapping`, in the order drives accept (in
/// PRE-OPERATIONAL): COB-ID with bit 31 set; transmission type; for a TPDO
/// inhibit time (sub 3) and event timer (sub 5), for an RPDO the event timer
/// only when it is not 0 (many RPDO parameters end at sub 2); mapping sub 0 =
/// 0; the entries; sub 0 = count (when not 0); and last the COB-ID as given
/// (skipped when it is itself invalid: the first write already set it).
pub fn remap_writes(
    direction: PdoDirection,
    n: u8,
    comm: &PdoComm,
    mapping: &PdoMapping,
) -> Vec<(u16, u8, Vec<u8>)> {
    let c = direction.comm_index(n);
    let m = direction.mapping_index(n);
    let mut w = vec![
        (c, 1, (comm.cob_id | COB_ID_INVALID).to_le_bytes().to_vec()),
        (c, 2, vec![comm.transmission_type]),
    ];
    match direction {
        PdoDirection::Transmit => {
            w.push((c, 3, comm.inhibit_100us.to_le_bytes().to_vec()));
            w.push((c, 5, comm.event_timer_ms.to_le_bytes().to_vec()));
        }
        PdoDirection::Receive if comm.event_timer_ms != 0 => {
            w.push((c, 5, comm.event_timer_ms.to_le_bytes().to_vec()));
        }
        PdoDirection::Receive => {}
    }
    w.push((m, 0, vec![0]));
    for (i, o) in mapping.entries().iter().enumerate() {
        w.push((m, i as u8 + 1, o.raw().to_le_bytes().to_vec()));
    }
    if !mapping.is_empty() {
        w.push((m, 0, vec![mapping.len() as u8]));
    }
    if comm.is_valid() {
        w.push((c, 1, comm.cob_id.to_le_bytes().to_vec()));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canopen::od::{Access, DataType, Entry, ObjectType};
    use crate::canopen::sdo::ObjectAccess;
    use proptest::prelude::*;

    fn axis_rpdo1() -> PdoMapping {
        PdoMapping::from_raw(&[0x6040_0010, 0x607A_0020]).unwrap()
    }

    #[test]
    fn mapping_entries_are_iiiissll() {
        let o = MappedObject::from_raw(0x6064_0020);
        assert_eq!(o, MappedObject::new(0x6064, 0, 32));
        assert_eq!(o.raw(), 0x6064_0020);
        let o = MappedObject::from_raw(0x9130_0220);
        assert_eq!((o.index, o.sub, o.bits), (0x9130, 2, 32));
        assert_eq!(o.raw(), 0x9130_0220);
    }

    #[test]
    fn mappings_refuse_what_does_not_fit() {
        let m = axis_rpdo1();
        assert_eq!(m.len(), 2);
        assert_eq!(m.total_bits(), 48);
        assert_eq!(m.frame_len(), 6);
        assert_eq!(
            PdoMapping::from_raw(&[0x6064_0020, 0x606C_0020, 0x6041_0010]),
            Err(PdoError::TooLong { bits: 80 })
        );
        assert_eq!(
            PdoMapping::from_raw(&[0x6041_0001]),
            Err(PdoError::UnsupportedBits {
                index: 0x6041,
                sub: 0,
                bits: 1
            })
        );
        assert!(matches!(
            PdoMapping::from_raw(&[0x6041_0000]),
            Err(PdoError::UnsupportedBits { .. })
        ));
        assert_eq!(
            PdoMapping::from_raw(&[0x6060_0008; 9]),
            Err(PdoError::TooManyEntries { count: 9 })
        );
        let mut m = PdoMapping::from_raw(&[0x6060_0008; 8]).unwrap();
        assert_eq!(m.frame_len(), 8);
        assert_eq!(
            m.push(MappedObject::new(0x6060, 0, 8)),
            Err(PdoError::TooManyEntries { count: 9 })
        );
        assert!(PdoMapping::empty().is_empty());
        assert_eq!(PdoMapping::empty().frame_len(), 0);
    }

    #[test]
    fn pack_is_little_endian_in_frame_order() {
        let m = axis_rpdo1();
        let target = -2i32;
        let (data, len) = m.pack(&[0x000F, target as i64 as u64]).unwrap();
        assert_eq!(&data[..len], &[0x0F, 0x00, 0xFE, 0xFF, 0xFF, 0xFF]);
        assert_eq!(
            m.pack(&[1]),
            Err(PdoError::ValueCount {
                expected: 2,
                got: 1
            })
        );
        let mut out = [0u64; 2];
        m.unpack(&data[..len], &mut out).unwrap();
        assert_eq!(out, [0x000F, 0xFFFF_FFFE]);
        assert_eq!(as_i64(out[1], 32), -2);
    }

    #[test]
    fn a_frame_of_the_wrong_length_is_an_error_not_a_panic() {
        let m = axis_rpdo1();
        let mut out = [0u64; 8];
        for len in 0..=8 {
            let data = [0xAAu8; 8];
            let r = m.unpack(&data[..len], &mut out);
            if len == 6 {
                assert_eq!(r, Ok(()));
            } else {
                assert_eq!(
                    r,
                    Err(PdoError::Length {
                        expected: 6,
                        got: len
                    })
                );
            }
        }
        assert_eq!(
            m.unpack(&[0; 6], &mut out[..1]),
            Err(PdoError::ValueCount {
                expected: 2,
                got: 1
            })
        );
        // An empty mapping takes an empty frame only.
        assert_eq!(PdoMapping::empty().unpack(&[], &mut out), Ok(()));
        assert!(PdoMapping::empty().unpack(&[0], &mut out).is_err());
    }

    #[test]
    fn sign_extension() {
        assert_eq!(as_i64(0xFFFF, 16), -1);
        assert_eq!(as_i64(0x7FFF, 16), 32767);
        assert_eq!(as_i64(0x8000, 16), -32768);
        assert_eq!(as_i64(0xFD, 8), -3);
        assert_eq!(as_i64(0x8000_0000, 32), i32::MIN as i64);
        assert_eq!(as_i64(u64::MAX, 64), -1);
        assert_eq!(as_i64(0x80_0000, 24), -(1 << 23));
    }

    fn mapping_strategy() -> impl Strategy<Value = Vec<MappedObject>> {
        prop::collection::vec((0x2000u16..0xA000, any::<u8>(), 1u8..=8), 0..=8).prop_map(|v| {
            let mut room = 8u8;
            v.into_iter()
                .filter_map(|(index, sub, bytes)| {
                    let b = bytes.min(room);
                    if b == 0 {
                        return None;
                    }
                    room -= b;
                    Some(MappedObject::new(index, sub, b * 8))
                })
                .collect()
        })
    }

    proptest! {
        #[test]
        fn pack_then_unpack_gives_the_values_back(
            objects in mapping_strategy(),
            values in prop::collection::vec(any::<u64>(), 8),
        ) {
            let m = PdoMapping::new(&objects).unwrap();
            let values = &values[..m.len()];
            let (data, len) = m.pack(values).unwrap();
            prop_assert_eq!(len, m.frame_len());
            let mut out = [0u64; 8];
            m.unpack(&data[..len], &mut out).unwrap();
            for (o, (&v, &got)) in objects.iter().zip(values.iter().zip(out.iter())) {
                let mask = if o.bits == 64 { u64::MAX } else { (1u64 << o.bits) - 1 };
                prop_assert_eq!(got, v & mask);
            }
            // The raw form round-trips too.
            let raw: Vec<u32> = m.entries().iter().map(|o| o.raw()).collect();
            prop_assert_eq!(PdoMapping::from_raw(&raw).unwrap(), m);
        }

        #[test]
        fn signed_values_survive_with_sign_extension(a in any::<i16>(), b in any::<i32>(), c in any::<i8>()) {
            let m = PdoMapping::from_raw(&[0x6077_0010, 0x6064_0020, 0x6061_0008]).unwrap();
            let (data, len) = m.pack(&[a as i64 as u64, b as i64 as u64, c as i64 as u64]).unwrap();
            prop_assert_eq!(len, 7);
            let mut out = [0u64; 3];
            m.unpack(&data[..len], &mut out).unwrap();
            prop_assert_eq!(as_i64(out[0], 16), a as i64);
            prop_assert_eq!(as_i64(out[1], 32), b as i64);
            prop_assert_eq!(as_i64(out[2], 8), c as i64);
            prop_assert_eq!(&data[..2], &a.to_le_bytes()[..]);
            prop_assert_eq!(&data[2..6], &b.to_le_bytes()[..]);
        }
    }

    #[test]
    fn indices_by_direction() {
        assert_eq!(PdoDirection::Receive.comm_index(0), 0x1400);
        assert_eq!(PdoDirection::Receive.mapping_index(1), 0x1601);
        assert_eq!(PdoDirection::Transmit.comm_index(2), 0x1802);
        assert_eq!(PdoDirection::Transmit.mapping_index(0), 0x1A00);
        assert_eq!(
            PdoDirection::of_index(0x1A01),
            Some((PdoDirection::Transmit, 1, true))
        );
        assert_eq!(
            PdoDirection::of_index(0x1400),
            Some((PdoDirection::Receive, 0, false))
        );
        assert_eq!(PdoDirection::of_index(0x1000), None);
    }

    #[test]
    fn remapping_follows_the_safe_order() {
        let comm = PdoComm::sync(0x181);
        let m = PdoMapping::from_raw(&[0x6041_0010, 0x6064_0020, 0x6077_0010]).unwrap();
        let w = remap_writes(PdoDirection::Transmit, 0, &comm, &m);
        let expect: Vec<(u16, u8, Vec<u8>)> = vec![
            (0x1800, 1, 0x8000_0181u32.to_le_bytes().to_vec()),
            (0x1800, 2, vec![1]),
            (0x1800, 3, vec![0, 0]),
            (0x1800, 5, vec![0, 0]),
            (0x1A00, 0, vec![0]),
            (0x1A00, 1, 0x6041_0010u32.to_le_bytes().to_vec()),
            (0x1A00, 2, 0x6064_0020u32.to_le_bytes().to_vec()),
            (0x1A00, 3, 0x6077_0010u32.to_le_bytes().to_vec()),
            (0x1A00, 0, vec![3]),
            (0x1800, 1, 0x181u32.to_le_bytes().to_vec()),
        ];
        assert_eq!(w, expect);
        // An RPDO without deadline and an invalid, empty PDO.
        let comm = PdoComm {
            cob_id: 0x8000_0302,
            ..PdoComm::sync(0)
        };
        let w = remap_writes(PdoDirection::Receive, 1, &comm, &PdoMapping::empty());
        assert_eq!(
            w,
            vec![
                (0x1401, 1, 0x8000_0302u32.to_le_bytes().to_vec()),
                (0x1401, 2, vec![1]),
                (0x1601, 0, vec![0]),
            ]
        );
        let comm = PdoComm {
            event_timer_ms: 20,
            ..PdoComm::sync(0x202)
        };
        let w = remap_writes(PdoDirection::Receive, 0, &comm, &axis_rpdo1());
        assert_eq!(w[2], (0x1400, 5, 20u16.to_le_bytes().to_vec()));
        assert_eq!(
            w.last().unwrap(),
            &(0x1400, 1, 0x202u32.to_le_bytes().to_vec())
        );
    }

    fn device_od() -> ObjectDictionary {
        let mut od = ObjectDictionary::new();
        od.add_var(
            Entry::new(0x6040, 0, "Controlword", DataType::Unsigned16, Access::Rw).mappable(),
        )
        .unwrap();
        od.add_var(
            Entry::new(
                0x607A,
                0,
                "Target position",
                DataType::Integer32,
                Access::Rw,
            )
            .mappable(),
        )
        .unwrap();
        od.add_var(Entry::new(
            0x6065,
            0,
            "Following error window",
            DataType::Unsigned32,
            Access::Rw,
        ))
        .unwrap();
        od.add_object(0x1600, "RPDO1 mapping", ObjectType::Record)
            .unwrap();
        od.add_entry(
            Entry::new(0x1600, 0, "count", DataType::Unsigned8, Access::Rw).with_default(&[2]),
        )
        .unwrap();
        for (sub, raw) in [(1u8, 0x6040_0010u32), (2, 0x607A_0020)] {
            od.add_entry(
                Entry::new(0x1600, sub, "entry", DataType::Unsigned32, Access::Rw)
                    .with_default(&raw.to_le_bytes()),
            )
            .unwrap();
        }
        od.add_object(0x1400, "RPDO1 comm", ObjectType::Record)
            .unwrap();
        od.add_entry(
            Entry::new(0x1400, 0, "count", DataType::Unsigned8, Access::Ro).with_default(&[2]),
        )
        .unwrap();
        od.add_entry(
            Entry::new(0x1400, 1, "COB-ID", DataType::Unsigned32, Access::Rw)
                .with_default(&0x201u32.to_le_bytes()),
        )
        .unwrap();
        od.add_entry(
            Entry::new(0x1400, 2, "type", DataType::Unsigned8, Access::Rw).with_default(&[1]),
        )
        .unwrap();
        od
    }

    #[test]
    fn read_from_checks_the_mapped_objects() {
        let mut od = device_od();
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 0),
            Ok(axis_rpdo1())
        );
        assert_eq!(
            PdoComm::read_from(&od, PdoDirection::Receive, 0),
            Ok(PdoComm::sync(0x201))
        );
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 1),
            Err(PdoError::Od(OdError::NoObject { index: 0x1601 }))
        );
        od.write(0x1600, 2, &0x607A_0010u32.to_le_bytes()).unwrap();
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 0),
            Err(PdoError::SizeMismatch {
                index: 0x607A,
                sub: 0,
                bits: 16,
                object_bits: 32
            })
        );
        od.write(0x1600, 2, &0x6065_0020u32.to_le_bytes()).unwrap();
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 0),
            Err(PdoError::NotMappable {
                index: 0x6065,
                sub: 0
            })
        );
        od.write(0x1600, 2, &0x6066_0020u32.to_le_bytes()).unwrap();
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 0),
            Err(PdoError::MissingObject {
                index: 0x6066,
                sub: 0
            })
        );
        od.write(0x1600, 2, &0x607A_0020u32.to_le_bytes()).unwrap();
        od.write(0x1600, 0, &[3]).unwrap();
        assert_eq!(
            PdoMapping::read_from(&od, PdoDirection::Receive, 0),
            Err(PdoError::Od(OdError::NoEntry {
                index: 0x1600,
                sub: 3
            }))
        );
    }

    #[test]
    fn pack_from_and_unpack_into_the_dictionary_do_not_allocate() {
        let mut od = device_od();
        let m = axis_rpdo1();
        let mut frame = [0u8; 6];
        frame[..2].copy_from_slice(&0x000Fu16.to_le_bytes());
        frame[2..].copy_from_slice(&(-123_456i32).to_le_bytes());
        let before = hisrig_alloc_count::count();
        for _ in 0..100 {
            m.unpack_into(&frame, &mut od).unwrap();
            let (data, len) = m.pack_from(&od).unwrap();
            assert_eq!(&data[..len], &frame);
            assert!(m.unpack_into(&frame[..5], &mut od).is_err());
        }
        assert_eq!(hisrig_alloc_count::count(), before);
        assert_eq!(od.u16(0x6040, 0), Ok(0x000F));
        assert_eq!(od.i32(0x607A, 0), Ok(-123_456));
    }
}
