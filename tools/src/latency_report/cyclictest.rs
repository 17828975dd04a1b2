//! Debian's `cyclictest` (rt-tests) as a second wake-up baseline: run it, read its histogram.
//!
//! cyclictest is the reference tool for what the issue calls "a plain periodic loop"; running it
//! beside our own loop shows whether our loop adds anything over it. Its `-h` histogram has 1 µs
//! buckets up to a limit; latencies above the limit are only counted ("overflows"), so they are
//! recorded at the limit, except one at the reported maximum.

use hdrhistogram::Histogram;
use std::fmt;
use std::process::Command;

/// How to run cyclictest: one thread, `-i interval -l loops -h histogram_us -q`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CyclictestOptions {
    /// SCHED_FIFO priority (`-p`); `None` runs it SCHED_OTHER, as our loop falls back to.
    pub priority: Option<i32>,
    pub interval_us: u64,
    pub loops: u64,
    /// CPU to pin the measuring thread to (`-a`).
    pub core: Option<usize>,
    /// mlockall (`-m`).
    pub lock_memory: bool,
    /// Histogram limit (`-h`), µs.
    pub histogram_us: u64,
    /// Hold `/dev/cpu_dma_latency` at 0 while measuring, cyclictest's own default; `false` adds
    /// `--laptop`, so cyclictest measures under the same idle policy as a loop that does not hold it.
    pub cpu_dma_latency_zero: bool,
}

impl CyclictestOptions {
    /// The command-line arguments.
    pub fn args(&self) -> Vec<String> {
        let mut a = vec!["-q".to_string(), "-t".into(), "1".into()];
        if self.lock_memory {
            a.push("-m".into());
        }
        if let Some(p) = self.priority {
            a.extend(["-p".into(), p.to_string()]);
        }
        if let Some(c) = self.core {
            a.extend(["-a".into(), c.to_string()]);
        }
        if !self.cpu_dma_latency_zero {
            a.push("--laptop".into());
        }
        a.extend([
            "-i".into(),
            self.interval_us.to_string(),
            "-l".into(),
            self.loops.to_string(),
            "-h".into(),
            self.histogram_us.to_string(),
        ]);
        a
    }
}

/// What one cyclictest run measured.
#[derive(Debug, Clone)]
pub struct CyclictestResult {
    /// Wake-up latencies in ns (bucket floors; overflows at the limit, one at the maximum).
    pub hist: Histogram<u64>,
    pub overflows: u64,
    pub min_us: u64,
    pub avg_us: u64,
    pub max_us: u64,
}

/// Why cyclictest gave no result.
#[derive(Debug)]
pub enum CyclictestError {
    /// Not installed (`cyclictest` not on PATH).
    NotFound,
    /// It ran but exited with an error.
    Failed { status: String, stderr: String },
    /// Its output has a line we cannot read.
    Parse { line: usize, text: String },
    /// Its output has no histogram (it was not run with `-h`).
    NoHistogram,
}

impl fmt::Display for CyclictestError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotFound => write!(f, "cyclictest not found on PATH (Debian package rt-tests)"),
            Self::Failed { status, stderr } => write!(f, "cyclictest failed ({status}): {}", stderr.trim()),
            Self::Parse { line, text } => write!(f, "cyclictest output line {line} not understood: {text:?}"),
            Self::NoHistogram => write!(f, "cyclictest output has no \"# Histogram\" section (was -h given?)"),
        }
    }
}

impl std::error::Error for CyclictestError {}

/// Runs cyclictest and reads its histogram (takes `loops × interval_us`).
pub fn run(opts: &CyclictestOptions) -> Result<CyclictestResult, CyclictestError> {
    let out = Command::new("cyclictest")
        .args(opts.args())
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => CyclictestError::NotFound,
            _ => CyclictestError::Failed {
                status: "not started".into(),
                stderr: e.to_string(),
            },
        })?;
    if !out.status.success() {
        return Err(CyclictestError::Failed {
            status: out.status.to_string(),
            stderr: String::from_utf8_lossy(&out.stderr).into_owned(),
        });
    }
    parse(&String::from_utf8_lossy(&out.stdout), opts.histogram_us)
}

