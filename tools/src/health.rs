//! The stack's health as its heartbeats tell it: every process publishes a [`StatusSample`] at 10 Hz
//! on `heli/<prefix>/status`; [`HealthTracker`] follows each sender's mode, sequence and silence, and
//! the plant's report of dead autopilots. `status-monitor` is the process around it; run.sh starts one
//! per run and `flight-summary` puts its `health.json` into `summary.json`.

use ipc_types::samples::{StatusMode, StatusSample, StatusSource};
use serde_json::{json, Value};
use std::collections::BTreeMap;

/// A sender is silent after this many of its typical heartbeat gaps (and at least the set limit).
pub const SILENCE_GAPS: u64 = 5;

/// A sender: its [`StatusSource`] as `u32` and airframe (`u32::MAX` for the plant or planner).
pub type SenderId = (u32, u32);

/// The name a sender goes by in messages: `plant`, `planner`, `ap<I>`.
pub fn sender_name(id: SenderId) -> String {
    match id.0 {
        s if s == StatusSource::Plant as u32 => "plant".to_string(),
        s if s == StatusSource::Planner as u32 => "planner".to_string(),
        s if s == StatusSource::Autopilot as u32 => format!("ap{}", id.1),
        s => format!("source{s}/{}", id.1),
    }
}

fn mode_name(m: u32) -> &'static str {
    StatusMode::from_u32(m).map(StatusMode::name).unwrap_or("unknown")
}

/// Something that changed in the stack's health.
#[derive(Debug, Clone, PartialEq)]
pub enum HealthEvent {
    /// A sender's first heartbeat.
    Joined { who: SenderId, mode: u32 },
    /// A sender's mode changed.
    ModeChanged { who: SenderId, from: u32, to: u32 },
    /// No heartbeat for longer than the silence limit (and the sender had not said it was stopping).
    Silent { who: SenderId, for_ns: u64 },
    /// Heartbeats again after a silence.
    Resumed { who: SenderId, after_ns: u64 },
    /// The plant reports airframe `airframe`'s autopilot dead.
    DeadReported { airframe: u32 },
}

impl std::fmt::Display for HealthEvent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Joined { who, mode } => write!(f, "{} joined ({})", sender_name(*who), mode_name(*mode)),
            Self::ModeChanged { who, from, to } => {
                write!(f, "{}: {} -> {}", sender_name(*who), mode_name(*from), mode_name(*to))
            }
            Self::Silent { who, for_ns } => {
                write!(f, "{} SILENT for {:.3} s", sender_name(*who), *for_ns as f64 * 1e-9)
            }
            Self::Resumed { who, after_ns } => {
                write!(
                    f,
                    "{} resumed after {:.3} s",
                    sender_name(*who),
                    *after_ns as f64 * 1e-9
                )
            }
            Self::DeadReported { airframe } => write!(f, "plant reports autopilot {airframe} DEAD"),
        }
    }
}

/// What is known of one sender.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SenderHealth {
    /// Heartbeats received.
    pub heartbeats: u64,
    /// Monitor time of the first and last heartbeat (ns, CLOCK_MONOTONIC).
    pub first_ns: u64,
    pub last_ns: u64,
    /// Last sequence number and the heartbeats missing between received ones.
    pub last_seq: u64,
    pub seq_missing: u64,
    /// Current mode and heartbeats per mode (indexed by [`StatusMode`]).
    pub mode: u32,
    pub per_mode: [u64; 4],
    /// Longest gap between heartbeats (ns), a running average of the gaps, and whether the sender
    /// is silent now.
    pub max_gap_ns: u64,
    pub typical_gap_ns: u64,
    pub silent: bool,
    /// Deadline misses the sender reported last.
    pub deadline_misses: u64,
}

/// How long `h` may go without a heartbeat. Heartbeats come every
/// [`ipc_types::samples::HEARTBEAT_EVERY_STEPS`] plant steps: 10 Hz in real
/// time, slower in a lock-step run that is slower than real time, so silence is judged against both
/// the set limit and the sender's own rate; until a second heartbeat shows that rate, ten times the
/// set limit.
fn silence_limit(set_ns: u64, h: &SenderHealth) -> u64 {
    if h.heartbeats < 2 {
        10 * set_ns
    } else {
        set_ns.max(SILENCE_GAPS * h.typical_gap_ns)
    }
}

/// True when `h` has been quiet past its limit at `now_ns` without having said it stops.
fn quiet_too_long(set_ns: u64, h: &SenderHealth, now_ns: u64) -> bool {
    h.mode != StatusMode::Stopping as u32 && now_ns.saturating_sub(h.last_ns) > silence_limit(set_ns, h)
}

