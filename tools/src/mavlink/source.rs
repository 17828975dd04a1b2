//! [`MavlinkSource`]: a [`StateSource`] over N flight-controller links, so the plant side of the
//! autopilot interface can run against any simulator that speaks PX4's simulator interface.
//!
//! * **Lock-step.** Step k is ready when every fresh link delivered step k ([`FcLink::delivered_step`],
//!   counted in loop periods from the link's first step marker), so an autopilot sees its neighbours
//!   at step k as with the emulator. A stale link does not hold the others back; it reports its last
//!   state with `fresh = false`. While no link delivers, or before the first step of every link,
//!   [`StateSource::poll`] says `Waiting`. [`StateSource::advance`] answers each link's step once.
//! * **Real time.** The simulator runs free and owns time. A state is reported once: `poll` reports the
//!   newest state of each link, `fresh` only if it is of a step newer than the one reported before (so
//!   the runtime never publishes a state twice as new; a period without a new state publishes
//!   nothing for that airframe, counted by the runtime's `states_not_fresh`). [`MavlinkSource::arrivals`]
//!   tells a pacer when the next step is in (`super::pacer::SimPacer`: the bridge's ticks are the
//!   simulator's steps). `advance` sends a link's command only if it changed (the simulator holds the
//!   newest; commands go out as they arrive through [`MavlinkSource::forward`]) and moves the step
//!   index by `periods`, or to the newest step delivered if that is further. Before every link has
//!   delivered a state, `poll` says `Waiting`.
//! * **Time.** A state's `t_s` is its simulator time from the link's epoch: `k · dt_s` when it lies on
//!   the loop grid (so lock-step time is bit-identical to the emulator's `k · dt`), else in µs.
//! * **Waiting.** `poll(wait_ns)` services the links, then `ppoll`s their sockets for what is left of
//!   `wait_ns` (at most 1 ms at a time, so connection retries and heartbeats keep their pace). A round
//!   services the links whose socket woke the wait, and every link once a millisecond ([`FULL_ROUND`]),
//!   so a step costs one read per link rather than one per link and wake-up.
//!
//! After [`MavlinkSource::new`], `advance`, `poll` and `state` allocate nothing and take no lock.

use super::link::{FcLink, LinkConfig, LinkError};
use plant::mavlink::counters::LinkCounters;
use plant::mavlink::stream::wait_any;
use plant::{Command, Readiness, SourceState, State, StateSource};
use std::time::{Duration, Instant};

/// Every link is serviced at least this often (heartbeats, connection retries, freshness).
pub const FULL_ROUND: Duration = Duration::from_millis(1);

/// N links as one state source (see the module doc).
pub struct MavlinkSource {
    links: Vec<FcLink>,
    lockstep: bool,
    dt_s: f64,
    step: u64,
    /// Lock-step: the step `poll` waits for.
    target: u64,
    /// Lock-step: the first step of every link has been seen.
    started: bool,
    states: Vec<SourceState>,
    /// Real time: the link's step of the state last reported, per link.
    reported: Vec<Option<u64>>,
    /// Real time: the source's step index and the simulator time of the state last reported, per link.
    reported_as: Vec<(u64, u64)>,
    /// Real time: the time from the link's epoch of the state last reported, per link.
    reported_rel_us: Vec<i64>,
    /// Real time: the pacer's ticks.
    pub ticks: TickStats,
    pollfds: Vec<libc::pollfd>,
    /// The link of each entry of `pollfds`.
    poll_links: Vec<usize>,
    /// Links whose socket woke the last wait (serviced at the next round).
    due: Vec<bool>,
    next_full_round: Instant,
}

/// Real time: how the pacer's ticks came (kept by `super::pacer::SimPacer`, reported by the bridge).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct TickStats {
    /// Ticks on a step every fresh link had delivered.
    pub complete: u64,
    /// Ticks after the gather time, some fresh link still without the step.
    pub gathered: u64,
    /// Ticks without any new step (a silent simulator).
    pub silent: u64,
    /// Steps that arrived and were superseded before a tick (not published).
    pub skipped: u64,
}

/// What arrived in real time since the last report (see [`MavlinkSource::arrivals`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Arrivals {
    /// Links whose newest delivered step is newer than the one last reported.
    pub new: usize,
    /// Fresh links without a new step (the ones a pacer waits for).
    pub waiting: usize,
    /// The newest step delivered by any link.
    pub newest_step: Option<u64>,
}

