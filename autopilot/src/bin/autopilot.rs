//! `autopilot --airframe I`: one airframe's autopilot process. Reads the plan (`heli/<prefix>/plan`) and
//! its airframe's state (`af<I>/state`, plus the neighbours' `af<J>/state` for the collision potential of
//! eq. 20-21), runs the inner loop at 1 kHz and the outer loop at 250 Hz (`autopilot::Autopilot`), and
//! publishes commands on `af<I>/cmd` (service scheme: `ipc_types::services`).
//!
//! ```text
//! autopilot --airframe I --airframes N [--prefix P] [--mode lockstep|realtime] [--wake timer|event]
//!           [--config ap.toml] [--phase-us U] [--core C] [--fifo-priority P] [--no-mlock]
//!           [--cpu-dma-latency-zero] [--out DIR]
//! ```
//!
//! How it wakes:
//! * lock-step, and real time with `--wake event`: on the plant's `af<I>/state_ready` event, answering
//!   each state with one command (and `cmd_ready`);
//! * real time with `--wake timer` (the default): on its own absolute CLOCK_MONOTONIC deadlines, on the
//!   plant's period grid shifted by a phase (default: the airframes on one core at 100, 180, 260, ... µs
//!   after the plant's tick, so they do not queue behind each other), reading the newest state. This needs no
//!   cross-core wake-up (≈ 60 µs on these VMs, against 20-40 µs for a timer) and keeps running when the
//!   plant stalls, which is what makes stale-state detection possible.
//!
//! Safe state: in real time, when the newest state is older than 20 ms (`STATE_STALE_NS`), the autopilot
//! holds attitude level (`Autopilot::hold_level`) and flags its commands; it exits when the plant's node
//! is gone or the plant's last state carries `STATE_FLAG_END`, or on SIGINT/SIGTERM.
//!
//! The real-time thread neither logs nor allocates after start-up: latency records go to the
//! `LatencyLogger` thread (`autopilot-<I>.hlog`, the name `latency-report` reads) and flight records to a CSV writer thread (`ap<I>.csv`, 50 Hz),
//! both over bounded crossbeam channels with `try_send`; `ap<I>-summary.json` is written at exit.

use autopilot::phase::timer_phase_ns;
use autopilot::{Autopilot, AutopilotConfig};
use clap::{Parser, ValueEnum};
use crossbeam::channel::{bounded, Receiver, Sender};
use ipc_types::clock::{monotonic_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId, Recorder};
use ipc_types::rt::{self, RtOptions};
use ipc_types::samples::*;
use ipc_types::services::{self, StackServices};
use ipc_types::shutdown;
use ipc_types::supervision::{PeerState, PeerWatch, SeqCheck, STATE_STALE_NS};
use ipc_types::{Reference, Trajectory};
use nalgebra::Vector3;
use plant::{Command, HeliParams, State};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Mode {
    Lockstep,
    Realtime,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Wake {
    Timer,
    Event,
}

#[derive(Parser, Debug)]
#[command(
    name = "autopilot",
    about = "One airframe's finite-time autopilot process (iceoryx2)"
)]
struct Args {
    /// Airframe index (0-based).
    #[arg(long)]
    airframe: usize,
    /// Number of airframes of the run.
    #[arg(long)]
    airframes: usize,
    /// Run prefix of the service names (also HELI_PREFIX).
    #[arg(long, env = "HELI_PREFIX", default_value = "main")]
    prefix: String,
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    mode: Mode,
    /// Real-time mode: wake on an own timer or on the plant's state event.
    #[arg(long, value_enum, default_value_t = Wake::Timer)]
    wake: Wake,
    /// Autopilot TOML configuration (law, gains, rates); default: extended law, tuned gains, 1 kHz / 250 Hz.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Timer wake: phase after the plant's tick (µs); default: 100 µs plus `--phase-step-us` per
    /// airframe ahead of this one on its core.
    #[arg(long)]
    phase_us: Option<u64>,
    /// Timer wake: default phase step between the airframes that share a core (µs; capped so the last
    /// one wakes by 0.9 of the period).
    #[arg(long, default_value_t = DEFAULT_PHASE_STEP_US)]
    phase_step_us: u64,
    /// Cores the stack runs on (for the default phase).
    #[arg(long, default_value_t = 2)]
    cores: usize,
    /// CPU core to pin the real-time thread to.
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO priority of the real-time thread (real-time mode; 0 = SCHED_OTHER).
    #[arg(long, default_value_t = 70)]
    fifo_priority: i32,
    /// Do not mlockall.
    #[arg(long)]
    no_mlock: bool,
    /// Real time: hold /dev/cpu_dma_latency at 0 while running, so idle CPUs poll instead of halting
    /// (on a VM a halted vCPU is rescheduled by the host, which adds tens of µs to every wake-up and
    /// ms-long stalls; docs/latency.md). Falls back with a message where it is not permitted.
    #[arg(long)]
    cpu_dma_latency_zero: bool,
    /// Output directory for ap<I>.csv, autopilot-<I>.hlog and ap<I>-summary.json.
    #[arg(long)]
    out: Option<PathBuf>,
    /// How long to wait for the plan (s).
    #[arg(long, default_value_t = 60.0)]
    plan_timeout: f64,
}

