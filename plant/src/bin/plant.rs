//! `plant`: the emulator process. Wires [`plant::runtime::PlantSide`] over the emulator
//! ([`plant::Fleet`]) to the stack's iceoryx2 services, the clock and the output files; the policies
//! (lock-step barrier, held-then-trim commands, dead autopilots, end of run) are the library's.
//!
//! ```text
//! plant --prefix P --airframes N [--mode lockstep|realtime] [--rate-hz 1000] [--config plant.toml]
//!       [--duration S] [--hover S] [--reach-tol-m 0.1] [--out DIR] [--notify] [--plan-timeout S]
//!       [--core C] [--fifo-priority P] [--no-mlock] [--cpu-dma-latency-zero]
//! ```
//!
//! With `--out DIR`: `plant.csv` (every airframe at 50 Hz, the `ipc_types::record` schema),
//! `plant-events.csv` (dead autopilots, fresh/held/trim changes), `plant.hlog` (latency, real time) and
//! `plant-summary.json` (`ipc_types::summary::PlantSummary`, also after SIGINT/SIGTERM, then with
//! `end_reason` = `terminated`). Exit status: `ipc_types::process` (0 done, 1 failure, 2 bad input).

use clap::Parser;
use ipc_types::clock::{MonotonicClock, Periodic};
use ipc_types::mode::RunMode;
use ipc_types::outputs::{OutputSpec, Outputs};
use ipc_types::process::{self, BadArg, Classified, Exit, PrefixArg, RtArgs};
use ipc_types::services::{self, StackServices};
use ipc_types::summary::{self, EndReason};
use ipc_types::writer::{CsvSink, Drain};
use ipc_types::{rt, shutdown, Reference};
use nalgebra::Vector3;
use plant::runtime::{IoxAutopilotPorts, PlantEvent, PlantSide, PlantSideConfig, RingTelemetry, RunMeta};
use plant::{Fleet, PlantConfig};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(
    name = "plant",
    about = "6-DOF helicopter emulator process of the flight stack (iceoryx2)"
)]
struct Args {
    #[command(flatten)]
    prefix: PrefixArg,
    /// Number of airframes of the run (must match the plan).
    #[arg(long)]
    airframes: usize,
    #[arg(long, value_enum, default_value_t = RunMode::Realtime)]
    mode: RunMode,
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
    /// Output directory.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Real-time mode: signal `state_ready` after each publish (for autopilots run with `--wake event`).
    #[arg(long)]
    notify: bool,
    /// How long to wait for the plan (s).
    #[arg(long, default_value_t = 60.0)]
    plan_timeout: f64,
    #[command(flatten)]
    rt: RtArgs,
}

/// Why the plant process stopped with an error.
#[derive(Debug)]
enum PlantError {
    Arg(BadArg),
    Config(plant::PlantConfigError),
    Service(String),
    Plan(services::PlanServiceError),
    Output(String),
}

impl std::fmt::Display for PlantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Arg(e) => write!(f, "{e}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Service(e) | Self::Output(e) => write!(f, "{e}"),
            Self::Plan(e) => write!(f, "{e}"),
        }
    }
}

impl Classified for PlantError {
    fn exit(&self) -> Exit {
        use services::PlanServiceError as P;
        match self {
            Self::Arg(_) | Self::Config(_) | Self::Plan(P::AirframeCount { .. } | P::Sample(_)) => Exit::BadInput,
            _ => Exit::Failure,
        }
    }
}

fn arg(name: &'static str, value: impl ToString, why: &'static str) -> PlantError {
    PlantError::Arg(BadArg::new(name, value, why))
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => process::fail("plant", &e),
    }
}

