//! `bench-ulog [--records N] [--out FILE]`: the cost of the ULog sink on the writer thread: N
//! records of a real flight (case B, one airframe, lock-step) encoded and written by
//! `ULogSink::record` (flushed every 10 records, as a writer polling every 10 ms at 1 kHz), timed,
//! with the file size per minute of flight. For instruction counts run it under
//! `valgrind --tool=callgrind` with two N and take the difference.

use autopilot::AutopilotConfig;
use clap::Parser;
use ipc_types::record::FlightRecord;
use ipc_types::ulog::{params_of, ULogMeta, ULogSink};
use ipc_types::writer::RecordSink;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use tools::lockstep::logs::RecordFn;
use tools::lockstep::{cases, run_with};

#[derive(Parser, Debug)]
#[command(name = "bench-ulog", about = "Cost per record of the ULog sink")]
struct Args {
    /// Records to write (one per inner step).
    #[arg(long, default_value_t = 60_000)]
    records: usize,
    /// ULog file to write (default: a file in the temporary folder, removed after).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn main() -> ExitCode {
    let a = Args::parse();
    let cfg = AutopilotConfig::default();
    if a.records == 0 {
        eprintln!("bench-ulog: --records must be at least 1");
        return ExitCode::from(2);
    }
    // The records first (sim's flight, kept in memory), so that only the sink is timed.
    let duration_s = a.records as f64 / cfg.rates.inner_hz as f64;
    let spec = cases::spec(cases::plant_b(), cfg.clone(), 1, duration_s);
    let mut recs: Vec<FlightRecord> = Vec::with_capacity(a.records);
    let mut sinks: Vec<Vec<Box<dyn RecordSink + '_>>> =
        vec![vec![Box::new(RecordFn(|r: &FlightRecord| recs.push(*r)))]];
    if let Err(e) = run_with(&spec, &mut sinks, &|| false) {
        eprintln!("bench-ulog: {e}");
        return ExitCode::from(1);
    }
    drop(sinks);
    let path = a
        .out
        .clone()
        .unwrap_or_else(|| std::env::temp_dir().join(format!("bench-ulog-{}.ulg", std::process::id())));
    let meta = ULogMeta {
        sys_name: "heli-formation".into(),
        ver_sw: "bench".into(),
        airframe: 0,
        scenario: "case-b-quintic".into(),
        gains_preset: "extended".into(),
        params: params_of(&cfg).expect("the configuration flattens"),
    };
    let mut sink = match ULogSink::create(&path, &meta) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("bench-ulog: {e}");
            return ExitCode::from(2);
        }
    };
    let t0 = Instant::now();
    for (k, r) in recs.iter().enumerate() {
        if let Err(e) = sink.record(r) {
            eprintln!("bench-ulog: {}: {e}", path.display());
            return ExitCode::from(1);
        }
        if k % 10 == 9 {
            if let Err(e) = sink.flush() {
                eprintln!("bench-ulog: {}: {e}", path.display());
                return ExitCode::from(1);
            }
        }
    }
    if let Err(e) = sink.close() {
        eprintln!("bench-ulog: {}: {e}", path.display());
        return ExitCode::from(1);
    }
    let dt = t0.elapsed();
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let per_s = bytes as f64 / (a.records as f64 / cfg.rates.inner_hz as f64);
    println!(
        "{} records: {:.0} ns per record (wall clock), {} bytes ({:.1} bytes per record), {:.1} MB per minute of flight per airframe",
        a.records,
        dt.as_nanos() as f64 / a.records as f64,
        bytes,
        bytes as f64 / a.records as f64,
        per_s * 60.0 / 1e6
    );
    if a.out.is_none() {
        let _ = std::fs::remove_file(&path);
    }
    ExitCode::SUCCESS
}
