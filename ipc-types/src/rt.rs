//! Real-time set-up of a process or thread: core pinning, SCHED_FIFO, mlockall, timer slack and
//! `/dev/cpu_dma_latency`, each with a clear message and a fallback when the system refuses.
//!
//! A flight process must still run where it is not allowed real-time privileges (a developer's
//! container, a CI runner): it then runs SCHED_OTHER and says so once, at start-up, instead of
//! failing. [`apply`] never panics and never stops the process.
//!
//! Scope: pinning, the scheduling policy and the timer slack apply to the **calling thread** (and
//! are inherited by threads it spawns afterwards); mlockall and the cpu_dma_latency request apply
//! to the whole process (the latter for as long as [`RtReport`] lives). Call [`apply`] at the top
//! of the real-time thread, and [`run_as_normal_thread`] at the top of helper threads that must
//! not inherit SCHED_FIFO (loggers).

use std::fmt;
use std::fs::File;
use std::io::Write;

/// What real-time set-up to ask for. `Default` asks for nothing.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RtOptions {
    /// Pin the calling thread to this CPU core (core_affinity id, i.e. the Linux CPU number).
    pub core: Option<usize>,
    /// Run the calling thread SCHED_FIFO at this priority (1..=99).
    pub fifo_priority: Option<i32>,
    /// Lock all current and future pages in RAM (mlockall MCL_CURRENT | MCL_FUTURE), so that no
    /// page fault stalls the loop.
    pub lock_memory: bool,
    /// Set the calling thread's timer slack (ns). 1 ns makes SCHED_OTHER timer wake-ups punctual;
    /// the kernel ignores slack for SCHED_FIFO threads.
    pub timer_slack_ns: Option<u64>,
    /// Hold `/dev/cpu_dma_latency` at 0 while the report lives: idle CPUs poll instead of halting,
    /// which is what gives cyclictest its edge on these VMs and roughly halves cross-core wake-ups.
    pub cpu_dma_latency_zero: bool,
}

impl RtOptions {
    /// What the stack's control loops ask for: pinned to `core`, memory locked if `lock_memory`, 1 ns
    /// timer slack, and in `realtime` mode only, SCHED_FIFO at `fifo_priority` (if > 0) and
    /// `/dev/cpu_dma_latency` held at 0 if `cpu_dma_latency_zero` (lock-step runs stay SCHED_OTHER
    /// and let idle CPUs halt). One place, so the plant and the autopilots cannot drift apart.
    pub fn control_loop(
        core: Option<usize>,
        realtime: bool,
        fifo_priority: i32,
        lock_memory: bool,
        cpu_dma_latency_zero: bool,
    ) -> Self {
        Self {
            core,
            fifo_priority: (realtime && fifo_priority > 0).then_some(fifo_priority),
            lock_memory,
            timer_slack_ns: Some(1),
            cpu_dma_latency_zero: realtime && cpu_dma_latency_zero,
        }
    }
}

/// How one requested step went.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// Not asked for.
    NotRequested,
    /// Applied as asked.
    Applied,
    /// Refused or impossible; the message says why and what runs instead.
    Failed(String),
}

/// What [`apply`] did. Keep it alive as long as the real-time loop runs: it holds the
/// `/dev/cpu_dma_latency` file open, and closing the file ends the request.
#[derive(Debug)]
pub struct RtReport {
    /// The core the thread is pinned to, if pinning was applied.
    pub core: Option<usize>,
    /// The SCHED_FIFO priority in force, if SCHED_FIFO was applied.
    pub fifo_priority: Option<i32>,
    /// Whether mlockall succeeded.
    pub memory_locked: bool,
    /// The timer slack in force, if it was set.
    pub timer_slack_ns: Option<u64>,
    /// The open `/dev/cpu_dma_latency` (holding 0), if that request succeeded.
    pub cpu_dma_latency: Option<File>,
    /// One entry per step, in the order applied: pinning, SCHED_FIFO, mlockall, timer slack,
    /// cpu_dma_latency.
    pub steps: Vec<(&'static str, Step)>,
}

impl RtReport {
    /// True when every requested step was applied.
    pub fn all_applied(&self) -> bool {
        self.steps.iter().all(|(_, s)| !matches!(s, Step::Failed(_)))
    }

    /// The failure messages, one line each (empty when everything asked for was applied).
    pub fn failures(&self) -> impl Iterator<Item = &str> {
        self.steps.iter().filter_map(|(_, s)| match s {
            Step::Failed(m) => Some(m.as_str()),
            _ => None,
        })
    }
}

impl fmt::Display for RtReport {
    /// One line: what is in force, then the failures, e.g.
    /// `rt: core 1, SCHED_FIFO 80, mlockall, timer slack 1 ns, cpu_dma_latency 0`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts: Vec<String> = Vec::new();
        if let Some(c) = self.core {
            parts.push(format!("core {c}"));
        }
        match self.fifo_priority {
            Some(p) => parts.push(format!("SCHED_FIFO {p}")),
            None => parts.push("SCHED_OTHER".to_string()),
        }
        if self.memory_locked {
            parts.push("mlockall".to_string());
        }
        if let Some(s) = self.timer_slack_ns {
            parts.push(format!("timer slack {s} ns"));
        }
        if self.cpu_dma_latency.is_some() {
            parts.push("cpu_dma_latency 0".to_string());
        }
        write!(f, "rt: {}", parts.join(", "))?;
        for m in self.failures() {
            write!(f, "; {m}")?;
        }
        Ok(())
    }
}

