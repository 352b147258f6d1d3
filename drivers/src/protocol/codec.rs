//! Packing physical values into frames and back, driven by the catalog, with the
//! E2E CRC and counter applied and checked. Total: every malformed input is an error.

use super::catalog::{MessageDef, SignalDef, COUNTER, CRC};
use super::e2e::frame_crc;
use super::frame::{Frame, MAX_DLC};

/// Why a value cannot be put on the bus.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum EncodeError {
    /// The value is outside the signal's range (or not finite).
    #[error("{message}.{signal} = {value}: outside [{min}, {max}]")]
    OutOfRange {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// The value.
        value: f64,
        /// Smallest allowed.
        min: f64,
        /// Largest allowed.
        max: f64,
    },
}

/// Why a received frame cannot be used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DecodeError {
    /// No message of the set has this identifier.
    #[error("unknown identifier 0x{id:03X}")]
    UnknownId {
        /// The identifier.
        id: u16,
    },
    /// The payload length differs from the definition.
    #[error("{message}: {len} bytes, expected {expected}")]
    WrongLength {
        /// Message name.
        message: &'static str,
        /// Received length.
        len: usize,
        /// Defined length.
        expected: u8,
    },
    /// The CRC does not match.
    #[error("{message}: CRC 0x{got:02X}, expected 0x{expected:02X}")]
    BadCrc {
        /// Message name.
        message: &'static str,
        /// CRC in the frame.
        got: u8,
        /// CRC computed over the frame.
        expected: u8,
    },
    /// A signal's value is outside its defined range, or an enumeration has an
    /// undefined value.
    #[error("{message}.{signal} = {value}: outside its range")]
    OutOfRange {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// Decoded physical value.
        value: f64,
    },
}

/// Writes `len` bits of `raw` (two's complement when negative) at `start_bit`.
fn put_bits(data: &mut [u8; MAX_DLC], start_bit: u16, len: u8, raw: i64) {
    let mask = if len == 64 {
        u64::MAX
    } else {
        (1u64 << len) - 1
    };
    let bits = (raw as u64) & mask;
    let mut word = u64::from_le_bytes(*data);
    word &= !(mask << start_bit);
    word |= bits << start_bit;
    *data = word.to_le_bytes();
}

/// Reads `len` bits at `start_bit`, sign-extended when `signed`.
fn get_bits(data: &[u8; MAX_DLC], start_bit: u16, len: u8, signed: bool) -> i64 {
    let word = u64::from_le_bytes(*data);
    let v = (word >> start_bit) & ((1u64 << len) - 1);
    if signed && v & (1u64 << (len - 1)) != 0 {
        (v as i64) - (1i64 << len)
    } else {
        v as i64
    }
}

/// Builds one frame of a message.
#[derive(Debug, Clone)]
pub struct FrameWriter {
    def: &'static MessageDef,
    data: [u8; MAX_DLC],
}

impl FrameWriter {
    /// An all-zero payload of the message's length.
    pub fn new(def: &'static MessageDef) -> Self {
        FrameWriter {
            def,
            data: [0; MAX_DLC],
        }
    }

    /// Puts a physical value, refusing it outside the signal's range: a value is
    /// never clipped or wrapped silently.
    pub fn put(&mut self, sig: &SignalDef, value: f64) -> Result<&mut Self, EncodeError> {
        if !(value.is_finite() && value >= sig.min && value <= sig.max) {
            return Err(EncodeError::OutOfRange {
                message: self.def.name,
                signal: sig.name,
                value,
                min: sig.min,
                max: sig.max,
            });
        }
        let (lo, hi) = sig.raw_range();
        let raw = (((value - sig.offset) / sig.factor).round() as i64).clamp(lo, hi);
        put_bits(&mut self.data, sig.start_bit, sig.len, raw);
        Ok(self)
    }

    /// Puts a boolean flag.
    pub fn put_flag(&mut self, sig: &SignalDef, on: bool) -> &mut Self {
        put_bits(&mut self.data, sig.start_bit, sig.len, on as i64);
        self
    }

    /// Sets the counter, computes the CRC and returns the frame.
    pub fn finish(&mut self, counter: u8) -> Frame {
        put_bits(
            &mut self.data,
            COUNTER.start_bit,
            COUNTER.len,
            (counter & 0x0F) as i64,
        );
        let len = self.def.dlc as usize;
        let crc = frame_crc(self.def.id, &self.data[..len]);
        put_bits(&mut self.data, CRC.start_bit, CRC.len, crc as i64);
        // The catalog guarantees id <= 0x7FF and dlc <= 8 (tested there).
        Frame::new(self.def.id, &self.data[..len])
            .unwrap_or_else(|| unreachable!("catalog frames fit"))
    }
}

