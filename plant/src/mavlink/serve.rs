//! `plant mavlink-sim`: the emulator's MAVLink mode as a process, the simulator side of PX4's simulator
//! interface ([`super::sim::MavlinkSim`]). It starts the plan's airframes at their trajectories' start
//! points, listens on TCP `bind:base_port + i` for airframe i's flight controller, and flies each on the
//! HIL_ACTUATOR_CONTROLS it receives, with the plant's configuration (bias, disturbance, limits).
//!
//! It waits for every flight controller to connect (`--connect-timeout`, default 60 s), then runs until
//! `--duration` of simulation time (default t_f + 40 s), until every flight controller has disconnected,
//! or SIGINT/SIGTERM. The summary ([`SimSummary`]: steps, final true positions, each link's counters) is
//! printed on standard output and, with `--out DIR`, written to `DIR/mavlink-sim-summary.json`.
//!
//! * **Lock-step**: one step per answered HIL_SENSOR (see `sim`).
//! * **Real time**: a step every period on absolute deadlines on whole multiples of the period (the
//!   grid the autopilots' timers share), after a start barrier that repeats step 0 until every flight
//!   controller answered once. With `--out`, `mavlink-sim.hlog` holds the loop's `sense_to_actuate` as
//!   the simulator sees it: from sending step k to the first command that answers it (`time_usec` of
//!   step k), so the MAVLink path's whole loop (both links, the bridge, the autopilot) is in the run's
//!   latency table; `plant_wake_lateness` is the simulator's own.

use super::counters::LinkCounters;
use super::geo::Home;
use super::signing::SigningKey;
use super::sim::{MavlinkSim, SimConfig, WaitOutcome, DEFAULT_BASE_PORT, DEFAULT_SIM_SYSTEM_ID};
use crate::{Fleet, PlantConfig};
use ipc_types::clock::{monotonic_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig};
use ipc_types::process::{Classified, Exit, RtArgs};
use ipc_types::rt;
use ipc_types::{Plan, Reference};
use nalgebra::Vector3;
use serde::Serialize;
use std::net::IpAddr;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How the simulator steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SimMode {
    Lockstep,
    Realtime,
}

/// The MAVLink simulator's arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct SimArgs {
    /// The plan (JSON): the airframes start at their trajectories' start points.
    #[arg(long)]
    pub plan: PathBuf,
    /// Plant TOML configuration (bias, disturbance, limits, substeps).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Physics step rate (Hz); the step must be a whole number of microseconds.
    #[arg(long, default_value_t = 1000)]
    pub rate_hz: u32,
    #[arg(long, value_enum, default_value_t = SimMode::Lockstep)]
    pub mode: SimMode,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    pub bind: IpAddr,
    /// Airframe i listens on base-port + i; 0: the first free range of consecutive ports from a start
    /// the process id picks (give --port-file to learn it).
    #[arg(long, default_value_t = DEFAULT_BASE_PORT)]
    pub base_port: u16,
    /// Write the base port to this file once listening (for a bridge started after it).
    #[arg(long)]
    pub port_file: Option<PathBuf>,
    /// Also send ODOMETRY (float precision) every step.
    #[arg(long)]
    pub odometry: bool,
    /// HIL_GPS rate (Hz).
    #[arg(long, default_value_t = 10.0)]
    pub gps_rate_hz: f64,
    /// Home (origin of the local NED frame): latitude, longitude (deg), altitude AMSL (m).
    #[arg(long, value_parser = parse_home)]
    pub home: Option<Home>,
    /// Lock-step: longest wait for a flight controller's answer (ms).
    #[arg(long, default_value_t = 1000)]
    pub lockstep_timeout_ms: u64,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex digits); never printed.
    #[arg(long)]
    pub signing_key: Option<PathBuf>,
    /// Own system id.
    #[arg(long, default_value_t = DEFAULT_SIM_SYSTEM_ID)]
    pub sim_system_id: u8,
    /// The flight controllers' system id (default: the first each connection hears from).
    #[arg(long)]
    pub fc_system_id: Option<u8>,
    /// Longest run in simulation time (s); default t_f + 40 s.
    #[arg(long)]
    pub duration: Option<f64>,
    /// How long to wait for every flight controller to connect (s).
    #[arg(long, default_value_t = 60.0)]
    pub connect_timeout: f64,
    /// Folder for mavlink-sim-summary.json (and, in real time, mavlink-sim.hlog).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// A link fault for the robustness tests, `silence:I:FROM_S:FOR_S` (airframe I's link gets nothing
    /// for FOR_S seconds of simulation time from FROM_S) or `disconnect:I:FROM_S:FOR_S` (its connection
    /// is closed and a new one not accepted until then); repeatable.
    #[arg(long, value_parser = parse_fault)]
    pub fault: Vec<Fault>,
    #[command(flatten)]
    pub rt: RtArgs,
}

