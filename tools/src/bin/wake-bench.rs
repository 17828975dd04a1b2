//! `wake-bench`: how should an autopilot wake? iceoryx2 event wake-up against an own timer, plant and
//! autopilot on the same or on two cores; the experiment is `tools::wake_bench` (its doc says what is
//! measured). One interval log per case, `wake-<mode>-<placement>.hlog`, in `--out-dir`.

use clap::Parser;
use iceoryx2::prelude::*;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::latency_report::rt_args::RtArgs;
use tools::wake_bench::{run_case, table_header, Bench, Mode, Placement};

#[derive(Parser, Debug)]
#[command(
    name = "wake-bench",
    about = "iceoryx2 event wake-up vs own timer, same vs cross core"
)]
struct Args {
    /// Seconds per case.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Modes to run (default: both).
    #[arg(long, value_enum)]
    mode: Vec<Mode>,
    /// Placements to run (default: both).
    #[arg(long, value_enum)]
    placement: Vec<Placement>,
    /// Core of the plant (and of the autopilot for `same`).
    #[arg(long, default_value_t = 1)]
    plant_core: usize,
    /// Core of the autopilot for `cross`.
    #[arg(long, default_value_t = 0)]
    autopilot_core: usize,
    /// Timer mode: autopilot deadline after the plant's (µs).
    #[arg(long, default_value_t = 100)]
    phase_us: u64,
    /// Busy compute time of the autopilot per state (µs).
    #[arg(long, default_value_t = 10)]
    compute_us: u64,
    /// Folder for the interval logs.
    #[arg(long, default_value = ".")]
    out_dir: PathBuf,
    #[command(flatten)]
    rt: RtArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let bench = Bench {
        duration_s: args.duration,
        plant_core: args.plant_core,
        autopilot_core: args.autopilot_core,
        phase_us: args.phase_us,
        compute_us: args.compute_us,
        out_dir: args.out_dir.clone(),
        rt: args.rt.clone(),
    };
    if let Err(e) = bench.validate() {
        eprintln!("wake-bench: {e}");
        return ExitCode::from(2);
    }
    set_log_level(LogLevel::Error);
    let modes = if args.mode.is_empty() {
        vec![Mode::Event, Mode::Timer]
    } else {
        args.mode.clone()
    };
    let placements = if args.placement.is_empty() {
        vec![Placement::Same, Placement::Cross]
    } else {
        args.placement.clone()
    };
    println!("{}", table_header());
    for &mode in &modes {
        for &placement in &placements {
            match run_case(&bench, mode, placement) {
                Ok(line) => println!("{line}"),
                Err(e) => {
                    eprintln!("wake-bench: {mode:?}/{placement:?}: {e}");
                    return ExitCode::from(2);
                }
            }
        }
    }
    ExitCode::SUCCESS
}