/// Follows every sender's heartbeats.
#[derive(Debug, Clone)]
pub struct HealthTracker {
    silence_ns: u64,
    senders: BTreeMap<SenderId, SenderHealth>,
    dead_mask: u64,
    events: Vec<(u64, HealthEvent)>,
}

impl HealthTracker {
    /// A tracker that calls a sender silent after `silence_ns` without a heartbeat.
    pub fn new(silence_ns: u64) -> Self {
        Self {
            silence_ns,
            senders: BTreeMap::new(),
            dead_mask: 0,
            events: Vec::new(),
        }
    }

    /// Takes one heartbeat received at `now_ns`; returns what changed.
    pub fn observe(&mut self, s: &StatusSample, now_ns: u64) -> Vec<HealthEvent> {
        let who = (s.source, s.airframe);
        let mut ev = Vec::new();
        let h = self.senders.entry(who).or_default();
        if h.heartbeats == 0 {
            h.first_ns = now_ns;
            h.mode = s.mode;
            ev.push(HealthEvent::Joined { who, mode: s.mode });
        } else {
            let gap = now_ns.saturating_sub(h.last_ns);
            h.max_gap_ns = h.max_gap_ns.max(gap);
            h.typical_gap_ns = if h.heartbeats == 1 {
                gap
            } else {
                (7 * h.typical_gap_ns + gap) / 8
            };
            if h.silent {
                h.silent = false;
                ev.push(HealthEvent::Resumed { who, after_ns: gap });
            }
            if s.seq > h.last_seq + 1 {
                h.seq_missing += s.seq - h.last_seq - 1;
            }
            if s.mode != h.mode {
                ev.push(HealthEvent::ModeChanged {
                    who,
                    from: h.mode,
                    to: s.mode,
                });
                h.mode = s.mode;
            }
        }
        h.heartbeats += 1;
        h.last_ns = now_ns;
        h.last_seq = s.seq;
        h.deadline_misses = s.deadline_misses;
        if let Some(slot) = h.per_mode.get_mut(s.mode as usize) {
            *slot += 1;
        }
        if s.source == StatusSource::Plant as u32 {
            let new = s.dead_mask & !self.dead_mask;
            for a in 0..64 {
                if new & (1 << a) != 0 {
                    ev.push(HealthEvent::DeadReported { airframe: a });
                }
            }
            self.dead_mask |= s.dead_mask;
        }
        self.events.extend(ev.iter().cloned().map(|e| (now_ns, e)));
        ev
    }

    /// Checks for senders gone silent by `now_ns`; returns the new silences.
    pub fn check(&mut self, now_ns: u64) -> Vec<HealthEvent> {
        let mut ev = Vec::new();
        for (who, h) in self.senders.iter_mut() {
            if !h.silent && quiet_too_long(self.silence_ns, h, now_ns) {
                h.silent = true;
                ev.push(HealthEvent::Silent {
                    who: *who,
                    for_ns: now_ns.saturating_sub(h.last_ns),
                });
            }
        }
        self.events.extend(ev.iter().cloned().map(|e| (now_ns, e)));
        ev
    }

    /// One sender's record.
    pub fn sender(&self, who: SenderId) -> Option<&SenderHealth> {
        self.senders.get(&who)
    }

    /// The airframes whose autopilot the plant reported dead, ascending.
    pub fn dead_reported(&self) -> Vec<u32> {
        (0..64).filter(|a| self.dead_mask & (1 << a) != 0).collect()
    }