/// A flight record for the CSV writer (50 Hz).
#[derive(Clone, Copy)]
struct FlightRec {
    t_s: f64,
    r: [f64; 3],
    p: [f64; 3],
    theta: [f64; 3],
    u: [f64; 4],
    flags: u32,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("autopilot: error: {e}");
            ExitCode::from(1)
        }
    }
}

/// Most states the autopilot catches up on after a stall (the own subscriber's buffer).
const PENDING: usize = 8;
/// Shortest time between two listings of the plant's node when the state is stale (ms). The answer
/// only decides when to exit (the stale state itself already holds attitude level), so it need not
/// come at the plant's 10 ms: at 20 airframes, 100 Hz listings from every autopilot under load took
/// 8 % of the machine.
const PLANT_POKE_MIN_MS: u64 = 250;
/// Default timer-wake phase step between airframes on one core (µs). At 40 µs the airframes queued
/// behind each other (wake lateness p50 66-182 µs); at 80 µs they do not in the common case, and at
/// 5 airframes per core the state is read at most 100 + 4 · 80 µs after the plant's tick
/// (docs/latency.md).
const DEFAULT_PHASE_STEP_US: u64 = 80;

type Sub = iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, AirframeStateSample, ()>;
type CmdPub = iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, ActuatorCommandSample, ()>;
type StatusPub = iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, StatusSample, ()>;
type Notifier = iceoryx2::port::notifier::Notifier<iceoryx2::prelude::ipc::Service>;
type Listener = iceoryx2::port::listener::Listener<iceoryx2::prelude::ipc::Service>;

