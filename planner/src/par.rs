//! A map over indices on scoped threads: the per-airframe work of a round's checks (the dense
//! grid, the plan's controls) on the cores `--threads` gives, in index order whatever the
//! threads' timing, so a plan does not depend on how many there are.

use std::sync::atomic::{AtomicUsize, Ordering};

/// `(0..n).map(f)` on up to `threads` threads (each takes the next index as it comes free); on
/// the calling thread alone when `threads` ≤ 1 or `n` ≤ 1.
///
/// ```
/// let squares = planner::par::map(2, 5, |i| i * i);
/// assert_eq!(squares, vec![0, 1, 4, 9, 16]);
/// ```
pub fn map<T: Send>(threads: usize, n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    if threads <= 1 || n <= 1 {
        return (0..n).map(f).collect();
    }
    let next = AtomicUsize::new(0);
    let mut slots: Vec<Option<T>> = (0..n).map(|_| None).collect();
    std::thread::scope(|sc| {
        let workers: Vec<_> = (0..threads.min(n))
            .map(|_| {
                sc.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= n {
                            break mine;
                        }
                        mine.push((i, f(i)));
                    }
                })
            })
            .collect();
        for w in workers {
            for (i, v) in w.join().expect("a thread of planner::par::map panicked") {
                slots[i] = Some(v);
            }
        }
    });
    slots.into_iter().map(|v| v.expect("every index is mapped")).collect()
}

#[cfg(test)]
mod tests {
    /// Every index once, in order, on one thread and on more threads than indices.
    #[test]
    fn the_map_is_in_index_order_on_any_number_of_threads() {
        for threads in [0, 1, 2, 3, 8] {
            let v = super::map(threads, 7, |i| 10 * i + 1);
            assert_eq!(v, (0..7).map(|i| 10 * i + 1).collect::<Vec<_>>(), "{threads} threads");
        }
        assert!(super::map(2, 0, |i| i).is_empty());
    }
}
