//! A fixed-capacity list that lives inline: the per-cycle paths collect causes and
//! events into it without allocating, and count what did not fit instead of
//! dropping it silently.

/// Up to `N` values stored inline, in push order. Pushing onto a full list drops
/// the value and counts it in [`FixedList::dropped`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixedList<T: Copy, const N: usize> {
    items: [Option<T>; N],
    len: usize,
    dropped: u32,
}

impl<T: Copy, const N: usize> Default for FixedList<T, N> {
    fn default() -> Self {
        FixedList {
            items: [None; N],
            len: 0,
            dropped: 0,
        }
    }
}

impl<T: Copy, const N: usize> FixedList<T, N> {
    /// The capacity.
    pub const CAPACITY: usize = N;

    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends `value`; returns false (and counts it as dropped) when full.
    pub fn push(&mut self, value: T) -> bool {
        if self.len < N {
            self.items[self.len] = Some(value);
            self.len += 1;
            true
        } else {
            self.dropped = self.dropped.saturating_add(1);
            false
        }
    }

    /// Number of values held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Values that did not fit since the last [`FixedList::clear`].
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// The first value, if any.
    pub fn first(&self) -> Option<T> {
        self.items[0]
    }

    /// The values, in push order.
    pub fn iter(&self) -> impl Iterator<Item = T> + '_ {
        self.items[..self.len].iter().flatten().copied()
    }

    /// Empties the list and the dropped count.
    pub fn clear(&mut self) {
        *self = Self::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_order_and_counts_what_does_not_fit() {
        let mut l = FixedList::<u8, 3>::new();
        assert!(l.is_empty());
        assert_eq!(l.first(), None);
        for v in 1..=5 {
            let fits = l.push(v);
            assert_eq!(fits, v <= 3);
        }
        assert_eq!(l.len(), 3);
        assert_eq!(l.dropped(), 2);
        assert_eq!(l.first(), Some(1));
        assert_eq!(l.iter().collect::<Vec<_>>(), vec![1, 2, 3]);
        l.clear();
        assert!(l.is_empty());
        assert_eq!(l.dropped(), 0);
        assert_eq!(FixedList::<u8, 3>::CAPACITY, 3);
    }
}
