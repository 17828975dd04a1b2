//! The record writer: flight records leave a real-time loop through a lock-free ring to a writer thread.
//!
//! The loop holds a [`RecordTx`], whose [`RecordTx::push`] is one wait-free write into a preallocated
//! single-producer single-consumer ring (`rtrb`): no allocation, no lock, no system call, and no wake-up
//! of another thread (the writer is never blocked on the ring, so nothing has to be woken: a blocked
//! crossbeam receiver, by contrast, makes every send take the channel's waker mutex and a futex wake).
//! A full ring drops the record and counts it.
//!
//! The writer thread (SCHED_OTHER) polls the ring every `poll` period, hands every record to each of
//! its [`RecordSink`]s (a CSV file, a ULog file), tells them of records the loop had to drop (a ULog
//! sink writes a dropout message with the gap's duration), and flushes them after each poll, so a crash
//! loses at most one poll period of records. [`RecordWriter::finish`] drains what is left and closes the
//! sinks.

use crate::record::{FlightRecord, CSV_HEADER};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Where a writer thread puts records.
pub trait RecordSink: Send {
    /// Writes one record.
    fn record(&mut self, r: &FlightRecord) -> std::io::Result<()>;
    /// The loop dropped `lost` records (ring full) just before `next`; `since` is the last record
    /// written before the gap, if any. Records dropped after the last record that fitted are counted
    /// in [`WriterSummary::dropped`] but reported to no sink (nothing follows them).
    fn dropout(&mut self, lost: u64, since: Option<&FlightRecord>, next: &FlightRecord) -> std::io::Result<()>;
    /// Pushes what is buffered to the file (after every poll).
    fn flush(&mut self) -> std::io::Result<()>;
    /// The file this sink writes, for messages.
    fn path(&self) -> &Path;
    /// A write to this sink failed: it gets nothing more, and must not close its file as if it were
    /// complete (a ULog sink leaves it unclosed, so readers see it cut).
    fn abandon(&mut self) {}
}

/// A record in the ring, with the number of records dropped just before it.
struct Entry {
    r: FlightRecord,
    lost_before: u64,
}

/// The real-time side of a record writer.
pub struct RecordTx {
    tx: rtrb::Producer<Entry>,
    dropped: Arc<AtomicU64>,
    /// Drops since the last record that made it into the ring.
    pending_lost: u64,
}

impl RecordTx {
    /// Queues `r` for the writer. Wait-free; returns false (and counts it) when the ring is full. The
    /// next record that fits carries the count, so the sinks learn exactly where the gap was.
    pub fn push(&mut self, r: FlightRecord) -> bool {
        match self.tx.push(Entry {
            r,
            lost_before: self.pending_lost,
        }) {
            Ok(()) => {
                self.pending_lost = 0;
                true
            }
            Err(_) => {
                self.pending_lost += 1;
                self.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records dropped so far because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// Why a record writer failed.
#[derive(Debug)]
pub enum WriterError {
    /// Writing to a sink's file failed.
    Io { path: PathBuf, source: std::io::Error },
    /// The writer thread could not be started.
    Spawn(std::io::Error),
    /// The writer thread panicked.
    Panicked,
}

impl std::fmt::Display for WriterError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Spawn(e) => write!(f, "record writer thread: {e}"),
            Self::Panicked => write!(f, "record writer thread panicked"),
        }
    }
}

impl std::error::Error for WriterError {}

/// What a writer did.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct WriterSummary {
    /// Records handed to the sinks.
    pub written: u64,
    /// Records the loop dropped (ring full).
    pub dropped: u64,
    /// Gaps reported to the sinks.
    pub dropouts: u64,
    /// Sinks that failed and were abandoned (their file, and the error): the others kept writing.
    pub failed: Vec<(PathBuf, String)>,
}

/// The writer thread.
pub struct RecordWriter {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<Result<WriterSummary, WriterError>>>,
}

