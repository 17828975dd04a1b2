//! [`PeerWatch`]: a supervisor thread that follows the iceoryx2 node state of the peers a process
//! depends on (the plant its autopilots, an autopilot its plant), for the documented times of
//! [`crate::supervision`].

use crate::services::node_liveness;
use crate::supervision::{next_peer_state, PeerState, PEER_POKE_MIN_MS, PEER_POLL_MS};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A supervisor thread that lists the iceoryx2 node states of the named peers (every `period`, or at
/// once when [`PeerWatch::poke`]d, at most every [`PEER_POKE_MIN_MS`]) and publishes them through
/// atomics, so a real-time loop reads them without a system call.
pub struct PeerWatch {
    states: Arc<Vec<AtomicU8>>,
    dead_at_ns: Arc<Vec<AtomicU64>>,
    stop: Arc<AtomicBool>,
    poked: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl PeerWatch {
    /// Starts watching the nodes named `names`, listing them every [`PEER_POLL_MS`] and when poked,
    /// at most every [`PEER_POKE_MIN_MS`].
    pub fn spawn(names: Vec<String>) -> std::io::Result<Self> {
        Self::spawn_with(
            names,
            Duration::from_millis(PEER_POLL_MS),
            Duration::from_millis(PEER_POKE_MIN_MS),
        )
    }

    /// Starts watching the nodes named `names`, listing them every `period`, and when poked at most
    /// every `poke_min`. A listing costs ≈ 0.3 ms per node of the whole system, so a watcher that needs
    /// no quick answer (an autopilot watching its plant) should not list at 100 Hz when the load
    /// makes its input stale: that only adds to the load.
    pub fn spawn_with(names: Vec<String>, period: Duration, poke_min: Duration) -> std::io::Result<Self> {
        let states: Arc<Vec<AtomicU8>> = Arc::new(names.iter().map(|_| AtomicU8::new(0)).collect());
        let dead_at_ns: Arc<Vec<AtomicU64>> = Arc::new(names.iter().map(|_| AtomicU64::new(0)).collect());
        let stop = Arc::new(AtomicBool::new(false));
        let poked = Arc::new(AtomicBool::new(true));
        let (s, d, st, pk) = (states.clone(), dead_at_ns.clone(), stop.clone(), poked.clone());
        let handle = std::thread::Builder::new()
            .name("peer-watch".into())
            .stack_size(256 * 1024)
            .spawn(move || {
                let _ = crate::rt::run_as_normal_thread();
                let mut last = std::time::Instant::now() - period;
                let nap = poke_min.min(period);
                // Poked listings keep to a quarter of one CPU however many nodes there are.
                let mut gap = poke_min;
                while !st.load(Ordering::Relaxed) {
                    let due = last.elapsed() >= period;
                    if due || (last.elapsed() >= gap && pk.swap(false, Ordering::AcqRel)) {
                        last = std::time::Instant::now();
                        let live = node_liveness(&names);
                        gap = poke_min.max(3 * last.elapsed());
                        for (i, l) in live.into_iter().enumerate() {
                            let prev = Self::decode(s[i].load(Ordering::Relaxed));
                            let next = next_peer_state(prev, l);
                            if next == PeerState::Dead && prev != PeerState::Dead {
                                d[i].store(crate::clock::monotonic_ns(), Ordering::Relaxed);
                            }
                            s[i].store(next as u8, Ordering::Relaxed);
                        }
                    }
                    std::thread::park_timeout(nap);
                }
            })?;
        Ok(Self {
            states,
            dead_at_ns,
            stop,
            poked,
            handle: Some(handle),
        })
    }

    /// Asks for a listing soon (within the watcher's `poke_min`). Real-time safe: one atomic store.
    pub fn poke(&self) {
        self.poked.store(true, Ordering::Release);
    }

    fn decode(v: u8) -> PeerState {
        match v {
            1 => PeerState::Alive,
            2 => PeerState::Dead,
            _ => PeerState::Unseen,
        }
    }

    /// The state of peer `i` at the last poll. Real-time safe.
    pub fn state(&self, i: usize) -> PeerState {
        Self::decode(self.states[i].load(Ordering::Relaxed))
    }

    /// CLOCK_MONOTONIC time of the poll that found peer `i` dead (0 if it is not dead).
    pub fn dead_at_ns(&self, i: usize) -> u64 {
        self.dead_at_ns[i].load(Ordering::Relaxed)
    }

    /// Number of peers watched.
    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// True when no peer is watched.
    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }
}

impl Drop for PeerWatch {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            h.thread().unpark();
            let _ = h.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real node in this process is seen alive, then dead once dropped (gone).
    #[test]
    fn peer_watch_follows_a_real_node() {
        let name = format!("t{}-watch.ap0", std::process::id());
        let node = crate::services::create_node(&name).unwrap();
        let w = PeerWatch::spawn_with(
            vec![name],
            Duration::from_secs(3600),
            Duration::from_millis(PEER_POKE_MIN_MS),
        )
        .unwrap();
        // Bounded waits (a guard against a hang, not a timing assertion).
        let within = |what: &str, mut done: Box<dyn FnMut() -> bool + '_>| {
            let start = std::time::Instant::now();
            while !done() {
                assert!(start.elapsed() < Duration::from_secs(30), "never {what}");
                std::thread::sleep(Duration::from_millis(1));
            }
        };
        within("seen alive", Box::new(|| w.state(0) == PeerState::Alive));
        drop(node);
        // Only a poke can make it list again within the hour.
        within(
            "seen dead",
            Box::new(|| {
                w.poke();
                w.state(0) == PeerState::Dead
            }),
        );
        assert!(w.dead_at_ns(0) > 0);
    }
}
