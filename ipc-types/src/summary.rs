//! The summaries the processes write at the end of a run (`plant-summary.json`, `ap<I>-summary.json`):
//! one `Serialize`/`Deserialize` struct each, so the writers, `flight-summary` and the tests read the
//! same fields by name and type instead of string keys.

use crate::mode::RunMode;
use crate::supervision::Applied;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Why the plant side ended a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum EndReason {
    /// Every airframe with a live autopilot stayed within the tolerance of its goal for the hover time.
    #[serde(rename = "formation reached")]
    FormationReached,
    /// The run reached its longest duration (plant time).
    #[serde(rename = "duration")]
    Duration,
    /// SIGINT or SIGTERM.
    #[serde(rename = "terminated")]
    Terminated,
}

/// Why an autopilot stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum AutopilotEnd {
    /// The plant's last state carried `STATE_FLAG_END`.
    #[serde(rename = "end of run")]
    EndOfRun,
    /// The plant's node died or went away.
    #[serde(rename = "plant gone")]
    PlantGone,
    /// SIGINT or SIGTERM.
    #[serde(rename = "terminated")]
    Terminated,
}

/// How the plant found an autopilot dead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DeadHow {
    /// iceoryx2 reported its node dead or gone.
    NodeState,
    /// Lock-step: its command for a step did not come within the lock-step timeout.
    LockstepTimeout,
}

/// An autopilot the plant declared dead.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeadAutopilot {
    pub airframe: usize,
    /// Plant time of the detection (s).
    pub t_s: f64,
    /// Plant step of the detection.
    pub step: u64,
    /// Wall-clock time its command had been missing when it was declared dead (ms).
    pub detected_after_ms: f64,
    pub how: DeadHow,
}

/// A change of what the plant applies to an airframe (fresh command, held command, trim).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SourceChange {
    pub airframe: usize,
    /// Plant time of the first step applied the new way (s).
    pub t_s: f64,
    pub from: Applied,
    pub to: Applied,
    /// Age of the last command at that step, on the hold policy's clock (ms; plant time in lock-step).
    pub cmd_age_ms: f64,
}

/// Tracking of one window of a flight (`autopilot::tracking::TrackingStats` accumulates it).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct TrackingSummary {
    /// Start of the window (s): the first sample's time for the whole flight, the transient's end
    /// for `autopilot::tracking::TrackingStats::after_transient`.
    pub from_s: f64,
    /// Finite samples in the window.
    pub samples: u64,
    /// Largest position error `‖P_d − P‖` (m).
    pub max_pos_err_m: f64,
    /// When it occurred (s); the first such time if it occurred more than once.
    pub max_pos_err_t_s: f64,
    /// RMS of `‖P_d − P‖` over the samples (m).
    pub rms_pos_err_m: f64,
    /// Largest `|Θ_d − Θ|` per axis `[φ, θ, ψ]` (rad), yaw error wrapped to (−π, π].
    pub max_att_err_rad: [f64; 3],
}

