//! Real-time-safe latency recording into HdrHistogram interval logs.
//!
//! A control loop must not allocate, lock, block or write files, yet its timing is what we want
//! to record. So the real-time side holds a [`Recorder`], which only does a wait-free push of a
//! 16-byte [`Record`] into a preallocated single-producer single-consumer ring (`rtrb`) and counts
//! what it had to drop. A [`LatencyLogger`] thread (SCHED_OTHER) drains the channel, keeps one
//! `Histogram<u64>` per [`MetricId`], and every interval (1 s by default) appends them to an
//! HdrHistogram **interval log**, one line per metric tagged with the metric's name, so the
//! standard HdrHistogram log processors (Java `HistogramLogProcessor`, Python `hdrh`) read it too.
//!
//! The logger polls the ring (every 5 ms by default) instead of blocking on it, so a push never has
//! a thread to wake: no lock and no system call on the real-time side.
//!
//! Values are nanoseconds. Histograms are encoded with the V2 *compressed* (deflate) encoding,
//! which is the one the Java and Python readers decode.

use crate::clock::monotonic_ns;
use hdrhistogram::serialization::interval_log::{
    IntervalLogIterator, IntervalLogWriterBuilder, LogEntry, LogIteratorError, Tag,
};
use hdrhistogram::serialization::{Deserializer, V2DeflateSerializer};
use hdrhistogram::Histogram;
use std::fmt;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime};

/// Largest value a histogram tracks (100 s); larger values are clamped to it.
pub const MAX_VALUE_NS: u64 = 100_000_000_000;
/// Significant decimal digits of every histogram (0.1 % value resolution).
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// The metrics of the flight stack. An enum so the hot path never handles strings; the names are
/// the interval log's tags.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MetricId {
    /// Attitude (inner) loop wake-up lateness: woke − absolute deadline.
    WakeLateness,
    /// Inner (attitude, 1 kHz) step compute time.
    InnerCompute,
    /// Outer (position, 250 Hz) step compute time.
    OuterCompute,
    /// Age of the state when the autopilot read it: read time − plant publish time.
    StateAge,
    /// Plant sample time → command computed from that sample applied by the plant.
    SenseToActuate,
    /// Deadlines of the attitude loop skipped (one count per missed deadline; the value is the
    /// lateness of the tick that followed).
    DeadlineMiss,
    /// Plant step compute time (all airframes).
    PlantStep,
    /// Plant loop wake-up lateness.
    PlantWakeLateness,
}

impl MetricId {
    /// Every metric, in index order.
    pub const ALL: [MetricId; 8] = [
        MetricId::WakeLateness,
        MetricId::InnerCompute,
        MetricId::OuterCompute,
        MetricId::StateAge,
        MetricId::SenseToActuate,
        MetricId::DeadlineMiss,
        MetricId::PlantStep,
        MetricId::PlantWakeLateness,
    ];

