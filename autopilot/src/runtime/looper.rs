//! [`AutopilotLoop`]: one airframe's autopilot runtime, written once over [`PlantPorts`], a clock and
//! a pacer, so its policies are unit-tested without processes (`autopilot/tests/autopilot_loop.rs`).
//!
//! * **Catch-up**: every state that arrived since the last step is stepped in order (at most
//!   [`PENDING`], the own subscriber's buffer): the filters and the observer assume one inner period
//!   per step, so after a stall the loop catches up instead of treating a jump of several plant steps
//!   as one.
//! * **Plant-step gaps**: a state more plant steps after the controller's time than one (a late plant
//!   tick integrates the missed periods and publishes one state) is told to the observer
//!   ([`gap_periods`], `Autopilot::measurement_after`), which predicts over the whole gap.
//! * **Neighbours** enter only the outer loop (the collision potential, eq. 20-21) and are read at its
//!   rate. In lock-step the loop waits for every neighbour's state of the own state's step, so runs are
//!   deterministic; the wait is bounded ([`NEIGHBOUR_WAIT_NS`]) and notices a dead plant.
//! * **Safe state**: in real time, when the newest state is older than `STATE_STALE_NS` (20 ms), the
//!   loop holds attitude level (`Autopilot::hold_level`) and flags its commands `CMD_FLAG_HOLD_LEVEL`,
//!   every period, until states return; it then tracks again.
//! * **Exit**: on the plant's last state (`STATE_FLAG_END`), when the plant's node is dead or gone
//!   ("plant gone"), or on a termination request.
//!
//! After [`AutopilotLoop::new`] nothing here allocates, locks, logs or does I/O other than through the
//! ports and telemetry it is given.

use super::ports::PlantPorts;
use super::telemetry::LoopTelemetry;
use crate::autopilot::Autopilot;
use crate::record::control_step;
use crate::tracking::TrackingStats;
use ipc_types::clock::{Clock, Pacer};
use ipc_types::latency::MetricId;
use ipc_types::record::FlightRecord;
use ipc_types::samples::*;
use ipc_types::summary::{AutopilotEnd, AutopilotSummary, TrackingSummary};
use ipc_types::supervision::{PeerState, SeqCheck, STATE_STALE_NS};
use ipc_types::{RefPoint, Reference};
use nalgebra::Vector3;
use plant::{Command, State};

/// Most states the loop catches up on after a stall (the own subscriber's buffer).
pub const PENDING: usize = ipc_types::services::SAMPLE_BUFFER;
/// Lock-step: longest wait for the neighbours' states of a step (ns, the loop's clock). The plant
/// publishes every state of a step before it wakes anyone, so the wait is normally microseconds; a
/// neighbour state that does not come in a second is not coming (the step goes ahead with the newest
/// positions, counted in `neighbour_wait_timeouts`).
pub const NEIGHBOUR_WAIT_NS: u64 = 1_000_000_000;
/// Start of "after the transient" in the summaries (s), as `sim` and `flight-report` use it.
pub const TRANSIENT_S: f64 = 10.0;
/// Event wake: longest wait for a `state_ready` (ns): real time (then stale-state checks), lock-step.
pub const EVENT_WAIT_REALTIME_NS: u64 = 1_000_000;
pub const EVENT_WAIT_LOCKSTEP_NS: u64 = 10_000_000;

/// One airframe's autopilot runtime (see the module doc).
pub struct AutopilotLoop<R: Reference> {
    me: usize,
    ap: Autopilot,
    reference: R,
    goal_ned_m: Vector3<f64>,
    lockstep: bool,
    /// Latest positions of the other airframes (index j for j < me, j − 1 above).
    neighbours: Vec<Vector3<f64>>,
    neighbour_seen: Vec<bool>,
    /// Step index of each airframe's newest state (own entry unused).
    neighbour_step: Vec<u64>,
    last: Option<AirframeStateSample>,
    /// The plant step the controller's time has reached: the newest stepped state's, one more per
    /// level-hold step on a stale one.
    controller_step: Option<u64>,
    /// States that came more than one plant step after the controller's time (the plant caught up
    /// missed deadlines in one step, or a simulator step was skipped).
    plant_step_gaps: u64,
    /// States received since the last step, oldest first.
    pending: [AirframeStateSample; PENDING],
    last_rx_ns: u64,
    cmd_seq: u64,
    seq: SeqCheck,
    steps: u64,
    degraded: bool,
    degraded_steps: u64,
    degraded_episodes: u64,
    first_degraded_t_s: Option<f64>,
    no_new_state: u64,
    deadline_misses: u64,
    neighbour_wait_timeouts: u64,
    ended: bool,
    /// Heartbeats sent (their sequence numbers).
    heartbeats: u64,
    /// The state last added to the tracking statistics.
    tracked_seq: Option<u64>,
    wake_lateness_ns: u64,
    state_age_ns: u64,
    tracking: TrackingStats,
}

