//! SDO abort codes (CiA 301 table 22) with their meaning.

use std::fmt;

/// An SDO abort code: the 32-bit value carried in bytes 4..8 of an abort
/// transfer frame. Any value is representable; the named constants are the
/// ones CiA 301 defines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// Toggle bit not alternated.
    pub const TOGGLE_BIT_NOT_ALTERNATED: AbortCode = AbortCode(0x0503_0000);
    /// SDO protocol timed out.
    pub const SDO_TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// Client/server command specifier not valid or unknown.
    pub const COMMAND_SPECIFIER_INVALID: AbortCode = AbortCode(0x0504_0001);
    /// Invalid block size (block mode only).
    pub const INVALID_BLOCK_SIZE: AbortCode = AbortCode(0x0504_0002);
    /// Invalid sequence number (block mode only).
    pub const INVALID_SEQUENCE_NUMBER: AbortCode = AbortCode(0x0504_0003);
    /// CRC error (block mode only).
    pub const CRC_ERROR: AbortCode = AbortCode(0x0504_0004);
    /// Out of memory.
    pub const OUT_OF_MEMORY: AbortCode = AbortCode(0x0504_0005);
    /// Unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// Attempt to read a write-only object.
    pub const READ_OF_WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// Attempt to write a read-only object.
    pub const WRITE_OF_READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// Object does not exist in the object dictionary.
    pub const OBJECT_DOES_NOT_EXIST: AbortCode = AbortCode(0x0602_0000);
    /// Object cannot be mapped to the PDO.
    pub const CANNOT_BE_MAPPED: AbortCode = AbortCode(0x0604_0041);
    /// The number and length of the objects to be mapped would exceed the PDO length.
    pub const PDO_LENGTH_EXCEEDED: AbortCode = AbortCode(0x0604_0042);
    /// General parameter incompatibility.
    pub const GENERAL_PARAMETER_INCOMPATIBILITY: AbortCode = AbortCode(0x0604_0043);
    /// General internal incompatibility in the device.
    pub const GENERAL_INTERNAL_INCOMPATIBILITY: AbortCode = AbortCode(0x0604_0047);
    /// Access failed due to a hardware error.
    pub const HARDWARE_ERROR: AbortCode = AbortCode(0x0606_0000);
    /// Data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// Data type does not match, length of service parameter too high.
    pub const LENGTH_TOO_HIGH: AbortCode = AbortCode(0x0607_0012);
    /// Data type does not match, length of service parameter too low.
    pub const LENGTH_TOO_LOW: AbortCode = AbortCode(0x0607_0013);
    /// Sub-index does not exist.
    pub const SUB_INDEX_DOES_NOT_EXIST: AbortCode = AbortCode(0x0609_0011);
    /// Invalid value for parameter (download only; value range exceeded).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// Value of parameter written too high (download only).
    pub const VALUE_TOO_HIGH: AbortCode = AbortCode(0x0609_0031);
    /// Value of parameter written too low (download only).
    pub const VALUE_TOO_LOW: AbortCode = AbortCode(0x0609_0032);
    /// Maximum value is less than minimum value.
    pub const MAX_BELOW_MIN: AbortCode = AbortCode(0x0609_0036);
    /// Resource not available: SDO connection.
    pub const RESOURCE_NOT_AVAILABLE: AbortCode = AbortCode(0x060A_0023);
    /// General error.
    pub const GENERAL_ERROR: AbortCode = AbortCode(0x0800_0000);
    /// Data cannot be transferred or stored to the application.
    pub const CANNOT_TRANSFER: AbortCode = AbortCode(0x0800_0020);
    /// Data cannot be transferred or stored to the application because of local control.
    pub const LOCAL_CONTROL: AbortCode = AbortCode(0x0800_0021);
    /// Data cannot be transferred or stored to the application because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);
    /// Object dictionary dynamic generation failed or no object dictionary is present.
    pub const NO_OBJECT_DICTIONARY: AbortCode = AbortCode(0x0800_0023);
    /// No data available.
    pub const NO_DATA: AbortCode = AbortCode(0x0800_0024);

    /// Every code CiA 301 names, for tables and tests.
    pub const ALL: [AbortCode; 31] = [
        Self::TOGGLE_BIT_NOT_ALTERNATED,
        Self::SDO_TIMEOUT,
        Self::COMMAND_SPECIFIER_INVALID,
        Self::INVALID_BLOCK_SIZE,
        Self::INVALID_SEQUENCE_NUMBER,
        Self::CRC_ERROR,
        Self::OUT_OF_MEMORY,
        Self::UNSUPPORTED_ACCESS,
        Self::READ_OF_WRITE_ONLY,
        Self::WRITE_OF_READ_ONLY,
        Self::OBJECT_DOES_NOT_EXIST,
        Self::CANNOT_BE_MAPPED,
        Self::PDO_LENGTH_EXCEEDED,
        Self::GENERAL_PARAMETER_INCOMPATIBILITY,
        Self::GENERAL_INTERNAL_INCOMPATIBILITY,
        Self::HARDWARE_ERROR,
        Self::LENGTH_MISMATCH,
        Self::LENGTH_TOO_HIGH,
        Self::LENGTH_TOO_LOW,
        Self::SUB_INDEX_DOES_NOT_EXIST,
        Self::INVALID_VALUE,
        Self::VALUE_TOO_HIGH,
        Self::VALUE_TOO_LOW,
        Self::MAX_BELOW_MIN,
        Self::RESOURCE_NOT_AVAILABLE,
        Self::GENERAL_ERROR,
        Self::CANNOT_TRANSFER,
        Self::LOCAL_CONTROL,
        Self::DEVICE_STATE,
        Self::NO_OBJECT_DICTIONARY,
        Self::NO_DATA,
    ];

    /// The raw 32-bit value.
    pub const fn get(self) -> u32 {
        self.0
    }

    /// True when CiA 301 names this code.
    pub fn is_known(self) -> bool {
        self.known_text().is_some()
    }

    /// The meaning of the code ("unknown abort code" for codes CiA 301 does not name).
    pub fn text(self) -> &'static str {
        self.known_text().unwrap_or("unknown abort code")
    }

    fn known_text(self) -> Option<&'static str> {
        Some(match self.0 {
            0x0503_0000 => "toggle bit not alternated",
            0x0504_0000 => "SDO protocol timed out",
            0x0504_0001 => "client/server command specifier not valid or unknown",
            0x0504_0002 => "invalid block size",
            0x0504_0003 => "invalid sequence number",
            0x0504_0004 => "CRC error",
            0x0504_0005 => "out of memory",
            0x0601_0000 => "unsupported access to an object",
            0x0601_0001 => "attempt to read a write only object",
            0x0601_0002 => "attempt to write a read only object",
            0x0602_0000 => "object does not exist",
            0x0604_0041 => "object cannot be mapped to the PDO",
            0x0604_0042 => "number and length of mapped objects would exceed the PDO length",
            0x0604_0043 => "general parameter incompatibility",
            0x0604_0047 => "general internal incompatibility in the device",
            0x0606_0000 => "access failed due to a hardware error",
            0x0607_0010 => "data type does not match, length of service parameter does not match",
            0x0607_0012 => "data type does not match, length of service parameter too high",
            0x0607_0013 => "data type does not match, length of service parameter too low",
            0x0609_0011 => "sub-index does not exist",
            0x0609_0030 => "invalid value for parameter (value range exceeded)",
            0x0609_0031 => "value of parameter written too high",
            0x0609_0032 => "value of parameter written too low",
            0x0609_0036 => "maximum value is less than minimum value",
            0x060A_0023 => "resource not available: SDO connection",
            0x0800_0000 => "general error",
            0x0800_0020 => "data cannot be transferred or stored to the application",
            0x0800_0021 => {
                "data cannot be transferred or stored to the application because of local control"
            }
            0x0800_0022 => {
                "data cannot be transferred or stored to the application because of the present device state"
            }
            0x0800_0023 => "object dictionary dynamic generation failed or no object dictionary is present",
            0x0800_0024 => "no data available",
            _ => return None,
        })
    }
}

