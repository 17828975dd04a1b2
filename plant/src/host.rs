//! The plant side as a process (feature `runtime`): what the `plant` emulator and the MAVLink bridge
//! (`mavlink-bridge`, in tools) share around [`PlantSide`], so the autopilots cannot tell them apart.
//!
//! * The command line ([`SideArgs`]): prefix, airframes, mode, rate, duration, hover, tolerance, output
//!   folder, `--notify`, the plan timeout, the real-time flags.
//! * The services: the plant's node name and [`IoxAutopilotPorts`], opened before the plan so
//!   autopilots that start early find them; then the plan from the plan service (starts and goals).
//! * The outputs: `plant.csv` (every airframe at 50 Hz), `plant-events.csv` (dead autopilots,
//!   fresh/held/trim changes), `plant.hlog` (latency, real time) and `plant-summary.json`
//!   (`ipc_types::summary::PlantSummary`, also after SIGINT/SIGTERM, then `end_reason` = `terminated`).
//! * The real-time set-up, the run ([`PlantSide::run_lockstep`] or [`PlantSide::run_realtime`]), the
//!   end of run on the autopilots' side and the summary.
//!
//! What produces the states, the ports the runtime talks through and the real-time pacer are the
//! caller's ([`Wiring`], built once the plan is in): the emulator passes its `Fleet`, the ports as
//! opened and a pacer on the period grid; the bridge its links.

use crate::runtime::AutopilotPorts;
use crate::runtime::{IoxAutopilotPorts, PlantEvent, PlantSide, PlantSideConfig, RingTelemetry, RunMeta};
use crate::source::StateSource;
use ipc_types::clock::{MonotonicClock, Pacer, Periodic};
use ipc_types::mode::RunMode;
use ipc_types::outputs::{OutputSpec, Outputs};
use ipc_types::process::{BadArg, Classified, Exit, PrefixArg, RtArgs};
use ipc_types::services::{self, StackServices};
use ipc_types::summary::{self, EndReason, PlantSummary};
use ipc_types::writer::{CsvSink, Drain, RecordSink};
use ipc_types::{rt, shutdown, Plan, Reference};
use nalgebra::Vector3;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The command line of a plant-side process.
#[derive(clap::Args, Debug, Clone)]
pub struct SideArgs {
    #[command(flatten)]
    pub prefix: PrefixArg,
    /// Number of airframes of the run (must match the plan).
    #[arg(long)]
    pub airframes: usize,
    #[arg(long, value_enum, default_value_t = RunMode::Realtime)]
    pub mode: RunMode,
    /// Step rate (Hz); the autopilots' inner rate (their `rates.inner_hz` must equal it).
    #[arg(long, default_value_t = 1000)]
    pub rate_hz: u32,
    /// Longest run in plant time (s); default t_f + 40 s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// Hover after the formation is reached (s).
    #[arg(long, default_value_t = 3.0)]
    pub hover: f64,
    /// Distance to the goal at which an airframe counts as arrived (m).
    #[arg(long, default_value_t = 0.1)]
    pub reach_tol_m: f64,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Real-time mode: signal `state_ready` after each publish (for autopilots run with `--wake event`).
    #[arg(long)]
    pub notify: bool,
    /// How long to wait for the plan (s).
    #[arg(long, default_value_t = 60.0)]
    pub plan_timeout: f64,
    #[command(flatten)]
    pub rt: RtArgs,
}

impl SideArgs {
    /// Checks every value (before anything starts).
    pub fn validate(&self) -> Result<(), BadArg> {
        if self.rate_hz == 0 || self.rate_hz > 10_000 {
            return Err(BadArg::new("rate-hz", self.rate_hz, "must be in 1..=10000"));
        }
        if !(self.hover.is_finite() && self.hover >= 0.0) {
            return Err(BadArg::new("hover", self.hover, "must be finite and >= 0"));
        }
        if !(self.reach_tol_m.is_finite() && self.reach_tol_m > 0.0) {
            return Err(BadArg::new("reach-tol-m", self.reach_tol_m, "must be finite and > 0"));
        }
        if let Some(d) = self.duration {
            if !(d.is_finite() && d > 0.0) {
                return Err(BadArg::new("duration", d, "must be finite and > 0"));
            }
        }
        if !(self.plan_timeout.is_finite() && self.plan_timeout > 0.0) {
            return Err(BadArg::new("plan-timeout", self.plan_timeout, "must be finite and > 0"));
        }
        Ok(())
    }