impl RecordWriter {
    /// Starts a writer thread named `name` polling a ring of `capacity` records every `poll` into
    /// `sinks`. The thread runs SCHED_OTHER, whatever the caller's policy.
    pub fn spawn(
        name: &str,
        sinks: Vec<Box<dyn RecordSink>>,
        capacity: usize,
        poll: Duration,
    ) -> Result<(RecordTx, RecordWriter), WriterError> {
        let (tx, rx) = rtrb::RingBuffer::new(capacity.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (d, s) = (dropped.clone(), stop.clone());
        let handle = std::thread::Builder::new()
            .name(name.into())
            .stack_size(256 * 1024)
            .spawn(move || {
                let _ = crate::rt::run_as_normal_thread();
                drain_loop(rx, sinks, &d, &s, poll)
            })
            .map_err(WriterError::Spawn)?;
        Ok((
            RecordTx {
                tx,
                dropped,
                pending_lost: 0,
            },
            RecordWriter {
                stop,
                handle: Some(handle),
            },
        ))
    }

    /// Stops the thread after it has written every queued record, and closes the sinks. Sinks that
    /// failed are listed in [`WriterSummary::failed`]; the error is only for the thread itself.
    pub fn finish(mut self) -> Result<WriterSummary, WriterError> {
        self.stop.store(true, Ordering::Release);
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| WriterError::Panicked)?,
            None => Ok(WriterSummary::default()),
        }
    }
}

impl Drop for RecordWriter {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

fn drain_loop(
    mut rx: rtrb::Consumer<Entry>,
    mut sinks: Vec<Box<dyn RecordSink>>,
    dropped: &AtomicU64,
    stop: &AtomicBool,
    poll: Duration,
) -> Result<WriterSummary, WriterError> {
    let mut sum = WriterSummary::default();
    let mut last: Option<FlightRecord> = None;
    // A sink whose write fails is abandoned (told so, then given nothing more); the others go on, so
    // one full disk or bad file does not cost the rest of the records.
    let mut alive = vec![true; sinks.len()];
    let fail = |s: &mut Box<dyn RecordSink>, e: std::io::Error, sum: &mut WriterSummary| {
        s.abandon();
        sum.failed.push((s.path().to_path_buf(), e.to_string()));
    };
    loop {
        // Read the stop flag before draining: whatever was pushed before it was set is written.
        let stopping = stop.load(Ordering::Acquire);
        while let Ok(Entry { r, lost_before: lost }) = rx.pop() {
            if lost > 0 {
                sum.dropped += lost;
                sum.dropouts += 1;
            }
            for (k, s) in sinks.iter_mut().enumerate() {
                if !alive[k] {
                    continue;
                }
                let res = if lost > 0 {
                    s.dropout(lost, last.as_ref(), &r).and_then(|_| s.record(&r))
                } else {
                    s.record(&r)
                };
                if let Err(e) = res {
                    fail(s, e, &mut sum);
                    alive[k] = false;
                }
            }
            sum.written += 1;
            last = Some(r);
        }
        for (k, s) in sinks.iter_mut().enumerate() {
            if alive[k] {
                if let Err(e) = s.flush() {
                    fail(s, e, &mut sum);
                    alive[k] = false;
                }
            }
        }
        if stopping {
            sum.dropped = dropped.load(Ordering::Relaxed);
            return Ok(sum);
        }
        std::thread::sleep(poll);
    }
}

/// A thread that polls a lock-free ring of `T` (events, for example) every `poll` and hands each item
/// to `f`, so a real-time loop can report things without printing or locking.
pub struct Drain {
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Drain {
    /// Starts the thread; the loop pushes into the returned producer (wait-free).
    pub fn spawn<T: Send + 'static>(
        name: &str,
        capacity: usize,
        poll: Duration,
        mut f: impl FnMut(T) + Send + 'static,
    ) -> Result<(rtrb::Producer<T>, Drain), WriterError> {
        let (tx, mut rx) = rtrb::RingBuffer::new(capacity.max(1));
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let handle = std::thread::Builder::new()
            .name(name.into())
            .stack_size(256 * 1024)
            .spawn(move || {
                let _ = crate::rt::run_as_normal_thread();
                loop {
                    let stopping = s.load(Ordering::Acquire);
                    while let Ok(x) = rx.pop() {
                        f(x);
                    }
                    if stopping {
                        return;
                    }
                    std::thread::sleep(poll);
                }
            })
            .map_err(WriterError::Spawn)?;
        Ok((
            tx,
            Drain {
                stop,
                handle: Some(handle),
            },
        ))
    }

