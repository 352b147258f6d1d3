//! The transmit queue: sent frames wait here until their release time (added
//! latency), in order, in a ring buffer allocated once at construction.

use crate::protocol::Frame;

/// A first-in first-out queue of frames with release times, of fixed capacity.
#[derive(Debug, Clone)]
pub struct TxQueue {
    slots: Vec<(f64, Frame)>,
    head: usize,
    len: usize,
}

impl TxQueue {
    /// A queue holding at most `capacity` frames (at least one).
    pub fn with_capacity(capacity: usize) -> TxQueue {
        let empty = Frame::new(0, &[]).unwrap_or_else(|| unreachable!("an empty frame fits"));
        TxQueue {
            slots: vec![(0.0, empty); capacity.max(1)],
            head: 0,
            len: 0,
        }
    }

    /// Queues `frame` for release at `release_s`; false (frame not queued) when
    /// the queue is full, which its owner sizes never to happen.
    #[must_use]
    pub fn push(&mut self, release_s: f64, frame: Frame) -> bool {
        let cap = self.slots.len();
        if self.len == cap {
            return false;
        }
        self.slots[(self.head + self.len) % cap] = (release_s, frame);
        self.len += 1;
        true
    }

    /// The oldest frame if its release time has come by `now_s`. Frames leave in
    /// the order they were queued, as from one CAN transmit buffer.
    pub fn pop_due(&mut self, now_s: f64) -> Option<Frame> {
        if self.len == 0 {
            return None;
        }
        let (release_s, frame) = self.slots[self.head];
        // A NaN release time is released, so it cannot block the queue forever.
        if release_s > now_s {
            return None;
        }
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        Some(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_leave_in_order_at_their_release_time_and_overflow_is_refused() {
        let f = |id| Frame::new(id, &[id as u8]).unwrap();
        let mut q = TxQueue::with_capacity(2);
        assert!(q.push(1.0, f(1)));
        assert!(q.push(0.5, f(2)));
        assert!(!q.push(0.0, f(3)));
        assert_eq!(
            q.pop_due(0.9),
            None,
            "the older frame holds the later one back"
        );
        assert_eq!(q.pop_due(1.0), Some(f(1)));
        assert_eq!(q.pop_due(1.0), Some(f(2)));
        assert_eq!(q.pop_due(5.0), None);
        assert!(q.push(2.0, f(4)));
        assert_eq!(q.pop_due(2.0), Some(f(4)));
    }
}