/// Reads the output of `cyclictest -q -t 1 -h LIMIT`.
pub fn parse(output: &str, histogram_us: u64) -> Result<CyclictestResult, CyclictestError> {
    let mut hist = Histogram::<u64>::new(3).expect("3 significant digits is valid");
    let (mut overflows, mut min_us, mut avg_us, mut max_us) = (0, 0, 0, 0);
    let mut saw_histogram = false;
    for (i, line) in output.lines().enumerate() {
        let bad = || CyclictestError::Parse {
            line: i + 1,
            text: line.to_string(),
        };
        let num = |s: &str| s.trim().parse::<u64>().map_err(|_| bad());
        if let Some(rest) = line.strip_prefix("# ") {
            if let Some(v) = rest.strip_prefix("Histogram Overflows:") {
                overflows = num(v)?;
            } else if let Some(v) = rest.strip_prefix("Min Latencies:") {
                min_us = num(v)?;
            } else if let Some(v) = rest.strip_prefix("Avg Latencies:") {
                avg_us = num(v)?;
            } else if let Some(v) = rest.strip_prefix("Max Latencies:") {
                max_us = num(v)?;
            } else if rest.starts_with("Histogram") {
                saw_histogram = true;
            }
            continue;
        }
        if line.trim().is_empty() {
            continue;
        }
        let mut cols = line.split_whitespace();
        let (Some(bucket), Some(count), None) = (cols.next(), cols.next(), cols.next()) else {
            return Err(bad());
        };
        let (bucket, count) = (num(bucket)?, num(count)?);
        if count > 0 {
            hist.record_n(bucket * 1000, count).map_err(|_| bad())?;
        }
    }
    if !saw_histogram {
        return Err(CyclictestError::NoHistogram);
    }
    if overflows > 0 {
        let limit_ns = histogram_us * 1000;
        if max_us > histogram_us {
            hist.record_n(limit_ns, overflows - 1).expect("auto-resizing histogram");
            hist.record(max_us * 1000).expect("auto-resizing histogram");
        } else {
            hist.record_n(limit_ns, overflows).expect("auto-resizing histogram");
        }
    }
    Ok(CyclictestResult {
        hist,
        overflows,
        min_us,
        avg_us,
        max_us,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const OUTPUT: &str = "# /dev/cpu_dma_latency set to 0us\n# Histogram\n000000 000000\n000001 000003\n\
        000002 000005\n000003 000001\n# Total: 000000010\n# Min Latencies: 00001\n# Avg Latencies: 00040\n\
        # Max Latencies: 12930\n# Histogram Overflows: 00002\n# Histogram Overflow at cycle number:\n\
        # Thread 0: 00004 00007\n";

    #[test]
    fn reads_buckets_and_overflows() {
        let r = parse(OUTPUT, 4).unwrap();
        assert_eq!((r.overflows, r.min_us, r.avg_us, r.max_us), (2, 1, 40, 12930));
        assert_eq!(r.hist.len(), 11);
        assert_eq!(r.hist.count_at(1000), 3);
        assert_eq!(r.hist.count_at(2000), 5);
        assert_eq!(r.hist.count_at(4000), 1, "one overflow at the limit");
        assert!(r.hist.max().abs_diff(12_930_000) <= 12_930, "one at the maximum");
    }

    #[test]
    fn bad_lines_are_named() {
        let err = parse("# Histogram\n000001 abc\n", 10).unwrap_err();
        assert!(matches!(err, CyclictestError::Parse { line: 2, .. }), "{err}");
        let err = parse("T: 0 ( 123) P:80 I:1000 C: 10 Min: 1 Act: 2 Avg: 3 Max: 4\n", 10).unwrap_err();
        assert!(err.to_string().contains("line 1"), "{err}");
        assert!(parse("", 10).unwrap_err().to_string().contains("no \"# Histogram\""));
    }

    #[test]
    fn args_follow_the_options() {
        let o = CyclictestOptions {
            priority: Some(80),
            interval_us: 1000,
            loops: 5000,
            core: Some(1),
            lock_memory: true,
            histogram_us: 10_000,
            cpu_dma_latency_zero: true,
        };
        assert_eq!(o.args().join(" "), "-q -t 1 -m -p 80 -a 1 -i 1000 -l 5000 -h 10000");
        let o = CyclictestOptions {
            priority: None,
            core: None,
            lock_memory: false,
            cpu_dma_latency_zero: false,
            ..o
        };
        assert_eq!(o.args().join(" "), "-q -t 1 --laptop -i 1000 -l 5000 -h 10000");
    }
}
