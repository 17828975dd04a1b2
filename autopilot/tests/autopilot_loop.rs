//! The autopilot runtime's policies, driven deterministically by a scripted plant on a simulated clock
//! (no processes, no iceoryx2, no waiting) (issue 15): catch-up over missed states, repeats skipped,
//! the stale-state level hold and its recovery, the exits (end of run, plant gone, request), and the
//! bounded lock-step wait for the neighbours.

use autopilot::runtime::{
    gap_periods, AutopilotLoop, LoopTelemetry, PlantPorts, MAX_GAP_PERIODS, NEIGHBOUR_WAIT_NS, PENDING,
};
use autopilot::{Autopilot, AutopilotConfig, Quintic};
use ipc_types::clock::{Clock, ManualClock, Pacer, Tick};
use ipc_types::latency::MetricId;
use ipc_types::record::FlightRecord;
use ipc_types::samples::{
    ActuatorCommandSample, AirframeStateSample, StatusSample, CMD_FLAG_HOLD_LEVEL, STATE_FLAG_END,
};
use ipc_types::summary::AutopilotEnd;
use ipc_types::supervision::PeerState;
use nalgebra::Vector3;
use plant::HeliParams;

const MS: u64 = 1_000_000;

/// A scripted plant: samples delivered to airframe j at given times; its node dead from `dead_at`.
struct ScriptPlant {
    clock: ManualClock,
    /// (delivery time, airframe, sample), in time order
    script: Vec<(u64, usize, AirframeStateSample)>,
    next: Vec<usize>,
    commands: Vec<ActuatorCommandSample>,
    statuses: Vec<StatusSample>,
    dead_at: u64,
    yields: u64,
}

impl ScriptPlant {
    fn new(clock: &ManualClock, n: usize, script: Vec<(u64, usize, AirframeStateSample)>) -> Self {
        Self {
            clock: clock.clone(),
            script,
            next: vec![0; n],
            commands: Vec::new(),
            statuses: Vec::new(),
            dead_at: u64::MAX,
            yields: 0,
        }
    }

    fn take(&mut self, j: usize) -> Option<AirframeStateSample> {
        let now = self.clock.now_ns();
        while self.next[j] < self.script.len() {
            let (t, a, s) = self.script[self.next[j]];
            if a != j {
                self.next[j] += 1;
                continue;
            }
            if t > now {
                return None;
            }
            self.next[j] += 1;
            return Some(s);
        }
        None
    }
}

impl PlantPorts for ScriptPlant {
    fn receive_own(&mut self) -> Option<AirframeStateSample> {
        self.take(0)
    }
    fn receive_neighbour(&mut self, j: usize) -> Option<AirframeStateSample> {
        self.take(j)
    }
    fn publish_command(&mut self, c: &ActuatorCommandSample) {
        self.commands.push(*c);
    }
    fn publish_status(&mut self, s: &StatusSample) {
        self.statuses.push(*s);
    }
    fn wait_state_until(&mut self, until_ns: u64) {
        let now = self.clock.now_ns();
        let next = self
            .script
            .iter()
            .filter(|(t, a, _)| *a == 0 && *t > now)
            .map(|(t, ..)| *t)
            .min();
        self.clock.advance_to(next.map_or(until_ns, |t| t.min(until_ns)));
    }
    fn yield_now(&mut self) {
        self.yields += 1;
        self.clock.advance_to(self.clock.now_ns() + 10_000);
    }
    fn plant(&self) -> PeerState {
        if self.clock.now_ns() >= self.dead_at {
            PeerState::Dead
        } else {
            PeerState::Alive
        }
    }
    fn poke_plant(&self) {}
}

struct Ticks {
    clock: ManualClock,
    next_ns: u64,
}

impl Pacer for Ticks {
    fn wait(&mut self) -> Tick {
        let d = self.next_ns;
        self.clock.advance_to(d);
        self.next_ns += MS;
        Tick {
            index: d / MS,
            deadline_ns: d,
            woke_ns: d,
            lateness_ns: 0,
            missed: 0,
        }
    }
    fn next_deadline_ns(&self) -> u64 {
        self.next_ns
    }
}

#[derive(Default)]
struct Kept {
    records: Vec<FlightRecord>,
    metrics: Vec<(MetricId, u64)>,
}

impl LoopTelemetry for Kept {
    fn record(&mut self, r: &FlightRecord) {
        self.records.push(*r);
    }
    fn metric(&mut self, m: MetricId, v: u64, _c: u32) {
        self.metrics.push((m, v));
    }
}

