//! EDS and DCF files (CiA 306): the INI description of a device's object
//! dictionary, read into an [`ObjectDictionary`] with the device and file
//! information and, for a DCF, the commissioning section and the configured
//! values (ParameterValue) in the order to download them.
//!
//! Understood: [FileInfo], [DeviceInfo], [DummyUsage], [DeviceComissioning]
//! (CiA 306 spelling; "DeviceCommissioning" is accepted too), the
//! [MandatoryObjects] / [OptionalObjects] / [ManufacturerObjects] lists, object
//! sections `[1018]` and sub-sections `[1018sub1]` (sub-index in hex),
//! ObjectType 0x7 VAR / 0x8 ARRAY / 0x9 RECORD (0x2 DOMAIN and 0x5 DEFTYPE read
//! as VAR, 0x6 DEFSTRUCT as RECORD), ARRAYs in compact form (CompactSubObj with
//! optional [xxxxName] / [xxxxValue] sections), numbers in decimal, `0x` hex
//! and octal (leading 0), `$NODEID+0x180` / `0x180+$NODEID` expressions, and
//! empty or missing DefaultValue (zero, or empty for strings). Section and key
//! names are case-insensitive; lines starting with `;` (or `#`) are comments.
//! Every error names the file, the section and the key with its value.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use thiserror::Error;

use crate::canopen::od::{Access, DataType, Entry, ObjectDictionary, ObjectType};
use crate::canopen::pdo::{PdoDirection, COB_ID_INVALID};
use crate::canopen::NodeId;

/// Why an EDS or DCF could not be read.
#[derive(Debug, Error)]
pub enum EdsError {
    /// The file could not be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Not an INI file.
    #[error("{file}: not an INI file: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// The INI parser's message (line:column and what).
        message: String,
    },
    /// A section the file needs is not there.
    #[error("{file}: no section [{section}] ({reason})")]
    MissingSection {
        /// The file.
        file: String,
        /// The missing section.
        section: String,
        /// Who needs it.
        reason: String,
    },
    /// A key a section needs is not there.
    #[error("{file}: [{section}] has no {key}")]
    MissingKey {
        /// The file.
        file: String,
        /// The section.
        section: String,
        /// The missing key.
        key: String,
    },
    /// A value that cannot be used.
    #[error("{file}: [{section}] {key}={value}: {reason}")]
    BadValue {
        /// The file.
        file: String,
        /// The section.
        section: String,
        /// The key.
        key: String,
        /// The value as written.
        value: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A section written twice.
    #[error("{file}: section [{section}] appears twice")]
    DuplicateSection {
        /// The file.
        file: String,
        /// The section.
        section: String,
    },
    /// A key written twice in one section.
    #[error("{file}: [{section}] {key} appears twice")]
    DuplicateKey {
        /// The file.
        file: String,
        /// The section.
        section: String,
        /// The key.
        key: String,
    },
}

/// [FileInfo]: the file's own description (empty where not given).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FileInfo {
    /// FileName.
    pub file_name: String,
    /// FileVersion.
    pub file_version: String,
    /// FileRevision.
    pub file_revision: String,
    /// EDSVersion (CiA 306 version the file follows, e.g. "4.0").
    pub eds_version: String,
    /// Description.
    pub description: String,
    /// CreatedBy.
    pub created_by: String,
    /// CreationDate (mm-dd-yyyy).
    pub creation_date: String,
    /// CreationTime (hh:mm(AM|PM)).
    pub creation_time: String,
    /// ModifiedBy.
    pub modified_by: String,
    /// ModificationDate.
    pub modification_date: String,
    /// ModificationTime.
    pub modification_time: String,
}

/// [DeviceInfo]: the device as the EDS describes it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DeviceInfo {
    /// VendorName.
    pub vendor_name: String,
    /// VendorNumber (CiA vendor id, as 0x1018 sub 1).
    pub vendor_number: Option<u32>,
    /// ProductName.
    pub product_name: String,
    /// ProductNumber (as 0x1018 sub 2).
    pub product_number: Option<u32>,
    /// RevisionNumber (as 0x1018 sub 3).
    pub revision_number: Option<u32>,
    /// OrderCode.
    pub order_code: String,
    /// Bit rates with BaudRate_<n>=1, in kbit/s, ascending.
    pub baud_rates_kbit_s: Vec<u16>,
    /// SimpleBootUpMaster.
    pub simple_boot_up_master: bool,
    /// SimpleBootUpSlave.
    pub simple_boot_up_slave: bool,
    /// Granularity: 0 = no PDO mapping, 1..=64 = mapping granularity in bits.
    pub granularity: u8,
    /// DynamicChannelsSupported.
    pub dynamic_channels_supported: bool,
    /// GroupMessaging.
    pub group_messaging: bool,
    /// NrOfRXPDO.
    pub nr_of_rx_pdo: u16,
    /// NrOfTXPDO.
    pub nr_of_tx_pdo: u16,
    /// LSS_Supported.
    pub lss_supported: bool,
}

/// [DeviceComissioning] of a DCF: where this configured device sits.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DeviceCommissioning {
    /// NodeID.
    pub node_id: Option<NodeId>,
    /// NodeName.
    pub node_name: String,
    /// Baudrate in kbit/s.
    pub baud_rate_kbit_s: Option<u16>,
    /// NetNumber.
    pub net_number: Option<u32>,
    /// NetworkName.
    pub network_name: String,
    /// CANopenManager (the device is the network's manager).
    pub canopen_manager: bool,
    /// LSS_SerialNumber.
    pub lss_serial_number: Option<u32>,
}

/// One parsed EDS or DCF.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedFile {
    /// The object dictionary; for a DCF, entry values are the ParameterValues
    /// where given (defaults elsewhere).
    pub od: ObjectDictionary,
    /// [FileInfo].
    pub file_info: FileInfo,
    /// [DeviceInfo].
    pub device_info: DeviceInfo,
    /// [DeviceComissioning], present in a DCF.
    pub commissioning: Option<DeviceCommissioning>,
    /// The node id `$NODEID` was resolved with (the caller's, else the DCF's).
    pub node: Option<NodeId>,
    /// Objects of [MandatoryObjects], in list order.
    pub mandatory_objects: Vec<u16>,
    /// Objects of [OptionalObjects], in list order.
    pub optional_objects: Vec<u16>,
    /// Objects of [ManufacturerObjects], in list order.
    pub manufacturer_objects: Vec<u16>,
    configured: Vec<(u16, u8)>,
}

impl ParsedFile {
    /// The entries that have a ParameterValue (a DCF's configuration), by
    /// (index, sub).
    pub fn configured(&self) -> &[(u16, u8)] {
        &self.configured
    }

    /// A DCF: commissioning section or configured values.
    pub fn is_dcf(&self) -> bool {
        self.commissioning.is_some() || !self.configured.is_empty()
    }

    /// The SDO writes (index, sub, little-endian bytes) that put every
    /// writable entry with a ParameterValue into the device, in an order a
    /// drive accepts in PRE-OPERATIONAL: communication objects (0x1000..0x1FFF
    /// outside the PDO parameters) by index; then each configured PDO, RPDOs
    /// before TPDOs, remapped in the safe order (COB-ID with bit 31 set, other
    /// communication sub-indices, mapping sub 0 = 0, the entries, sub 0 =
    /// count, the COB-ID as configured; the COB-ID is written even without a
    /// ParameterValue of its own, from the dictionary, so a mapping never
    /// changes while the PDO is valid); then application objects (0x2000 and
    /// up) by index.
    pub fn downloads(&self) -> Vec<(u16, u8, Vec<u8>)> {
        let od = &self.od;
        let writable: Vec<&Entry> = self
            .configured
            .iter()
            .filter_map(|&(i, s)| od.get(i, s))
            .filter(|e| e.access.writable())
            .collect();
        let write = |e: &Entry| (e.index, e.sub, e.value.clone());
        let mut out: Vec<(u16, u8, Vec<u8>)> = writable
            .iter()
            .filter(|e| {
                (0x1000..0x2000).contains(&e.index) && PdoDirection::of_index(e.index).is_none()
            })
            .map(|e| write(e))
            .collect();

        // The PDOs with any configured entry, RPDOs first.
        let mut pdos: Vec<(u8, PdoDirection, u8)> = writable
            .iter()
            .filter_map(|e| PdoDirection::of_index(e.index))
            .map(|(d, n, _)| (matches!(d, PdoDirection::Transmit) as u8, d, n))
            .collect();
        pdos.sort_by_key(|&(order, _, n)| (order, n));
        pdos.dedup();
        for (_, direction, n) in pdos {
            let c = direction.comm_index(n);
            let m = direction.mapping_index(n);
            let cob = od.get(c, 1).filter(|e| e.value.len() == 4).map(|e| {
                let mut b = [0u8; 4];
                b.copy_from_slice(&e.value);
                u32::from_le_bytes(b)
            });
            if let Some(cob) = cob {
                out.push((c, 1, (cob | COB_ID_INVALID).to_le_bytes().to_vec()));
            }
            out.extend(
                writable
                    .iter()
                    .filter(|e| e.index == c && e.sub != 1)
                    .map(|e| write(e)),
            );
            let entries: Vec<&&Entry> = writable
                .iter()
                .filter(|e| e.index == m && e.sub != 0)
                .collect();
            let count_writable = od.get(m, 0).is_some_and(|e| e.access.writable());
            let mapping_configured = writable.iter().any(|e| e.index == m);
            if mapping_configured {
                let count = od
                    .get(m, 0)
                    .and_then(|e| e.value.first().copied())
                    .unwrap_or(0);
                if count_writable {
                    out.push((m, 0, vec![0]));
                }
                out.extend(entries.iter().map(|e| write(e)));
                if count_writable && count != 0 {
                    out.push((m, 0, vec![count]));
                }
            }
            if let Some(cob) = cob.filter(|cob| cob & COB_ID_INVALID == 0) {
                out.push((c, 1, cob.to_le_bytes().to_vec()));
            }
        }

        out.extend(
            writable
                .iter()
                .filter(|e| e.index >= 0x2000)
                .map(|e| write(e)),
        );
        out
    }
}

