//! [`PlantSide`]: the plant side of the autopilot interface, written once over a [`StateSource`].
//!
//! It publishes the airframes' states, latches the autopilots' commands, and applies the documented
//! safe-state policies of `ipc_types::supervision`: a command older than 5 ms is *held*, older than
//! 100 ms replaced by *trim*; a dead autopilot (node state, or a lock-step answer missing for 2 s) is
//! reported and its airframe flies on held-then-trim while the others go on; the run ends when the
//! formation is reached and hovered, at the longest duration, or on a termination request. It keeps the
//! sequence accounting, the minimum separation and the flight records, and sends the heartbeats.
//!
//! * **Lock-step** ([`PlantSide::run_lockstep`]): step k is taken only once every live autopilot's
//!   command for step k arrived (an airframe without a fresh state at step k is not published and
//!   not waited for). Each waiting round re-sends the step's state every 100 ms to an
//!   autopilot that has not answered (a start-up history sample and a wake-up were each seen lost under
//!   load). Plant time is `k · dt`, which is also the hold policy's clock; wall-clock time only bounds
//!   the waits.
//! * **Real time** ([`PlantSide::run_realtime`]): first a start barrier (the initial states every
//!   period until every autopilot answered once, at most 30 s), then one step per period on absolute
//!   deadlines with the latched commands (zero-order hold), integrating up to 5 missed periods to keep
//!   plant time with the clock; between ticks it latches commands as they arrive and records
//!   sense-to-actuate (latch time − sample time of the state the command came from).
//!
//! After [`PlantSide::new`] nothing here allocates, locks, or does I/O other than through the
//! [`AutopilotPorts`], [`StateSource`] and [`Telemetry`] it is given.

use super::ports::AutopilotPorts;
use super::telemetry::{PlantEvent, Telemetry};
use crate::dynamics::Command;
use crate::source::{Readiness, StateSource};
use ipc_types::clock::{Clock, Pacer};
use ipc_types::latency::MetricId;
use ipc_types::mode::RunMode;
use ipc_types::record::FlightRecord;
use ipc_types::samples::*;
use ipc_types::summary::{DeadAutopilot, DeadHow, EndReason, PlantSummary, SourceChange};
use ipc_types::supervision::{
    min_separation, Applied, CommandHold, HoldPolicy, PeerState, SeqCheck, LOCKSTEP_CMD_TIMEOUT_MS,
};

const MS: u64 = 1_000_000;

/// The waits and limits of the runtime (defaults: the documented times).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timeouts {
    /// Time an autopilot gets to answer its first state (process start, plan reception) (ns).
    pub startup_ns: u64,
    /// Lock-step: wall-clock time one live autopilot gets to answer a step before it is declared dead (ns).
    pub lockstep_cmd_ns: u64,
    /// Lock-step: how often the step's state is sent again to an autopilot that has not answered (ns).
    pub resend_ns: u64,
    /// Lock-step: longest single wait for a command or for the source (ns).
    pub poll_ns: u64,
    /// Real time: the latch loop stops this long before the next deadline (ns).
    pub cmd_wait_margin_ns: u64,
    /// Real time: most missed periods integrated after a late tick. A longer gap is a stall of the
    /// emulator (host), not flight time: plant time slips instead of flying the airframes blind.
    pub max_catch_up_steps: u64,
}

impl Default for Timeouts {
    fn default() -> Self {
        Self {
            startup_ns: 30_000 * MS,
            lockstep_cmd_ns: LOCKSTEP_CMD_TIMEOUT_MS * MS,
            resend_ns: 100 * MS,
            poll_ns: 5 * MS,
            cmd_wait_margin_ns: 30_000,
            max_catch_up_steps: 5,
        }
    }
}

/// What a run is to do.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantSideConfig {
    pub mode: RunMode,
    /// Longest run (steps).
    pub max_steps: u64,
    /// Each airframe's goal (m, NED).
    pub goals_ned_m: Vec<[f64; 3]>,
    /// The plan's final time (s): arrival counts from then on.
    pub tf_s: f64,
    /// Hover after the formation is reached (s).
    pub hover_s: f64,
    /// Distance to the goal at which an airframe counts as arrived (m).
    pub reach_tol_m: f64,
    pub policy: HoldPolicy,
    /// Steps between two flight records of an airframe.
    pub record_every: u64,
    /// Real time: wake the autopilots after each publish (for `--wake event`).
    pub notify: bool,
    pub timeouts: Timeouts,
}

