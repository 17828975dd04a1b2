//! Deterministic lock-step flight of N airframes: the plant emulator and one autopilot per airframe in
//! one thread, the plant advancing one inner period per autopilot step. No clock is read, so two runs
//! with the same inputs give bit-identical logs, and the run goes as fast as the CPU allows.
//!
//! Each step's flight record (`autopilot::record::control_step`, the schema every flight file of the
//! stack shares) goes to the run's sinks in this thread: [`logs`] opens the ULog and CSV files of a
//! run folder, [`run_with`] takes any sinks (a record writer's ring, for one).

pub mod args;
pub mod logs;
mod text;

use autopilot::record::control_step;
use autopilot::tracking::{TrackingStats, TrackingSummary};
use autopilot::{Autopilot, AutopilotConfig, Quintic};
use ipc_types::process::{Classified, Exit};
use ipc_types::writer::RecordSink;
use ipc_types::{Plan, RefPoint, Reference};
pub use logs::LogSpec;
use nalgebra::Vector3;
use plant::kinematics::tilt;
use plant::{Command, Fleet, PlantConfig};
use serde::Serialize;
use std::path::{Path, PathBuf};
pub use text::report_text;

/// Where the airframes' references come from.
#[derive(Debug, Clone)]
pub enum References {
    /// Analytic rest-to-rest quintics, one per airframe.
    Quintics(Vec<Quintic>),
    /// A planner's plan, one trajectory per airframe.
    Plan(Plan),
}

impl References {
    /// Number of airframes.
    pub fn len(&self) -> usize {
        match self {
            Self::Quintics(q) => q.len(),
            Self::Plan(p) => p.trajectories.len(),
        }
    }

    /// True if there are no airframes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Airframe `i`'s reference at `t_s`.
    pub fn sample(&self, i: usize, t_s: f64) -> RefPoint {
        match self {
            Self::Quintics(q) => q[i].sample(t_s),
            Self::Plan(p) => p.trajectories[i].sample(t_s),
        }
    }

    /// The latest end time over all airframes (s).
    pub fn end_time_s(&self) -> f64 {
        match self {
            Self::Quintics(q) => q.iter().map(|r| r.end_time_s()).fold(0.0, f64::max),
            Self::Plan(p) => p.trajectories.iter().map(|r| r.end_time_s()).fold(0.0, f64::max),
        }
    }
}

/// A lock-step simulation to run.
#[derive(Debug, Clone)]
pub struct SimSpec {
    pub plant: PlantConfig,
    pub autopilot: AutopilotConfig,
    pub references: References,
    /// Initial position of each airframe relative to its reference at t = 0 (m, NED).
    pub initial_offsets_m: Vec<Vector3<f64>>,
    /// Run length (s).
    pub duration_s: f64,
    /// Start (s) of the named second window, `after_transient`, which leaves the initial
    /// transient out; the top-level figures cover the whole flight.
    pub transient_s: f64,
    /// Flight logs to write (`ap<I>.ulg`, `ap<I>.csv`), if any ([`run`], [`run_until`]).
    pub log: Option<LogSpec>,
}

