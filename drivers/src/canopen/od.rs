//! The object dictionary (CiA 301 §7.4): every entry of a node by index and
//! sub-index, with its data type, access, PDO mappability, default, current
//! value and limits, and SDO-style access ([`ObjectAccess`]) that refuses with
//! the abort code a CiA 301 server sends.
//!
//! Values are stored as their little-endian bytes. A fixed-size value keeps a
//! buffer of exactly its size, so reading it, writing it through
//! [`ObjectAccess::write`], the typed setters or
//! [`ObjectDictionary::set_value_unchecked`] never allocates: the simulated
//! drive may do so on its real-time path.

use std::fmt;

use thiserror::Error;

use crate::canopen::sdo::{AbortCode, ObjectAccess};

/// A CiA 301 basic data type (the DataType codes of CiA 301 table 44 that an
/// EDS may use for a variable).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum DataType {
    /// BOOLEAN (0x0001): one byte, 0 or 1.
    Boolean,
    /// INTEGER8 (0x0002).
    Integer8,
    /// INTEGER16 (0x0003).
    Integer16,
    /// INTEGER32 (0x0004).
    Integer32,
    /// INTEGER64 (0x0015).
    Integer64,
    /// UNSIGNED8 (0x0005).
    Unsigned8,
    /// UNSIGNED16 (0x0006).
    Unsigned16,
    /// UNSIGNED32 (0x0007).
    Unsigned32,
    /// UNSIGNED64 (0x001B).
    Unsigned64,
    /// REAL32 (0x0008), IEEE 754 single precision.
    Real32,
    /// REAL64 (0x0011), IEEE 754 double precision.
    Real64,
    /// VISIBLE_STRING (0x0009): bytes 0x00 or 0x20..=0x7E, any length.
    VisibleString,
    /// OCTET_STRING (0x000A): any bytes, any length.
    OctetString,
    /// DOMAIN (0x000F): any bytes, any length.
    Domain,
}

impl DataType {
    /// Every data type this dictionary supports.
    pub const ALL: [DataType; 14] = [
        DataType::Boolean,
        DataType::Integer8,
        DataType::Integer16,
        DataType::Integer32,
        DataType::Integer64,
        DataType::Unsigned8,
        DataType::Unsigned16,
        DataType::Unsigned32,
        DataType::Unsigned64,
        DataType::Real32,
        DataType::Real64,
        DataType::VisibleString,
        DataType::OctetString,
        DataType::Domain,
    ];

    /// The CiA 301 data type code (the object index of its definition).
    pub const fn code(self) -> u16 {
        match self {
            DataType::Boolean => 0x0001,
            DataType::Integer8 => 0x0002,
            DataType::Integer16 => 0x0003,
            DataType::Integer32 => 0x0004,
            DataType::Unsigned8 => 0x0005,
            DataType::Unsigned16 => 0x0006,
            DataType::Unsigned32 => 0x0007,
            DataType::Real32 => 0x0008,
            DataType::VisibleString => 0x0009,
            DataType::OctetString => 0x000A,
            DataType::Domain => 0x000F,
            DataType::Real64 => 0x0011,
            DataType::Integer64 => 0x0015,
            DataType::Unsigned64 => 0x001B,
        }
    }

    /// The data type with CiA 301 code `code`, if this dictionary supports it.
    pub const fn from_code(code: u16) -> Option<DataType> {
        Some(match code {
            0x0001 => DataType::Boolean,
            0x0002 => DataType::Integer8,
            0x0003 => DataType::Integer16,
            0x0004 => DataType::Integer32,
            0x0005 => DataType::Unsigned8,
            0x0006 => DataType::Unsigned16,
            0x0007 => DataType::Unsigned32,
            0x0008 => DataType::Real32,
            0x0009 => DataType::VisibleString,
            0x000A => DataType::OctetString,
            0x000F => DataType::Domain,
            0x0011 => DataType::Real64,
            0x0015 => DataType::Integer64,
            0x001B => DataType::Unsigned64,
            _ => return None,
        })
    }

    /// Size of a value in bytes; `None` for the variable-length types
    /// (VISIBLE_STRING, OCTET_STRING, DOMAIN).
    pub const fn size_bytes(self) -> Option<usize> {
        match self {
            DataType::Boolean | DataType::Integer8 | DataType::Unsigned8 => Some(1),
            DataType::Integer16 | DataType::Unsigned16 => Some(2),
            DataType::Integer32 | DataType::Unsigned32 | DataType::Real32 => Some(4),
            DataType::Integer64 | DataType::Unsigned64 | DataType::Real64 => Some(8),
            DataType::VisibleString | DataType::OctetString | DataType::Domain => None,
        }
    }

    /// INTEGER8..INTEGER64.
    pub const fn is_signed_integer(self) -> bool {
        matches!(
            self,
            DataType::Integer8 | DataType::Integer16 | DataType::Integer32 | DataType::Integer64
        )
    }

    /// BOOLEAN and UNSIGNED8..UNSIGNED64.
    pub const fn is_unsigned_integer(self) -> bool {
        matches!(
            self,
            DataType::Boolean
                | DataType::Unsigned8
                | DataType::Unsigned16
                | DataType::Unsigned32
                | DataType::Unsigned64
        )
    }

    /// REAL32 and REAL64.
    pub const fn is_real(self) -> bool {
        matches!(self, DataType::Real32 | DataType::Real64)
    }