/// Airframe `a`'s hover state of step `k` (plant time k ms), published at `t_ns`.
fn state(a: usize, k: u64, t_ns: u64) -> AirframeStateSample {
    AirframeStateSample {
        seq: k,
        step_index: k,
        t_sample_ns: t_ns,
        t_publish_ns: t_ns,
        sim_time_s: k as f64 * 1e-3,
        airframe: a as u32,
        p_ned_m: [0.0, 10.0 * a as f64, -10.0],
        ..AirframeStateSample::default()
    }
}

fn hover_loop(n: usize, lockstep: bool) -> AutopilotLoop<Quintic> {
    let cfg = AutopilotConfig::default();
    let p = Vector3::new(0.0, 0.0, -10.0);
    let q = Quintic {
        p0_ned: p,
        p1_ned: p,
        t0_s: 0.0,
        duration_s: 1.0,
        yaw_rad: 0.0,
    };
    AutopilotLoop::new(0, n, Autopilot::new(&cfg, HeliParams::table1()), q, p, lockstep)
}

fn stop_after(limit: u64, clock: &ManualClock) -> impl Fn() -> bool + '_ {
    move || clock.now_ns() >= limit
}

/// One airframe's timer-mode loop over `script`, ticking every millisecond until `until_ns`: the
/// plant (with the commands it got), the loop, how it ended and what it recorded.
fn run_timer_script(
    clock: &ManualClock,
    script: Vec<(u64, usize, AirframeStateSample)>,
    until_ns: u64,
) -> (ScriptPlant, AutopilotLoop<Quintic>, AutopilotEnd, Kept) {
    let mut plant = ScriptPlant::new(clock, 1, script);
    let mut lp = hover_loop(1, false);
    let mut pacer = Ticks {
        clock: clock.clone(),
        next_ns: MS,
    };
    let mut tel = Kept::default();
    let end = lp.run_timer(&mut plant, clock, &mut pacer, &mut tel, &stop_after(until_ns, clock));
    (plant, lp, end, tel)
}

/// States that arrive several per tick (a stall of the autopilot) are all stepped, in order, one
/// command each; a repeat of a state is skipped; more than PENDING at once keeps the newest.
#[test]
fn missed_states_are_caught_up_in_order() {
    let clock = ManualClock::default();
    let mut script = Vec::new();
    // Steps 0..4 one per ms, then 5..8 all at 10.2 ms, a repeat of 8, then PENDING + 13 states at once
    // at 20.5 ms (more than the loop keeps).
    let last = 9 + PENDING as u64 + 13;
    for k in 0..5 {
        script.push((k * MS + 100_000, 0, state(0, k, k * MS)));
    }
    for k in 5..9 {
        script.push((10 * MS + 200_000, 0, state(0, k, k * MS)));
    }
    script.push((11 * MS + 300_000, 0, state(0, 8, 8 * MS)));
    for k in 9..last {
        script.push((20 * MS + 500_000, 0, state(0, k, k * MS)));
    }
    let (plant, lp, end, tel) = run_timer_script(&clock, script, 25 * MS);
    assert_eq!(end, AutopilotEnd::Terminated);
    let steps: Vec<u64> = plant.commands.iter().map(|c| c.step_index).collect();
    // 0..8 each once (the repeat skipped), then the newest PENDING of the burst.
    let mut want: Vec<u64> = (0..9).collect();
    want.extend(last - PENDING as u64..last);
    assert_eq!(steps, want);
    let s = lp.summary(end, ipc_types::mode::RunMode::Realtime, "timer", 0.0);
    assert_eq!(
        s.state_seq_missing, 0,
        "the plant sent them all: the loop dropped the oldest itself"
    );
    assert_eq!(s.states_received, last);
    assert_eq!(lp.autopilot().ticks(), want.len() as u64, "one inner period per state");
    assert!(plant.commands.iter().all(|c| c.flags == 0));
    assert_eq!(tel.records.len(), want.len());
}

