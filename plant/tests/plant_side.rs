//! The plant runtime's policies, driven deterministically: a stand-in state source, scripted autopilots
//! and a simulated clock, without processes, iceoryx2 or waiting (issue 15). Each test pins one policy:
//! the lock-step barrier and its re-sends, hold-then-trim, dead and hung autopilots, the end
//! conditions, catch-up after a stall, a slow source, an airframe without fresh states.

use ipc_types::clock::{Clock, ManualClock, Pacer, Tick};
use ipc_types::latency::MetricId;
use ipc_types::mode::RunMode;
use ipc_types::record::FlightRecord;
use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample, STATE_FLAG_END};
use ipc_types::summary::{DeadHow, EndReason};
use ipc_types::supervision::{Applied, HoldPolicy, PeerState};
use nalgebra::Vector3;
use plant::runtime::{AutopilotPorts, PlantEvent, PlantSide, PlantSideConfig, Telemetry, Timeouts};
use plant::{Command, Readiness, SourceState, State, StateSource};
use std::cell::Cell;
use std::collections::VecDeque;

const MS: u64 = 1_000_000;
const DT_NS: u64 = MS;

/// A stand-in source: airframe i moves along x at the speed its command's first channel says
/// (`x += u0 · dt`), so a proportional autopilot brings it to its goal. It keeps every command it was
/// given, and can make `poll` wait a number of times per step (a slow simulator) or report an airframe
/// without fresh states.
struct LineSource {
    x: Vec<f64>,
    applied: Vec<Command>,
    step: u64,
    /// (step index when applied, commands, periods)
    history: Vec<(u64, Vec<Command>, u32)>,
    waits_per_step: u32,
    waits_left: u32,
    polls_waiting: u32,
    stale_airframe: Option<usize>,
    /// The steps at which `stale_airframe` has no fresh state (all if none).
    stale_steps: Option<std::ops::Range<u64>>,
}

impl LineSource {
    fn new(n: usize) -> Self {
        Self {
            x: vec![0.0; n],
            applied: vec![Command::default(); n],
            step: 0,
            history: Vec::new(),
            waits_per_step: 0,
            waits_left: 0,
            polls_waiting: 0,
            stale_airframe: None,
            stale_steps: None,
        }
    }
}

impl StateSource for LineSource {
    fn airframes(&self) -> usize {
        self.x.len()
    }
    fn dt_s(&self) -> f64 {
        DT_NS as f64 * 1e-9
    }
    fn step_index(&self) -> u64 {
        self.step
    }
    fn state(&self, i: usize) -> SourceState {
        SourceState {
            state: State::at_rest(Vector3::new(self.x[i], 10.0 * i as f64, 0.0)),
            applied: self.applied[i],
            t_s: self.step as f64 * self.dt_s(),
            fresh: self.stale_airframe != Some(i) || self.stale_steps.as_ref().is_some_and(|r| !r.contains(&self.step)),
        }
    }
    fn advance(&mut self, commands: &[Command], periods: u32) {
        self.history.push((self.step, commands.to_vec(), periods));
        for _ in 0..periods {
            for (x, u) in self.x.iter_mut().zip(commands) {
                *x += u.col_rad * (DT_NS as f64 * 1e-9);
            }
            self.step += 1;
        }
        self.applied = commands.to_vec();
        self.waits_left = self.waits_per_step;
    }
    fn poll(&mut self, _wait_ns: u64) -> Readiness {
        if self.waits_left > 0 {
            self.waits_left -= 1;
            self.polls_waiting += 1;
            Readiness::Waiting { missing: 1 }
        } else {
            Readiness::Ready
        }
    }
}

/// How a scripted autopilot behaves.
#[derive(Clone, Copy, Debug)]
struct Script {
    /// Time from a state's publish to its command (ns).
    answer_ns: u64,
    /// From this time on it sends nothing (ns).
    silent_from_ns: u64,
    /// Its node is dead from this time on (ns); `u64::MAX`: a hung process whose node lives.
    dead_from_ns: u64,
    /// Its subscriber connects at this time: samples published earlier are lost, until the plant
    /// publishes again or updates its connections (ns).
    connects_at_ns: u64,
}

impl Default for Script {
    fn default() -> Self {
        Self {
            answer_ns: 100_000,
            silent_from_ns: u64::MAX,
            dead_from_ns: u64::MAX,
            connects_at_ns: 0,
        }
    }
}

