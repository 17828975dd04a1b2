//! `mavlink-bridge`: the plant side of the autopilot interface over PX4's simulator MAVLink interface,
//! in place of the `plant` process (same services, files and summary), against any simulator made for
//! PX4 SITL: the emulator's own MAVLink mode (`plant mavlink-sim`), or another.
//!
//! ```text
//! mavlink-bridge --prefix P --airframes N [--mode lockstep|realtime] [--rate-hz 1000] [--duration S]
//!       [--hover S] [--reach-tol-m 0.1] [--out DIR] [--notify] [--plan-timeout S]
//!       [--sim-host 127.0.0.1] [--sim-port-base 4560] [--odometry] [--signing-key FILE]
//!       [--config plant.toml] [--home LAT,LON,ALT] [--system-id-base 1] [--sim-system-id ID]
//!       [--link-timeout-ms 300] [--connect-timeout S] [--sim-gone-s S]
//!       [--core C] [--fifo-priority P] [--no-mlock] [--cpu-dma-latency-zero]
//! ```
//!
//! `--rate-hz` is the simulator's step rate, and the autopilots' `rates.inner_hz` must be the same
//! (one state sample per simulator step). With `--out DIR`: the plant's files (`plant.csv`,
//! `plant-events.csv`, `plant.hlog`, `plant-summary.json`) and `bridge-summary.json` (each link's
//! counters). The policies are `tools::mavlink::bridge`'s. Exit status: `ipc_types::process` (0 done,
//! 1 failure: the simulator never came or went away; 2 bad input, also a simulator stepping at
//! another rate than `--rate-hz`).

use clap::Parser;
use ipc_types::process;
use plant::host::SideArgs;
use std::process::ExitCode;
use tools::mavlink::bridge::{self, BridgeArgs};

#[derive(Parser, Debug)]
#[command(
    name = "mavlink-bridge",
    about = "The plant's services over PX4's simulator MAVLink interface (the flight controller's side)"
)]
struct Cli {
    #[command(flatten)]
    side: SideArgs,
    #[command(flatten)]
    bridge: BridgeArgs,
}

fn main() -> ExitCode {
    let c = Cli::parse();
    match bridge::run(&c.side, &c.bridge) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => process::fail("mavlink-bridge", &e),
    }
}
