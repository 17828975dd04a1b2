//! The files of a run folder and what they hold. The one place where their names are set.
//!
//! | file | written by | metrics (tags) |
//! |---|---|---|
//! | `autopilot-<I>.hlog` | autopilot of airframe I | wake_lateness, inner_compute, outer_compute, state_age, deadline_miss |
//! | `plant.hlog` | plant | plant_step, plant_wake_lateness, sense_to_actuate |
//! | `baseline-periodic.hlog` | `baseline-periodic` | wake_lateness (plain loop, same rate/priority/core) |
//! | `baseline-periodic-in-flight.hlog` | `baseline-periodic`, run during the flight | wake_lateness (the same loop beside the stack) |
//! | `cyclictest.hlog` | `baseline-periodic` (when cyclictest is installed) | wake_lateness |
//! | `baseline-udp.hlog` | `baseline-udp` | sense_to_actuate over UDP loopback |
//!
//! A plant may also write `sense_to_actuate` split per airframe as tags `sense_to_actuate.<I>`;
//! those are grouped under airframe I.

use hdrhistogram::Histogram;
use ipc_types::latency::{read_interval_log, ReadLogError};
use std::fmt;
use std::path::{Path, PathBuf};

/// Plain periodic-loop baseline.
pub const BASELINE_PERIODIC: &str = "baseline-periodic.hlog";
/// The same plain loop, run beside the stack during the flight (same window of host noise).
pub const BASELINE_IN_FLIGHT: &str = "baseline-periodic-in-flight.hlog";
/// cyclictest's histogram, converted to an interval log.
pub const CYCLICTEST: &str = "cyclictest.hlog";
/// UDP loopback sense-to-actuate baseline.
pub const BASELINE_UDP: &str = "baseline-udp.hlog";
/// The plant's log.
pub const PLANT: &str = "plant.hlog";
/// The report's outputs.
pub const REPORT_JSON: &str = "latency.json";
pub const REPORT_PNG: &str = "latency.png";

/// The log file of airframe `airframe`'s autopilot.
pub fn autopilot_file(airframe: u32) -> String {
    format!("autopilot-{airframe}.hlog")
}

/// Who wrote a series.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Source {
    Autopilot(u32),
    Plant,
    BaselinePeriodic,
    BaselineInFlight,
    Cyclictest,
    BaselineUdp,
    /// Any other `*.hlog` in the folder, by file stem.
    Other(String),
}

impl Source {
    /// The source a file name stands for (`None` for files that are not `.hlog`).
    pub fn from_file_name(name: &str) -> Option<Source> {
        let stem = name.strip_suffix(".hlog")?;
        Some(match name {
            PLANT => Source::Plant,
            BASELINE_PERIODIC => Source::BaselinePeriodic,
            BASELINE_IN_FLIGHT => Source::BaselineInFlight,
            CYCLICTEST => Source::Cyclictest,
            BASELINE_UDP => Source::BaselineUdp,
            _ => match stem.strip_prefix("autopilot-").and_then(|i| i.parse().ok()) {
                Some(i) => Source::Autopilot(i),
                None => Source::Other(stem.to_string()),
            },
        })
    }

    /// True for the flight stack's own processes (autopilots and plant); other `*.hlog` files
    /// of the folder are listed in the table but never taken for the stack or a baseline.
    pub fn is_stack(&self) -> bool {
        matches!(self, Source::Autopilot(_) | Source::Plant)
    }

    /// True for the baselines.
    pub fn is_baseline(&self) -> bool {
        matches!(
            self,
            Source::BaselinePeriodic | Source::BaselineInFlight | Source::Cyclictest | Source::BaselineUdp
        )
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Source::Autopilot(i) => write!(f, "autopilot-{i}"),
            Source::Plant => write!(f, "plant"),
            Source::BaselinePeriodic => write!(f, "baseline-periodic"),
            Source::BaselineInFlight => write!(f, "baseline-in-flight"),
            Source::Cyclictest => write!(f, "cyclictest"),
            Source::BaselineUdp => write!(f, "baseline-udp"),
            Source::Other(s) => write!(f, "{s}"),
        }
    }
}

/// One metric of one source, all intervals merged.
#[derive(Debug, Clone)]
pub struct Series {
    pub source: Source,
    /// Airframe the series is about, when there is one (autopilot I, or a plant tag `name.I`).
    pub airframe: Option<u32>,
    pub metric: String,
    pub hist: Histogram<u64>,
}

/// Every series of a run folder.
#[derive(Debug, Clone)]
pub struct RunData {
    pub dir: PathBuf,
    pub series: Vec<Series>,
}

/// Why a run folder could not be read.
#[derive(Debug)]
pub enum RunDirError {
    /// The folder could not be listed.
    Dir { path: PathBuf, source: std::io::Error },
    /// The folder has no `*.hlog` file.
    NoLogs { path: PathBuf },
    /// A log could not be read (the error names the file and line).
    Log(ReadLogError),
}

