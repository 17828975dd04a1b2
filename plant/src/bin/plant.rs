//! `plant`: the emulator process. Steps every airframe of the formation at a fixed rate, publishes each
//! airframe's state on `heli/<prefix>/af<I>/state`, and applies the latest command of each from
//! `af<I>/cmd` (service scheme: `ipc_types::services`).
//!
//! ```text
//! plant --prefix P --airframes N [--mode lockstep|realtime] [--rate-hz 1000] [--config plant.toml]
//!       [--duration S] [--hover S] [--reach-tol-m 0.1] [--out DIR] [--core C] [--fifo-priority P]
//!       [--no-mlock] [--cpu-dma-latency-zero] [--notify] [--plan-timeout S]
//! ```
//!
//! * **Lock-step** (`--mode lockstep`, deterministic, used by the tests): step k is taken only once every
//!   live autopilot's command for step k has arrived; the plant wakes each autopilot on
//!   `af<I>/state_ready` and is woken on `cmd_ready`. Host stalls slow the run but cannot change it.
//! * **Real time** (`--mode realtime`): an absolute CLOCK_MONOTONIC deadline every `1/rate` s; at each
//!   tick the plant latches the newest command of each airframe (zero-order hold), steps, publishes.
//!   Between ticks it latches commands as they arrive (woken by `cmd_ready`), and records sense-to-actuate
//!   as latch time − sample time of the state the command came from (docs/latency.md; `baseline-udp`
//!   measures the same over UDP).
//!   Missed deadlines are counted, and up to 5 of the steps they stand for are still integrated so plant
//!   time follows CLOCK_MONOTONIC over short overruns (a longer gap is a host stall of the emulator, not
//!   flight time; plant time slips instead). With `--notify` it also signals `state_ready` (autopilots run with
//!   `--wake event`).
//!
//! Safe state (times documented in `ipc_types::supervision`): a command older than 5 ms is applied as
//! *held*; older than 100 ms it is replaced by zero deviation (trim). A dead autopilot (iceoryx2 node
//! state, listed as soon as its command is 5 ms late) is reported on standard error and in the summary, and its airframe keeps
//! being simulated and published on the held-then-trim command while the others fly on.
//!
//! The run ends at `--duration` (plant time, default t_f + 40 s), or once every airframe with a live
//! autopilot has stayed within `--reach-tol-m` of its goal for `--hover` seconds after the plan's t_f, or on
//! SIGINT/SIGTERM. The last published states carry `STATE_FLAG_END` so the autopilots stop too. With
//! `--out DIR` the plant writes `plant.csv` (50 Hz), `plant-summary.json` and the HdrHistogram interval log
//! `plant.hlog`.
//!
//! The real-time thread allocates nothing after start-up: flight records and events go to a logger
//! thread over bounded crossbeam channels (`try_send`).

use clap::{Parser, ValueEnum};
use crossbeam::channel::{bounded, Receiver, Sender};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::FileDescriptorBased;
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId, Recorder};
use ipc_types::rt::{self, RtOptions};
use ipc_types::samples::*;
use ipc_types::services::{self, StackServices};
use ipc_types::shutdown;
use ipc_types::supervision::{
    min_separation, Applied, CommandHold, HoldPolicy, PeerState, PeerWatch, SeqCheck, LOCKSTEP_CMD_TIMEOUT_MS,
};
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::{Command, Fleet, PlantConfig};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Real time: the plant stops waiting for commands this long before its next deadline (ns), leaving
/// the rest of the period to the absolute-deadline sleep.
const CMD_WAIT_MARGIN_NS: u64 = 30_000;

/// Real time: most skipped periods the plant integrates after a missed deadline.
const MAX_CATCH_UP_STEPS: u64 = 5;

/// Time an autopilot gets to answer its first state (process start, plan reception) (s).
const STARTUP_TIMEOUT_S: u64 = 30;
/// Lock-step: how often the current step's state is sent again to an autopilot still starting.
const RESEND_EVERY: Duration = Duration::from_millis(100);

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Mode {
    Lockstep,
    Realtime,
}

