//! The whole latency report of a run: one row per metric and process, the merged stack figures,
//! and the verdict; as aligned text and as JSON (`latency.json`).

use super::run_dir::{RunData, Source};
use super::summary::{us, Summary};
use super::verdict::{verdict, Status, Verdict, VerdictInput};
use ipc_types::latency::MetricId;
use serde::{Deserialize, Serialize};
use std::fmt::Write;

/// One table row; times in µs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// `autopilot-3`, `plant`, `baseline-udp`, ..., or `all autopilots` for the merged rows.
    pub source: String,
    pub airframe: Option<u32>,
    pub metric: String,
    pub count: u64,
    pub p50_us: f64,
    pub p90_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Row {
    fn new(source: String, airframe: Option<u32>, metric: &str, s: Summary) -> Row {
        Row {
            source,
            airframe,
            metric: metric.to_string(),
            count: s.count,
            p50_us: us(s.p50_ns),
            p90_us: us(s.p90_ns),
            p99_us: us(s.p99_ns),
            p999_us: us(s.p999_ns),
            max_us: us(s.max_ns),
        }
    }
}

/// The report as `latency.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub run_dir: String,
    pub period_us: f64,
    pub rows: Vec<Row>,
    pub verdict: Verdict,
}

/// Label of the rows that merge every autopilot.
pub const ALL_AUTOPILOTS: &str = "all autopilots";

fn merged_summary(data: &RunData, metric: MetricId, pick: impl Fn(&Source) -> bool) -> Option<Summary> {
    data.merged(metric.name(), pick).map(|h| Summary::of(&h))
}

/// The verdict's inputs taken from a run's data.
pub fn verdict_input(data: &RunData, period_ns: u64, max_miss_fraction: f64) -> VerdictInput {
    let autopilot = |s: &Source| matches!(s, Source::Autopilot(_));
    VerdictInput {
        period_ns,
        wake: merged_summary(data, MetricId::WakeLateness, autopilot),
        baseline_wake: merged_summary(data, MetricId::WakeLateness, |s| *s == Source::BaselinePeriodic),
        cyclictest_wake: merged_summary(data, MetricId::WakeLateness, |s| *s == Source::Cyclictest),
        in_flight_wake: merged_summary(data, MetricId::WakeLateness, |s| *s == Source::BaselineInFlight),
        sense_to_actuate: merged_summary(data, MetricId::SenseToActuate, |s| s.is_stack()),
        udp_sense_to_actuate: merged_summary(data, MetricId::SenseToActuate, |s| *s == Source::BaselineUdp),
        deadline_misses: data.merged(MetricId::DeadlineMiss.name(), autopilot).map(|h| h.len()),
        baseline_deadline_misses: data
            .merged(MetricId::DeadlineMiss.name(), |s| *s == Source::BaselinePeriodic)
            .map(|h| h.len()),
        in_flight_deadline_misses: data
            .merged(MetricId::DeadlineMiss.name(), |s| *s == Source::BaselineInFlight)
            .map(|h| h.len()),
        inner_compute: merged_summary(data, MetricId::InnerCompute, autopilot),
        max_miss_fraction,
    }
}

/// Builds the report: every series, then merged rows over all autopilots, then the verdict.
pub fn build(data: &RunData, period_ns: u64, max_miss_fraction: f64) -> Report {
    let mut rows: Vec<Row> = data
        .series
        .iter()
        .map(|s| Row::new(s.source.to_string(), s.airframe, &s.metric, Summary::of(&s.hist)))
        .collect();
    let autopilots = data
        .series
        .iter()
        .filter(|s| matches!(s.source, Source::Autopilot(_)))
        .count();
    if autopilots > 0 {
        let mut metrics: Vec<&str> = data
            .series
            .iter()
            .filter(|s| matches!(s.source, Source::Autopilot(_)))
            .map(|s| s.metric.as_str())
            .collect();
        metrics.sort();
        metrics.dedup();
        for m in metrics {
            if let Some(h) = data.merged(m, |s| matches!(s, Source::Autopilot(_))) {
                rows.push(Row::new(ALL_AUTOPILOTS.to_string(), None, m, Summary::of(&h)));
            }
        }
    }
    let verdict = verdict(&verdict_input(data, period_ns, max_miss_fraction));
    Report {
        run_dir: data.dir.display().to_string(),
        period_us: us(period_ns),
        rows,
        verdict,
    }
}