fn run(a: Args) -> Result<(), PlantError> {
    // Everything the command line says is checked before anything starts.
    if a.rate_hz == 0 || a.rate_hz > 10_000 {
        return Err(arg("rate-hz", a.rate_hz, "must be in 1..=10000"));
    }
    if !(a.hover.is_finite() && a.hover >= 0.0) {
        return Err(arg("hover", a.hover, "must be finite and >= 0"));
    }
    if !(a.reach_tol_m.is_finite() && a.reach_tol_m > 0.0) {
        return Err(arg("reach-tol-m", a.reach_tol_m, "must be finite and > 0"));
    }
    if matches!(a.duration, Some(d) if !(d.is_finite() && d > 0.0)) {
        return Err(arg(
            "duration",
            a.duration.unwrap_or_default(),
            "must be finite and > 0",
        ));
    }
    if !(a.plan_timeout.is_finite() && a.plan_timeout > 0.0) {
        return Err(arg("plan-timeout", a.plan_timeout, "must be finite and > 0"));
    }
    let cfg = match &a.config {
        Some(p) => PlantConfig::load(p).map_err(PlantError::Config)?,
        None => PlantConfig::default(),
    };
    let svc = StackServices::new(&a.prefix.prefix, a.airframes).map_err(|_| {
        arg(
            "airframes",
            a.airframes,
            "must be in 1..=64 (and --prefix of [A-Za-z0-9_-])",
        )
    })?;
    shutdown::install().map_err(|e| PlantError::Service(e.to_string()))?;
    let node = services::create_node(&services::plant_node_name(&a.prefix.prefix))
        .map_err(|e| PlantError::Service(e.to_string()))?;
    // Ports first (so autopilots that start early find the services), then the plan.
    let mut ports = IoxAutopilotPorts::open(&node, &svc).map_err(|e| PlantError::Service(e.to_string()))?;
    eprintln!("plant: waiting for the plan on {}", svc.name("plan"));
    let timeout = Duration::from_secs_f64(a.plan_timeout);
    let (_, plan) = services::receive_plan(&node, &svc, timeout, &shutdown::requested).map_err(PlantError::Plan)?;
    let dt_s = 1.0 / a.rate_hz as f64;
    let at = |t: &ipc_types::Trajectory, t_s: f64| t.sample(t_s).p_ned;
    let starts: Vec<Vector3<f64>> = plan
        .trajectories
        .iter()
        .map(|t| Vector3::from(at(t, t.t0_s())))
        .collect();
    let goals: Vec<[f64; 3]> = plan.trajectories.iter().map(|t| at(t, t.tf_s() + 1.0)).collect();
    let duration_s = a.duration.unwrap_or(plan.tf_s + 40.0);
    let side_cfg = PlantSideConfig {
        mode: a.mode,
        max_steps: (duration_s / dt_s).round() as u64,
        goals_ned_m: goals,
        tf_s: plan.tf_s,
        hover_s: a.hover,
        reach_tol_m: a.reach_tol_m,
        policy: Default::default(),
        record_every: (a.rate_hz / 50).max(1) as u64,
        notify: a.notify,
        timeouts: Default::default(),
    };
    let mut side = PlantSide::new(Fleet::new(&cfg, &starts, dt_s), side_cfg);
    eprintln!(
        "plant: plan received: {} airframes, t_f = {:.3} s; mode {}, {} Hz, run up to {duration_s:.1} s",
        a.airframes, plan.tf_s, a.mode, a.rate_hz
    );

    // Non-real-time side, started before the real-time set-up so it stays SCHED_OTHER.
    let out = |name: &str| a.out.as_ref().map(|d| d.join(name));
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d).map_err(|e| PlantError::Output(format!("{}: {e}", d.display())))?;
    }
    let mut sinks: Vec<Box<dyn ipc_types::writer::RecordSink>> = Vec::new();
    if let Some(p) = out("plant.csv") {
        sinks.push(Box::new(
            CsvSink::create(&p, 1).map_err(|e| PlantError::Output(e.to_string()))?,
        ));
    }
    let latency = out("plant.hlog").map(|p| (p, format!("plant, {} airframes, mode {}", a.airframes, a.mode)));
    let spec = OutputSpec {
        name: "plant-writer".into(),
        sinks,
        latency,
    };
    let (outputs, records, latency) = Outputs::start(spec).map_err(|e| PlantError::Output(e.to_string()))?;
    let (events, drain) = event_drain(out("plant-events.csv"))?;
    let mut tel = RingTelemetry {
        records,
        events: Some(events),
        latency,
        events_dropped: 0,
    };

    let rt_report = rt::apply(&a.rt.options(a.mode == RunMode::Realtime, 80));
    eprintln!("plant: {rt_report}");
    let rt_text = rt_report.to_string();
    let wall = Instant::now();
    let clock = MonotonicClock;
    let period_ns = (dt_s * 1e9).round() as u64;
    let end = match a.mode {
        RunMode::Lockstep => side.run_lockstep(&mut ports, &clock, &mut tel, &shutdown::requested),
        // Deadlines on whole multiples of the period, so autopilots on their own timers share its grid.
        RunMode::Realtime => side.run_realtime(&mut ports, &clock, &mut tel, &shutdown::requested, |now| {
            Periodic::new(period_ns, (now / period_ns + 2) * period_ns).expect("period > 0")
        }),
    };
    let wall_time_s = wall.elapsed().as_secs_f64();
    side.finish(&mut ports, &clock);
    drop(rt_report);
    if side.started_without() > 0 {
        eprintln!(
            "plant: {} autopilots had not answered within 30 s; started anyway",
            side.started_without()
        );
    }
    let RingTelemetry {
        records,
        events,
        latency,
        ..
    } = tel;
    drop((records, events, latency));
    let written = outputs.finish().map_err(|e| PlantError::Output(e.to_string()))?;
    drain.finish().map_err(|e| PlantError::Output(e.to_string()))?;
    let meta = RunMeta {
        rt: rt_text,
        prefix: a.prefix.prefix.clone(),
        wall_time_s,
        flight_log_rows: written.records.written,
        flight_log_dropped: written.records.dropped,
        latency_log: written.latency_log,
        latency_records_dropped: written.latency_records_dropped,
    };
    let s = side.summary(end, meta);
    if let Some(p) = out("plant-summary.json") {
        summary::write(&p, &s).map_err(|e| PlantError::Output(e.to_string()))?;
    }
    let max_err = s.final_pos_err_m.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "plant: end ({}) after {} steps, plant time {:.3} s in {wall_time_s:.2} s wall; min separation {:.3} m; max final error {max_err:.3e} m",
        serde_json::to_string(&end).unwrap_or_default().trim_matches('"'), s.steps, s.plant_time_s, s.min_separation_m.unwrap_or(f64::NAN)
    );
    if end == EndReason::Terminated {
        eprintln!(
            "plant: stopped by signal {} (summary written, marked terminated)",
            shutdown::signal()
        );
    }
    // Ports, services and the node drop here, removing their shared-memory files.
    drop(ports);
    drop(node);
    Ok(())
}