#[derive(Parser, Debug)]
#[command(
    name = "plant",
    about = "6-DOF helicopter emulator process of the flight stack (iceoryx2)"
)]
struct Args {
    /// Run prefix of the service names (also HELI_PREFIX).
    #[arg(long, env = "HELI_PREFIX", default_value = "main")]
    prefix: String,
    /// Number of airframes of the run (must match the plan).
    #[arg(long)]
    airframes: usize,
    #[arg(long, value_enum, default_value_t = Mode::Realtime)]
    mode: Mode,
    /// Plant step rate (Hz); the autopilots' inner rate.
    #[arg(long, default_value_t = 1000)]
    rate_hz: u32,
    /// Plant TOML configuration (bias, disturbance, limits, substeps); default: nominal, no disturbance.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Longest run in plant time (s); default t_f + 40 s.
    #[arg(long)]
    duration: Option<f64>,
    /// Hover after the formation is reached (s).
    #[arg(long, default_value_t = 3.0)]
    hover: f64,
    /// Distance to the goal at which an airframe counts as arrived (m).
    #[arg(long, default_value_t = 0.1)]
    reach_tol_m: f64,
    /// Output directory for plant.csv, plant-summary.json and plant.hlog.
    #[arg(long)]
    out: Option<PathBuf>,
    /// CPU core to pin the real-time thread to.
    #[arg(long)]
    core: Option<usize>,
    /// SCHED_FIFO priority of the real-time thread (real-time mode; 0 = SCHED_OTHER).
    #[arg(long, default_value_t = 80)]
    fifo_priority: i32,
    /// Do not mlockall.
    #[arg(long)]
    no_mlock: bool,
    /// Real time: hold /dev/cpu_dma_latency at 0 while running, so idle CPUs poll instead of halting
    /// (on a VM a halted vCPU is rescheduled by the host, which adds tens of µs to every wake-up and
    /// ms-long stalls; docs/latency.md). Falls back with a message where it is not permitted.
    #[arg(long)]
    cpu_dma_latency_zero: bool,
    /// Real-time mode: signal `state_ready` after each publish (for autopilots run with `--wake event`).
    #[arg(long)]
    notify: bool,
    /// How long to wait for the plan (s).
    #[arg(long, default_value_t = 60.0)]
    plan_timeout: f64,
}

/// What the real-time thread hands to the logger thread.
#[derive(Clone, Copy)]
enum LogMsg {
    /// One airframe's state at plant time `t_s` (50 Hz).
    State {
        t_s: f64,
        airframe: u32,
        p: [f64; 3],
        v: [f64; 3],
        theta: [f64; 3],
        u: [f64; 4],
        flags: u32,
    },
    /// An autopilot was found dead.
    Dead {
        airframe: u32,
        t_s: f64,
        step: u64,
        waited_ms: f64,
        how: DeadHow,
    },
    /// An airframe's command source changed (fresh → held → trim).
    Source { airframe: u32, t_s: f64, applied: Applied },
}

#[derive(Clone, Copy, Debug)]
enum DeadHow {
    NodeState,
    LockstepTimeout,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plant: error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(args: Args) -> Result<(), String> {
    shutdown::install().map_err(|e| e.to_string())?;
    if args.rate_hz == 0 || args.rate_hz > 10_000 {
        return Err(format!("--rate-hz = {}: must be in 1..=10000", args.rate_hz));
    }
    if !(args.hover.is_finite() && args.hover >= 0.0) {
        return Err(format!("--hover = {}: must be finite and >= 0", args.hover));
    }
    if !(args.reach_tol_m.is_finite() && args.reach_tol_m > 0.0) {
        return Err(format!("--reach-tol-m = {}: must be finite and > 0", args.reach_tol_m));
    }
    let cfg = match &args.config {
        Some(p) => PlantConfig::load(p).map_err(|e| e.to_string())?,
        None => PlantConfig::default(),
    };
    let svc = StackServices::new(&args.prefix, args.airframes).map_err(|e| e.to_string())?;
    let n = args.airframes;
    let node = services::create_node(&services::plant_node_name(&args.prefix)).map_err(|e| e.to_string())?;

    // Ports first (so autopilots that start early find the services), then the plan.
    let mut state_pubs = Vec::with_capacity(n);
    let mut state_ready = Vec::with_capacity(n);
    let mut cmd_subs = Vec::with_capacity(n);
    let mut factories_s = Vec::with_capacity(n);
    let mut factories_c = Vec::with_capacity(n);
    let mut factories_e = Vec::with_capacity(n);
    let port_err = |s: &str, e: &dyn std::fmt::Debug| format!("{}: port: {e:?}", svc.name(s));
    for i in 0..n {
        let fs = svc.state(&node, i).map_err(|e| e.to_string())?;
        state_pubs.push(
            fs.publisher_builder()
                .max_loaned_samples(1)
                .create()
                .map_err(|e| port_err("state", &e))?,
        );
        let fe = svc.state_ready(&node, i).map_err(|e| e.to_string())?;
        state_ready.push(
            fe.notifier_builder()
                .create()
                .map_err(|e| port_err("state_ready", &e))?,
        );
        let fc = svc.command(&node, i).map_err(|e| e.to_string())?;
        cmd_subs.push(
            fc.subscriber_builder()
                .buffer_size(4)
                .create()
                .map_err(|e| port_err("cmd", &e))?,
        );
        factories_s.push(fs);
        factories_c.push(fc);
        factories_e.push(fe);
    }
    let cmd_ready_f = svc.command_ready(&node).map_err(|e| e.to_string())?;
    let cmd_ready = cmd_ready_f
        .listener_builder()
        .create()
        .map_err(|e| port_err("cmd_ready", &e))?;
    let status_f = svc.status(&node).map_err(|e| e.to_string())?;
    let status_pub = status_f
        .publisher_builder()
        .create()
        .map_err(|e| port_err("status", &e))?;

    eprintln!("plant: waiting for the plan on {}", svc.name("plan"));
    let (_, plan) = services::receive_plan(
        &node,
        &svc,
        Duration::from_secs_f64(args.plan_timeout),
        &shutdown::requested,
    )
    .map_err(|e| e.to_string())?;
    let dt_s = 1.0 / args.rate_hz as f64;
    let starts: Vec<Vector3<f64>> = plan
        .trajectories
        .iter()
        .map(|t| Vector3::from(t.sample(t.t0_s()).p_ned))
        .collect();
    let goals: Vec<Vector3<f64>> = plan
        .trajectories
        .iter()
        .map(|t| Vector3::from(t.sample(t.tf_s() + 1.0).p_ned))
        .collect();
    let duration_s = args.duration.unwrap_or(plan.tf_s + 40.0);
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(format!("--duration = {duration_s}: must be finite and > 0"));
    }
    let max_steps = (duration_s / dt_s).round() as u64;
    let mut fleet = Fleet::new(&cfg, &starts, dt_s);
    eprintln!(
        "plant: plan received: {n} airframes, t_f = {:.3} s; mode {:?}, {} Hz, run up to {duration_s:.1} s",
        plan.tf_s, args.mode, args.rate_hz
    );

