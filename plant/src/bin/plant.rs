//! `plant`: the emulator process, and with `plant mavlink-sim` its MAVLink mode.
//!
//! ```text
//! plant --prefix P --airframes N [--mode lockstep|realtime] [--rate-hz 1000] [--config plant.toml]
//!       [--duration S] [--hover S] [--reach-tol-m 0.1] [--out DIR] [--notify] [--plan-timeout S]
//!       [--quantise hil-state-quaternion|odometry]
//!       [--core C] [--fifo-priority P] [--no-mlock] [--cpu-dma-latency-zero]
//! plant mavlink-sim --plan plan.json [--config plant.toml] [--rate-hz 1000] [--mode lockstep|realtime]
//!       [--bind 127.0.0.1] [--base-port 4560] [--odometry] [--gps-rate-hz 10] [--home LAT,LON,ALT]
//!       [--lockstep-timeout-ms 1000] [--signing-key FILE] [--duration S] [--connect-timeout S] [--out DIR]
//! ```
//!
//! The emulator: [`plant::host::run`] (the plant side over the stack's iceoryx2 services, the policies
//! of [`plant::runtime::PlantSide`]) over the emulator ([`plant::Fleet`]); `--quantise M` publishes the
//! states as MAVLink message M carries them and applies the commands as HIL_ACTUATOR_CONTROLS carries
//! them ([`plant::mavlink::quantised`]), the prediction of a flight through the MAVLink bridge. Outputs
//! in `--out DIR`: `plant.csv`, `plant-events.csv`, `plant.hlog`, `plant-summary.json` (see `host`).
//!
//! `plant mavlink-sim`: the simulator side of PX4's simulator interface ([`plant::mavlink::serve`]);
//! prints its summary as JSON (and writes `DIR/mavlink-sim-summary.json`).
//!
//! Exit status: `ipc_types::process` (0 done, 1 failure, 2 bad input).

use clap::Parser;
use ipc_types::process;
use ipc_types::shutdown;
use plant::host::{self, grid_pacer, HostError, SideArgs, Wiring};
use plant::mavlink::geo::{Home, LocalProjection};
use plant::mavlink::quantised::{Quantised, StateMessage};
use plant::mavlink::serve::{self, SimArgs, SimRunError};
use plant::{Fleet, PlantConfig};
use std::path::PathBuf;
use std::process::ExitCode;

/// The emulator.
#[derive(Parser, Debug)]
#[command(
    name = "plant",
    about = "6-DOF helicopter emulator process of the flight stack (iceoryx2)",
    after_help = "The emulator's MAVLink mode (the simulator side of PX4's simulator interface): plant mavlink-sim --help"
)]
struct EmulatorArgs {
    #[command(flatten)]
    side: SideArgs,
    /// Plant TOML configuration (bias, disturbance, limits, substeps); default: nominal, no disturbance.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Publish the states as this MAVLink message carries them and apply the commands as
    /// HIL_ACTUATOR_CONTROLS carries them (the MAVLink path's quantisation, around PX4 SITL's home).
    #[arg(long, value_enum)]
    quantise: Option<StateMessage>,
    /// Check the arguments and the configuration, then exit (0 good, 2 bad) without starting.
    #[arg(long)]
    check: bool,
}

/// The emulator's MAVLink mode.
#[derive(Parser, Debug)]
#[command(
    name = "plant mavlink-sim",
    about = "The emulator's MAVLink mode: the simulator side of PX4's simulator interface on TCP 4560 + i"
)]
struct MavlinkSimCli {
    #[command(flatten)]
    args: SimArgs,
}

/// The subcommand of the MAVLink mode (the emulator takes no subcommand, so its command line, which
/// run.sh and the tests use, stays as it was).
const MAVLINK_SIM: &str = "mavlink-sim";

fn main() -> ExitCode {
    let mut argv: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if argv.get(1).is_some_and(|a| a == MAVLINK_SIM) {
        argv.remove(1);
        let a = MavlinkSimCli::parse_from(argv).args;
        return match mavlink_sim(&a) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => process::fail("plant mavlink-sim", &e),
        };
    }
    match emulator(&EmulatorArgs::parse_from(argv)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => process::fail("plant", &e),
    }
}

fn emulator(a: &EmulatorArgs) -> Result<(), HostError> {
    // Everything the command line says is checked before anything starts.
    a.side.validate().map_err(HostError::Arg)?;
    let cfg = match &a.config {
        Some(p) => PlantConfig::load(p).map_err(|e| HostError::Input(e.to_string()))?,
        None => PlantConfig::default(),
    };
    if a.check {
        return Ok(());
    }
    let period_ns = (a.side.dt_s() * 1e9).round() as u64;
    match a.quantise {
        None => host::run("plant", &a.side, |f, ports| {
            Ok(Wiring {
                source: Fleet::new(&cfg, &f.starts, f.dt_s),
                ports,
                make_pacer: grid_pacer(period_ns),
                stop: Box::new(|| false),
            })
        })
        .map(|_| ()),
        Some(message) => host::run("plant", &a.side, |f, ports| {
            let fleet = Fleet::new(&cfg, &f.starts, f.dt_s);
            let proj = LocalProjection::new(Home::default()).map_err(|e| HostError::Input(e.to_string()))?;
            let limits = fleet.airframes.iter().map(|x| x.limits).collect();
            Ok(Wiring {
                source: Quantised::new(fleet, message, proj, limits),
                ports,
                make_pacer: grid_pacer(period_ns),
                stop: Box::new(|| false),
            })
        })
        .map(|_| ()),
    }
}

fn mavlink_sim(a: &SimArgs) -> Result<(), SimRunError> {
    shutdown::install().map_err(|e| SimRunError::Run(e.to_string()))?;
    let s = serve::run(a, &shutdown::requested)?;
    println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
    Ok(())
}