/// One scripted autopilot: a proportional controller on the published x towards 1 m.
struct Ap {
    script: Script,
    /// The newest state it received and when it is to answer it.
    pending: Option<(AirframeStateSample, u64)>,
    last_answered_seq: Option<u64>,
    /// The newest sample published while it was not connected (the history sample).
    history: Option<AirframeStateSample>,
    cmd_seq: u64,
    received: u32,
}

/// Fake ports: the scripted autopilots answer on the simulated clock.
struct Harness {
    clock: ManualClock,
    aps: Vec<Ap>,
    cmds: Vec<VecDeque<ActuatorCommandSample>>,
    statuses: Vec<StatusSample>,
    ends: Vec<bool>,
}

const GOAL_X: f64 = 1.0;
const GAIN: f64 = 20.0;

impl Harness {
    fn new(clock: &ManualClock, scripts: &[Script]) -> Self {
        Self {
            clock: clock.clone(),
            aps: scripts
                .iter()
                .map(|s| Ap {
                    script: *s,
                    pending: None,
                    last_answered_seq: None,
                    history: None,
                    cmd_seq: 0,
                    received: 0,
                })
                .collect(),
            cmds: scripts.iter().map(|_| VecDeque::new()).collect(),
            statuses: Vec::new(),
            ends: vec![false; scripts.len()],
        }
    }

    /// Answers every state whose answer is due by `now`.
    fn run_autopilots(&mut self, now: u64) {
        for (i, ap) in self.aps.iter_mut().enumerate() {
            if let Some((s, due)) = ap.pending {
                if due <= now && now < ap.script.silent_from_ns {
                    self.cmds[i].push_back(ActuatorCommandSample {
                        seq: ap.cmd_seq,
                        step_index: s.step_index,
                        t_publish_ns: due,
                        state_seq: s.seq,
                        state_t_sample_ns: s.t_sample_ns,
                        airframe: i as u32,
                        flags: 0,
                        u_rad: [GAIN * (GOAL_X - s.p_ned_m[0]), 0.0, 0.0, 0.0],
                    });
                    ap.cmd_seq += 1;
                    ap.last_answered_seq = Some(s.seq);
                    ap.pending = None;
                }
            }
        }
    }

    /// The earliest pending answer after `now`.
    fn next_answer(&self, now: u64) -> Option<u64> {
        self.aps
            .iter()
            .filter_map(|a| {
                a.pending
                    .map(|(_, t)| t)
                    .filter(|t| *t > now && *t < a.script.silent_from_ns)
            })
            .min()
    }

    fn deliver(&mut self, i: usize, s: AirframeStateSample) {
        let now = self.clock.now_ns();
        let ap = &mut self.aps[i];
        if s.flags & STATE_FLAG_END != 0 {
            self.ends[i] = true;
        }
        // A repeat of a state already answered is skipped, as the real autopilot does.
        if ap.last_answered_seq == Some(s.seq) {
            return;
        }
        ap.received += 1;
        ap.pending = Some((s, now + ap.script.answer_ns));
    }
}

impl AutopilotPorts for Harness {
    fn publish_state(&mut self, i: usize, s: &AirframeStateSample) {
        if self.clock.now_ns() < self.aps[i].script.connects_at_ns {
            self.aps[i].history = Some(*s);
            return;
        }
        self.deliver(i, *s);
    }
    fn notify(&mut self, _i: usize) {}
    fn receive_command(&mut self, i: usize) -> Option<ActuatorCommandSample> {
        let now = self.clock.now_ns();
        self.run_autopilots(now);
        self.cmds[i].pop_front()
    }
    fn update_connections(&mut self, i: usize) {
        if self.clock.now_ns() >= self.aps[i].script.connects_at_ns {
            if let Some(s) = self.aps[i].history.take() {
                self.deliver(i, s);
            }
        }
    }
    fn wait_commands_until(&mut self, until_ns: u64) {
        let now = self.clock.now_ns();
        let t = self.next_answer(now).map_or(until_ns, |a| a.min(until_ns));
        self.clock.advance_to(t.max(now));
        let now = self.clock.now_ns();
        self.run_autopilots(now);
    }
    fn peer(&self, i: usize) -> PeerState {
        let s = &self.aps[i].script;
        if self.clock.now_ns() >= s.dead_from_ns {
            PeerState::Dead
        } else {
            PeerState::Alive
        }
    }
    fn poke_peers(&self) {}
    fn publish_status(&mut self, s: &StatusSample) {
        self.statuses.push(*s);
    }
}