/// The plant side of one run (see the module doc).
pub struct PlantSide<S: StateSource> {
    source: S,
    cfg: PlantSideConfig,
    n: usize,
    dt_ns: u64,
    holds: Vec<CommandHold>,
    applied: Vec<Applied>,
    dead: Vec<bool>,
    seq: Vec<SeqCheck>,
    stale_cmds: u64,
    held_episodes: u64,
    positions: Vec<[f64; 3]>,
    /// (distance, i, j, plant time)
    min_sep: (f64, usize, usize, f64),
    state_seq: u64,
    cmds: Vec<Command>,
    got: Vec<bool>,
    deadline_misses: u64,
    reached_at_s: Option<f64>,
    dead_reports: Vec<DeadAutopilot>,
    source_changes: Vec<SourceChange>,
    source_changes_dropped: u64,
    not_fresh: Vec<u64>,
    last_record_step: Option<u64>,
    records: u64,
    /// Airframes that had not answered when the real-time start barrier timed out.
    started_without: usize,
}

impl<S: StateSource> PlantSide<S> {
    /// A run over `source` (its airframe count is the run's).
    ///
    /// # Panics
    /// If `cfg.goals_ned_m` does not have one goal per airframe (a programming error of the caller).
    pub fn new(source: S, cfg: PlantSideConfig) -> Self {
        let n = source.airframes();
        assert_eq!(cfg.goals_ned_m.len(), n, "one goal per airframe");
        let dt_ns = (source.dt_s() * 1e9).round() as u64;
        Self {
            source,
            n,
            dt_ns,
            holds: vec![CommandHold::default(); n],
            applied: vec![Applied::None; n],
            dead: vec![false; n],
            seq: vec![SeqCheck::default(); n],
            stale_cmds: 0,
            held_episodes: 0,
            positions: vec![[0.0; 3]; n],
            min_sep: (f64::INFINITY, 0, 0, 0.0),
            state_seq: 0,
            cmds: vec![Command::default(); n],
            got: vec![false; n],
            deadline_misses: 0,
            reached_at_s: None,
            dead_reports: Vec::with_capacity(n),
            source_changes: Vec::with_capacity(PlantSummary::MAX_SOURCE_CHANGES),
            source_changes_dropped: 0,
            not_fresh: vec![0; n],
            last_record_step: None,
            records: 0,
            started_without: 0,
            cfg,
        }
    }

    /// The state source.
    pub fn source(&self) -> &S {
        &self.source
    }

    /// True if airframe `i`'s autopilot was declared dead.
    pub fn is_dead(&self, i: usize) -> bool {
        self.dead[i]
    }