impl fmt::Display for RunDirError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Dir { path, source } => write!(f, "{}: {source}", path.display()),
            Self::NoLogs { path } => write!(f, "{}: no *.hlog latency log in this folder", path.display()),
            Self::Log(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunDirError {}

impl RunData {
    /// Reads every `*.hlog` of `dir`.
    pub fn load(dir: &Path) -> Result<RunData, RunDirError> {
        let entries = std::fs::read_dir(dir).map_err(|source| RunDirError::Dir {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut files: Vec<(Source, PathBuf)> = Vec::new();
        for entry in entries {
            let entry = entry.map_err(|source| RunDirError::Dir {
                path: dir.to_path_buf(),
                source,
            })?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(source) = Source::from_file_name(&name) {
                files.push((source, entry.path()));
            }
        }
        if files.is_empty() {
            return Err(RunDirError::NoLogs {
                path: dir.to_path_buf(),
            });
        }
        files.sort();
        let mut data = RunData {
            dir: dir.to_path_buf(),
            series: Vec::new(),
        };
        for (source, path) in files {
            data.add_file(source, &path)?;
        }
        Ok(data)
    }

    /// Adds the series of one log file (also used for baselines kept outside the run folder).
    pub fn add_file(&mut self, source: Source, path: &Path) -> Result<(), RunDirError> {
        for (tag, hist) in read_interval_log(path).map_err(RunDirError::Log)? {
            let (metric, tag_airframe) = match tag.rsplit_once('.') {
                Some((m, i)) if i.parse::<u32>().is_ok() => (m.to_string(), i.parse().ok()),
                _ => (tag, None),
            };
            let airframe = match source {
                Source::Autopilot(i) => Some(i),
                _ => tag_airframe,
            };
            self.series.push(Series {
                source: source.clone(),
                airframe,
                metric,
                hist,
            });
        }
        Ok(())
    }

    /// All series of `metric` whose source satisfies `pick`, merged; `None` when there is none.
    pub fn merged(&self, metric: &str, pick: impl Fn(&Source) -> bool) -> Option<Histogram<u64>> {
        let mut out: Option<Histogram<u64>> = None;
        for s in self.series.iter().filter(|s| s.metric == metric && pick(&s.source)) {
            match &mut out {
                None => {
                    let mut h = s.hist.clone();
                    h.auto(true);
                    out = Some(h);
                }
                // Both are auto-resizing histograms of the same precision: adding cannot fail.
                Some(h) => h.add(&s.hist).expect("auto-resizing histograms add"),
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_map_to_sources() {
        assert_eq!(Source::from_file_name("autopilot-3.hlog"), Some(Source::Autopilot(3)));
        assert_eq!(Source::from_file_name(&autopilot_file(12)), Some(Source::Autopilot(12)));
        assert_eq!(Source::from_file_name("plant.hlog"), Some(Source::Plant));
        assert_eq!(Source::from_file_name("baseline-udp.hlog"), Some(Source::BaselineUdp));
        assert_eq!(
            Source::from_file_name("autopilot-x.hlog"),
            Some(Source::Other("autopilot-x".into()))
        );
        assert_eq!(Source::from_file_name("summary.json"), None);
    }

    #[test]
    fn loads_what_the_loggers_write() {
        use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId};
        let dir = std::env::temp_dir().join(format!("latency-run-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (file, metric, values) in [
            (autopilot_file(2), MetricId::WakeLateness, vec![10_000u64, 20_000]),
            (PLANT.to_string(), MetricId::PlantStep, vec![5_000]),
            (
                BASELINE_UDP.to_string(),
                MetricId::SenseToActuate,
                vec![40_000, 50_000, 60_000],
            ),
        ] {
            let (logger, mut rec) = LatencyLogger::start(dir.join(&file), LoggerConfig::default()).unwrap();
            for v in values {
                assert!(rec.record(metric, v));
            }
            logger.stop().unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "not a log").unwrap();
        let data = RunData::load(&dir).unwrap();
        let got: Vec<(Source, Option<u32>, &str, u64)> = data
            .series
            .iter()
            .map(|s| (s.source.clone(), s.airframe, s.metric.as_str(), s.hist.len()))
            .collect();
        assert_eq!(
            got,
            [
                (Source::Autopilot(2), Some(2), "wake_lateness", 2),
                (Source::Plant, None, "plant_step", 1),
                (Source::BaselineUdp, None, "sense_to_actuate", 3),
            ]
        );
        assert_eq!(data.merged("sense_to_actuate", |s| s.is_stack()).map(|h| h.len()), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn empty_or_missing_folder_is_a_clear_error() {
        let err = RunData::load(Path::new("/nonexistent/run")).unwrap_err();
        assert!(err.to_string().starts_with("/nonexistent/run: "), "{err}");
        let dir = std::env::temp_dir().join(format!("latency-empty-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let err = RunData::load(&dir).unwrap_err();
        assert!(matches!(err, RunDirError::NoLogs { .. }), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
