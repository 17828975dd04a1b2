//! `bench-ulog [--records N] [--out FILE]`: the cost of the ULog sink on the writer thread: N
//! records of a real flight (case B, one airframe, lock-step) encoded and written by
//! `ULogSink::record` (flushed every 10 records, as a writer polling every 10 ms at 1 kHz), timed,
//! with the file size per minute of flight. For instruction counts run it under
//! `valgrind --tool=callgrind` with two N and take the difference.

use autopilot::record::control_step;
use autopilot::{Autopilot, AutopilotConfig};
use clap::Parser;
use ipc_types::record::FlightRecord;
use ipc_types::ulog::{params_of, ULogMeta, ULogSink};
use ipc_types::writer::RecordSink;
use ipc_types::Reference;
use plant::Fleet;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use tools::lockstep::cases;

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
    let plant = cases::plant_b();
    let q = cases::quintic();
    let mut fleet = Fleet::new(&plant, &[q.p0_ned + cases::offset()], cfg.rates.inner_dt_s());
    let mut ap = Autopilot::new(&cfg, plant.params);
    // The records first, so that only the sink is timed.
    let mut recs: Vec<FlightRecord> = Vec::with_capacity(a.records);
    for _ in 0..a.records {
        let (t, x, applied) = (fleet.t_s, fleet.airframes[0].state, fleet.airframes[0].applied);
        let r = q.sample(t);
        let u = ap.step(&x, &r, &[]);
        recs.push(control_step(0, fleet.step_index, t, &x, &r, &ap, &applied));
        fleet.step(&[u]);
    }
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