/// The events' thread: prints dead autopilots and trim changes as they happen, and keeps every event
/// in `plant-events.csv` (plant time, airframe, event, detail).
fn event_drain(path: Option<PathBuf>) -> Result<(rtrb::Producer<PlantEvent>, Drain), PlantError> {
    let mut file = match &path {
        Some(p) => {
            let f = std::fs::File::create(p).map_err(|e| PlantError::Output(format!("{}: {e}", p.display())))?;
            let mut w = std::io::BufWriter::new(f);
            let _ = writeln!(w, "t_s,airframe,event,from,to,cmd_age_ms,detected_after_ms");
            Some(w)
        }
        None => None,
    };
    Drain::spawn("plant-events", 1024, Duration::from_millis(10), move |e: PlantEvent| {
        let line = match e {
            PlantEvent::Dead(d) => {
                eprintln!(
                    "plant: DEAD PEER: autopilot of airframe {} ({:?}) at plant time {:.3} s (step {}), its command missing for {:.1} ms (wall clock); holding its last command for at most 100 ms, then trim",
                    d.airframe, d.how, d.t_s, d.step, d.detected_after_ms
                );
                format!("{:.3},{},dead_{:?},,,,{:.3}", d.t_s, d.airframe, d.how, d.detected_after_ms)
            }
            PlantEvent::Source(c) => {
                if c.to == ipc_types::supervision::Applied::Trim || c.from == ipc_types::supervision::Applied::Trim {
                    eprintln!("plant: airframe {}: command now {:?} at plant time {:.3} s", c.airframe, c.to, c.t_s);
                }
                format!("{:.3},{},source,{:?},{:?},{:.3},", c.t_s, c.airframe, c.from, c.to, c.cmd_age_ms)
            }
        };
        if let Some(w) = file.as_mut() {
            let _ = writeln!(w, "{line}");
            let _ = w.flush();
        }
    })
    .map_err(|e| PlantError::Output(e.to_string()))
}