/// `plant-summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantSummary {
    pub mode: RunMode,
    /// What the real-time set-up applied (or why not).
    pub rt: String,
    pub prefix: String,
    pub airframes: usize,
    pub rate_hz: u32,
    pub planned_tf_s: f64,
    pub end_reason: EndReason,
    pub steps: u64,
    pub plant_time_s: f64,
    pub wall_time_s: f64,
    pub formation_reached_at_s: Option<f64>,
    /// Distance of each airframe to its goal at the end (m; `null` in the file, NaN here, for a state
    /// that is not finite: a diverged airframe).
    #[serde(with = "non_finite_as_null")]
    pub final_pos_err_m: Vec<f64>,
    #[serde(with = "non_finite_as_null")]
    pub final_p_ned_m: Vec<[f64; 3]>,
    /// Each airframe's final state (P, V, Θ, Ω) as the hex bits of the 12 `f64`s: equal strings mean
    /// bit-identical runs.
    pub final_state_bits: Vec<String>,
    /// Smallest distance between two airframes over the run (m), the pair and when (s); `None` with
    /// fewer than two airframes or before the first step.
    pub min_separation_m: Option<f64>,
    pub min_separation_pair: Option<[usize; 2]>,
    pub min_separation_t_s: Option<f64>,
    pub deadline_misses: u64,
    /// Lock-step: commands for another step than the one waited for (skipped).
    pub stale_commands_ignored: u64,
    /// Times an airframe's command went from fresh to held.
    pub held_command_episodes: u64,
    pub cmd_seq_missing: Vec<u64>,
    pub cmd_seq_out_of_order: Vec<u64>,
    pub cmds_received: Vec<u64>,
    /// Steps at which the state source had no fresh state for an airframe (a silent link).
    pub states_not_fresh: Vec<u64>,
    pub dead_autopilots: Vec<DeadAutopilot>,
    /// Every change between fresh, held and trim commands, in order (at most
    /// [`PlantSummary::MAX_SOURCE_CHANGES`]; `source_changes_dropped` counts the rest).
    pub source_changes: Vec<SourceChange>,
    pub source_changes_dropped: u64,
    pub flight_log_rows: u64,
    pub flight_log_dropped: u64,
    pub latency_log: Option<PathBuf>,
    pub latency_records_dropped: Option<u64>,
    /// Record files not written to the end, and why (the process exits 1 when there are any).
    #[serde(default)]
    pub output_failures: Vec<OutputFailure>,
    /// The hold policy: `[stale after, trim after]` (ms).
    pub hold_policy_ms: [f64; 2],
}

impl PlantSummary {
    /// Most command-source changes a summary keeps.
    pub const MAX_SOURCE_CHANGES: usize = 4096;
}

/// `ap<I>-summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutopilotSummary {
    pub airframe: usize,
    pub mode: RunMode,
    /// `timer` or `event`.
    pub wake: String,
    pub end_reason: AutopilotEnd,
    /// Control steps taken (tracking and level hold).
    pub steps: u64,
    /// Steps that held attitude level because the state was stale.
    pub degraded_steps: u64,
    /// Times the autopilot went from tracking to level hold.
    pub degraded_episodes: u64,
    /// Plant time of the first level-hold step, if any (s).
    pub first_degraded_t_s: Option<f64>,
    /// Timer ticks that found no new state (not yet stale).
    pub ticks_without_new_state: u64,
    pub deadline_misses: u64,
    pub state_seq_missing: u64,
    pub state_seq_out_of_order: u64,
    /// States that came more than one plant step after the one before (the plant integrated missed
    /// deadlines in one step); the observer predicted over each gap.
    #[serde(default)]
    pub plant_step_gaps: u64,
    pub states_received: u64,
    pub commands_sent: u64,
    /// Lock-step: outer steps that went ahead without every neighbour's state of the step (the wait
    /// is bounded).
    pub neighbour_wait_timeouts: u64,
    /// Distance to the goal at the last state (m).
    pub final_pos_err_m: Option<f64>,
    /// Tracking over the whole flight.
    pub tracking: TrackingSummary,
    /// Tracking after the transient (from `tracking_after.from_s`), if the flight lasted that long.
    pub tracking_after: Option<TrackingSummary>,
    pub wall_time_s: f64,
    pub latency_records_dropped: Option<u64>,
    pub flight_log_dropped: u64,
    /// Record files not written to the end, and why (the process exits 1 when there are any).
    #[serde(default)]
    pub output_failures: Vec<OutputFailure>,
}

/// A record file its writer gave up on (a failing disk, a closed pipe), or an output that could
/// not be closed: what was written before stays, the summary says which file and why.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutputFailure {
    pub path: PathBuf,
    pub reason: String,
}

impl OutputFailure {
    /// The files a record writer gave up on, and an error closing the outputs (named `outputs`).
    pub fn collect(failed: &[(PathBuf, String)], finish_error: Option<String>) -> Vec<OutputFailure> {
        let files = failed.iter().map(|(path, reason)| OutputFailure {
            path: path.clone(),
            reason: reason.clone(),
        });
        let closing = finish_error.map(|reason| OutputFailure {
            path: "outputs".into(),
            reason,
        });
        files.chain(closing).collect()
    }
}

