//! What every process of the stack shares on its command line, and how it exits.
//!
//! # Exit status (every binary)
//!
//! | status | meaning |
//! |---|---|
//! | 0 | done: the run ended as asked, or the process stopped cleanly on SIGINT/SIGTERM |
//! | 1 | failure at run time: a peer it needs died, a file could not be written, the solver found no plan |
//! | 2 | bad input or usage: a command-line value, a configuration, scenario or plan file; nothing was started |
//!
//! `tools/run.sh` adds 130 for a run it stopped on SIGINT/SIGTERM (after writing the summary).

use crate::rt::RtOptions;
use std::process::ExitCode;

/// The exit-status table of the module doc.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Exit {
    Ok = 0,
    Failure = 1,
    BadInput = 2,
}

impl Exit {
    /// The process exit code.
    pub fn code(self) -> ExitCode {
        ExitCode::from(self as u8)
    }
}

/// An error a binary can end with: what to print and which exit status it means.
pub trait Classified: std::fmt::Display {
    /// [`Exit::BadInput`] or [`Exit::Failure`].
    fn exit(&self) -> Exit;
}

/// A command-line value out of range: `--name = value: why`. Always [`Exit::BadInput`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadArg {
    pub name: &'static str,
    pub value: String,
    pub why: String,
}

impl BadArg {
    pub fn new(name: &'static str, value: impl ToString, why: impl Into<String>) -> Self {
        Self {
            name,
            value: value.to_string(),
            why: why.into(),
        }
    }
}

impl std::fmt::Display for BadArg {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "--{} = {}: {}", self.name, self.value, self.why)
    }
}

impl std::error::Error for BadArg {}

/// Prints `err` as `<bin>: error: <err>` and returns its exit code.
pub fn fail(bin: &str, err: &impl Classified) -> ExitCode {
    eprintln!("{bin}: error: {err}");
    err.exit().code()
}

/// The real-time flags of the plant, the autopilots and the baselines (one spelling everywhere).
#[derive(Debug, Clone, clap::Args)]
pub struct RtArgs {
    /// CPU core to pin the real-time thread to.
    #[arg(long)]
    pub core: Option<usize>,
    /// SCHED_FIFO priority of the real-time thread (real-time mode; 0 = SCHED_OTHER). Default: the
    /// process's own (plant 80, autopilot 70).
    #[arg(long)]
    pub fifo_priority: Option<i32>,
    /// Do not mlockall.
    #[arg(long)]
    pub no_mlock: bool,
    /// Real time: hold /dev/cpu_dma_latency at 0 while running, so idle CPUs poll instead of halting
    /// (on a VM a halted vCPU is rescheduled by the host, which adds tens of µs to every wake-up and
    /// ms-long stalls; docs/latency.md). Falls back with a message where it is not permitted.
    #[arg(long)]
    pub cpu_dma_latency_zero: bool,
}

impl RtArgs {
    /// The options of a control loop: real-time scheduling only when `realtime`.
    pub fn options(&self, realtime: bool, default_priority: i32) -> RtOptions {
        RtOptions::control_loop(
            self.core,
            realtime,
            self.fifo_priority.unwrap_or(default_priority),
            !self.no_mlock,
            self.cpu_dma_latency_zero,
        )
    }
}

/// The run prefix of the service names: `--prefix P` or `HELI_PREFIX`.
#[derive(Debug, Clone, clap::Args)]
pub struct PrefixArg {
    /// Run prefix of the service names (also HELI_PREFIX).
    #[arg(long, env = "HELI_PREFIX", default_value = "main")]
    pub prefix: String,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[command(flatten)]
        rt: RtArgs,
        #[command(flatten)]
        p: PrefixArg,
    }

    #[test]
    fn the_shared_flags_parse_with_one_spelling() {
        let t = T::parse_from([
            "x",
            "--core",
            "1",
            "--no-mlock",
            "--cpu-dma-latency-zero",
            "--prefix",
            "r1",
        ]);
        let o = t.rt.options(true, 70);
        assert_eq!(o.core, Some(1));
        assert_eq!(o.fifo_priority, Some(70));
        assert!(!o.lock_memory && o.cpu_dma_latency_zero);
        assert_eq!(t.p.prefix, "r1");
        let t = T::parse_from(["x", "--fifo-priority", "0"]);
        assert_eq!(t.rt.options(true, 80).fifo_priority, None);
        assert_eq!(T::parse_from(["x"]).rt.options(false, 80).fifo_priority, None);
        assert_eq!(Exit::BadInput as u8, 2);
    }
}
