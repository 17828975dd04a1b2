//! [`Outputs`]: the non-real-time side of a control process, started before its loop and finished
//! after it: the flight-record writer thread (CSV, ULog sinks) and the HdrHistogram latency logger.
//! The loop gets the wait-free ends ([`RecordTx`], [`Recorder`]).

use crate::latency::{LatencyLogError, LatencyLogger, LoggerConfig, Recorder};
use crate::writer::{RecordSink, RecordTx, RecordWriter, WriterError, WriterSummary};
use std::path::PathBuf;
use std::time::Duration;

/// Records a loop may queue before it has to drop: 4 s at 1 kHz (the writer polls every 10 ms).
pub const RECORD_RING: usize = 4096;
/// How often the record writer polls its ring and flushes its files.
pub const RECORD_POLL: Duration = Duration::from_millis(10);

/// What a process asks for.
pub struct OutputSpec {
    /// Name of the writer thread.
    pub name: String,
    /// Where records go (none: no writer thread).
    pub sinks: Vec<Box<dyn RecordSink>>,
    /// The latency interval log, with its comment line (none: no logger).
    pub latency: Option<(PathBuf, String)>,
}

/// The running output threads.
pub struct Outputs {
    writer: Option<RecordWriter>,
    latency: Option<LatencyLogger>,
}

/// What they wrote.
#[derive(Debug, Clone, Default)]
pub struct OutputsSummary {
    pub records: WriterSummary,
    pub latency_log: Option<PathBuf>,
    pub latency_records_dropped: Option<u64>,
}

/// Why the outputs could not be started or finished.
#[derive(Debug)]
pub enum OutputsError {
    Writer(WriterError),
    Latency(LatencyLogError),
}

impl std::fmt::Display for OutputsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Writer(e) => write!(f, "{e}"),
            Self::Latency(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for OutputsError {}

impl Outputs {
    /// Starts the threads `spec` asks for (before the real-time set-up, so they stay SCHED_OTHER).
    pub fn start(spec: OutputSpec) -> Result<(Outputs, Option<RecordTx>, Option<Recorder>), OutputsError> {
        let (tx, writer) = if spec.sinks.is_empty() {
            (None, None)
        } else {
            let (tx, w) =
                RecordWriter::spawn(&spec.name, spec.sinks, RECORD_RING, RECORD_POLL).map_err(OutputsError::Writer)?;
            (Some(tx), Some(w))
        };
        let (rec, latency) = match spec.latency {
            Some((path, comment)) => {
                let c = LoggerConfig {
                    comment,
                    ..LoggerConfig::default()
                };
                let (l, r) = LatencyLogger::start(path, c).map_err(OutputsError::Latency)?;
                (Some(r), Some(l))
            }
            None => (None, None),
        };
        Ok((Outputs { writer, latency }, tx, rec))
    }

    /// Writes what is queued and closes every file. Call after the loop has dropped its ends (or
    /// given them back): a recorder still held keeps nothing from being written, it only cannot add.
    pub fn finish(mut self) -> Result<OutputsSummary, OutputsError> {
        let mut s = OutputsSummary::default();
        if let Some(w) = self.writer.take() {
            s.records = w.finish().map_err(OutputsError::Writer)?;
        }
        if let Some(l) = self.latency.take() {
            let ls = l.stop().map_err(OutputsError::Latency)?;
            s.latency_log = Some(ls.path);
            s.latency_records_dropped = Some(ls.dropped);
        }
        Ok(s)
    }
}
