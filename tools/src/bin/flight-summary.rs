//! `flight-summary --run DIR [--reach-tol-m 0.1] [--interrupted]`: composes `DIR/summary.json`
//! (`ipc_types::summary::RunSummary`) from what the processes of a `tools/run.sh` run wrote, and prints
//! the summary (see `tools::flight_summary`). Exit status: 0 written, 1 a file could not be read or
//! written (named), 2 bad usage.

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "flight-summary", about = "Run summary of tools/run.sh (summary.json)")]
struct Args {
    /// The run's output folder.
    #[arg(long)]
    run: PathBuf,
    /// Final position error under which an airframe counts as arrived (m).
    #[arg(long, default_value_t = 0.1)]
    reach_tol_m: f64,
    /// The run was stopped by SIGINT/SIGTERM (run.sh says so): mark the summary.
    #[arg(long)]
    interrupted: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    if !a.run.is_dir() {
        eprintln!("flight-summary: error: --run {}: no such folder", a.run.display());
        return ExitCode::from(2);
    }
    let s = match tools::flight_summary::summarize(&a.run, a.reach_tol_m, a.interrupted) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("flight-summary: error: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = ipc_types::summary::write(&a.run.join("summary.json"), &s) {
        eprintln!("flight-summary: error: {e}");
        return ExitCode::from(1);
    }
    print!("{}", tools::flight_summary::text(&s));
    ExitCode::SUCCESS
}