/// Parses an EDS or DCF given as text; `$NODEID` is `node`, or for a DCF
/// without `node` its [DeviceComissioning] NodeID. Errors name the file as
/// "(text)"; see [`parse_named`].
pub fn parse(text: &str, node: Option<NodeId>) -> Result<ParsedFile, EdsError> {
    parse_named(text, "(text)", node)
}

/// Reads and parses the EDS or DCF at `path` (see [`parse`]).
pub fn load(path: impl AsRef<Path>, node: Option<NodeId>) -> Result<ParsedFile, EdsError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| EdsError::Io {
        file: file.clone(),
        source,
    })?;
    parse_named(&text, &file, node)
}

/// Parses an EDS or DCF given as text, naming it `file` in errors.
pub fn parse_named(text: &str, file: &str, node: Option<NodeId>) -> Result<ParsedFile, EdsError> {
    Doc::new(text, file)?.parse(node)
}

/// One INI section, names and keys as written, looked up case-insensitively.
struct Section {
    name: String,
    keys: Vec<(String, String)>,
    by_key: HashMap<String, usize>,
}

impl Section {
    fn get(&self, key: &str) -> Option<&str> {
        self.by_key
            .get(&key.to_ascii_lowercase())
            .map(|&i| self.keys[i].1.as_str())
    }
}

/// What an object-related section is, from its name.
enum SectionKind {
    Object(u16),
    Sub(u16, u8),
    Names(u16),
    Values(u16),
    Other,
}

fn hex4(s: &str) -> Option<u16> {
    (s.len() == 4 && s.bytes().all(|b| b.is_ascii_hexdigit()))
        .then(|| u16::from_str_radix(s, 16).ok())
        .flatten()
}

fn kind(name: &str) -> SectionKind {
    let lower = name.to_ascii_lowercase();
    if let Some(i) = hex4(&lower) {
        return SectionKind::Object(i);
    }
    let (Some(head), Some(tail)) = (lower.get(..4), lower.get(4..)) else {
        return SectionKind::Other;
    };
    let Some(index) = hex4(head) else {
        return SectionKind::Other;
    };
    if let Some(sub) = tail.strip_prefix("sub") {
        if (1..=2).contains(&sub.len()) && sub.bytes().all(|b| b.is_ascii_hexdigit()) {
            if let Ok(s) = u8::from_str_radix(sub, 16) {
                return SectionKind::Sub(index, s);
            }
        }
        return SectionKind::Other;
    }
    match tail {
        "name" => SectionKind::Names(index),
        "value" => SectionKind::Values(index),
        _ => SectionKind::Other,
    }
}

/// An integer literal: decimal, `0x` hex or octal with a leading 0, with an
/// optional sign; `true` when not decimal (hex and octal may write a negative
/// value as its two's complement).
fn parse_int(s: &str) -> Option<(i128, bool)> {
    let s = s.trim();
    let (neg, body) = match s.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, s.strip_prefix('+').unwrap_or(s)),
    };
    let (radix, digits) =
        if let Some(h) = body.strip_prefix("0x").or_else(|| body.strip_prefix("0X")) {
            (16, h)
        } else if body.len() > 1 && body.starts_with('0') {
            (8, &body[1..])
        } else {
            (10, body)
        };
    if digits.is_empty() || digits.len() > 32 || !digits.chars().all(|c| c.is_digit(radix)) {
        return None;
    }
    let v = i128::from_str_radix(digits, radix).ok()?;
    Some((if neg { -v } else { v }, radix != 10))
}

/// A number or a sum with `$NODEID` (`$NODEID+0x180`, `0x180+$NODEID`).
fn parse_expr(s: &str, node: Option<NodeId>) -> Result<(i128, bool), String> {
    let compact: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    if !compact.to_ascii_uppercase().contains("$NODEID") {
        return parse_int(&compact)
            .ok_or_else(|| "not a number (decimal, 0x hex or octal with a leading 0)".into());
    }
    let mut sum = 0i128;
    let mut non_decimal = false;
    for term in compact.split('+') {
        if term.eq_ignore_ascii_case("$NODEID") {
            let n = node.ok_or(
                "uses $NODEID but no node id is known (none given, no [DeviceComissioning] NodeID)",
            )?;
            sum += n.get() as i128;
        } else {
            let (v, nd) = parse_int(term)
                .ok_or_else(|| format!("{term:?} is neither $NODEID nor a number"))?;
            sum += v;
            non_decimal |= nd;
        }
    }
    Ok((sum, non_decimal))
}

/// The little-endian bytes of `text` as a value of `data_type`.
fn encode(data_type: DataType, text: &str, node: Option<NodeId>) -> Result<Vec<u8>, String> {
    let t = text.trim();
    match data_type {
        DataType::VisibleString => {
            if let Some(c) = t.chars().find(|c| !(' '..='~').contains(c)) {
                return Err(format!("{c:?} is not a VISIBLE_STRING character"));
            }
            Ok(t.as_bytes().to_vec())
        }
        DataType::OctetString | DataType::Domain => {
            let hex: String = t.chars().filter(|c| !c.is_whitespace()).collect();
            if !hex.len().is_multiple_of(2) || !hex.bytes().all(|b| b.is_ascii_hexdigit()) {
                return Err(format!("{data_type} is written as hex digit pairs"));
            }
            (0..hex.len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).map_err(|e| e.to_string()))
                .collect()
        }
        _ if t.is_empty() => Ok(data_type.zero_value()),
        DataType::Real32 | DataType::Real64 => {
            let size = data_type.size_bytes().unwrap_or(8);
            let bits = if let Ok(x) = t.parse::<f64>() {
                if data_type == DataType::Real32 {
                    let y = x as f32;
                    if x.is_finite() && !y.is_finite() {
                        return Err("out of range for REAL32".into());
                    }
                    y.to_bits() as u64
                } else {
                    x.to_bits()
                }
            } else {
                // A hex literal is the IEEE 754 bit pattern.
                match parse_int(t) {
                    Some((v, true)) if v >= 0 && v < (1i128 << (size * 8)) => v as u64,
                    _ => return Err(format!("not a {data_type} number")),
                }
            };
            Ok(bits.to_le_bytes()[..size].to_vec())
        }
        _ => {
            let (v, non_decimal) = parse_expr(t, node)?;
            int_bytes(data_type, v, non_decimal)
        }
    }
}

fn int_bytes(data_type: DataType, v: i128, non_decimal: bool) -> Result<Vec<u8>, String> {
    let size = data_type.size_bytes().unwrap_or(8);
    let bits = size as u32 * 8;
    if data_type == DataType::Boolean && !(v == 0 || v == 1) {
        return Err("BOOLEAN is 0 or 1".into());
    }
    let (lo, hi) = if data_type.is_signed_integer() {
        (-(1i128 << (bits - 1)), (1i128 << (bits - 1)) - 1)
    } else {
        (0, (1i128 << bits) - 1)
    };
    let v = if data_type.is_signed_integer() && non_decimal && v > hi && v < (1i128 << bits) {
        v - (1i128 << bits)
    } else {
        v
    };
    if v < lo || v > hi {
        return Err(format!("out of range for {data_type} ({lo}..={hi})"));
    }
    Ok((v as u64).to_le_bytes()[..size].to_vec())
}

/// The parsed INI text.
struct Doc {
    file: String,
    sections: Vec<Section>,
    by_name: HashMap<String, usize>,
}

