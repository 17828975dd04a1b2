//! `autopilot --airframe I`: one airframe's autopilot process. Wires
//! [`autopilot::runtime::AutopilotLoop`] (the policies: catch-up, neighbours, stale-state level hold,
//! exits) to the stack's iceoryx2 services, the clock and the output files.
//!
//! ```text
//! autopilot --airframe I --airframes N [--prefix P] [--mode lockstep|realtime] [--wake timer|event]
//!           [--config ap.toml] [--phase-us U] [--phase-step-us S] [--cores C] [--out DIR]
//!           [--plan-timeout S] [--core C] [--fifo-priority P] [--no-mlock] [--cpu-dma-latency-zero]
//! ```
//!
//! How it wakes: lock-step, and real time with `--wake event`, on the plant's `af<I>/state_ready`
//! event; real time with `--wake timer` (the default) on its own absolute deadlines on the plant's
//! period grid shifted by a phase (`autopilot::runtime::timer_pacer`; docs/latency.md says why a timer).
//!
//! With `--out DIR`: `ap<I>.ulg` (the flight log in PX4's ULog format: `ipc_types::ulog`, docs/ulog.md),
//! `ap<I>.csv` (50 Hz, the `ipc_types::record` schema), `autopilot-<I>.hlog` (latency) and
//! `ap<I>-summary.json` (`ipc_types::summary::AutopilotSummary`). Exit status:
//! `ipc_types::process` (0 done, 1 failure, 2 bad input; `autopilot::runtime::ApError`).

use autopilot::runtime::{
    timer_pacer, ApError, AutopilotLoop, IoxPlantPorts, LogInfo, RunFiles, TimerPhase, Wake, PENDING,
};
use autopilot::{Autopilot, AutopilotConfig};
use clap::Parser;
use ipc_types::clock::{monotonic_ns, MonotonicClock};
use ipc_types::mode::RunMode;
use ipc_types::process::{self, PrefixArg, RtArgs};
use ipc_types::services::{self, StackServices};
use ipc_types::{rt, shutdown, Reference};
use nalgebra::Vector3;
use plant::HeliParams;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Default timer-wake phase step between airframes on one core (µs; docs/latency.md).
const DEFAULT_PHASE_STEP_US: u64 = 80;

#[derive(Parser, Debug)]
#[command(
    name = "autopilot",
    about = "One airframe's finite-time autopilot process (iceoryx2)"
)]
struct Args {
    /// Airframe index (0-based, below --airframes).
    #[arg(long)]
    airframe: usize,
    /// Number of airframes of the run.
    #[arg(long)]
    airframes: usize,
    #[command(flatten)]
    prefix: PrefixArg,
    #[arg(long, value_enum, default_value_t = RunMode::Realtime)]
    mode: RunMode,
    /// Real-time mode: wake on an own timer or on the plant's state event.
    #[arg(long, value_enum, default_value_t = Wake::Timer)]
    wake: Wake,
    /// Autopilot TOML configuration (law, gains, rates); default: extended law, its gains, 1 kHz / 250 Hz.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Timer wake: phase after the plant's tick (µs); default from the airframe's rank on its core.
    #[arg(long)]
    phase_us: Option<u64>,
    /// Timer wake: default phase step between the airframes that share a core (µs).
    #[arg(long, default_value_t = DEFAULT_PHASE_STEP_US)]
    phase_step_us: u64,
    /// Cores the stack runs on (for the default phase).
    #[arg(long, default_value_t = 2)]
    cores: usize,
    /// Output directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// How long to wait for the plan (s).
    #[arg(long, default_value_t = 60.0)]
    plan_timeout: f64,
    /// The software version the flight log names (`ver_sw`; run.sh passes the git revision).
    #[arg(long, default_value = env!("CARGO_PKG_VERSION"))]
    ver_sw: String,
    /// The scenario the flight log names (info `scenario`).
    #[arg(long, default_value = "")]
    scenario: String,
    #[command(flatten)]
    rt: RtArgs,
    /// Check the arguments and the configuration, then exit (0 good, 2 bad) without starting.
    #[arg(long)]
    check: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let tag = format!("autopilot {}", a.airframe);
    match run(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => process::fail(&tag, &e),
    }
}