/// What a [`Fault`] does to its link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FaultKind {
    Silence,
    Disconnect,
}

/// A link fault over a span of simulation time (`--fault`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    pub airframe: usize,
    pub from_s: f64,
    pub for_s: f64,
}

impl Fault {
    fn active(&self, t_s: f64) -> bool {
        t_s >= self.from_s && t_s < self.from_s + self.for_s
    }
}

/// `silence:I:FROM_S:FOR_S` or `disconnect:I:FROM_S:FOR_S`.
pub fn parse_fault(s: &str) -> Result<Fault, String> {
    let f: Vec<&str> = s.split(':').collect();
    let kind = match f.first() {
        Some(&"silence") => FaultKind::Silence,
        Some(&"disconnect") => FaultKind::Disconnect,
        _ => {
            return Err(format!(
                "{s:?}: expected silence:I:FROM_S:FOR_S or disconnect:I:FROM_S:FOR_S"
            ))
        }
    };
    let num = |i: usize| -> Result<f64, String> {
        let v: f64 = f
            .get(i)
            .ok_or_else(|| format!("{s:?}: expected KIND:I:FROM_S:FOR_S"))?
            .parse()
            .map_err(|e| format!("{s:?}: {e}"))?;
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(format!("{s:?}: {v} must be finite and >= 0"))
        }
    };
    if f.len() != 4 {
        return Err(format!("{s:?}: expected KIND:I:FROM_S:FOR_S"));
    }
    let airframe = f[1].parse::<usize>().map_err(|e| format!("{s:?}: airframe {e}"))?;
    Ok(Fault {
        kind,
        airframe,
        from_s: num(2)?,
        for_s: num(3)?,
    })
}

/// Applies the faults at simulation time `t_s` (each on its transitions).
fn apply_faults(sim: &mut MavlinkSim, faults: &[Fault], on: &mut [bool], t_s: f64) {
    for (f, on) in faults.iter().zip(on.iter_mut()) {
        let now = f.active(t_s);
        if now != *on {
            *on = now;
            eprintln!(
                "mavlink-sim: fault {:?} of airframe {} {} at {t_s:.3} s",
                f.kind,
                f.airframe,
                if now { "begins" } else { "ends" }
            );
            match f.kind {
                FaultKind::Silence => sim.set_silent(f.airframe, now),
                FaultKind::Disconnect => sim.disconnect(f.airframe, now),
            }
        }
    }
}

/// `LAT,LON,ALT` (deg, deg, m).
pub fn parse_home(s: &str) -> Result<Home, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    match v[..] {
        [lat_deg, lon_deg, alt_m] => Ok(Home {
            lat_deg,
            lon_deg,
            alt_m,
        }),
        _ => Err(format!("{s:?}: expected LAT,LON,ALT")),
    }
}

/// Why the simulator stopped with an error.
#[derive(Debug)]
pub enum SimRunError {
    /// Bad input (exit 2): an option, the plan, the configuration, the key file.
    Input(String),
    /// A run-time failure (exit 1): a port taken, flight controllers that never came, a file.
    Run(String),
}

impl std::fmt::Display for SimRunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Input(e) | Self::Run(e) => write!(f, "{e}"),
        }
    }
}

impl Classified for SimRunError {
    fn exit(&self) -> Exit {
        match self {
            Self::Input(_) => Exit::BadInput,
            Self::Run(_) => Exit::Failure,
        }
    }
}

/// `mavlink-sim-summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct SimSummary {
    pub mode: SimMode,
    pub airframes: usize,
    pub rate_hz: u32,
    /// `duration`, `every flight controller disconnected` or `terminated`.
    pub end_reason: String,
    pub steps: u64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
    /// Lock-step: steps some flight controller did not answer in time.
    pub lockstep_waits_timed_out: u64,
    /// Real time: deadlines of the simulator's loop missed.
    pub deadlines_missed: u64,
    /// The true final positions (m, NED).
    pub final_p_ned_m: Vec<[f64; 3]>,
    /// Each airframe's link.
    pub links: Vec<LinkCounters>,
    /// Real time, with `--out`: the latency log.
    pub latency_log: Option<PathBuf>,
}

