//! EMCY (emergency objects, CiA 301 §7.2.7): decode and encode the 8-byte
//! emergency frame, the meaning of its error code (CiA 301 table 21, plus the
//! CiA 402 following error) and of the error register (object 0x1001). No
//! allocation: decoding runs in the real-time loop.

use std::fmt;

use super::{cob, NodeId};
use crate::protocol::Frame;

/// Error register bits (object 0x1001, byte 2 of an EMCY).
pub mod error_register {
    /// Generic error (set whenever any error is present).
    pub const GENERIC: u8 = 0x01;
    /// Current.
    pub const CURRENT: u8 = 0x02;
    /// Voltage.
    pub const VOLTAGE: u8 = 0x04;
    /// Temperature.
    pub const TEMPERATURE: u8 = 0x08;
    /// Communication error (overrun, error state).
    pub const COMMUNICATION: u8 = 0x10;
    /// Device profile specific.
    pub const DEVICE_PROFILE: u8 = 0x20;
    /// Reserved (always 0).
    pub const RESERVED: u8 = 0x40;
    /// Manufacturer specific.
    pub const MANUFACTURER: u8 = 0x80;

    /// The name of register bit `bit` (0..=7): "generic", "current", ...
    pub const fn bit_name(bit: u8) -> &'static str {
        match bit {
            0 => "generic",
            1 => "current",
            2 => "voltage",
            3 => "temperature",
            4 => "communication",
            5 => "device profile",
            6 => "reserved",
            7 => "manufacturer",
            _ => "no such bit",
        }
    }

    /// The names of the bits set in `register`, lowest bit first (no allocation).
    pub fn names(register: u8) -> impl Iterator<Item = &'static str> {
        (0..8u8)
            .filter(move |b| register & (1 << b) != 0)
            .map(bit_name)
    }
}

/// Why a frame is not an EMCY.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EmcyError {
    /// The COB-ID is not 0x081..=0x0FF (0x080 + node id).
    #[error("COB-ID {id:#05X} is not an EMCY (0x081..=0x0FF)")]
    NotEmcy {
        /// The frame's COB-ID.
        id: u16,
    },
    /// An EMCY has 8 data bytes.
    #[error("EMCY with {len} data bytes (expected 8)")]
    Length {
        /// The frame's data length.
        len: usize,
    },
}

/// An emergency message: error code, error register and 5 manufacturer bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Emcy {
    /// The emergency error code (0x0000 = error reset / no error).
    pub code: u16,
    /// The error register (object 0x1001) at the time of the event.
    pub register: u8,
    /// Manufacturer-specific error field.
    pub manufacturer: [u8; 5],
}

impl Emcy {
    /// The error code of an error-reset EMCY (the device's errors are gone).
    pub const ERROR_RESET: u16 = 0x0000;

    /// An EMCY with `code` and `register`, manufacturer bytes zero.
    pub const fn new(code: u16, register: u8) -> Emcy {
        Emcy {
            code,
            register,
            manufacturer: [0; 5],
        }
    }

    /// The error-reset EMCY with the register as it stands afterwards.
    pub const fn error_reset(register: u8) -> Emcy {
        Emcy::new(Emcy::ERROR_RESET, register)
    }

    /// True for an error-reset / no-error EMCY (code 0x0000).
    pub const fn is_error_reset(&self) -> bool {
        self.code == Emcy::ERROR_RESET
    }

    /// Decodes the 8 data bytes of an EMCY (for any COB-ID, e.g. one set in 0x1014).
    pub fn from_bytes(data: &[u8]) -> Result<Emcy, EmcyError> {
        match *data {
            [c0, c1, register, m0, m1, m2, m3, m4] => Ok(Emcy {
                code: u16::from_le_bytes([c0, c1]),
                register,
                manufacturer: [m0, m1, m2, m3, m4],
            }),
            _ => Err(EmcyError::Length { len: data.len() }),
        }
    }

    /// Decodes an EMCY frame on the default COB-ID 0x080 + node: the sender
    /// and the message. Refuses other COB-IDs (0x080 itself is SYNC) and
    /// lengths other than 8.
    pub fn decode(frame: &Frame) -> Result<(NodeId, Emcy), EmcyError> {
        let id = frame.id();
        let node = match id {
            0x081..=0x0FF => NodeId::new((id - 0x080) as u8),
            _ => None,
        }
        .ok_or(EmcyError::NotEmcy { id })?;
        Ok((node, Emcy::from_bytes(frame.data())?))
    }

