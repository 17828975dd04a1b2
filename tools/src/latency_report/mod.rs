//! The latency report of a run: per-process HdrHistogram interval logs and the same-run baselines,
//! summarised, plotted and judged against the attitude period.
//!
//! * [`run_dir`]: which files of a run folder hold what (the one place the file names are set).
//! * [`summary`]: count and percentiles of one histogram.
//! * [`verdict`]: the pure pass/fail logic (ratios to the baselines, not absolute times, because
//!   the machines are shared VMs).
//! * [`report`]: the whole report (tables, verdict), as text and JSON.
//! * [`plot`]: the PNG percentile plot.
//! * [`cyclictest`]: running Debian's `cyclictest` and reading its histogram.
//! * [`udp`]: the datagrams of the UDP loopback baseline.
//! * [`rt_args`]: the real-time options the baseline tools share.

pub mod cyclictest;
pub mod plot;
pub mod report;
pub mod rt_args;
pub mod run_dir;
pub mod summary;
pub mod udp;
pub mod verdict;