/// One process of a run, as `tools/run.sh` saw it (`processes.tsv`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessRow {
    pub name: String,
    pub pid: u32,
    pub core: String,
    pub peak_rss_kib: u64,
    pub last_rss_kib: u64,
    /// The shell's exit status: the exit code, or 128 + the signal that ended it.
    pub exit_status: u32,
    /// How it ended, in words (`exit 0`, `killed by signal 9 (SIGKILL)`).
    pub how: String,
    /// It ended on its own or by a signal run.sh did not send (a crash, a kill from outside), not by
    /// run.sh's stop at the end of the run.
    pub died: bool,
}

/// One airframe in the run summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AirframeRow {
    pub airframe: usize,
    /// Distance to the goal at the end (m), from the plant (or the autopilot's last state).
    pub final_pos_err_m: Option<f64>,
    /// Tracking over the whole flight (from the autopilot).
    pub tracking: Option<TrackingSummary>,
    pub autopilot_end: Option<AutopilotEnd>,
    pub degraded_steps: Option<u64>,
    pub state_seq_missing: Option<u64>,
    pub cmds_received: Option<u64>,
}

/// Processes and services of the run still there after its stop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct LeftBehind {
    pub processes: u64,
    pub services: u64,
}

/// `summary.json`: the run as `tools/run.sh` ended it (composed by `flight-summary`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    pub mode: Option<RunMode>,
    /// Stopped by SIGINT/SIGTERM to run.sh: every figure covers the flight up to then.
    pub interrupted: bool,
    /// Why the plant's summary is missing, when it is (the plant died).
    pub plant_summary_missing: Option<String>,
    pub planned_tf_s: Option<f64>,
    pub end_reason: Option<EndReason>,
    pub plant_time_s: Option<f64>,
    pub wall_time_s: Option<f64>,
    pub formation_reached_at_s: Option<f64>,
    pub airframes: Vec<AirframeRow>,
    pub max_final_pos_err_m: Option<f64>,
    /// Largest tracking error of any airframe over the whole flight (m), and which.
    pub max_tracking_err_m: Option<f64>,
    pub max_tracking_airframe: Option<usize>,
    pub all_reached: bool,
    pub reach_tol_m: f64,
    pub min_separation_m: Option<f64>,
    pub min_separation_pair: Option<[usize; 2]>,
    pub plant_deadline_misses: Option<u64>,
    pub autopilot_deadline_misses: Vec<Option<u64>>,
    pub state_seq_missing_total: u64,
    pub cmd_seq_missing_total: u64,
    pub dead_autopilots: Vec<DeadAutopilot>,
    pub processes: Vec<ProcessRow>,
    /// The processes that died (see [`ProcessRow::died`]).
    pub died: Vec<String>,
    pub total_peak_rss_kib: u64,
    pub left_behind: LeftBehind,
    pub latency_verdict: String,
    /// latency-report's checks (its own schema), when the run was timed.
    pub latency_checks: serde_json::Value,
    pub rt_plant: Option<String>,
    pub final_state_bits: Vec<String>,
    /// The status monitor's `health.json`, when there is one.
    pub health: serde_json::Value,
    /// The files a user opens first.
    pub files: Vec<PathBuf>,
}

/// JSON has no NaN or infinity (serde_json writes `null` and refuses to read it back as a number):
/// a non-finite value is written as `null` and read back as NaN, so a summary with a diverged
/// airframe still reads.
mod non_finite_as_null {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Values made of `f64`s, each of which may be non-finite.
    pub trait Floats: Sized {
        type Wire: Serialize + for<'de> Deserialize<'de>;
        fn to_wire(&self) -> Self::Wire;
        fn from_wire(w: Self::Wire) -> Self;
    }

    fn opt(x: f64) -> Option<f64> {
        x.is_finite().then_some(x)
    }

    impl Floats for Vec<f64> {
        type Wire = Vec<Option<f64>>;
        fn to_wire(&self) -> Self::Wire {
            self.iter().map(|x| opt(*x)).collect()
        }
        fn from_wire(w: Self::Wire) -> Self {
            w.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()
        }
    }

    impl Floats for Vec<[f64; 3]> {
        type Wire = Vec<[Option<f64>; 3]>;
        fn to_wire(&self) -> Self::Wire {
            self.iter().map(|p| p.map(opt)).collect()
        }
        fn from_wire(w: Self::Wire) -> Self {
            w.into_iter().map(|p| p.map(|x| x.unwrap_or(f64::NAN))).collect()
        }
    }