fn run(args: Args) -> Result<(), String> {
    shutdown::install().map_err(|e| e.to_string())?;
    let me = args.airframe;
    let n = args.airframes;
    let svc = StackServices::new(&args.prefix, n).map_err(|e| e.to_string())?;
    if me >= n {
        return Err(format!("--airframe = {me}: must be below --airframes = {n}"));
    }
    if args.cores == 0 {
        return Err("--cores = 0: must be at least 1".into());
    }
    let cfg = match &args.config {
        Some(p) => AutopilotConfig::load(p).map_err(|e| e.to_string())?,
        None => AutopilotConfig::default(),
    };
    let tag = format!("autopilot {me}");
    let node = services::create_node(&services::autopilot_node_name(&args.prefix, me)).map_err(|e| e.to_string())?;
    let port_err = |s: String, e: &dyn std::fmt::Debug| format!("{s}: port: {e:?}");

    // Ports before the plan, so the first state (lock-step step 0) reaches us.
    let mut state_f = Vec::with_capacity(n);
    let mut subs: Vec<Sub> = Vec::with_capacity(n);
    for j in 0..n {
        let f = svc.state(&node, j).map_err(|e| e.to_string())?;
        subs.push(
            f.subscriber_builder()
                .buffer_size(if j == me { PENDING } else { 2 })
                .create()
                .map_err(|e| port_err(svc.name("state"), &e))?,
        );
        state_f.push(f);
    }
    let ready_f = svc.state_ready(&node, me).map_err(|e| e.to_string())?;
    let ready: Listener = ready_f
        .listener_builder()
        .create()
        .map_err(|e| port_err(svc.name("state_ready"), &e))?;
    let cmd_f = svc.command(&node, me).map_err(|e| e.to_string())?;
    let cmd_pub: CmdPub = cmd_f
        .publisher_builder()
        .max_loaned_samples(1)
        .create()
        .map_err(|e| port_err(svc.name("cmd"), &e))?;
    let cmd_ready_f = svc.command_ready(&node).map_err(|e| e.to_string())?;
    let cmd_ready: Notifier = cmd_ready_f
        .notifier_builder()
        .create()
        .map_err(|e| port_err(svc.name("cmd_ready"), &e))?;
    let status_f = svc.status(&node).map_err(|e| e.to_string())?;
    let status_pub: StatusPub = status_f
        .publisher_builder()
        .create()
        .map_err(|e| port_err(svc.name("status"), &e))?;

    let (_, plan) = services::receive_plan(
        &node,
        &svc,
        Duration::from_secs_f64(args.plan_timeout),
        &shutdown::requested,
    )
    .map_err(|e| e.to_string())?;
    let traj = plan.trajectories[me].clone();
    let goal = Vector3::from(traj.sample(traj.tf_s() + 1.0).p_ned);

    if let Some(d) = &args.out {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let latency = match &args.out {
        Some(d) => {
            let c = LoggerConfig {
                comment: format!("autopilot airframe {me}, mode {:?}, wake {:?}", args.mode, args.wake),
                ..LoggerConfig::default()
            };
            Some(LatencyLogger::start(d.join(format!("autopilot-{me}.hlog")), c).map_err(|e| e.to_string())?)
        }
        None => None,
    };
    let (flight_tx, flight_rx) = bounded::<FlightRec>(8_192);
    let writer = spawn_writer(flight_rx, args.out.as_ref().map(|d| d.join(format!("ap{me}.csv"))))?;
    // The plant's liveness only decides when to exit: a slow routine poll, poked when the state is stale.
    let watch = PeerWatch::spawn_with(
        vec![services::plant_node_name(&args.prefix)],
        Duration::from_secs(2),
        Duration::from_millis(PLANT_POKE_MIN_MS),
    )
    .map_err(|e| format!("peer watch: {e}"))?;

    let rt_opts = RtOptions::control_loop(
        args.core,
        args.mode == Mode::Realtime,
        args.fifo_priority,
        !args.no_mlock,
        args.cpu_dma_latency_zero,
    );
    let rt_report = rt::apply(&rt_opts);
    eprintln!(
        "{tag}: plan received (t_f = {:.3} s); mode {:?}, wake {:?}; {rt_report}",
        plan.tf_s, args.mode, args.wake
    );

    let period_ns = (cfg.rates.inner_dt_s() * 1e9).round() as u64;
    let mut lp = Loop {
        me,
        ap: Autopilot::new(&cfg, HeliParams::table1()),
        traj,
        subs,
        cmd_pub,
        cmd_ready,
        status_pub,
        rec: latency.as_ref().map(|(_, r)| r.clone()),
        flight: flight_tx,
        neighbors: vec![Vector3::zeros(); n - 1],
        neighbor_seen: vec![false; n],
        neighbor_step: vec![0; n],
        lockstep: args.mode == Mode::Lockstep,
        last: None,
        pending: [AirframeStateSample::default(); PENDING],
        last_rx_ns: 0,
        cmd_seq: 0,
        seq: SeqCheck::default(),
        steps: 0,
        degraded_steps: 0,
        no_new_state: 0,
        deadline_misses: 0,
        ended: false,
        wall_start: Instant::now(),
    };
    let reason = match (args.mode, args.wake) {
        (Mode::Lockstep, _) | (Mode::Realtime, Wake::Event) => {
            lp.run_event(&ready, &watch, args.mode == Mode::Realtime)
        }
        (Mode::Realtime, Wake::Timer) => {
            let phase_ns = match args.phase_us {
                Some(u) => u * 1_000,
                None => timer_phase_ns(me, n, args.cores, period_ns, args.phase_step_us * 1_000),
            };
            lp.run_timer(&watch, period_ns, phase_ns % period_ns)
        }
    };
    let wall_s = lp.wall_start.elapsed().as_secs_f64();
    // A last heartbeat that says this autopilot stops on purpose (monitors do not call it silent).
    lp.send_status(lp.last.map(|s| s.step_index).unwrap_or(0), StatusMode::Stopping);
    drop(rt_report);
    let final_err = lp.last.map(|s| (Vector3::from(s.p_ned_m) - goal).norm());
    let summary = serde_json::json!({
        "airframe": me,
        "mode": format!("{:?}", args.mode).to_lowercase(),
        "wake": format!("{:?}", args.wake).to_lowercase(),
        "end_reason": reason,
        "steps": lp.steps,
        "degraded_steps": lp.degraded_steps,
        "ticks_without_new_state": lp.no_new_state,
        "deadline_misses": lp.deadline_misses,
        "state_seq_missing": lp.seq.missing,
        "state_seq_out_of_order": lp.seq.out_of_order,
        "states_received": lp.seq.received,
        "commands_sent": lp.cmd_seq,
        "final_pos_err_m": final_err,
        "wall_time_s": wall_s,
        "latency_records_dropped": lp.rec.as_ref().map(|r| r.dropped()),
    });
    let Loop {
        flight,
        rec,
        subs,
        cmd_pub,
        cmd_ready,
        status_pub,
        ..
    } = lp;
    drop(flight);
    drop(rec);
    writer.join().map_err(|_| "writer thread panicked".to_string())??;
    if let Some((l, _)) = latency {
        l.stop().map_err(|e| e.to_string())?;
    }
    if let Some(d) = &args.out {
        let p = d.join(format!("ap{me}-summary.json"));
        std::fs::write(&p, serde_json::to_string_pretty(&summary).unwrap_or_default())
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    eprintln!(
        "{tag}: end ({reason}) after {} steps; state seq gaps {}",
        summary["steps"], summary["state_seq_missing"]
    );
    drop((subs, cmd_pub, cmd_ready, status_pub, ready));
    drop((state_f, ready_f, cmd_f, cmd_ready_f, status_f, watch));
    drop(node);
    Ok(())
}

/// The real-time loop's state; everything allocated before the loop starts.
struct Loop {
    me: usize,
    ap: Autopilot,
    traj: Trajectory,
    subs: Vec<Sub>,
    cmd_pub: CmdPub,
    cmd_ready: Notifier,
    status_pub: StatusPub,
    rec: Option<Recorder>,
    flight: Sender<FlightRec>,
    /// Latest positions of the other airframes (index j for j < me, j-1 above).
    neighbors: Vec<Vector3<f64>>,
    neighbor_seen: Vec<bool>,
    /// Step index of each neighbour's newest state.
    neighbor_step: Vec<u64>,
    /// Lock-step: use the neighbours' states of exactly the own state's step (deterministic).
    lockstep: bool,
    last: Option<AirframeStateSample>,
    /// States received since the last step, oldest first.
    pending: [AirframeStateSample; PENDING],
    last_rx_ns: u64,
    cmd_seq: u64,
    seq: SeqCheck,
    steps: u64,
    degraded_steps: u64,
    no_new_state: u64,
    deadline_misses: u64,
    ended: bool,
    wall_start: Instant,
}

fn to_state(s: &AirframeStateSample) -> State {
    State {
        p_ned: Vector3::from(s.p_ned_m),
        v_ned: Vector3::from(s.v_ned_m_s),
        theta_rad: Vector3::from(s.theta_rad),
        omega_rad_s: Vector3::from(s.omega_rad_s),
    }
}

impl Loop {
    /// Publishes a heartbeat (no allocation, no blocking: a copy into shared memory).
    fn send_status(&self, step_index: u64, mode: StatusMode) {
        let _ = self.status_pub.send_copy(StatusSample {
            seq: StatusSample::heartbeat_seq(self.steps, mode),
            t_publish_ns: monotonic_ns(),
            step_index,
            deadline_misses: self.deadline_misses,
            dead_mask: 0,
            source: StatusSource::Autopilot as u32,
            airframe: self.me as u32,
            mode: mode as u32,
            reserved: 0,
        });
    }

    fn record(&self, m: MetricId, v: u64) {
        if let Some(r) = &self.rec {
            r.record(m, v);
        }
    }

    /// Drains the own state subscriber into `pending`, oldest first (at most `PENDING` kept). Returns the
    /// number of new states. Every one is then stepped in order: the controller's filters and observers
    /// assume one inner period per step, so after a stall it catches up on the states it missed instead
    /// of treating a jump of several plant steps as one.
    fn take_own_states(&mut self) -> usize {
        let mut n = 0;
        while let Ok(Some(s)) = self.subs[self.me].receive() {
            let v = *s.payload();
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
            let now = monotonic_ns();
            let v = self.pending[n - 1];
            self.record(MetricId::StateAge, now.saturating_sub(v.t_publish_ns));
            if v.flags & STATE_FLAG_END != 0 {
                self.ended = true;
            }
            self.last_rx_ns = now;
        }
        n
    }

    /// Steps the controller on each of the `n` pending states, in order.
    fn control_pending(&mut self, n: usize) {
        for k in 0..n {
            self.last = Some(self.pending[k]);
            self.control(false);
        }
    }

    /// Drains the neighbours' subscribers into `neighbors` (newest position of each).
    fn update_neighbors(&mut self) {
        for j in 0..self.subs.len() {
            if j == self.me {
                continue;
            }
            let k = if j < self.me { j } else { j - 1 };
            while let Ok(Some(s)) = self.subs[j].receive() {
                self.neighbors[k] = Vector3::from(s.payload().p_ned_m);
                self.neighbor_step[j] = s.payload().step_index;
                self.neighbor_seen[j] = true;
            }
        }
    }

    /// Lock-step: the plant publishes every airframe's state of step `k` before it wakes anyone, but a
    /// poll timeout can wake us between two of those publishes; wait (briefly) for the rest so the
    /// neighbour positions are those of step `k` on every run.
    fn neighbors_of_step(&mut self, k: u64) {
        loop {
            self.update_neighbors();
            let behind =
                (0..self.subs.len()).any(|j| j != self.me && (!self.neighbor_seen[j] || self.neighbor_step[j] < k));
            if !behind || shutdown::requested() {
                return;
            }
            std::thread::yield_now();
        }
    }

    /// One control step on the newest state (or level hold when `degraded`); publishes the command.
    fn control(&mut self, degraded: bool) {
        let Some(s) = self.last else { return };
        let x = to_state(&s);
        // Neighbours enter only the outer loop (the collision potential, eq. 20-21): read them at its
        // rate. Reading 19 subscribers at 1 kHz was 15 % of the stack's CPU at 20 airframes.
        let outer = !degraded && self.ap.outer_due();
        if outer {
            if self.lockstep {
                self.neighbors_of_step(s.step_index);
            } else {
                self.update_neighbors();
            }
        }
        let r = self.traj.sample(s.sim_time_s);
        let u: Command = if degraded {
            self.degraded_steps += 1;
            let t0 = monotonic_ns();
            let u = self.ap.hold_level(&x);
            self.record(MetricId::InnerCompute, monotonic_ns().saturating_sub(t0));
            u
        } else {
            if outer {
                let all_seen = self.neighbor_seen.iter().enumerate().all(|(j, v)| *v || j == self.me);
                let neighbors: &[Vector3<f64>] = if all_seen { &self.neighbors } else { &[] };
                let t0 = monotonic_ns();
                self.ap.step_outer(&x, &r, neighbors);
                self.record(MetricId::OuterCompute, monotonic_ns().saturating_sub(t0));
            }
            let t0 = monotonic_ns();
            let u = self.ap.step_inner(&x, &r);
            self.record(MetricId::InnerCompute, monotonic_ns().saturating_sub(t0));
            u
        };
        let flags = if degraded { CMD_FLAG_HOLD_LEVEL } else { 0 };
        let c = ActuatorCommandSample {
            seq: self.cmd_seq,
            step_index: s.step_index,
            t_publish_ns: monotonic_ns(),
            state_seq: s.seq,
            state_t_sample_ns: s.t_sample_ns,
            airframe: self.me as u32,
            flags,
            u_rad: u.as_array(),
        };
        let _ = self.cmd_pub.send_copy(c);
        let _ = self.cmd_ready.notify();
        self.cmd_seq += 1;
        self.steps += 1;
        if self.steps.is_multiple_of(20) {
            let _ = self.flight.try_send(FlightRec {
                t_s: s.sim_time_s,
                r: r.p_ned,
                p: s.p_ned_m,
                theta: s.theta_rad,
                u: u.as_array(),
                flags,
            });
        }
        if self.steps.is_multiple_of(HEARTBEAT_EVERY_STEPS) {
            let mode = if degraded {
                StatusMode::Degraded
            } else {
                StatusMode::Running
            };
            self.send_status(s.step_index, mode);
        }
    }

    /// Event wake: one command per state the plant announces. In real time a state older than
    /// `STATE_STALE_NS` switches to level hold on the last state, every 1 ms, until states return.
    fn run_event(&mut self, ready: &Listener, watch: &PeerWatch, realtime: bool) -> &'static str {
        let wait = if realtime {
            Duration::from_millis(1)
        } else {
            Duration::from_millis(10)
        };
        loop {
            let _ = ready.timed_wait(|_| {}, wait);
            let n = self.take_own_states();
            if n > 0 {
                if self.ended {
                    return "end of run";
                }
                self.control_pending(n);
            } else if self.last.is_some() && monotonic_ns().saturating_sub(self.last_rx_ns) > STATE_STALE_NS {
                watch.poke();
                if realtime {
                    self.control(true);
                }
            }
            if shutdown::requested() {
                return "terminated";
            }
            if watch.state(0) == PeerState::Dead {
                return "plant gone";
            }
        }
    }

    /// Timer wake on the plant's period grid shifted by `phase_ns`.
    fn run_timer(&mut self, watch: &PeerWatch, period_ns: u64, phase_ns: u64) -> &'static str {
        let start = (monotonic_ns() / period_ns + 2) * period_ns + phase_ns;
        let Ok(mut timer) = Periodic::new(period_ns, start) else {
            return "bad period";
        };
        loop {
            let tick = timer.wait();
            self.record(MetricId::WakeLateness, tick.lateness_ns);
            if tick.missed > 0 {
                self.deadline_misses += tick.missed;
                if let Some(r) = &self.rec {
                    r.record_n(
                        MetricId::DeadlineMiss,
                        tick.lateness_ns,
                        tick.missed.min(u32::MAX as u64) as u32,
                    );
                }
            }
            let n = self.take_own_states();
            if n > 0 {
                if self.ended {
                    return "end of run";
                }
                self.control_pending(n);
            } else if self.last.is_some() {
                if monotonic_ns().saturating_sub(self.last_rx_ns) > STATE_STALE_NS {
                    watch.poke();
                    self.control(true);
                } else {
                    self.no_new_state += 1;
                }
            }
            if shutdown::requested() {
                return "terminated";
            }
            if watch.state(0) == PeerState::Dead {
                return "plant gone";
            }
        }
    }
}

