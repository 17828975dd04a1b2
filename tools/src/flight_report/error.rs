//! Why a flight report could not be made, and the exit code each reason gives.

use std::path::PathBuf;

#[derive(Debug)]
pub enum ReportError {
    /// The run folder cannot be listed or holds no `ap<I>.ulg`.
    NoLogs { dir: PathBuf, what: String },
    /// A log is missing, truncated, foreign or lacks what the report needs (bad input).
    Log { path: PathBuf, what: String },
    /// `latency.json` is there but unreadable (bad input).
    Latency { path: PathBuf, what: String },
    /// Writing the report failed (run-time failure).
    Io { path: PathBuf, source: std::io::Error },
    /// A plot could not be drawn (run-time failure).
    Draw { path: PathBuf, message: String },
}

impl ReportError {
    /// 2 for bad input, 1 for a failure while writing the report.
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::NoLogs { .. } | Self::Log { .. } | Self::Latency { .. } => 2,
            Self::Io { .. } | Self::Draw { .. } => 1,
        }
    }
}

impl std::fmt::Display for ReportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoLogs { dir, what } => write!(f, "{}: {what}", dir.display()),
            Self::Log { path, what } => write!(f, "{}: {what}", path.display()),
            Self::Latency { path, what } => write!(f, "{}: {what}", path.display()),
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Draw { path, message } => write!(f, "{}: plot not drawn: {message}", path.display()),
        }
    }
}

impl std::error::Error for ReportError {}
