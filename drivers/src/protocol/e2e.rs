//! End-to-end protection of cyclic frames, in the spirit of AUTOSAR E2E profile 11:
//! a CRC-8 (SAE J1850) over the frame's data identifier and payload, and a 4-bit
//! alive counter, so lost, repeated, stale or corrupted frames are detected.
//!
//! Layout in every protected frame: byte 0 is the CRC, the low nibble of byte 1 the
//! counter. The CRC covers the data identifier (the CAN id, low byte then high byte)
//! followed by bytes 1..len, so a frame that arrives under another id fails too.

/// CRC-8 SAE J1850: polynomial 0x1D, initial value 0xFF, final XOR 0xFF, no reflection.
/// The check value over the ASCII bytes "123456789" is 0x4B.
pub fn crc8_sae_j1850(bytes: impl IntoIterator<Item = u8>) -> u8 {
    let mut crc = 0xFFu8;
    for b in bytes {
        crc ^= b;
        for _ in 0..8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ 0x1D
            } else {
                crc << 1
            };
        }
    }
    crc ^ 0xFF
}

/// The CRC a frame with identifier `id` and payload `data` must carry in byte 0.
pub fn frame_crc(id: u16, data: &[u8]) -> u8 {
    let [lo, hi] = id.to_le_bytes();
    crc8_sae_j1850([lo, hi].into_iter().chain(data.iter().skip(1).copied()))
}

/// Counter values per wrap: 0..=15.
pub const COUNTER_MODULUS: u8 = 16;

/// What the counter says about a frame relative to the previous good one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sequence {
    /// The first frame seen: nothing to compare with.
    First,
    /// The next frame in order.
    InOrder,
    /// The same counter as the previous frame: a repetition, not to be used.
    Repeated,
    /// `n` frames were lost in between (the frame itself is good and usable).
    Lost(u8),
}

/// Tracks the counter of one received message.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CounterTracker {
    last: Option<u8>,
}

impl CounterTracker {
    /// Classifies `counter` (0..=15) and remembers it unless it is a repetition.
    pub fn check(&mut self, counter: u8) -> Sequence {
        let counter = counter % COUNTER_MODULUS;
        let seq = match self.last {
            None => Sequence::First,
            Some(last) => {
                let delta = (counter + COUNTER_MODULUS - last) % COUNTER_MODULUS;
                match delta {
                    0 => Sequence::Repeated,
                    1 => Sequence::InOrder,
                    d => Sequence::Lost(d - 1),
                }
            }
        };
        if seq != Sequence::Repeated {
            self.last = Some(counter);
        }
        seq
    }

    /// Forgets the history (after a timeout, the next frame counts as first).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// The counter a sender puts in its next frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CounterSender {
    next: u8,
}

impl CounterSender {
    /// Returns the counter for this frame and advances.
    pub fn advance(&mut self) -> u8 {
        let c = self.next;
        self.next = (self.next + 1) % COUNTER_MODULUS;
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_has_the_sae_j1850_check_value() {
        assert_eq!(crc8_sae_j1850(*b"123456789"), 0x4B);
        // AUTOSAR's published examples for CRC8 SAE J1850.
        assert_eq!(crc8_sae_j1850([0x00, 0x00, 0x00, 0x00]), 0x59);
        assert_eq!(crc8_sae_j1850([0xF2, 0x01, 0x83]), 0x37);
        assert_eq!(crc8_sae_j1850([0x0F, 0xAA, 0x00, 0x55]), 0x79);
        assert_eq!(crc8_sae_j1850([0xFF, 0xFF, 0xFF, 0xFF]), 0x74);
    }

    #[test]
    fn crc_depends_on_the_identifier() {
        let data = [0u8, 0x03, 0x10, 0x20];
        assert_ne!(frame_crc(0x100, &data), frame_crc(0x101, &data));
        // Byte 0 (the CRC itself) is not covered.
        let mut other = data;
        other[0] = 0xAB;
        assert_eq!(frame_crc(0x100, &data), frame_crc(0x100, &other));
    }

    #[test]
    fn counter_classifies_sequences() {
        let mut t = CounterTracker::default();
        assert_eq!(t.check(14), Sequence::First);
        assert_eq!(t.check(15), Sequence::InOrder);
        assert_eq!(t.check(0), Sequence::InOrder);
        assert_eq!(t.check(0), Sequence::Repeated);
        assert_eq!(t.check(3), Sequence::Lost(2));
        assert_eq!(t.check(4), Sequence::InOrder);
        t.reset();
        assert_eq!(t.check(9), Sequence::First);
        let mut s = CounterSender::default();
        let seq: Vec<u8> = (0..18).map(|_| s.advance()).collect();
        assert_eq!(&seq[14..], &[14, 15, 0, 1]);
    }
}