/// Real time: a state older than 20 ms holds attitude level, flagged, every tick; tracking resumes
/// when states return.
#[test]
fn a_stale_state_holds_level_until_states_return() {
    let clock = ManualClock::default();
    let mut script = Vec::new();
    for k in 0..10 {
        script.push((k * MS + 100_000, 0, state(0, k, k * MS)));
    }
    // 50 ms without a state, then states again.
    for k in 10..40 {
        script.push(((k + 50) * MS + 100_000, 0, state(0, k, (k + 50) * MS)));
    }
    let (plant, lp, end, _) = run_timer_script(&clock, script, 95 * MS);
    assert_eq!(end, AutopilotEnd::Terminated);
    let held: Vec<&ActuatorCommandSample> = plant
        .commands
        .iter()
        .filter(|c| c.flags & CMD_FLAG_HOLD_LEVEL != 0)
        .collect();
    // The last state (9, published at 9.1 ms) is read at the 10 ms tick: stale from the first tick more
    // than 20 ms later (31 ms) until the next state, published at 60.1 ms, is read (61 ms).
    assert_eq!(held.len(), 30, "{}", held.len());
    assert!(held.iter().all(|c| c.step_index == 9), "level hold on the last state");
    let after: Vec<_> = plant
        .commands
        .iter()
        .skip_while(|c| c.flags == 0)
        .skip_while(|c| c.flags != 0)
        .collect();
    assert!(
        !after.is_empty() && after.iter().all(|c| c.flags == 0),
        "tracking again"
    );
    let s = lp.summary(end, ipc_types::mode::RunMode::Realtime, "timer", 0.0);
    assert_eq!((s.degraded_steps, s.degraded_episodes), (30, 1));
    assert_eq!(s.plant_step_gaps, 0, "the held steps counted the stale time");
    assert_eq!(s.first_degraded_t_s, Some(9.0 * 1e-3), "the stale state's time");
    // Tracking weighs each state once: the held steps repeat state 9 and add nothing.
    assert_eq!(s.tracking.samples, 40, "{:?}", s.tracking);
    assert!(plant
        .statuses
        .iter()
        .any(|st| st.mode == ipc_types::samples::StatusMode::Degraded as u32));
}

/// The exits: the plant's last state ends the run; a dead plant ends it "plant gone" (after the
/// level hold while its state went stale).
#[test]
fn the_loop_exits_on_the_end_flag_and_on_a_dead_plant() {
    let clock = ManualClock::default();
    let mut script: Vec<_> = (0..5).map(|k| (k * MS + 100_000, 0, state(0, k, k * MS))).collect();
    let mut last = state(0, 5, 5 * MS);
    last.flags = STATE_FLAG_END;
    script.push((5 * MS + 100_000, 0, last));
    let mut plant = ScriptPlant::new(&clock, 1, script);
    let mut lp = hover_loop(1, false);
    let mut pacer = Ticks {
        clock: clock.clone(),
        next_ns: MS,
    };
    let mut tel = Kept::default();
    assert_eq!(
        lp.run_timer(&mut plant, &clock, &mut pacer, &mut tel, &|| false),
        AutopilotEnd::EndOfRun
    );
    assert_eq!(plant.commands.len(), 5, "the end state itself is not answered");

    let clock = ManualClock::default();
    let script: Vec<_> = (0..5).map(|k| (k * MS + 100_000, 0, state(0, k, k * MS))).collect();
    let mut plant = ScriptPlant::new(&clock, 1, script);
    plant.dead_at = 300 * MS;
    let mut lp = hover_loop(1, false);
    let mut pacer = Ticks {
        clock: clock.clone(),
        next_ns: MS,
    };
    assert_eq!(
        lp.run_timer(&mut plant, &clock, &mut pacer, &mut tel, &|| false),
        AutopilotEnd::PlantGone
    );
    let s = lp.summary(
        AutopilotEnd::PlantGone,
        ipc_types::mode::RunMode::Realtime,
        "timer",
        0.0,
    );
    assert!(
        s.degraded_steps > 250,
        "held level until the plant was found gone: {}",
        s.degraded_steps
    );
    // The plant found dead right after its last state, before that state is stale: the loop still
    // holds level (from 20 ms on) before it exits.
    let clock = ManualClock::default();
    let script: Vec<_> = (0..5).map(|k| (k * MS + 100_000, 0, state(0, k, k * MS))).collect();
    let mut plant = ScriptPlant::new(&clock, 1, script);
    plant.dead_at = 5 * MS;
    let mut lp = hover_loop(1, false);
    let mut pacer = Ticks {
        clock: clock.clone(),
        next_ns: MS,
    };
    assert_eq!(
        lp.run_timer(&mut plant, &clock, &mut pacer, &mut tel, &|| false),
        AutopilotEnd::PlantGone
    );
    let s = lp.summary(
        AutopilotEnd::PlantGone,
        ipc_types::mode::RunMode::Realtime,
        "timer",
        0.0,
    );
    assert_eq!(
        (s.degraded_episodes, s.degraded_steps),
        (1, 1),
        "one level command, then the exit"
    );
    assert!(plant.commands.last().unwrap().flags & CMD_FLAG_HOLD_LEVEL != 0);
    // Event wake ends the same way.
    let clock = ManualClock::default();
    let mut plant = ScriptPlant::new(&clock, 1, vec![(MS, 0, state(0, 0, 0))]);
    plant.dead_at = 50 * MS;
    let mut lp = hover_loop(1, true);
    assert_eq!(
        lp.run_event(&mut plant, &clock, &mut tel, &|| false),
        AutopilotEnd::PlantGone
    );
}