/// Applies `opts` to the calling thread/process; every refused step falls back and is reported.
pub fn apply(opts: &RtOptions) -> RtReport {
    let mut report = RtReport {
        core: None,
        fifo_priority: None,
        memory_locked: false,
        timer_slack_ns: None,
        cpu_dma_latency: None,
        steps: Vec::with_capacity(5),
    };

    let step = match opts.core {
        None => Step::NotRequested,
        Some(core) => match pin_to_core(core) {
            Ok(()) => {
                report.core = Some(core);
                Step::Applied
            }
            Err(m) => Step::Failed(m),
        },
    };
    report.steps.push(("pinning", step));

    let step = match opts.fifo_priority {
        None => Step::NotRequested,
        Some(prio) => match set_fifo(prio) {
            Ok(()) => {
                report.fifo_priority = Some(prio);
                Step::Applied
            }
            Err(m) => Step::Failed(m),
        },
    };
    report.steps.push(("SCHED_FIFO", step));

    let step = if !opts.lock_memory {
        Step::NotRequested
    } else {
        // SAFETY: plain system call without pointers.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            report.memory_locked = true;
            Step::Applied
        } else {
            Step::Failed(format!(
                "mlockall not permitted ({}): pages may be swapped or faulted in",
                errno_name()
            ))
        }
    };
    report.steps.push(("mlockall", step));

    let step = match opts.timer_slack_ns {
        None => Step::NotRequested,
        Some(ns) => {
            // SAFETY: PR_SET_TIMERSLACK takes an unsigned long by value; the other args are unused.
            let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
            if rc == 0 {
                report.timer_slack_ns = Some(ns);
                Step::Applied
            } else {
                Step::Failed(format!(
                    "timer slack {ns} ns not set ({}): default 50 µs slack",
                    errno_name()
                ))
            }
        }
    };
    report.steps.push(("timer slack", step));

    let step = if !opts.cpu_dma_latency_zero {
        Step::NotRequested
    } else {
        match hold_cpu_dma_latency_zero() {
            Ok(file) => {
                report.cpu_dma_latency = Some(file);
                Step::Applied
            }
            Err(m) => Step::Failed(m),
        }
    };
    report.steps.push(("cpu_dma_latency", step));

    report
}

/// Makes the calling thread SCHED_OTHER (nice 0 policy), whatever it inherited.
///
/// A helper thread spawned by a SCHED_FIFO thread inherits SCHED_FIFO; a logger or writer thread
/// must not compete with the control loop, so it calls this first. Lowering the policy is always
/// permitted; the error names errno if the kernel still refuses.
pub fn run_as_normal_thread() -> Result<(), String> {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!("SCHED_OTHER not set ({})", errno_name()))
    }
}

fn pin_to_core(core: usize) -> Result<(), String> {
    let ids = core_affinity::get_core_ids().unwrap_or_default();
    let Some(id) = ids.iter().copied().find(|c| c.id == core) else {
        let known: Vec<String> = ids.iter().map(|c| c.id.to_string()).collect();
        return Err(format!(
            "core {core} not available (cores: {}): not pinned",
            known.join(",")
        ));
    };
    if core_affinity::set_for_current(id) {
        Ok(())
    } else {
        Err(format!("pinning to core {core} refused ({}): not pinned", errno_name()))
    }
}

fn set_fifo(prio: i32) -> Result<(), String> {
    // SAFETY: plain system calls without pointers.
    let (min, max) = unsafe {
        (
            libc::sched_get_priority_min(libc::SCHED_FIFO),
            libc::sched_get_priority_max(libc::SCHED_FIFO),
        )
    };
    if prio < min || prio > max {
        return Err(format!(
            "SCHED_FIFO {prio} out of range {min}..={max}: running SCHED_OTHER"
        ));
    }
    let param = libc::sched_param { sched_priority: prio };
    // SAFETY: `param` is a valid sched_param; pid 0 is the calling thread.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "SCHED_FIFO {prio} not permitted ({}): running SCHED_OTHER",
            errno_name()
        ))
    }
}

fn hold_cpu_dma_latency_zero() -> Result<File, String> {
    const PATH: &str = "/dev/cpu_dma_latency";
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .open(PATH)
        .map_err(|e| format!("{PATH} not opened ({}): CPUs may enter deep idle", io_name(&e)))?;
    // The PM QoS interface takes a binary s32 (microseconds).
    file.write_all(&0i32.to_ne_bytes())
        .map_err(|e| format!("{PATH} not written ({}): CPUs may enter deep idle", io_name(&e)))?;
    Ok(file)
}