    /// The 8 data bytes.
    pub const fn to_bytes(&self) -> [u8; 8] {
        let c = self.code.to_le_bytes();
        let m = self.manufacturer;
        [c[0], c[1], self.register, m[0], m[1], m[2], m[3], m[4]]
    }

    /// The EMCY frame of `node` on the default COB-ID 0x080 + node.
    pub fn encode(&self, node: NodeId) -> Frame {
        Frame::new(cob::emcy(node), &self.to_bytes()).expect("an 8-byte frame on 0x0xx is valid")
    }

    /// The meaning of the error code (see [`code_text`]).
    pub fn text(&self) -> &'static str {
        code_text(self.code)
    }
}

impl fmt::Display for Emcy {
    /// `EMCY 0x8130 (life guard or heartbeat error), register 0x11 [generic, communication]`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "EMCY {:#06X} ({}), register {:#04X} [",
            self.code,
            self.text(),
            self.register
        )?;
        for (i, name) in error_register::names(self.register).enumerate() {
            if i > 0 {
                f.write_str(", ")?;
            }
            f.write_str(name)?;
        }
        f.write_str("]")?;
        if self.manufacturer != [0; 5] {
            let m = self.manufacturer;
            write!(
                f,
                ", manufacturer {:02X} {:02X} {:02X} {:02X} {:02X}",
                m[0], m[1], m[2], m[3], m[4]
            )?;
        }
        Ok(())
    }
}