/// Lock-step: the outer step waits for every neighbour's state of the own state's step (it arrives
/// a little later here), and the wait is bounded when one never comes.
#[test]
fn lockstep_waits_for_the_neighbours_of_the_step_but_not_forever() {
    let clock = ManualClock::default();
    let script = vec![
        (MS, 0, state(0, 0, MS)),
        (MS, 1, state(1, 0, MS)),
        (2 * MS, 0, state(0, 1, 2 * MS)),
        (2 * MS, 1, state(1, 1, 2 * MS)),
        (3 * MS, 0, state(0, 2, 3 * MS)),
        (3 * MS, 1, state(1, 2, 3 * MS)),
        (4 * MS, 0, state(0, 3, 4 * MS)),
        (4 * MS, 1, state(1, 3, 4 * MS)),
        // Step 4 is an outer step (ratio 4): the neighbour's state comes 300 µs after the own one.
        (5 * MS, 0, state(0, 4, 5 * MS)),
        (5 * MS + 300_000, 1, state(1, 4, 5 * MS)),
        // Step 8: the neighbour's state never comes.
        (6 * MS, 0, state(0, 5, 6 * MS)),
        (7 * MS, 0, state(0, 6, 7 * MS)),
        (8 * MS, 0, state(0, 7, 8 * MS)),
        (9 * MS, 0, state(0, 8, 9 * MS)),
    ];
    let mut plant = ScriptPlant::new(&clock, 3, script);
    // A third airframe that publishes at every step with the own one, so only airframe 1 is late.
    for k in 0..9 {
        plant.script.push(((k + 1) * MS, 2, state(2, k, (k + 1) * MS)));
    }
    plant.script.sort_by_key(|(t, ..)| *t);
    let mut lp = hover_loop(3, true);
    let mut tel = Kept::default();
    let end = lp.run_event(
        &mut plant,
        &clock,
        &mut tel,
        &stop_after(9 * MS + NEIGHBOUR_WAIT_NS + 20 * MS, &clock),
    );
    assert_eq!(end, AutopilotEnd::Terminated);
    let s = lp.summary(end, ipc_types::mode::RunMode::Lockstep, "event", 0.0);
    assert_eq!(s.steps, 9);
    assert_eq!(s.neighbour_wait_timeouts, 1, "step 8 went ahead after the bounded wait");
    // Step 4 waited for the late neighbour (30 yields of 10 µs), step 8 for the whole bound.
    assert!(plant.yields >= 30 + NEIGHBOUR_WAIT_NS / 10_000, "{}", plant.yields);
    // No level hold in lock-step, however long the wait.
    assert!(plant.commands.iter().all(|c| c.flags == 0));
}

/// A plant that integrates a missed deadline in one step publishes a state two steps after the one
/// before (its `seq` still consecutive): the loop tells the observer the gap and counts it; steps the
/// controller's time already passed (after a level hold) are not gaps.
#[test]
fn plant_steps_never_published_are_gaps_for_the_observer() {
    let clock = ManualClock::default();
    let mut script = Vec::new();
    let steps = [0u64, 1, 2, 4, 5, 6, 9, 10];
    for (seq, &k) in steps.iter().enumerate() {
        let mut s = state(0, k, k * MS);
        s.seq = seq as u64;
        script.push((k * MS + 100_000, 0, s));
    }
    let (plant, lp, end, _) = run_timer_script(&clock, script, 15 * MS);
    let s = lp.summary(end, ipc_types::mode::RunMode::Realtime, "timer", 0.0);
    assert_eq!((s.plant_step_gaps, s.state_seq_missing), (2, 0));
    assert_eq!(plant.commands.len(), steps.len(), "one command per state");
    assert_eq!(gap_periods(None, 7), 1, "the first state");
    assert_eq!(gap_periods(Some(6), 7), 1);
    assert_eq!(gap_periods(Some(6), 9), 3);
    assert_eq!(gap_periods(Some(6), 6), 1, "a state the controller's time reached");
    assert_eq!(gap_periods(Some(6), 2), 1, "a state the controller's time passed");
    assert_eq!(gap_periods(Some(0), 1000), MAX_GAP_PERIODS, "a long gap is capped");
}
