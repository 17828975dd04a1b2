//! `sim`: flies N airframes in deterministic lock-step, faster than real time, and prints one JSON
//! summary; with `--log DIR` it leaves `DIR/ap<I>.ulg` and `DIR/ap<I>.csv`, the flight logs of a
//! stack run folder. SIGINT or SIGTERM ends the flight early with every log closed and the summary of
//! the flight so far. See README.md ("Lock-step simulation") for the options and the metrics.
//! Exit status: `ipc_types::process` (0 done or stopped, 1 a log not written, 2 bad input).

use autopilot::{AutopilotConfig, Law};
use clap::{Parser, ValueEnum};
use ipc_types::process::{self, Classified, Exit};
use ipc_types::shutdown;
use nalgebra::Vector3;
use plant::{Disturbance, PlantConfig, Uncertainty};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use tools::lockstep::{self, cases, LogSpec, References, SimError};

#[derive(Copy, Clone, Debug, ValueEnum)]
enum Case {
    /// Nominal plant, no disturbance.
    A,
    /// 30 % mass/inertia bias, section IV disturbance at scale 0.05.
    B,
}

#[derive(Parser, Debug)]
#[command(
    name = "sim",
    about = "Deterministic lock-step flight of plant and autopilots",
    allow_negative_numbers = true
)]
struct Args {
    /// Preset plant case (reference: quintic (0,0,0) -> (240,240,-20) m in 35 s, offset (1,-1,0.5) m).
    #[arg(long, value_enum, default_value = "a")]
    case: Case,
    /// Control law: extended (default), paper, or printed (eq. 23/24/26 as printed; diverges).
    #[arg(long)]
    law: Option<Law>,
    /// Gains: `paper` (Table 2), `tuned`, `extended`, or a TOML file with [gains.outer] and [gains.inner] tables
    /// (see autopilot/gains/).
    #[arg(long)]
    gains: Option<String>,
    /// Relative mass and inertia bias of the plant (overrides the case).
    #[arg(long)]
    bias: Option<f64>,
    /// Scale of the section IV disturbance (overrides the case; 0 = none).
    #[arg(long)]
    disturbance_scale: Option<f64>,
    /// Loop rates as INNER_HZ,OUTER_HZ (integer ratio); default 1000,250.
    #[arg(long)]
    rates: Option<String>,
    /// Run length (s); default 40, or the plan's t_f + 10 with --plan.
    #[arg(long)]
    duration: Option<f64>,
    /// Number of airframes flying the case reference side by side, 10 m apart.
    #[arg(long, default_value_t = 1)]
    airframes: usize,
    /// Fly a planner's plan (JSON) instead of the case reference.
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Autopilot TOML configuration (the other options override its law, gains and rates).
    #[arg(long)]
    autopilot_config: Option<PathBuf>,
    /// Plant TOML configuration (the other options override its bias and disturbance).
    #[arg(long)]
    plant_config: Option<PathBuf>,
    /// Print the summary as one JSON object (otherwise a readable table).
    #[arg(long)]
    json: bool,
    /// Write the flight logs of every airframe into this folder: `ap<I>.ulg` (ULog, every inner step)
    /// and `ap<I>.csv` (the flight-record schema, every --log-every steps).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Keep every n-th inner step in the CSV logs.
    #[arg(long, default_value_t = 1)]
    log_every: u32,
    /// The software version the ULog files name (`ver_sw`).
    #[arg(long, default_value = env!("CARGO_PKG_VERSION"))]
    ver_sw: String,
    /// Start (s) of the `after_transient` window reported beside the whole flight (the control-core
    /// figures are judged from 10 s, after the cases' 1.5 m initial offset).
    #[arg(long, default_value_t = 10.0)]
    transient: f64,
}

/// Why `sim` stopped with an error.
#[derive(Debug)]
enum CliError {
    /// An option or a configuration or plan file (the message names it).
    Input(String),
    Sim(SimError),
    Signals(shutdown::ShutdownError),
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Input(m) => write!(f, "{m}"),
            Self::Sim(e) => write!(f, "{e}"),
            Self::Signals(e) => write!(f, "{e}"),
        }
    }
}

impl Classified for CliError {
    fn exit(&self) -> Exit {
        match self {
            Self::Input(_) => Exit::BadInput,
            Self::Sim(e) => e.exit(),
            Self::Signals(_) => Exit::Failure,
        }
    }
}

impl From<String> for CliError {
    fn from(m: String) -> Self {
        Self::Input(m)
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => process::fail("sim", &e),
    }
}