    /// The step period (s).
    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz as f64
    }
}

/// Why a plant-side process stopped with an error.
#[derive(Debug)]
pub enum HostError {
    Arg(BadArg),
    /// Bad input the caller found (a configuration file, a key file): exit 2.
    Input(String),
    Service(String),
    Plan(services::PlanServiceError),
    /// The state source failed at run time (exit 1).
    Source(String),
    Output(String),
}

impl std::fmt::Display for HostError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Arg(e) => write!(f, "{e}"),
            Self::Plan(e) => write!(f, "{e}"),
            Self::Input(e) | Self::Service(e) | Self::Source(e) | Self::Output(e) => write!(f, "{e}"),
        }
    }
}

impl Classified for HostError {
    fn exit(&self) -> Exit {
        use services::PlanServiceError as P;
        match self {
            Self::Arg(_) | Self::Input(_) | Self::Plan(P::AirframeCount { .. } | P::Sample(_)) => Exit::BadInput,
            _ => Exit::Failure,
        }
    }
}

/// What the plan says the run is (given to the caller's [`Wiring`] builder).
#[derive(Debug, Clone)]
pub struct Flight {
    pub plan: Plan,
    /// Step period (s).
    pub dt_s: f64,
    /// Each airframe's start: its trajectory at t0 (m, NED).
    pub starts: Vec<Vector3<f64>>,
    /// Each airframe's goal: its trajectory after t_f (m, NED).
    pub goals_ned_m: Vec<[f64; 3]>,
    /// Longest run (s of plant time).
    pub duration_s: f64,
}

/// What the caller wires into the runtime.
pub struct Wiring<S, A, F> {
    pub source: S,
    /// The ports the runtime talks to the autopilots through (the opened [`IoxAutopilotPorts`], or
    /// a layer over them).
    pub ports: A,
    /// Real time: the pacer, given the time the start barrier ended (see [`grid_pacer`]).
    pub make_pacer: F,
    /// An extra reason to end the run early (checked with SIGINT/SIGTERM; the run then ends as
    /// `terminated`).
    pub stop: Box<dyn Fn() -> bool>,
}

/// The emulator's pacer: deadlines on whole multiples of the period (the next boundary but one), so
/// autopilots on their own timers share its grid.
pub fn grid_pacer(period_ns: u64) -> impl FnOnce(u64) -> Periodic {
    move |now| Periodic::new(period_ns, (now / period_ns + 2) * period_ns).expect("period > 0")
}

/// How the run went.
pub struct Finished<S: StateSource> {
    pub end: EndReason,
    pub summary: PlantSummary,
    /// The runtime with its source (for what the caller adds to the summary).
    pub side: PlantSide<S>,
}