    /// The CiA 301 name ("UNSIGNED16").
    pub const fn name(self) -> &'static str {
        match self {
            DataType::Boolean => "BOOLEAN",
            DataType::Integer8 => "INTEGER8",
            DataType::Integer16 => "INTEGER16",
            DataType::Integer32 => "INTEGER32",
            DataType::Integer64 => "INTEGER64",
            DataType::Unsigned8 => "UNSIGNED8",
            DataType::Unsigned16 => "UNSIGNED16",
            DataType::Unsigned32 => "UNSIGNED32",
            DataType::Unsigned64 => "UNSIGNED64",
            DataType::Real32 => "REAL32",
            DataType::Real64 => "REAL64",
            DataType::VisibleString => "VISIBLE_STRING",
            DataType::OctetString => "OCTET_STRING",
            DataType::Domain => "DOMAIN",
        }
    }

    /// An all-zero value of this type: `size_bytes` zero bytes, or empty.
    pub fn zero_value(self) -> Vec<u8> {
        vec![0; self.size_bytes().unwrap_or(0)]
    }
}

impl fmt::Display for DataType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Access of an entry as CiA 306 spells it in AccessType.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Access {
    /// `ro`: read only (the device may change it).
    Ro,
    /// `wo`: write only.
    Wo,
    /// `rw`: read and write.
    Rw,
    /// `rwr`: read and write, mapped into TPDOs (process input).
    Rwr,
    /// `rww`: read and write, mapped from RPDOs (process output).
    Rww,
    /// `const`: read only, never changes.
    Const,
}

impl Access {
    /// The access spelled `text` (case-insensitive, surrounding blanks ignored).
    pub fn from_eds(text: &str) -> Option<Access> {
        let t = text.trim();
        [
            ("ro", Access::Ro),
            ("wo", Access::Wo),
            ("rw", Access::Rw),
            ("rwr", Access::Rwr),
            ("rww", Access::Rww),
            ("const", Access::Const),
        ]
        .into_iter()
        .find(|(s, _)| t.eq_ignore_ascii_case(s))
        .map(|(_, a)| a)
    }

    /// The CiA 306 spelling (`ro`, `wo`, `rw`, `rwr`, `rww`, `const`).
    pub const fn as_eds(self) -> &'static str {
        match self {
            Access::Ro => "ro",
            Access::Wo => "wo",
            Access::Rw => "rw",
            Access::Rwr => "rwr",
            Access::Rww => "rww",
            Access::Const => "const",
        }
    }

    /// An SDO upload (read) is allowed.
    pub const fn readable(self) -> bool {
        !matches!(self, Access::Wo)
    }

    /// An SDO download (write) is allowed.
    pub const fn writable(self) -> bool {
        matches!(self, Access::Wo | Access::Rw | Access::Rwr | Access::Rww)
    }
}

impl fmt::Display for Access {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_eds())
    }
}

/// The object code of an object (CiA 301 table 42; ObjectType in CiA 306).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjectType {
    /// VAR (0x7): a single value at sub-index 0.
    Var,
    /// ARRAY (0x8): sub 0 = highest sub-index, sub-indices of one type.
    Array,
    /// RECORD (0x9): sub 0 = highest sub-index, sub-indices of any type.
    Record,
}

impl ObjectType {
    /// The CiA 301 object code (7, 8, 9).
    pub const fn code(self) -> u8 {
        match self {
            ObjectType::Var => 0x7,
            ObjectType::Array => 0x8,
            ObjectType::Record => 0x9,
        }
    }
}

/// One object (one index): its name and object type; its entries are the
/// dictionary's [`Entry`]s with this index.
#[derive(Debug, Clone, PartialEq)]
pub struct Object {
    /// The index.
    pub index: u16,
    /// ParameterName of the object.
    pub name: String,
    /// VAR, ARRAY or RECORD.
    pub object_type: ObjectType,
}

/// One entry (index, sub-index) of the dictionary.
///
/// For a fixed-size data type `default`, `value` and the limits hold exactly
/// `data_type.size_bytes()` bytes; [`ObjectDictionary::add_entry`] refuses
/// others. `index` and `sub` must not be changed through
/// [`ObjectDictionary::get_mut`].
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// The index.
    pub index: u16,
    /// The sub-index (0 for a VAR).
    pub sub: u8,
    /// ParameterName of the entry.
    pub name: String,
    /// The data type.
    pub data_type: DataType,
    /// The SDO access.
    pub access: Access,
    /// May be mapped into a PDO.
    pub pdo_mappable: bool,
    /// The default value (little-endian bytes).
    pub default: Vec<u8>,
    /// The current value (little-endian bytes).
    pub value: Vec<u8>,
    /// The lowest value an SDO write may set (same encoding as `value`).
    pub low_limit: Option<Vec<u8>>,
    /// The highest value an SDO write may set (same encoding as `value`).
    pub high_limit: Option<Vec<u8>>,
}

impl Entry {
    /// An entry with an all-zero (or empty) default and value, not mappable,
    /// without limits.
    pub fn new(
        index: u16,
        sub: u8,
        name: impl Into<String>,
        data_type: DataType,
        access: Access,
    ) -> Entry {
        Entry {
            index,
            sub,
            name: name.into(),
            data_type,
            access,
            pdo_mappable: false,
            default: data_type.zero_value(),
            value: data_type.zero_value(),
            low_limit: None,
            high_limit: None,
        }
    }

    /// Sets the default and the current value to `bytes`.
    pub fn with_default(mut self, bytes: &[u8]) -> Entry {
        self.default = bytes.to_vec();
        self.value = bytes.to_vec();
        self
    }

    /// Marks the entry PDO-mappable.
    pub fn mappable(mut self) -> Entry {
        self.pdo_mappable = true;
        self
    }

