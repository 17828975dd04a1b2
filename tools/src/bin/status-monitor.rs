//! `status-monitor --prefix P --airframes N [--out DIR]`: subscribes to `heli/<P>/status`, prints each
//! change of the stack's health as it happens (a sender joining, changing mode, going silent, the
//! plant reporting a dead autopilot) and, on SIGINT/SIGTERM, writes `DIR/health.json`
//! ([`tools::health::HealthTracker::report`]). With `--progress PATH` it also shows the run's progress
//! line there ([`tools::progress::Progress`]). Not a real-time process: it polls every 20 ms.

use clap::Parser;
use ipc_types::clock::monotonic_ns;
use ipc_types::services::{self, StackServices};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tools::health::HealthTracker;
use tools::progress::Progress;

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
    /// Write the run's progress line here (`tools::progress`): rewritten in place every 200 ms when it
    /// is a terminal, a plain line every 5 s otherwise (run.sh passes its own standard error).
    #[arg(long)]
    progress: Option<PathBuf>,
    /// The plan's final time, for the progress line (s).
    #[arg(long, default_value_t = 0.0)]
    tf_s: f64,
}

/// Where the progress line goes, and how.
struct ProgressOut {
    file: std::fs::File,
    tty: bool,
    every_ns: u64,
    last_ns: u64,
    shown: bool,
}

impl ProgressOut {
    fn open(path: &std::path::Path) -> Result<Self, String> {
        use std::io::IsTerminal;
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| format!("--progress {}: {e}", path.display()))?;
        let tty = file.is_terminal();
        let every_ns = if tty { 200_000_000 } else { 5_000_000_000 };
        Ok(Self {
            file,
            tty,
            every_ns,
            last_ns: 0,
            shown: false,
        })
    }

    fn show(&mut self, line: &str, now_ns: u64) {
        use std::io::Write;
        if now_ns.saturating_sub(self.last_ns) < self.every_ns {
            return;
        }
        self.last_ns = now_ns;
        self.shown = true;
        let _ = if self.tty {
            write!(self.file, "\r\x1b[K{line}")
        } else {
            writeln!(self.file, "run.sh: {line}")
        };
        let _ = self.file.flush();
    }

    fn end(&mut self) {
        use std::io::Write;
        if self.tty && self.shown {
            let _ = writeln!(self.file);
        }
    }
}

fn run(a: Args) -> Result<(), String> {
    ipc_types::shutdown::install().map_err(|e| e.to_string())?;
    let svc = StackServices::new(&a.prefix, a.airframes).map_err(|e| e.to_string())?;
    let progress_out = a.progress.as_deref().map(ProgressOut::open).transpose()?;
    let node = services::create_node(&format!("{}.monitor", a.prefix)).map_err(|e| e.to_string())?;
    let status = svc.status(&node).map_err(|e| e.to_string())?;
    let sub = status.subscriber_builder().create().map_err(|e| format!("{e:?}"))?;
    let mut t = HealthTracker::new(a.silence_ms * 1_000_000);
    let mut progress = Progress::new(a.airframes, a.tf_s);
    let mut out = progress_out;
    println!("status-monitor: following {}", svc.name("status"));
    while !ipc_types::shutdown::requested() {
        while let Some(s) = sub.receive().map_err(|e| format!("{e:?}"))? {
            progress.observe(s.payload());
            for e in t.observe(s.payload(), monotonic_ns()) {
                println!("{e}");
            }
        }
        if let Some(o) = out.as_mut() {
            o.show(&progress.line(), monotonic_ns());
        }
        for e in t.check(monotonic_ns()) {
            println!("{e}");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    if let Some(o) = out.as_mut() {
        o.end();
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
    let a = Args::parse();
    // Bad input (exit 2) is found before anything starts: the airframe count and prefix.
    if let Err(e) = StackServices::new(&a.prefix, a.airframes) {
        eprintln!("status-monitor: error: {e}");
        return ExitCode::from(2);
    }
    match run(a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("status-monitor: error: {e}");
            ExitCode::from(1)
        }
    }
}