impl Doc {
    fn new(text: &str, file: &str) -> Result<Doc, EdsError> {
        // Comment lines become empty lines (keeps line numbers for errors; the
        // INI parser refuses indented comments).
        let cleaned: String = text
            .trim_start_matches('\u{feff}')
            .lines()
            .map(|l| {
                let t = l.trim_start();
                if t.starts_with(';') || t.starts_with('#') {
                    ""
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let opt = ini::ParseOption {
            enabled_quote: false,
            enabled_escape: false,
            ..ini::ParseOption::default()
        };
        let parsed = ini::Ini::load_from_str_opt(&cleaned, opt).map_err(|e| EdsError::Syntax {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let mut doc = Doc {
            file: file.to_string(),
            sections: Vec::new(),
            by_name: HashMap::new(),
        };
        for (name, props) in parsed.iter() {
            let Some(name) = name else { continue };
            let name = name.trim().to_string();
            let lower = name.to_ascii_lowercase();
            if doc.by_name.contains_key(&lower) {
                return Err(EdsError::DuplicateSection {
                    file: doc.file,
                    section: name,
                });
            }
            let mut sec = Section {
                name: name.clone(),
                keys: Vec::new(),
                by_key: HashMap::new(),
            };
            for (k, v) in props.iter() {
                let k = k.trim().to_string();
                let lk = k.to_ascii_lowercase();
                if sec.by_key.contains_key(&lk) {
                    return Err(EdsError::DuplicateKey {
                        file: doc.file,
                        section: name,
                        key: k,
                    });
                }
                sec.by_key.insert(lk, sec.keys.len());
                sec.keys.push((k, v.trim().to_string()));
            }
            doc.by_name.insert(lower, doc.sections.len());
            doc.sections.push(sec);
        }
        Ok(doc)
    }

    fn section(&self, name: &str) -> Option<&Section> {
        self.by_name
            .get(&name.to_ascii_lowercase())
            .map(|&i| &self.sections[i])
    }

    fn bad(&self, sec: &Section, key: &str, value: &str, reason: impl Into<String>) -> EdsError {
        EdsError::BadValue {
            file: self.file.clone(),
            section: sec.name.clone(),
            key: key.to_string(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }

    fn required<'s>(&self, sec: &'s Section, key: &str) -> Result<&'s str, EdsError> {
        sec.get(key).ok_or_else(|| EdsError::MissingKey {
            file: self.file.clone(),
            section: sec.name.clone(),
            key: key.to_string(),
        })
    }

    fn string(sec: Option<&Section>, key: &str) -> String {
        sec.and_then(|s| s.get(key)).unwrap_or_default().to_string()
    }

    /// An unsigned number of at most `max`, when the key is there.
    fn number(&self, sec: &Section, key: &str, max: u32) -> Result<Option<u32>, EdsError> {
        let Some(v) = sec.get(key) else {
            return Ok(None);
        };
        match parse_int(v) {
            Some((n, _)) if (0..=max as i128).contains(&n) => Ok(Some(n as u32)),
            _ => Err(self.bad(sec, key, v, format!("not a number in 0..={max}"))),
        }
    }

    fn flag(&self, sec: &Section, key: &str) -> Result<bool, EdsError> {
        Ok(self.number(sec, key, 1)?.unwrap_or(0) == 1)
    }

    fn parse(&self, node: Option<NodeId>) -> Result<ParsedFile, EdsError> {
        let file_info = self.file_info();
        let device_info = self.device_info()?;
        let commissioning = self.commissioning(&device_info)?;
        let node = node.or(commissioning.as_ref().and_then(|c| c.node_id));
        let mut od = ObjectDictionary::new();
        let mut configured = Vec::new();
        self.objects(node, &mut od, &mut configured)?;
        self.dummies(&mut od)?;
        let mandatory_objects = self.list("MandatoryObjects", &od)?;
        let optional_objects = self.list("OptionalObjects", &od)?;
        let manufacturer_objects = self.list("ManufacturerObjects", &od)?;
        configured.sort_unstable();
        Ok(ParsedFile {
            od,
            file_info,
            device_info,
            commissioning,
            node,
            mandatory_objects,
            optional_objects,
            manufacturer_objects,
            configured,
        })
    }

    fn file_info(&self) -> FileInfo {
        let s = self.section("FileInfo");
        FileInfo {
            file_name: Doc::string(s, "FileName"),
            file_version: Doc::string(s, "FileVersion"),
            file_revision: Doc::string(s, "FileRevision"),
            eds_version: Doc::string(s, "EDSVersion"),
            description: Doc::string(s, "Description"),
            created_by: Doc::string(s, "CreatedBy"),
            creation_date: Doc::string(s, "CreationDate"),
            creation_time: Doc::string(s, "CreationTime"),
            modified_by: Doc::string(s, "ModifiedBy"),
            modification_date: Doc::string(s, "ModificationDate"),
            modification_time: Doc::string(s, "ModificationTime"),
        }
    }

    fn device_info(&self) -> Result<DeviceInfo, EdsError> {
        let Some(s) = self.section("DeviceInfo") else {
            return Err(EdsError::MissingSection {
                file: self.file.clone(),
                section: "DeviceInfo".into(),
                reason: "mandatory in every EDS and DCF".into(),
            });
        };
        let mut baud_rates_kbit_s = Vec::new();
        for rate in [10u16, 20, 50, 125, 250, 500, 800, 1000] {
            if self.flag(s, &format!("BaudRate_{rate}"))? {
                baud_rates_kbit_s.push(rate);
            }
        }
        Ok(DeviceInfo {
            vendor_name: Doc::string(Some(s), "VendorName"),
            vendor_number: self.number(s, "VendorNumber", u32::MAX)?,
            product_name: Doc::string(Some(s), "ProductName"),
            product_number: self.number(s, "ProductNumber", u32::MAX)?,
            revision_number: self.number(s, "RevisionNumber", u32::MAX)?,
            order_code: Doc::string(Some(s), "OrderCode"),
            baud_rates_kbit_s,
            simple_boot_up_master: self.flag(s, "SimpleBootUpMaster")?,
            simple_boot_up_slave: self.flag(s, "SimpleBootUpSlave")?,
            granularity: self.number(s, "Granularity", 64)?.unwrap_or(0) as u8,
            dynamic_channels_supported: self.flag(s, "DynamicChannelsSupported")?,
            group_messaging: self.flag(s, "GroupMessaging")?,
            nr_of_rx_pdo: self.number(s, "NrOfRXPDO", 512)?.unwrap_or(0) as u16,
            nr_of_tx_pdo: self.number(s, "NrOfTXPDO", 512)?.unwrap_or(0) as u16,
            lss_supported: self.flag(s, "LSS_Supported")?,
        })
    }

    fn commissioning(&self, info: &DeviceInfo) -> Result<Option<DeviceCommissioning>, EdsError> {
        let Some(s) = self
            .section("DeviceComissioning")
            .or_else(|| self.section("DeviceCommissioning"))
        else {
            return Ok(None);
        };
        let node_id = match s.get("NodeID") {
            None => None,
            Some(v) => {
                let n = parse_int(v)
                    .and_then(|(n, _)| u8::try_from(n).ok())
                    .and_then(NodeId::new);
                Some(n.ok_or_else(|| self.bad(s, "NodeID", v, "not a node id 1..=127"))?)
            }
        };
        let baud_rate_kbit_s = self
            .number(s, "Baudrate", u16::MAX as u32)?
            .map(|b| b as u16);
        if let Some(b) = baud_rate_kbit_s {
            if !info.baud_rates_kbit_s.contains(&b) {
                return Err(self.bad(
                    s,
                    "Baudrate",
                    s.get("Baudrate").unwrap_or_default(),
                    format!("[DeviceInfo] does not support {b} kbit/s (BaudRate_{b} is not 1)"),
                ));
            }
        }
        Ok(Some(DeviceCommissioning {
            node_id,
            node_name: Doc::string(Some(s), "NodeName"),
            baud_rate_kbit_s,
            net_number: self.number(s, "NetNumber", u32::MAX)?,
            network_name: Doc::string(Some(s), "NetworkName"),
            canopen_manager: self.flag(s, "CANopenManager")?,
            lss_serial_number: self.number(s, "LSS_SerialNumber", u32::MAX)?,
        }))
    }

    /// An object list section: SupportedObjects=N, 1..=N = index; every
    /// listed object must have its section.
    fn list(&self, name: &str, od: &ObjectDictionary) -> Result<Vec<u16>, EdsError> {
        let Some(s) = self.section(name) else {
            return Ok(Vec::new());
        };
        let n = self.required(s, "SupportedObjects")?;
        let count = match parse_int(n) {
            Some((c, _)) if (0..=0xFFFF).contains(&c) => c as usize,
            _ => return Err(self.bad(s, "SupportedObjects", n, "not a count")),
        };
        let mut out = Vec::with_capacity(count);
        for k in 1..=count {
            let key = k.to_string();
            let v = self.required(s, &key)?;
            let index = match parse_int(v) {
                Some((i, _)) if (0..=0xFFFF).contains(&i) => i as u16,
                _ => return Err(self.bad(s, &key, v, "not an object index")),
            };
            if out.contains(&index) {
                return Err(self.bad(s, &key, v, "listed twice"));
            }
            if od.object(index).is_none() {
                return Err(EdsError::MissingSection {
                    file: self.file.clone(),
                    section: format!("{index:04X}"),
                    reason: format!("listed in [{}] as {key}={v}", s.name),
                });
            }
            out.push(index);
        }
        Ok(out)
    }

    /// [DummyUsage] Dummy000N=1: data type N may be mapped as a gap; it gets
    /// a const, mappable VAR at index N unless the file defines that object.
    fn dummies(&self, od: &mut ObjectDictionary) -> Result<(), EdsError> {
        let Some(s) = self.section("DummyUsage") else {
            return Ok(());
        };
        for i in 1u16..=7 {
            let key = format!("Dummy{i:04}");
            if !self.flag(s, &key)? || od.object(i).is_some() {
                continue;
            }
            let Some(t) = DataType::from_code(i) else {
                continue;
            };
            od.add_var(Entry::new(i, 0, key, t, Access::Const).mappable())
                .map_err(|e| self.bad(s, &format!("Dummy{i:04}"), "1", e.to_string()))?;
        }
        Ok(())
    }

    fn objects(
        &self,
        node: Option<NodeId>,
        od: &mut ObjectDictionary,
        configured: &mut Vec<(u16, u8)>,
    ) -> Result<(), EdsError> {
        let mut objects: BTreeMap<u16, &Section> = BTreeMap::new();
        let mut subs: BTreeMap<u16, BTreeMap<u8, &Section>> = BTreeMap::new();
        let mut names: BTreeMap<u16, &Section> = BTreeMap::new();
        let mut values: BTreeMap<u16, &Section> = BTreeMap::new();
        for sec in &self.sections {
            match kind(&sec.name) {
                SectionKind::Object(i) => {
                    objects.insert(i, sec);
                }
                SectionKind::Sub(i, s) => {
                    if subs.entry(i).or_default().insert(s, sec).is_some() {
                        return Err(EdsError::DuplicateSection {
                            file: self.file.clone(),
                            section: sec.name.clone(),
                        });
                    }
                }
                SectionKind::Names(i) => {
                    names.insert(i, sec);
                }
                SectionKind::Values(i) => {
                    values.insert(i, sec);
                }
                SectionKind::Other => {}
            }
        }
        for (index, sec) in &subs {
            if !objects.contains_key(index) {
                let first = sec
                    .values()
                    .next()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                return Err(EdsError::MissingSection {
                    file: self.file.clone(),
                    section: format!("{index:04X}"),
                    reason: format!("needed by [{first}]"),
                });
            }
        }
        for (index, sec) in names.iter().chain(values.iter()) {
            let compact = objects
                .get(index)
                .and_then(|o| o.get("CompactSubObj"))
                .and_then(parse_int)
                .is_some_and(|(n, _)| n > 0);
            if !compact {
                return Err(EdsError::MissingKey {
                    file: self.file.clone(),
                    section: format!("{index:04X}"),
                    key: format!("CompactSubObj (needed by [{}])", sec.name),
                });
            }
        }

        for (&index, &sec) in &objects {
            let name = self.required(sec, "ParameterName")?.to_string();
            let object_type = match sec.get("ObjectType") {
                None => ObjectType::Var,
                Some(v) => match parse_int(v) {
                    Some((0x2 | 0x5 | 0x7, _)) => ObjectType::Var,
                    Some((0x8, _)) => ObjectType::Array,
                    Some((0x6 | 0x9, _)) => ObjectType::Record,
                    _ => {
                        return Err(self.bad(
                            sec,
                            "ObjectType",
                            v,
                            "not 0x7 VAR, 0x8 ARRAY or 0x9 RECORD",
                        ));
                    }
                },
            };
            let own_subs = subs.get(&index);
            let compact = match sec.get("CompactSubObj") {
                None => 0,
                Some(v) => match parse_int(v) {
                    Some((n, _)) if (0..=254).contains(&n) => n as u8,
                    _ => {
                        return Err(self.bad(
                            sec,
                            "CompactSubObj",
                            v,
                            "not a sub-index count 0..=254",
                        ))
                    }
                },
            };
            match object_type {
                ObjectType::Var => {
                    if let Some(first) = own_subs.and_then(|s| s.values().next()) {
                        return Err(self.bad(
                            sec,
                            "ObjectType",
                            sec.get("ObjectType").unwrap_or("(missing: VAR)"),
                            format!("a VAR has no sub-sections, but [{}] exists", first.name),
                        ));
                    }
                    let entry = self.entry(sec, index, 0, name, node, configured)?;
                    od.add_var(entry)
                        .map_err(|e| self.bad(sec, "ParameterName", &sec.name, e.to_string()))?;
                }
                _ if compact > 0 => {
                    let v = sec.get("CompactSubObj").unwrap_or_default();
                    if object_type != ObjectType::Array {
                        return Err(self.bad(
                            sec,
                            "CompactSubObj",
                            v,
                            "only an ARRAY (0x8) may be compact",
                        ));
                    }
                    if let Some(first) = own_subs.and_then(|s| s.values().next()) {
                        return Err(self.bad(
                            sec,
                            "CompactSubObj",
                            v,
                            format!(
                                "a compact ARRAY has no sub-sections, but [{}] exists",
                                first.name
                            ),
                        ));
                    }
                    self.compact(
                        sec,
                        index,
                        &name,
                        compact,
                        node,
                        names.get(&index),
                        values.get(&index),
                        od,
                        configured,
                    )?;
                }
                _ => {
                    let count = own_subs.map_or(0, BTreeMap::len);
                    if let Some(v) = sec.get("SubNumber") {
                        if parse_int(v).map(|(n, _)| n) != Some(count as i128) {
                            return Err(self.bad(
                                sec,
                                "SubNumber",
                                v,
                                format!("{count} sub-sections [{index:04X}subN] exist"),
                            ));
                        }
                    }
                    od.add_object(index, name, object_type)
                        .map_err(|e| self.bad(sec, "ParameterName", &sec.name, e.to_string()))?;
                    for (&s, &ssec) in own_subs.into_iter().flatten() {
                        let sname = self.required(ssec, "ParameterName")?.to_string();
                        let entry = self.entry(ssec, index, s, sname, node, configured)?;
                        od.add_entry(entry).map_err(|e| {
                            self.bad(ssec, "ParameterName", &ssec.name, e.to_string())
                        })?;
                    }
                }
            }
        }
        Ok(())
    }

    /// A compact ARRAY: sub 0 = `count` (UNSIGNED8, ro), subs 1..=count as
    /// the object section describes them, named by [xxxxName] and configured
    /// by [xxxxValue] (keys are decimal sub-indices).
    #[allow(clippy::too_many_arguments)]
    fn compact(
        &self,
        sec: &Section,
        index: u16,
        name: &str,
        count: u8,
        node: Option<NodeId>,
        names: Option<&&Section>,
        values: Option<&&Section>,
        od: &mut ObjectDictionary,
        configured: &mut Vec<(u16, u8)>,
    ) -> Result<(), EdsError> {
        let per_sub = |s: Option<&&Section>| -> Result<BTreeMap<u8, String>, EdsError> {
            let mut m = BTreeMap::new();
            let Some(s) = s else { return Ok(m) };
            for (k, v) in &s.keys {
                if k.eq_ignore_ascii_case("NrOfEntries") {
                    continue;
                }
                match parse_int(k) {
                    Some((n, false)) if (1..=count as i128).contains(&n) => {
                        m.insert(n as u8, v.clone());
                    }
                    _ => {
                        return Err(self.bad(
                            s,
                            k,
                            v,
                            format!("key is not a sub-index 1..={count}"),
                        ))
                    }
                }
            }
            let n = self.required(s, "NrOfEntries")?;
            if parse_int(n).map(|(n, _)| n) != Some(m.len() as i128) {
                return Err(self.bad(
                    s,
                    "NrOfEntries",
                    n,
                    format!("{} entries are listed", m.len()),
                ));
            }
            Ok(m)
        };
        let names = per_sub(names)?;
        let value_texts = per_sub(values)?;
        let add_err = |e: crate::canopen::od::OdError| {
            self.bad(sec, "CompactSubObj", &count.to_string(), e.to_string())
        };
        od.add_object(index, name, ObjectType::Array)
            .map_err(add_err)?;
        od.add_entry(
            Entry::new(
                index,
                0,
                "Highest sub-index supported",
                DataType::Unsigned8,
                Access::Ro,
            )
            .with_default(&[count]),
        )
        .map_err(add_err)?;
        let mut ignore = Vec::new();
        let template = self.entry(sec, index, 1, name.to_string(), node, &mut ignore)?;
        for sub in 1..=count {
            let mut e = template.clone();
            e.sub = sub;
            e.name = names
                .get(&sub)
                .cloned()
                .unwrap_or_else(|| format!("{name} {sub}"));
            if let Some(v) = value_texts.get(&sub) {
                e.value = encode(e.data_type, v, node).map_err(|r| {
                    let vs = values.map(|s| &s.name).cloned().unwrap_or_default();
                    EdsError::BadValue {
                        file: self.file.clone(),
                        section: vs,
                        key: sub.to_string(),
                        value: v.clone(),
                        reason: r,
                    }
                })?;
                configured.push((index, sub));
            }
            od.add_entry(e).map_err(add_err)?;
        }
        Ok(())
    }

    /// One entry from an object or sub-section.
    fn entry(
        &self,
        sec: &Section,
        index: u16,
        sub: u8,
        name: String,
        node: Option<NodeId>,
        configured: &mut Vec<(u16, u8)>,
    ) -> Result<Entry, EdsError> {
        let dt_text = self.required(sec, "DataType")?;
        let data_type = parse_int(dt_text)
            .and_then(|(c, _)| u16::try_from(c).ok())
            .and_then(DataType::from_code)
            .ok_or_else(|| self.bad(sec, "DataType", dt_text, "not a supported data type (BOOLEAN, INTEGER8..64, UNSIGNED8..64, REAL32/64, VISIBLE_STRING, OCTET_STRING, DOMAIN)"))?;
        let at = self.required(sec, "AccessType")?;
        let access = Access::from_eds(at)
            .ok_or_else(|| self.bad(sec, "AccessType", at, "not ro, wo, rw, rwr, rww or const"))?;
        let pdo_mappable = self.flag(sec, "PDOMapping")?;
        let value_of = |key: &str| -> Result<Option<Vec<u8>>, EdsError> {
            match sec.get(key) {
                None => Ok(None),
                Some(v) => encode(data_type, v, node)
                    .map(Some)
                    .map_err(|r| self.bad(sec, key, v, r)),
            }
        };
        let default = value_of("DefaultValue")?.unwrap_or_else(|| data_type.zero_value());
        let low_limit =
            value_of("LowLimit")?.filter(|_| sec.get("LowLimit").is_some_and(|v| !v.is_empty()));
        let high_limit =
            value_of("HighLimit")?.filter(|_| sec.get("HighLimit").is_some_and(|v| !v.is_empty()));
        if let (Some(lo), Some(hi)) = (&low_limit, &high_limit) {
            let probe =
                Entry::new(index, sub, "", data_type, Access::Rw).with_limits(None, Some(hi));
            if probe.check_value(lo).is_err() {
                let v = sec.get("LowLimit").unwrap_or_default();
                return Err(self.bad(sec, "LowLimit", v, "above HighLimit"));
            }
        }
        let value = match value_of("ParameterValue")? {
            Some(v) => {
                configured.push((index, sub));
                v
            }
            None => default.clone(),
        };
        Ok(Entry {
            index,
            sub,
            name,
            data_type,
            access,
            pdo_mappable,
            default,
            value,
            low_limit,
            high_limit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::canopen::pdo::{remap_writes, PdoComm, PdoMapping};
    use crate::canopen::sdo::{AbortCode, ObjectAccess};

    const EDS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/eds");

    fn node(n: u8) -> Option<NodeId> {
        NodeId::new(n)
    }

    fn shipped(name: &str, n: Option<NodeId>) -> ParsedFile {
        load(format!("{EDS_DIR}/{name}"), n).unwrap_or_else(|e| panic!("{e}"))
    }

    /// The expected default of an entry.
    #[derive(Debug, Clone, Copy)]
    enum D {
        U(u64),
        I(i64),
        S(&'static str),
    }

    use crate::canopen::od::Access::{Ro, Rw};
    use crate::canopen::od::DataType::{
        Integer16 as I16, Integer32 as I32, Integer8 as I8, Unsigned16 as U16, Unsigned32 as U32,
        Unsigned8 as U8, VisibleString as VS,
    };

    type Row = (u16, u8, DataType, Access, D, bool);

    fn comm_rows(rows: &mut Vec<Row>, node: u8, axis: bool) {
        let n = node as u64;
        rows.extend([
            (
                0x1000,
                0,
                U32,
                Ro,
                D::U(if axis { 0x0002_0192 } else { 0x0002_0194 }),
                false,
            ),
            (0x1001, 0, U8, Ro, D::U(0), false),
            (
                0x1008,
                0,
                VS,
                Ro,
                D::S(if axis {
                    "hisrig simulated axis"
                } else {
                    "hisrig simulated load cells"
                }),
                false,
            ),
            (0x1014, 0, U32, Rw, D::U(0x80 + n), false),
            (0x1016, 0, U8, Ro, D::U(1), false),
            (0x1016, 1, U32, Rw, D::U(0), false),
            (0x1017, 0, U16, Rw, D::U(0), false),
            (0x1018, 0, U8, Ro, D::U(4), false),
            (0x1018, 1, U32, Ro, D::U(0x0048_4953), false),
            (
                0x1018,
                2,
                U32,
                Ro,
                D::U(if axis { 0x402 } else { 0x404 }),
                false,
            ),
            (0x1018, 3, U32, Ro, D::U(0x0001_0000), false),
            (0x1018, 4, U32, Ro, D::U(0), false),
            (0x2100, 0, U8, Ro, D::U(8), false),
            (0x2100, 1, U32, Rw, D::U(0), false),
            (0x2100, 2, U32, Rw, D::U(0), false),
            (0x2100, 3, U8, Rw, D::U(0), false),
            (0x2100, 4, I32, Rw, D::I(0), false),
            (0x2100, 5, U8, Rw, D::U(0), false),
            (0x2100, 6, U8, Rw, D::U(0), false),
            (0x2100, 7, U8, Rw, D::U(0), false),
            (0x2100, 8, U16, Rw, D::U(0), false),
        ]);
        if axis {
            rows.extend([
                (0x1003, 0, U8, Rw, D::U(0), false),
                (0x1003, 1, U32, Ro, D::U(0), false),
                (0x1003, 2, U32, Ro, D::U(0), false),
                (0x1003, 3, U32, Ro, D::U(0), false),
                (0x1003, 4, U32, Ro, D::U(0), false),
                (0x1005, 0, U32, Rw, D::U(0x80), false),
                (0x1006, 0, U32, Rw, D::U(0), false),
                (0x1009, 0, VS, Ro, D::S("1.0"), false),
                (0x100A, 0, VS, Ro, D::S(env!("CARGO_PKG_VERSION")), false),
                (0x1029, 0, U8, Ro, D::U(1), false),
                (0x1029, 1, U8, Rw, D::U(0), false),
            ]);
        }
    }

    fn tpdo_comm_rows(rows: &mut Vec<Row>, n: u8, cob: u64) {
        let c = 0x1800 + n as u16;
        rows.extend([
            (c, 0, U8, Ro, D::U(5), false),
            (c, 1, U32, Rw, D::U(cob), false),
            (c, 2, U8, Rw, D::U(1), false),
            (c, 3, U16, Rw, D::U(0), false),
            (c, 5, U16, Rw, D::U(0), false),
        ]);
    }

    fn mapping_rows(rows: &mut Vec<Row>, index: u16, entries: &[u32]) {
        rows.push((index, 0, U8, Rw, D::U(entries.len() as u64), false));
        for sub in 1..=8u8 {
            let v = entries.get(sub as usize - 1).copied().unwrap_or(0);
            rows.push((index, sub, U32, Rw, D::U(v as u64), false));
        }
    }

    fn axis_rows(node: u8) -> Vec<Row> {
        let n = node as u64;
        let mut rows = Vec::new();
        comm_rows(&mut rows, node, true);
        rows.extend([
            (0x1400, 0, U8, Ro, D::U(2), false),
            (0x1400, 1, U32, Rw, D::U(0x200 + n), false),
            (0x1400, 2, U8, Rw, D::U(1), false),
            (0x1401, 0, U8, Ro, D::U(2), false),
            (0x1401, 1, U32, Rw, D::U(0x8000_0300 + n), false),
            (0x1401, 2, U8, Rw, D::U(1), false),
        ]);
        mapping_rows(&mut rows, 0x1600, &[0x6040_0010, 0x607A_0020]);
        mapping_rows(&mut rows, 0x1601, &[]);
        tpdo_comm_rows(&mut rows, 0, 0x180 + n);
        tpdo_comm_rows(&mut rows, 1, 0x8000_0280 + n);
        mapping_rows(&mut rows, 0x1A00, &[0x6041_0010, 0x6064_0020, 0x6077_0010]);
        mapping_rows(&mut rows, 0x1A01, &[]);
        rows.extend([
            (0x603F, 0, U16, Ro, D::U(0), false),
            (0x6040, 0, U16, Rw, D::U(0), true),
            (0x6041, 0, U16, Ro, D::U(0), true),
            (0x605A, 0, I16, Rw, D::I(2), false),
            (0x6060, 0, I8, Rw, D::I(0), false),
            (0x6061, 0, I8, Ro, D::I(0), false),
            (0x6064, 0, I32, Ro, D::I(0), true),
            (0x6065, 0, U32, Rw, D::U(50_000), false),
            (0x606C, 0, I32, Ro, D::I(0), true),
            (0x6076, 0, U32, Rw, D::U(60_000_000), false),
            (0x6077, 0, I16, Ro, D::I(0), true),
            (0x607A, 0, I32, Rw, D::I(0), true),
            (0x607D, 0, U8, Ro, D::U(2), false),
            (0x607D, 1, I32, Rw, D::I(-150_000), false),
            (0x607D, 2, I32, Rw, D::I(150_000), false),
            (0x60B1, 0, I32, Rw, D::I(0), true),
            (0x60B2, 0, I16, Rw, D::I(0), true),
            (0x60C2, 0, U8, Ro, D::U(2), false),
            (0x60C2, 1, U8, Rw, D::U(1), false),
            (0x60C2, 2, I8, Rw, D::I(-3), false),
            (0x60F4, 0, I32, Ro, D::I(0), true),
            (0x6502, 0, U32, Ro, D::U(0x80), false),
        ]);
        rows
    }

    fn forces_rows(node: u8) -> Vec<Row> {
        let n = node as u64;
        let mut rows = Vec::new();
        comm_rows(&mut rows, node, false);
        tpdo_comm_rows(&mut rows, 0, 0x180 + n);
        tpdo_comm_rows(&mut rows, 1, 0x280 + n);
        tpdo_comm_rows(&mut rows, 2, 0x380 + n);
        mapping_rows(&mut rows, 0x1A00, &[0x9130_0120, 0x9130_0220]);
        mapping_rows(
            &mut rows,
            0x1A01,
            &[0x7130_0310, 0x7130_0410, 0x7130_0510, 0x7130_0610],
        );
        mapping_rows(&mut rows, 0x1A02, &[0x7130_0710, 0x7130_0810]);
        for index in [0x6131, 0x6132, 0x7130, 0x9130] {
            rows.push((index, 0, U8, Ro, D::U(8), false));
        }
        for ch in 1..=8u8 {
            let force = ch <= 2;
            rows.push((
                0x6131,
                ch,
                U32,
                Ro,
                D::U(if force { 0x0021_0000 } else { 0x0322_0000 }),
                false,
            ));
            rows.push((0x6132, ch, U8, Ro, D::U(force as u64), false));
            rows.push((0x7130, ch, I16, Ro, D::I(0), true));
            rows.push((0x9130, ch, I32, Ro, D::I(0), true));
        }
        rows
    }

    fn check_rows(file: &ParsedFile, rows: &[Row]) {
        let od = &file.od;
        for &(index, sub, t, a, d, pdo) in rows {
            let e = od
                .get(index, sub)
                .unwrap_or_else(|| panic!("0x{index:04X} sub {sub} missing"));
            let what = format!("0x{index:04X} sub {sub} ({})", e.name);
            assert_eq!(e.data_type, t, "{what}");
            assert_eq!(e.access, a, "{what}");
            assert_eq!(e.pdo_mappable, pdo, "{what}");
            let expect = match d {
                D::U(v) => v.to_le_bytes()[..t.size_bytes().unwrap()].to_vec(),
                D::I(v) => v.to_le_bytes()[..t.size_bytes().unwrap()].to_vec(),
                D::S(s) => s.as_bytes().to_vec(),
            };
            assert_eq!(e.default, expect, "{what} default");
        }
        // Nothing beyond the plan.
        let mut want: Vec<(u16, u8)> = rows.iter().map(|r| (r.0, r.1)).collect();
        want.sort_unstable();
        want.dedup();
        assert_eq!(want.len(), rows.len(), "a row is listed twice");
        let got: Vec<(u16, u8)> = od.entries().iter().map(|e| (e.index, e.sub)).collect();
        assert_eq!(got, want);
        // Every object is in exactly one list, and only there.
        let mut listed: Vec<u16> = file
            .mandatory_objects
            .iter()
            .chain(&file.optional_objects)
            .chain(&file.manufacturer_objects)
            .copied()
            .collect();
        listed.sort_unstable();
        let objects: Vec<u16> = od.objects().iter().map(|o| o.index).collect();
        assert_eq!(listed, objects);
        assert_eq!(file.mandatory_objects, [0x1000, 0x1001, 0x1018]);
        assert_eq!(file.manufacturer_objects, [0x2100]);
    }

    #[test]
    fn the_axis_eds_has_every_object_of_the_plan_for_nodes_1_and_2() {
        for n in [1, 2] {
            let f = shipped("hisrig-sim-axis.eds", node(n));
            check_rows(&f, &axis_rows(n));
            assert!(!f.is_dcf());
            assert!(f.configured().is_empty() && f.downloads().is_empty());
            assert_eq!(f.node, node(n));
            // Values start at the defaults.
            assert!(f.od.entries().iter().all(|e| e.value == e.default));
        }
        let f = shipped("hisrig-sim-axis.eds", node(2));
        assert_eq!(f.od.u32(0x1800, 1), Ok(0x182));
        assert_eq!(f.od.u32(0x1400, 1), Ok(0x202));
        assert_eq!(f.od.u32(0x1401, 1), Ok(0x8000_0302));
        assert_eq!(f.od.u32(0x1801, 1), Ok(0x8000_0282));
        assert_eq!(f.od.u32(0x1014, 0), Ok(0x82));
        let o = |i| f.od.object(i).unwrap().object_type;
        assert_eq!(o(0x1018), ObjectType::Record);
        assert_eq!(o(0x1003), ObjectType::Array);
        assert_eq!(o(0x607D), ObjectType::Array);
        assert_eq!(o(0x60C2), ObjectType::Record);
        assert_eq!(o(0x6040), ObjectType::Var);
        assert_eq!(
            f.od.object(0x2100).unwrap().name,
            "Simulated fault injection"
        );
        assert_eq!(f.od.get(0x6041, 0).unwrap().name, "Statusword");
        let d = &f.device_info;
        assert_eq!(d.vendor_name, "hisrig");
        assert_eq!(d.vendor_number, Some(0x0048_4953));
        assert_eq!(d.product_name, "hisrig simulated axis");
        assert_eq!(d.product_number, Some(0x402));
        assert_eq!(d.revision_number, Some(0x0001_0000));
        assert_eq!(d.order_code, "hisrig-sim-axis");
        assert_eq!(d.baud_rates_kbit_s, [125, 250, 500, 1000]);
        assert_eq!(d.granularity, 8);
        assert_eq!((d.nr_of_rx_pdo, d.nr_of_tx_pdo), (2, 2));
        assert!(d.simple_boot_up_slave && !d.simple_boot_up_master && !d.lss_supported);
        assert_eq!(f.file_info.file_name, "hisrig-sim-axis.eds");
        assert_eq!(f.file_info.eds_version, "4.0");
        // The mappings the plan names read back and check against the objects.
        let tpdo1 = PdoMapping::read_from(&f.od, PdoDirection::Transmit, 0).unwrap();
        assert_eq!(
            tpdo1,
            PdoMapping::from_raw(&[0x6041_0010, 0x6064_0020, 0x6077_0010]).unwrap()
        );
        assert_eq!(tpdo1.frame_len(), 8);
        let rpdo1 = PdoMapping::read_from(&f.od, PdoDirection::Receive, 0).unwrap();
        assert_eq!(rpdo1.frame_len(), 6);
        assert!(PdoMapping::read_from(&f.od, PdoDirection::Receive, 1)
            .unwrap()
            .is_empty());
        assert_eq!(
            PdoComm::read_from(&f.od, PdoDirection::Transmit, 0),
            Ok(PdoComm::sync(0x182))
        );
    }

    #[test]
    fn the_forces_eds_has_every_object_of_the_plan_for_node_3() {
        let f = shipped("hisrig-sim-forces.eds", node(3));
        check_rows(&f, &forces_rows(3));
        assert_eq!(f.od.u32(0x1800, 1), Ok(0x183));
        assert_eq!(f.od.u32(0x1801, 1), Ok(0x283));
        assert_eq!(f.od.u32(0x1802, 1), Ok(0x383));
        assert_eq!(
            (f.device_info.nr_of_rx_pdo, f.device_info.nr_of_tx_pdo),
            (0, 3)
        );
        assert_eq!(f.device_info.product_number, Some(0x404));
        for (n, bytes) in [(0, 8), (1, 8), (2, 4)] {
            let m = PdoMapping::read_from(&f.od, PdoDirection::Transmit, n).unwrap();
            assert_eq!(m.frame_len(), bytes);
        }
    }

    #[test]
    fn nodeid_needs_a_node() {
        let e = load(format!("{EDS_DIR}/hisrig-sim-axis.eds"), None).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("hisrig-sim-axis.eds: [1014] DefaultValue=$NODEID+0x80: uses $NODEID"),
            "{msg}"
        );
    }

    /// The left DCF's downloads, as the plan's PDO set and start-up need them.
    fn left_downloads() -> Vec<(u16, u8, Vec<u8>)> {
        let u32b = |v: u32| v.to_le_bytes().to_vec();
        let u16b = |v: u16| v.to_le_bytes().to_vec();
        vec![
            (0x1006, 0, u32b(1000)),
            (0x1016, 1, u32b(0x007F_0064)),
            (0x1017, 0, u16b(100)),
            // RPDO1
            (0x1400, 1, u32b(0x8000_0201)),
            (0x1400, 2, vec![1]),
            (0x1600, 0, vec![0]),
            (0x1600, 1, u32b(0x6040_0010)),
            (0x1600, 2, u32b(0x607A_0020)),
            (0x1600, 0, vec![2]),
            (0x1400, 1, u32b(0x201)),
            // RPDO2 (stays invalid and empty)
            (0x1401, 1, u32b(0x8000_0301)),
            (0x1401, 2, vec![1]),
            (0x1601, 0, vec![0]),
            // TPDO1
            (0x1800, 1, u32b(0x8000_0181)),
            (0x1800, 2, vec![1]),
            (0x1800, 3, u16b(0)),
            (0x1800, 5, u16b(0)),
            (0x1A00, 0, vec![0]),
            (0x1A00, 1, u32b(0x6041_0010)),
            (0x1A00, 2, u32b(0x6064_0020)),
            (0x1A00, 3, u32b(0x6077_0010)),
            (0x1A00, 0, vec![3]),
            (0x1800, 1, u32b(0x181)),
            // TPDO2 (stays invalid and empty)
            (0x1801, 1, u32b(0x8000_0281)),
            (0x1801, 2, vec![1]),
            (0x1801, 3, u16b(0)),
            (0x1801, 5, u16b(0)),
            (0x1A01, 0, vec![0]),
            // Application
            (0x6060, 0, vec![8]),
            (0x60C2, 1, vec![1]),
            (0x60C2, 2, vec![(-3i8) as u8]),
        ]
    }

    #[test]
    fn the_axis_dcfs_configure_and_download_in_the_safe_order() {
        let f = shipped("hisrig-sim-left.dcf", None);
        assert!(f.is_dcf());
        let c = f.commissioning.as_ref().unwrap();
        assert_eq!(c.node_id, node(1));
        assert_eq!(c.node_name, "left");
        assert_eq!(c.baud_rate_kbit_s, Some(1000));
        assert_eq!(c.network_name, "hisrig");
        assert_eq!(f.node, node(1));
        // The DCF is the EDS plus values: same entries, types and defaults.
        check_rows(&f, &axis_rows(1));
        assert_eq!(f.od.u32(0x1006, 0), Ok(1000));
        assert_eq!(f.od.get(0x1006, 0).unwrap().default, 0u32.to_le_bytes());
        assert_eq!(f.od.u16(0x1017, 0), Ok(100));
        assert_eq!(f.od.u32(0x1016, 1), Ok(0x007F_0064));
        assert_eq!(f.od.i8(0x6060, 0), Ok(8));
        assert_eq!((f.od.u8(0x60C2, 1), f.od.i8(0x60C2, 2)), (Ok(1), Ok(-3)));
        let d = f.downloads();
        assert_eq!(d, left_downloads());

        // The PDO part is exactly what remap_writes makes of the DCF's own PDO
        // set, so the master's remapping and a DCF download agree.
        let mut from_pdo = Vec::new();
        for (direction, n) in [
            (PdoDirection::Receive, 0),
            (PdoDirection::Receive, 1),
            (PdoDirection::Transmit, 0),
            (PdoDirection::Transmit, 1),
        ] {
            let comm = PdoComm::read_from(&f.od, direction, n).unwrap();
            let map = PdoMapping::read_from(&f.od, direction, n).unwrap();
            from_pdo.extend(remap_writes(direction, n, &comm, &map));
        }
        assert_eq!(d[3..d.len() - 3], from_pdo[..]);

        // Downloading into the EDS's dictionary is accepted write by write and
        // leaves it equal to the DCF's.
        let mut eds = shipped("hisrig-sim-axis.eds", node(1));
        for (index, sub, data) in &d {
            eds.od
                .write(*index, *sub, data)
                .unwrap_or_else(|a| panic!("0x{index:04X} sub {sub}: {a}"));
        }
        for e in f.od.entries() {
            assert_eq!(
                eds.od.get(e.index, e.sub).unwrap().value,
                e.value,
                "0x{:04X} sub {}",
                e.index,
                e.sub
            );
        }

        let r = shipped("hisrig-sim-right.dcf", None);
        assert_eq!(r.node, node(2));
        assert_eq!(r.commissioning.as_ref().unwrap().node_name, "right");
        check_rows(&r, &axis_rows(2));
        let d = r.downloads();
        assert_eq!(d.len(), left_downloads().len());
        assert_eq!(d[3], (0x1400, 1, 0x8000_0202u32.to_le_bytes().to_vec()));
        assert_eq!(d[22], (0x1800, 1, 0x182u32.to_le_bytes().to_vec()));
        // A node given by the caller wins over NodeID (the master compares).
        let r1 = shipped("hisrig-sim-right.dcf", node(5));
        assert_eq!(r1.node, node(5));
        assert_eq!(r1.od.get(0x1014, 0).unwrap().default, 0x85u32.to_le_bytes());
        assert_eq!(r1.commissioning.unwrap().node_id, node(2));
    }

    #[test]
    fn the_forces_dcf_configures_heartbeats_and_three_tpdos() {
        let f = shipped("hisrig-sim-forces.dcf", None);
        assert_eq!(f.node, node(3));
        check_rows(&f, &forces_rows(3));
        let d = f.downloads();
        let u32b = |v: u32| v.to_le_bytes().to_vec();
        assert_eq!(
            &d[..2],
            &[
                (0x1016, 1, u32b(0x007F_0064)),
                (0x1017, 0, 100u16.to_le_bytes().to_vec())
            ]
        );
        let mut from_pdo = Vec::new();
        for n in 0..3 {
            let comm = PdoComm::read_from(&f.od, PdoDirection::Transmit, n).unwrap();
            let map = PdoMapping::read_from(&f.od, PdoDirection::Transmit, n).unwrap();
            from_pdo.extend(remap_writes(PdoDirection::Transmit, n, &comm, &map));
        }
        assert_eq!(d[2..], from_pdo[..]);
        assert_eq!(d.last().unwrap(), &(0x1802, 1, u32b(0x383)));
    }

    fn mini(objects: &str) -> String {
        format!("[DeviceInfo]\nBaudRate_500=1\n\n{objects}")
    }

    fn var_section(index: &str, data_type: &str, default: &str) -> String {
        format!("[{index}]\nParameterName=x\nObjectType=0x7\nDataType={data_type}\nAccessType=rw\nDefaultValue={default}\n")
    }

    fn default_of(data_type: &str, default: &str, n: Option<NodeId>) -> Result<Vec<u8>, EdsError> {
        parse(&mini(&var_section("2000", data_type, default)), n)
            .map(|f| f.od.get(0x2000, 0).unwrap().default.clone())
    }

    #[test]
    fn number_formats() {
        let u32d = |s: &str| {
            default_of("0x0007", s, node(5)).map(|b| u32::from_le_bytes(b.try_into().unwrap()))
        };
        assert_eq!(u32d("1000").unwrap(), 1000);
        assert_eq!(u32d("0x3E8").unwrap(), 1000);
        assert_eq!(u32d("0X3e8").unwrap(), 1000);
        assert_eq!(u32d("01750").unwrap(), 1000); // octal
        assert_eq!(u32d("0").unwrap(), 0);
        assert_eq!(u32d("").unwrap(), 0);
        assert_eq!(u32d("  42  ").unwrap(), 42);
        assert_eq!(u32d("$NODEID+0x180").unwrap(), 0x185);
        assert_eq!(u32d("0x180+$NODEID").unwrap(), 0x185);
        assert_eq!(u32d("$nodeid + 0x180").unwrap(), 0x185);
        assert_eq!(u32d("$NODEID").unwrap(), 5);
        assert_eq!(u32d("0x80000300+$NODEID").unwrap(), 0x8000_0305);
        assert_eq!(u32d("0xFFFFFFFF").unwrap(), u32::MAX);
        for bad in [
            "0x1_0000_0000",
            "0x100000000",
            "-1",
            "08",
            "0x",
            "12a",
            "$NODEID-1",
            "$NODEID+",
            "1.5",
        ] {
            assert!(u32d(bad).is_err(), "{bad}");
        }
        let i8d = |s: &str| default_of("0x0002", s, None).map(|b| b[0] as i8);
        assert_eq!(i8d("-3").unwrap(), -3);
        assert_eq!(i8d("0xFD").unwrap(), -3); // two's complement in hex
        assert_eq!(i8d("-0x80").unwrap(), -128);
        assert_eq!(i8d("127").unwrap(), 127);
        assert!(i8d("128").is_err()); // decimal is a value, not a bit pattern
        assert!(i8d("-129").is_err());
        assert!(i8d("0x100").is_err());
        let i64d = |s: &str| {
            default_of("0x0015", s, None).map(|b| i64::from_le_bytes(b.try_into().unwrap()))
        };
        assert_eq!(i64d("-9223372036854775808").unwrap(), i64::MIN);
        assert_eq!(i64d("0xFFFFFFFFFFFFFFFF").unwrap(), -1);
        let u64d = |s: &str| {
            default_of("0x001B", s, None).map(|b| u64::from_le_bytes(b.try_into().unwrap()))
        };
        assert_eq!(u64d("18446744073709551615").unwrap(), u64::MAX);
        assert_eq!(default_of("0x0001", "1", None).unwrap(), [1]);
        assert!(default_of("0x0001", "2", None).is_err());
        let r32 = default_of("0x0008", "1.5", None).unwrap();
        assert_eq!(f32::from_le_bytes(r32.try_into().unwrap()), 1.5);
        let r32 = default_of("0x0008", "0x3FC00000", None).unwrap();
        assert_eq!(f32::from_le_bytes(r32.try_into().unwrap()), 1.5);
        let r64 = default_of("0x0011", "-2.25e3", None).unwrap();
        assert_eq!(f64::from_le_bytes(r64.try_into().unwrap()), -2250.0);
        assert!(default_of("0x0008", "1e39", None).is_err());
        assert_eq!(
            default_of("0x0009", "hello world", None).unwrap(),
            b"hello world"
        );
        assert_eq!(default_of("0x0009", "", None).unwrap(), b"");
        assert_eq!(
            default_of("0x000A", "01 ab FF", None).unwrap(),
            [0x01, 0xAB, 0xFF]
        );
        assert_eq!(default_of("0x000F", "", None).unwrap(), b"");
        assert!(default_of("0x000A", "abc", None).is_err());
        // DataType and ObjectType take the same formats.
        assert_eq!(default_of("7", "1", None).unwrap(), 1u32.to_le_bytes());
        assert_eq!(default_of("07", "1", None).unwrap(), 1u32.to_le_bytes());
        // A missing DefaultValue is zero.
        let f = parse(
            &mini("[2000]\nParameterName=x\nDataType=0x0006\nAccessType=ro\n"),
            None,
        )
        .unwrap();
        assert_eq!(f.od.get(0x2000, 0).unwrap().default, [0, 0]);
        assert_eq!(f.od.object(0x2000).unwrap().object_type, ObjectType::Var);
    }

    #[test]
    fn limits_are_read_and_enforced() {
        let text = mini(
            "[2000]\nParameterName=x\nDataType=0x0003\nAccessType=rw\nDefaultValue=0\nLowLimit=-100\nHighLimit=0x64\n\n\
             [2001]\nParameterName=y\nDataType=0x0005\nAccessType=rw\nDefaultValue=0\nLowLimit=\nHighLimit=\n",
        );
        let mut f = parse(&text, None).unwrap();
        let e = f.od.get(0x2000, 0).unwrap();
        assert_eq!(e.low_limit.as_deref(), Some(&(-100i16).to_le_bytes()[..]));
        assert_eq!(e.high_limit.as_deref(), Some(&100i16.to_le_bytes()[..]));
        assert_eq!(f.od.get(0x2001, 0).unwrap().low_limit, None);
        assert_eq!(
            f.od.write(0x2000, 0, &101i16.to_le_bytes()),
            Err(AbortCode::VALUE_TOO_HIGH)
        );
        assert_eq!(
            f.od.write(0x2000, 0, &(-101i16).to_le_bytes()),
            Err(AbortCode::VALUE_TOO_LOW)
        );
        assert_eq!(f.od.write(0x2000, 0, &(-100i16).to_le_bytes()), Ok(()));
        let bad = mini(
            "[2000]\nParameterName=x\nDataType=0x0003\nAccessType=rw\nLowLimit=5\nHighLimit=4\n",
        );
        let e = parse(&bad, None).unwrap_err().to_string();
        assert_eq!(e, "(text): [2000] LowLimit=5: above HighLimit");
        // The shipped mapping counts stop at 8.
        let mut axis = shipped("hisrig-sim-axis.eds", node(1));
        assert_eq!(
            axis.od.write(0x1600, 0, &[9]),
            Err(AbortCode::VALUE_TOO_HIGH)
        );
        assert_eq!(
            axis.od.write(0x6041, 0, &[0, 0]),
            Err(AbortCode::WRITE_OF_READ_ONLY)
        );
        assert_eq!(
            axis.od.write(0x6040, 0, &[0, 0, 0]),
            Err(AbortCode::LENGTH_TOO_HIGH)
        );
        assert_eq!(
            axis.od.write(0x1018, 5, &[0; 4]),
            Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST)
        );
        assert_eq!(
            axis.od.write(0x6042, 0, &[0; 2]),
            Err(AbortCode::OBJECT_DOES_NOT_EXIST)
        );
    }

    #[test]
    fn compact_arrays_with_names_and_values() {
        let text = mini(
            "[OptionalObjects]\nSupportedObjects=2\n1=0x6131\n2=0x1016\n\n\
             [6131]\nParameterName=Unit\nObjectType=0x8\nDataType=0x0007\nAccessType=rw\nDefaultValue=0x00210000\nPDOMapping=0\nCompactSubObj=4\n\n\
             [6131Name]\nNrOfEntries=2\n1=force left\n3=p_ul\n\n\
             [6131Value]\nNrOfEntries=1\n4=0x03220000\n\n\
             [1016]\nParameterName=Consumer heartbeat time\nObjectType=8\nDataType=7\nAccessType=rw\nDefaultValue=$NODEID+0x10000\nCompactSubObj=2\n",
        );
        let f = parse(&text, node(3)).unwrap();
        let od = &f.od;
        assert_eq!(od.object(0x6131).unwrap().object_type, ObjectType::Array);
        assert_eq!(od.subs(0x6131).len(), 5);
        let s0 = od.get(0x6131, 0).unwrap();
        assert_eq!(
            (s0.data_type, s0.access, s0.default.as_slice()),
            (DataType::Unsigned8, Access::Ro, &[4u8][..])
        );
        assert_eq!(od.get(0x6131, 1).unwrap().name, "force left");
        assert_eq!(od.get(0x6131, 2).unwrap().name, "Unit 2");
        assert_eq!(od.get(0x6131, 3).unwrap().name, "p_ul");
        for sub in 1..=4 {
            let e = od.get(0x6131, sub).unwrap();
            assert_eq!((e.data_type, e.access), (DataType::Unsigned32, Access::Rw));
            assert_eq!(e.default, 0x0021_0000u32.to_le_bytes());
        }
        assert_eq!(od.u32(0x6131, 3), Ok(0x0021_0000));
        assert_eq!(od.u32(0x6131, 4), Ok(0x0322_0000));
        assert_eq!(f.configured(), &[(0x6131, 4)]);
        assert_eq!(
            f.downloads(),
            vec![(0x6131, 4, 0x0322_0000u32.to_le_bytes().to_vec())]
        );
        assert_eq!(od.u32(0x1016, 2), Ok(0x0001_0003));
        assert_eq!(f.optional_objects, [0x6131, 0x1016]);

        let errors = [
            (
                "[2000]\nParameterName=x\nObjectType=0x9\nDataType=7\nAccessType=rw\nCompactSubObj=2\n",
                "(text): [2000] CompactSubObj=2: only an ARRAY (0x8) may be compact",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x8\nDataType=7\nAccessType=rw\nCompactSubObj=2\n[2000Name]\nNrOfEntries=2\n1=a\n",
                "(text): [2000Name] NrOfEntries=2: 1 entries are listed",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x8\nDataType=7\nAccessType=rw\nCompactSubObj=2\n[2000Value]\nNrOfEntries=1\n3=1\n",
                "(text): [2000Value] 3=1: key is not a sub-index 1..=2",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x8\nDataType=7\nAccessType=rw\nCompactSubObj=1\n[2000Value]\nNrOfEntries=1\n1=-1\n",
                "(text): [2000Value] 1=-1: out of range for UNSIGNED32 (0..=4294967295)",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x8\nDataType=7\nAccessType=rw\nCompactSubObj=1\n[2000sub0]\nParameterName=n\nDataType=5\nAccessType=ro\n",
                "(text): [2000] CompactSubObj=1: a compact ARRAY has no sub-sections, but [2000sub0] exists",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x8\nSubNumber=1\n[2000Name]\nNrOfEntries=1\n1=a\n",
                "(text): [2000] has no CompactSubObj (needed by [2000Name])",
            ),
        ];
        for (text, msg) in errors {
            assert_eq!(parse(&mini(text), None).unwrap_err().to_string(), msg);
        }
    }

    #[test]
    fn sections_keys_comments_and_line_ends() {
        let text = "; a comment\r\n[deviceinfo]\r\nbaudrate_1000=1\r\n  ; indented comment\r\n# hash comment\r\n\
                    [1018]\r\nparametername=Identity\r\nobjecttype=0x9\r\nsubnumber=2\r\n\r\n\
                    [1018SUB0]\r\nParameterName=n\r\nDATATYPE=0x0005\r\naccesstype=RO\r\nDefaultValue=1\r\n\r\n\
                    [1018Sub1]\r\nParameterName=Vendor-ID\r\nDataType=0x0007\r\nAccessType=Const\r\nDefaultValue=0x00484953\r\nPDOMapping=0\r\n";
        let f = parse(text, None).unwrap();
        assert_eq!(f.device_info.baud_rates_kbit_s, [1000]);
        assert_eq!(f.od.u32(0x1018, 1), Ok(0x0048_4953));
        assert_eq!(f.od.get(0x1018, 1).unwrap().access, Access::Const);
        assert_eq!(f.od.get(0x1018, 0).unwrap().access, Access::Ro);
        assert_eq!(f.od.object(0x1018).unwrap().name, "Identity");
        // Sub-indices are hex.
        let f = parse(
            &mini("[2000]\nParameterName=x\nObjectType=0x9\n[2000subA]\nParameterName=ten\nDataType=5\nAccessType=rw\n[2000sub10]\nParameterName=sixteen\nDataType=5\nAccessType=rw\n"),
            None,
        )
        .unwrap();
        assert_eq!(f.od.get(0x2000, 10).unwrap().name, "ten");
        assert_eq!(f.od.get(0x2000, 16).unwrap().name, "sixteen");
        // [DummyUsage] adds the dummy entries that may be mapped.
        let f = parse(
            &mini("[DummyUsage]\nDummy0001=0\nDummy0002=1\nDummy0005=1\n"),
            None,
        )
        .unwrap();
        assert!(f.od.get(0x0001, 0).is_none());
        assert_eq!(f.od.get(0x0002, 0).unwrap().data_type, DataType::Integer8);
        assert!(f.od.get(0x0005, 0).unwrap().pdo_mappable);
        // Both spellings of the commissioning section.
        for s in ["DeviceComissioning", "DeviceCommissioning"] {
            let f = parse(
                &format!("{}[{s}]\nNodeID=0x7F\nBaudrate=500\n", mini("")),
                None,
            )
            .unwrap();
            assert_eq!(f.node, node(127));
            assert_eq!(f.commissioning.unwrap().baud_rate_kbit_s, Some(500));
        }
    }

    #[test]
    fn errors_name_file_section_key_and_value() {
        let cases: &[(&str, &str)] = &[
            (
                "[2000]\nParameterName=x\nDataType=0x0007\nAccessType=rw\nDefaultValue=0x1FFFFFFFF\n",
                "(text): [2000] DefaultValue=0x1FFFFFFFF: out of range for UNSIGNED32 (0..=4294967295)",
            ),
            (
                "[2000]\nParameterName=x\nDataType=0x0007\nAccessType=rw\nDefaultValue=12z\n",
                "(text): [2000] DefaultValue=12z: not a number (decimal, 0x hex or octal with a leading 0)",
            ),
            (
                "[2000]\nParameterName=x\nDataType=0x0007\nAccessType=rw\nParameterValue=x+$NODEID\n",
                "(text): [2000] ParameterValue=x+$NODEID: \"x\" is neither $NODEID nor a number",
            ),
            (
                "[2000]\nParameterName=x\nDataType=0x0010\nAccessType=rw\n",
                "(text): [2000] DataType=0x0010: not a supported data type (BOOLEAN, INTEGER8..64, UNSIGNED8..64, REAL32/64, VISIBLE_STRING, OCTET_STRING, DOMAIN)",
            ),
            (
                "[2000]\nParameterName=x\nDataType=0x0007\nAccessType=rx\n",
                "(text): [2000] AccessType=rx: not ro, wo, rw, rwr, rww or const",
            ),
            (
                "[2000]\nParameterName=x\nDataType=0x0007\nAccessType=rw\nPDOMapping=2\n",
                "(text): [2000] PDOMapping=2: not a number in 0..=1",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x3\n",
                "(text): [2000] ObjectType=0x3: not 0x7 VAR, 0x8 ARRAY or 0x9 RECORD",
            ),
            ("[2000]\nParameterName=x\nAccessType=rw\n", "(text): [2000] has no DataType"),
            ("[2000]\nDataType=7\nAccessType=rw\n", "(text): [2000] has no ParameterName"),
            (
                "[2000sub1]\nParameterName=x\nDataType=7\nAccessType=rw\n",
                "(text): no section [2000] (needed by [2000sub1])",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x9\nSubNumber=3\n[2000sub0]\nParameterName=n\nDataType=5\nAccessType=ro\n",
                "(text): [2000] SubNumber=3: 1 sub-sections [2000subN] exist",
            ),
            (
                "[2000]\nParameterName=x\nDataType=7\nAccessType=rw\n[2000sub1]\nParameterName=y\nDataType=7\nAccessType=rw\n",
                "(text): [2000] ObjectType=(missing: VAR): a VAR has no sub-sections, but [2000sub1] exists",
            ),
            (
                "[OptionalObjects]\nSupportedObjects=2\n1=0x2000\n2=0x2001\n[2000]\nParameterName=x\nDataType=7\nAccessType=rw\n",
                "(text): no section [2001] (listed in [OptionalObjects] as 2=0x2001)",
            ),
            (
                "[OptionalObjects]\nSupportedObjects=2\n1=0x2000\n[2000]\nParameterName=x\nDataType=7\nAccessType=rw\n",
                "(text): [OptionalObjects] has no 2",
            ),
            (
                "[2000]\nParameterName=x\nDataType=7\nAccessType=rw\n[2000]\nParameterName=y\n",
                "(text): section [2000] appears twice",
            ),
            (
                "[2000]\nParameterName=x\nDataType=7\nDataType=5\nAccessType=rw\n",
                "(text): [2000] DataType appears twice",
            ),
            (
                "[2000]\nParameterName=x\nObjectType=0x9\n[2000sub1]\nParameterName=a\nDataType=5\nAccessType=rw\n[2000sub01]\nParameterName=b\nDataType=5\nAccessType=rw\n",
                "(text): section [2000sub01] appears twice",
            ),
            ("[DeviceComissioning]\nNodeID=128\n", "(text): [DeviceComissioning] NodeID=128: not a node id 1..=127"),
            (
                "[DeviceComissioning]\nBaudrate=250\n",
                "(text): [DeviceComissioning] Baudrate=250: [DeviceInfo] does not support 250 kbit/s (BaudRate_250 is not 1)",
            ),
            (
                "[2000]\nParameterName=x\nDataType=9\nAccessType=rw\nDefaultValue=caf\u{e9}\n",
                "(text): [2000] DefaultValue=caf\u{e9}: '\u{e9}' is not a VISIBLE_STRING character",
            ),
        ];
        for (text, msg) in cases {
            let e = parse(&mini(text), None).unwrap_err();
            assert_eq!(e.to_string(), *msg, "{text}");
        }
        let e = parse("[FileInfo]\nFileName=x\n", None)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "(text): no section [DeviceInfo] (mandatory in every EDS and DCF)"
        );
        let e = parse("[DeviceInfo\nx=1\n", None).unwrap_err();
        assert!(matches!(e, EdsError::Syntax { .. }), "{e}");
        // load names the path, also when the file is missing.
        let e = load("/nonexistent/dir/x.eds", None).unwrap_err();
        assert!(matches!(e, EdsError::Io { .. }));
        assert!(e.to_string().starts_with("/nonexistent/dir/x.eds: "), "{e}");
        let path = std::env::temp_dir().join(format!("hisrig-eds-test-{}.dcf", std::process::id()));
        std::fs::write(
            &path,
            mini("[2000]\nParameterName=x\nDataType=5\nAccessType=rw\nParameterValue=256\n"),
        )
        .unwrap();
        let e = load(&path, None).unwrap_err().to_string();
        let _ = std::fs::remove_file(&path);
        assert_eq!(
            e,
            format!(
                "{}: [2000] ParameterValue=256: out of range for UNSIGNED8 (0..=255)",
                path.display()
            )
        );
    }

    #[test]
    fn downloads_skip_read_only_values_and_invalidate_pdos_even_without_a_cob_id_value() {
        // A DCF that only remaps TPDO1 (no ParameterValue for its COB-ID) and
        // gives a value to a read-only entry.
        let text = mini(
            "[1000]\nParameterName=t\nDataType=7\nAccessType=ro\nParameterValue=5\n\
             [2000]\nParameterName=a\nDataType=5\nAccessType=rw\nParameterValue=7\n\
             [1800]\nParameterName=c\nObjectType=0x9\n\
             [1800sub1]\nParameterName=cob\nDataType=7\nAccessType=rw\nDefaultValue=$NODEID+0x180\n\
             [1A00]\nParameterName=m\nObjectType=0x9\n\
             [1A00sub0]\nParameterName=n\nDataType=5\nAccessType=rw\nDefaultValue=0\nParameterValue=1\n\
             [1A00sub1]\nParameterName=e\nDataType=7\nAccessType=rw\nParameterValue=0x20000008\n\
             [1005]\nParameterName=sync\nDataType=7\nAccessType=rw\nParameterValue=0x80\n",
        );
        let f = parse(&text, node(4)).unwrap();
        assert_eq!(
            f.configured(),
            &[
                (0x1000, 0),
                (0x1005, 0),
                (0x1A00, 0),
                (0x1A00, 1),
                (0x2000, 0)
            ]
        );
        let u32b = |v: u32| v.to_le_bytes().to_vec();
        assert_eq!(
            f.downloads(),
            vec![
                (0x1005, 0, u32b(0x80)),
                (0x1800, 1, u32b(0x8000_0184)),
                (0x1A00, 0, vec![0]),
                (0x1A00, 1, u32b(0x2000_0008)),
                (0x1A00, 0, vec![1]),
                (0x1800, 1, u32b(0x184)),
                (0x2000, 0, vec![7]),
            ]
        );
    }
}