/// Figures of one airframe's flight. Tracking figures and reversal counts cover the whole flight;
/// `after_transient` repeats them for `t ≥ transient_s`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AirframeReport {
    pub airframe: usize,
    /// Largest ‖e_P‖ (m), and when (s).
    pub max_pos_err_m: f64,
    pub max_pos_err_t_s: f64,
    /// RMS of ‖e_P‖ (m).
    pub rms_pos_err_m: f64,
    /// ‖e_P‖ at the end of the run (m).
    pub final_pos_err_m: f64,
    /// Last time ‖e_P‖∞ exceeded 1 cm (s); 0 if it never did.
    pub settle_time_s: f64,
    /// Largest |Θ_d - Θ| per axis [φ, θ, ψ] (rad); Θ_d is the outer loop's output.
    pub max_att_err_rad: [f64; 3],
    /// Largest tilt of the thrust axis from vertical over the run (deg).
    pub max_tilt_deg: f64,
    /// Largest |φ|, |θ|, |ψ| over the run (rad), for the attitude bounds of eq. 5.
    pub max_abs_attitude_rad: [f64; 3],
    /// Largest demanded |command| per channel [col, lon, lat, ped] before saturation (rad).
    pub peak_cmd: [f64; 4],
    /// Fraction of steps each channel's demand exceeded its actuator limit.
    pub saturated_fraction: [f64; 4],
    /// Sign changes of Δu per second per channel.
    pub cmd_reversals_per_s: [f64; 4],
    /// Reversals per second that move the command back by more than 1 % of its default actuator
    /// limit (a zig-zag count with hysteresis of 1.5 mrad for col/lon/lat, 3 mrad for ped, whatever
    /// the run's limits): the sub-milliradian dither of the literal count removed.
    pub cmd_reversals_1pct_per_s: [f64; 4],
    /// The same for `t ≥ transient_s`; absent if the run ended before.
    pub after_transient: Option<WindowReport>,
    /// True if the flight was stopped: non-finite state, ‖e_P‖ > 50 m or tilt > 80°.
    pub diverged: bool,
    /// When it was stopped (s).
    pub diverged_at_s: Option<f64>,
}

/// Tracking figures and command reversals of one window of a flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WindowReport {
    #[serde(flatten)]
    pub tracking: TrackingSummary,
    pub cmd_reversals_per_s: [f64; 4],
    pub cmd_reversals_1pct_per_s: [f64; 4],
}

/// Figures of a whole run: the worst airframe for every figure, and each airframe's own.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimReport {
    pub airframes_n: usize,
    pub duration_s: f64,
    pub transient_s: f64,
    pub max_pos_err_m: f64,
    /// When the worst airframe's largest error occurred (s).
    pub max_pos_err_t_s: f64,
    pub rms_pos_err_m: f64,
    pub settle_time_s: f64,
    pub max_att_err_rad: [f64; 3],
    pub max_tilt_deg: f64,
    pub max_abs_attitude_rad: [f64; 3],
    pub peak_cmd: [f64; 4],
    /// The actuator limits the peaks compare with [col, lon, lat, ped] (rad).
    pub cmd_limits: [f64; 4],
    pub cmd_reversals_per_s: [f64; 4],
    pub cmd_reversals_1pct_per_s: [f64; 4],
    /// Worst over the airframes for `t ≥ transient_s` (each figure's own worst; `max_pos_err_t_s`
    /// that of the airframe with the largest error).
    pub after_transient: Option<WindowReport>,
    pub final_pos_err_m: f64,
    pub diverged: bool,
    /// When the first airframe diverged (s).
    pub diverged_at_s: Option<f64>,
    /// Plant time (s) at which the run was stopped on request (its stop flag: SIGINT or SIGTERM for
    /// `sim`), before the end; absent when it ran to its end. The figures cover the flight up to there.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub interrupted_at_s: Option<f64>,
    /// Smallest distance between any two airframes over the run (m); absent for one airframe.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_separation_m: Option<f64>,
    pub airframes: Vec<AirframeReport>,
}

