//! `control-report`: the control-core figures (cases A and B, the disturbance envelope, Table 2 vs
//! tuned gains, the printed equations, loop rates) from deterministic lock-step runs, as Markdown.
//!
//! ```sh
//! cargo run --release -p tools --bin control-report [-- --out report.md]
//! ```

use autopilot::{AutopilotConfig, Gains, Law, Rates};
use clap::Parser;
use plant::{ActuatorLimits, Disturbance, PlantConfig};
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use tools::lockstep::{cases, run, SimReport};

#[derive(Parser, Debug)]
#[command(
    name = "control-report",
    about = "Control-core figures from lock-step runs, as Markdown"
)]
struct Args {
    /// Also write the report to this file.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn fly(plant: PlantConfig, law: Law, gains: Gains, rates: Rates) -> SimReport {
    // The autopilot clips its commands to the same limits as the plant.
    let ap = AutopilotConfig {
        gains,
        rates,
        limits: plant.limits,
        ..AutopilotConfig::for_law(law)
    };
    run(&cases::spec(plant, ap, 1, 40.0)).expect("preset specs are valid")
}

/// The figures a row shows: the t ≥ 10 s window, or the whole run if it diverged (or ended) before.
fn judged(r: &SimReport) -> (f64, f64, [f64; 3], [f64; 4], [f64; 4]) {
    match (r.diverged_at_s, r.after_transient) {
        (None, Some(w)) => (
            w.tracking.max_pos_err_m,
            w.tracking.rms_pos_err_m,
            w.tracking.max_att_err_rad,
            w.cmd_reversals_per_s,
            w.cmd_reversals_1pct_per_s,
        ),
        _ => (
            r.max_pos_err_m,
            r.rms_pos_err_m,
            r.max_att_err_rad,
            r.cmd_reversals_per_s,
            r.cmd_reversals_1pct_per_s,
        ),
    }
}

fn row(s: &mut String, name: &str, r: &SimReport) {
    // A run that diverged has no meaningful t ≥ 10 s window: show its whole run, and when it ended.
    let (e, rms, att, rev, rev_h) = judged(r);
    let status = match r.diverged_at_s {
        Some(t) => format!("at {t:.2} s"),
        None => "no".to_string(),
    };
    let _ = writeln!(
        s,
        "| {name} | {e:.2e} | {} | {:.2e} | {:.2} | {:.4} / {:.4} / {:.4} | {:.1} | {:.3} / {:.3} / {:.3} / {:.3} | {:.0} / {:.0} / {:.0} / {:.0} | {:.0} / {:.0} / {:.0} / {:.0} | {status} |",
        if r.diverged { "—".to_string() } else { format!("{rms:.2e}") },
        r.max_pos_err_m,
        r.settle_time_s,
        att[0],
        att[1],
        att[2],
        r.max_tilt_deg,
        r.peak_cmd[0],
        r.peak_cmd[1],
        r.peak_cmd[2],
        r.peak_cmd[3],
        rev[0],
        rev[1],
        rev[2],
        rev[3],
        rev_h[0],
        rev_h[1],
        rev_h[2],
        rev_h[3],
    );
}

const HEAD: &str = "| run | max_pos_err_m | rms_pos_err_m | whole run max_pos_err_m | settle_time_s | max_att_err_rad φ / θ / ψ | max_tilt_deg | peak_cmd col / lon / lat / ped (rad) | cmd_reversals_per_s col / lon / lat / ped | reversals > 1 % of limit, per s | diverged |\n|---|---|---|---|---|---|---|---|---|---|---|---|";

