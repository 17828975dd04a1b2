//! Safe-state policies and peer supervision shared by the plant and autopilot processes.
//!
//! Everything here is pure and real-time safe (no allocation, lock or I/O), so the control loops call
//! it every cycle and the unit tests below pin the documented times. The thread that lists the
//! iceoryx2 nodes (`PeerWatch`) is in `peer_watch` (feature `ipc`).
//!
//! # Documented times
//!
//! * **Command hold (plant)**: [`HoldPolicy::default`]. A command is *fresh* while the last one arrived
//!   at most `stale_after_ns` = 5 ms ago (5 inner periods); after that the plant keeps applying the last
//!   command (*held*, flagged in the state sample) until `hold_max_ns` = 100 ms after it arrived, then
//!   applies zero deviation, i.e. hover trim (*trim*). 100 ms is short enough that an airframe flying at
//!   the plan's speeds moves < 2 m on a stale command, and long enough to ride through the 30-100 ms host
//!   stalls measured on these VMs without dropping to trim. In lock-step mode the same times count in
//!   simulation time.
//! * **Dead autopilot (plant)**: `PeerWatch` lists iceoryx2's nodes when poked and otherwise every
//!   [`PEER_POLL_MS`] = 500 ms (a listing parses every node's details file, ≈ 0.3 ms per node: polling
//!   it at 100 Hz from 11 processes cost half a core). The plant pokes it as soon as an autopilot's
//!   command is late by the stale time (5 ms), and listings are at most [`PEER_POKE_MIN_MS`] = 10 ms
//!   apart (and three listing times apart, so that poked listings never take more than a quarter of
//!   a CPU: ≈ 36 ms at 20 airframes, whose listing parses 41 nodes), so an autopilot seen alive once
//!   and then reported `Dead` or gone is found dead within about 5 + 10 ms + one listing after its
//!   last command (measured: 27 ms in lock-step on a loaded 2-core VM),
//!   and at most 500 ms + one listing in any case.
//!   In lock-step mode the plant additionally declares an autopilot dead when its command for a step has
//!   not come within [`LOCKSTEP_CMD_TIMEOUT_MS`] = 2 s of wall-clock time (a hung process that still
//!   holds its node).
//! * **Stale state (autopilot)**: in real-time mode the autopilot holds attitude level when the newest
//!   state it has is older than [`STATE_STALE_NS`] = 20 ms (20 plant periods): a plant that stopped
//!   publishing, or a host stall.

/// Routine poll period of `PeerWatch` (ms).
pub const PEER_POLL_MS: u64 = 500;
/// Shortest time between two listings of `PeerWatch`, however often it is poked (ms).
pub const PEER_POKE_MIN_MS: u64 = 10;
/// Lock-step: wall-clock time the plant waits for one autopilot's command before declaring it dead (ms).
pub const LOCKSTEP_CMD_TIMEOUT_MS: u64 = 2_000;
/// Real time: age beyond which an autopilot treats its state input as stale (ns).
pub const STATE_STALE_NS: u64 = 20_000_000;

/// How long the plant trusts an autopilot's last command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HoldPolicy {
    /// A command older than this is applied as *held* (ns).
    pub stale_after_ns: u64,
    /// A command older than this is replaced by zero deviation (trim) (ns).
    pub hold_max_ns: u64,
}

impl Default for HoldPolicy {
    fn default() -> Self {
        Self {
            stale_after_ns: 5_000_000,
            hold_max_ns: 100_000_000,
        }
    }
}

/// What the plant applies to an airframe this step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Applied {
    /// No command ever arrived: zero deviation (trim), the airframe's state at start.
    None,
    /// The last command is fresh.
    Fresh,
    /// The last command is stale but within the hold time.
    Held,
    /// The last command is older than the hold time: zero deviation (trim).
    Trim,
}

/// The plant's per-airframe command register (zero-order hold with a time limit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandHold {
    u_rad: [f64; 4],
    seq: u64,
    state_t_sample_ns: u64,
    rx_ns: Option<u64>,
}

impl Default for CommandHold {
    fn default() -> Self {
        Self {
            u_rad: [0.0; 4],
            seq: u64::MAX,
            state_t_sample_ns: 0,
            rx_ns: None,
        }
    }
}

impl CommandHold {
    /// Latches a command that arrived at `now_ns`.
    pub fn latch(&mut self, u_rad: [f64; 4], seq: u64, state_t_sample_ns: u64, now_ns: u64) {
        self.u_rad = u_rad;
        self.seq = seq;
        self.state_t_sample_ns = state_t_sample_ns;
        self.rx_ns = Some(now_ns);
    }

    /// The command to apply at `now_ns` under `policy`: `(u, how, seq)`; `seq` is `u64::MAX` for trim.
    pub fn select(&self, now_ns: u64, policy: &HoldPolicy) -> ([f64; 4], Applied, u64) {
        match self.rx_ns {
            None => ([0.0; 4], Applied::None, u64::MAX),
            Some(rx) => {
                let age = now_ns.saturating_sub(rx);
                if age > policy.hold_max_ns {
                    ([0.0; 4], Applied::Trim, u64::MAX)
                } else if age > policy.stale_after_ns {
                    (self.u_rad, Applied::Held, self.seq)
                } else {
                    (self.u_rad, Applied::Fresh, self.seq)
                }
            }
        }
    }

    /// `state_t_sample_ns` of the latched command.
    pub fn state_t_sample_ns(&self) -> u64 {
        self.state_t_sample_ns
    }