    /// Everything as the `health.json` object: per sender heartbeats, modes, gaps and silence, the
    /// plant's dead reports and the events with their times relative to the first heartbeat.
    pub fn report(&self, now_ns: u64) -> Value {
        let t0 = self.senders.values().map(|h| h.first_ns).min().unwrap_or(now_ns);
        let senders: Vec<Value> = self
            .senders
            .iter()
            .map(|(who, h)| {
                json!({
                    "name": sender_name(*who),
                    "heartbeats": h.heartbeats,
                    "seq_missing": h.seq_missing,
                    "mode": mode_name(h.mode),
                    "heartbeats_degraded": h.per_mode[StatusMode::Degraded as usize],
                    "max_gap_s": h.max_gap_ns as f64 * 1e-9,
                    "silent_at_end": h.silent || quiet_too_long(self.silence_ns, h, now_ns),
                    "deadline_misses": h.deadline_misses,
                })
            })
            .collect();
        json!({
            "silence_limit_s": self.silence_ns as f64 * 1e-9,
            "senders": senders,
            "dead_reported": self.dead_reported(),
            "degraded": self.senders.iter()
                .filter(|(_, h)| h.per_mode[StatusMode::Degraded as usize] > 0)
                .map(|(w, _)| sender_name(*w)).collect::<Vec<_>>(),
            "silences": self.events.iter().filter(|(_, e)| matches!(e, HealthEvent::Silent { .. })).count(),
            "events": self.events.iter().map(|(t, e)| json!({
                "t_s": t.saturating_sub(t0) as f64 * 1e-9,
                "event": e.to_string(),
            })).collect::<Vec<_>>(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn hb(source: StatusSource, airframe: u32, seq: u64, mode: StatusMode, dead_mask: u64) -> StatusSample {
        StatusSample {
            seq,
            source: source as u32,
            airframe,
            mode: mode as u32,
            dead_mask,
            ..StatusSample::default()
        }
    }

    #[test]
    fn follows_modes_gaps_and_silence() {
        let mut t = HealthTracker::new(500 * MS);
        let ap = (StatusSource::Autopilot as u32, 3);
        assert_eq!(
            t.observe(&hb(StatusSource::Autopilot, 3, 1, StatusMode::Running, 0), 0),
            vec![HealthEvent::Joined {
                who: ap,
                mode: StatusMode::Running as u32
            }]
        );
        assert!(t
            .observe(&hb(StatusSource::Autopilot, 3, 2, StatusMode::Running, 0), 100 * MS)
            .is_empty());
        // seq 3 and 4 lost, then degraded.
        let ev = t.observe(&hb(StatusSource::Autopilot, 3, 5, StatusMode::Degraded, 0), 400 * MS);
        assert_eq!(
            ev,
            vec![HealthEvent::ModeChanged {
                who: ap,
                from: StatusMode::Running as u32,
                to: StatusMode::Degraded as u32
            }]
        );
        // Gaps of 100 and 300 ms: the typical gap is 125 ms, the limit max(500 ms, 5 × 125 ms) = 625 ms.
        assert!(
            t.check(1000 * MS).is_empty(),
            "600 ms of silence is within 5 typical gaps"
        );
        assert_eq!(
            t.check(1100 * MS),
            vec![HealthEvent::Silent {
                who: ap,
                for_ns: 700 * MS
            }]
        );
        assert!(t.check(1200 * MS).is_empty(), "reported once");
        let ev = t.observe(&hb(StatusSource::Autopilot, 3, 6, StatusMode::Running, 0), 1300 * MS);
        assert_eq!(ev.len(), 2, "{ev:?}");
        let h = t.sender(ap).unwrap();
        assert_eq!((h.heartbeats, h.seq_missing, h.max_gap_ns), (4, 2, 900 * MS));
        let r = t.report(1300 * MS);
        assert_eq!(r["degraded"][0], "ap3");
        assert_eq!(r["silences"], 1);
        assert_eq!(r["senders"][0]["silent_at_end"], false);
    }

    #[test]
    fn slow_heartbeats_of_a_slow_lock_step_run_are_not_silence() {
        let mut t = HealthTracker::new(500 * MS);
        for k in 0..10 {
            t.observe(
                &hb(StatusSource::Autopilot, 1, k + 1, StatusMode::Running, 0),
                k * 900 * MS,
            );
            assert!(t.check(k * 900 * MS + 890 * MS).is_empty(), "heartbeat {k}");
        }
        assert_eq!(
            t.check(9 * 900 * MS + 5 * 900 * MS + MS).len(),
            1,
            "five typical gaps without one"
        );
    }

    #[test]
    fn plant_dead_reports_and_a_quiet_stop() {
        let mut t = HealthTracker::new(500 * MS);
        t.observe(&hb(StatusSource::Plant, u32::MAX, 1, StatusMode::Running, 0), 0);
        let ev = t.observe(
            &hb(StatusSource::Plant, u32::MAX, 2, StatusMode::Running, 1 << 6),
            100 * MS,
        );
        assert_eq!(ev, vec![HealthEvent::DeadReported { airframe: 6 }]);
        assert!(t
            .observe(
                &hb(StatusSource::Plant, u32::MAX, 3, StatusMode::Running, 1 << 6),
                200 * MS
            )
            .is_empty());
        t.observe(
            &hb(StatusSource::Plant, u32::MAX, 4, StatusMode::Stopping, 1 << 6),
            300 * MS,
        );
        assert!(
            t.check(5_000 * MS).is_empty(),
            "a sender that said it stops may go quiet"
        );
        assert_eq!(t.dead_reported(), vec![6]);
        assert_eq!(t.report(5_000 * MS)["senders"][0]["silent_at_end"], false);
        assert_eq!(
            HealthEvent::DeadReported { airframe: 6 }.to_string(),
            "plant reports autopilot 6 DEAD"
        );
    }
}