    /// Sets the limits (`None` = unlimited on that side).
    pub fn with_limits(mut self, low: Option<&[u8]>, high: Option<&[u8]>) -> Entry {
        self.low_limit = low.map(<[u8]>::to_vec);
        self.high_limit = high.map(<[u8]>::to_vec);
        self
    }

    /// Size of the value in bits when the type is fixed-size.
    pub fn bits(&self) -> Option<u16> {
        self.data_type.size_bytes().map(|n| n as u16 * 8)
    }

    /// Checks `data` as a new value as an SDO download would, except for
    /// access: length of a fixed-size type, BOOLEAN 0 or 1, VISIBLE_STRING
    /// characters, limits. Never allocates.
    pub fn check_value(&self, data: &[u8]) -> Result<(), AbortCode> {
        check_value(self, data)
    }
}

/// Why a dictionary operation (other than SDO access) failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum OdError {
    /// No object at this index.
    #[error("object 0x{index:04X} does not exist")]
    NoObject {
        /// The index.
        index: u16,
    },
    /// The object exists but not this sub-index.
    #[error("0x{index:04X} sub {sub} does not exist")]
    NoEntry {
        /// The index.
        index: u16,
        /// The sub-index.
        sub: u8,
    },
    /// A typed access of the wrong type.
    #[error("0x{index:04X} sub {sub} is {actual}, not {requested}")]
    WrongType {
        /// The index.
        index: u16,
        /// The sub-index.
        sub: u8,
        /// The entry's data type.
        actual: DataType,
        /// The type the caller asked for.
        requested: DataType,
    },
    /// A value of the wrong length for a fixed-size type, or a raw access to a
    /// variable-length type.
    #[error("0x{index:04X} sub {sub} ({data_type}) cannot hold {len} bytes")]
    WrongLength {
        /// The index.
        index: u16,
        /// The sub-index.
        sub: u8,
        /// The entry's data type.
        data_type: DataType,
        /// The length offered.
        len: usize,
    },
    /// The write was refused as an SDO download would be.
    #[error("0x{index:04X} sub {sub}: write refused ({code})")]
    Refused {
        /// The index.
        index: u16,
        /// The sub-index.
        sub: u8,
        /// The abort code an SDO server would send.
        code: AbortCode,
    },
    /// An object or entry added twice.
    #[error("0x{index:04X} sub {sub} is defined twice")]
    Duplicate {
        /// The index.
        index: u16,
        /// The sub-index (0 for the object itself).
        sub: u8,
    },
    /// A VAR object can only have sub-index 0.
    #[error("0x{index:04X} is a VAR: sub {sub} is not allowed")]
    SubOfVar {
        /// The index.
        index: u16,
        /// The sub-index.
        sub: u8,
    },
}

/// A number decoded from an entry's bytes, for limit checks.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
enum Num {
    Int(i128),
    Real(f64),
}

fn le_u64(bytes: &[u8]) -> u64 {
    let mut b = [0u8; 8];
    let n = bytes.len().min(8);
    b[..n].copy_from_slice(&bytes[..n]);
    u64::from_le_bytes(b)
}

fn decode_num(data_type: DataType, bytes: &[u8]) -> Option<Num> {
    let size = data_type.size_bytes()?;
    if bytes.len() != size {
        return None;
    }
    let raw = le_u64(bytes);
    Some(match data_type {
        DataType::Real32 => Num::Real(f32::from_bits(raw as u32) as f64),
        DataType::Real64 => Num::Real(f64::from_bits(raw)),
        t if t.is_signed_integer() => Num::Int(as_i64(raw, size as u8 * 8) as i128),
        _ => Num::Int(raw as i128),
    })
}

/// Checks `data` as a new value of `entry` (length, type, limits) without
/// looking at access. CiA 301 abort codes.
fn check_value(entry: &Entry, data: &[u8]) -> Result<(), AbortCode> {
    match entry.data_type.size_bytes() {
        Some(n) if data.len() > n => return Err(AbortCode::LENGTH_TOO_HIGH),
        Some(n) if data.len() < n => return Err(AbortCode::LENGTH_TOO_LOW),
        _ => {}
    }
    match entry.data_type {
        DataType::Boolean if data[0] > 1 => return Err(AbortCode::INVALID_VALUE),
        // VISIBLE_CHAR is 0x00 or 0x20..=0x7E: anything else is not this type.
        DataType::VisibleString if data.iter().any(|&b| b != 0 && !(0x20..=0x7E).contains(&b)) => {
            return Err(AbortCode::LENGTH_MISMATCH)
        }
        _ => {}
    }
    if entry.low_limit.is_some() || entry.high_limit.is_some() {
        let v = decode_num(entry.data_type, data);
        let limit = |l: &Option<Vec<u8>>| l.as_deref().and_then(|b| decode_num(entry.data_type, b));
        if let (Some(v), Some(hi)) = (v, limit(&entry.high_limit)) {
            if v > hi {
                return Err(AbortCode::VALUE_TOO_HIGH);
            }
        }
        if let (Some(v), Some(lo)) = (v, limit(&entry.low_limit)) {
            if v < lo {
                return Err(AbortCode::VALUE_TOO_LOW);
            }
        }
    }
    Ok(())
}

/// Stores `data`, reusing the buffer when the length is unchanged.
fn store(value: &mut Vec<u8>, data: &[u8]) {
    if value.len() == data.len() {
        value.copy_from_slice(data);
    } else {
        value.clear();
        value.extend_from_slice(data);
    }
}

/// The object dictionary of one node: objects and entries ordered by
/// (index, sub-index).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ObjectDictionary {
    objects: Vec<Object>,
    entries: Vec<Entry>,
}