/// Reads one frame whose identifier, length and CRC have been checked.
#[derive(Debug, Clone)]
pub struct FrameReader {
    def: &'static MessageDef,
    data: [u8; MAX_DLC],
}

impl FrameReader {
    /// Checks the frame against `def` (length, CRC).
    pub fn new(def: &'static MessageDef, frame: &Frame) -> Result<Self, DecodeError> {
        let payload = frame.data();
        if payload.len() != def.dlc as usize {
            return Err(DecodeError::WrongLength {
                message: def.name,
                len: payload.len(),
                expected: def.dlc,
            });
        }
        let expected = frame_crc(def.id, payload);
        if payload[0] != expected {
            return Err(DecodeError::BadCrc {
                message: def.name,
                got: payload[0],
                expected,
            });
        }
        let mut data = [0u8; MAX_DLC];
        data[..payload.len()].copy_from_slice(payload);
        Ok(FrameReader { def, data })
    }

    /// The message definition.
    pub fn def(&self) -> &'static MessageDef {
        self.def
    }

    /// The alive counter.
    pub fn counter(&self) -> u8 {
        get_bits(&self.data, COUNTER.start_bit, COUNTER.len, false) as u8
    }

    /// The raw value of a signal.
    pub fn raw(&self, sig: &SignalDef) -> i64 {
        get_bits(&self.data, sig.start_bit, sig.len, sig.signed)
    }

    /// A physical value, checked against the signal's range.
    pub fn get(&self, sig: &SignalDef) -> Result<f64, DecodeError> {
        let value = self.raw(sig) as f64 * sig.factor + sig.offset;
        // Half a resolution step of slack: min/max are physical, raw is rounded.
        let slack = 0.5 * sig.factor.abs();
        if value < sig.min - slack || value > sig.max + slack {
            return Err(self.out_of_range(sig, value));
        }
        Ok(value)
    }

    /// A flag.
    pub fn flag(&self, sig: &SignalDef) -> bool {
        self.raw(sig) != 0
    }

    /// The error for a value this message cannot carry.
    pub fn out_of_range(&self, sig: &SignalDef, value: f64) -> DecodeError {
        DecodeError::OutOfRange {
            message: self.def.name,
            signal: sig.name,
            value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::catalog::*;
    use super::*;

    #[test]
    fn bits_round_trip_at_any_position_and_sign() {
        let mut d = [0u8; 8];
        put_bits(&mut d, 14, 17, -65536);
        put_bits(&mut d, 31, 17, 65535);
        assert_eq!(get_bits(&d, 14, 17, true), -65536);
        assert_eq!(get_bits(&d, 31, 17, true), 65535);
        put_bits(&mut d, 14, 17, -1);
        assert_eq!(get_bits(&d, 14, 17, true), -1);
        assert_eq!(get_bits(&d, 31, 17, true), 65535, "neighbour untouched");
    }

    #[test]
    fn values_are_never_clipped_silently() {
        let mut w = FrameWriter::new(&SETPOINT_L);
        assert!(w.put(&SETPOINT_POSITION, 0.07).is_err());
        assert!(w.put(&SETPOINT_POSITION, f64::NAN).is_err());
        assert!(w.put(&SETPOINT_POSITION, -0.065536).is_ok());
    }

    #[test]
    fn a_frame_round_trips_and_detects_corruption() {
        let mut w = FrameWriter::new(&FEEDBACK_R);
        w.put(&FEEDBACK_POSITION, -0.012345).unwrap();
        w.put(&FEEDBACK_FORCE, 40_321.0).unwrap();
        w.put_flag(&FEEDBACK_POSITION_VALID, true);
        let f = w.finish(7);
        let r = FrameReader::new(&FEEDBACK_R, &f).unwrap();
        assert_eq!(r.counter(), 7);
        assert!((r.get(&FEEDBACK_POSITION).unwrap() + 0.012345).abs() < 1e-12);
        assert_eq!(r.get(&FEEDBACK_FORCE).unwrap(), 40_321.0);
        assert!(r.flag(&FEEDBACK_POSITION_VALID) && !r.flag(&FEEDBACK_FORCE_VALID));
        for byte in 0..6 {
            for bit in 0..8 {
                let mut bad = f;
                bad.data_mut()[byte] ^= 1 << bit;
                assert!(matches!(
                    FrameReader::new(&FEEDBACK_R, &bad),
                    Err(DecodeError::BadCrc { .. })
                ));
            }
        }
        // The same payload under the other actuator's id fails its CRC.
        let moved = Frame::new(FEEDBACK_L.id, f.data()).unwrap();
        assert!(FrameReader::new(&FEEDBACK_L, &moved).is_err());
    }
}
