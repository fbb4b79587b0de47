//! The two small thread-sync types between the simulation and the window: a latest-wins slot
//! ([`Latest`]) and an append-only log whose clones share their full chunks ([`SharedLog`]).

use std::sync::{Arc, Mutex};

/// Latest-wins slot: the writer replaces, the reader takes the newest (or nothing new).
pub struct Latest<T>(Arc<Mutex<Option<Arc<T>>>>);

impl<T> Clone for Latest<T> {
    fn clone(&self) -> Self {
        Latest(self.0.clone())
    }
}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Latest(Arc::new(Mutex::new(None)))
    }
}

impl<T> Latest<T> {
    pub fn put(&self, v: Arc<T>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = Some(v);
    }
    pub fn take(&self) -> Option<Arc<T>> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
    /// Whether a value waits to be taken.
    pub fn is_full(&self) -> bool {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).is_some()
    }
}

/// Append-only list whose clone shares every full chunk, so publishing a frame costs
/// O(chunks) however long the run has been going.
#[derive(Clone, Debug)]
pub struct SharedLog<T> {
    full: Vec<Arc<[T]>>,
    tail: Vec<T>,
}

impl<T> Default for SharedLog<T> {
    fn default() -> Self {
        SharedLog {
            full: Vec::new(),
            tail: Vec::new(),
        }
    }
}

impl<T: Clone> SharedLog<T> {
    const CHUNK: usize = 256;

    pub fn push(&mut self, v: T) {
        self.tail.push(v);
        if self.tail.len() == Self::CHUNK {
            self.full.push(Arc::from(std::mem::take(&mut self.tail)));
        }
    }

    pub fn len(&self) -> usize {
        self.full.len() * Self::CHUNK + self.tail.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn get(&self, k: usize) -> Option<&T> {
        match self.full.get(k / Self::CHUNK) {
            Some(c) => c.get(k % Self::CHUNK),
            None => self.tail.get(k - self.full.len() * Self::CHUNK),
        }
    }

    pub fn iter(&self) -> impl Iterator<Item = &T> {
        self.full.iter().flat_map(|c| c.iter()).chain(&self.tail)
    }

    /// At most `max` items, evenly spaced, first and last included (what a plot needs).
    pub fn sampled(&self, max: usize) -> impl Iterator<Item = &T> {
        let n = self.len();
        let m = n.min(max.max(2));
        (0..m).filter_map(move |k| {
            let idx = if m <= 1 { 0 } else { k * (n - 1) / (m - 1) };
            self.get(idx)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CHUNK: usize = SharedLog::<u32>::CHUNK;

    fn log(n: usize) -> SharedLog<usize> {
        let mut l = SharedLog::default();
        for k in 0..n {
            l.push(k);
        }
        l
    }

    #[test]
    fn latest_gives_the_newest_value_once() {
        let slot = Latest::default();
        assert!(!slot.is_full() && slot.take().is_none());
        slot.put(Arc::new(1));
        slot.put(Arc::new(2));
        assert!(slot.is_full());
        assert_eq!(slot.take().as_deref(), Some(&2), "the newest wins");
        assert!(!slot.is_full() && slot.take().is_none(), "taken once");
    }

    #[test]
    fn latest_clones_share_one_slot_across_threads() {
        let slot = Latest::default();
        let writer = slot.clone();
        std::thread::spawn(move || {
            for k in 0..1000 {
                writer.put(Arc::new(k));
            }
        })
        .join()
        .unwrap();
        assert_eq!(slot.take().as_deref(), Some(&999));
    }

    #[test]
    fn latest_survives_a_writer_that_panicked_holding_it() {
        let slot: Latest<u32> = Latest::default();
        let s2 = slot.clone();
        let r = std::thread::spawn(move || {
            let _guard = s2.0.lock().unwrap();
            panic!("poison the lock");
        })
        .join();
        assert!(r.is_err());
        slot.put(Arc::new(7));
        assert_eq!(slot.take().as_deref(), Some(&7));
    }

    #[test]
    fn shared_log_keeps_order_across_chunks() {
        for n in [0, 1, CHUNK - 1, CHUNK, CHUNK + 1, 3 * CHUNK + 17] {
            let l = log(n);
            assert_eq!(l.len(), n);
            assert_eq!(l.is_empty(), n == 0);
            assert!(l.iter().copied().eq(0..n), "iter, n = {n}");
            assert!((0..n).all(|k| l.get(k) == Some(&k)), "get, n = {n}");
            assert_eq!(l.get(n), None);
            assert_eq!(l.get(n + CHUNK), None);
        }
    }

    #[test]
    fn shared_log_clones_share_full_chunks_and_grow_apart() {
        let mut a = log(2 * CHUNK + 5);
        let b = a.clone();
        assert!(
            Arc::ptr_eq(&a.full[0], &b.full[0]),
            "full chunks are shared"
        );
        a.push(usize::MAX);
        assert_eq!((a.len(), b.len()), (2 * CHUNK + 6, 2 * CHUNK + 5));
        assert_eq!(
            b.get(2 * CHUNK + 5),
            None,
            "the clone does not see later pushes"
        );
    }

    #[test]
    fn sampled_spans_first_to_last_evenly() {
        let l = log(1000);
        let s: Vec<usize> = l.sampled(11).copied().collect();
        assert_eq!(s, (0..11).map(|k| k * 999 / 10).collect::<Vec<_>>());
        // Fewer items than asked for: all of them.
        assert!(log(5).sampled(100).copied().eq(0..5));
        // At least first and last, whatever `max` says.
        assert_eq!(l.sampled(0).copied().collect::<Vec<_>>(), vec![0, 999]);
        assert_eq!(log(1).sampled(0).copied().collect::<Vec<_>>(), vec![0]);
        assert_eq!(log(0).sampled(10).count(), 0);
    }
}