#[derive(Default)]
struct Kept {
    records: Vec<FlightRecord>,
    events: Vec<PlantEvent>,
    metrics: Vec<(MetricId, u64, u32)>,
}

impl Telemetry for Kept {
    fn record(&mut self, r: &FlightRecord) {
        self.records.push(*r);
    }
    fn event(&mut self, e: &PlantEvent) {
        self.events.push(*e);
    }
    fn metric(&mut self, m: MetricId, v: u64, c: u32) {
        self.metrics.push((m, v, c));
    }
}

/// A scripted pacer on the simulated clock: deadlines every period, with chosen ticks late.
struct ScriptPacer {
    clock: ManualClock,
    next_ns: u64,
    index: u64,
    /// (tick index, how late it wakes) (ns)
    late: Vec<(u64, u64)>,
}

impl Pacer for ScriptPacer {
    fn wait(&mut self) -> Tick {
        let late = self.late.iter().find(|(k, _)| *k == self.index).map_or(0, |(_, l)| *l);
        let woke = self.next_ns + late;
        self.clock.advance_to(woke);
        let missed = late / DT_NS;
        let deadline = self.next_ns + missed * DT_NS;
        let t = Tick {
            index: self.index + missed,
            deadline_ns: deadline,
            woke_ns: woke,
            lateness_ns: woke - deadline,
            missed,
        };
        self.index += 1 + missed;
        self.next_ns = deadline + DT_NS;
        t
    }
    fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }
}

fn config(n: usize, mode: RunMode, max_steps: u64) -> PlantSideConfig {
    PlantSideConfig {
        mode,
        max_steps,
        goals_ned_m: (0..n).map(|i| [GOAL_X, 10.0 * i as f64, 0.0]).collect(),
        tf_s: 0.05,
        hover_s: 0.02,
        reach_tol_m: 1e-3,
        policy: HoldPolicy::default(),
        record_every: 20,
        notify: false,
        timeouts: Timeouts::default(),
    }
}

fn never() -> bool {
    false
}

fn source_changes(k: &Kept, airframe: usize) -> Vec<(Applied, Applied, f64, f64)> {
    k.events
        .iter()
        .filter_map(|e| match e {
            PlantEvent::Source(c) if c.airframe == airframe => Some((c.from, c.to, c.t_s, c.cmd_age_ms)),
            _ => None,
        })
        .collect()
}

/// Lock-step: no step is taken before every live autopilot answered that step, and each step flies
/// the commands computed from that step's state, however late they come.
#[test]
fn lockstep_steps_only_on_every_answer_of_the_step() {
    let clock = ManualClock::default();
    let slow = Script {
        answer_ns: 3 * MS,
        ..Script::default()
    };
    let mut h = Harness::new(&clock, &[Script::default(), slow, Script::default()]);
    let mut side = PlantSide::new(LineSource::new(3), config(3, RunMode::Lockstep, 400));
    let mut k = Kept::default();
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::FormationReached);
    let src = side.source();
    // Every step applied commands computed from exactly that step's positions.
    let mut x = [0.0f64; 3];
    for (step, cmds, periods) in &src.history {
        assert_eq!(*periods, 1);
        for i in 0..3 {
            assert_eq!(cmds[i].col_rad, GAIN * (GOAL_X - x[i]), "step {step} airframe {i}");
            x[i] += cmds[i].col_rad * (DT_NS as f64 * 1e-9);
        }
    }
    // The slow autopilot set the pace: 3 ms of wall clock per step.
    assert!(clock.now_ns() >= src.history.len() as u64 * 3 * MS);
    let s = side.summary(end, Default::default());
    assert_eq!(s.cmds_received, vec![s.steps; 3], "one command per step and airframe");
    assert_eq!(s.cmd_seq_missing, vec![0; 3]);
    assert!(s.dead_autopilots.is_empty() && s.source_changes.is_empty(), "{s:?}");
    assert!(s.final_pos_err_m.iter().all(|e| *e <= 1e-3));
    // Flight records every 20 steps, per airframe; heartbeats every 100 steps and a last one.
    assert_eq!(k.records.len() as u64, 3 * (s.steps / 20));
    side.finish(&mut h, &clock);
    assert!(h.ends.iter().all(|e| *e), "every autopilot got the end flag");
    // States were published at steps 0..steps-1: a heartbeat at each multiple of 100, and `Stopping`.
    assert_eq!(h.statuses.len() as u64, (s.steps - 1) / 100 + 1 + 1);
}

