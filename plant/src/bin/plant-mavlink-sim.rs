//! `plant-mavlink-sim`: the emulator's MAVLink mode, the simulator side of PX4's simulator interface
//! (`plant::mavlink::sim`). It starts the plan's airframes at their trajectories' start points, listens
//! on TCP `bind:base_port + i` for airframe i's flight controller, and flies each on the
//! HIL_ACTUATOR_CONTROLS it receives, with the plant's configuration (bias, disturbance, limits).
//!
//! ```text
//! plant-mavlink-sim --plan plan.json [--config plant.toml] [--rate-hz 1000] [--mode lockstep|realtime]
//!       [--bind 127.0.0.1] [--base-port 4560] [--odometry] [--gps-rate-hz 10] [--home LAT,LON,ALT]
//!       [--lockstep-timeout-ms 1000] [--signing-key FILE] [--duration S] [--connect-timeout S] [--out DIR]
//! ```
//!
//! It waits for every flight controller to connect (`--connect-timeout`, default 60 s), then runs until
//! `--duration` of simulation time (default t_f + 40 s), until every flight controller has disconnected,
//! or SIGINT/SIGTERM. It prints a JSON summary (steps, final positions, each link's counters) on standard
//! output and, with `--out DIR`, writes it to `DIR/mavlink-sim-summary.json`. Exit codes: 0 ok, 1 run-time
//! failure, 2 bad input. A thin adapter: its arguments are [`MavlinkSimArgs`], meant to move into
//! `plant --mode mavlink`.

use clap::{Args, Parser, ValueEnum};
use ipc_types::clock::{monotonic_ns, Periodic};
use ipc_types::{shutdown, Plan, Reference};
use nalgebra::Vector3;
use plant::mavlink::geo::Home;
use plant::mavlink::signing::SigningKey;
use plant::mavlink::sim::{MavlinkSim, SimConfig, WaitOutcome, DEFAULT_BASE_PORT, DEFAULT_SIM_SYSTEM_ID};
use plant::{Fleet, PlantConfig};
use std::net::IpAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SimMode {
    Lockstep,
    Realtime,
}

/// The MAVLink simulator's arguments.
#[derive(Args, Debug, Clone)]
pub struct MavlinkSimArgs {
    /// The plan (JSON): the airframes start at their trajectories' start points.
    #[arg(long)]
    plan: PathBuf,
    /// Plant TOML configuration (bias, disturbance, limits, substeps).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Physics step rate (Hz); the step must be a whole number of microseconds.
    #[arg(long, default_value_t = 1000)]
    rate_hz: u32,
    #[arg(long, value_enum, default_value_t = SimMode::Lockstep)]
    mode: SimMode,
    /// Address to listen on.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// Airframe i listens on base-port + i.
    #[arg(long, default_value_t = DEFAULT_BASE_PORT)]
    base_port: u16,
    /// Also send ODOMETRY (float precision) every step.
    #[arg(long)]
    odometry: bool,
    /// HIL_GPS rate (Hz).
    #[arg(long, default_value_t = 10.0)]
    gps_rate_hz: f64,
    /// Home (origin of the local NED frame): latitude, longitude (deg), altitude AMSL (m).
    #[arg(long, value_parser = parse_home)]
    home: Option<Home>,
    /// Lock-step: longest wait for a flight controller's answer (ms).
    #[arg(long, default_value_t = 1000)]
    lockstep_timeout_ms: u64,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex digits); never printed.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Own system id.
    #[arg(long, default_value_t = DEFAULT_SIM_SYSTEM_ID)]
    sim_system_id: u8,
    /// The flight controllers' system id (default: the first each connection hears from).
    #[arg(long)]
    fc_system_id: Option<u8>,
    /// Longest run in simulation time (s); default t_f + 40 s.
    #[arg(long)]
    duration: Option<f64>,
    /// How long to wait for every flight controller to connect (s).
    #[arg(long, default_value_t = 60.0)]
    connect_timeout: f64,
    /// Folder for mavlink-sim-summary.json.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Parser, Debug)]
#[command(
    name = "plant-mavlink-sim",
    about = "The emulator as a PX4-interface MAVLink simulator"
)]
struct Cli {
    #[command(flatten)]
    args: MavlinkSimArgs,
}

fn parse_home(s: &str) -> Result<Home, String> {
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

/// Bad input (exit 2) or a run-time failure (exit 1).
enum Failure {
    Input(String),
    Run(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli.args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(e)) => {
            eprintln!("plant-mavlink-sim: error: {e}");
            ExitCode::from(2)
        }
        Err(Failure::Run(e)) => {
            eprintln!("plant-mavlink-sim: error: {e}");
            ExitCode::from(1)
        }
    }
}

