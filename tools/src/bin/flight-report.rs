//! `flight-report RUN_DIR`: the paper's figures (PNG) and the accuracy and latency tables
//! (`report.md`) of a run from its ULog files (`ap<I>.ulg`), into `RUN_DIR/report/`. Prints the
//! path of `report.md`. Exit code: 0 made, 1 failed while writing, 2 bad input (a missing,
//! truncated or foreign log, named with what is wrong).

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::flight_report::{make, Options};

#[derive(Parser, Debug)]
#[command(
    name = "flight-report",
    about = "Figures and accuracy tables of a flight from its ULog files"
)]
struct Args {
    /// Run folder holding ap<I>.ulg (and latency.json, if the run was timed).
    run_dir: PathBuf,
    /// Number of airframes the run must have logs for (default: those found, without gaps).
    #[arg(long)]
    airframes: Option<usize>,
    /// Start of "after the transient" (s).
    #[arg(long, default_value_t = 10.0)]
    transient_s: f64,
    /// Settling threshold on each position error component (m).
    #[arg(long, default_value_t = 0.01)]
    settle_m: f64,
    /// Report logs that end without the writer's close message (crashed or cut runs).
    #[arg(long)]
    allow_incomplete: bool,
}

fn main() -> ExitCode {
    let a = Args::parse();
    if !(a.transient_s.is_finite() && a.transient_s >= 0.0 && a.settle_m.is_finite() && a.settle_m > 0.0) {
        eprintln!("flight-report: --transient-s must be >= 0 and --settle-m > 0");
        return ExitCode::from(2);
    }
    let opts = Options {
        transient_s: a.transient_s,
        settle_m: a.settle_m,
        allow_incomplete: a.allow_incomplete,
        airframes: a.airframes,
    };
    match make(&a.run_dir, &opts) {
        Ok(m) => {
            println!("{}", m.markdown.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("flight-report: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