/// Lock-step: an autopilot whose subscriber connects only 250 ms after the first state was published
/// gets it again (history on reconnect, re-sends every 100 ms) and the run goes on without it being
/// declared dead.
#[test]
fn lockstep_resends_to_an_autopilot_still_starting() {
    let clock = ManualClock::default();
    let late = Script {
        connects_at_ns: 250 * MS,
        ..Script::default()
    };
    let mut h = Harness::new(&clock, &[Script::default(), late]);
    let mut side = PlantSide::new(LineSource::new(2), config(2, RunMode::Lockstep, 600));
    let mut k = Kept::default();
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::FormationReached);
    let s = side.summary(end, Default::default());
    assert!(s.dead_autopilots.is_empty(), "{:?}", s.dead_autopilots);
    assert_eq!(s.cmds_received[1], s.steps);
    // The first step waited for it: between 250 ms and the first re-send after it (300 ms).
    assert!(
        clock.now_ns() >= 250 * MS && clock.now_ns() < 400 * MS,
        "{}",
        clock.now_ns()
    );
}

/// Lock-step: a dead autopilot (node dead) is declared dead by node state, the others fly on, and
/// its airframe gets its last command for 100 ms of plant time, then trim.
#[test]
fn lockstep_flies_on_after_a_dead_autopilot_held_then_trim() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    let mut side = PlantSide::new(LineSource::new(2), config(2, RunMode::Lockstep, 600));
    let mut k = Kept::default();
    // Kill autopilot 1 after about 30 steps (0.1 ms of wall clock each here): silent, its node dead.
    h.aps[1].script.silent_from_ns = 3 * MS;
    h.aps[1].script.dead_from_ns = 3 * MS + 500_000;
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::FormationReached, "the live airframe reached its goal");
    let s = side.summary(end, Default::default());
    assert_eq!(s.dead_autopilots.len(), 1);
    assert_eq!(s.dead_autopilots[0].airframe, 1);
    assert_eq!(s.dead_autopilots[0].how, DeadHow::NodeState);
    let ch = source_changes(&k, 1);
    assert_eq!(ch.len(), 2, "{ch:?}");
    let (held, trim) = (ch[0], ch[1]);
    assert_eq!((held.0, held.1), (Applied::Fresh, Applied::Held));
    assert_eq!((trim.0, trim.1), (Applied::Held, Applied::Trim));
    // Held from the first step more than 5 ms of plant time after the last command, trim from the first
    // step more than 100 ms after it (plant time in lock-step, 1 ms steps).
    assert!(held.3 > 5.0 && held.3 <= 6.0, "{held:?}");
    assert!(trim.3 > 100.0 && trim.3 <= 101.0, "{trim:?}");
    // The source got the last command while held and zero after.
    let last_cmd = side
        .source()
        .history
        .iter()
        .rev()
        .find(|(_, c, _)| c[1].col_rad != 0.0)
        .unwrap();
    let held_steps: Vec<_> = side
        .source()
        .history
        .iter()
        .filter(|(_, c, _)| c[1] == last_cmd.1[1])
        .collect();
    assert!(
        held_steps.len() >= 100,
        "held for about 100 steps: {}",
        held_steps.len()
    );
    assert!(
        side.source().history.last().unwrap().1[1] == Command::default(),
        "trim at the end"
    );
}

/// Lock-step: an autopilot that hangs with its node alive is declared dead after the lock-step
/// timeout (2 s of wall clock), not before.
#[test]
fn lockstep_declares_a_hung_autopilot_dead_after_the_timeout() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    h.aps[1].script.silent_from_ns = 2 * MS;
    let mut side = PlantSide::new(LineSource::new(2), config(2, RunMode::Lockstep, 600));
    let mut k = Kept::default();
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::FormationReached);
    let s = side.summary(end, Default::default());
    assert_eq!(s.dead_autopilots.len(), 1);
    let d = s.dead_autopilots[0];
    assert_eq!(d.how, DeadHow::LockstepTimeout);
    assert!(d.detected_after_ms >= 2000.0 && d.detected_after_ms < 2010.0, "{d:?}");
}