    /// `seq` of the latched command (`u64::MAX` before the first).
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// When the latched command arrived.
    pub fn rx_ns(&self) -> Option<u64> {
        self.rx_ns
    }
}

/// Counts gaps in a sequence-number stream (a sample lost or overwritten between two received ones).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqCheck {
    last: Option<u64>,
    /// Samples missing between received ones, summed.
    pub missing: u64,
    /// Samples received with a sequence number not above the previous one.
    pub out_of_order: u64,
    /// Samples seen.
    pub received: u64,
}

impl SeqCheck {
    /// True if `seq` is the one received last: a sample the publisher sent again (the lock-step plant
    /// re-sends a step's state to an autopilot still starting), to be skipped, not counted.
    pub fn is_repeat(&self, seq: u64) -> bool {
        self.last == Some(seq)
    }

    /// Records `seq`.
    pub fn observe(&mut self, seq: u64) {
        self.received += 1;
        if let Some(last) = self.last {
            if seq <= last {
                self.out_of_order += 1;
                return;
            }
            self.missing += seq - last - 1;
        }
        self.last = Some(seq);
    }
}

/// Smallest pairwise distance among `p` and the pair that has it (`f64::INFINITY` for fewer than two).
/// O(N²) without allocation: 45 distances for 10 airframes.
pub fn min_separation(p: &[[f64; 3]]) -> (f64, usize, usize) {
    let mut best = (f64::INFINITY, 0, 0);
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let d = ((p[i][0] - p[j][0]).powi(2) + (p[i][1] - p[j][1]).powi(2) + (p[i][2] - p[j][2]).powi(2)).sqrt();
            if d < best.0 {
                best = (d, i, j);
            }
        }
    }
    best
}

/// Liveness of a node, as iceoryx2's node monitor reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeLiveness {
    /// The node's process holds its monitor lock.
    Alive,
    /// The node's process is gone (its monitor lock is free) and its resources are not cleaned up yet.
    Dead,
    /// No node of that name is registered (never started, exited cleanly, or cleaned up after death).
    Absent,
}

/// What the supervisor knows about a peer process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum PeerState {
    /// Not seen yet (still starting).
    Unseen = 0,
    /// Seen alive at the last poll.
    Alive = 1,
    /// Seen alive before, now dead or gone.
    Dead = 2,
}

/// The transition of one poll: a peer is dead only once it was seen alive (a process still starting is
/// not dead), and stays dead.
pub fn next_peer_state(prev: PeerState, now: NodeLiveness) -> PeerState {
    match (prev, now) {
        (PeerState::Dead, _) => PeerState::Dead,
        (_, NodeLiveness::Alive) => PeerState::Alive,
        (PeerState::Alive, NodeLiveness::Dead | NodeLiveness::Absent) => PeerState::Dead,
        (PeerState::Unseen, NodeLiveness::Dead) => PeerState::Dead,
        (PeerState::Unseen, NodeLiveness::Absent) => PeerState::Unseen,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn hold_goes_fresh_held_trim_at_the_documented_times() {
        let p = HoldPolicy::default();
        let mut h = CommandHold::default();
        assert_eq!(h.select(0, &p), ([0.0; 4], Applied::None, u64::MAX));
        let u = [0.01, -0.02, 0.03, 0.04];
        h.latch(u, 7, 123, 1_000 * MS);
        assert_eq!(h.select(1_000 * MS + 5 * MS, &p), (u, Applied::Fresh, 7));
        assert_eq!(h.select(1_000 * MS + 5 * MS + 1, &p), (u, Applied::Held, 7));
        assert_eq!(h.select(1_000 * MS + 100 * MS, &p), (u, Applied::Held, 7));
        assert_eq!(
            h.select(1_000 * MS + 100 * MS + 1, &p),
            ([0.0; 4], Applied::Trim, u64::MAX)
        );
        h.latch(u, 8, 124, 2_000 * MS);
        assert_eq!(h.select(2_000 * MS, &p).1, Applied::Fresh);
        assert_eq!(h.state_t_sample_ns(), 124);
    }

    #[test]
    fn seq_check_counts_gaps_and_reorders() {
        let mut s = SeqCheck::default();
        for q in [0, 1, 2, 5, 6, 6, 7] {
            s.observe(q);
        }
        assert_eq!((s.missing, s.out_of_order, s.received), (2, 1, 7));
        // A re-sent sample repeats the last seq: recognised, so the receiver can skip it uncounted.
        assert!(s.is_repeat(7) && !s.is_repeat(6) && !s.is_repeat(8));
        assert!(!SeqCheck::default().is_repeat(0));
    }

    #[test]
    fn min_separation_finds_the_closest_pair() {
        let p = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 3.0, 4.0], [-20.0, 0.0, 0.0]];
        assert_eq!(min_separation(&p), (5.0, 1, 2));
        assert_eq!(min_separation(&p[..1]).0, f64::INFINITY);
    }

    #[test]
    fn a_peer_is_dead_only_after_it_was_alive() {
        use NodeLiveness::*;
        assert_eq!(next_peer_state(PeerState::Unseen, Absent), PeerState::Unseen);
        assert_eq!(next_peer_state(PeerState::Unseen, Alive), PeerState::Alive);
        assert_eq!(next_peer_state(PeerState::Alive, Absent), PeerState::Dead);
        assert_eq!(next_peer_state(PeerState::Alive, Dead), PeerState::Dead);
        assert_eq!(next_peer_state(PeerState::Dead, Alive), PeerState::Dead);
    }
}
