//! Tools of the flight stack. Each binary in `src/bin/` is a thin command-line adapter over a module
//! here, so that the logic is testable without starting processes.
//!
//! * [`lockstep`]: the deterministic lock-step simulation behind the `sim` binary (plant and
//!   autopilots in one process, faster than real time), with its metrics and its flight logs
//!   (`ap<I>.ulg`, `ap<I>.csv`: the files and schema of a stack run folder).
//! * [`flight_report`]: the paper's figures and the accuracy tables of a run from its ULog files
//!   (`flight-report`).
//! * [`flight_plot`]: PNG plots of a flight from its per-airframe CSV logs `ap<I>.csv` (`plot-flight`).
//! * [`plot_style`]: the colours and axis ranges both plotters share.
//! * [`flight_summary`]: the run summary of `tools/run.sh` (`flight-summary`).
//! * [`progress`]: the one updating line `tools/run.sh` shows during a flight (`status-monitor --progress`).
//! * [`health`]: the stack's health from every process's heartbeat (`status-monitor`).
//! * [`mavlink`]: the MAVLink bridge's flight-controller links and their `StateSource`.
//! * [`wake_bench`]: the `wake-bench` experiment (event wake-up against an own timer).
//! * [`latency_report`]: latency tables, plots and verdicts from HdrHistogram interval logs
//!   (`latency-report`), and the same-run baselines (`baseline-periodic`, `baseline-udp`).

pub mod flight_plot;
pub mod flight_report;
pub mod flight_summary;
pub mod health;
pub mod latency_report;
pub mod lockstep;
pub mod mavlink;
pub mod plot_style;
pub mod progress;
pub mod wake_bench;