fn run(a: Args) -> Result<(), ApError> {
    let (me, n) = (a.airframe, a.airframes);
    // Everything the command line says is checked before anything starts.
    let svc = StackServices::new(&a.prefix.prefix, n)
        .map_err(|_| ApError::arg("airframes", n, "must be in 1..=64 (and --prefix of [A-Za-z0-9_-])"))?;
    if me >= n {
        return Err(ApError::arg("airframe", me, format!("must be below --airframes = {n}")));
    }
    if a.cores == 0 {
        return Err(ApError::arg("cores", 0, "must be at least 1"));
    }
    if !(a.plan_timeout.is_finite() && a.plan_timeout > 0.0) {
        return Err(ApError::arg("plan-timeout", a.plan_timeout, "must be finite and > 0"));
    }
    let cfg = match &a.config {
        Some(p) => AutopilotConfig::load(p).map_err(ApError::Config)?,
        None => AutopilotConfig::default(),
    };
    let ap = Autopilot::try_new(&cfg, HeliParams::table1())
        .map_err(|e| ApError::arg("config", e.field.clone(), e.to_string()))?;
    if a.check {
        return Ok(());
    }
    let tag = format!("autopilot {me}");
    shutdown::install().map_err(|e| ApError::Service(e.to_string()))?;
    let node = services::create_node(&services::autopilot_node_name(&a.prefix.prefix, me))
        .map_err(|e| ApError::Service(e.to_string()))?;
    // Ports before the plan, so the first state (lock-step step 0) reaches us.
    let mut ports = IoxPlantPorts::open(&node, &svc, me, PENDING).map_err(|e| ApError::Service(e.to_string()))?;
    let timeout = Duration::from_secs_f64(a.plan_timeout);
    let (_, plan) = services::receive_plan(&node, &svc, timeout, &shutdown::requested).map_err(ApError::Plan)?;
    let traj = plan.trajectories[me].clone();
    let goal = Vector3::from(traj.sample(traj.tf_s() + 1.0).p_ned);

    let info = LogInfo {
        ver_sw: a.ver_sw.clone(),
        scenario: a.scenario.clone(),
        gains_preset: match &a.config {
            Some(c) => c.display().to_string(),
            None => format!("{:?} (default)", cfg.law).to_lowercase(),
        },
    };
    let comment = format!("autopilot airframe {me}, mode {}, wake {:?}", a.mode, a.wake);
    let (files, mut tel) =
        RunFiles::open(a.out.as_deref(), me, &cfg, &info, comment).map_err(|e| ApError::Output(e.to_string()))?;

    let rt_report = rt::apply(&a.rt.options(a.mode == RunMode::Realtime, 70));
    eprintln!(
        "{tag}: plan received (t_f = {:.3} s); mode {}, wake {:?}; {rt_report}",
        plan.tf_s, a.mode, a.wake
    );
    let mut lp = AutopilotLoop::new(me, n, ap, traj, goal, a.mode == RunMode::Lockstep);
    let clock = MonotonicClock;
    let wall = Instant::now();
    let wake = a.wake.in_mode(a.mode);
    let end = match wake {
        Wake::Event => lp.run_event(&mut ports, &clock, &mut tel, &shutdown::requested),
        Wake::Timer => {
            let rank = TimerPhase::Rank {
                airframe: me,
                airframes: n,
                cores: a.cores,
                step_ns: a.phase_step_us * 1_000,
            };
            let phase = a.phase_us.map_or(rank, |u| TimerPhase::Fixed(u * 1_000));
            let mut pacer =
                timer_pacer(&cfg.rates, phase, monotonic_ns()).map_err(|e| ApError::Output(e.to_string()))?;
            lp.run_timer(&mut ports, &clock, &mut pacer, &mut tel, &shutdown::requested)
        }
    };
    let wall_time_s = wall.elapsed().as_secs_f64();
    lp.finish(&mut ports, &clock);
    drop(rt_report);
    drop(tel);
    let mut s = lp.summary(end, a.mode, wake.name(), wall_time_s);
    files.finish(&mut s).map_err(|e| ApError::Output(e.to_string()))?;
    eprintln!(
        "{tag}: end ({}) after {} steps; state seq gaps {}; tracking max {:.3e} m at {:.2} s, rms {:.3e} m",
        serde_json::to_string(&end).unwrap_or_default().trim_matches('"'),
        s.steps,
        s.state_seq_missing,
        s.tracking.max_pos_err_m,
        s.tracking.max_pos_err_t_s,
        s.tracking.rms_pos_err_m
    );
    // Ports, services and the node drop here, removing their shared-memory files.
    drop(ports);
    drop(node);
    match s.output_failures.first() {
        Some(f) => Err(ApError::Output(format!("{}: {}", f.path.display(), f.reason))),
        None => Ok(()),
    }
}
