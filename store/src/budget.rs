//! One byte budget for everything a node holds before it has accepted it: records waiting in
//! the live queue to be verified, and records buffered behind a gap in their feed.
//!
//! Anyone who can reach a node's Zenoh port can send it records, so what the node keeps of
//! them before they are verified and appended must be bounded in bytes, not only in count
//! (a count bound times a 4 MiB record is gigabytes). Every holder takes a [`Held`] for the
//! bytes it keeps; dropping it gives them back, so nothing can leak out of the budget.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The default budget: modest next to a node's own footprint, large enough for a window of
/// live records and a few gaps of ordinary records.
pub const DEFAULT_UNVERIFIED_BYTES: usize = 64 << 20;

/// A shared byte budget.
#[derive(Debug)]
pub struct ByteBudget {
    limit: usize,
    used: AtomicUsize,
    /// The most ever held at once (the fault simulator asserts it never passed the limit).
    peak: AtomicUsize,
}

/// Bytes taken from a budget, given back on drop.
#[derive(Debug)]
pub struct Held {
    budget: Arc<ByteBudget>,
    bytes: usize,
}

impl ByteBudget {
    pub fn new(limit: usize) -> Arc<ByteBudget> {
        Arc::new(ByteBudget {
            limit,
            used: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
        })
    }

    /// Takes `bytes` if they fit, `None` (taking nothing) if they do not.
    pub fn take(self: &Arc<Self>, bytes: usize) -> Option<Held> {
        let before = self
            .used
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |used| {
                used.checked_add(bytes).filter(|total| *total <= self.limit)
            })
            .ok()?;
        self.peak.fetch_max(before + bytes, Ordering::AcqRel);
        Some(Held {
            budget: self.clone(),
            bytes,
        })
    }

    /// Bytes held now.
    pub fn used(&self) -> usize {
        self.used.load(Ordering::Acquire)
    }

    pub fn limit(&self) -> usize {
        self.limit
    }

    /// The most bytes held at once so far.
    pub fn peak(&self) -> usize {
        self.peak.load(Ordering::Acquire)
    }
}

impl Default for ByteBudget {
    fn default() -> Self {
        ByteBudget {
            limit: DEFAULT_UNVERIFIED_BYTES,
            used: AtomicUsize::new(0),
            peak: AtomicUsize::new(0),
        }
    }
}

impl Held {
    pub fn bytes(&self) -> usize {
        self.bytes
    }
}

impl Drop for Held {
    fn drop(&mut self) {
        self.budget.used.fetch_sub(self.bytes, Ordering::AcqRel);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_is_held_counts_until_dropped_and_nothing_beyond_the_limit_is_taken() {
        let b = ByteBudget::new(100);
        let x = b.take(60).unwrap();
        assert!(b.take(41).is_none());
        let y = b.take(40).unwrap();
        assert_eq!(b.used(), 100);
        assert!(b.take(1).is_none());
        assert_eq!(b.peak(), 100);
        drop(x);
        assert_eq!(b.used(), 40);
        assert!(b.take(usize::MAX).is_none(), "no overflow");
        drop(y);
        assert_eq!(b.used(), 0);
    }
}