    /// Lock-step run: publish step k, wait for every live autopilot's command for k, step.
    pub fn run_lockstep(
        &mut self,
        ports: &mut impl AutopilotPorts,
        clock: &impl Clock,
        tel: &mut impl Telemetry,
        stop: &dyn Fn() -> bool,
    ) -> EndReason {
        if !self.wait_source(clock, stop) {
            return EndReason::Terminated;
        }
        let t = self.cfg.timeouts;
        loop {
            self.publish_states(ports, clock, 0);
            for i in 0..self.n {
                if !self.dead[i] {
                    ports.notify(i);
                }
            }
            let k = self.source.step_index();
            if k.is_multiple_of(HEARTBEAT_EVERY_STEPS) {
                self.send_status(ports, clock, StatusMode::Running);
            }
            // Plant time in ns is the clock of the hold policy in lock-step mode.
            let sim_ns = k * self.dt_ns;
            // An airframe the source had no fresh state for was not published: its autopilot has
            // nothing to answer, so it is not waited for (its command is held, then trimmed).
            for i in 0..self.n {
                self.got[i] = !self.source.state(i).fresh;
            }
            let wait_start = clock.now_ns();
            let mut resend_at = t.resend_ns;
            loop {
                let mut all = true;
                for i in 0..self.n {
                    if self.dead[i] || self.got[i] {
                        continue;
                    }
                    if self.drain_commands(ports, tel, i, sim_ns, Some(k), false) {
                        self.got[i] = true;
                        continue;
                    }
                    if ports.peer(i) == PeerState::Dead {
                        let waited = clock.now_ns().saturating_sub(wait_start);
                        self.mark_dead(tel, i, waited, DeadHow::NodeState);
                        continue;
                    }
                    if clock.now_ns().saturating_sub(wait_start) >= self.cfg.policy.stale_after_ns {
                        ports.poke_peers();
                    }
                    all = false;
                }
                if all {
                    break;
                }
                if stop() {
                    return EndReason::Terminated;
                }
                // An autopilot that never answered is still starting: it gets the start-up time; one
                // that answered before gets the lock-step timeout per step.
                let waited = clock.now_ns().saturating_sub(wait_start);
                let mut timed_out = false;
                for i in 0..self.n {
                    if self.dead[i] || self.got[i] {
                        continue;
                    }
                    let started = self.holds[i].rx_ns().is_some();
                    let limit = if started { t.lockstep_cmd_ns } else { t.startup_ns };
                    if waited >= limit {
                        self.mark_dead(tel, i, waited, DeadHow::LockstepTimeout);
                        timed_out = true;
                        continue;
                    }
                    if !started {
                        ports.update_connections(i);
                    }
                    if waited >= resend_at {
                        self.republish_state(ports, clock, i);
                        ports.notify(i);
                    }
                }
                if waited >= resend_at {
                    resend_at = waited + t.resend_ns;
                }
                if !timed_out {
                    ports.wait_commands_until(clock.now_ns() + t.poll_ns);
                }
            }
            self.select_commands(tel, sim_ns);
            self.source.advance(&self.cmds, 1);
            if !self.wait_source(clock, stop) {
                return EndReason::Terminated;
            }
            if self.after_step(tel, clock) {
                return EndReason::FormationReached;
            }
            if self.source.step_index() >= self.cfg.max_steps {
                return EndReason::Duration;
            }
            if stop() {
                return EndReason::Terminated;
            }
        }
    }