macro_rules! typed_access {
    ($($get:ident, $set:ident, $t:ty, $dt:expr;)*) => {
        $(
            #[doc = concat!("The value of `index`/`sub` as `", stringify!($t), "`; the entry must be ", stringify!($dt), ".")]
            pub fn $get(&self, index: u16, sub: u8) -> Result<$t, OdError> {
                let b = self.fixed::<{ std::mem::size_of::<$t>() }>(index, sub, $dt)?;
                Ok(<$t>::from_le_bytes(b))
            }

            #[doc = concat!("Writes `value` (`", stringify!($t), "`) to `index`/`sub` with the checks of an SDO download (access, limits); the entry must be ", stringify!($dt), ".")]
            pub fn $set(&mut self, index: u16, sub: u8, value: $t) -> Result<(), OdError> {
                self.check_type(index, sub, $dt)?;
                self.write(index, sub, &value.to_le_bytes())
                    .map_err(|code| OdError::Refused { index, sub, code })
            }
        )*
    };
}

impl ObjectDictionary {
    /// An empty dictionary.
    pub fn new() -> ObjectDictionary {
        ObjectDictionary::default()
    }

    fn object_pos(&self, index: u16) -> Result<usize, usize> {
        self.objects.binary_search_by_key(&index, |o| o.index)
    }

    fn entry_pos(&self, index: u16, sub: u8) -> Result<usize, usize> {
        self.entries
            .binary_search_by_key(&(index, sub), |e| (e.index, e.sub))
    }

    /// The error for a missing `index`/`sub`.
    fn missing(&self, index: u16, sub: u8) -> OdError {
        if self.object_pos(index).is_ok() {
            OdError::NoEntry { index, sub }
        } else {
            OdError::NoObject { index }
        }
    }

    /// The abort code for a missing `index`/`sub`.
    fn missing_abort(&self, index: u16, sub: u8) -> AbortCode {
        match self.missing(index, sub) {
            OdError::NoEntry { .. } => AbortCode::SUB_INDEX_DOES_NOT_EXIST,
            _ => AbortCode::OBJECT_DOES_NOT_EXIST,
        }
    }

    /// Adds an object (its entries follow with [`add_entry`](Self::add_entry)).
    pub fn add_object(
        &mut self,
        index: u16,
        name: impl Into<String>,
        object_type: ObjectType,
    ) -> Result<(), OdError> {
        match self.object_pos(index) {
            Ok(_) => Err(OdError::Duplicate { index, sub: 0 }),
            Err(pos) => {
                self.objects.insert(
                    pos,
                    Object {
                        index,
                        name: name.into(),
                        object_type,
                    },
                );
                Ok(())
            }
        }
    }

    /// Adds an entry to its object (which must exist; a VAR only has sub 0).
    /// Fixed-size types need values and limits of exactly their size.
    pub fn add_entry(&mut self, entry: Entry) -> Result<(), OdError> {
        let (index, sub) = (entry.index, entry.sub);
        let object = match self.object_pos(index) {
            Ok(pos) => &self.objects[pos],
            Err(_) => return Err(OdError::NoObject { index }),
        };
        if object.object_type == ObjectType::Var && sub != 0 {
            return Err(OdError::SubOfVar { index, sub });
        }
        if let Some(n) = entry.data_type.size_bytes() {
            let lens = [
                Some(entry.default.len()),
                Some(entry.value.len()),
                entry.low_limit.as_ref().map(Vec::len),
                entry.high_limit.as_ref().map(Vec::len),
            ];
            if let Some(len) = lens.into_iter().flatten().find(|&l| l != n) {
                return Err(OdError::WrongLength {
                    index,
                    sub,
                    data_type: entry.data_type,
                    len,
                });
            }
        }
        match self.entry_pos(index, sub) {
            Ok(_) => Err(OdError::Duplicate { index, sub }),
            Err(pos) => {
                self.entries.insert(pos, entry);
                Ok(())
            }
        }
    }

    /// Adds a VAR object named like `entry` and the entry (sub 0).
    pub fn add_var(&mut self, entry: Entry) -> Result<(), OdError> {
        if entry.sub != 0 {
            return Err(OdError::SubOfVar {
                index: entry.index,
                sub: entry.sub,
            });
        }
        if self.object_pos(entry.index).is_ok() {
            return Err(OdError::Duplicate {
                index: entry.index,
                sub: 0,
            });
        }
        // Check the entry before adding the object, so a refusal adds nothing.
        let mut probe = ObjectDictionary::new();
        probe.add_object(entry.index, entry.name.clone(), ObjectType::Var)?;
        probe.add_entry(entry.clone())?;
        self.add_object(entry.index, entry.name.clone(), ObjectType::Var)?;
        self.add_entry(entry)
    }

    /// The object at `index`.
    pub fn object(&self, index: u16) -> Option<&Object> {
        self.object_pos(index).ok().map(|p| &self.objects[p])
    }

    /// Every object, by index.
    pub fn objects(&self) -> &[Object] {
        &self.objects
    }

    /// Every entry, by (index, sub).
    pub fn entries(&self) -> &[Entry] {
        &self.entries
    }