impl fmt::Display for AbortCode {
    /// `0x06020000 (object does not exist)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#010X} ({})", self.0, self.text())
    }
}

impl std::error::Error for AbortCode {}

impl From<u32> for AbortCode {
    fn from(raw: u32) -> AbortCode {
        AbortCode(raw)
    }
}

impl From<AbortCode> for u32 {
    fn from(code: AbortCode) -> u32 {
        code.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_shows_hex_and_meaning() {
        assert_eq!(
            AbortCode::OBJECT_DOES_NOT_EXIST.to_string(),
            "0x06020000 (object does not exist)"
        );
        assert_eq!(
            AbortCode(0x1234_5678).to_string(),
            "0x12345678 (unknown abort code)"
        );
        assert_eq!(
            AbortCode::TOGGLE_BIT_NOT_ALTERNATED.to_string(),
            "0x05030000 (toggle bit not alternated)"
        );
    }

    #[test]
    fn every_named_code_has_a_text_and_the_values_are_cia_301() {
        for c in AbortCode::ALL {
            assert!(c.is_known(), "{:#010X}", c.0);
        }
        let table: [(AbortCode, u32); 26] = [
            (AbortCode::TOGGLE_BIT_NOT_ALTERNATED, 0x05030000),
            (AbortCode::SDO_TIMEOUT, 0x05040000),
            (AbortCode::COMMAND_SPECIFIER_INVALID, 0x05040001),
            (AbortCode::OUT_OF_MEMORY, 0x05040005),
            (AbortCode::UNSUPPORTED_ACCESS, 0x06010000),
            (AbortCode::READ_OF_WRITE_ONLY, 0x06010001),
            (AbortCode::WRITE_OF_READ_ONLY, 0x06010002),
            (AbortCode::OBJECT_DOES_NOT_EXIST, 0x06020000),
            (AbortCode::CANNOT_BE_MAPPED, 0x06040041),
            (AbortCode::PDO_LENGTH_EXCEEDED, 0x06040042),
            (AbortCode::GENERAL_PARAMETER_INCOMPATIBILITY, 0x06040043),
            (AbortCode::HARDWARE_ERROR, 0x06060000),
            (AbortCode::LENGTH_MISMATCH, 0x06070010),
            (AbortCode::LENGTH_TOO_HIGH, 0x06070012),
            (AbortCode::LENGTH_TOO_LOW, 0x06070013),
            (AbortCode::SUB_INDEX_DOES_NOT_EXIST, 0x06090011),
            (AbortCode::INVALID_VALUE, 0x06090030),
            (AbortCode::VALUE_TOO_HIGH, 0x06090031),
            (AbortCode::VALUE_TOO_LOW, 0x06090032),
            (AbortCode::MAX_BELOW_MIN, 0x06090036),
            (AbortCode::GENERAL_ERROR, 0x08000000),
            (AbortCode::CANNOT_TRANSFER, 0x08000020),
            (AbortCode::LOCAL_CONTROL, 0x08000021),
            (AbortCode::DEVICE_STATE, 0x08000022),
            (AbortCode::NO_OBJECT_DICTIONARY, 0x08000023),
            (AbortCode::NO_DATA, 0x08000024),
        ];
        for (c, v) in table {
            assert_eq!(c.get(), v);
        }
        assert!(!AbortCode(0).is_known());
    }
}