/// Runs the simulator (see the module doc) until its end; `stop` is checked between steps.
pub fn run(a: &SimArgs, stop: &dyn Fn() -> bool) -> Result<SimSummary, SimRunError> {
    if a.rate_hz == 0 || a.rate_hz > 100_000 {
        return Err(SimRunError::Input(format!(
            "--rate-hz = {}: must be in 1..=100000",
            a.rate_hz
        )));
    }
    if !(a.connect_timeout.is_finite() && a.connect_timeout > 0.0) {
        return Err(SimRunError::Input(format!(
            "--connect-timeout = {}: must be > 0",
            a.connect_timeout
        )));
    }
    let plan = Plan::read(&a.plan).map_err(|e| SimRunError::Input(e.to_string()))?;
    let cfg = match &a.config {
        Some(p) => PlantConfig::load(p).map_err(|e| SimRunError::Input(e.to_string()))?,
        None => PlantConfig::default(),
    };
    let signing = match &a.signing_key {
        Some(p) => Some(SigningKey::load(p).map_err(|e| SimRunError::Input(e.to_string()))?),
        None => None,
    };
    let duration_s = a.duration.unwrap_or(plan.tf_s + 40.0);
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(SimRunError::Input(format!(
            "--duration = {duration_s}: must be finite and > 0"
        )));
    }
    let dt_s = 1.0 / f64::from(a.rate_hz);
    let starts: Vec<Vector3<f64>> = plan
        .trajectories
        .iter()
        .map(|t| Vector3::from(t.sample(t.t0_s()).p_ned))
        .collect();
    let n = starts.len();
    if let Some(f) = a.fault.iter().find(|f| f.airframe >= n) {
        return Err(SimRunError::Input(format!(
            "--fault: airframe {} of a plan of {n} airframes",
            f.airframe
        )));
    }
    let mut faults_on = vec![false; a.fault.len()];
    let sim_cfg = SimConfig {
        bind: a.bind,
        base_port: a.base_port,
        lockstep: a.mode == SimMode::Lockstep,
        lockstep_timeout: Duration::from_millis(a.lockstep_timeout_ms),
        gps_rate_hz: a.gps_rate_hz,
        odometry: a.odometry,
        home: a.home.unwrap_or_default(),
        system_id: a.sim_system_id,
        fc_system: a.fc_system_id,
        signing,
        ..SimConfig::default()
    };
    let fleet = Fleet::new(&cfg, &starts, dt_s);
    let mut sim = bind(fleet, sim_cfg)?;
    let base_port = sim.port(0);
    if let Some(p) = &a.port_file {
        // Written whole, then renamed, so a reader never sees half a number.
        let tmp = p.with_extension("tmp");
        std::fs::write(&tmp, format!("{base_port}\n"))
            .and_then(|_| std::fs::rename(&tmp, p))
            .map_err(|e| SimRunError::Run(format!("{}: {e}", p.display())))?;
    }
    let latency = match (&a.out, a.mode) {
        (Some(d), SimMode::Realtime) => {
            std::fs::create_dir_all(d).map_err(|e| SimRunError::Run(format!("{}: {e}", d.display())))?;
            let c = LoggerConfig {
                comment: format!("mavlink-sim, {n} airframes, real time"),
                ..LoggerConfig::default()
            };
            let (logger, rec) =
                LatencyLogger::start(d.join("mavlink-sim.hlog"), c).map_err(|e| SimRunError::Run(e.to_string()))?;
            sim.set_latency(rec);
            Some(logger)
        }
        _ => None,
    };
    eprintln!(
        "mavlink-sim: {n} airframes on {}:{}..{}, {:?}, {} Hz{}; waiting for the flight controllers",
        a.bind,
        base_port,
        usize::from(base_port) + n - 1,
        a.mode,
        a.rate_hz,
        if a.signing_key.is_some() { ", signed" } else { "" }
    );
    let deadline = Instant::now() + Duration::from_secs_f64(a.connect_timeout);
    while sim.connected() < n {
        sim.idle_until_ns(monotonic_ns() + 5_000_000);
        if stop() {
            return Err(SimRunError::Run(
                "terminated while waiting for the flight controllers".into(),
            ));
        }
        if Instant::now() >= deadline {
            return Err(SimRunError::Run(format!(
                "only {} of {n} flight controllers connected within {} s",
                sim.connected(),
                a.connect_timeout
            )));
        }
    }
    let max_steps = (duration_s / dt_s).round() as u64;
    let rt_report = rt::apply(&a.rt.options(a.mode == SimMode::Realtime, 80));
    eprintln!("mavlink-sim: {rt_report}");
    let wall = Instant::now();
    let (mut timeouts, mut missed) = (0u64, 0u64);
    let end = match a.mode {
        SimMode::Lockstep => loop {
            let t_s = sim.fleet().t_s;
            apply_faults(&mut sim, &a.fault, &mut faults_on, t_s);
            sim.send_step();
            let outcome = loop {
                match sim.wait_answers(Instant::now() + Duration::from_millis(50)) {
                    Some(o) => break Some(o),
                    None if stop() => break None,
                    None => {}
                }
            };
            match outcome {
                None => break "terminated",
                Some(WaitOutcome::TimedOut) => timeouts += 1,
                Some(WaitOutcome::Answered) => {}
            }
            sim.step();
            if sim.connected() == 0 {
                break "every flight controller disconnected";
            }
            if sim.fleet().step_index >= max_steps {
                break "duration";
            }
        },
        SimMode::Realtime => {
            let period_ns = 1_000_000_000 / u64::from(a.rate_hz);
            // Start barrier: step 0 every period until every FC answered once.
            while !sim.all_answered_once() && !stop() && sim.connected() == n {
                sim.send_step();
                sim.idle_until_ns(monotonic_ns() + period_ns);
            }
            let start = (monotonic_ns() / period_ns + 2) * period_ns;
            let mut timer = Periodic::new(period_ns, start).map_err(|e| SimRunError::Run(format!("{e:?}")))?;
            loop {
                sim.idle_until_ns(timer.next_deadline_ns());
                let tick = timer.wait();
                missed += tick.missed;
                sim.record_wake(tick.lateness_ns, tick.missed);
                sim.step();
                let t_s = sim.fleet().t_s;
                apply_faults(&mut sim, &a.fault, &mut faults_on, t_s);
                sim.send_step();
                if stop() {
                    break "terminated";
                }
                if sim.connected() == 0 {
                    break "every flight controller disconnected";
                }
                if sim.fleet().step_index >= max_steps {
                    break "duration";
                }
            }
        }
    };
    if end == "duration" {
        // The last step's states, so flight controllers that end at the same step get them.
        sim.send_step();
        sim.idle_until_ns(monotonic_ns() + 20_000_000);
    }
    let wall_time_s = wall.elapsed().as_secs_f64();
    drop(rt_report);
    drop(sim.take_latency());
    let latency_log = match latency {
        Some(l) => Some(l.stop().map_err(|e| SimRunError::Run(e.to_string()))?.path),
        None => None,
    };
    let f = sim.fleet();
    let summary = SimSummary {
        mode: a.mode,
        airframes: n,
        rate_hz: a.rate_hz,
        end_reason: end.into(),
        steps: f.step_index,
        sim_time_s: f.t_s,
        wall_time_s,
        lockstep_waits_timed_out: timeouts,
        deadlines_missed: missed,
        final_p_ned_m: f
            .airframes
            .iter()
            .map(|x| [x.state.p_ned.x, x.state.p_ned.y, x.state.p_ned.z])
            .collect(),
        links: (0..n).map(|i| sim.counters(i)).collect(),
        latency_log,
    };
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d).map_err(|e| SimRunError::Run(format!("{}: {e}", d.display())))?;
        let p = d.join("mavlink-sim-summary.json");
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        std::fs::write(&p, text).map_err(|e| SimRunError::Run(format!("{}: {e}", p.display())))?;
    }
    eprintln!("mavlink-sim: end ({end}) after {} steps, {:.3} s", f.step_index, f.t_s);
    Ok(summary)
}

