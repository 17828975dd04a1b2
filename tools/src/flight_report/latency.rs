//! The run's latency table, read from the `latency.json` that `latency-report` writes.

use super::error::ReportError;
use crate::latency_report::report::{Row, ALL_AUTOPILOTS};
use serde::Deserialize;
use std::path::Path;

/// One verdict check as `latency.json` holds it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LatencyCheck {
    pub name: String,
    pub status: String,
    pub value: Option<f64>,
    pub unit: String,
    pub target: String,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct LatencyVerdict {
    pub overall: String,
    pub checks: Vec<LatencyCheck>,
}

/// What the flight report shows of `latency.json`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct Latency {
    pub period_us: f64,
    pub rows: Vec<Row>,
    pub verdict: LatencyVerdict,
}

impl Latency {
    /// Reads `path` (`None` if the file does not exist).
    pub fn read(path: &Path) -> Result<Option<Latency>, ReportError> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => {
                return Err(ReportError::Latency {
                    path: path.to_path_buf(),
                    what: e.to_string(),
                })
            }
        };
        serde_json::from_str(&text).map(Some).map_err(|e| ReportError::Latency {
            path: path.to_path_buf(),
            what: format!("not a latency-report output: {e}"),
        })
    }

    /// The rows the report shows: every source but the single autopilots (their merge,
    /// `all autopilots`, stands for them; `latency.json` keeps each).
    pub fn summary_rows(&self) -> impl Iterator<Item = &Row> {
        self.rows
            .iter()
            .filter(|r| r.source == ALL_AUTOPILOTS || !r.source.starts_with("autopilot-"))
    }
}