    /// Real-time run: the start barrier, then one step per tick of the pacer `make_pacer` returns
    /// (given the time the barrier ended; the processes start it on the next period boundary but one).
    pub fn run_realtime<P: Pacer>(
        &mut self,
        ports: &mut impl AutopilotPorts,
        clock: &impl Clock,
        tel: &mut impl Telemetry,
        stop: &dyn Fn() -> bool,
        make_pacer: impl FnOnce(u64) -> P,
    ) -> EndReason {
        let t = self.cfg.timeouts;
        if !self.wait_source(clock, stop) {
            return EndReason::Terminated;
        }
        // Start barrier: hold the airframes at their initial states (published every period) until
        // every autopilot has answered once, so none starts on trim because it was still loading.
        // Published once per period: every command wakes the wait, and publishing on each wake-up fed
        // the autopilots that had started many states per period, which starved one still starting.
        let barrier_start = clock.now_ns();
        let mut publish_at = barrier_start;
        loop {
            if clock.now_ns() >= publish_at {
                self.publish_states(ports, clock, 0);
                if self.cfg.notify {
                    for i in 0..self.n {
                        ports.notify(i);
                    }
                }
                publish_at = clock.now_ns() + self.dt_ns;
            }
            ports.wait_commands_until(publish_at);
            let now = clock.now_ns();
            for i in 0..self.n {
                self.drain_commands(ports, tel, i, now, None, false);
            }
            if self.holds.iter().all(|h| h.rx_ns().is_some()) {
                break;
            }
            if stop() {
                return EndReason::Terminated;
            }
            if clock.now_ns().saturating_sub(barrier_start) >= t.startup_ns {
                self.started_without = self.holds.iter().filter(|h| h.rx_ns().is_none()).count();
                break;
            }
        }
        let mut pacer = make_pacer(clock.now_ns());
        loop {
            let tick = pacer.wait();
            let t0 = clock.now_ns();
            tel.metric(MetricId::PlantWakeLateness, tick.lateness_ns, 1);
            if tick.missed > 0 {
                tel.metric(
                    MetricId::DeadlineMiss,
                    tick.lateness_ns,
                    tick.missed.min(u32::MAX as u64) as u32,
                );
            }
            self.deadline_misses += tick.missed;
            for i in 0..self.n {
                self.drain_commands(ports, tel, i, t0, None, true);
                if self.dead[i] {
                    continue;
                }
                if ports.peer(i) == PeerState::Dead {
                    let since = self.holds[i].rx_ns().map(|r| t0.saturating_sub(r)).unwrap_or(0);
                    self.mark_dead(tel, i, since, DeadHow::NodeState);
                } else if matches!(self.holds[i].rx_ns(),
                    Some(rx) if t0.saturating_sub(rx) > self.cfg.policy.stale_after_ns)
                {
                    ports.poke_peers();
                }
            }
            self.select_commands(tel, t0);
            let periods = 1 + tick.missed.min(t.max_catch_up_steps) as u32;
            self.source.advance(&self.cmds, periods);
            // A free-running source has its newest states now; the emulator is always ready.
            let _ = self.source.poll(0);
            let done = self.after_step(tel, clock);
            self.publish_states(ports, clock, 0);
            if self.cfg.notify {
                for i in 0..self.n {
                    ports.notify(i);
                }
            }
            let k = self.source.step_index();
            if k / HEARTBEAT_EVERY_STEPS != k.saturating_sub(u64::from(periods)) / HEARTBEAT_EVERY_STEPS {
                self.send_status(ports, clock, StatusMode::Running);
            }
            tel.metric(MetricId::PlantStep, clock.now_ns().saturating_sub(t0), 1);
            // Until shortly before the next deadline, latch commands as they arrive, as an actuator
            // would; they act from the next tick on (zero-order hold).
            loop {
                let now = clock.now_ns();
                for i in 0..self.n {
                    self.drain_commands(ports, tel, i, now, None, true);
                }
                let until = pacer.next_deadline_ns().saturating_sub(t.cmd_wait_margin_ns);
                if clock.now_ns() >= until {
                    break;
                }
                ports.wait_commands_until(until);
            }
            if done {
                return EndReason::FormationReached;
            }
            if self.source.step_index() >= self.cfg.max_steps {
                return EndReason::Duration;
            }
            if stop() {
                return EndReason::Terminated;
            }
        }
    }

    /// Ends the run on the autopilots' side: the last states with `STATE_FLAG_END` (woken as usual),
    /// and a `Stopping` heartbeat. Every airframe gets its end, also one whose source has no fresh
    /// state (a silent link): its last known state, flagged, so its autopilot stops now rather than
    /// when it finds the plant gone.
    pub fn finish(&mut self, ports: &mut impl AutopilotPorts, clock: &impl Clock) {
        let t_sample_ns = clock.now_ns();
        for i in 0..self.n {
            let s = self.state_sample(clock, i, t_sample_ns, self.state_seq, STATE_FLAG_END);
            ports.publish_state(i, &s);
        }
        self.state_seq += 1;
        for i in 0..self.n {
            ports.notify(i);
        }
        self.send_status(ports, clock, StatusMode::Stopping);
    }