    // Non-real-time side: latency log, flight log, events.
    if let Some(d) = &args.out {
        std::fs::create_dir_all(d).map_err(|e| format!("{}: {e}", d.display()))?;
    }
    let latency = match &args.out {
        Some(d) => {
            let c = LoggerConfig {
                comment: format!("plant, {n} airframes, mode {:?}", args.mode),
                ..LoggerConfig::default()
            };
            let (l, r) = LatencyLogger::start(d.join("plant.hlog"), c).map_err(|e| e.to_string())?;
            Some((l, r))
        }
        None => None,
    };
    let recorder: Option<Recorder> = latency.as_ref().map(|(_, r)| r.clone());
    let (log_tx, log_rx) = bounded::<LogMsg>(16_384);
    let logger = spawn_logger(log_rx, args.out.clone())?;
    let watch = PeerWatch::spawn((0..n).map(|i| services::autopilot_node_name(&args.prefix, i)).collect())
        .map_err(|e| format!("peer watch thread: {e}"))?;

    // Real-time set-up (after every thread that must stay SCHED_OTHER was spawned).
    let rt_opts = RtOptions::control_loop(
        args.core,
        args.mode == Mode::Realtime,
        args.fifo_priority,
        !args.no_mlock,
        args.cpu_dma_latency_zero,
    );
    let rt_report = rt::apply(&rt_opts);
    eprintln!("plant: {rt_report}");
    let rt_text = rt_report.to_string();

    let mut st = LoopState {
        n,
        holds: vec![CommandHold::default(); n],
        applied: vec![Applied::None; n],
        dead: vec![false; n],
        seq_checks: vec![SeqCheck::default(); n],
        stale_cmds: 0,
        held_episodes: 0,
        positions: vec![[0.0; 3]; n],
        min_sep: (f64::INFINITY, 0, 0, 0.0),
        state_seq: 0,
        cmds: vec![Command::default(); n],
        got: vec![false; n],
        deadline_misses: 0,
        reached_at_s: None,
        hover_s: args.hover,
        reach_tol_m: args.reach_tol_m,
        goals: goals.clone(),
        tf_s: plan.tf_s,
        log_every: (args.rate_hz / 50).max(1) as u64,
        policy: HoldPolicy::default(),
        dead_reports: Vec::with_capacity(n),
    };
    let wall_start = Instant::now();
    let end_reason = match args.mode {
        Mode::Lockstep => run_lockstep(
            &mut fleet,
            &mut st,
            max_steps,
            &state_pubs,
            &state_ready,
            &cmd_subs,
            &cmd_ready,
            &watch,
            &log_tx,
            &status_pub,
        ),
        Mode::Realtime => run_realtime(
            &mut fleet,
            &mut st,
            max_steps,
            &state_pubs,
            &state_ready,
            &cmd_subs,
            &cmd_ready,
            &watch,
            &log_tx,
            &status_pub,
            recorder.as_ref(),
            args.notify,
        ),
    };
    let wall_s = wall_start.elapsed().as_secs_f64();
    // Tell the autopilots the run is over: a final state with STATE_FLAG_END, woken as usual.
    publish_states(&fleet, &mut st, &state_pubs, STATE_FLAG_END);
    for r in &state_ready {
        let _ = r.notify();
    }
    send_status(&status_pub, &st, fleet.step_index, StatusMode::Stopping);
    drop(rt_report);
    drop(log_tx);
    let flight_log = logger.join().map_err(|_| "logger thread panicked".to_string())??;
    let latency_summary = match latency {
        Some((l, _)) => Some(l.stop().map_err(|e| e.to_string())?),
        None => None,
    };