/// Why a simulation could not run.
#[derive(Debug)]
pub enum SimError {
    /// The spec is inconsistent (the message says how).
    Spec(String),
    /// A log file or folder could not be created or written.
    Log { path: PathBuf, source: std::io::Error },
    /// A ULog file could not be created.
    ULog(ipc_types::ulog::ULogError),
    /// A CSV file could not be created.
    Csv(ipc_types::writer::WriterError),
    /// The configuration does not make ULog parameters.
    Params {
        path: PathBuf,
        source: ipc_types::ulog::params::ParamsError,
    },
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Spec(m) => write!(f, "{m}"),
            Self::Log { path, source } => write!(f, "cannot write log {}: {source}", path.display()),
            Self::ULog(e) => write!(f, "{e}"),
            Self::Csv(e) => write!(f, "{e}"),
            Self::Params { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for SimError {}

impl Classified for SimError {
    /// A spec or configuration that cannot fly is bad input; a file that cannot be written a failure.
    fn exit(&self) -> Exit {
        match self {
            Self::Spec(_) | Self::Params { .. } => Exit::BadInput,
            Self::Log { .. } | Self::ULog(_) | Self::Csv(_) => Exit::Failure,
        }
    }
}

/// Command reversal counters of one window.
#[derive(Clone, Copy)]
struct Reversals {
    steps: u64,
    rev: [u64; 4],
    prev_u: Option<[f64; 4]>,
    prev_du: [f64; 4],
    /// Zig-zag state per channel: direction (+1/-1, 0 before the first move) and extreme.
    zz_dir: [f64; 4],
    zz_ext: [f64; 4],
    rev_h: [u64; 4],
}

impl Reversals {
    fn new() -> Self {
        Self {
            steps: 0,
            rev: [0; 4],
            prev_u: None,
            prev_du: [0.0; 4],
            zz_dir: [0.0; 4],
            zz_ext: [f64::NAN; 4],
            rev_h: [0; 4],
        }
    }

    /// One applied command `u`; `hyst` is the zig-zag hysteresis per channel.
    fn add(&mut self, u: &[f64; 4], hyst: &[f64; 4]) {
        self.steps += 1;
        for c in 0..4 {
            let h = hyst[c];
            let (dir, ext) = (self.zz_dir[c], self.zz_ext[c]);
            if ext.is_nan() {
                self.zz_ext[c] = u[c];
            } else if dir == 0.0 {
                if (u[c] - ext).abs() > h {
                    self.zz_dir[c] = (u[c] - ext).signum();
                    self.zz_ext[c] = u[c];
                }
            } else if (u[c] - ext) * dir >= 0.0 {
                self.zz_ext[c] = u[c]; // still moving the same way: a new extreme
            } else if (u[c] - ext).abs() > h {
                self.rev_h[c] += 1;
                self.zz_dir[c] = -dir;
                self.zz_ext[c] = u[c];
            }
        }
        if let Some(pu) = self.prev_u {
            for c in 0..4 {
                let du = u[c] - pu[c];
                if du != 0.0 {
                    if du * self.prev_du[c] < 0.0 {
                        self.rev[c] += 1;
                    }
                    self.prev_du[c] = du;
                }
            }
        }
        self.prev_u = Some(*u);
    }

    /// Per second over the window's steps of `dt`.
    fn rates(&self, dt: f64) -> ([f64; 4], [f64; 4]) {
        let s = (self.steps.max(1) as f64) * dt;
        (self.rev.map(|r| r as f64 / s), self.rev_h.map(|r| r as f64 / s))
    }
}

/// Running figures of one airframe.
struct Acc {
    stats: TrackingStats,
    settle: f64,
    tilt: f64,
    angles: [f64; 3],
    peak: [f64; 4],
    sat: [u64; 4],
    rev_all: Reversals,
    rev_after: Reversals,
    diverged: Option<f64>,
    last_e: f64,
}

impl Acc {
    fn new(transient_s: f64) -> Self {
        Self {
            stats: TrackingStats::new(transient_s),
            settle: 0.0,
            tilt: 0.0,
            angles: [0.0; 3],
            peak: [0.0; 4],
            sat: [0; 4],
            rev_all: Reversals::new(),
            rev_after: Reversals::new(),
            diverged: None,
            last_e: 0.0,
        }
    }
}

/// Runs the simulation, writing the flight logs of `spec.log` if given.
pub fn run(spec: &SimSpec) -> Result<SimReport, SimError> {
    run_until(spec, &|| false)
}

/// [`run`], ending the flight early once `stop()` is true (checked before every step, for a
/// termination request): the logs are closed as at the end and the report covers the steps flown,
/// with [`SimReport::interrupted_at_s`].
pub fn run_until(spec: &SimSpec, stop: &dyn Fn() -> bool) -> Result<SimReport, SimError> {
    let mut sinks = match &spec.log {
        Some(log) => logs::open(spec, log)?,
        None => Vec::new(),
    };
    // Dropping the sinks closes the files (a ULog sink writes its close message).
    run_with(spec, &mut sinks, stop)
}

/// The flight loop. `sinks` is empty (no records are made) or holds one list per airframe: each step,
/// airframe `i`'s [`ipc_types::record::FlightRecord`] (`autopilot::record::control_step`, with plant
/// time and step index; no flags, sequence numbers or timing, which lock-step has not) goes to every
/// sink of `sinks[i]`, called in this thread. The sinks are flushed at the end, also when stopped or
/// diverged; the caller drops them. `spec.log` is not looked at.
pub fn run_with(
    spec: &SimSpec,
    sinks: &mut [Vec<Box<dyn RecordSink + '_>>],
    stop: &dyn Fn() -> bool,
) -> Result<SimReport, SimError> {
    let n = spec.references.len();
    if n == 0 {
        return Err(SimError::Spec("no airframes to fly".into()));
    }
    if spec.initial_offsets_m.len() != n {
        return Err(SimError::Spec(format!(
            "{} initial offsets for {n} airframes",
            spec.initial_offsets_m.len()
        )));
    }
    if !(spec.duration_s.is_finite() && spec.duration_s > 0.0) {
        return Err(SimError::Spec(format!(
            "duration {} s must be finite and > 0",
            spec.duration_s
        )));
    }
    if !sinks.is_empty() && sinks.len() != n {
        return Err(SimError::Spec(format!("{} sink lists for {n} airframes", sinks.len())));
    }
    let dt = spec.autopilot.rates.inner_dt_s();
    let starts: Vec<Vector3<f64>> = (0..n)
        .map(|i| Vector3::from(spec.references.sample(i, 0.0).p_ned) + spec.initial_offsets_m[i])
        .collect();
    let mut fleet = Fleet::new(&spec.plant, &starts, dt);
    let model = spec.plant.params; // the controller keeps the nominal values (E4)
    let mut aps: Vec<Autopilot> = (0..n).map(|_| Autopilot::new(&spec.autopilot, model)).collect();
    let steps = (spec.duration_s / dt).round() as u64;
    let limits = spec.plant.limits.as_array();
    let hyst_ref = plant::ActuatorLimits::default().as_array();
    let hyst = hyst_ref.map(|l| 0.01 * l);
    let mut acc: Vec<Acc> = (0..n).map(|_| Acc::new(spec.transient_s)).collect();
    let mut cmds = vec![Command::default(); n];
    let mut neighbors: Vec<Vector3<f64>> = Vec::with_capacity(n);
    let mut min_sep = f64::INFINITY;
    let mut acc_steps = 0u64;
    let mut interrupted_at_s = None;
    let io = |s: &dyn RecordSink, source| SimError::Log {
        path: s.path().to_path_buf(),
        source,
    };
    'run: for k in 0..steps {
        let t = k as f64 * dt;
        if stop() {
            interrupted_at_s = Some(t);
            break 'run;
        }
        acc_steps = k + 1;
        for i in 0..n {
            let x = fleet.airframes[i].state;
            neighbors.clear();
            neighbors.extend(
                fleet
                    .airframes
                    .iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, a)| a.state.p_ned),
            );
            let r = spec.references.sample(i, t);
            cmds[i] = aps[i].step(&x, &r, &neighbors);
            let o = *aps[i].outer_output();
            let u2 = aps[i].inner_output().u2_rad;
            let demand = [o.col_rad, u2[0], u2[1], u2[2]];
            let e = Vector3::from(r.p_ned) - x.p_ned;
            let a = &mut acc[i];
            let en = e.norm();
            a.last_e = en;
            let tl = tilt(&x.theta_rad);
            if !x.is_finite() || en > 50.0 || tl > 80f64.to_radians() || demand.iter().any(|v| !v.is_finite()) {
                a.diverged.get_or_insert(t);
            }
            if e.amax() > 0.01 {
                a.settle = t;
            }
            let att_err = o.theta_d_rad - x.theta_rad;
            a.stats.add(t, &e.into(), &att_err.into());
            a.tilt = a.tilt.max(tl);
            for m in 0..3 {
                a.angles[m] = a.angles[m].max(x.theta_rad[m].abs());
            }
            let u = cmds[i].as_array();
            for c in 0..4 {
                a.peak[c] = a.peak[c].max(demand[c].abs());
                if demand[c].abs() > limits[c] {
                    a.sat[c] += 1;
                }
            }
            a.rev_all.add(&u, &hyst);
            if t >= spec.transient_s {
                a.rev_after.add(&u, &hyst);
            }
            if let Some(out) = sinks.get_mut(i) {
                let applied = &fleet.airframes[i].applied;
                let rec = control_step(i as u32, fleet.step_index, t, &x, &r, &aps[i], applied);
                for s in out.iter_mut() {
                    s.record(&rec).map_err(|e| io(s.as_ref(), e))?;
                }
            }
        }
        if n > 1 {
            for i in 0..n {
                for j in i + 1..n {
                    min_sep = min_sep.min((fleet.airframes[i].state.p_ned - fleet.airframes[j].state.p_ned).norm());
                }
            }
        }
        if acc.iter().any(|a| a.diverged.is_some()) {
            break 'run;
        }
        fleet.step(&cmds);
    }
    for s in sinks.iter_mut().flatten() {
        s.flush().map_err(|e| io(s.as_ref(), e))?;
    }
    // Rates over the time actually flown (a diverged run stops early).
    let flown_steps = acc_steps.max(1);
    let reports: Vec<AirframeReport> = acc
        .iter()
        .enumerate()
        .map(|(i, a)| {
            let w = a.stats.whole();
            let (rev, rev_h) = a.rev_all.rates(dt);
            AirframeReport {
                airframe: i,
                max_pos_err_m: w.max_pos_err_m,
                max_pos_err_t_s: w.max_pos_err_t_s,
                rms_pos_err_m: w.rms_pos_err_m,
                final_pos_err_m: a.last_e,
                settle_time_s: a.settle,
                max_att_err_rad: w.max_att_err_rad,
                max_tilt_deg: a.tilt.to_degrees(),
                max_abs_attitude_rad: a.angles,
                peak_cmd: a.peak,
                saturated_fraction: a.sat.map(|s| s as f64 / flown_steps as f64),
                cmd_reversals_per_s: rev,
                cmd_reversals_1pct_per_s: rev_h,
                after_transient: a.stats.after_transient().map(|tracking| {
                    let (r, h) = a.rev_after.rates(dt);
                    WindowReport {
                        tracking,
                        cmd_reversals_per_s: r,
                        cmd_reversals_1pct_per_s: h,
                    }
                }),
                diverged: a.diverged.is_some(),
                diverged_at_s: a.diverged,
            }
        })
        .collect();
    let worst = |f: &dyn Fn(&AirframeReport) -> f64| reports.iter().map(f).fold(0.0, f64::max);
    let worst_n = |v: &mut [f64], x: &[f64]| {
        for (m, x) in v.iter_mut().zip(x) {
            *m = m.max(*x);
        }
    };
    let (mut att, mut angles) = ([0.0; 3], [0.0; 3]);
    let (mut peak, mut rev, mut rev_h) = ([0.0; 4], [0.0; 4], [0.0; 4]);
    for r in &reports {
        worst_n(&mut att, &r.max_att_err_rad);
        worst_n(&mut angles, &r.max_abs_attitude_rad);
        worst_n(&mut peak, &r.peak_cmd);
        worst_n(&mut rev, &r.cmd_reversals_per_s);
        worst_n(&mut rev_h, &r.cmd_reversals_1pct_per_s);
    }
    let worst_af = reports
        .iter()
        .max_by(|a, b| a.max_pos_err_m.total_cmp(&b.max_pos_err_m))
        .expect("at least one airframe");
    let windows: Vec<WindowReport> = reports.iter().filter_map(|r| r.after_transient).collect();
    let after_transient = (windows.len() == reports.len()).then(|| {
        let mut w = *windows
            .iter()
            .max_by(|a, b| a.tracking.max_pos_err_m.total_cmp(&b.tracking.max_pos_err_m))
            .expect("at least one airframe");
        for o in &windows {
            w.tracking.rms_pos_err_m = w.tracking.rms_pos_err_m.max(o.tracking.rms_pos_err_m);
            w.tracking.samples = w.tracking.samples.min(o.tracking.samples);
            worst_n(&mut w.tracking.max_att_err_rad, &o.tracking.max_att_err_rad);
            worst_n(&mut w.cmd_reversals_per_s, &o.cmd_reversals_per_s);
            worst_n(&mut w.cmd_reversals_1pct_per_s, &o.cmd_reversals_1pct_per_s);
        }
        w
    });
    Ok(SimReport {
        airframes_n: n,
        duration_s: spec.duration_s,
        transient_s: spec.transient_s,
        max_pos_err_m: worst_af.max_pos_err_m,
        max_pos_err_t_s: worst_af.max_pos_err_t_s,
        rms_pos_err_m: worst(&|r| r.rms_pos_err_m),
        settle_time_s: worst(&|r| r.settle_time_s),
        max_att_err_rad: att,
        max_tilt_deg: worst(&|r| r.max_tilt_deg),
        max_abs_attitude_rad: angles,
        peak_cmd: peak,
        cmd_limits: limits,
        cmd_reversals_per_s: rev,
        cmd_reversals_1pct_per_s: rev_h,
        after_transient,
        final_pos_err_m: worst(&|r| r.final_pos_err_m),
        diverged: reports.iter().any(|r| r.diverged),
        diverged_at_s: reports.iter().filter_map(|r| r.diverged_at_s).reduce(f64::min),
        interrupted_at_s,
        min_separation_m: (n > 1).then_some(min_sep),
        airframes: reports,
    })
}