    /// Stops the thread after it has handled everything pushed so far.
    pub fn finish(mut self) -> Result<(), WriterError> {
        self.stop.store(true, Ordering::Release);
        match self.handle.take() {
            Some(h) => h.join().map_err(|_| WriterError::Panicked),
            None => Ok(()),
        }
    }
}

impl Drop for Drain {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// A CSV file of [`FlightRecord`]s ([`CSV_HEADER`] columns), keeping every `every`-th record.
pub struct CsvSink {
    out: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    every: u64,
    seen: u64,
}

impl CsvSink {
    /// Creates `path` and writes the header.
    pub fn create(path: &Path, every: u64) -> Result<Self, WriterError> {
        let io = |e| WriterError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let f = std::fs::File::create(path).map_err(io)?;
        let mut out = std::io::BufWriter::new(f);
        writeln!(out, "{CSV_HEADER}").map_err(io)?;
        Ok(Self {
            out,
            path: path.to_path_buf(),
            every: every.max(1),
            seen: 0,
        })
    }
}

impl RecordSink for CsvSink {
    fn record(&mut self, r: &FlightRecord) -> std::io::Result<()> {
        let keep = self.seen.is_multiple_of(self.every);
        self.seen += 1;
        if keep {
            r.write_csv(&mut self.out)?;
        }
        Ok(())
    }

