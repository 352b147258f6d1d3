//! Receiving: decode, E2E sequence check per message, and counters of everything
//! refused, so no bad frame is ever used and none goes unnoticed.

use super::catalog::MESSAGES;
use super::codec::DecodeError;
use super::e2e::{CounterTracker, Sequence};
use super::frame::Frame;
use super::messages::Message;

/// Counts of what a receiver saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RxStats {
    /// Frames decoded and used.
    pub accepted: u64,
    /// Frames with an identifier outside the set.
    pub unknown_id: u64,
    /// Frames of the wrong length.
    pub wrong_length: u64,
    /// Frames with a bad CRC.
    pub bad_crc: u64,
    /// Frames with a value outside its range.
    pub out_of_range: u64,
    /// Repeated frames (same counter as the previous one), not used.
    pub repeated: u64,
    /// Frames missing between two received ones (from counter gaps).
    pub lost: u64,
    /// Frames of messages this node itself sends (someone else on the bus talks as us).
    pub wrong_direction: u64,
}

impl RxStats {
    /// Frames refused for their content (CRC, length, range, identifier, repetition).
    pub fn refused(&self) -> u64 {
        self.unknown_id
            + self.wrong_length
            + self.bad_crc
            + self.out_of_range
            + self.repeated
            + self.wrong_direction
    }
}

/// Why a received frame was not used.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum RxError {
    /// It could not be decoded.
    #[error(transparent)]
    Decode(#[from] DecodeError),
    /// It repeats the previous frame of its message.
    #[error("{0}: repeated frame (same alive counter)")]
    Repeated(&'static str),
    /// It is a message this node sends, not one it receives.
    #[error("{0}: sent by the wrong node")]
    WrongDirection(&'static str),
}

/// Decodes frames for one node, checking each message's alive counter.
#[derive(Debug, Clone)]
pub struct Receiver {
    node: super::catalog::Node,
    trackers: [CounterTracker; MESSAGES.len()],
    stats: RxStats,
}

impl Receiver {
    /// A receiver for `node` (it accepts only what the other node sends).
    pub fn new(node: super::catalog::Node) -> Self {
        Receiver {
            node,
            trackers: [CounterTracker::default(); MESSAGES.len()],
            stats: RxStats::default(),
        }
    }

    /// What has been seen so far.
    pub fn stats(&self) -> RxStats {
        self.stats
    }

    /// Forgets every message's counter history (after a link timeout).
    pub fn reset_sequences(&mut self) {
        for t in &mut self.trackers {
            t.reset();
        }
    }

    /// Decodes `frame`; returns the message and how many frames of it were lost
    /// just before (0 normally), or why it must not be used.
    pub fn accept(&mut self, frame: &Frame) -> Result<(Message, u8), RxError> {
        let (msg, counter) = match Message::decode(frame) {
            Ok(ok) => ok,
            Err(e) => {
                match e {
                    DecodeError::UnknownId { .. } => self.stats.unknown_id += 1,
                    DecodeError::WrongLength { .. } => self.stats.wrong_length += 1,
                    DecodeError::BadCrc { .. } => self.stats.bad_crc += 1,
                    DecodeError::OutOfRange { .. } => self.stats.out_of_range += 1,
                }
                return Err(e.into());
            }
        };
        let def = msg.def();
        if def.sender == self.node {
            self.stats.wrong_direction += 1;
            return Err(RxError::WrongDirection(def.name));
        }
        let index = MESSAGES.iter().position(|m| m.id == def.id).unwrap_or(0);
        match self.trackers[index].check(counter) {
            Sequence::Repeated => {
                self.stats.repeated += 1;
                Err(RxError::Repeated(def.name))
            }
            Sequence::Lost(n) => {
                self.stats.lost += n as u64;
                self.stats.accepted += 1;
                Ok((msg, n))
            }
            Sequence::First | Sequence::InOrder => {
                self.stats.accepted += 1;
                Ok((msg, 0))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::catalog::Node;
    use super::super::messages::*;
    use super::*;

    fn feedback(counter: u8) -> Frame {
        Message::Feedback {
            actuator: Actuator::Left,
            position_m: Some(0.001),
            force_n: Some(100.0),
        }
        .encode(counter)
        .unwrap()
    }

    #[test]
    fn lost_repeated_and_corrupted_frames_are_counted_and_never_used() {
        let mut rx = Receiver::new(Node::Controller);
        assert!(rx.accept(&feedback(0)).is_ok());
        assert!(rx.accept(&feedback(1)).is_ok());
        assert!(matches!(rx.accept(&feedback(1)), Err(RxError::Repeated(_))));
        assert_eq!(rx.accept(&feedback(4)).unwrap().1, 2);
        let mut bad = feedback(5);
        bad.data_mut()[3] ^= 0x10;
        assert!(rx.accept(&bad).is_err());
        // A setpoint is the controller's own message: refused.
        let sp = Message::Setpoint {
            actuator: Actuator::Left,
            position_m: 0.0,
            velocity_m_s: None,
        };
        assert!(matches!(
            rx.accept(&sp.encode(0).unwrap()),
            Err(RxError::WrongDirection(_))
        ));
        let s = rx.stats();
        assert_eq!(
            (s.accepted, s.repeated, s.lost, s.bad_crc, s.wrong_direction),
            (3, 1, 2, 1, 1)
        );
        assert_eq!(s.refused(), 3);
    }
}
