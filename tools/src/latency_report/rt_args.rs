//! The real-time command-line options the baseline tools share, so that a baseline is run with
//! exactly the settings of the loop it is compared to.

use ipc_types::rt::RtOptions;

/// `--priority`, `--no-mlock`, `--timer-slack-ns`, `--cpu-dma-latency-zero` (the core is per tool).
#[derive(clap::Args, Debug, Clone)]
pub struct RtArgs {
    /// SCHED_FIFO priority of the loop (0 = SCHED_OTHER). Falls back to SCHED_OTHER with a message
    /// where it is not permitted.
    #[arg(long, default_value_t = 80)]
    pub priority: i32,
    /// Do not mlockall.
    #[arg(long)]
    pub no_mlock: bool,
    /// Timer slack of the loop thread (ns; only matters under SCHED_OTHER).
    #[arg(long, default_value_t = 1)]
    pub timer_slack_ns: u64,
    /// Hold /dev/cpu_dma_latency at 0 while running (as cyclictest does by default).
    #[arg(long)]
    pub cpu_dma_latency_zero: bool,
}

impl RtArgs {
    /// The options for a thread pinned to `core`.
    pub fn options(&self, core: Option<usize>) -> RtOptions {
        RtOptions {
            core,
            fifo_priority: (self.priority > 0).then_some(self.priority),
            lock_memory: !self.no_mlock,
            timer_slack_ns: Some(self.timer_slack_ns),
            cpu_dma_latency_zero: self.cpu_dma_latency_zero,
        }
    }
}