impl MavlinkSource {
    /// Links for each configuration; `lockstep` selects the mode. The period of every link is the
    /// step `dt_s` of the source.
    pub fn new(configs: Vec<LinkConfig>, lockstep: bool) -> Result<Self, LinkError> {
        let period_us = configs.first().map(|c| c.period_us).unwrap_or(1000);
        let links = configs.into_iter().map(FcLink::new).collect::<Result<Vec<_>, _>>()?;
        let n = links.len();
        Ok(Self {
            links,
            lockstep,
            dt_s: period_us as f64 * 1e-6,
            step: 0,
            target: 0,
            started: false,
            states: vec![
                SourceState {
                    state: State::default(),
                    applied: Command::default(),
                    t_s: 0.0,
                    fresh: false,
                };
                n
            ],
            reported: vec![None; n],
            reported_as: vec![(u64::MAX, 0); n],
            reported_rel_us: vec![i64::MIN; n],
            ticks: TickStats::default(),
            pollfds: Vec::with_capacity(n),
            poll_links: Vec::with_capacity(n),
            due: vec![true; n],
            next_full_round: Instant::now(),
        })
    }

    /// Link `i` (its counters, connection, newest state).
    pub fn link(&self, i: usize) -> &FcLink {
        &self.links[i]
    }

    /// Link `i`'s counters.
    pub fn counters(&self, i: usize) -> LinkCounters {
        self.links[i].counters()
    }

    fn t_of(link: &FcLink, time_usec: u64) -> f64 {
        let Some(epoch) = link.epoch_us() else { return 0.0 };
        let d = (time_usec as i64 - epoch).max(0) as u64;
        let p = link.period_us();
        if d.is_multiple_of(p) {
            (d / p) as f64 * (p as f64 * 1e-6)
        } else {
            d as f64 * 1e-6
        }
    }

    /// Lock-step: takes link `i`'s state if it `delivered` the step.
    fn refresh(&mut self, i: usize, delivered: bool) {
        let l = &self.links[i];
        let s = &mut self.states[i];
        if let Some(ls) = l.state() {
            if delivered {
                s.state = ls.state;
                s.t_s = Self::t_of(l, ls.time_usec);
            }
        }
        s.applied = l.applied();
        s.fresh = l.is_fresh() && l.state().is_some() && delivered;
    }

    /// Services the links (connects, reads, heartbeats) without waiting and without reporting: what
    /// arrived is kept for the next `poll` (a caller waiting for something else keeps the sockets
    /// drained).
    pub fn service(&mut self) {
        self.wait(0);
        self.round(Instant::now());
    }

    /// Services the links that are due (see the module doc).
    fn round(&mut self, now: Instant) {
        let full = now >= self.next_full_round;
        if full {
            self.next_full_round = now + FULL_ROUND;
        }
        for (l, due) in self.links.iter_mut().zip(self.due.iter_mut()) {
            if full || *due {
                l.service(now);
                *due = false;
            }
        }
    }

    /// Real time: services the links (without waiting) and says what arrived since the last report.
    pub fn arrivals(&mut self) -> Arrivals {
        self.wait(0);
        let now = Instant::now();
        self.round(now);
        let mut a = Arrivals {
            new: 0,
            waiting: 0,
            newest_step: None,
        };
        for (i, l) in self.links.iter_mut().enumerate() {
            let d = l.delivered_step(now);
            if let Some(d) = d {
                a.newest_step = Some(a.newest_step.map_or(d, |m| m.max(d)));
            }
            if Self::is_new(self.reported[i], self.reported_rel_us[i], d, l) {
                a.new += 1;
            } else if l.is_fresh() {
                a.waiting += 1;
            }
        }
        a
    }

    /// Real time: sends airframe `i`'s command `u`, computed from the state published at step index
    /// `step`, to its simulator at once, with that state's simulator time.
    pub fn forward(&mut self, i: usize, u: &Command, step: u64) {
        let l = &mut self.links[i];
        let t = match self.reported_as[i] {
            (k, t) if k == step => t,
            _ => match l.epoch_us() {
                Some(e) => (e + (step * l.period_us()) as i64).max(0) as u64,
                None => l.marker_us().unwrap_or(0),
            },
        };
        l.forward(u, t);
    }

    /// Real time: true once every link delivered a first state.
    pub fn started(&self) -> bool {
        self.started
    }

    /// Waits at most `left_ns` (and at most 1 ms) for something to read on any link.
    pub fn wait_links(&mut self, left_ns: u64) {
        self.wait(left_ns);
    }