fn status_word(s: Status) -> &'static str {
    match s {
        Status::Pass => "PASS",
        Status::Fail => "FAIL",
        Status::Unknown => "UNKNOWN",
    }
}

/// The report as aligned text: the table (µs), then one line per check.
pub fn render_text(r: &Report) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "latency report: {} (attitude period {:.0} µs; times in µs)",
        r.run_dir, r.period_us
    );
    let _ = writeln!(
        out,
        "{:<20} {:<22} {:>9} {:>9} {:>9} {:>9} {:>9} {:>10}",
        "source", "metric", "count", "p50", "p90", "p99", "p99.9", "max"
    );
    for row in &r.rows {
        let metric = match (row.airframe, row.source.starts_with("autopilot-")) {
            (Some(a), false) => format!("{}[{a}]", row.metric),
            _ => row.metric.clone(),
        };
        let _ = writeln!(
            out,
            "{:<20} {:<22} {:>9} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10.1}",
            row.source, metric, row.count, row.p50_us, row.p90_us, row.p99_us, row.p999_us, row.max_us
        );
    }
    let _ = writeln!(out, "verdict: {}", status_word(r.verdict.overall));
    for c in &r.verdict.checks {
        let value = match c.value {
            Some(v) if c.unit == "fraction" => format!("{v:.6}"),
            Some(v) => format!("{v:.2} {}", c.unit),
            None => "-".to_string(),
        };
        let _ = writeln!(
            out,
            "  {:<7} {:<24} {:>14}  target: {}; {}",
            status_word(c.status),
            c.name,
            value,
            c.target,
            c.detail
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::latency_report::run_dir::Series;
    use hdrhistogram::Histogram;

    fn hist(values_us: &[u64]) -> Histogram<u64> {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for v in values_us {
            h.record(v * 1000).unwrap();
        }
        h
    }

    fn series(source: Source, metric: MetricId, values_us: &[u64]) -> Series {
        let airframe = match source {
            Source::Autopilot(i) => Some(i),
            _ => None,
        };
        Series {
            source,
            airframe,
            metric: metric.name().into(),
            hist: hist(values_us),
        }
    }

    #[test]
    fn merges_autopilots_and_judges_against_baselines() {
        let data = RunData {
            dir: "run".into(),
            series: vec![
                series(Source::Autopilot(0), MetricId::WakeLateness, &[10, 20, 30]),
                series(Source::Autopilot(1), MetricId::WakeLateness, &[80]),
                series(Source::Autopilot(1), MetricId::DeadlineMiss, &[2000]),
                series(Source::Autopilot(0), MetricId::InnerCompute, &[5, 6]),
                series(Source::Plant, MetricId::SenseToActuate, &[15, 16]),
                series(Source::BaselinePeriodic, MetricId::WakeLateness, &[35]),
                series(Source::BaselineUdp, MetricId::SenseToActuate, &[50, 60]),
                series(Source::Other("udp-cross".into()), MetricId::SenseToActuate, &[5000]),
            ],
        };
        let input = verdict_input(&data, 1_000_000, 0.5);
        assert_eq!(input.wake.unwrap().count, 4);
        assert_eq!(input.deadline_misses, Some(1));
        assert_eq!(
            input.sense_to_actuate.unwrap().count,
            2,
            "neither the UDP baseline nor other logs are the stack's"
        );
        let r = build(&data, 1_000_000, 0.5);
        let merged: Vec<&Row> = r.rows.iter().filter(|row| row.source == ALL_AUTOPILOTS).collect();
        assert_eq!(merged.len(), 3);
        assert_eq!(r.verdict.overall, Status::Fail, "stack wake p99 80 µs > 1.25 × 35 µs");
        let text = render_text(&r);
        assert!(text.contains("FAIL    wake_p99_ratio"), "{text}");
        assert!(text.contains("PASS    sense_to_actuate_p50"), "{text}");
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["verdict"]["overall"], "fail");
        assert_eq!(json["rows"][0]["metric"], "wake_lateness");
    }
}