impl<R: Reference> AutopilotLoop<R> {
    /// The runtime of airframe `me` of `n`, flying `reference` to `goal_ned_m` with `ap`.
    pub fn new(me: usize, n: usize, ap: Autopilot, reference: R, goal_ned_m: Vector3<f64>, lockstep: bool) -> Self {
        Self {
            me,
            ap,
            reference,
            goal_ned_m,
            lockstep,
            neighbours: vec![Vector3::zeros(); n.saturating_sub(1)],
            neighbour_seen: vec![false; n],
            neighbour_step: vec![0; n],
            last: None,
            controller_step: None,
            plant_step_gaps: 0,
            pending: [AirframeStateSample::default(); PENDING],
            last_rx_ns: 0,
            cmd_seq: 0,
            seq: SeqCheck::default(),
            steps: 0,
            degraded: false,
            degraded_steps: 0,
            degraded_episodes: 0,
            first_degraded_t_s: None,
            no_new_state: 0,
            deadline_misses: 0,
            neighbour_wait_timeouts: 0,
            ended: false,
            heartbeats: 0,
            tracked_seq: None,
            wake_lateness_ns: 0,
            state_age_ns: 0,
            tracking: TrackingStats::new(TRANSIENT_S),
        }
    }

    /// Timer wake: one tick of `pacer` per inner period (real time). Steps on every state that arrived
    /// since the last tick; level hold when the newest is stale.
    pub fn run_timer(
        &mut self,
        ports: &mut impl PlantPorts,
        clock: &impl Clock,
        pacer: &mut impl Pacer,
        tel: &mut impl LoopTelemetry,
        stop: &dyn Fn() -> bool,
    ) -> AutopilotEnd {
        loop {
            let tick = pacer.wait();
            self.wake_lateness_ns = tick.lateness_ns;
            tel.metric(MetricId::WakeLateness, tick.lateness_ns, 1);
            if tick.missed > 0 {
                self.deadline_misses += tick.missed;
                tel.metric(
                    MetricId::DeadlineMiss,
                    tick.lateness_ns,
                    tick.missed.min(u32::MAX as u64) as u32,
                );
            }
            if let Some(end) = self.on_wake(ports, clock, tel, true) {
                return end;
            }
            if stop() {
                return AutopilotEnd::Terminated;
            }
            if self.plant_gone(ports) {
                return AutopilotEnd::PlantGone;
            }
        }
    }

    /// Event wake: one command per state the plant announces (lock-step, and real time with
    /// `--wake event`). In real time a stale state switches to level hold every millisecond.
    pub fn run_event(
        &mut self,
        ports: &mut impl PlantPorts,
        clock: &impl Clock,
        tel: &mut impl LoopTelemetry,
        stop: &dyn Fn() -> bool,
    ) -> AutopilotEnd {
        let realtime = !self.lockstep;
        let wait = if realtime {
            EVENT_WAIT_REALTIME_NS
        } else {
            EVENT_WAIT_LOCKSTEP_NS
        };
        loop {
            ports.wait_state_until(clock.now_ns() + wait);
            self.wake_lateness_ns = 0;
            if let Some(end) = self.on_wake(ports, clock, tel, realtime) {
                return end;
            }
            if stop() {
                return AutopilotEnd::Terminated;
            }
            if self.plant_gone(ports) {
                return AutopilotEnd::PlantGone;
            }
        }
    }

