//! An autopilot's files in a run folder (`--out DIR`): the flight log `ap<I>.ulg` (every step, PX4's
//! ULog: docs/ulog.md), `ap<I>.csv` (50 Hz, the `ipc_types::record` schema), `autopilot-<I>.hlog`
//! (latency) and, after the loop, `ap<I>-summary.json`. Opened before the real-time set-up, so the
//! writer threads stay SCHED_OTHER; closed after the loop, the summary written whatever the files did.

use super::telemetry::RingTelemetry;
use crate::AutopilotConfig;
use ipc_types::outputs::{OutputSpec, Outputs};
use ipc_types::summary::{self, AutopilotSummary, OutputFailure};
use ipc_types::ulog::{params_of, ULogMeta, ULogSink};
use ipc_types::writer::{CsvSink, RecordSink};
use std::path::{Path, PathBuf};

/// What the flight log names besides the configuration.
#[derive(Debug, Clone)]
pub struct LogInfo {
    /// `ver_sw` (run.sh passes the git revision).
    pub ver_sw: String,
    pub scenario: String,
    /// `gains_preset`: the configuration file, or the law's defaults.
    pub gains_preset: String,
}

/// Why the files could not be opened, or the summary not written.
#[derive(Debug)]
pub struct FilesError {
    pub path: PathBuf,
    pub message: String,
}

impl std::fmt::Display for FilesError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for FilesError {}

fn err(path: &Path, e: impl std::fmt::Display) -> FilesError {
    FilesError {
        path: path.into(),
        message: e.to_string(),
    }
}

/// The open files of one airframe (nothing with no `--out`).
pub struct RunFiles {
    dir: Option<PathBuf>,
    me: usize,
    outputs: Outputs,
}

impl RunFiles {
    /// Opens airframe `me`'s files in `dir` (created if missing) and the writer threads behind them;
    /// returns the telemetry the loop writes through. `comment` heads the latency log.
    pub fn open(
        dir: Option<&Path>,
        me: usize,
        cfg: &AutopilotConfig,
        info: &LogInfo,
        comment: String,
    ) -> Result<(RunFiles, RingTelemetry), FilesError> {
        let (sinks, latency): (Vec<Box<dyn RecordSink>>, _) = match dir {
            None => (Vec::new(), None),
            Some(d) => {
                std::fs::create_dir_all(d).map_err(|e| err(d, e))?;
                let every = (cfg.rates.inner_hz / 50).max(1) as u64;
                let csv = CsvSink::create(&d.join(format!("ap{me}.csv")), every).map_err(|e| err(d, e))?;
                let path = d.join(format!("ap{me}.ulg"));
                let meta = ULogMeta {
                    sys_name: "heli-formation".into(),
                    ver_sw: info.ver_sw.clone(),
                    airframe: me as u32,
                    scenario: info.scenario.clone(),
                    gains_preset: info.gains_preset.clone(),
                    params: params_of(cfg).map_err(|e| err(&path, e))?,
                };
                let ulog = ULogSink::create(&path, &meta).map_err(|e| err(&path, e))?;
                let latency = Some((d.join(format!("autopilot-{me}.hlog")), comment));
                (vec![Box::new(csv), Box::new(ulog)], latency)
            }
        };
        let spec = OutputSpec {
            name: "ap-writer".into(),
            sinks,
            latency,
        };
        let where_ = dir.map_or_else(|| PathBuf::from("(no --out)"), Path::to_path_buf);
        let (outputs, records, latency) = Outputs::start(spec).map_err(|e| err(&where_, e))?;
        let files = RunFiles {
            dir: dir.map(Path::to_path_buf),
            me,
            outputs,
        };
        Ok((files, RingTelemetry { records, latency }))
    }

    /// Closes the files (call after the loop dropped its telemetry), adds what they wrote and any file
    /// that failed to `s`, and writes `ap<I>-summary.json`, also when a file failed.
    pub fn finish(self, s: &mut AutopilotSummary) -> Result<(), FilesError> {
        let (written, finish_err) = match self.outputs.finish() {
            Ok(w) => (w, None),
            Err(e) => (Default::default(), Some(e.to_string())),
        };
        s.latency_records_dropped = written.latency_records_dropped;
        s.flight_log_dropped = written.records.dropped;
        s.output_failures = OutputFailure::collect(&written.records.failed, finish_err);
        if let Some(d) = &self.dir {
            let p = d.join(format!("ap{}-summary.json", self.me));
            summary::write(&p, s).map_err(|e| err(&p, e))?;
        }
        Ok(())
    }
}
