//! A fixed-capacity first-in first-out ring of timed frames, allocated once at
//! construction: the simulated rig's receive buffer (frames waiting for the next
//! internal step) and each node's transmit buffer (frames waiting for their
//! release time, the added latency).

use crate::protocol::Frame;

/// A frame with a time (s): when it arrived, or when it may leave.
pub(super) type Timed = (f64, Frame);

/// A ring of timed frames of fixed capacity.
#[derive(Debug, Clone)]
pub(super) struct FrameRing {
    slots: Vec<Timed>,
    head: usize,
    len: usize,
}

impl FrameRing {
    /// A ring holding at most `capacity` frames (at least one).
    pub(super) fn with_capacity(capacity: usize) -> FrameRing {
        let empty = Frame::new(0, &[]).unwrap_or_else(|| unreachable!("an empty frame fits"));
        FrameRing {
            slots: vec![(0.0, empty); capacity.max(1)],
            head: 0,
            len: 0,
        }
    }

    /// Appends `item`; false (not queued) when the ring is full.
    #[must_use]
    pub(super) fn push(&mut self, item: Timed) -> bool {
        let cap = self.slots.len();
        if self.len == cap {
            return false;
        }
        self.slots[(self.head + self.len) % cap] = item;
        self.len += 1;
        true
    }

    /// The oldest item, left in place.
    pub(super) fn peek(&self) -> Option<&Timed> {
        (self.len > 0).then(|| &self.slots[self.head])
    }

    /// Removes and returns the oldest item.
    pub(super) fn pop(&mut self) -> Option<Timed> {
        if self.len == 0 {
            return None;
        }
        let item = self.slots[self.head];
        self.head = (self.head + 1) % self.slots.len();
        self.len -= 1;
        Some(item)
    }

    /// Drops everything queued.
    pub(super) fn clear(&mut self) {
        self.head = 0;
        self.len = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn items_leave_in_order_and_overflow_is_refused() {
        let f = |id| Frame::new(id, &[id as u8]).unwrap();
        let mut q = FrameRing::with_capacity(2);
        assert!(q.push((1.0, f(1))));
        assert!(q.push((0.5, f(2))));
        assert!(!q.push((0.0, f(3))));
        assert_eq!(q.peek(), Some(&(1.0, f(1))));
        assert_eq!(q.pop(), Some((1.0, f(1))));
        assert!(q.push((2.0, f(4))));
        assert_eq!(q.pop(), Some((0.5, f(2))));
        assert_eq!(q.pop(), Some((2.0, f(4))));
        assert_eq!(q.pop(), None);
        assert!(q.push((3.0, f(5))));
        q.clear();
        assert_eq!(q.peek(), None);
    }
}