/// Runs one plant side: services, plan, `build`, outputs, the run, the summary (see the module doc).
/// `tag` starts every message (`plant`, `mavlink-bridge`).
pub fn run<S, A, P, F>(
    tag: &str,
    a: &SideArgs,
    build: impl FnOnce(&Flight, IoxAutopilotPorts) -> Result<Wiring<S, A, F>, HostError>,
) -> Result<Finished<S>, HostError>
where
    S: StateSource,
    A: AutopilotPorts,
    P: Pacer,
    F: FnOnce(u64) -> P,
{
    a.validate().map_err(HostError::Arg)?;
    let svc = StackServices::new(&a.prefix.prefix, a.airframes).map_err(|_| {
        HostError::Arg(BadArg::new(
            "airframes",
            a.airframes,
            "must be in 1..=64 (and --prefix of [A-Za-z0-9_-])",
        ))
    })?;
    shutdown::install().map_err(|e| HostError::Service(e.to_string()))?;
    let node = services::create_node(&services::plant_node_name(&a.prefix.prefix))
        .map_err(|e| HostError::Service(e.to_string()))?;
    // Ports first (so autopilots that start early find the services), then the plan.
    let ports = IoxAutopilotPorts::open(&node, &svc).map_err(|e| HostError::Service(e.to_string()))?;
    eprintln!("{tag}: waiting for the plan on {}", svc.name("plan"));
    let timeout = Duration::from_secs_f64(a.plan_timeout);
    let (_, plan) = services::receive_plan(&node, &svc, timeout, &shutdown::requested).map_err(HostError::Plan)?;
    let dt_s = a.dt_s();
    let at = |t: &ipc_types::Trajectory, t_s: f64| t.sample(t_s).p_ned;
    let starts = plan
        .trajectories
        .iter()
        .map(|t| Vector3::from(at(t, t.t0_s())))
        .collect();
    let goals_ned_m: Vec<[f64; 3]> = plan.trajectories.iter().map(|t| at(t, t.tf_s() + 1.0)).collect();
    let duration_s = a.duration.unwrap_or(plan.tf_s + 40.0);
    let flight = Flight {
        dt_s,
        starts,
        goals_ned_m: goals_ned_m.clone(),
        duration_s,
        plan,
    };
    let Wiring {
        source,
        mut ports,
        make_pacer,
        stop: extra_stop,
    } = build(&flight, ports)?;
    let side_cfg = PlantSideConfig {
        mode: a.mode,
        max_steps: (duration_s / dt_s).round() as u64,
        goals_ned_m,
        tf_s: flight.plan.tf_s,
        hover_s: a.hover,
        reach_tol_m: a.reach_tol_m,
        policy: Default::default(),
        record_every: (a.rate_hz / 50).max(1) as u64,
        notify: a.notify,
        timeouts: Default::default(),
    };
    let mut side = PlantSide::new(source, side_cfg);
    eprintln!(
        "{tag}: plan received: {} airframes, t_f = {:.3} s; mode {}, {} Hz, run up to {duration_s:.1} s",
        a.airframes, flight.plan.tf_s, a.mode, a.rate_hz
    );

    // Non-real-time side, started before the real-time set-up so it stays SCHED_OTHER.
    let out = |name: &str| a.out.as_ref().map(|d| d.join(name));
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d).map_err(|e| HostError::Output(format!("{}: {e}", d.display())))?;
    }
    let mut sinks: Vec<Box<dyn RecordSink>> = Vec::new();
    if let Some(p) = out("plant.csv") {
        sinks.push(Box::new(
            CsvSink::create(&p, 1).map_err(|e| HostError::Output(e.to_string()))?,
        ));
    }
    let latency = out("plant.hlog").map(|p| (p, format!("{tag}, {} airframes, mode {}", a.airframes, a.mode)));
    let spec = OutputSpec {
        name: format!("{tag}-writer"),
        sinks,
        latency,
    };
    let (outputs, records, latency) = Outputs::start(spec).map_err(|e| HostError::Output(e.to_string()))?;
    let (events, drain) = event_drain(tag, out("plant-events.csv"))?;
    let mut tel = RingTelemetry {
        records,
        events: Some(events),
        latency,
        events_dropped: 0,
    };

    let rt_report = rt::apply(&a.rt.options(a.mode == RunMode::Realtime, 80));
    eprintln!("{tag}: {rt_report}");
    let rt_text = rt_report.to_string();
    let wall = Instant::now();
    let clock = MonotonicClock;
    let stop = || shutdown::requested() || extra_stop();
    let end = match a.mode {
        RunMode::Lockstep => side.run_lockstep(&mut ports, &clock, &mut tel, &stop),
        RunMode::Realtime => side.run_realtime(&mut ports, &clock, &mut tel, &stop, make_pacer),
    };
    let wall_time_s = wall.elapsed().as_secs_f64();
    side.finish(&mut ports, &clock);
    drop(rt_report);
    if side.started_without() > 0 {
        eprintln!(
            "{tag}: {} autopilots had not answered within 30 s; started anyway",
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
    // The summary is written whatever the outputs did; a failed output makes the exit status 1.
    let (written, finish_err) = match outputs.finish() {
        Ok(w) => (w, None),
        Err(e) => (Default::default(), Some(e.to_string())),
    };
    let drain_err = drain.finish().err().map(|e| format!("plant-events.csv: {e}"));
    let meta = RunMeta {
        rt: rt_text,
        prefix: a.prefix.prefix.clone(),
        wall_time_s,
        flight_log_rows: written.records.written,
        flight_log_dropped: written.records.dropped,
        latency_log: written.latency_log,
        latency_records_dropped: written.latency_records_dropped,
    };
    let mut s = side.summary(end, meta);
    let closing = [finish_err, drain_err]
        .into_iter()
        .flatten()
        .reduce(|a, b| format!("{a}; {b}"));
    s.output_failures = summary::OutputFailure::collect(&written.records.failed, closing);
    if let Some(p) = out("plant-summary.json") {
        summary::write(&p, &s).map_err(|e| HostError::Output(e.to_string()))?;
    }
    let max_err = s.final_pos_err_m.iter().cloned().fold(0.0, f64::max);
    eprintln!(
        "{tag}: end ({}) after {} steps, plant time {:.3} s in {wall_time_s:.2} s wall; min separation {:.3} m; max final error {max_err:.3e} m",
        serde_json::to_string(&end).unwrap_or_default().trim_matches('"'), s.steps, s.plant_time_s, s.min_separation_m.unwrap_or(f64::NAN)
    );
    if end == EndReason::Terminated && shutdown::requested() {
        eprintln!(
            "{tag}: stopped by signal {} (summary written, marked terminated)",
            shutdown::signal()
        );
    }
    // Ports, services and the node drop here, removing their shared-memory files.
    drop(ports);
    drop(node);
    if let Some(f) = s.output_failures.first() {
        return Err(HostError::Output(format!("{}: {}", f.path.display(), f.reason)));
    }
    Ok(Finished { end, summary: s, side })
}

/// The events' thread: prints dead autopilots and trim changes as they happen, and keeps every event
/// in `plant-events.csv` (plant time, airframe, event, detail).
fn event_drain(tag: &str, path: Option<PathBuf>) -> Result<(rtrb::Producer<PlantEvent>, Drain), HostError> {
    let mut file = match &path {
        Some(p) => {
            let f = std::fs::File::create(p).map_err(|e| HostError::Output(format!("{}: {e}", p.display())))?;
            let mut w = std::io::BufWriter::new(f);
            let _ = writeln!(w, "t_s,airframe,event,from,to,cmd_age_ms,detected_after_ms");
            Some(w)
        }
        None => None,
    };
    let tag = tag.to_string();
    Drain::spawn(&format!("{tag}-events"), 1024, Duration::from_millis(10), move |e: PlantEvent| {
        let line = match e {
            PlantEvent::Dead(d) => {
                eprintln!(
                    "{tag}: DEAD PEER: autopilot of airframe {} ({:?}) at plant time {:.3} s (step {}), its command missing for {:.1} ms (wall clock); holding its last command for at most 100 ms, then trim",
                    d.airframe, d.how, d.t_s, d.step, d.detected_after_ms
                );
                format!("{:.3},{},dead_{:?},,,,{:.3}", d.t_s, d.airframe, d.how, d.detected_after_ms)
            }
            PlantEvent::Source(c) => {
                if c.to == ipc_types::supervision::Applied::Trim || c.from == ipc_types::supervision::Applied::Trim {
                    eprintln!("{tag}: airframe {}: command now {:?} at plant time {:.3} s", c.airframe, c.to, c.t_s);
                }
                format!("{:.3},{},source,{:?},{:?},{:.3},", c.t_s, c.airframe, c.from, c.to, c.cmd_age_ms)
            }
        };
        if let Some(w) = file.as_mut() {
            let _ = writeln!(w, "{line}");
            let _ = w.flush();
        }
    })
    .map_err(|e| HostError::Output(e.to_string()))
}