/// The CSV writer thread.
fn spawn_writer(
    rx: Receiver<FlightRec>,
    path: Option<PathBuf>,
) -> Result<std::thread::JoinHandle<Result<(), String>>, String> {
    let mut file = match &path {
        Some(p) => Some(std::io::BufWriter::new(
            std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()))?,
        )),
        None => None,
    };
    std::thread::Builder::new()
        .name("ap-writer".into())
            .stack_size(256 * 1024)
        .spawn(move || {
            let _ = rt::run_as_normal_thread();
            let err = |e: std::io::Error| format!("{}: {e}", path.as_ref().map(|p| p.display().to_string()).unwrap_or_default());
            if let Some(f) = file.as_mut() {
                writeln!(f, "t_s,ref_n_m,ref_e_m,ref_d_m,n_m,e_m,d_m,err_m,phi_rad,theta_rad,psi_rad,col_rad,lon_rad,lat_rad,ped_rad,flags")
                    .map_err(err)?;
            }
            for r in rx.iter() {
                if let Some(f) = file.as_mut() {
                    let e = ((r.p[0] - r.r[0]).powi(2) + (r.p[1] - r.r[1]).powi(2) + (r.p[2] - r.r[2]).powi(2)).sqrt();
                    writeln!(
                        f,
                        "{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{e:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{}",
                        r.t_s, r.r[0], r.r[1], r.r[2], r.p[0], r.p[1], r.p[2], r.theta[0], r.theta[1], r.theta[2], r.u[0], r.u[1], r.u[2], r.u[3], r.flags
                    )
                    .map_err(err)?;
                }
            }
            if let Some(f) = file.as_mut() {
                f.flush().map_err(err)?;
            }
            Ok(())
        })
        .map_err(|e| format!("writer thread: {e}"))
}
