//! What a MAVLink link counted: every frame or message it refused, and why (issue 16's robustness
//! list), beside what it accepted. One struct for both ends of the interface; a field that does not
//! apply to one end stays 0.

use serde::Serialize;

/// Counters of one link (monotonic over the link's life, across reconnects).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct LinkCounters {
    /// Bytes received.
    pub rx_bytes: u64,
    /// Messages accepted and used or deliberately ignored (below).
    pub rx_messages: u64,
    /// Bytes skipped outside any frame (garbage between frames).
    pub garbage_bytes: u64,
    /// Candidate frames whose checksum did not match.
    pub bad_crc: u64,
    /// Candidate frames with a message id the common dialect does not define.
    pub unknown_message_id: u64,
    /// Candidate frames with incompatibility flags other than "signed" (or MAVLink 1 is not sent).
    pub bad_header: u64,
    /// Frames cut short: a later complete frame started inside them, or the connection closed in one.
    pub truncated: u64,
    /// Frames whose payload the dialect refused (an undefined enum value, a payload too long).
    pub parse_errors: u64,
    /// Messages from a system id other than the peer's.
    pub wrong_system: u64,
    /// Messages with a non-finite or out-of-range field (not used).
    pub invalid_fields: u64,
    /// Messages with undefined bits set in a bitmask field (not used).
    pub undefined_flag_bits: u64,
    /// Valid messages of a kind this end does not use.
    pub ignored: u64,
    /// Signing on: unsigned frames refused.
    pub unsigned_rejected: u64,
    /// Signing on: frames whose signature did not verify.
    pub bad_signature: u64,
    /// Signing on: frames whose signature timestamp was not newer than the stream's last.
    pub replayed: u64,
    /// Times one service call hit its read budget with bytes still waiting (a flood).
    pub rx_budget_exhausted: u64,
    /// Messages sent.
    pub tx_messages: u64,
    /// Messages dropped because the peer did not read (the send buffer was full).
    pub tx_dropped: u64,
    /// Connections made (accepted or connected).
    pub connects: u64,
    /// Connections lost (closed by the peer, reset, or a send error).
    pub disconnects: u64,
    /// Connection attempts that failed (the flight-controller end retries).
    pub connect_failures: u64,
    /// Times the link went stale: no state for longer than the timeout.
    pub stale_episodes: u64,
    /// Lock-step: steps answered.
    pub steps_answered: u64,
    /// Lock-step: a step marker (HIL_SENSOR id 0, or an answer) whose time was not newer than the last.
    pub time_not_increasing: u64,
    /// A reconnected simulator's clock had started again; the step count continued.
    pub clock_rebases: u64,
    /// Step markers more than one loop period after the previous one (steps the simulator skipped, or
    /// a simulator stepping at another rate).
    pub marker_gaps: u64,
    /// Lock-step: answers whose `time_usec` did not echo the step waited for.
    pub stale_answers: u64,
    /// Lock-step: steps taken without this link's answer (it timed out).
    pub lockstep_timeouts: u64,
    /// Lock-step: steps completed with an older state (no state message of the step's time came).
    pub steps_with_old_state: u64,
    /// HIL_ACTUATOR_CONTROLS without the lock-step flag.
    pub answers_without_lockstep_flag: u64,
}
