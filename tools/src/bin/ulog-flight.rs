//! `ulog-flight --out DIR [--plan plan.json | --case a|b --airframes N]`: a lock-step flight (plant
//! emulator and autopilots in one process, as `sim`) logged straight to `DIR/ap<I>.ulg` through
//! record writers and ULog sinks, as the running stack's autopilots log; then `flight-report DIR`
//! draws it. SIGINT or SIGTERM ends the flight early with every log closed. Exit code: 0 flown,
//! 1 failed, 2 bad options or files.

use autopilot::AutopilotConfig;
use clap::Parser;
use nalgebra::Vector3;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;
use tools::lockstep::{cases, load_plan, References};
use tools::ulog_flight::{fly_until, LoggedFlight};

#[derive(Parser, Debug)]
#[command(name = "ulog-flight", about = "Lock-step flight logged to ULog files ap<I>.ulg")]
struct Args {
    /// Run folder to write (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Fly a planner's plan (JSON), from its start points.
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Without --plan: case a (nominal) or b (30 % bias, section IV disturbance) on the case quintic.
    #[arg(long, default_value = "b")]
    case: String,
    /// Without --plan: airframes flying the case quintic side by side, 10 m apart.
    #[arg(long, default_value_t = 1)]
    airframes: usize,
    /// Flight time (s); default 40, or the plan's end + 10.
    #[arg(long)]
    duration: Option<f64>,
    /// Autopilot configuration (TOML, `AutopilotConfig`; default: the extended law).
    #[arg(long)]
    autopilot_config: Option<PathBuf>,
    /// `ver_sw` of the logs (default: `git rev-parse --short HEAD`).
    #[arg(long)]
    ver_sw: Option<String>,
}

fn git_rev() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

fn main() -> ExitCode {
    let a = Args::parse();
    let bad = |m: String| {
        eprintln!("ulog-flight: {m}");
        ExitCode::from(2)
    };
    let (autopilot, gains_preset) = match &a.autopilot_config {
        Some(p) => match AutopilotConfig::load(p) {
            Ok(c) => (c, p.display().to_string()),
            Err(e) => return bad(e.to_string()),
        },
        None => (AutopilotConfig::default(), "extended".to_string()),
    };
    let (plant, references, offsets, end_s, scenario) = match &a.plan {
        Some(p) => match load_plan(p) {
            Ok(plan) => {
                let refs = References::Plan(plan);
                let n = refs.len();
                let end = refs.end_time_s() + 10.0;
                (
                    cases::plant_b(),
                    refs,
                    vec![Vector3::zeros(); n],
                    end,
                    p.display().to_string(),
                )
            }
            Err(e) => return bad(e.to_string()),
        },
        None => {
            let plant = match a.case.as_str() {
                "a" => cases::plant_a(),
                "b" => cases::plant_b(),
                other => return bad(format!("--case {other}: expected a or b")),
            };
            if a.airframes == 0 {
                return bad("--airframes must be >= 1".into());
            }
            let spec = cases::spec(plant.clone(), autopilot.clone(), a.airframes, 40.0);
            (
                plant,
                spec.references,
                spec.initial_offsets_m,
                40.0,
                format!("case-{}-quintic", a.case),
            )
        }
    };
    let duration_s = a.duration.unwrap_or(end_s);
    if let Err(e) = std::fs::create_dir_all(&a.out) {
        return bad(format!("{}: {e}", a.out.display()));
    }
    let steps = (duration_s * autopilot.rates.inner_hz as f64) as usize + 16;
    let spec = LoggedFlight {
        plant,
        autopilot,
        references,
        initial_offsets_m: offsets,
        duration_s,
        sys_name: "heli-formation".into(),
        ver_sw: a.ver_sw.clone().unwrap_or_else(git_rev),
        scenario,
        gains_preset,
        // Lock-step runs faster than any writer: a ring for the whole flight drops nothing.
        ring_capacity: steps,
        poll: Duration::from_millis(5),
    };
    // SIGINT / SIGTERM end the flight early with every log closed (as the autopilots do).
    if let Err(e) = ipc_types::shutdown::install() {
        eprintln!("ulog-flight: {e}");
        return ExitCode::from(1);
    }
    match fly_until(&spec, &a.out, |s| s, ipc_types::shutdown::requested) {
        Ok(flown) => {
            for f in &flown {
                println!(
                    "{}: {} records, max ‖e_P‖ {:.3e} m (outer-rate samples), {} dropped",
                    f.path.display(),
                    f.records,
                    f.max_err_outer_m,
                    f.writer.dropped
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("ulog-flight: {e}");
            ExitCode::from(1)
        }
    }
}
