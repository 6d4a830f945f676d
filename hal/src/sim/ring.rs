//! A first-in first-out queue of fixed capacity: the sensor delay line.

/// A FIFO of at most `capacity` items, allocated once. Pushing into a full ring drops
/// the oldest item and says so (the capacity is computed so that it never happens).
#[derive(Debug, Clone)]
pub struct Ring<T: Copy + Default> {
    items: Vec<T>,
    head: usize,
    len: usize,
}

impl<T: Copy + Default> Ring<T> {
    /// An empty ring for `capacity` (≥ 1) items.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            items: vec![T::default(); capacity.max(1)],
            head: 0,
            len: 0,
        }
    }

    /// Most items the ring holds.
    pub fn capacity(&self) -> usize {
        self.items.len()
    }

    /// Number of queued items.
    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing is queued.
    #[cfg(test)]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `item`; returns true when the oldest item had to be dropped.
    pub fn push(&mut self, item: T) -> bool {
        let cap = self.items.len();
        let overflow = self.len == cap;
        if overflow {
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
        self.items[(self.head + self.len) % cap] = item;
        self.len += 1;
        overflow
    }

    /// The oldest item.
    pub fn front(&self) -> Option<&T> {
        (self.len > 0).then(|| &self.items[self.head])
    }

    /// Removes and returns the oldest item.
    pub fn pop(&mut self) -> Option<T> {
        if self.len == 0 {
            return None;
        }
        let item = self.items[self.head];
        self.head = (self.head + 1) % self.items.len();
        self.len -= 1;
        Some(item)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_order_and_overflow() {
        let mut r = Ring::<u32>::with_capacity(3);
        assert!(r.is_empty());
        for i in 0..3 {
            assert!(!r.push(i));
        }
        assert!(r.push(3));
        assert_eq!(r.len(), 3);
        assert_eq!(r.front(), Some(&1));
        assert_eq!((r.pop(), r.pop()), (Some(1), Some(2)));
        r.push(4);
        assert_eq!((r.pop(), r.pop(), r.pop()), (Some(3), Some(4), None));
    }
}
