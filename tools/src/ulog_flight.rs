//! A lock-step flight logged straight to ULog: the plant emulator and one autopilot per airframe in
//! one thread, each airframe's records pushed through its own record writer into a
//! [`ULogSink`] (`ap<I>.ulg`), as an autopilot process does. For tests and for run folders made
//! without the running stack.

use crate::lockstep::References;
use autopilot::record::control_step;
use autopilot::{Autopilot, AutopilotConfig};
use ipc_types::record::FlightRecord;
use ipc_types::ulog::{params_of, ULogError, ULogMeta, ULogSink};
use ipc_types::writer::{RecordSink, RecordWriter, WriterError, WriterSummary};
use nalgebra::Vector3;
use plant::{Command, Fleet, PlantConfig};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The ULog file of airframe `i` in a run folder.
pub fn log_file(dir: &Path, airframe: usize) -> PathBuf {
    dir.join(format!("ap{airframe}.ulg"))
}

/// A flight to fly and log.
#[derive(Debug, Clone)]
pub struct LoggedFlight {
    pub plant: PlantConfig,
    pub autopilot: AutopilotConfig,
    pub references: References,
    /// Initial position of each airframe relative to its reference at t = 0 (m, NED).
    pub initial_offsets_m: Vec<Vector3<f64>>,
    pub duration_s: f64,
    /// `sys_name`, `ver_sw`, `scenario`, `gains_preset` of every log (airframe and parameters are
    /// set per airframe).
    pub sys_name: String,
    pub ver_sw: String,
    pub scenario: String,
    pub gains_preset: String,
    /// Ring capacity of each record writer (records) and its poll period.
    pub ring_capacity: usize,
    pub poll: Duration,
}

/// What one airframe did, from the records as the loop made them.
#[derive(Debug, Clone, PartialEq)]
pub struct FlownAirframe {
    pub path: PathBuf,
    /// Records the loop made (one per inner step).
    pub records: u64,
    /// Plant time and position of the last record.
    pub final_t_s: f64,
    pub final_p_ned_m: [f64; 3],
    /// Largest ‖e_P‖ over the records the log keeps at the outer rate (the first of every outer
    /// period), and over all records.
    pub max_err_outer_m: f64,
    pub max_err_all_m: f64,
    pub writer: WriterSummary,
}

/// Why a logged flight failed.
#[derive(Debug)]
pub enum LoggedFlightError {
    Spec(String),
    Params(String),
    Log(ULogError),
    Writer(WriterError),
}

impl std::fmt::Display for LoggedFlightError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spec(m) => write!(f, "flight: {m}"),
            Self::Params(m) => write!(f, "autopilot parameters: {m}"),
            Self::Log(e) => write!(f, "{e}"),
            Self::Writer(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for LoggedFlightError {}

/// The meta of airframe `i`'s log: the flight's strings and the autopilot's configuration as
/// parameters.
pub fn meta(spec: &LoggedFlight, airframe: u32) -> Result<ULogMeta, LoggedFlightError> {
    Ok(ULogMeta {
        sys_name: spec.sys_name.clone(),
        ver_sw: spec.ver_sw.clone(),
        airframe,
        scenario: spec.scenario.clone(),
        gains_preset: spec.gains_preset.clone(),
        params: params_of(&spec.autopilot).map_err(|e| LoggedFlightError::Params(e.to_string()))?,
    })
}

/// Flies `spec`, writing `ap<I>.ulg` into `dir`. `wrap` may wrap each airframe's sink (tests slow
/// it down); pass `|s| s`.
pub fn fly(
    spec: &LoggedFlight,
    dir: &Path,
    wrap: impl Fn(Box<dyn RecordSink>) -> Box<dyn RecordSink>,
) -> Result<Vec<FlownAirframe>, LoggedFlightError> {
    fly_until(spec, dir, wrap, || false)
}

/// [`fly`], ending the flight early (logs closed as at the end) once `stop()` is true, checked
/// every step (a termination request, for `ulog-flight`).
pub fn fly_until(
    spec: &LoggedFlight,
    dir: &Path,
    wrap: impl Fn(Box<dyn RecordSink>) -> Box<dyn RecordSink>,
    stop: impl Fn() -> bool,
) -> Result<Vec<FlownAirframe>, LoggedFlightError> {
    let n = spec.references.len();
    if n == 0 || spec.initial_offsets_m.len() != n {
        return Err(LoggedFlightError::Spec(format!(
            "{n} references and {} initial offsets",
            spec.initial_offsets_m.len()
        )));
    }
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(LoggedFlightError::Spec(format!("duration {} s", spec.duration_s)));
    }
    let rates = spec.autopilot.rates;
    let dt = rates.inner_dt_s();
    let ratio = rates.ratio() as u64;
    let starts: Vec<Vector3<f64>> = (0..n)
        .map(|i| Vector3::from(spec.references.sample(i, 0.0).p_ned) + spec.initial_offsets_m[i])
        .collect();
    let mut fleet = Fleet::new(&spec.plant, &starts, dt);
    let mut aps: Vec<Autopilot> = (0..n)
        .map(|_| Autopilot::new(&spec.autopilot, spec.plant.params))
        .collect();
    let mut txs = Vec::with_capacity(n);
    let mut writers = Vec::with_capacity(n);
    let mut out: Vec<FlownAirframe> = Vec::with_capacity(n);
    for i in 0..n {
        let path = log_file(dir, i);
        let sink = ULogSink::create(&path, &meta(spec, i as u32)?).map_err(LoggedFlightError::Log)?;
        let (tx, w) = RecordWriter::spawn(
            &format!("ulog-{i}"),
            vec![wrap(Box::new(sink))],
            spec.ring_capacity,
            spec.poll,
        )
        .map_err(LoggedFlightError::Writer)?;
        txs.push(tx);
        writers.push(w);
        out.push(FlownAirframe {
            path,
            records: 0,
            final_t_s: f64::NAN,
            final_p_ned_m: [f64::NAN; 3],
            max_err_outer_m: 0.0,
            max_err_all_m: 0.0,
            writer: WriterSummary::default(),
        });
    }
    let steps = (spec.duration_s / dt).round() as u64;
    let mut cmds = vec![Command::default(); n];
    let mut neighbors: Vec<Vector3<f64>> = Vec::with_capacity(n);
    for k in 0..=steps {
        if stop() {
            break;
        }
        let t = fleet.t_s;
        for i in 0..n {
            let a = &fleet.airframes[i];
            let x = a.state;
            neighbors.clear();
            neighbors.extend(
                fleet
                    .airframes
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, b)| b.state.p_ned),
            );
            let r = spec.references.sample(i, t);
            cmds[i] = aps[i].step(&x, &r, &neighbors);
            let rec: FlightRecord = control_step(i as u32, fleet.step_index, t, &x, &r, &aps[i], &a.applied);
            let e = rec.pos_err_m();
            let f = &mut out[i];
            f.records += 1;
            f.final_t_s = t;
            f.final_p_ned_m = rec.p_ned_m;
            f.max_err_all_m = f.max_err_all_m.max(e);
            if k % ratio == 0 {
                f.max_err_outer_m = f.max_err_outer_m.max(e);
            }
            txs[i].push(rec);
        }
        if k < steps {
            fleet.step(&cmds);
        }
    }
    for (i, w) in writers.into_iter().enumerate() {
        out[i].writer = w.finish().map_err(LoggedFlightError::Writer)?;
    }
    Ok(out)
}
