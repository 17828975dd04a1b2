//! `report.md`: the logs, the accuracy tables, the commands, the latency table and the figures.

use super::flight::Flight;
use super::latency::Latency;
use super::metrics::{Accuracy, Settling};
use super::plots::FILES;
use std::fmt::Write;

/// What the report shows besides the flights.
pub struct Context<'a> {
    pub run_dir: &'a str,
    pub transient_s: f64,
    pub settle_m: f64,
    pub latency: Option<&'a Latency>,
}

fn e(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "-".into()
    }
}

fn worst(acc: &[Accuracy], f: impl Fn(&Accuracy) -> f64) -> f64 {
    acc.iter().map(f).filter(|v| v.is_finite()).fold(f64::NAN, f64::max)
}

/// The report as Markdown.
pub fn render(ctx: &Context, flights: &[Flight], acc: &[Accuracy]) -> String {
    let mut s = String::new();
    let f0 = &flights[0];
    let t = flights.iter().map(|f| f.duration_s()).fold(0.0, f64::max);
    let _ = writeln!(s, "# Flight report: {}\n", ctx.run_dir);
    let _ = writeln!(
        s,
        "Scenario `{}`, software `{}`, gains `{}`; {} airframe(s), {:.3} s of plant time. \"After the \
         transient\" is t ≥ {} s; the settling time is the last time a component of ē_P = P_d − P \
         exceeded {} m. Attitude errors are Θ_d − Θ (the outer loop's desired attitude against the \
         state; ψ wrapped). Position errors come from `tracking_error` (outer rate), attitude errors \
         from `attitude_control` (inner rate).\n",
        f0.scenario,
        f0.ver_sw,
        f0.gains_preset,
        flights.len(),
        t,
        ctx.transient_s,
        ctx.settle_m
    );

    let _ = writeln!(s, "## Logs\n");
    let _ = writeln!(
        s,
        "| airframe | file | MB | plant time (s) | outer / inner samples | dropouts (ms) | end |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for f in flights {
        let _ = writeln!(
            s,
            "| {} | `{}` | {:.1} | {:.3} | {} / {} | {} ({}) | {} |",
            f.airframe,
            f.path.file_name().map(|n| n.to_string_lossy()).unwrap_or_default(),
            f.bytes as f64 / 1e6,
            f.duration_s(),
            f.t_outer_s.len(),
            f.t_inner_s.len(),
            f.dropouts,
            f.dropout_ms,
            f.end
        );
    }

    let _ = writeln!(s, "\n## Position accuracy (m)\n");
    let _ = writeln!(
        s,
        "| airframe | max ‖ē_P‖ | RMS ‖ē_P‖ | max ‖ē_P‖ after | RMS ‖ē_P‖ after | max \\|e_x\\| after | max \\|e_y\\| after | max \\|e_z\\| after | settling (s) | min separation |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    let settle = |x: Settling| match x {
        Settling::Always => "0 (always within)".to_string(),
        Settling::At(t) => format!("{t:.3}"),
        Settling::Never => "not settled".to_string(),
    };
    let sep = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
    for a in acc {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            a.airframe,
            e(a.pos_all.max),
            e(a.pos_all.rms),
            e(a.pos_after.max),
            e(a.pos_after.rms),
            e(a.pos_axis_after_m[0]),
            e(a.pos_axis_after_m[1]),
            e(a.pos_axis_after_m[2]),
            settle(a.settling),
            sep(a.min_separation_m)
        );
    }
    let last_settle = acc
        .iter()
        .map(|a| match a.settling {
            Settling::Always => 0.0,
            Settling::At(t) => t,
            Settling::Never => f64::INFINITY,
        })
        .fold(0.0, f64::max);
    let min_sep = acc.iter().filter_map(|a| a.min_separation_m).fold(f64::NAN, f64::min);
    let _ = writeln!(
        s,
        "| **all** | {} | - | {} | - | {} | {} | {} | {} | {} |",
        e(worst(acc, |a| a.pos_all.max)),
        e(worst(acc, |a| a.pos_after.max)),
        e(worst(acc, |a| a.pos_axis_after_m[0])),
        e(worst(acc, |a| a.pos_axis_after_m[1])),
        e(worst(acc, |a| a.pos_axis_after_m[2])),
        if last_settle.is_finite() {
            format!("{last_settle:.3}")
        } else {
            "not settled".into()
        },
        if min_sep.is_finite() {
            format!("{min_sep:.3}")
        } else {
            "-".into()
        }
    );

    let _ = writeln!(s, "\n## Attitude accuracy: max |Θ_d − Θ| (rad)\n");
    let _ = writeln!(s, "| airframe | φ | θ | ψ | φ after | θ after | ψ after |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for a in acc {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} |",
            a.airframe,
            e(a.att_all_rad[0]),
            e(a.att_all_rad[1]),
            e(a.att_all_rad[2]),
            e(a.att_after_rad[0]),
            e(a.att_after_rad[1]),
            e(a.att_after_rad[2])
        );
    }
    let _ = writeln!(
        s,
        "| **all** | {} | {} | {} | {} | {} | {} |",
        e(worst(acc, |a| a.att_all_rad[0])),
        e(worst(acc, |a| a.att_all_rad[1])),
        e(worst(acc, |a| a.att_all_rad[2])),
        e(worst(acc, |a| a.att_after_rad[0])),
        e(worst(acc, |a| a.att_after_rad[1])),
        e(worst(acc, |a| a.att_after_rad[2]))
    );

    let lim = f0.limits_rad;
    let _ = writeln!(
        s,
        "\n## Commands: peak demand before saturation (rad) and share of inner steps beyond the limit\n\nLimits: col ±{:.3}, lon ±{:.3}, lat ±{:.3}, ped ±{:.3} rad.\n",
        lim[0], lim[1], lim[2], lim[3]
    );
    let _ = writeln!(
        s,
        "| airframe | col | lon | lat | ped | col sat. | lon sat. | lat sat. | ped sat. |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    for a in acc {
        let p = a.peak_demand_rad;
        let q = a.saturated_fraction;
        let _ = writeln!(
            s,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.2} % | {:.2} % | {:.2} % | {:.2} % |",
            a.airframe,
            p[0],
            p[1],
            p[2],
            p[3],
            100.0 * q[0],
            100.0 * q[1],
            100.0 * q[2],
            100.0 * q[3]
        );
    }

    let _ = writeln!(s, "\n## Latency\n");
    match ctx.latency {
        None => {
            let _ = writeln!(s, "No `latency.json` in the run folder (a lock-step run is not timed).");
        }
        Some(l) => {
            let _ = writeln!(
                s,
                "From `latency.json` (attitude period {:.0} µs; times in µs; each autopilot's own rows are in the file).\n",
                l.period_us
            );
            let _ = writeln!(s, "| source | metric | count | p50 | p90 | p99 | p99.9 | max |");
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
            for r in l.summary_rows() {
                let metric = match r.airframe {
                    Some(a) if r.source == "plant" => format!("{}[{a}]", r.metric),
                    _ => r.metric.clone(),
                };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} |",
                    r.source, metric, r.count, r.p50_us, r.p90_us, r.p99_us, r.p999_us, r.max_us
                );
            }
            let _ = writeln!(s, "\nVerdict: **{}**\n", l.verdict.overall.to_uppercase());
            for c in &l.verdict.checks {
                let v = c.value.map_or("-".to_string(), |v| format!("{v:.4} {}", c.unit));
                let _ = writeln!(
                    s,
                    "- {} `{}`: {} (target {})",
                    c.status.to_uppercase(),
                    c.name,
                    v,
                    c.target
                );
            }
        }
    }

    let _ = writeln!(s, "\n## Figures\n");
    for f in FILES {
        let _ = writeln!(s, "![{f}]({f})\n");
    }
    s
}