    let final_err: Vec<f64> = fleet
        .airframes
        .iter()
        .zip(&goals)
        .map(|(a, g)| (a.state.p_ned - g).norm())
        .collect();
    let summary = serde_json::json!({
        "mode": format!("{:?}", args.mode).to_lowercase(),
        "rt": rt_text,
        "prefix": args.prefix,
        "airframes": n,
        "rate_hz": args.rate_hz,
        "planned_tf_s": plan.tf_s,
        "end_reason": end_reason,
        "steps": fleet.step_index,
        "plant_time_s": fleet.t_s,
        "wall_time_s": wall_s,
        "formation_reached_at_s": st.reached_at_s,
        "final_pos_err_m": final_err,
        "final_p_ned_m": fleet.airframes.iter().map(|a| [a.state.p_ned.x, a.state.p_ned.y, a.state.p_ned.z]).collect::<Vec<_>>(),
        "final_state_bits": fleet.airframes.iter().map(|a| {
            let s = &a.state;
            [s.p_ned, s.v_ned, s.theta_rad, s.omega_rad_s].iter().flat_map(|v| v.iter().map(|x| format!("{:016x}", x.to_bits()))).collect::<Vec<_>>().join("")
        }).collect::<Vec<_>>(),
        "min_separation_m": st.min_sep.0,
        "min_separation_pair": [st.min_sep.1, st.min_sep.2],
        "min_separation_t_s": st.min_sep.3,
        "deadline_misses": st.deadline_misses,
        "stale_commands_ignored": st.stale_cmds,
        "held_command_episodes": st.held_episodes,
        "cmd_seq_missing": st.seq_checks.iter().map(|s| s.missing).collect::<Vec<_>>(),
        "cmd_seq_out_of_order": st.seq_checks.iter().map(|s| s.out_of_order).collect::<Vec<_>>(),
        "cmds_received": st.seq_checks.iter().map(|s| s.received).collect::<Vec<_>>(),
        "dead_autopilots": st.dead_reports.iter().map(|d| serde_json::json!({
            "airframe": d.0, "t_s": d.1, "step": d.2, "detected_after_ms": d.3, "how": format!("{:?}", d.4),
        })).collect::<Vec<_>>(),
        "flight_log_rows": flight_log,
        "latency_log": latency_summary.as_ref().map(|s| s.path.display().to_string()),
        "latency_records_dropped": latency_summary.as_ref().map(|s| s.dropped),
        "hold_policy_ms": [st.policy.stale_after_ns as f64 * 1e-6, st.policy.hold_max_ns as f64 * 1e-6],
    });
    if let Some(d) = &args.out {
        let p = d.join("plant-summary.json");
        std::fs::write(&p, serde_json::to_string_pretty(&summary).unwrap_or_default())
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    eprintln!(
        "plant: end ({end_reason}) after {} steps, plant time {:.3} s in {wall_s:.2} s wall; min separation {:.3} m; max final error {:.4} m",
        fleet.step_index,
        fleet.t_s,
        st.min_sep.0,
        final_err.iter().cloned().fold(0.0, f64::max)
    );
    // Ports, services and the node drop here, removing their shared-memory files.
    drop((state_pubs, state_ready, cmd_subs, cmd_ready, status_pub));
    drop((factories_s, factories_c, factories_e, cmd_ready_f, status_f, watch));
    drop(node);
    Ok(())
}

/// Everything the loop keeps, allocated before the loop starts.
struct LoopState {
    n: usize,
    holds: Vec<CommandHold>,
    applied: Vec<Applied>,
    dead: Vec<bool>,
    seq_checks: Vec<SeqCheck>,
    stale_cmds: u64,
    /// Times an airframe's command went from fresh to held.
    held_episodes: u64,
    positions: Vec<[f64; 3]>,
    /// (distance, i, j, plant time)
    min_sep: (f64, usize, usize, f64),
    state_seq: u64,
    cmds: Vec<Command>,
    got: Vec<bool>,
    deadline_misses: u64,
    reached_at_s: Option<f64>,
    hover_s: f64,
    reach_tol_m: f64,
    goals: Vec<Vector3<f64>>,
    tf_s: f64,
    log_every: u64,
    policy: HoldPolicy,
    /// (airframe, plant time, step, wall-clock time missing before detection (ms), how)
    dead_reports: Vec<(usize, f64, u64, f64, DeadHow)>,
}

type StatePub = iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, AirframeStateSample, ()>;
type CmdSub = iceoryx2::port::subscriber::Subscriber<iceoryx2::prelude::ipc::Service, ActuatorCommandSample, ()>;
type StatusPub = iceoryx2::port::publisher::Publisher<iceoryx2::prelude::ipc::Service, StatusSample, ()>;
type Notifier = iceoryx2::port::notifier::Notifier<iceoryx2::prelude::ipc::Service>;
type Listener = iceoryx2::port::listener::Listener<iceoryx2::prelude::ipc::Service>;

/// Publishes every airframe's state (one sample each, same `seq` = step index in lock-step).
fn publish_states(fleet: &Fleet, st: &mut LoopState, pubs: &[StatePub], extra_flags: u32) {
    let t_sample_ns = monotonic_ns();
    for i in 0..fleet.airframes.len() {
        let _ = pubs[i].send_copy(state_sample(fleet, st, i, t_sample_ns, st.state_seq, extra_flags));
    }
    st.state_seq += 1;
}

/// Lock-step: sends airframe `i` the state of the current step again, with the same `seq` (the
/// autopilot skips a repeat). For an autopilot still starting, whose subscriber may have connected
/// after the step was published and missed it.
fn republish_state(fleet: &Fleet, st: &LoopState, pubs: &[StatePub], i: usize) {
    let seq = st.state_seq.saturating_sub(1);
    let _ = pubs[i].send_copy(state_sample(fleet, st, i, monotonic_ns(), seq, 0));
}

fn state_sample(
    fleet: &Fleet,
    st: &LoopState,
    i: usize,
    t_sample_ns: u64,
    seq: u64,
    extra_flags: u32,
) -> AirframeStateSample {
    let a = &fleet.airframes[i];
    let s = &a.state;
    let mut flags = extra_flags;
    match st.applied[i] {
        Applied::Held => flags |= STATE_FLAG_CMD_HELD,
        Applied::Trim => flags |= STATE_FLAG_CMD_TRIM,
        _ => {}
    }
    if st.dead[i] {
        flags |= STATE_FLAG_AUTOPILOT_DEAD;
    }
    let h = &st.holds[i];
    let (cmd_seq, cmd_t, cmd_rx) = match st.applied[i] {
        Applied::Fresh | Applied::Held => (h.seq(), h.state_t_sample_ns(), h.rx_ns().unwrap_or(0)),
        _ => (u64::MAX, 0, 0),
    };
    AirframeStateSample {
        seq,
        step_index: fleet.step_index,
        t_sample_ns,
        t_publish_ns: monotonic_ns(),
        sim_time_s: fleet.t_s,
        airframe: i as u32,
        flags,
        p_ned_m: [s.p_ned.x, s.p_ned.y, s.p_ned.z],
        v_ned_m_s: [s.v_ned.x, s.v_ned.y, s.v_ned.z],
        theta_rad: [s.theta_rad.x, s.theta_rad.y, s.theta_rad.z],
        omega_rad_s: [s.omega_rad_s.x, s.omega_rad_s.y, s.omega_rad_s.z],
        cmd_applied_rad: a.applied.as_array(),
        cmd_seq,
        cmd_state_t_sample_ns: cmd_t,
        cmd_applied_t_ns: cmd_rx,
    }
}

/// Drains airframe `i`'s command subscriber; latches every command (the newest wins) at `now_ns`.
/// Returns true if a command for `want_step` (lock-step) arrived.
/// With `rec` (real time) it records sense-to-actuate for each command: latch time − sample time of the
/// state it was computed from (the definition of docs/latency.md and `baseline-udp --apply-at receive`).
fn drain_commands(
    sub: &CmdSub,
    st: &mut LoopState,
    i: usize,
    now_ns: u64,
    want_step: Option<u64>,
    rec: Option<&Recorder>,
) -> bool {
    let mut got = false;
    while let Ok(Some(s)) = sub.receive() {
        let c = *s.payload();
        st.seq_checks[i].observe(c.seq);
        if let Some(r) = rec {
            r.record(MetricId::SenseToActuate, now_ns.saturating_sub(c.state_t_sample_ns));
        }
        if let Some(k) = want_step {
            if c.step_index != k {
                st.stale_cmds += 1;
                continue;
            }
            got = true;
        }
        st.holds[i].latch(c.u_rad, c.seq, c.state_t_sample_ns, now_ns);
    }
    got
}

/// Chooses each airframe's command under the hold policy at `now_ns`, logging source changes.
fn select_commands(st: &mut LoopState, now_ns: u64, t_s: f64, log: &Sender<LogMsg>) {
    for i in 0..st.n {
        let (u, how, _) = st.holds[i].select(now_ns, &st.policy);
        // Held commands are routine under host stalls (counted); falling to trim and back is reported.
        if how == Applied::Held && st.applied[i] == Applied::Fresh {
            st.held_episodes += 1;
        }
        if how != st.applied[i] && (how == Applied::Trim || st.applied[i] == Applied::Trim) {
            let _ = log.try_send(LogMsg::Source {
                airframe: i as u32,
                t_s,
                applied: how,
            });
        }
        st.applied[i] = how;
        st.cmds[i] = Command::from_array(u);
    }
}

/// After a step: separation, arrival, flight log. Returns true when the run should end (formation
/// reached and hovered).
fn after_step(fleet: &Fleet, st: &mut LoopState, log: &Sender<LogMsg>) -> bool {
    for (i, a) in fleet.airframes.iter().enumerate() {
        st.positions[i] = [a.state.p_ned.x, a.state.p_ned.y, a.state.p_ned.z];
    }
    let (d, i, j) = min_separation(&st.positions);
    if d < st.min_sep.0 {
        st.min_sep = (d, i, j, fleet.t_s);
    }
    if fleet.step_index.is_multiple_of(st.log_every) {
        for (i, a) in fleet.airframes.iter().enumerate() {
            let s = &a.state;
            let flags = if st.dead[i] { STATE_FLAG_AUTOPILOT_DEAD } else { 0 };
            let _ = log.try_send(LogMsg::State {
                t_s: fleet.t_s,
                airframe: i as u32,
                p: st.positions[i],
                v: [s.v_ned.x, s.v_ned.y, s.v_ned.z],
                theta: [s.theta_rad.x, s.theta_rad.y, s.theta_rad.z],
                u: a.applied.as_array(),
                flags,
            });
        }
    }
    // The formation counts as reached once every airframe with a live autopilot is within the tolerance
    // of its goal after t_f, and the run ends only after it has *stayed* there for the hover time: an
    // airframe that leaves the tolerance restarts the hover.
    if fleet.t_s >= st.tf_s {
        let all = fleet
            .airframes
            .iter()
            .enumerate()
            .all(|(i, a)| st.dead[i] || (a.state.p_ned - st.goals[i]).norm() <= st.reach_tol_m);
        if !all {
            st.reached_at_s = None;
        } else if st.reached_at_s.is_none() {
            st.reached_at_s = Some(fleet.t_s);
        }
    }
    matches!(st.reached_at_s, Some(t) if fleet.t_s >= t + st.hover_s)
}

/// `waited` is the wall-clock time the plant had been missing this autopilot's command when it declared
/// it dead (lock-step: since the step's states were published; real time: since its last command).
fn mark_dead(st: &mut LoopState, i: usize, fleet: &Fleet, waited: Duration, how: DeadHow, log: &Sender<LogMsg>) {
    if st.dead[i] {
        return;
    }
    st.dead[i] = true;
    st.dead_reports
        .push((i, fleet.t_s, fleet.step_index, waited.as_secs_f64() * 1e3, how));
    let _ = log.try_send(LogMsg::Dead {
        airframe: i as u32,
        t_s: fleet.t_s,
        step: fleet.step_index,
        waited_ms: waited.as_secs_f64() * 1e3,
        how,
    });
}

fn send_status(p: &StatusPub, st: &LoopState, step: u64, mode: StatusMode) {
    let mut mask = 0u64;
    for (i, d) in st.dead.iter().enumerate().take(64) {
        if *d {
            mask |= 1 << i;
        }
    }
    let _ = p.send_copy(StatusSample {
        seq: StatusSample::heartbeat_seq(step, mode),
        t_publish_ns: monotonic_ns(),
        step_index: step,
        deadline_misses: st.deadline_misses,
        dead_mask: mask,
        source: StatusSource::Plant as u32,
        airframe: u32::MAX,
        mode: mode as u32,
        reserved: 0,
    });
}

/// Lock-step loop: publish state k, wait for every live autopilot's command for k, step.
#[allow(clippy::too_many_arguments)]
fn run_lockstep(
    fleet: &mut Fleet,
    st: &mut LoopState,
    max_steps: u64,
    pubs: &[StatePub],
    ready: &[Notifier],
    subs: &[CmdSub],
    cmd_ready: &Listener,
    watch: &PeerWatch,
    log: &Sender<LogMsg>,
    status: &StatusPub,
) -> &'static str {
    let dt_ns = (fleet.dt_s * 1e9).round() as u64;
    loop {
        publish_states(fleet, st, pubs, 0);
        for (i, r) in ready.iter().enumerate() {
            if !st.dead[i] {
                let _ = r.notify();
            }
        }
        if fleet.step_index.is_multiple_of(HEARTBEAT_EVERY_STEPS) {
            send_status(status, st, fleet.step_index, StatusMode::Running);
        }
        let k = fleet.step_index;
        // Plant time in ns is the clock of the hold policy in lock-step mode.
        let sim_ns = k * dt_ns;
        for g in st.got.iter_mut() {
            *g = false;
        }
        let wait_start = Instant::now();
        let mut resend_at = RESEND_EVERY;
        loop {
            let mut all = true;
            for i in 0..st.n {
                if st.dead[i] || st.got[i] {
                    continue;
                }
                if drain_commands(&subs[i], st, i, sim_ns, Some(k), None) {
                    st.got[i] = true;
                    continue;
                }
                if watch.state(i) == PeerState::Dead {
                    mark_dead(st, i, fleet, wait_start.elapsed(), DeadHow::NodeState, log);
                    continue;
                }
                if wait_start.elapsed() >= Duration::from_nanos(st.policy.stale_after_ns) {
                    watch.poke();
                }
                all = false;
            }
            if all {
                break;
            }
            if shutdown::requested() {
                return "terminated";
            }
            // An autopilot that never answered yet is still starting: it gets the start-up time; one
            // that answered before gets LOCKSTEP_CMD_TIMEOUT_MS per step.
            let waited = wait_start.elapsed();
            let mut timed_out = false;
            for i in 0..st.n {
                if st.dead[i] || st.got[i] {
                    continue;
                }
                let limit = if st.holds[i].rx_ns().is_some() {
                    Duration::from_millis(LOCKSTEP_CMD_TIMEOUT_MS)
                } else {
                    Duration::from_secs(STARTUP_TIMEOUT_S)
                };
                if waited >= limit {
                    mark_dead(st, i, fleet, waited, DeadHow::LockstepTimeout, log);
                    timed_out = true;
                } else {
                    if st.holds[i].rx_ns().is_none() {
                        // Still starting: deliver the history sample (this step's state) to a subscriber
                        // that connected after the publish.
                        let _ = pubs[i].update_connections();
                    }
                    // Every 100 ms without an answer, send this step's state and wake-up again: under
                    // load a start-up history sample (10 airframes) and a running autopilot's wake-up
                    // (40 airframes on two cores) were each seen to go missing, and the plant then
                    // declared a live autopilot dead. The autopilot skips a state it already answered.
                    if waited >= resend_at {
                        republish_state(fleet, st, pubs, i);
                        let _ = ready[i].notify();
                    }
                }
            }
            if waited >= resend_at {
                resend_at = waited + RESEND_EVERY;
            }
            if timed_out {
                continue;
            }
            let _ = cmd_ready.timed_wait(|_| {}, Duration::from_millis(5));
        }
        select_commands(st, sim_ns, fleet.t_s, log);
        fleet.step(&st.cmds);
        if after_step(fleet, st, log) {
            return "formation reached";
        }
        if fleet.step_index >= max_steps {
            return "duration";
        }
        if shutdown::requested() {
            return "terminated";
        }
    }
}