    /// The summary of the run so far; `meta` gives what the runtime does not know.
    pub fn summary(&self, end: EndReason, meta: RunMeta) -> PlantSummary {
        let finals: Vec<_> = (0..self.n).map(|i| self.source.state(i)).collect();
        PlantSummary {
            mode: self.cfg.mode,
            rt: meta.rt,
            prefix: meta.prefix,
            airframes: self.n,
            rate_hz: (1e9 / self.dt_ns as f64).round() as u32,
            planned_tf_s: self.cfg.tf_s,
            end_reason: end,
            steps: self.source.step_index(),
            plant_time_s: finals.first().map(|s| s.t_s).unwrap_or(0.0),
            wall_time_s: meta.wall_time_s,
            formation_reached_at_s: self.reached_at_s,
            final_pos_err_m: (0..self.n).map(|i| self.goal_distance_m(i)).collect(),
            final_p_ned_m: finals
                .iter()
                .map(|s| [s.state.p_ned.x, s.state.p_ned.y, s.state.p_ned.z])
                .collect(),
            final_state_bits: finals
                .iter()
                .map(|s| {
                    let x = &s.state;
                    [x.p_ned, x.v_ned, x.theta_rad, x.omega_rad_s]
                        .iter()
                        .flat_map(|v| v.iter().map(|c| format!("{:016x}", c.to_bits())))
                        .collect::<String>()
                })
                .collect(),
            min_separation_m: self.min_sep.0.is_finite().then_some(self.min_sep.0),
            min_separation_pair: self.min_sep.0.is_finite().then_some([self.min_sep.1, self.min_sep.2]),
            min_separation_t_s: self.min_sep.0.is_finite().then_some(self.min_sep.3),
            deadline_misses: self.deadline_misses,
            stale_commands_ignored: self.stale_cmds,
            held_command_episodes: self.held_episodes,
            cmd_seq_missing: self.seq.iter().map(|s| s.missing).collect(),
            cmd_seq_out_of_order: self.seq.iter().map(|s| s.out_of_order).collect(),
            cmds_received: self.seq.iter().map(|s| s.received).collect(),
            states_not_fresh: self.not_fresh.clone(),
            dead_autopilots: self.dead_reports.clone(),
            source_changes: self.source_changes.clone(),
            source_changes_dropped: self.source_changes_dropped,
            flight_log_rows: meta.flight_log_rows,
            flight_log_dropped: meta.flight_log_dropped,
            latency_log: meta.latency_log,
            latency_records_dropped: meta.latency_records_dropped,
            output_failures: Vec::new(),
            hold_policy_ms: [
                self.cfg.policy.stale_after_ns as f64 * 1e-6,
                self.cfg.policy.hold_max_ns as f64 * 1e-6,
            ],
        }
    }

    /// Autopilots that had not answered when the real-time start barrier gave up (0 normally).
    pub fn started_without(&self) -> usize {
        self.started_without
    }

    /// Flight records handed to the telemetry.
    pub fn records(&self) -> u64 {
        self.records
    }

    /// Waits for the source's states of the current step; false on a termination request.
    fn wait_source(&mut self, _clock: &impl Clock, stop: &dyn Fn() -> bool) -> bool {
        loop {
            if self.source.poll(self.cfg.timeouts.poll_ns) == Readiness::Ready {
                return true;
            }
            if stop() {
                return false;
            }
        }
    }

    /// Publishes every airframe's fresh state (one sample each, the same `seq` for all).
    fn publish_states(&mut self, ports: &mut impl AutopilotPorts, clock: &impl Clock, extra_flags: u32) {
        let t_sample_ns = clock.now_ns();
        for i in 0..self.n {
            if !self.source.state(i).fresh {
                self.not_fresh[i] += 1;
                continue;
            }
            let s = self.state_sample(clock, i, t_sample_ns, self.state_seq, extra_flags);
            ports.publish_state(i, &s);
        }
        self.state_seq += 1;
    }

    /// Lock-step: sends airframe `i` the current step's state again with the same `seq` (the autopilot
    /// skips a repeat), for an autopilot that may have missed it.
    fn republish_state(&mut self, ports: &mut impl AutopilotPorts, clock: &impl Clock, i: usize) {
        let seq = self.state_seq.saturating_sub(1);
        let s = self.state_sample(clock, i, clock.now_ns(), seq, 0);
        ports.publish_state(i, &s);
    }

    fn state_sample(
        &self,
        clock: &impl Clock,
        i: usize,
        t_sample_ns: u64,
        seq: u64,
        extra_flags: u32,
    ) -> AirframeStateSample {
        let src = self.source.state(i);
        let s = &src.state;
        let flags = extra_flags | self.state_flags(i);
        let h = &self.holds[i];
        let (cmd_seq, cmd_t, cmd_rx) = match self.applied[i] {
            Applied::Fresh | Applied::Held => (h.seq(), h.state_t_sample_ns(), h.rx_ns().unwrap_or(0)),
            _ => (u64::MAX, 0, 0),
        };
        AirframeStateSample {
            seq,
            step_index: self.source.step_index(),
            t_sample_ns,
            t_publish_ns: clock.now_ns(),
            sim_time_s: src.t_s,
            airframe: i as u32,
            flags,
            p_ned_m: [s.p_ned.x, s.p_ned.y, s.p_ned.z],
            v_ned_m_s: [s.v_ned.x, s.v_ned.y, s.v_ned.z],
            theta_rad: [s.theta_rad.x, s.theta_rad.y, s.theta_rad.z],
            omega_rad_s: [s.omega_rad_s.x, s.omega_rad_s.y, s.omega_rad_s.z],
            cmd_applied_rad: src.applied.as_array(),
            cmd_seq,
            cmd_state_t_sample_ns: cmd_t,
            cmd_applied_t_ns: cmd_rx,
        }
    }