fn main() -> ExitCode {
    let args = Args::parse();
    let rates = Rates::default();
    let (a, b) = (cases::plant_a(), cases::plant_b());
    let mut s = String::new();
    let lim = ActuatorLimits::default().as_array();
    let _ = writeln!(
        s,
        "# Control-core figures\n\nLock-step, 1000 Hz inner / 250 Hz outer unless stated, quintic (0,0,0) → (240,240,−20) m in 35 s, \
         offset (1,−1,0.5) m, 40 s; errors, attitude and reversals for t ≥ 10 s (the whole run's largest error beside them, the 1.5 m initial offset included). Actuator limits col/lon/lat/ped = {:?} rad; peaks are demands before saturation.\n",
        lim
    );
    let _ = writeln!(
        s,
        "## Case A (nominal plant, no disturbance) and case B (30 % bias, disturbance scale 0.05)\n\n{HEAD}"
    );
    row(
        &mut s,
        "A extended (default)",
        &fly(a.clone(), Law::Extended, Gains::extended(), rates),
    );
    row(
        &mut s,
        "A paper / tuned",
        &fly(a.clone(), Law::Paper, Gains::tuned(), rates),
    );
    row(
        &mut s,
        "B extended (default)",
        &fly(b.clone(), Law::Extended, Gains::extended(), rates),
    );
    row(
        &mut s,
        "B paper / tuned",
        &fly(b.clone(), Law::Paper, Gains::tuned(), rates),
    );

    let _ = writeln!(s, "\n## Envelope: 30 % bias, extended law, disturbance scale swept\n");
    let _ = writeln!(
        s,
        "| scale | max_pos_err_m | max_tilt_deg | inside ±25° | diverged |\n|---|---|---|---|---|"
    );
    let mut largest_inside = None;
    for scale in [0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.5, 1.0] {
        let p = PlantConfig {
            disturbance: Disturbance::paper(scale),
            ..b.clone()
        };
        let r = fly(p, Law::Extended, Gains::extended(), rates);
        let inside = !r.diverged && r.max_tilt_deg <= 25.0;
        if inside {
            largest_inside = Some(scale);
        }
        let _ = writeln!(
            s,
            "| {scale} | {:.2e} | {:.1} | {} | {} |",
            judged(&r).0,
            r.max_tilt_deg,
            inside,
            r.diverged
        );
    }
    let _ = writeln!(
        s,
        "\nLargest scale that stays inside ±25°: {}\n",
        largest_inside.map_or("none".to_string(), |v| v.to_string())
    );

    let _ = writeln!(s, "## Table 2 vs tuned gains, case A, paper's law\n\n{HEAD}");
    row(&mut s, "Table 2", &fly(a.clone(), Law::Paper, Gains::paper(), rates));
    row(&mut s, "tuned", &fly(a.clone(), Law::Paper, Gains::tuned(), rates));
    let wide = PlantConfig {
        limits: ActuatorLimits {
            col_rad: 10.0,
            lon_rad: 10.0,
            lat_rad: 10.0,
            ped_rad: 10.0,
        },
        ..a.clone()
    };
    row(
        &mut s,
        "Table 2, no actuator limits",
        &fly(wide.clone(), Law::Paper, Gains::paper(), rates),
    );
    row(
        &mut s,
        "tuned, no actuator limits",
        &fly(wide, Law::Paper, Gains::tuned(), rates),
    );

    let _ = writeln!(s, "\n## Printed eq. 23/24/26 (E6), case A\n\n{HEAD}");
    row(
        &mut s,
        "printed / tuned",
        &fly(a.clone(), Law::Printed, Gains::tuned(), rates),
    );

    let _ = writeln!(s, "\n## Loop rates (E14), case B, extended law\n\n{HEAD}");
    for (i, o) in [(500, 100), (1000, 250), (2000, 500)] {
        let r = Rates {
            inner_hz: i,
            outer_hz: o,
        };
        row(
            &mut s,
            &format!("{i} / {o} Hz"),
            &fly(b.clone(), Law::Extended, Gains::extended(), r),
        );
    }
    print!("{s}");
    if let Some(p) = &args.out {
        if let Err(e) = std::fs::write(p, &s) {
            eprintln!("control-report: cannot write {}: {e}", p.display());
            return ExitCode::from(2);
        }
    }
    ExitCode::SUCCESS
}
