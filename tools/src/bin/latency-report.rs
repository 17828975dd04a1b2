//! `latency-report RUN_DIR`: the latency table, plot and verdict of a run.
//!
//! Reads every `*.hlog` interval log of the run folder (see `tools::latency_report::run_dir` for
//! the names), prints count / p50 / p90 / p99 / p99.9 / max in µs per metric and process, judges the
//! attitude loop against the same-run baselines, and writes `latency.json` and `latency.png` into
//! the run folder. Exit code: 0 when the report was made (whatever the verdict), 2 on bad input.

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::latency_report::run_dir::{RunData, Source, REPORT_JSON, REPORT_PNG};
use tools::latency_report::{plot, report, verdict};

#[derive(Parser, Debug)]
#[command(
    name = "latency-report",
    about = "Latency table, percentile plot and verdict of a flight-stack run"
)]
struct Args {
    /// Run folder holding autopilot-<I>.hlog, plant.hlog and the baseline logs.
    run_dir: PathBuf,
    /// Print the report as JSON (the content of latency.json) instead of the table.
    #[arg(long)]
    json: bool,
    /// Attitude-loop period (µs).
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// Largest acceptable fraction of missed attitude deadlines.
    #[arg(long, default_value_t = verdict::MISS_FRACTION_MAX)]
    max_miss_fraction: f64,
    /// Extra baseline logs kept outside the run folder (baseline-periodic.hlog, cyclictest.hlog,
    /// baseline-udp.hlog by name).
    #[arg(long)]
    baseline: Vec<PathBuf>,
    /// Do not draw latency.png.
    #[arg(long)]
    no_plot: bool,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.period_us == 0 {
        eprintln!("latency-report: --period-us must be > 0");
        return ExitCode::from(2);
    }
    let mut data = match RunData::load(&args.run_dir) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("latency-report: {e}");
            return ExitCode::from(2);
        }
    };
    for path in &args.baseline {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let source = match Source::from_file_name(&name) {
            Some(s) if s.is_baseline() => s,
            _ => {
                eprintln!(
                    "latency-report: {}: --baseline must be named baseline-periodic.hlog, cyclictest.hlog or baseline-udp.hlog",
                    path.display()
                );
                return ExitCode::from(2);
            }
        };
        if let Err(e) = data.add_file(source, path) {
            eprintln!("latency-report: {e}");
            return ExitCode::from(2);
        }
    }
    let r = report::build(&data, args.period_us * 1000, args.max_miss_fraction);
    let json = serde_json::to_string_pretty(&r).expect("the report always serialises");
    let json_path = args.run_dir.join(REPORT_JSON);
    if let Err(e) = std::fs::write(&json_path, &json) {
        eprintln!("latency-report: {}: {e}", json_path.display());
        return ExitCode::from(2);
    }
    let png_path = args.run_dir.join(REPORT_PNG);
    let plotted = if args.no_plot {
        None
    } else {
        match plot::draw(&data, &png_path) {
            Ok(()) => Some(png_path),
            Err(e) => {
                eprintln!("latency-report: {e}");
                None
            }
        }
    };
    if args.json {
        println!("{json}");
    } else {
        print!("{}", report::render_text(&r));
        println!(
            "wrote {}{}",
            json_path.display(),
            plotted.map(|p| format!(", {}", p.display())).unwrap_or_default()
        );
    }
    ExitCode::SUCCESS
}