    pub fn serialize<T: Floats, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        v.to_wire().serialize(s)
    }

    pub fn deserialize<'de, T: Floats, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
        T::Wire::deserialize(d).map(T::from_wire)
    }
}

/// Why a summary file could not be read or written.
#[derive(Debug)]
pub enum SummaryFileError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Not the summary the reader expected (the message names the field).
    Format {
        path: PathBuf,
        message: String,
    },
}

impl std::fmt::Display for SummaryFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Format { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for SummaryFileError {}

/// Reads a summary file.
pub fn read<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, SummaryFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| SummaryFileError::Io {
        path: path.into(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| SummaryFileError::Format {
        path: path.into(),
        message: e.to_string(),
    })
}

/// Writes a summary file (pretty JSON), through a temporary file renamed into place so a reader never
/// sees half a summary.
pub fn write<T: Serialize>(path: &Path, value: &T) -> Result<(), SummaryFileError> {
    let io = |source| SummaryFileError::Io {
        path: path.into(),
        source,
    };
    let text = serde_json::to_string_pretty(value).map_err(|e| SummaryFileError::Format {
        path: path.into(),
        message: e.to_string(),
    })?;
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_finite_final_state_reads_back_as_nan() {
        #[derive(Serialize, Deserialize)]
        struct T {
            #[serde(with = "super::non_finite_as_null")]
            e: Vec<f64>,
            #[serde(with = "super::non_finite_as_null")]
            p: Vec<[f64; 3]>,
        }
        let t = T {
            e: vec![1e-5, f64::NAN, f64::INFINITY],
            p: vec![[1.0, f64::NAN, -2.0]],
        };
        let text = serde_json::to_string(&t).unwrap();
        assert_eq!(text, r#"{"e":[0.00001,null,null],"p":[[1.0,null,-2.0]]}"#);
        let back: T = serde_json::from_str(&text).unwrap();
        assert_eq!(back.e[0], 1e-5);
        assert!(back.e[1].is_nan() && back.e[2].is_nan() && back.p[0][1].is_nan());
    }

    #[test]
    fn end_reasons_keep_their_spelling() {
        assert_eq!(
            serde_json::to_string(&EndReason::FormationReached).unwrap(),
            "\"formation reached\""
        );
        assert_eq!(
            serde_json::to_string(&AutopilotEnd::PlantGone).unwrap(),
            "\"plant gone\""
        );
        assert_eq!(serde_json::to_string(&RunMode::Lockstep).unwrap(), "\"lockstep\"");
    }

    #[test]
    fn a_summary_round_trips_and_a_foreign_file_names_the_field() {
        let dir = std::env::temp_dir().join(format!("ipc-summary-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ap0-summary.json");
        let s = AutopilotSummary {
            airframe: 0,
            mode: RunMode::Realtime,
            wake: "timer".into(),
            end_reason: AutopilotEnd::EndOfRun,
            steps: 10,
            degraded_steps: 1,
            degraded_episodes: 1,
            first_degraded_t_s: Some(0.25),
            ticks_without_new_state: 0,
            deadline_misses: 0,
            state_seq_missing: 0,
            state_seq_out_of_order: 0,
            plant_step_gaps: 0,
            states_received: 10,
            commands_sent: 10,
            neighbour_wait_timeouts: 0,
            final_pos_err_m: Some(1e-5),
            tracking: TrackingSummary::default(),
            tracking_after: None,
            wall_time_s: 0.1,
            latency_records_dropped: Some(0),
            flight_log_dropped: 0,
            output_failures: vec![OutputFailure {
                path: "ap0.ulg".into(),
                reason: "No space left on device".into(),
            }],
        };
        write(&p, &s).unwrap();
        assert_eq!(read::<AutopilotSummary>(&p).unwrap(), s);
        std::fs::write(&p, r#"{"airframe": 0}"#).unwrap();
        let e = read::<AutopilotSummary>(&p).unwrap_err().to_string();
        assert!(e.contains("ap0-summary.json") && e.contains("mode"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