/// The name a file is known by in a log's info: its file name.
fn file_name(p: &Path) -> String {
    p.file_name()
        .map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into_owned())
}

/// Info `scenario`: the plan's file name, or the case.
fn scenario(a: &Args) -> String {
    match (&a.plan, &a.plant_config) {
        (Some(p), _) => file_name(p),
        (None, Some(p)) => format!("quintic, plant {}", file_name(p)),
        (None, None) => format!("case-{:?}-quintic", a.case).to_lowercase(),
    }
}

/// Info `gains_preset`: `--gains` as given, else the configuration file, else the law's own preset.
fn gains_preset(a: &Args, law: Law) -> String {
    match (&a.gains, &a.autopilot_config) {
        (Some(g), _) => g.clone(),
        (None, Some(p)) => file_name(p),
        (None, None) => if law == Law::Extended { "extended" } else { "tuned" }.into(),
    }
}

fn run(a: &Args) -> Result<(), CliError> {
    // Options given on the command line override the configuration file; without a file, the
    // defaults are those of the law (AutopilotConfig::for_law): tuned gains, 1000/250 Hz.
    let mut ap = match &a.autopilot_config {
        Some(p) => AutopilotConfig::load(p).map_err(|e| e.to_string())?,
        None => AutopilotConfig::for_law(a.law.unwrap_or_default()),
    };
    if let Some(law) = a.law {
        ap.law = law;
    }
    if let Some(g) = &a.gains {
        ap.gains = lockstep::args::load_gains(g)?;
    }
    if let Some(r) = &a.rates {
        ap.rates = lockstep::args::parse_rates(r)?;
    }
    ap.validate()
        .map_err(|(f, v, r)| format!("autopilot configuration: `{f}` = {v}: {r}"))?;

    let mut plant = match (&a.plant_config, a.case) {
        (Some(p), _) => PlantConfig::load(p).map_err(|e| e.to_string())?,
        (None, Case::A) => cases::plant_a(),
        (None, Case::B) => cases::plant_b(),
    };
    if let Some(b) = a.bias {
        plant.uncertainty = Uncertainty::uniform(b);
    }
    if let Some(s) = a.disturbance_scale {
        plant.disturbance = if s == 0.0 {
            Disturbance::None
        } else {
            Disturbance::paper(s)
        };
    }
    plant
        .validate()
        .map_err(|(f, v, r)| format!("plant: `{f}` = {v}: {r} (from --bias/--disturbance-scale)"))?;

    let mut spec = match &a.plan {
        Some(p) => {
            let plan = lockstep::load_plan(p).map_err(|e| e.to_string())?;
            let n = plan.trajectories.len();
            let duration = a.duration.unwrap_or(plan.tf_s + 10.0);
            lockstep::SimSpec {
                plant,
                autopilot: ap,
                references: References::Plan(plan),
                initial_offsets_m: vec![Vector3::zeros(); n],
                duration_s: duration,
                transient_s: a.transient,
                log: None,
            }
        }
        None => {
            if a.airframes == 0 || a.airframes > 1000 {
                return Err(format!("--airframes {}: must be in 1..=1000", a.airframes).into());
            }
            cases::spec(plant, ap, a.airframes, a.duration.unwrap_or(40.0))
        }
    };
    if let Some(d) = a.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(format!("--duration {d}: must be finite and > 0").into());
        }
        spec.duration_s = d;
    }
    if !(a.transient.is_finite() && a.transient >= 0.0) {
        return Err(format!("--transient {}: must be finite and >= 0", a.transient).into());
    }
    spec.transient_s = a.transient;
    if a.log_every == 0 {
        return Err(format!("--log-every {}: must be >= 1", a.log_every).into());
    }
    spec.log = a.log.as_ref().map(|dir| LogSpec {
        dir: dir.clone(),
        csv_every: a.log_every,
        sys_name: lockstep::logs::SYS_NAME.into(),
        ver_sw: a.ver_sw.clone(),
        scenario: scenario(a),
        gains_preset: gains_preset(a, spec.autopilot.law),
    });
    // A termination request ends the flight after the current step, with every log closed.
    shutdown::install().map_err(CliError::Signals)?;
    let report = lockstep::run_until(&spec, &shutdown::requested).map_err(CliError::Sim)?;
    if a.json {
        println!("{}", lockstep::report_json(&report));
    } else {
        print!("{}", lockstep::report_text(&report));
    }
    if let Some(t) = report.interrupted_at_s {
        eprintln!("sim: stopped at t = {t:.3} s on request");
    }
    if let Some(d) = &a.log {
        eprintln!("sim: logs in {}", d.display());
    }
    Ok(())
}
