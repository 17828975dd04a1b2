//! `bench-steps`: time of one inner (attitude) and one outer (position) step of the autopilot, in ns,
//! on recorded states of a case B flight. A benchmark, not a test: figures depend on the machine.
//!
//! ```sh
//! cargo run --release -p tools --bin bench-steps [-- --iterations 200000]
//! ```

use autopilot::{Autopilot, AutopilotConfig, Law};
use clap::Parser;
use hdrhistogram::Histogram;
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::{Fleet, HeliParams, State};
use std::hint::black_box;
use std::time::Instant;
use tools::lockstep::cases;

#[derive(Parser, Debug)]
#[command(name = "bench-steps", about = "ns per inner and outer autopilot step")]
struct Args {
    /// Steps to time per loop and law.
    #[arg(long, default_value_t = 200_000)]
    iterations: u32,
}

fn main() {
    let args = Args::parse();
    // Realistic inputs: states and references recorded from a case B flight.
    let q = cases::quintic();
    let mut fleet = Fleet::new(&cases::plant_b(), &[cases::offset()], 1e-3);
    let mut ap = Autopilot::new(&AutopilotConfig::default(), HeliParams::table1());
    let mut rec: Vec<(State, ipc_types::RefPoint)> = Vec::with_capacity(40_000);
    for k in 0..40_000 {
        let r = q.sample(k as f64 * 1e-3);
        let x = fleet.airframes[0].state;
        let u = ap.step(&x, &r, &[]);
        rec.push((x, r));
        fleet.step(&[u]);
    }
    let neighbors = [Vector3::new(30.0, 0.0, 0.0); 9];
    println!("| law | loop | p50 ns | p99 ns | p99.9 ns | max ns | mean ns |\n|---|---|---|---|---|---|---|");
    for law in [Law::Extended, Law::Paper] {
        let cfg = AutopilotConfig::for_law(law);
        let mut ap = Autopilot::new(&cfg, HeliParams::table1());
        let mut h_in = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).unwrap();
        let mut h_out = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).unwrap();
        for k in 0..args.iterations as usize {
            let (x, r) = &rec[k % rec.len()];
            if ap.outer_due() {
                let t0 = Instant::now();
                black_box(ap.step_outer(black_box(x), black_box(r), black_box(&neighbors)));
                h_out.saturating_record(t0.elapsed().as_nanos() as u64);
            }
            let t0 = Instant::now();
            black_box(ap.step_inner(black_box(x), black_box(r)));
            h_in.saturating_record(t0.elapsed().as_nanos() as u64);
        }
        for (name, h) in [("inner", &h_in), ("outer (9 neighbours)", &h_out)] {
            println!(
                "| {law:?} | {name} | {} | {} | {} | {} | {:.0} |",
                h.value_at_quantile(0.5),
                h.value_at_quantile(0.99),
                h.value_at_quantile(0.999),
                h.max(),
                h.mean()
            );
        }
    }
}