/// The run ends at the longest duration when the formation cannot be reached, and at once on a
/// termination request.
#[test]
fn a_run_ends_at_its_duration_or_on_request() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default()]);
    let mut cfg = config(1, RunMode::Lockstep, 30);
    cfg.reach_tol_m = 1e-12;
    let mut side = PlantSide::new(LineSource::new(1), cfg);
    let mut k = Kept::default();
    assert_eq!(side.run_lockstep(&mut h, &clock, &mut k, &never), EndReason::Duration);
    assert_eq!(side.source().step_index(), 30);
    let stop = Cell::new(0u32);
    let after_10 = || {
        stop.set(stop.get() + 1);
        stop.get() > 10
    };
    let mut side = PlantSide::new(LineSource::new(1), config(1, RunMode::Lockstep, 1000));
    let mut h = Harness::new(&clock, &[Script::default()]);
    assert_eq!(
        side.run_lockstep(&mut h, &clock, &mut k, &after_10),
        EndReason::Terminated
    );
    assert!(side.source().step_index() <= 11);
}

/// Real time: a dead autopilot's command is held (from the first tick more than 5 ms after it
/// arrived) and replaced by trim (from the first tick more than 100 ms after it); the live one flies
/// on; sense-to-actuate is measured for every command.
#[test]
fn realtime_holds_then_trims_a_dead_autopilots_command() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    h.aps[1].script.silent_from_ns = 20 * MS;
    h.aps[1].script.dead_from_ns = 60 * MS;
    let mut cfg = config(2, RunMode::Realtime, 400);
    cfg.tf_s = 1.0;
    let mut side = PlantSide::new(LineSource::new(2), cfg);
    let mut k = Kept::default();
    let c2 = clock.clone();
    let end = side.run_realtime(&mut h, &clock, &mut k, &never, |now| ScriptPacer {
        clock: c2,
        next_ns: (now / DT_NS + 2) * DT_NS,
        index: 0,
        late: vec![],
    });
    assert_eq!(end, EndReason::Duration);
    let s = side.summary(end, Default::default());
    let ch = source_changes(&k, 1);
    assert_eq!(ch.len(), 2, "{ch:?}");
    assert_eq!((ch[0].0, ch[0].1), (Applied::Fresh, Applied::Held));
    assert!(ch[0].3 > 5.0 && ch[0].3 <= 6.0, "held at {:?}", ch[0]);
    assert_eq!((ch[1].0, ch[1].1), (Applied::Held, Applied::Trim));
    assert!(ch[1].3 > 100.0 && ch[1].3 <= 101.0, "trim at {:?}", ch[1]);
    assert_eq!(s.dead_autopilots.len(), 1);
    assert_eq!(s.dead_autopilots[0].how, DeadHow::NodeState);
    assert!(source_changes(&k, 0).is_empty(), "the live airframe stays fresh");
    // Every command but the two of the start barrier (one round) is timed.
    let s2a = k.metrics.iter().filter(|m| m.0 == MetricId::SenseToActuate).count() as u64;
    assert_eq!(s2a + 2, s.cmds_received.iter().sum::<u64>());
    assert!(k
        .metrics
        .iter()
        .filter(|m| m.0 == MetricId::SenseToActuate)
        .all(|m| m.1 >= 100_000 && m.1 < DT_NS));
}

/// Real time: the start barrier publishes the initial states once per period, however often the
/// autopilots that started answer (one that starts 50 ms late gets about 50 of them, not one per
/// answer of the others).
#[test]
fn realtime_start_barrier_publishes_once_per_period() {
    let clock = ManualClock::default();
    let late = Script {
        connects_at_ns: 50 * MS,
        ..Script::default()
    };
    let mut h = Harness::new(&clock, &[Script::default(), late]);
    let mut cfg = config(2, RunMode::Realtime, 10);
    cfg.tf_s = 1.0;
    let mut side = PlantSide::new(LineSource::new(2), cfg);
    let mut k = Kept::default();
    let c2 = clock.clone();
    let end = side.run_realtime(&mut h, &clock, &mut k, &never, |now| ScriptPacer {
        clock: c2,
        next_ns: (now / DT_NS + 2) * DT_NS,
        index: 0,
        late: vec![],
    });
    assert_eq!(end, EndReason::Duration);
    assert_eq!(side.started_without(), 0, "the late autopilot answered");
    // The early autopilot answers each state in 0.1 ms: about 51 barrier periods, 10 ticks, the end.
    let received = h.aps[0].received;
    assert!(
        (55..=65).contains(&received),
        "{received} states in the barrier and 10 ticks"
    );
}

