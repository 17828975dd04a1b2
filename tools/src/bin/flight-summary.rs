//! `flight-summary --run DIR [--reach-tol-m 0.1]`: composes `DIR/summary.json` from what the processes
//! of a `tools/run.sh` run wrote, and prints the summary (see `tools::flight_summary`).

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
}

fn main() -> ExitCode {
    let a = Args::parse();
    let s = match tools::flight_summary::summarize(&a.run, a.reach_tol_m) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("flight-summary: error: {e}");
            return ExitCode::from(1);
        }
    };
    let path = a.run.join("summary.json");
    if let Err(e) = std::fs::write(&path, serde_json::to_string_pretty(&s).unwrap_or_default()) {
        eprintln!("flight-summary: error: {}: {e}", path.display());
        return ExitCode::from(1);
    }
    print!("{}", tools::flight_summary::text(&s));
    println!("summary:              {}", path.display());
    ExitCode::SUCCESS
}
