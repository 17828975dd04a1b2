//! `flight-report`: the ULog files of one run folder (`ap<I>.ulg`, one per airframe) → `report/`
//! with the paper's figures as PNGs and `report.md` with the accuracy, commands and latency tables
//! (and `report.json`, the accuracy figures as JSON).
//!
//! * [`flight`]: one airframe's series from its log (refusing missing, truncated, foreign logs).
//! * [`metrics`]: the accuracy figures of one airframe.
//! * [`separation`]: the minimum inter-airframe distance.
//! * [`latency`]: the run's `latency.json`.
//! * [`plots`]: the PNG figures.
//! * [`markdown`]: the text of `report.md`.
//! * [`error`]: what can go wrong, and the exit code.

pub mod error;
pub mod flight;
pub mod latency;
pub mod markdown;
pub mod metrics;
pub mod plots;
pub mod separation;

use error::ReportError;
use flight::Flight;
use metrics::Accuracy;
use std::path::{Path, PathBuf};

/// Name of the report folder inside the run folder.
pub const REPORT_DIR: &str = "report";

/// How to make the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Start of "after the transient" (s).
    pub transient_s: f64,
    /// Settling threshold on each component of ē_P (m).
    pub settle_m: f64,
    /// Report logs that do not end with the writer's close message (a crashed or cut run).
    pub allow_incomplete: bool,
    /// Airframes the run must have (`ap0.ulg` .. `ap<N-1>.ulg`); `None`: those found, without gaps.
    pub airframes: Option<usize>,
}

impl Default for Options {
    /// `sim`'s definitions: the transient ends at 10 s, settled within 1 cm.
    fn default() -> Self {
        Self {
            transient_s: 10.0,
            settle_m: 0.01,
            allow_incomplete: false,
            airframes: None,
        }
    }
}

/// What was written.
#[derive(Debug, Clone)]
pub struct Made {
    pub report_dir: PathBuf,
    pub markdown: PathBuf,
    pub figures: Vec<PathBuf>,
    pub accuracy: Vec<Accuracy>,
}

/// The airframe of a log file name `ap<I>.ulg`.
pub fn airframe_of(name: &str) -> Option<usize> {
    name.strip_suffix(".ulg")?.strip_prefix("ap")?.parse().ok()
}

/// The logs of `dir` in airframe order; a gap in the indices, or fewer than `expected`, names the
/// missing file.
pub fn find_logs(dir: &Path, expected: Option<usize>) -> Result<Vec<(usize, PathBuf)>, ReportError> {
    let entries = std::fs::read_dir(dir).map_err(|e| ReportError::NoLogs {
        dir: dir.to_path_buf(),
        what: e.to_string(),
    })?;
    let mut logs: Vec<(usize, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| airframe_of(&e.file_name().to_string_lossy()).map(|i| (i, e.path())))
        .collect();
    logs.sort();
    if logs.is_empty() && expected.is_none() {
        return Err(ReportError::NoLogs {
            dir: dir.to_path_buf(),
            what: "no ULog flight logs (ap<I>.ulg) in the run folder".into(),
        });
    }
    let n = expected.unwrap_or_else(|| logs.last().map_or(0, |l| l.0 + 1));
    for i in 0..n {
        if !logs.iter().any(|l| l.0 == i) {
            return Err(ReportError::Log {
                path: dir.join(format!("ap{i}.ulg")),
                what: format!("missing: the run has {n} airframes and no log for airframe {i}"),
            });
        }
    }
    if let Some(extra) = logs.iter().find(|l| l.0 >= n) {
        return Err(ReportError::Log {
            path: extra.1.clone(),
            what: format!("airframe {} is beyond the {n} airframes of the run", extra.0),
        });
    }
    Ok(logs)
}

/// Makes the report of `run_dir` into `run_dir/report/`.
pub fn make(run_dir: &Path, opts: &Options) -> Result<Made, ReportError> {
    let logs = find_logs(run_dir, opts.airframes)?;
    let flights: Vec<Flight> = logs
        .iter()
        .map(|(i, p)| Flight::load(p, *i, opts.allow_incomplete))
        .collect::<Result<_, _>>()?;
    let latency = latency::Latency::read(&run_dir.join(crate::latency_report::run_dir::REPORT_JSON))?;
    let sep = separation::separation(&flights);
    let accuracy: Vec<Accuracy> = flights
        .iter()
        .enumerate()
        .map(|(k, f)| metrics::accuracy(f, opts.transient_s, opts.settle_m, sep.as_ref().map(|s| s.nearest_m[k])))
        .collect();
    let report_dir = run_dir.join(REPORT_DIR);
    std::fs::create_dir_all(&report_dir).map_err(|source| ReportError::Io {
        path: report_dir.clone(),
        source,
    })?;
    let figures = plots::draw_all(&report_dir, &flights, sep.as_ref(), opts.transient_s)?;
    let ctx = markdown::Context {
        run_dir: &run_dir.display().to_string(),
        transient_s: opts.transient_s,
        settle_m: opts.settle_m,
        latency: latency.as_ref(),
    };
    let md = markdown::render(&ctx, &flights, &accuracy);
    let markdown = report_dir.join("report.md");
    let write = |p: &Path, text: &str| {
        std::fs::write(p, text).map_err(|source| ReportError::Io {
            path: p.to_path_buf(),
            source,
        })
    };
    write(&markdown, &md)?;
    let json = serde_json::to_string_pretty(&accuracy).expect("the figures serialise");
    write(&report_dir.join("report.json"), &json)?;
    Ok(Made {
        report_dir,
        markdown,
        figures,
        accuracy,
    })
}
