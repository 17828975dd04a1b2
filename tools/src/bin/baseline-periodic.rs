//! `baseline-periodic`: the wake-up floor of this machine for the attitude loop.
//!
//! A plain periodic loop at the attitude loop's rate, priority and core (absolute deadlines on
//! CLOCK_MONOTONIC, the same `RtOptions`), recording wake-up lateness (and skipped deadlines) into
//! an interval log; then, when Debian's `cyclictest` is installed, cyclictest with the same
//! settings for the same duration (after our loop, never beside it, so they do not disturb each
//! other), converted to a second interval log. The run therefore takes twice `--duration` with
//! cyclictest.

use clap::Parser;
use ipc_types::clock::{monotonic_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId};
use ipc_types::rt;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::latency_report::cyclictest::{self, CyclictestError, CyclictestOptions};
use tools::latency_report::rt_args::RtArgs;
use tools::latency_report::run_dir::{BASELINE_PERIODIC, CYCLICTEST};
use tools::latency_report::summary::{us, Summary};

#[derive(Parser, Debug)]
#[command(
    name = "baseline-periodic",
    about = "Plain periodic loop (and cyclictest) as the wake-up baseline"
)]
struct Args {
    /// Seconds to run (each, for our loop and for cyclictest).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Interval log of our loop.
    #[arg(long, default_value = BASELINE_PERIODIC)]
    out: PathBuf,
    /// Interval log of cyclictest (default: cyclictest.hlog beside --out).
    #[arg(long)]
    cyclictest_out: Option<PathBuf>,
    /// Do not run cyclictest even if it is installed.
    #[arg(long)]
    no_cyclictest: bool,
    /// Core to pin the loop to (the attitude loop's core).
    #[arg(long)]
    core: Option<usize>,
    /// Period (µs), 1000 for the 1 kHz attitude loop.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    #[command(flatten)]
    rt: RtArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.duration > 0.0 && args.duration.is_finite()) || args.period_us == 0 {
        eprintln!(
            "baseline-periodic: --duration must be > 0 s and --period-us > 0 (got {} s, {} µs)",
            args.duration, args.period_us
        );
        return ExitCode::from(2);
    }
    let period_ns = args.period_us * 1000;
    let ticks = (args.duration * 1e9 / period_ns as f64).ceil() as u64;

    // The logger thread starts before the real-time set-up so it does not inherit SCHED_FIFO.
    let config = LoggerConfig {
        comment: "baseline-periodic: plain periodic loop".into(),
        ..Default::default()
    };
    let (logger, mut recorder) = match LatencyLogger::start(&args.out, config) {
        Ok(x) => x,
        Err(e) => {
            eprintln!("baseline-periodic: {e}");
            return ExitCode::from(2);
        }
    };
    let report = rt::apply(&args.rt.options(args.core));
    eprintln!("baseline-periodic: {report}");

    let mut timer = Periodic::new(period_ns, monotonic_ns() + period_ns).expect("period checked above");
    let mut done = 0u64;
    while done < ticks {
        let tick = timer.wait();
        recorder.record(MetricId::WakeLateness, tick.lateness_ns);
        if tick.missed > 0 {
            recorder.record_n(
                MetricId::DeadlineMiss,
                tick.lateness_ns,
                tick.missed.min(u32::MAX as u64) as u32,
            );
        }
        done += 1 + tick.missed;
    }
    let summary = match logger.stop() {
        Ok(s) => s,
        Err(e) => {
            eprintln!("baseline-periodic: {e}");
            return ExitCode::from(2);
        }
    };
    println!(
        "baseline-periodic: {} ticks, {} missed deadlines, {} records dropped -> {}",
        done - timer.missed_total(),
        timer.missed_total(),
        summary.dropped,
        summary.path.display()
    );

    if args.no_cyclictest {
        return ExitCode::SUCCESS;
    }
    let ct_out = args
        .cyclictest_out
        .clone()
        .unwrap_or_else(|| args.out.with_file_name(CYCLICTEST));
    let opts = CyclictestOptions {
        priority: report.fifo_priority,
        interval_us: args.period_us,
        loops: ticks,
        core: report.core.or(args.core),
        lock_memory: report.memory_locked,
        histogram_us: 10_000,
        // The same idle policy as our loop: cyclictest holds 0 itself unless told `--laptop`.
        cpu_dma_latency_zero: report.cpu_dma_latency.is_some(),
    };
    drop(report); // releases cpu_dma_latency; cyclictest requests it itself when asked to.
    match cyclictest::run(&opts) {
        Ok(r) => {
            let s = Summary::of(&r.hist);
            if let Err(e) = write_log(&ct_out, &opts, &r.hist) {
                eprintln!("baseline-periodic: {e}");
                return ExitCode::from(2);
            }
            println!(
                "cyclictest {}: p50 {:.0} µs, p99 {:.0} µs, max {} µs, {} overflows above {} µs -> {}",
                opts.args().join(" "),
                us(s.p50_ns),
                us(s.p99_ns),
                r.max_us,
                r.overflows,
                opts.histogram_us,
                ct_out.display()
            );
        }
        Err(CyclictestError::NotFound) => {
            println!(
                "baseline-periodic: {}; no cyclictest baseline",
                CyclictestError::NotFound
            )
        }
        Err(e) => {
            eprintln!("baseline-periodic: {e}");
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}

/// Writes cyclictest's histogram as an interval log tagged `wake_lateness`.
fn write_log(
    path: &std::path::Path,
    opts: &CyclictestOptions,
    hist: &hdrhistogram::Histogram<u64>,
) -> Result<(), ipc_types::latency::LatencyLogError> {
    let buckets: Vec<(u64, u64)> = hist
        .iter_recorded()
        .map(|v| (v.value_iterated_to(), v.count_at_value()))
        .collect();
    let config = LoggerConfig {
        comment: format!(
            "cyclictest {} (1 µs buckets, overflows at the limit)",
            opts.args().join(" ")
        ),
        capacity: buckets.len() * 2 + 1,
        ..Default::default()
    };
    let (logger, mut recorder) = LatencyLogger::start(path, config)?;
    for (value, mut count) in buckets {
        while count > 0 {
            let n = count.min(u32::MAX as u64);
            recorder.record_n(MetricId::WakeLateness, value, n as u32);
            count -= n;
        }
    }
    logger.stop().map(|_| ())
}