    /// Takes every command autopilot `i` sent since the last call; the newest is latched at `now_ns`.
    /// Returns true if one was for `want_step` (lock-step). With `timed` (real time) it records
    /// sense-to-actuate for each: latch time − sample time of the state it was computed from.
    fn drain_commands(
        &mut self,
        ports: &mut impl AutopilotPorts,
        tel: &mut impl Telemetry,
        i: usize,
        now_ns: u64,
        want_step: Option<u64>,
        timed: bool,
    ) -> bool {
        let mut got = false;
        while let Some(c) = ports.receive_command(i) {
            self.seq[i].observe(c.seq);
            if timed {
                tel.metric(MetricId::SenseToActuate, now_ns.saturating_sub(c.state_t_sample_ns), 1);
            }
            if let Some(k) = want_step {
                if c.step_index != k {
                    self.stale_cmds += 1;
                    continue;
                }
                got = true;
            }
            self.holds[i].latch(c.u_rad, c.seq, c.state_t_sample_ns, now_ns);
        }
        got
    }

    /// Chooses each airframe's command under the hold policy at `now_ns`, reporting changes.
    fn select_commands(&mut self, tel: &mut impl Telemetry, now_ns: u64) {
        let t_s = self.source.state(0).t_s;
        for i in 0..self.n {
            let (u, how, _) = self.holds[i].select(now_ns, &self.cfg.policy);
            if how == Applied::Held && self.applied[i] == Applied::Fresh {
                self.held_episodes += 1;
            }
            if how != self.applied[i] && !(self.applied[i] == Applied::None && how == Applied::Fresh) {
                let change = SourceChange {
                    airframe: i,
                    t_s,
                    from: self.applied[i],
                    to: how,
                    cmd_age_ms: self.holds[i]
                        .rx_ns()
                        .map(|rx| now_ns.saturating_sub(rx) as f64 * 1e-6)
                        .unwrap_or(f64::NAN),
                };
                if self.source_changes.len() < PlantSummary::MAX_SOURCE_CHANGES {
                    self.source_changes.push(change);
                } else {
                    self.source_changes_dropped += 1;
                }
                tel.event(&PlantEvent::Source(change));
            }
            self.applied[i] = how;
            self.cmds[i] = Command::from_array(u);
        }
    }

    /// After a step: separation, arrival, flight records. True when the run should end (formation
    /// reached and hovered).
    fn after_step(&mut self, tel: &mut impl Telemetry, clock: &impl Clock) -> bool {
        let k = self.source.step_index();
        let t_s = self.source.state(0).t_s;
        for i in 0..self.n {
            let p = self.source.state(i).state.p_ned;
            self.positions[i] = [p.x, p.y, p.z];
        }
        let (d, i, j) = min_separation(&self.positions);
        if d < self.min_sep.0 {
            self.min_sep = (d, i, j, t_s);
        }
        // Every `record_every`-th step (lock-step: the multiples; real time, where a tick may
        // integrate several periods: the first step past each multiple).
        let every = self.cfg.record_every.max(1);
        let due = match self.last_record_step {
            None => k.is_multiple_of(every) || self.cfg.mode == RunMode::Realtime,
            Some(last) => k / every != last / every,
        };
        if due {
            self.last_record_step = Some(k);
            let now = clock.now_ns();
            for a in 0..self.n {
                let r = self.flight_record(a, now);
                tel.record(&r);
                self.records += 1;
            }
        }
        // The formation counts as reached once every airframe with a live autopilot is within the
        // tolerance of its goal after t_f; the run ends once it has *stayed* there for the hover time.
        if t_s >= self.cfg.tf_s {
            let all = (0..self.n).all(|a| self.dead[a] || self.goal_distance_m(a) <= self.cfg.reach_tol_m);
            if !all {
                self.reached_at_s = None;
            } else if self.reached_at_s.is_none() {
                self.reached_at_s = Some(t_s);
            }
        }
        matches!(self.reached_at_s, Some(t) if t_s >= t + self.cfg.hover_s)
    }