/// The presets of the control-core issue.
pub mod cases {
    use super::*;
    use plant::{Disturbance, Uncertainty};

    /// The quintic of cases A and B: (0,0,0) to (240,240,-20) m in 35 s, yaw 0.
    pub fn quintic() -> Quintic {
        Quintic {
            p0_ned: Vector3::zeros(),
            p1_ned: Vector3::new(240.0, 240.0, -20.0),
            t0_s: 0.0,
            duration_s: 35.0,
            yaw_rad: 0.0,
        }
    }

    /// Initial offset of cases A and B (m).
    pub fn offset() -> Vector3<f64> {
        Vector3::new(1.0, -1.0, 0.5)
    }

    /// Case A: nominal plant, no disturbance.
    pub fn plant_a() -> PlantConfig {
        PlantConfig::default()
    }

    /// Case B: 30 % mass and inertia bias, section IV disturbance at scale 0.05.
    pub fn plant_b() -> PlantConfig {
        PlantConfig {
            uncertainty: Uncertainty::uniform(0.3),
            disturbance: Disturbance::paper(0.05),
            ..PlantConfig::default()
        }
    }

    /// A spec for `n` airframes flying the case quintic side by side, 10 m apart along east.
    pub fn spec(plant: PlantConfig, autopilot: AutopilotConfig, n: usize, duration_s: f64) -> SimSpec {
        let q = quintic();
        let refs = (0..n)
            .map(|i| {
                let d = Vector3::new(0.0, 10.0 * i as f64, 0.0);
                Quintic {
                    p0_ned: q.p0_ned + d,
                    p1_ned: q.p1_ned + d,
                    ..q
                }
            })
            .collect();
        SimSpec {
            plant,
            autopilot,
            references: References::Quintics(refs),
            initial_offsets_m: vec![offset(); n],
            duration_s,
            transient_s: 10.0,
            log: None,
        }
    }
}

/// Writes `report` as one JSON object.
pub fn report_json(report: &SimReport) -> String {
    serde_json::to_string(report).expect("a report always serialises")
}

/// Reads a plan for `--plan`.
pub fn load_plan(path: &Path) -> Result<Plan, ipc_types::PlanFileError> {
    Plan::read(path)
}