    fn dropout(&mut self, _lost: u64, _since: Option<&FlightRecord>, _next: &FlightRecord) -> std::io::Result<()> {
        Ok(())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// A sink that keeps what it is given, optionally slowly.
    struct Keep {
        got: Arc<Mutex<Vec<(u64, u64)>>>,
        path: PathBuf,
        delay: Duration,
    }

    impl RecordSink for Keep {
        fn record(&mut self, r: &FlightRecord) -> std::io::Result<()> {
            std::thread::sleep(self.delay);
            self.got.lock().unwrap().push((r.step_index, 0));
            Ok(())
        }
        fn dropout(&mut self, lost: u64, _since: Option<&FlightRecord>, next: &FlightRecord) -> std::io::Result<()> {
            self.got.lock().unwrap().push((next.step_index, lost));
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
        fn path(&self) -> &Path {
            &self.path
        }
    }

    fn rec(k: u64) -> FlightRecord {
        FlightRecord {
            step_index: k,
            ..FlightRecord::default()
        }
    }

    #[test]
    fn every_pushed_record_is_written_in_order_by_finish() {
        let got = Arc::new(Mutex::new(Vec::new()));
        let sink = Keep {
            got: got.clone(),
            path: "keep".into(),
            delay: Duration::ZERO,
        };
        let (mut tx, w) =
            RecordWriter::spawn("t-writer", vec![Box::new(sink)], 4096, Duration::from_millis(1)).unwrap();
        for k in 0..1000 {
            assert!(tx.push(rec(k)));
        }
        let s = w.finish().unwrap();
        assert_eq!((s.written, s.dropped, s.dropouts), (1000, 0, 0));
        let got = got.lock().unwrap();
        assert!(got
            .iter()
            .enumerate()
            .all(|(i, (k, lost))| *k == i as u64 && *lost == 0));
    }

    /// A writer slower than the loop: the loop never waits, the ring drops, and the sink is told where.
    #[test]
    fn a_slow_sink_gets_dropouts_and_the_loop_does_not_wait() {
        let got = Arc::new(Mutex::new(Vec::new()));
        let sink = Keep {
            got: got.clone(),
            path: "slow".into(),
            delay: Duration::from_millis(2),
        };
        let (mut tx, w) = RecordWriter::spawn("t-slow", vec![Box::new(sink)], 8, Duration::from_millis(1)).unwrap();
        let mut refused = 0;
        for k in 0..200 {
            if !tx.push(rec(k)) {
                refused += 1;
            }
        }
        assert!(refused > 0, "a ring of 8 took 200 records at once");
        // One more record once there is room, so the gap before it is reported too (bounded wait).
        let mut tries = 0;
        while !tx.push(rec(200)) {
            refused += 1;
            tries += 1;
            assert!(tries < 10_000, "the writer never made room");
            std::thread::sleep(Duration::from_millis(1));
        }
        assert_eq!(tx.dropped(), refused);
        let s = w.finish().unwrap();
        assert_eq!(s.written + s.dropped, 201 + tries);
        let got = got.lock().unwrap();
        let lost: u64 = got.iter().map(|(_, l)| l).sum();
        assert_eq!(lost, refused, "every dropped record is reported in a dropout");
        assert!(s.dropouts >= 1);
    }

    /// A sink that fails from its `fail_at`-th record on, and says whether it was abandoned.
    struct Failing {
        fail_at: u64,
        seen: u64,
        abandoned: Arc<Mutex<bool>>,
        path: PathBuf,
    }

    impl RecordSink for Failing {
        fn record(&mut self, _r: &FlightRecord) -> std::io::Result<()> {
            assert!(!*self.abandoned.lock().unwrap(), "written to after it failed");
            self.seen += 1;
            if self.seen >= self.fail_at {
                return Err(std::io::Error::other("disk full"));
            }
            Ok(())
        }
        fn dropout(&mut self, _l: u64, _s: Option<&FlightRecord>, _n: &FlightRecord) -> std::io::Result<()> {
            Ok(())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
        fn path(&self) -> &Path {
            &self.path
        }
        fn abandon(&mut self) {
            *self.abandoned.lock().unwrap() = true;
        }
    }

    #[test]
    fn a_failing_sink_is_abandoned_and_the_others_keep_everything() {
        let got = Arc::new(Mutex::new(Vec::new()));
        let abandoned = Arc::new(Mutex::new(false));
        let good = Keep {
            got: got.clone(),
            path: "good".into(),
            delay: Duration::ZERO,
        };
        let bad = Failing {
            fail_at: 10,
            seen: 0,
            abandoned: abandoned.clone(),
            path: "bad.ulg".into(),
        };
        let sinks: Vec<Box<dyn RecordSink>> = vec![Box::new(bad), Box::new(good)];
        let (mut tx, w) = RecordWriter::spawn("t-fail", sinks, 1024, Duration::from_millis(1)).unwrap();
        for k in 0..100 {
            tx.push(rec(k));
        }
        let s = w.finish().unwrap();
        assert_eq!(s.written, 100);
        assert_eq!(got.lock().unwrap().len(), 100, "the good sink lost nothing");
        assert!(*abandoned.lock().unwrap());
        assert_eq!(s.failed.len(), 1);
        assert!(
            s.failed[0].0.ends_with("bad.ulg") && s.failed[0].1.contains("disk full"),
            "{:?}",
            s.failed
        );
    }

    #[test]
    fn the_csv_sink_keeps_every_nth_record_under_the_header() {
        let dir = std::env::temp_dir().join(format!("ipc-writer-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.csv");
        let sink = CsvSink::create(&p, 10).unwrap();
        let (mut tx, w) = RecordWriter::spawn("t-csv", vec![Box::new(sink)], 128, Duration::from_millis(1)).unwrap();
        for k in 0..95 {
            tx.push(rec(k));
        }
        w.finish().unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(lines.len(), 1 + 10, "records 0, 10, ..., 90");
        assert!(lines[2].split(',').nth(5) == Some("10"), "{}", lines[2]);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_unwritable_file_is_an_error_naming_it() {
        let e = CsvSink::create(Path::new("/nonexistent-dir/x.csv"), 1).err().unwrap();
        assert!(e.to_string().contains("/nonexistent-dir/x.csv"), "{e}");
    }
}