/// Binds `a.base_port..+n`, or with base 0 the first free range of consecutive ports from a start
/// between 20000 and 59999 that the process id picks (up to 50 tries, 97 ports apart).
fn bind(fleet: Fleet, cfg: SimConfig) -> Result<MavlinkSim, SimRunError> {
    let classify = |e: super::sim::SimError| match e {
        super::sim::SimError::Bind { .. } => SimRunError::Run(e.to_string()),
        _ => SimRunError::Input(e.to_string()),
    };
    if cfg.base_port != 0 {
        return MavlinkSim::bind(fleet, cfg).map_err(classify);
    }
    let mut last = None;
    for k in 0..50u32 {
        let base = 20_000 + (std::process::id().wrapping_mul(7919).wrapping_add(k * 97) % 40_000) as u16;
        let try_cfg = SimConfig {
            base_port: base,
            ..cfg.clone()
        };
        match MavlinkSim::bind(fleet.clone(), try_cfg) {
            Ok(sim) => return Ok(sim),
            Err(e @ super::sim::SimError::Bind { .. }) => last = Some(e),
            Err(e) => return Err(classify(e)),
        }
    }
    Err(classify(last.expect("at least one try")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_span_their_simulation_time() {
        let f = parse_fault("silence:3:2.0:0.5").unwrap();
        assert_eq!(
            f,
            Fault {
                kind: FaultKind::Silence,
                airframe: 3,
                from_s: 2.0,
                for_s: 0.5
            }
        );
        assert!(!f.active(1.999) && f.active(2.0) && f.active(2.499) && !f.active(2.5));
        assert_eq!(parse_fault("disconnect:0:1:1").unwrap().kind, FaultKind::Disconnect);
        for bad in [
            "pause:1:1:1",
            "silence:1:1",
            "silence:1:1:1:1",
            "silence:x:1:1",
            "silence:1:-1:1",
            "silence:1:1:nan",
        ] {
            let e = parse_fault(bad).unwrap_err();
            assert!(e.contains(bad), "{bad}: {e}");
        }
    }
}