/// Real-time loop: absolute deadlines; at each tick latch the newest commands, step, publish.
#[allow(clippy::too_many_arguments)]
fn run_realtime(
    fleet: &mut Fleet,
    st: &mut LoopState,
    max_steps: u64,
    pubs: &[StatePub],
    ready: &[Notifier],
    subs: &[CmdSub],
    cmd_ready: &Listener,
    watch: &PeerWatch,
    log: &Sender<LogMsg>,
    status: &StatusPub,
    rec: Option<&Recorder>,
    notify: bool,
) -> &'static str {
    let period_ns = (fleet.dt_s * 1e9).round() as u64;
    // Deadlines on whole multiples of the period, so autopilots on their own timers share the phase grid.
    // Start barrier: hold the fleet at t = 0 (publishing its state every period) until every autopilot
    // has answered once, so no airframe starts on trim because its autopilot was still loading the plan.
    let barrier_start = Instant::now();
    loop {
        publish_states(fleet, st, pubs, 0);
        if notify {
            for r in ready {
                let _ = r.notify();
            }
        }
        std::thread::sleep(Duration::from_millis(1));
        let now = monotonic_ns();
        for i in 0..st.n {
            drain_commands(&subs[i], st, i, now, None, None);
        }
        if st.holds.iter().all(|h| h.rx_ns().is_some()) {
            break;
        }
        if shutdown::requested() {
            return "terminated";
        }
        if barrier_start.elapsed() >= Duration::from_secs(STARTUP_TIMEOUT_S) {
            eprintln!("plant: not every autopilot answered within 30 s; starting anyway");
            break;
        }
    }
    let start = (monotonic_ns() / period_ns + 2) * period_ns;
    let mut timer = match Periodic::new(period_ns, start) {
        Ok(t) => t,
        Err(_) => return "bad period",
    };
    loop {
        let tick = timer.wait();
        let t0 = monotonic_ns();
        if let Some(r) = rec {
            r.record(MetricId::PlantWakeLateness, tick.lateness_ns);
            if tick.missed > 0 {
                r.record_n(
                    MetricId::DeadlineMiss,
                    tick.lateness_ns,
                    tick.missed.min(u32::MAX as u64) as u32,
                );
            }
        }
        st.deadline_misses += tick.missed;
        for i in 0..st.n {
            drain_commands(&subs[i], st, i, t0, None, rec);
            if !st.dead[i] {
                if watch.state(i) == PeerState::Dead {
                    let since = st.holds[i].rx_ns().map(|r| t0.saturating_sub(r)).unwrap_or(0);
                    mark_dead(st, i, fleet, Duration::from_nanos(since), DeadHow::NodeState, log);
                } else if matches!(st.holds[i].rx_ns(), Some(rx) if t0.saturating_sub(rx) > st.policy.stale_after_ns) {
                    watch.poke();
                }
            }
        }
        select_commands(st, t0, fleet.t_s, log);
        // Integrate the skipped periods too, so plant time keeps up with CLOCK_MONOTONIC over a short
        // overrun; but at most MAX_CATCH_UP_STEPS: a longer gap is a stall of the emulator (host), not of
        // the airframe, and integrating it on held commands would fly the airframes blind for that long.
        // Plant time then slips behind the clock by the excess (counted as deadline misses).
        let mut done = false;
        for _ in 0..=tick.missed.min(MAX_CATCH_UP_STEPS) {
            fleet.step(&st.cmds);
            if after_step(fleet, st, log) {
                done = true;
            }
        }
        publish_states(fleet, st, pubs, 0);
        if notify {
            for r in ready {
                let _ = r.notify();
            }
        }
        if fleet.step_index.is_multiple_of(HEARTBEAT_EVERY_STEPS) {
            send_status(status, st, fleet.step_index, StatusMode::Running);
        }
        if let Some(r) = rec {
            r.record(MetricId::PlantStep, monotonic_ns().saturating_sub(t0));
        }
        // Until shortly before the next deadline, latch commands as they arrive (woken by `cmd_ready`
        // through ppoll, whose timeout has ns resolution; a socket timeout would round to a scheduler
        // tick), as an actuator would. They are integrated from the next tick on (zero-order hold).
        // SAFETY: the descriptor belongs to `cmd_ready`, which outlives the loop.
        let fd = unsafe { cmd_ready.file_descriptor().native_handle() };
        loop {
            // Drain the listener first: iceoryx2 sends a wake-up datagram only while the listener is idle,
            // so an undrained notification would silence every later one.
            let _ = cmd_ready.try_wait(|_| {});
            let now = monotonic_ns();
            for i in 0..st.n {
                drain_commands(&subs[i], st, i, now, None, rec);
            }
            let until = timer.next_deadline_ns().saturating_sub(CMD_WAIT_MARGIN_NS);
            if monotonic_ns() >= until {
                break;
            }
            if wait_readable_until_ns(fd, until).is_err() {
                break;
            }
        }
        if done {
            return "formation reached";
        }
        if fleet.step_index >= max_steps {
            return "duration";
        }
        if shutdown::requested() {
            return "terminated";
        }
    }
}

