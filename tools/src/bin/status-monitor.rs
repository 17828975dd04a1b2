//! `status-monitor --prefix P --airframes N [--out DIR]`: subscribes to `heli/<P>/status`, prints each
//! change of the stack's health as it happens (a sender joining, changing mode, going silent, the
//! plant reporting a dead autopilot) and, on SIGINT/SIGTERM, writes `DIR/health.json`
//! ([`tools::health::HealthTracker::report`]). Not a real-time process: it polls every 20 ms.

use clap::Parser;
use ipc_types::clock::monotonic_ns;
use ipc_types::services::{self, StackServices};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tools::health::HealthTracker;

#[derive(Parser)]
#[command(
    name = "status-monitor",
    about = "Follow the stack's heartbeats and report its health"
)]
struct Args {
    /// Run prefix of the service names.
    #[arg(long, env = "HELI_PREFIX", default_value = "main")]
    prefix: String,
    /// Number of airframes of the run (sizes the services as the other processes do).
    #[arg(long)]
    airframes: usize,
    /// A sender without a heartbeat for this long (ms) is reported silent (heartbeats come at 10 Hz).
    #[arg(long, default_value_t = 500)]
    silence_ms: u64,
    /// Folder for `health.json`.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn run(a: Args) -> Result<(), String> {
    ipc_types::shutdown::install().map_err(|e| e.to_string())?;
    let svc = StackServices::new(&a.prefix, a.airframes).map_err(|e| e.to_string())?;
    let node = services::create_node(&format!("{}.monitor", a.prefix)).map_err(|e| e.to_string())?;
    let status = svc.status(&node).map_err(|e| e.to_string())?;
    let sub = status.subscriber_builder().create().map_err(|e| format!("{e:?}"))?;
    let mut t = HealthTracker::new(a.silence_ms * 1_000_000);
    println!("status-monitor: following {}", svc.name("status"));
    while !ipc_types::shutdown::requested() {
        while let Some(s) = sub.receive().map_err(|e| format!("{e:?}"))? {
            for e in t.observe(s.payload(), monotonic_ns()) {
                println!("{e}");
            }
        }
        for e in t.check(monotonic_ns()) {
            println!("{e}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let report = t.report(monotonic_ns());
    if let Some(d) = &a.out {
        let p = d.join("health.json");
        std::fs::write(&p, serde_json::to_string_pretty(&report).unwrap_or_default())
            .map_err(|e| format!("{}: {e}", p.display()))?;
        println!("status-monitor: wrote {}", p.display());
    }
    drop(sub);
    drop(status);
    drop(node);
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("status-monitor: error: {e}");
            ExitCode::from(1)
        }
    }
}