/// The meaning of an emergency error code: the well-known codes by name,
/// otherwise the most specific class (sub-class, then class). CiA 301 table
/// 21 with 0x8611 from CiA 402.
pub const fn code_text(code: u16) -> &'static str {
    match code {
        0x0000 => "error reset or no error",
        0x8110 => "CAN overrun (objects lost)",
        0x8120 => "CAN in error passive mode",
        0x8130 => "life guard error or heartbeat error",
        0x8140 => "recovered from bus off",
        0x8150 => "CAN-ID collision",
        0x8210 => "PDO not processed due to length error",
        0x8220 => "PDO length exceeded",
        0x8230 => "DAM MPDO not processed, destination object not available",
        0x8240 => "unexpected SYNC data length",
        0x8250 => "RPDO timeout",
        0x8611 => "following error",
        _ => match code & 0xFF00 {
            0x0000 => "error reset or no error",
            0x1000 => "generic error",
            0x2000 => "current",
            0x2100 => "current, device input side",
            0x2200 => "current inside the device",
            0x2300 => "current, device output side",
            0x3000 => "voltage",
            0x3100 => "mains voltage",
            0x3200 => "voltage inside the device",
            0x3300 => "output voltage",
            0x4000 => "temperature",
            0x4100 => "ambient temperature",
            0x4200 => "device temperature",
            0x5000 => "device hardware",
            0x6000 => "device software",
            0x6100 => "internal software",
            0x6200 => "user software",
            0x6300 => "data set",
            0x7000 => "additional modules",
            0x8000 => "monitoring",
            0x8100 => "communication",
            0x8200 => "protocol error",
            0x9000 => "external error",
            0xF000 => "additional functions",
            0xFF00 => "device specific",
            _ => match code & 0xF000 {
                0x2000 => "current",
                0x3000 => "voltage",
                0x4000 => "temperature",
                0x5000 => "device hardware",
                0x6000 => "device software",
                0x7000 => "additional modules",
                0x8000 => "monitoring",
                0x9000 => "external error",
                _ => "unknown error code",
            },
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn known_codes_decode_with_their_meaning() {
        let f = Frame::new(0x081, &[0x30, 0x81, 0x11, 1, 2, 3, 4, 5]).unwrap();
        let (node, e) = Emcy::decode(&f).unwrap();
        assert_eq!(node, n(1));
        assert_eq!(e.code, 0x8130);
        assert_eq!(e.register, 0x11);
        assert_eq!(e.manufacturer, [1, 2, 3, 4, 5]);
        assert_eq!(e.text(), "life guard error or heartbeat error");
        assert_eq!(
            e.to_string(),
            "EMCY 0x8130 (life guard error or heartbeat error), register 0x11 \
             [generic, communication], manufacturer 01 02 03 04 05"
        );
        let table: [(u16, &str); 24] = [
            (0x0000, "error reset or no error"),
            (0x1000, "generic error"),
            (0x2310, "current, device output side"),
            (0x2001, "current"),
            (0x3210, "voltage inside the device"),
            (0x4210, "device temperature"),
            (0x5000, "device hardware"),
            (0x5530, "device hardware"),
            (0x6100, "internal software"),
            (0x7000, "additional modules"),
            (0x8000, "monitoring"),
            (0x8110, "CAN overrun (objects lost)"),
            (0x8120, "CAN in error passive mode"),
            (0x8130, "life guard error or heartbeat error"),
            (0x8140, "recovered from bus off"),
            (0x8210, "PDO not processed due to length error"),
            (0x8220, "PDO length exceeded"),
            (0x8240, "unexpected SYNC data length"),
            (0x8250, "RPDO timeout"),
            (0x8611, "following error"),
            (0x8700, "monitoring"),
            (0x9000, "external error"),
            (0xFF42, "device specific"),
            (0xA000, "unknown error code"),
        ];
        for (code, text) in table {
            assert_eq!(code_text(code), text, "{code:#06X}");
        }
        for code in 0..=u16::MAX {
            assert!(!code_text(code).is_empty());
        }
    }

    #[test]
    fn encode_round_trips_and_error_reset_is_code_zero() {
        for id in [1u8, 3, 127] {
            let e = Emcy {
                code: 0x8611,
                register: error_register::GENERIC | error_register::DEVICE_PROFILE,
                manufacturer: [9, 8, 7, 6, 5],
            };
            let f = e.encode(n(id));
            assert_eq!(f.id(), 0x80 + id as u16);
            assert_eq!(f.data(), &[0x11, 0x86, 0x21, 9, 8, 7, 6, 5]);
            assert_eq!(Emcy::decode(&f), Ok((n(id), e)));
        }
        let reset = Emcy::error_reset(0);
        assert!(reset.is_error_reset());
        assert_eq!(reset.encode(n(2)).data(), &[0; 8]);
        assert!(!Emcy::new(0x1000, 1).is_error_reset());
        assert_eq!(
            reset.to_string(),
            "EMCY 0x0000 (error reset or no error), register 0x00 []"
        );
    }

    #[test]
    fn bad_lengths_and_ids_are_refused_without_panicking() {
        for len in 0..=8usize {
            let f = Frame::new(0x085, &[0u8; 8][..len]).unwrap();
            let r = Emcy::decode(&f);
            if len == 8 {
                assert!(r.is_ok());
            } else {
                assert_eq!(r, Err(EmcyError::Length { len }));
            }
        }
        for id in [0x080u16, 0x100, 0x000, 0x181, 0x7FF] {
            let f = Frame::new(id, &[0u8; 8]).unwrap();
            assert_eq!(Emcy::decode(&f), Err(EmcyError::NotEmcy { id }));
        }
        assert_eq!(Emcy::from_bytes(&[0; 9]), Err(EmcyError::Length { len: 9 }));
    }

    #[test]
    fn error_register_bits_have_names() {
        assert_eq!(error_register::bit_name(0), "generic");
        assert_eq!(error_register::bit_name(7), "manufacturer");
        let all: Vec<&str> = error_register::names(0xBF).collect();
        assert_eq!(
            all,
            [
                "generic",
                "current",
                "voltage",
                "temperature",
                "communication",
                "device profile",
                "manufacturer"
            ]
        );
        assert_eq!(error_register::names(0).count(), 0);
    }

    #[test]
    fn decode_and_text_do_not_allocate() {
        let good = Frame::new(0x082, &[0x11, 0x86, 0x21, 0, 0, 0, 0, 0]).unwrap();
        let short = Frame::new(0x082, &[0x11, 0x86]).unwrap();
        let before = hisrig_alloc_count::count();
        let mut chars = 0;
        for _ in 0..100 {
            if let Ok((_, e)) = Emcy::decode(&good) {
                chars += e.text().len() + error_register::names(e.register).count();
            }
            assert!(Emcy::decode(&short).is_err());
        }
        assert_eq!(hisrig_alloc_count::count(), before);
        assert!(chars > 0);
    }
}