/// The symbolic name of the last OS error, e.g. `EPERM`.
fn errno_name() -> String {
    io_name(&std::io::Error::last_os_error())
}

fn io_name(e: &std::io::Error) -> String {
    let name = match e.raw_os_error() {
        Some(libc::EPERM) => "EPERM",
        Some(libc::EACCES) => "EACCES",
        Some(libc::EINVAL) => "EINVAL",
        Some(libc::ENOMEM) => "ENOMEM",
        Some(libc::ENOENT) => "ENOENT",
        Some(libc::ESRCH) => "ESRCH",
        Some(libc::EAGAIN) => "EAGAIN",
        Some(libc::EROFS) => "EROFS",
        _ => return e.to_string(),
    };
    name.to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn control_loop_options() {
        let o = RtOptions::control_loop(Some(1), true, 80, true, false);
        assert_eq!(
            (o.core, o.fifo_priority, o.lock_memory, o.timer_slack_ns),
            (Some(1), Some(80), true, Some(1))
        );
        assert!(!o.cpu_dma_latency_zero);
        assert!(RtOptions::control_loop(None, true, 80, false, true).cpu_dma_latency_zero);
        assert_eq!(RtOptions::control_loop(None, true, 0, false, false).fifo_priority, None);
        // Lock-step: neither SCHED_FIFO nor the idle-policy request.
        let o = RtOptions::control_loop(None, false, 80, false, true);
        assert_eq!((o.fifo_priority, o.cpu_dma_latency_zero), (None, false));
    }

    use super::*;

    #[test]
    fn nothing_requested_applies_nothing() {
        let r = apply(&RtOptions::default());
        assert!(r.all_applied());
        assert_eq!(r.steps.len(), 5);
        assert!(r.steps.iter().all(|(_, s)| *s == Step::NotRequested));
        assert_eq!(r.to_string(), "rt: SCHED_OTHER");
    }

    #[test]
    fn impossible_requests_fall_back_with_a_message() {
        // Run in a thread so the test harness thread keeps its settings.
        std::thread::spawn(|| {
            let r = apply(&RtOptions {
                core: Some(100_000),
                fifo_priority: Some(1000),
                ..Default::default()
            });
            assert!(!r.all_applied());
            assert_eq!(r.core, None);
            assert_eq!(r.fifo_priority, None);
            let text = r.to_string();
            assert!(text.contains("core 100000 not available"), "{text}");
            assert!(text.contains("SCHED_FIFO 1000 out of range"), "{text}");
            assert!(text.contains("running SCHED_OTHER"), "{text}");
        })
        .join()
        .unwrap();
    }

    #[test]
    fn timer_slack_and_normal_thread_are_always_permitted() {
        std::thread::spawn(|| {
            let r = apply(&RtOptions {
                timer_slack_ns: Some(1),
                ..Default::default()
            });
            assert_eq!(r.timer_slack_ns, Some(1));
            // SAFETY: PR_GET_TIMERSLACK takes no pointer.
            let slack = unsafe { libc::prctl(libc::PR_GET_TIMERSLACK, 0, 0, 0, 0) };
            assert_eq!(slack, 1);
            run_as_normal_thread().unwrap();
            // SAFETY: pid 0 = calling thread.
            assert_eq!(unsafe { libc::sched_getscheduler(0) }, libc::SCHED_OTHER);
        })
        .join()
        .unwrap();
    }

    /// Whether this process may use SCHED_FIFO at `prio`, decided independently of `apply`: the
    /// CAP_SYS_NICE capability (bit 23 of CapEff in /proc/self/status) or an RLIMIT_RTPRIO of at least
    /// `prio`.
    fn fifo_permitted(prio: u64) -> bool {
        let status = std::fs::read_to_string("/proc/self/status").unwrap();
        let cap_eff = status
            .lines()
            .find_map(|l| l.strip_prefix("CapEff:"))
            .map(|v| u64::from_str_radix(v.trim(), 16).unwrap())
            .unwrap();
        let mut lim = libc::rlimit {
            rlim_cur: 0,
            rlim_max: 0,
        };
        // SAFETY: a valid rlimit out-pointer.
        assert_eq!(unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut lim) }, 0);
        cap_eff & (1 << 23) != 0 || lim.rlim_cur >= prio
    }

    #[test]
    fn fifo_applies_exactly_when_permitted_and_reports_why_not() {
        let permitted = fifo_permitted(10);
        std::thread::spawn(move || {
            let r = apply(&RtOptions {
                fifo_priority: Some(10),
                ..Default::default()
            });
            // SAFETY: pid 0 = calling thread.
            let policy = unsafe { libc::sched_getscheduler(0) };
            if permitted {
                assert_eq!(r.fifo_priority, Some(10), "{r}");
                assert_eq!(policy, libc::SCHED_FIFO);
            } else {
                assert_eq!(r.fifo_priority, None, "{r}");
                assert_eq!(policy, libc::SCHED_OTHER);
                assert!(r.failures().next().unwrap().contains("not permitted"), "{r}");
            }
        })
        .join()
        .unwrap();
    }
}