    /// The `STATE_FLAG_*` bits that say how airframe `i` is commanded.
    fn state_flags(&self, i: usize) -> u32 {
        let mut flags = match self.applied[i] {
            Applied::Held => STATE_FLAG_CMD_HELD,
            Applied::Trim => STATE_FLAG_CMD_TRIM,
            _ => 0,
        };
        if self.dead[i] {
            flags |= STATE_FLAG_AUTOPILOT_DEAD;
        }
        flags
    }

    /// Airframe `i`'s distance to its goal (m).
    fn goal_distance_m(&self, i: usize) -> f64 {
        (self.source.state(i).state.p_ned - nalgebra::Vector3::from(self.cfg.goals_ned_m[i])).norm()
    }

    fn flight_record(&self, i: usize, now_ns: u64) -> FlightRecord {
        let src = self.source.state(i);
        let s = &src.state;
        let flags = self.state_flags(i);
        FlightRecord {
            t_s: src.t_s,
            t_mono_ns: now_ns,
            airframe: i as u32,
            state_flags: flags,
            step_index: self.source.step_index(),
            state_seq: self.state_seq,
            cmd_seq: match self.applied[i] {
                Applied::Fresh | Applied::Held => self.holds[i].seq(),
                _ => u64::MAX,
            },
            p_ned_m: [s.p_ned.x, s.p_ned.y, s.p_ned.z],
            v_ned_m_s: [s.v_ned.x, s.v_ned.y, s.v_ned.z],
            theta_rad: [s.theta_rad.x, s.theta_rad.y, s.theta_rad.z],
            omega_rad_s: [s.omega_rad_s.x, s.omega_rad_s.y, s.omega_rad_s.z],
            u_applied_rad: src.applied.as_array(),
            ..FlightRecord::default()
        }
    }

    /// `waited_ns`: how long the plant had been missing this autopilot's command when it declared it
    /// dead (lock-step: since the step's states were published; real time: since its last command).
    fn mark_dead(&mut self, tel: &mut impl Telemetry, i: usize, waited_ns: u64, how: DeadHow) {
        if self.dead[i] {
            return;
        }
        self.dead[i] = true;
        let d = DeadAutopilot {
            airframe: i,
            t_s: self.source.state(i).t_s,
            step: self.source.step_index(),
            detected_after_ms: waited_ns as f64 * 1e-6,
            how,
        };
        self.dead_reports.push(d);
        tel.event(&PlantEvent::Dead(d));
    }

    fn send_status(&self, ports: &mut impl AutopilotPorts, clock: &impl Clock, mode: StatusMode) {
        let mut mask = 0u64;
        for (i, d) in self.dead.iter().enumerate().take(64) {
            if *d {
                mask |= 1 << i;
            }
        }
        let step = self.source.step_index();
        ports.publish_status(&StatusSample {
            seq: StatusSample::heartbeat_seq(step, mode),
            t_publish_ns: clock.now_ns(),
            step_index: step,
            deadline_misses: self.deadline_misses,
            dead_mask: mask,
            source: StatusSource::Plant as u32,
            airframe: u32::MAX,
            mode: mode as u32,
            count: (0..self.n)
                .filter(|&a| self.goal_distance_m(a) <= self.cfg.reach_tol_m)
                .count() as u32,
            sim_time_s: self.source.state(0).t_s,
            metric_m: self.min_sep.0,
        });
    }
}

/// What the summary needs that the runtime does not know.
#[derive(Debug, Clone, Default)]
pub struct RunMeta {
    pub rt: String,
    pub prefix: String,
    pub wall_time_s: f64,
    pub flight_log_rows: u64,
    pub flight_log_dropped: u64,
    pub latency_log: Option<std::path::PathBuf>,
    pub latency_records_dropped: Option<u64>,
}