    /// The plant is gone and this autopilot may exit: in real time only once its state is stale and
    /// it holds level (a listing that finds the plant dead within the stale timeout, before the hold,
    /// waits for it: the last commands the plant's successor or a watcher sees are level ones); in
    /// lock-step at once (no time passes without the plant).
    fn plant_gone(&self, ports: &impl PlantPorts) -> bool {
        ports.plant() == PeerState::Dead && (self.lockstep || self.last.is_none() || self.degraded)
    }

    /// One wake-up: step the new states, or hold level on a stale one (when `hold_when_stale`).
    fn on_wake(
        &mut self,
        ports: &mut impl PlantPorts,
        clock: &impl Clock,
        tel: &mut impl LoopTelemetry,
        hold_when_stale: bool,
    ) -> Option<AutopilotEnd> {
        let n = self.take_own_states(ports, clock, tel);
        if n > 0 {
            if self.ended {
                return Some(AutopilotEnd::EndOfRun);
            }
            for k in 0..n {
                self.last = Some(self.pending[k]);
                self.control(ports, clock, tel, false);
            }
        } else if self.last.is_some() {
            if clock.now_ns().saturating_sub(self.last_rx_ns) > STATE_STALE_NS {
                ports.poke_plant();
                if hold_when_stale {
                    self.control(ports, clock, tel, true);
                }
            } else {
                self.no_new_state += 1;
            }
        }
        None
    }

    /// A last heartbeat saying this autopilot stops on purpose (monitors do not call it silent).
    pub fn finish(&mut self, ports: &mut impl PlantPorts, clock: &impl Clock) {
        let step = self.last.map(|s| s.step_index).unwrap_or(0);
        self.send_status(ports, clock, step, StatusMode::Stopping);
    }

    /// The summary of the run so far (`mode`, `wake` and wall time from the process).
    pub fn summary(
        &self,
        end: AutopilotEnd,
        mode: ipc_types::mode::RunMode,
        wake: &str,
        wall_time_s: f64,
    ) -> AutopilotSummary {
        AutopilotSummary {
            airframe: self.me,
            mode,
            wake: wake.into(),
            end_reason: end,
            steps: self.steps,
            degraded_steps: self.degraded_steps,
            degraded_episodes: self.degraded_episodes,
            first_degraded_t_s: self.first_degraded_t_s,
            ticks_without_new_state: self.no_new_state,
            deadline_misses: self.deadline_misses,
            state_seq_missing: self.seq.missing,
            plant_step_gaps: self.plant_step_gaps,
            state_seq_out_of_order: self.seq.out_of_order,
            states_received: self.seq.received,
            commands_sent: self.cmd_seq,
            neighbour_wait_timeouts: self.neighbour_wait_timeouts,
            final_pos_err_m: self.last.map(|s| (Vector3::from(s.p_ned_m) - self.goal_ned_m).norm()),
            tracking: self.tracking.whole(),
            tracking_after: self.tracking.after_transient(),
            wall_time_s,
            latency_records_dropped: None,
            flight_log_dropped: 0,
            output_failures: Vec::new(),
        }
    }

    /// Tracking over the whole flight so far.
    pub fn tracking(&self) -> TrackingSummary {
        self.tracking.whole()
    }

    /// The controller (for its accessors).
    pub fn autopilot(&self) -> &Autopilot {
        &self.ap
    }

    /// Takes the own states that arrived into `pending`, oldest first (the newest `PENDING` kept).
    fn take_own_states(
        &mut self,
        ports: &mut impl PlantPorts,
        clock: &impl Clock,
        tel: &mut impl LoopTelemetry,
    ) -> usize {
        let mut n = 0;
        while let Some(v) = ports.receive_own() {
            // A state the plant sent again (lock-step, to an autopilot still starting) is skipped.
            if self.seq.is_repeat(v.seq) {
                continue;
            }
            self.seq.observe(v.seq);
            if n == PENDING {
                self.pending.copy_within(1.., 0);
                n -= 1;
            }
            self.pending[n] = v;
            n += 1;
        }
        if n > 0 {
            let now = clock.now_ns();
            let v = self.pending[n - 1];
            self.state_age_ns = now.saturating_sub(v.t_publish_ns);
            tel.metric(MetricId::StateAge, self.state_age_ns, 1);
            if v.flags & STATE_FLAG_END != 0 {
                self.ended = true;
            }
            self.last_rx_ns = now;
        }
        n
    }

