//! Tools of the flight stack. Each binary in `src/bin/` is a thin command-line adapter over a module
//! here, so that the logic is testable without starting processes.
//!
//! * [`lockstep`]: the deterministic lock-step simulation behind the `sim` binary (plant and
//!   autopilots in one process, faster than real time), with its metrics and CSV logs.

pub mod latency_report;
pub mod lockstep;