    /// The tag in the interval log (no commas or spaces, as the format requires).
    pub const fn name(self) -> &'static str {
        match self {
            MetricId::WakeLateness => "wake_lateness",
            MetricId::InnerCompute => "inner_compute",
            MetricId::OuterCompute => "outer_compute",
            MetricId::StateAge => "state_age",
            MetricId::SenseToActuate => "sense_to_actuate",
            MetricId::DeadlineMiss => "deadline_miss",
            MetricId::PlantStep => "plant_step",
            MetricId::PlantWakeLateness => "plant_wake_lateness",
        }
    }

    /// The metric with this tag, if any.
    pub fn from_name(name: &str) -> Option<MetricId> {
        MetricId::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Position in [`MetricId::ALL`].
    pub const fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for MetricId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One measurement on its way from the real-time thread to the logger.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record {
    pub metric: MetricId,
    pub value_ns: u64,
    /// How many times the value occurred (1 for a plain measurement).
    pub count: u32,
}

/// The real-time side of latency recording (one per real-time thread); never blocks, never
/// allocates, takes no lock.
#[derive(Debug)]
pub struct Recorder {
    tx: rtrb::Producer<Record>,
    dropped: Arc<AtomicU64>,
}

impl Recorder {
    /// A recorder and the consuming end of its ring of `capacity` records (preallocated).
    pub fn channel(capacity: usize) -> (Recorder, rtrb::Consumer<Record>) {
        let (tx, rx) = rtrb::RingBuffer::new(capacity.max(1));
        (
            Recorder {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            },
            rx,
        )
    }

    /// Records one value. Returns false (and counts a drop) when the ring is full: the loop's timing
    /// matters more than one sample.
    #[inline]
    pub fn record(&mut self, metric: MetricId, value_ns: u64) -> bool {
        self.record_n(metric, value_ns, 1)
    }

    /// Records `count` occurrences of one value (e.g. several missed deadlines at once).
    #[inline]
    pub fn record_n(&mut self, metric: MetricId, value_ns: u64, count: u32) -> bool {
        match self.tx.push(Record {
            metric,
            value_ns,
            count,
        }) {
            Ok(()) => true,
            Err(_) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records dropped so far.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Settings of a [`LatencyLogger`].
#[derive(Debug, Clone)]
pub struct LoggerConfig {
    /// Length of one interval histogram (ns).
    pub interval_ns: u64,
    /// Channel capacity (records). At 1 kHz and ~6 metrics, 8192 covers more than a second of
    /// logger stall.
    pub capacity: usize,
    /// How often the logger drains the channel (ns).
    pub poll_ns: u64,
    /// A comment written at the top of the log (e.g. "autopilot airframe 3").
    pub comment: String,
}

impl Default for LoggerConfig {
    fn default() -> Self {
        Self {
            interval_ns: 1_000_000_000,
            capacity: 8192,
            poll_ns: 5_000_000,
            comment: String::new(),
        }
    }
}

/// What a finished logger wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogSummary {
    pub path: PathBuf,
    /// Interval histogram lines written.
    pub lines: u64,
    /// Records received and added to histograms.
    pub records: u64,
    /// Records the real-time side had to drop.
    pub dropped: u64,
}

/// Why a latency log could not be written.
#[derive(Debug)]
pub enum LatencyLogError {
    /// The file could not be created or written.
    Io { path: PathBuf, source: std::io::Error },
    /// A histogram could not be encoded.
    Encode { path: PathBuf, message: String },
    /// The logger thread could not be started or died.
    Thread { path: PathBuf, message: String },
}

impl fmt::Display for LatencyLogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Encode { path, message } => {
                write!(f, "{}: histogram not encoded: {message}", path.display())
            }
            Self::Thread { path, message } => {
                write!(f, "{}: logger thread: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for LatencyLogError {}

/// The non-real-time side: a thread that writes an HdrHistogram interval log.
///
/// Stop it with [`stop`](Self::stop) to get the summary; dropping it also stops it and writes the
/// last (partial) interval.
pub struct LatencyLogger {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<LogSummary, LatencyLogError>>>,
}

impl LatencyLogger {
    /// Creates the log file (header written at once, so a bad path fails here) and starts the
    /// logger thread. Start it before the real-time set-up, or it inherits SCHED_FIFO (it demotes
    /// itself to SCHED_OTHER anyway).
    pub fn start(path: impl AsRef<Path>, config: LoggerConfig) -> Result<(LatencyLogger, Recorder), LatencyLogError> {
        let (l, mut r) = Self::start_many(path, config, 1)?;
        Ok((l, r.remove(0)))
    }

    /// [`start`](Self::start) with `producers` recorders (one per real-time thread: each ring has a
    /// single producer) feeding the same histograms, sharing one drop counter.
    pub fn start_many(
        path: impl AsRef<Path>,
        config: LoggerConfig,
        producers: usize,
    ) -> Result<(LatencyLogger, Vec<Recorder>), LatencyLogError> {
        let path = path.as_ref().to_path_buf();
        let io = |source| LatencyLogError::Io {
            path: path.clone(),
            source,
        };
        let mut file = File::create(&path).map_err(io)?;
        let start_mono_ns = monotonic_ns();
        let start_wall = SystemTime::now();
        {
            let mut builder = IntervalLogWriterBuilder::new();
            if !config.comment.is_empty() {
                builder.add_comment(&config.comment);
            }
            builder
                .add_comment("[Histogram log format version 1.3]")
                .add_comment(&format!(
                    "[values in ns; CLOCK_MONOTONIC at log start: {start_mono_ns} ns]"
                ))
                .with_start_time(start_wall)
                .with_base_time(start_wall);
            let mut ser = V2DeflateSerializer::new();
            builder.begin_log_with(&mut file, &mut ser).map_err(io)?;
        }
        file.write_all(b"\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"\n")
            .map_err(io)?;

        let dropped = Arc::new(AtomicU64::new(0));
        let (recorders, rx): (Vec<Recorder>, Vec<_>) = (0..producers.max(1))
            .map(|_| {
                let (mut r, c) = Recorder::channel(config.capacity);
                r.dropped = dropped.clone();
                (r, c)
            })
            .unzip();
        let stop = Arc::new(AtomicBool::new(false));
        let worker = Worker {
            path: path.clone(),
            file,
            rx,
            stop: stop.clone(),
            dropped,
            config,
            start_mono_ns,
        };
        let thread = std::thread::Builder::new()
            .name("latency-logger".into())
            .spawn(move || worker.run())
            .map_err(|e| LatencyLogError::Thread {
                path: path.clone(),
                message: e.to_string(),
            })?;
        Ok((
            LatencyLogger {
                path,
                stop,
                thread: Some(thread),
            },
            recorders,
        ))
    }

    /// The log file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Drains what is left, writes the last interval and the drop count, and closes the file.
    pub fn stop(mut self) -> Result<LogSummary, LatencyLogError> {
        self.finish()
    }

    fn finish(&mut self) -> Result<LogSummary, LatencyLogError> {
        self.stop.store(true, Ordering::Release);
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| LatencyLogError::Thread {
                path: self.path.clone(),
                message: "panicked".into(),
            })?,
            None => Err(LatencyLogError::Thread {
                path: self.path.clone(),
                message: "already stopped".into(),
            }),
        }
    }
}

impl Drop for LatencyLogger {
    fn drop(&mut self) {
        if self.thread.is_some() {
            // Nobody is left to hear an error here; stop() is the way to see it.
            let _ = self.finish();
        }
    }
}

struct Worker {
    path: PathBuf,
    file: File,
    rx: Vec<rtrb::Consumer<Record>>,
    stop: Arc<AtomicBool>,
    dropped: Arc<AtomicU64>,
    config: LoggerConfig,
    start_mono_ns: u64,
}

impl Worker {
    fn run(self) -> Result<LogSummary, LatencyLogError> {
        // A logger competing with the control loop at SCHED_FIFO would defeat its purpose. If the
        // kernel refuses (it never should for lowering), logging still works.
        let _ = crate::rt::run_as_normal_thread();
        let Worker {
            path,
            mut file,
            mut rx,
            stop,
            dropped,
            config,
            start_mono_ns,
        } = self;
        let io = |source| LatencyLogError::Io {
            path: path.clone(),
            source,
        };
        let encode =
            |e: hdrhistogram::serialization::interval_log::IntervalLogWriterError<_>| LatencyLogError::Encode {
                path: path.clone(),
                message: e.to_string(),
            };
        let mut hists: Vec<Option<Histogram<u64>>> = MetricId::ALL.iter().map(|_| None).collect();
        let mut summary = LogSummary {
            path: path.clone(),
            lines: 0,
            records: 0,
            dropped: 0,
        };
        let mut interval_start_ns = start_mono_ns;
        let mut ser = V2DeflateSerializer::new();
        {
            // Java's writer divides the interval max by 1e6 (ns -> ms); this writes that header once.
            let mut writer = IntervalLogWriterBuilder::new()
                .with_max_value_divisor(1e6)
                .begin_log_with(&mut file, &mut ser)
                .map_err(io)?;
            loop {
                let stopping = stop.load(Ordering::Acquire);
                // Every recorder dropped (their threads ended): drain what they left, then stop.
                let disconnected = rx.iter().all(|c| c.is_abandoned());
                for c in rx.iter_mut() {
                    while let Ok(r) = c.pop() {
                        let h = hists[r.metric.index()].get_or_insert_with(new_histogram);
                        h.saturating_record_n(r.value_ns.min(MAX_VALUE_NS), u64::from(r.count));
                        summary.records += 1;
                    }
                }
                let now_ns = monotonic_ns();
                let last = stopping || disconnected;
                if last || now_ns.saturating_sub(interval_start_ns) >= config.interval_ns {
                    // One line per metric seen so far (empty intervals included, so every metric
                    // has a continuous timeline), then the interval histograms restart.
                    let start = Duration::from_nanos(interval_start_ns - start_mono_ns);
                    let length = Duration::from_nanos(now_ns - interval_start_ns);
                    for (metric, slot) in MetricId::ALL.iter().zip(hists.iter_mut()) {
                        if let Some(h) = slot {
                            writer
                                .write_histogram(h, start, length, Tag::new(metric.name()))
                                .map_err(encode)?;
                            h.reset();
                            summary.lines += 1;
                        }
                    }
                    interval_start_ns = now_ns;
                }
                if last {
                    break;
                }
                std::thread::sleep(Duration::from_nanos(config.poll_ns));
            }
            summary.dropped = dropped.load(Ordering::Relaxed);
            writer
                .write_comment(&format!(
                    "[records: {}, dropped by the real-time side: {}]",
                    summary.records, summary.dropped
                ))
                .map_err(io)?;
        }
        file.sync_data().map_err(io)?;
        Ok(summary)
    }
}

fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, MAX_VALUE_NS, SIGNIFICANT_DIGITS).expect("constant bounds are valid")
}

/// Why an interval log could not be read.
#[derive(Debug)]
pub enum ReadLogError {
    /// The file could not be read.
    Io { path: PathBuf, source: std::io::Error },
    /// A line is not an interval log line.
    Parse { path: PathBuf, line: usize },
    /// A histogram on a line could not be decoded or merged.
    Decode {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

impl fmt::Display for ReadLogError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Parse { path, line } => {
                write!(f, "{}:{line}: not an HdrHistogram interval log line", path.display())
            }
            Self::Decode { path, line, message } => {
                write!(f, "{}:{line}: histogram not decoded: {message}", path.display())
            }
        }
    }
}

impl std::error::Error for ReadLogError {}

/// Reads an interval log and merges its intervals per tag (untagged intervals under "").
///
/// Tags come back in the order they first appear. A last line without its newline (a process
/// killed while writing) is ignored: every complete interval before it still counts.
pub fn read_interval_log(path: impl AsRef<Path>) -> Result<Vec<(String, Histogram<u64>)>, ReadLogError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| ReadLogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let complete = match bytes.iter().rposition(|&b| b == b'\n') {
        Some(i) => &bytes[..=i],
        None => &bytes[..0],
    };
    let line_of = |offset: usize| {
        complete[..offset.min(complete.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    };
    let mut out: Vec<(String, Histogram<u64>)> = Vec::new();
    let mut deserializer = Deserializer::new();
    for entry in IntervalLogIterator::new(complete) {
        let interval = match entry {
            Ok(LogEntry::Interval(i)) => i,
            Ok(_) => continue,
            Err(LogIteratorError::ParseError { offset }) => {
                return Err(ReadLogError::Parse {
                    path: path.to_path_buf(),
                    line: line_of(offset),
                })
            }
        };
        let encoded = interval.encoded_histogram();
        // Where this interval's text sits, to name its line in errors.
        let here = encoded.as_ptr() as usize - complete.as_ptr() as usize;
        let decode_err = |message: String| ReadLogError::Decode {
            path: path.to_path_buf(),
            line: line_of(here),
            message,
        };
        let raw = base64_decode(encoded).ok_or_else(|| decode_err("invalid base64".into()))?;
        let h: Histogram<u64> = deserializer
            .deserialize(&mut &raw[..])
            .map_err(|e| decode_err(format!("{e:?}")))?;
        let tag = interval.tag().map(|t| t.as_str().to_string()).unwrap_or_default();
        match out.iter_mut().find(|(t, _)| *t == tag) {
            Some((_, merged)) => merged.add(&h).map_err(|e| decode_err(format!("{e:?}")))?,
            None => {
                let mut merged = h;
                merged.auto(true);
                out.push((tag, merged));
            }
        }
    }
    Ok(out)
}

/// Standard base64 (with padding) to bytes; `None` on any invalid character or length.
fn base64_decode(text: &str) -> Option<Vec<u8>> {
    fn value(c: u8) -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        } as u32)
    }
    let bytes = text.trim().as_bytes();
    if !bytes.len().is_multiple_of(4) {
        return None;
    }
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for (i, chunk) in bytes.chunks(4).enumerate() {
        let last = i == bytes.len() / 4 - 1;
        let pad = chunk.iter().rev().take_while(|&&c| c == b'=').count();
        if pad > 2 || (pad > 0 && !last) {
            return None;
        }
        let mut n = 0u32;
        for &c in &chunk[..4 - pad] {
            n = (n << 6) | value(c)?;
        }
        n <<= 6 * pad as u32;
        let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&three[..3 - pad]);
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_path(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("ipc-types-{}-{}-{name}", std::process::id(), monotonic_ns()))
    }

    #[test]
    fn metric_names_round_trip_and_are_valid_tags() {
        for (i, m) in MetricId::ALL.into_iter().enumerate() {
            assert_eq!(m.index(), i);
            assert_eq!(MetricId::from_name(m.name()), Some(m));
            assert!(Tag::new(m.name()).is_some(), "{m}");
        }
        assert_eq!(MetricId::from_name("nope"), None);
    }

    #[test]
    fn recorder_never_blocks_when_full_and_counts_drops() {
        let (mut rec, mut rx) = Recorder::channel(3);
        let sent: Vec<bool> = (0..10).map(|v| rec.record(MetricId::InnerCompute, v)).collect();
        assert_eq!(
            sent,
            [true, true, true, false, false, false, false, false, false, false]
        );
        assert_eq!(rec.dropped(), 7);
        assert!(!rec.record_n(MetricId::DeadlineMiss, 5, 2));
        assert_eq!(rec.dropped(), 8);
        let got: Vec<u64> = std::iter::from_fn(|| rx.pop().ok()).map(|r| r.value_ns).collect();
        assert_eq!(got, [0, 1, 2]);
        drop(rx);
        assert!(rec.record(MetricId::InnerCompute, 1), "room again");
        assert!(rec.record(MetricId::InnerCompute, 1));
        assert!(rec.record(MetricId::InnerCompute, 1));
        assert!(
            !rec.record(MetricId::InnerCompute, 1),
            "a gone logger is a drop when full, not a panic"
        );
        assert_eq!(rec.dropped(), 9);
    }

    #[test]
    fn base64_matches_known_vectors() {
        assert_eq!(base64_decode("").unwrap(), b"");
        assert_eq!(base64_decode("Zg==").unwrap(), b"f");
        assert_eq!(base64_decode("Zm8=").unwrap(), b"fo");
        assert_eq!(base64_decode("Zm9v").unwrap(), b"foo");
        assert_eq!(base64_decode("Zm9vYmFy").unwrap(), b"foobar");
        assert!(base64_decode("Zm9").is_none());
        assert!(base64_decode("Z=9v").is_none());
        assert!(base64_decode("Zm9*").is_none());
    }

    #[test]
    fn interval_log_round_trip_keeps_counts_and_percentiles() {
        let path = temp_path("roundtrip.hlog");
        // interval 1 ns: every poll closes an interval, so the log has several per metric.
        let config = LoggerConfig {
            interval_ns: 1,
            poll_ns: 1_000_000,
            comment: "test".into(),
            ..Default::default()
        };
        let (logger, mut rec) = LatencyLogger::start(&path, config).unwrap();
        let mut reference_wake = new_histogram();
        let mut reference_s2a = new_histogram();
        for round in 0..4u64 {
            for i in 0..500u64 {
                let wake = 1_000 + (i * 7919 + round * 13) % 90_000;
                let s2a = 20_000 + (i * i) % 2_000_000;
                assert!(rec.record(MetricId::WakeLateness, wake));
                assert!(rec.record(MetricId::SenseToActuate, s2a));
                reference_wake.record(wake).unwrap();
                reference_s2a.record(s2a).unwrap();
            }
            assert!(rec.record_n(MetricId::DeadlineMiss, 3_000_000, 2));
            std::thread::sleep(Duration::from_millis(3));
        }
        let summary = logger.stop().unwrap();
        assert_eq!(summary.records, 4 * 1001);
        assert_eq!(summary.dropped, 0);
        assert!(summary.lines >= 3);

        let text = std::fs::read_to_string(&path).unwrap();
        assert!(text.starts_with("#test\n#[Histogram log format version 1.3]\n"));
        assert!(text.contains("#[StartTime: ") && text.contains("\"StartTimestamp\""));
        let line = text.lines().find(|l| l.starts_with("Tag=wake_lateness,")).unwrap();
        // Java/Python readers need the compressed V2 encoding: cookie 0x1c849314 (base 0x1c849304 | 0x10).
        let raw = base64_decode(line.rsplit(',').next().unwrap()).unwrap();
        assert_eq!(u32::from_be_bytes([raw[0], raw[1], raw[2], raw[3]]), 0x1c84_9314);

        let read = read_interval_log(&path).unwrap();
        let tags: Vec<&str> = read.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(tags, ["wake_lateness", "sense_to_actuate", "deadline_miss"]);
        for (reference, h) in [(&reference_wake, &read[0].1), (&reference_s2a, &read[1].1)] {
            assert_eq!(h.len(), reference.len());
            for q in [0.5, 0.9, 0.99, 0.999, 1.0] {
                assert_eq!(h.value_at_quantile(q), reference.value_at_quantile(q), "q = {q}");
            }
            assert_eq!(h.max(), reference.max());
        }
        assert_eq!(read[2].1.len(), 8);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn a_torn_last_line_is_ignored_and_garbage_names_its_line() {
        let path = temp_path("torn.hlog");
        let (logger, mut rec) = LatencyLogger::start(&path, LoggerConfig::default()).unwrap();
        rec.record(MetricId::PlantStep, 12_345);
        logger.stop().unwrap();
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("Tag=plant_step,1.0,1.0,0.1,HIST");
        std::fs::write(&path, &text).unwrap();
        let read = read_interval_log(&path).unwrap();
        assert_eq!(read.len(), 1);
        assert_eq!(read[0].1.len(), 1);

        // Completed, the same line is a bad histogram: named by its line number.
        let torn_line = text.lines().count();
        text.push('\n');
        std::fs::write(&path, &text).unwrap();
        let err = read_interval_log(&path).unwrap_err();
        assert!(
            matches!(err, ReadLogError::Decode { line, .. } if line == torn_line),
            "{err}"
        );

        text.push_str("this is not a log line\n");
        std::fs::write(&path, &text).unwrap();
        let err = read_interval_log(&path).unwrap_err();
        assert!(
            matches!(err, ReadLogError::Decode { .. }),
            "the first bad line is reported first: {err}"
        );
        let good: String = text.lines().take(torn_line - 1).map(|l| format!("{l}\n")).collect();
        std::fs::write(&path, format!("{good}this is not a log line\n")).unwrap();
        let err = read_interval_log(&path).unwrap_err();
        assert!(
            matches!(err, ReadLogError::Parse { line, .. } if line == torn_line),
            "{err}"
        );
        assert!(
            err.to_string()
                .starts_with(&format!("{}:{torn_line}: ", path.display())),
            "{err}"
        );
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn missing_file_is_a_clear_error() {
        let err = read_interval_log("/nonexistent/dir/x.hlog").unwrap_err();
        assert!(matches!(err, ReadLogError::Io { .. }));
        assert!(err.to_string().starts_with("/nonexistent/dir/x.hlog: "), "{err}");
        let err = LatencyLogger::start("/nonexistent/dir/x.hlog", LoggerConfig::default())
            .err()
            .unwrap();
        assert!(err.to_string().starts_with("/nonexistent/dir/x.hlog: "), "{err}");
    }
}