    /// Takes the neighbours' newest positions.
    fn update_neighbours(&mut self, ports: &mut impl PlantPorts) {
        for j in 0..self.neighbour_seen.len() {
            if j == self.me {
                continue;
            }
            let k = if j < self.me { j } else { j - 1 };
            while let Some(s) = ports.receive_neighbour(j) {
                self.neighbours[k] = Vector3::from(s.p_ned_m);
                self.neighbour_step[j] = s.step_index;
                self.neighbour_seen[j] = true;
            }
        }
    }

    /// Lock-step: waits (bounded) until every neighbour's state of step `k` is in: a wake-up can come
    /// between two of the plant's publishes of a step.
    fn neighbours_of_step(&mut self, ports: &mut impl PlantPorts, clock: &impl Clock, k: u64) {
        let start = clock.now_ns();
        loop {
            self.update_neighbours(ports);
            let me = self.me;
            let behind = (0..self.neighbour_seen.len())
                .any(|j| j != me && (!self.neighbour_seen[j] || self.neighbour_step[j] < k));
            if !behind || ports.plant() == PeerState::Dead {
                return;
            }
            if clock.now_ns().saturating_sub(start) >= NEIGHBOUR_WAIT_NS {
                self.neighbour_wait_timeouts += 1;
                return;
            }
            ports.yield_now();
        }
    }

    /// One control step on the newest state (level hold when `degraded`); publishes the command.
    fn control(
        &mut self,
        ports: &mut impl PlantPorts,
        clock: &impl Clock,
        tel: &mut impl LoopTelemetry,
        degraded: bool,
    ) {
        let Some(s) = self.last else { return };
        let x = state_of(&s);
        // Neighbours enter only the outer loop: read them at its rate (reading 19 subscribers at 1 kHz
        // was 15 % of the stack's CPU at 20 airframes).
        let outer = !degraded && self.ap.outer_due();
        if outer {
            if self.lockstep {
                self.neighbours_of_step(ports, clock, s.step_index);
            } else {
                self.update_neighbours(ports);
            }
        }
        let periods = gap_periods(self.controller_step, s.step_index);
        self.controller_step = Some(self.controller_step.map_or(s.step_index, |c| s.step_index.max(c + 1)));
        if periods > 1 {
            self.plant_step_gaps += 1;
        }
        self.ap.measurement_after(periods);
        let r = self.reference.sample(s.sim_time_s);
        let t_start = clock.now_ns();
        let u: Command = if degraded {
            self.degraded_steps += 1;
            if !self.degraded {
                self.degraded_episodes += 1;
                self.first_degraded_t_s.get_or_insert(s.sim_time_s);
            }
            let u = self.ap.hold_level(&x);
            tel.metric(MetricId::InnerCompute, clock.now_ns().saturating_sub(t_start), 1);
            u
        } else {
            if outer {
                let me = self.me;
                let all_seen = self.neighbour_seen.iter().enumerate().all(|(j, v)| *v || j == me);
                let neighbours: &[Vector3<f64>] = if all_seen { &self.neighbours } else { &[] };
                self.ap.step_outer(&x, &r, neighbours);
                tel.metric(MetricId::OuterCompute, clock.now_ns().saturating_sub(t_start), 1);
            }
            let t_inner = clock.now_ns();
            let u = self.ap.step_inner(&x, &r);
            tel.metric(MetricId::InnerCompute, clock.now_ns().saturating_sub(t_inner), 1);
            u
        };
        // A heartbeat every HEARTBEAT_EVERY_STEPS steps, and at once when the mode changes, so a monitor
        // sees a level-hold episode however short.
        let mode_changed = self.degraded != degraded;
        self.degraded = degraded;
        let compute_ns = clock.now_ns().saturating_sub(t_start);
        let flags = if degraded { CMD_FLAG_HOLD_LEVEL } else { 0 };
        ports.publish_command(&ActuatorCommandSample {
            seq: self.cmd_seq,
            step_index: s.step_index,
            t_publish_ns: clock.now_ns(),
            state_seq: s.seq,
            state_t_sample_ns: s.t_sample_ns,
            airframe: self.me as u32,
            flags,
            u_rad: u.as_array(),
        });
        // Tracking of the plan, once per state (also while holding level: a state that arrives while
        // the autopilot holds is still measured against the plan at its time; a stale state repeated
        // by the hold adds nothing, or it would weigh one instant many times).
        let e_p = [r.p_ned[0] - x.p_ned.x, r.p_ned[1] - x.p_ned.y, r.p_ned[2] - x.p_ned.z];
        let theta_d = self.ap.outer_output().theta_d_rad;
        let e_att = [
            theta_d.x - x.theta_rad.x,
            theta_d.y - x.theta_rad.y,
            theta_d.z - x.theta_rad.z,
        ];
        if self.tracked_seq != Some(s.seq) {
            self.tracked_seq = Some(s.seq);
            self.tracking.add(s.sim_time_s, &e_p, &e_att);
        }
        tel.record(&self.flight_record(&s, &r, flags, compute_ns, clock.now_ns()));
        self.cmd_seq += 1;
        self.steps += 1;
        if mode_changed || self.steps.is_multiple_of(HEARTBEAT_EVERY_STEPS) {
            let mode = if degraded {
                StatusMode::Degraded
            } else {
                StatusMode::Running
            };
            self.send_status(ports, clock, s.step_index, mode);
        }
    }