fn run(a: MavlinkSimArgs) -> Result<(), Failure> {
    shutdown::install().map_err(|e| Failure::Run(e.to_string()))?;
    if a.rate_hz == 0 || a.rate_hz > 100_000 {
        return Err(Failure::Input(format!(
            "--rate-hz = {}: must be in 1..=100000",
            a.rate_hz
        )));
    }
    if !(a.connect_timeout.is_finite() && a.connect_timeout > 0.0) {
        return Err(Failure::Input(format!(
            "--connect-timeout = {}: must be > 0",
            a.connect_timeout
        )));
    }
    let plan = Plan::read(&a.plan).map_err(|e| Failure::Input(e.to_string()))?;
    let cfg = match &a.config {
        Some(p) => PlantConfig::load(p).map_err(|e| Failure::Input(e.to_string()))?,
        None => PlantConfig::default(),
    };
    let signing = match &a.signing_key {
        Some(p) => Some(SigningKey::load(p).map_err(|e| Failure::Input(e.to_string()))?),
        None => None,
    };
    let duration_s = a.duration.unwrap_or(plan.tf_s + 40.0);
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(Failure::Input(format!(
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
    let mut sim = MavlinkSim::bind(Fleet::new(&cfg, &starts, dt_s), sim_cfg).map_err(|e| match e {
        plant::mavlink::sim::SimError::Bind { .. } => Failure::Run(e.to_string()),
        _ => Failure::Input(e.to_string()),
    })?;
    eprintln!(
        "plant-mavlink-sim: {n} airframes on {}:{}..{}, {:?}, {} Hz{}; waiting for the flight controllers",
        a.bind,
        a.base_port,
        usize::from(a.base_port) + n - 1,
        a.mode,
        a.rate_hz,
        if a.signing_key.is_some() { ", signed" } else { "" }
    );
    let deadline = Instant::now() + Duration::from_secs_f64(a.connect_timeout);
    while sim.connected() < n {
        sim.idle_until_ns(monotonic_ns() + 5_000_000);
        if shutdown::requested() {
            return Err(Failure::Run(
                "terminated while waiting for the flight controllers".into(),
            ));
        }
        if Instant::now() >= deadline {
            return Err(Failure::Run(format!(
                "only {} of {n} flight controllers connected within {} s",
                sim.connected(),
                a.connect_timeout
            )));
        }
    }
    let max_steps = (duration_s / dt_s).round() as u64;
    let wall = Instant::now();
    let mut timeouts = 0u64;
    let end = match a.mode {
        SimMode::Lockstep => loop {
            sim.send_step();
            let outcome = loop {
                match sim.wait_answers(Instant::now() + Duration::from_millis(50)) {
                    Some(o) => break Some(o),
                    None if shutdown::requested() => break None,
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
            while !sim.all_answered_once() && !shutdown::requested() && sim.connected() == n {
                sim.send_step();
                sim.idle_until_ns(monotonic_ns() + period_ns);
            }
            let mut timer =
                Periodic::new(period_ns, monotonic_ns() + period_ns).map_err(|e| Failure::Run(format!("{e:?}")))?;
            loop {
                sim.idle_until_ns(timer.next_deadline_ns());
                let tick = timer.wait();
                timeouts += tick.missed;
                sim.step();
                sim.send_step();
                if shutdown::requested() {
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
    let f = sim.fleet();
    let summary = serde_json::json!({
        "mode": format!("{:?}", a.mode).to_lowercase(),
        "airframes": n,
        "rate_hz": a.rate_hz,
        "end_reason": end,
        "steps": f.step_index,
        "sim_time_s": f.t_s,
        "wall_time_s": wall.elapsed().as_secs_f64(),
        "lockstep_waits_timed_out_or_deadlines_missed": timeouts,
        "final_p_ned_m": f.airframes.iter().map(|x| [x.state.p_ned.x, x.state.p_ned.y, x.state.p_ned.z]).collect::<Vec<_>>(),
        "links": (0..n).map(|i| sim.counters(i)).collect::<Vec<_>>(),
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    println!("{text}");
    if let Some(d) = &a.out {
        std::fs::create_dir_all(d).map_err(|e| Failure::Run(format!("{}: {e}", d.display())))?;
        let p = d.join("mavlink-sim-summary.json");
        std::fs::write(&p, text).map_err(|e| Failure::Run(format!("{}: {e}", p.display())))?;
    }
    eprintln!(
        "plant-mavlink-sim: end ({end}) after {} steps, {:.3} s",
        f.step_index, f.t_s
    );
    Ok(())
}