/// Real time: after a late tick the emulator integrates the missed periods, at most 5, and the
/// misses are counted.
#[test]
fn realtime_catches_up_at_most_five_periods_after_a_stall() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default()]);
    let mut cfg = config(1, RunMode::Realtime, 200);
    cfg.tf_s = 10.0;
    let mut side = PlantSide::new(LineSource::new(1), cfg);
    let mut k = Kept::default();
    let c2 = clock.clone();
    let end = side.run_realtime(&mut h, &clock, &mut k, &never, |now| ScriptPacer {
        clock: c2,
        next_ns: (now / DT_NS + 2) * DT_NS,
        index: 0,
        late: vec![(10, 3 * DT_NS + 200_000), (40, 50 * DT_NS)],
    });
    assert_eq!(end, EndReason::Duration);
    let periods: Vec<u32> = side.source().history.iter().map(|h| h.2).collect();
    assert_eq!(periods.iter().filter(|p| **p == 4).count(), 1, "{periods:?}");
    assert_eq!(
        periods.iter().filter(|p| **p == 6).count(),
        1,
        "capped at 1 + 5: {periods:?}"
    );
    assert!(periods.iter().all(|p| [1, 4, 6].contains(p)));
    let s = side.summary(end, Default::default());
    assert_eq!(s.deadline_misses, 53);
}

/// A slow source (a lock-step simulator that takes a while per step) makes the runtime wait, not
/// step again or lose a command.
#[test]
fn a_slow_source_is_waited_for() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    let mut src = LineSource::new(2);
    src.waits_per_step = 3;
    let mut side = PlantSide::new(src, config(2, RunMode::Lockstep, 600));
    let mut k = Kept::default();
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::FormationReached);
    let s = side.summary(end, Default::default());
    assert_eq!(side.source().polls_waiting as u64, 3 * s.steps);
    assert_eq!(s.cmds_received, vec![s.steps; 2]);
}

/// An airframe whose source has no fresh state is not published (its autopilot sees a stale state),
/// and it is counted.
#[test]
fn an_airframe_without_fresh_states_is_not_published() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    let mut src = LineSource::new(2);
    src.stale_airframe = Some(1);
    let mut cfg = config(2, RunMode::Realtime, 50);
    cfg.timeouts.startup_ns = 10 * MS;
    let mut side = PlantSide::new(src, cfg);
    let mut k = Kept::default();
    let c2 = clock.clone();
    let end = side.run_realtime(&mut h, &clock, &mut k, &never, |now| ScriptPacer {
        clock: c2,
        next_ns: (now / DT_NS + 2) * DT_NS,
        index: 0,
        late: vec![],
    });
    assert_eq!(end, EndReason::Duration);
    assert_eq!(side.started_without(), 1, "the start barrier gave up on it");
    let s = side.summary(end, Default::default());
    assert_eq!(h.aps[1].received, 0);
    assert!(
        s.states_not_fresh[1] >= 50 && s.states_not_fresh[0] == 0,
        "{:?}",
        s.states_not_fresh
    );
    // The end reaches it all the same.
    side.finish(&mut h, &clock);
    assert_eq!(h.ends, vec![true, true]);
}

/// Lock-step: an airframe without fresh states for 20 steps (a silent simulator link) is neither
/// published nor waited for; the others step on at their pace, its command is held, and it is flown
/// again once its states return (not declared dead, never re-sent an old state).
#[test]
fn lockstep_does_not_wait_for_an_airframe_without_fresh_states() {
    let clock = ManualClock::default();
    let mut h = Harness::new(&clock, &[Script::default(), Script::default()]);
    let mut src = LineSource::new(2);
    src.stale_airframe = Some(1);
    src.stale_steps = Some(10..30);
    let mut side = PlantSide::new(src, config(2, RunMode::Lockstep, 60));
    let mut k = Kept::default();
    let end = side.run_lockstep(&mut h, &clock, &mut k, &never);
    assert_eq!(end, EndReason::Duration);
    let s = side.summary(end, Default::default());
    assert!(s.dead_autopilots.is_empty(), "{:?}", s.dead_autopilots);
    assert_eq!(s.states_not_fresh, vec![0, 20]);
    // Steps 0..60 were published, but 10..30 not for airframe 1.
    assert_eq!(h.aps[1].received, 40);
    assert_eq!(s.cmds_received, vec![60, 40]);
    // Each step took one answer time (0.1 ms), none a re-send period (100 ms).
    assert!(clock.now_ns() < 60 * MS / 10 + MS, "{} ns", clock.now_ns());
    let ch = source_changes(&k, 1);
    assert_eq!((ch[0].0, ch[0].1), (Applied::Fresh, Applied::Held), "{ch:?}");
    assert_eq!(ch.last().map(|c| c.1), Some(Applied::Fresh), "{ch:?}");
}