    fn flight_record(
        &self,
        s: &AirframeStateSample,
        r: &RefPoint,
        cmd_flags: u32,
        compute_ns: u64,
        now_ns: u64,
    ) -> FlightRecord {
        let x = state_of(s);
        let applied = Command::from_array(s.cmd_applied_rad);
        FlightRecord {
            t_mono_ns: now_ns,
            state_flags: s.flags,
            cmd_flags,
            state_seq: s.seq,
            cmd_seq: self.cmd_seq,
            wake_lateness_ns: self.wake_lateness_ns,
            compute_ns,
            state_age_ns: self.state_age_ns,
            ..control_step(self.me as u32, s.step_index, s.sim_time_s, &x, r, &self.ap, &applied)
        }
    }

    fn send_status(&mut self, ports: &mut impl PlantPorts, clock: &impl Clock, step_index: u64, mode: StatusMode) {
        self.heartbeats += 1;
        ports.publish_status(&StatusSample {
            seq: self.heartbeats,
            t_publish_ns: clock.now_ns(),
            step_index,
            deadline_misses: self.deadline_misses,
            dead_mask: 0,
            source: StatusSource::Autopilot as u32,
            airframe: self.me as u32,
            mode: mode as u32,
            count: 0,
            sim_time_s: self.last.map_or(0.0, |s| s.sim_time_s),
            metric_m: self.tracking.whole().max_pos_err_m,
        });
    }
}

/// Longest gap (plant steps) the observer predicts over ([`Autopilot::measurement_after`]): the
/// plant integrates at most 5 missed periods in one step (`plant::runtime::Timeouts`); a longer one
/// comes after a stale-state hold, whose steps already counted the time.
pub const MAX_GAP_PERIODS: u32 = 8;

/// Inner periods between the controller's time (`controller_step`, none before the first state) and
/// a state of plant step `step_index`: 1 normally, more when plant steps were never published, at
/// most [`MAX_GAP_PERIODS`]; 1 for a state the controller's time already passed.
pub fn gap_periods(controller_step: Option<u64>, step_index: u64) -> u32 {
    match controller_step {
        Some(c) if step_index > c => (step_index - c).min(u64::from(MAX_GAP_PERIODS)) as u32,
        _ => 1,
    }
}

/// The rigid-body state a sample carries.
fn state_of(s: &AirframeStateSample) -> State {
    State {
        p_ned: Vector3::from(s.p_ned_m),
        v_ned: Vector3::from(s.v_ned_m_s),
        theta_rad: Vector3::from(s.theta_rad),
        omega_rad_s: Vector3::from(s.omega_rad_s),
    }
}
