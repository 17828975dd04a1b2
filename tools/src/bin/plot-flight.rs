//! `plot-flight DIR`: one PNG of a flight from its per-airframe CSV logs `ap<I>.csv` (the
//! flight-record schema of a `sim --log DIR` or `tools/run.sh` run folder): ground track, altitude,
//! position error, minimum separation, and one airframe's attitude and commands.

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::flight_plot;

#[derive(Parser, Debug)]
#[command(name = "plot-flight", about = "Plot a flight from its per-airframe CSV logs")]
struct Args {
    /// Run folder with ap<I>.csv logs.
    dir: PathBuf,
    /// Airframe whose attitude and commands are drawn.
    #[arg(long, default_value_t = 0)]
    airframe: usize,
    /// Output PNG (default DIR/flight.png).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let out = a.out.clone().unwrap_or_else(|| a.dir.join("flight.png"));
    match flight_plot::read_dir(&a.dir).and_then(|logs| flight_plot::draw(&logs, a.airframe, &out)) {
        Ok(()) => {
            println!("{}", out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plot-flight: {e}");
            ExitCode::from(2)
        }
    }
}