    /// Real time: a link's state is new when its delivered step `d` is newer than the step reported
    /// last and the state itself is newer than the one reported last (`reported_rel_us`, its time from
    /// the link's epoch, which a clock restart continues). A state can arrive before its step marker
    /// (the reader caught the simulator mid-burst) and is then reported at the older marker's step;
    /// when that marker comes, the state is not new again.
    fn is_new(reported: Option<u64>, reported_rel_us: i64, d: Option<u64>, l: &FcLink) -> bool {
        matches!(d, Some(d) if reported.is_none_or(|r| d > r))
            && matches!((l.state(), l.epoch_us()), (Some(s), Some(e)) if s.time_usec as i64 - e > reported_rel_us)
    }

    fn refresh_realtime(&mut self, i: usize, now: Instant) {
        let l = &mut self.links[i];
        let d = l.delivered_step(now);
        let s = &mut self.states[i];
        s.applied = l.applied();
        let new = Self::is_new(self.reported[i], self.reported_rel_us[i], d, l);
        match (new, l.state()) {
            (true, Some(ls)) => {
                s.state = ls.state;
                s.t_s = Self::t_of(l, ls.time_usec);
                s.fresh = l.is_fresh();
                self.reported[i] = d;
                self.reported_as[i] = (self.step, ls.time_usec);
                self.reported_rel_us[i] = ls.time_usec as i64 - l.epoch_us().unwrap_or(0);
            }
            _ => s.fresh = false,
        }
    }

    /// Waits up to `left_ns` (at most 1 ms) for a link's socket; marks the links it woke for due.
    fn wait(&mut self, left_ns: u64) {
        self.pollfds.clear();
        self.poll_links.clear();
        for (i, l) in self.links.iter().enumerate() {
            if let Some(p) = l.pollfd() {
                self.pollfds.push(p);
                self.poll_links.push(i);
            }
        }
        wait_any(&mut self.pollfds, left_ns.min(1_000_000));
        for (p, &i) in self.pollfds.iter().zip(&self.poll_links) {
            if p.revents != 0 {
                self.due[i] = true;
            }
        }
    }
}

impl StateSource for MavlinkSource {
    fn airframes(&self) -> usize {
        self.links.len()
    }

    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn step_index(&self) -> u64 {
        self.step
    }

    fn state(&self, i: usize) -> SourceState {
        self.states[i]
    }

    fn advance(&mut self, commands: &[Command], periods: u32) {
        if self.lockstep {
            for (l, u) in self.links.iter_mut().zip(commands) {
                l.answer(u, true);
            }
            self.target = self.step + 1;
            return;
        }
        let now = Instant::now();
        let mut newest = 0;
        for (l, u) in self.links.iter_mut().zip(commands) {
            l.answer_each_period(u);
            newest = newest.max(l.delivered_step(now).unwrap_or(0));
        }
        self.step = (self.step + u64::from(periods.max(1))).max(newest);
    }

    fn poll(&mut self, wait_ns: u64) -> Readiness {
        let start = Instant::now();
        let deadline = start + Duration::from_nanos(wait_ns);
        // Which sockets have something now (the loop's own waits mark them after).
        self.wait(0);
        loop {
            let now = Instant::now();
            self.round(now);
            if !self.lockstep {
                if !self.started {
                    let mut missing = 0;
                    for l in &mut self.links {
                        if l.delivered_step(now).is_none() {
                            missing += 1;
                        }
                    }
                    if missing > 0 {
                        if now >= deadline {
                            return Readiness::Waiting { missing };
                        }
                        self.wait((deadline - now).as_nanos() as u64);
                        continue;
                    }
                    self.started = true;
                }
                for i in 0..self.links.len() {
                    self.refresh_realtime(i, now);
                }
                return Readiness::Ready;
            }
            let mut missing = 0;
            let mut delivered_any = false;
            for l in &mut self.links {
                let d = l.delivered_step(now);
                // Before the start every link must deliver; after it, a stale link is not waited for.
                let target = if self.started { self.target } else { 0 };
                match d {
                    Some(k) if k >= target => delivered_any = true,
                    _ if self.started && !l.is_fresh() => {}
                    _ => missing += 1,
                }
            }
            if missing == 0 && delivered_any {
                for i in 0..self.links.len() {
                    let d = self.links[i].delivered_step(now);
                    let target = if self.started { self.target } else { 0 };
                    self.refresh(i, matches!(d, Some(k) if k >= target));
                }
                self.started = true;
                self.step = self.target;
                return Readiness::Ready;
            }
            for i in 0..self.links.len() {
                let fresh = self.links[i].is_fresh();
                self.states[i].fresh &= fresh;
            }
            if now >= deadline {
                return Readiness::Waiting {
                    missing: missing.max(1),
                };
            }
            self.wait((deadline - now).as_nanos() as u64);
        }
    }
}
