//! The flight logs of a lock-step run: per airframe `ap<I>.ulg` (ULog, every inner step) and
//! `ap<I>.csv` (every `csv_every`-th step), the names and the one record schema
//! (`ipc_types::record::FlightRecord`) of a stack run folder, so that `flight-report` and
//! `plot-flight` read a `sim --log` folder as they read a `tools/run.sh` one.

use super::{SimError, SimSpec};
use autopilot::AutopilotConfig;
use ipc_types::record::FlightRecord;
use ipc_types::ulog::{params_of, ULogMeta, ULogParam, ULogSink};
use ipc_types::writer::{CsvSink, RecordSink};
use plant::PlantConfig;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// `sys_name` of every log the stack writes.
pub const SYS_NAME: &str = "heli-formation";

/// Where a run's logs go and what they say about themselves.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSpec {
    /// Run folder (created if missing).
    pub dir: PathBuf,
    /// Keep every n-th inner step in `ap<I>.csv` (the ULog file keeps every step).
    pub csv_every: u32,
    /// Info messages of the ULog files (`airframe` is set per file).
    pub sys_name: String,
    pub ver_sw: String,
    pub scenario: String,
    pub gains_preset: String,
}

/// The ULog file of airframe `i` in a run folder.
pub fn ulog_path(dir: &Path, airframe: usize) -> PathBuf {
    dir.join(format!("ap{airframe}.ulg"))
}

/// The CSV file of airframe `i` in a run folder.
pub fn csv_path(dir: &Path, airframe: usize) -> PathBuf {
    dir.join(format!("ap{airframe}.csv"))
}

/// The configuration a sim flies with, as one object: the autopilot's fields at the top level (the
/// names an autopilot process logs, `RATES_INNER_HZ`, `GAINS_OUTER_K1V`, ...), the plant's under
/// `plant` (`PLANT_UNCERTAINTY_MASS_BIAS`, ...).
#[derive(Serialize)]
struct SimConfig<'a> {
    #[serde(flatten)]
    autopilot: &'a AutopilotConfig,
    plant: &'a PlantConfig,
}

/// The ULog parameters of a run: the autopilot's and the plant's configuration (`params_of`).
pub fn params(spec: &SimSpec) -> Result<Vec<ULogParam>, ipc_types::ulog::params::ParamsError> {
    params_of(&SimConfig {
        autopilot: &spec.autopilot,
        plant: &spec.plant,
    })
}

/// The meta of airframe `airframe`'s ULog file.
pub fn meta(spec: &SimSpec, log: &LogSpec, airframe: usize) -> Result<ULogMeta, SimError> {
    Ok(ULogMeta {
        sys_name: log.sys_name.clone(),
        ver_sw: log.ver_sw.clone(),
        airframe: airframe as u32,
        scenario: log.scenario.clone(),
        gains_preset: log.gains_preset.clone(),
        params: params(spec).map_err(|source| SimError::Params {
            path: ulog_path(&log.dir, airframe),
            source,
        })?,
    })
}

/// Creates the run folder if missing.
pub fn create_dir(log: &LogSpec) -> Result<(), SimError> {
    std::fs::create_dir_all(&log.dir).map_err(|source| SimError::Log {
        path: log.dir.clone(),
        source,
    })
}

/// Creates airframe `airframe`'s ULog file (definitions, info and parameters written).
pub fn open_ulog(spec: &SimSpec, log: &LogSpec, airframe: usize) -> Result<ULogSink, SimError> {
    ULogSink::create(&ulog_path(&log.dir, airframe), &meta(spec, log, airframe)?).map_err(SimError::ULog)
}

/// Creates airframe `airframe`'s CSV file (header written).
pub fn open_csv(log: &LogSpec, airframe: usize) -> Result<CsvSink, SimError> {
    CsvSink::create(&csv_path(&log.dir, airframe), log.csv_every as u64).map_err(SimError::Csv)
}

/// The sinks of every airframe of `spec`: `[ap<I>.ulg, ap<I>.csv]`, in airframe order.
pub fn open(spec: &SimSpec, log: &LogSpec) -> Result<Vec<Vec<Box<dyn RecordSink>>>, SimError> {
    if log.csv_every == 0 {
        return Err(SimError::Spec("csv_every must be >= 1".into()));
    }
    create_dir(log)?;
    (0..spec.references.len())
        .map(|i| {
            let ulog: Box<dyn RecordSink> = Box::new(open_ulog(spec, log, i)?);
            let csv: Box<dyn RecordSink> = Box::new(open_csv(log, i)?);
            Ok(vec![ulog, csv])
        })
        .collect()
}

/// A sink handing every record to a function, as the loop made it (f64, where the files hold f32 and
/// fixed decimals): `RecordFn(|r| kept.push(*r))` keeps a run in memory for benchmarks of the writers
/// and bit-for-bit comparisons, `RecordFn(|r| tx.push(*r))` feeds a record writer's ring.
pub struct RecordFn<F: FnMut(&FlightRecord) + Send>(pub F);

impl<F: FnMut(&FlightRecord) + Send> RecordSink for RecordFn<F> {
    fn record(&mut self, r: &FlightRecord) -> std::io::Result<()> {
        (self.0)(r);
        Ok(())
    }
    fn dropout(&mut self, _: u64, _: Option<&FlightRecord>, _: &FlightRecord) -> std::io::Result<()> {
        Ok(())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
    fn path(&self) -> &Path {
        Path::new("(a function)")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lockstep::cases;
    use ipc_types::ulog::ParamValue;

    #[test]
    fn parameters_hold_the_autopilot_names_the_sink_needs_and_the_plant_under_plant() {
        let spec = cases::spec(cases::plant_b(), AutopilotConfig::default(), 1, 1.0);
        let p = params(&spec).unwrap();
        let get = |n: &str| p.iter().find(|q| q.name == n).map(|q| q.value);
        assert_eq!(get("RATES_INNER_HZ"), Some(ParamValue::Int32(1000)));
        assert_eq!(get("RATES_OUTER_HZ"), Some(ParamValue::Int32(250)));
        assert_eq!(get("LIMITS_PED_RAD"), Some(ParamValue::Float(0.3)));
        assert_eq!(get("PLANT_UNCERTAINTY_MASS_BIAS"), Some(ParamValue::Float(0.3)));
        assert_eq!(get("PLANT_DISTURBANCE_SCALE"), Some(ParamValue::Float(0.05)));
        assert_eq!(get("PLANT_SUBSTEPS"), Some(ParamValue::Int32(2)));
        let mut names: Vec<&str> = p.iter().map(|q| q.name.as_str()).collect();
        names.dedup();
        assert_eq!(names.len(), p.len(), "no name twice");
    }
}