/// The logger thread: writes `plant.csv` and prints events; returns the number of CSV rows.
fn spawn_logger(
    rx: Receiver<LogMsg>,
    out: Option<PathBuf>,
) -> Result<std::thread::JoinHandle<Result<u64, String>>, String> {
    let mut file = match &out {
        Some(d) => {
            let p = d.join("plant.csv");
            let f = std::fs::File::create(&p).map_err(|e| format!("{}: {e}", p.display()))?;
            Some((std::io::BufWriter::new(f), p))
        }
        None => None,
    };
    std::thread::Builder::new()
        .name("plant-logger".into())
            .stack_size(256 * 1024)
        .spawn(move || {
            let _ = rt::run_as_normal_thread();
            let mut rows = 0u64;
            if let Some((f, p)) = file.as_mut() {
                writeln!(f, "t_s,airframe,n_m,e_m,d_m,vn_m_s,ve_m_s,vd_m_s,phi_rad,theta_rad,psi_rad,col_rad,lon_rad,lat_rad,ped_rad,flags")
                    .map_err(|e| format!("{}: {e}", p.display()))?;
            }
            for m in rx.iter() {
                match m {
                    LogMsg::State { t_s, airframe, p, v, theta, u, flags } => {
                        if let Some((f, path)) = file.as_mut() {
                            writeln!(
                                f,
                                "{t_s:.3},{airframe},{:.6},{:.6},{:.6},{:.5},{:.5},{:.5},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{flags}",
                                p[0], p[1], p[2], v[0], v[1], v[2], theta[0], theta[1], theta[2], u[0], u[1], u[2], u[3]
                            )
                            .map_err(|e| format!("{}: {e}", path.display()))?;
                            rows += 1;
                        }
                    }
                    LogMsg::Dead { airframe, t_s, step, waited_ms, how } => {
                        eprintln!(
                            "plant: DEAD PEER: autopilot of airframe {airframe} ({how:?}) at plant time {t_s:.3} s (step {step}), its command missing for {waited_ms:.1} ms (wall clock); holding its last command for at most 100 ms, then trim"
                        );
                    }
                    LogMsg::Source { airframe, t_s, applied } => {
                        eprintln!("plant: airframe {airframe}: command now {applied:?} at plant time {t_s:.3} s");
                    }
                }
            }
            if let Some((f, p)) = file.as_mut() {
                f.flush().map_err(|e| format!("{}: {e}", p.display()))?;
            }
            Ok(rows)
        })
        .map_err(|e| format!("logger thread: {e}"))
}
