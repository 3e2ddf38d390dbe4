//! Data parallelism on scoped threads: the structure search fits its pairs and scores its
//! graphs independently, so the work is split over the cores while every result stays in
//! index order and is the same for any number of threads.

use std::sync::atomic::{AtomicUsize, Ordering};

/// The number of worker threads for `requested` (0: every core the process may use).
pub fn threads(requested: usize) -> usize {
    if requested > 0 {
        return requested;
    }
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}

/// `(0..n).map(f)` on up to `threads` threads (the caller's among them), in index order.
/// Items are handed out one at a time, so uneven items (a GP pair beside a rigid one) still
/// balance.
pub fn map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let workers = threads.min(n);
    if workers <= 1 {
        return (0..n).map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= n {
                return done;
            }
            done.push((i, f(i)));
        }
    };
    let mut parts: Vec<Vec<(usize, T)>> = std::thread::scope(|s| {
        let handles: Vec<_> = (1..workers).map(|_| s.spawn(work)).collect();
        let mut parts = vec![work()];
        for h in handles {
            match h.join() {
                Ok(p) => parts.push(p),
                // A panic in `f` is a bug; it surfaces on the caller's thread as it would
                // have without the workers.
                Err(payload) => std::panic::resume_unwind(payload),
            }
        }
        parts
    });
    let mut slots: Vec<Option<T>> = (0..n).map(|_| None).collect();
    for (i, v) in parts.iter_mut().flat_map(std::mem::take) {
        slots[i] = Some(v);
    }
    slots
        .into_iter()
        .map(|v| v.expect("every index is handed out once"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_keeps_index_order_for_any_thread_count() {
        let want: Vec<u64> = (0..257u64).map(|i| i * i + 3).collect();
        for t in [1, 2, 3, 8, 400] {
            assert_eq!(
                map(257, t, |i| (i as u64) * (i as u64) + 3),
                want,
                "{t} threads"
            );
        }
        assert!(map(0, 4, |i| i).is_empty());
    }
}