    /// The entries of object `index`, by sub-index (empty if none).
    pub fn subs(&self, index: u16) -> &[Entry] {
        let lo = self.entries.partition_point(|e| e.index < index);
        let hi = self.entries.partition_point(|e| e.index <= index);
        &self.entries[lo..hi]
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// No entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The entry `index`/`sub`.
    pub fn get(&self, index: u16, sub: u8) -> Option<&Entry> {
        self.entry_pos(index, sub).ok().map(|p| &self.entries[p])
    }

    /// The entry `index`/`sub`, mutable (do not change its index or sub, nor
    /// the length of a fixed-size value).
    pub fn get_mut(&mut self, index: u16, sub: u8) -> Option<&mut Entry> {
        match self.entry_pos(index, sub) {
            Ok(p) => Some(&mut self.entries[p]),
            Err(_) => None,
        }
    }

    fn entry(&self, index: u16, sub: u8) -> Result<&Entry, OdError> {
        self.get(index, sub).ok_or_else(|| self.missing(index, sub))
    }

    fn check_type(&self, index: u16, sub: u8, requested: DataType) -> Result<&Entry, OdError> {
        let e = self.entry(index, sub)?;
        if e.data_type != requested {
            return Err(OdError::WrongType {
                index,
                sub,
                actual: e.data_type,
                requested,
            });
        }
        Ok(e)
    }

    fn fixed<const N: usize>(&self, index: u16, sub: u8, dt: DataType) -> Result<[u8; N], OdError> {
        let e = self.check_type(index, sub, dt)?;
        e.value
            .as_slice()
            .try_into()
            .map_err(|_| OdError::WrongLength {
                index,
                sub,
                data_type: dt,
                len: e.value.len(),
            })
    }

    typed_access! {
        u8, set_u8, u8, DataType::Unsigned8;
        u16, set_u16, u16, DataType::Unsigned16;
        u32, set_u32, u32, DataType::Unsigned32;
        u64, set_u64, u64, DataType::Unsigned64;
        i8, set_i8, i8, DataType::Integer8;
        i16, set_i16, i16, DataType::Integer16;
        i32, set_i32, i32, DataType::Integer32;
        i64, set_i64, i64, DataType::Integer64;
        f32, set_f32, f32, DataType::Real32;
        f64, set_f64, f64, DataType::Real64;
    }

    /// The value of a BOOLEAN entry.
    pub fn bool(&self, index: u16, sub: u8) -> Result<bool, OdError> {
        let [b] = self.fixed::<1>(index, sub, DataType::Boolean)?;
        Ok(b != 0)
    }

    /// Writes a BOOLEAN entry with the checks of an SDO download.
    pub fn set_bool(&mut self, index: u16, sub: u8, value: bool) -> Result<(), OdError> {
        self.check_type(index, sub, DataType::Boolean)?;
        self.write(index, sub, &[value as u8])
            .map_err(|code| OdError::Refused { index, sub, code })
    }

    /// The value of a VISIBLE_STRING entry, up to a terminating NUL if any.
    pub fn visible_string(&self, index: u16, sub: u8) -> Result<&str, OdError> {
        let e = self.check_type(index, sub, DataType::VisibleString)?;
        let end = e
            .value
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(e.value.len());
        std::str::from_utf8(&e.value[..end]).map_err(|_| OdError::WrongLength {
            index,
            sub,
            data_type: e.data_type,
            len: e.value.len(),
        })
    }

    /// Sets the value of `index`/`sub` as the device itself does (statusword,
    /// position actual): no access or limit check, but the entry must exist
    /// and a fixed-size value must have its size. Never allocates for a
    /// fixed-size entry.
    pub fn set_value_unchecked(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), OdError> {
        let pos = self
            .entry_pos(index, sub)
            .map_err(|_| self.missing(index, sub))?;
        let e = &mut self.entries[pos];
        if e.data_type.size_bytes().is_some_and(|n| n != data.len()) {
            return Err(OdError::WrongLength {
                index,
                sub,
                data_type: e.data_type,
                len: data.len(),
            });
        }
        store(&mut e.value, data);
        Ok(())
    }

    /// The value of a fixed-size entry as a raw little-endian number
    /// (zero-extended; see [`as_i64`] for signed types),
    /// regardless of access: what a TPDO carries.
    pub fn read_raw(&self, index: u16, sub: u8) -> Result<u64, OdError> {
        let e = self.entry(index, sub)?;
        if e.data_type.size_bytes().is_none() {
            return Err(OdError::WrongLength {
                index,
                sub,
                data_type: e.data_type,
                len: e.value.len(),
            });
        }
        Ok(le_u64(&e.value))
    }

    /// Sets a fixed-size entry from the low bytes of `raw` (what an RPDO
    /// carries), with no access or limit check. Never allocates.
    pub fn set_raw_unchecked(&mut self, index: u16, sub: u8, raw: u64) -> Result<(), OdError> {
        let e = self.entry(index, sub)?;
        let Some(n) = e.data_type.size_bytes() else {
            return Err(OdError::WrongLength {
                index,
                sub,
                data_type: e.data_type,
                len: 8,
            });
        };
        let bytes = raw.to_le_bytes();
        self.set_value_unchecked(index, sub, &bytes[..n])
    }

    /// Puts every entry back to its default (as a reset node does).
    pub fn reset_to_defaults(&mut self) {
        for e in &mut self.entries {
            let Entry { default, value, .. } = e;
            store(value, default);
        }
    }
}

impl ObjectAccess for ObjectDictionary {
    /// Aborts 0x06020000 (no object), 0x06090011 (no sub-index), 0x06010001
    /// (write-only) and 0x05040005 (out of memory: `out` shorter than the
    /// value).
    fn read(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, AbortCode> {
        let pos = self
            .entry_pos(index, sub)
            .map_err(|_| self.missing_abort(index, sub))?;
        let e = &self.entries[pos];
        if !e.access.readable() {
            return Err(AbortCode::READ_OF_WRITE_ONLY);
        }
        let n = e.value.len();
        let Some(dst) = out.get_mut(..n) else {
            return Err(AbortCode::OUT_OF_MEMORY);
        };
        dst.copy_from_slice(&e.value);
        Ok(n)
    }

    /// Aborts 0x06020000 / 0x06090011 (does not exist), 0x06010002 (ro or
    /// const), 0x06070012 / 0x06070013 (longer / shorter than a fixed-size
    /// type), 0x06070010 (bytes a VISIBLE_STRING cannot hold), 0x06090030
    /// (BOOLEAN other than 0 or 1), 0x06090031 / 0x06090032 (above HighLimit /
    /// below LowLimit). Never allocates for a fixed-size entry.
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
        let pos = self
            .entry_pos(index, sub)
            .map_err(|_| self.missing_abort(index, sub))?;
        let e = &mut self.entries[pos];
        if !e.access.writable() {
            return Err(AbortCode::WRITE_OF_READ_ONLY);
        }
        check_value(e, data)?;
        store(&mut e.value, data);
        Ok(())
    }
}

/// Sign-extends the low `bits` of `raw` (an unpacked INTEGER8/16/32/64).
pub const fn as_i64(raw: u64, bits: u8) -> i64 {
    if bits == 0 || bits >= 64 {
        raw as i64
    } else {
        let shift = 64 - bits as u32;
        ((raw << shift) as i64) >> shift
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn od() -> ObjectDictionary {
        let mut od = ObjectDictionary::new();
        od.add_var(
            Entry::new(0x1000, 0, "Device type", DataType::Unsigned32, Access::Ro)
                .with_default(&0x0002_0192u32.to_le_bytes()),
        )
        .unwrap();
        od.add_var(
            Entry::new(0x1008, 0, "Name", DataType::VisibleString, Access::Const)
                .with_default(b"hisrig"),
        )
        .unwrap();
        od.add_var(
            Entry::new(0x6040, 0, "Controlword", DataType::Unsigned16, Access::Rw).mappable(),
        )
        .unwrap();
        od.add_var(
            Entry::new(0x6041, 0, "Statusword", DataType::Unsigned16, Access::Ro).mappable(),
        )
        .unwrap();
        od.add_var(Entry::new(
            0x6060,
            0,
            "Modes of operation",
            DataType::Integer8,
            Access::Rw,
        ))
        .unwrap();
        od.add_var(Entry::new(
            0x2000,
            0,
            "Password",
            DataType::Unsigned32,
            Access::Wo,
        ))
        .unwrap();
        od.add_var(Entry::new(0x2001, 0, "Flag", DataType::Boolean, Access::Rw))
            .unwrap();
        od.add_var(Entry::new(
            0x2002,
            0,
            "Text",
            DataType::VisibleString,
            Access::Rw,
        ))
        .unwrap();
        od.add_object(0x607D, "Software position limit", ObjectType::Array)
            .unwrap();
        od.add_entry(
            Entry::new(
                0x607D,
                0,
                "Highest sub-index",
                DataType::Unsigned8,
                Access::Ro,
            )
            .with_default(&[2]),
        )
        .unwrap();
        let lim = |v: i32| v.to_le_bytes();
        od.add_entry(
            Entry::new(0x607D, 2, "Max", DataType::Integer32, Access::Rw)
                .with_default(&lim(150_000))
                .with_limits(Some(&lim(-200_000)), Some(&lim(200_000))),
        )
        .unwrap();
        od.add_entry(
            Entry::new(0x607D, 1, "Min", DataType::Integer32, Access::Rw)
                .with_default(&lim(-150_000))
                .with_limits(Some(&lim(-200_000)), Some(&lim(200_000))),
        )
        .unwrap();
        od
    }

    #[test]
    fn data_type_codes_and_sizes_are_cia_301() {
        let codes = [
            (DataType::Boolean, 0x01, Some(1)),
            (DataType::Integer8, 0x02, Some(1)),
            (DataType::Integer16, 0x03, Some(2)),
            (DataType::Integer32, 0x04, Some(4)),
            (DataType::Integer64, 0x15, Some(8)),
            (DataType::Unsigned8, 0x05, Some(1)),
            (DataType::Unsigned16, 0x06, Some(2)),
            (DataType::Unsigned32, 0x07, Some(4)),
            (DataType::Unsigned64, 0x1B, Some(8)),
            (DataType::Real32, 0x08, Some(4)),
            (DataType::Real64, 0x11, Some(8)),
            (DataType::VisibleString, 0x09, None),
            (DataType::OctetString, 0x0A, None),
            (DataType::Domain, 0x0F, None),
        ];
        assert_eq!(codes.len(), DataType::ALL.len());
        for (t, code, size) in codes {
            assert_eq!(t.code(), code);
            assert_eq!(DataType::from_code(code), Some(t));
            assert_eq!(t.size_bytes(), size);
            assert_eq!(t.zero_value().len(), size.unwrap_or(0));
        }
        assert_eq!(DataType::from_code(0x0010), None);
        assert_eq!(DataType::Unsigned16.to_string(), "UNSIGNED16");
    }

    #[test]
    fn access_spellings() {
        for a in [
            Access::Ro,
            Access::Wo,
            Access::Rw,
            Access::Rwr,
            Access::Rww,
            Access::Const,
        ] {
            assert_eq!(Access::from_eds(a.as_eds()), Some(a));
            assert_eq!(Access::from_eds(&a.as_eds().to_uppercase()), Some(a));
        }
        assert_eq!(Access::from_eds(" RW "), Some(Access::Rw));
        assert_eq!(Access::from_eds("r"), None);
        assert!(!Access::Const.writable() && !Access::Ro.writable() && Access::Rww.writable());
        assert!(!Access::Wo.readable() && Access::Rwr.readable() && Access::Const.readable());
    }

    #[test]
    fn entries_are_ordered_and_objects_keep_name_and_type() {
        let od = od();
        let keys: Vec<(u16, u8)> = od.entries().iter().map(|e| (e.index, e.sub)).collect();
        let mut sorted = keys.clone();
        sorted.sort();
        assert_eq!(keys, sorted);
        assert_eq!(od.subs(0x607D).len(), 3);
        assert_eq!(od.subs(0x607D)[1].name, "Min");
        assert!(od.subs(0x607E).is_empty());
        let o = od.object(0x607D).unwrap();
        assert_eq!(o.name, "Software position limit");
        assert_eq!(o.object_type, ObjectType::Array);
        assert_eq!(od.object(0x6040).unwrap().object_type, ObjectType::Var);
        assert_eq!(od.object(0x6040).unwrap().name, "Controlword");
    }

    #[test]
    fn building_refuses_duplicates_missing_objects_and_wrong_lengths() {
        let mut od = od();
        assert_eq!(
            od.add_var(Entry::new(
                0x6040,
                0,
                "again",
                DataType::Unsigned16,
                Access::Rw
            )),
            Err(OdError::Duplicate {
                index: 0x6040,
                sub: 0
            })
        );
        assert_eq!(
            od.add_entry(Entry::new(
                0x607D,
                1,
                "again",
                DataType::Integer32,
                Access::Rw
            )),
            Err(OdError::Duplicate {
                index: 0x607D,
                sub: 1
            })
        );
        assert_eq!(
            od.add_entry(Entry::new(0x3000, 1, "x", DataType::Unsigned8, Access::Rw)),
            Err(OdError::NoObject { index: 0x3000 })
        );
        assert_eq!(
            od.add_entry(Entry::new(0x6040, 1, "x", DataType::Unsigned8, Access::Rw)),
            Err(OdError::SubOfVar {
                index: 0x6040,
                sub: 1
            })
        );
        assert!(matches!(
            od.add_var(
                Entry::new(0x3001, 0, "x", DataType::Unsigned16, Access::Rw).with_default(&[1])
            ),
            Err(OdError::WrongLength { len: 1, .. })
        ));
        // The refused VAR left nothing behind.
        assert!(od.object(0x3001).is_none());
    }

    #[test]
    fn sdo_read_returns_the_value_or_the_cia_301_abort() {
        let od = od();
        let mut buf = [0u8; 16];
        assert_eq!(od.read(0x1000, 0, &mut buf), Ok(4));
        assert_eq!(buf[..4], 0x0002_0192u32.to_le_bytes());
        assert_eq!(od.read(0x1008, 0, &mut buf), Ok(6));
        assert_eq!(&buf[..6], b"hisrig");
        assert_eq!(od.read(0x607D, 1, &mut buf), Ok(4));
        assert_eq!(buf[..4], (-150_000i32).to_le_bytes());
        // Object missing, sub-index missing, write-only.
        assert_eq!(od.read(0x1001, 0, &mut buf), Err(AbortCode(0x0602_0000)));
        assert_eq!(od.read(0x607D, 3, &mut buf), Err(AbortCode(0x0609_0011)));
        assert_eq!(od.read(0x6040, 1, &mut buf), Err(AbortCode(0x0609_0011)));
        assert_eq!(od.read(0x2000, 0, &mut buf), Err(AbortCode(0x0601_0001)));
        // A value longer than the caller's buffer.
        assert_eq!(
            od.read(0x1008, 0, &mut buf[..3]),
            Err(AbortCode(0x0504_0005))
        );
    }

    #[test]
    fn sdo_write_checks_existence_access_length_and_limits() {
        let mut od = od();
        assert_eq!(od.write(0x1001, 0, &[0]), Err(AbortCode(0x0602_0000)));
        assert_eq!(od.write(0x607D, 9, &[0; 4]), Err(AbortCode(0x0609_0011)));
        // Read-only and const.
        assert_eq!(od.write(0x6041, 0, &[0, 0]), Err(AbortCode(0x0601_0002)));
        assert_eq!(od.write(0x1008, 0, b"x"), Err(AbortCode(0x0601_0002)));
        assert_eq!(od.write(0x607D, 0, &[2]), Err(AbortCode(0x0601_0002)));
        // Length of a fixed-size type.
        assert_eq!(od.write(0x6040, 0, &[1, 2, 3]), Err(AbortCode(0x0607_0012)));
        assert_eq!(od.write(0x6040, 0, &[1]), Err(AbortCode(0x0607_0013)));
        assert_eq!(od.write(0x6040, 0, &[]), Err(AbortCode(0x0607_0013)));
        // Limits.
        let v = |x: i32| x.to_le_bytes();
        assert_eq!(
            od.write(0x607D, 1, &v(200_001)),
            Err(AbortCode(0x0609_0031))
        );
        assert_eq!(
            od.write(0x607D, 1, &v(-200_001)),
            Err(AbortCode(0x0609_0032))
        );
        assert_eq!(od.write(0x607D, 1, &v(200_000)), Ok(()));
        assert_eq!(od.write(0x607D, 1, &v(-200_000)), Ok(()));
        assert_eq!(od.i32(0x607D, 1), Ok(-200_000));
        // BOOLEAN is 0 or 1; a VISIBLE_STRING holds visible characters.
        assert_eq!(od.write(0x2001, 0, &[2]), Err(AbortCode(0x0609_0030)));
        assert_eq!(od.write(0x2001, 0, &[1]), Ok(()));
        assert_eq!(od.bool(0x2001, 0), Ok(true));
        assert_eq!(
            od.write(0x2002, 0, &[b'a', 0x07]),
            Err(AbortCode(0x0607_0010))
        );
        // Write-only is writable; a refused write changed nothing.
        assert_eq!(od.write(0x2000, 0, &7u32.to_le_bytes()), Ok(()));
        assert_eq!(od.u16(0x6040, 0), Ok(0));
        assert_eq!(od.write(0x6040, 0, &0x000Fu16.to_le_bytes()), Ok(()));
        assert_eq!(od.u16(0x6040, 0), Ok(0x000F));
        // Strings change length.
        assert_eq!(od.write(0x2002, 0, b"a longer text"), Ok(()));
        assert_eq!(od.visible_string(0x2002, 0), Ok("a longer text"));
        assert_eq!(od.write(0x2002, 0, b"ab\0"), Ok(()));
        assert_eq!(od.visible_string(0x2002, 0), Ok("ab"));
    }

    #[test]
    fn typed_getters_and_setters_check_the_type() {
        let mut od = od();
        assert_eq!(od.u32(0x1000, 0), Ok(0x0002_0192));
        assert_eq!(
            od.u16(0x1000, 0),
            Err(OdError::WrongType {
                index: 0x1000,
                sub: 0,
                actual: DataType::Unsigned32,
                requested: DataType::Unsigned16
            })
        );
        assert_eq!(od.i32(0x607D, 2), Ok(150_000));
        assert_eq!(od.u8(0x607D, 0), Ok(2));
        assert_eq!(od.i8(0x6060, 0), Ok(0));
        assert_eq!(od.set_i8(0x6060, 0, 8), Ok(()));
        assert_eq!(od.i8(0x6060, 0), Ok(8));
        assert!(matches!(
            od.set_u8(0x6060, 0, 8),
            Err(OdError::WrongType { .. })
        ));
        assert_eq!(
            od.set_i16(0x6060, 0, 8).unwrap_err().to_string(),
            "0x6060 sub 0 is INTEGER8, not INTEGER16"
        );
        assert_eq!(od.u8(0x1001, 0), Err(OdError::NoObject { index: 0x1001 }));
        assert_eq!(
            od.u8(0x607D, 7),
            Err(OdError::NoEntry {
                index: 0x607D,
                sub: 7
            })
        );
        // Setters go through the SDO checks.
        assert_eq!(
            od.set_u16(0x6041, 0, 0x27),
            Err(OdError::Refused {
                index: 0x6041,
                sub: 0,
                code: AbortCode(0x0601_0002)
            })
        );
        assert!(matches!(
            od.set_i32(0x607D, 2, 1_000_000),
            Err(OdError::Refused {
                code: AbortCode(0x0609_0031),
                ..
            })
        ));
        assert_eq!(od.visible_string(0x1008, 0), Ok("hisrig"));
    }

    #[test]
    fn the_device_updates_read_only_objects_unchecked() {
        let mut od = od();
        assert_eq!(
            od.set_value_unchecked(0x6041, 0, &0x0237u16.to_le_bytes()),
            Ok(())
        );
        assert_eq!(od.u16(0x6041, 0), Ok(0x0237));
        assert!(matches!(
            od.set_value_unchecked(0x6041, 0, &[1]),
            Err(OdError::WrongLength { len: 1, .. })
        ));
        assert_eq!(
            od.set_value_unchecked(0x6042, 0, &[1, 2]),
            Err(OdError::NoObject { index: 0x6042 })
        );
        // Limits are the SDO client's, not the device's.
        assert_eq!(
            od.set_value_unchecked(0x607D, 1, &(-900_000i32).to_le_bytes()),
            Ok(())
        );
        assert_eq!(od.read_raw(0x607D, 1), Ok((-900_000i32) as u32 as u64));
        assert_eq!(od.set_raw_unchecked(0x6041, 0, 0xFFFF_0021), Ok(()));
        assert_eq!(od.u16(0x6041, 0), Ok(0x0021));
        assert!(matches!(
            od.read_raw(0x1008, 0),
            Err(OdError::WrongLength { .. })
        ));
        od.reset_to_defaults();
        assert_eq!(od.u16(0x6041, 0), Ok(0));
        assert_eq!(od.i32(0x607D, 1), Ok(-150_000));
    }

    #[test]
    fn real_time_reads_and_writes_do_not_allocate() {
        let mut od = od();
        let mut buf = [0u8; 8];
        // The lib test binary installs the counting allocator (simdev tests);
        // make sure it counts, so this test cannot pass vacuously.
        let before = hisrig_alloc_count::count();
        let probe = vec![1u8; 3];
        assert!(
            hisrig_alloc_count::count() > before,
            "the counting allocator is not installed"
        );
        drop(probe);
        let before = hisrig_alloc_count::count();
        for i in 0..1000u16 {
            od.set_value_unchecked(0x6041, 0, &i.to_le_bytes()).unwrap();
            od.write(0x6040, 0, &i.to_le_bytes()).unwrap();
            od.set_u16(0x6040, 0, i).unwrap();
            od.set_raw_unchecked(0x607D, 1, i as u64).unwrap();
            let _ = od.read(0x6041, 0, &mut buf).unwrap();
            let _ = od.read_raw(0x6040, 0).unwrap();
            let _ = od.u16(0x6041, 0).unwrap();
            let _ = od.write(0x6041, 0, &[0, 0]).unwrap_err();
            let _ = od.read(0x7000, 0, &mut buf).unwrap_err();
        }
        od.reset_to_defaults();
        assert_eq!(hisrig_alloc_count::count(), before);
    }
}
