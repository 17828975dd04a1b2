//! CLOCK_MONOTONIC time and an absolute-deadline periodic timer.
//!
//! Every timestamp of the flight stack is CLOCK_MONOTONIC in nanoseconds, so that the samples of
//! different processes on one machine can be compared directly (state publish time in the plant
//! against command receive time in the autopilot, say). Loops sleep to *absolute* deadlines
//! (`clock_nanosleep(TIMER_ABSTIME)`): a relative sleep would add each cycle's compute time and
//! wake-up lateness to the period and drift.

/// Nanoseconds per second.
const NS_PER_S: u64 = 1_000_000_000;

/// Current CLOCK_MONOTONIC time in nanoseconds.
///
/// CLOCK_MONOTONIC is system-wide (the same in every process) and never steps back, unlike the
/// wall clock. This does no allocation and no system call on Linux (vDSO).
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    debug_assert_eq!(rc, 0, "clock_gettime(CLOCK_MONOTONIC) failed");
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns`; returns at once if it already has.
///
/// Uses `clock_nanosleep(TIMER_ABSTIME)` so that the wake-up time does not depend on when the
/// sleep started, and sleeps again after a signal (EINTR) so that a signal cannot cut a period
/// short.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / NS_PER_S) as libc::time_t,
        tv_nsec: (deadline_ns % NS_PER_S) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec with tv_nsec < 1e9; the remainder pointer may be null
        // with TIMER_ABSTIME.
        let rc =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        // clock_nanosleep returns the error number itself (it does not set errno). The only other
        // errors are EINVAL (impossible with the timespec above) and ENOTSUP (not for MONOTONIC).
        if rc != libc::EINTR {
            return;
        }
    }
}

/// Waits until `fd` is readable or CLOCK_MONOTONIC reaches `deadline_ns`; true if readable.
///
/// For waiting on a socket (an iceoryx2 `Listener`'s fd, a UDP socket) *until a deadline*. Do not
/// use `Listener::timed_wait` or `UdpSocket::set_read_timeout` for that: both are SO_RCVTIMEO,
/// whose timeout is rounded up to the next scheduler tick (measured here: a plant waiting that way
/// woke 180-240 µs late at p50 instead of 45 µs). `ppoll` uses a high-resolution timer. Retries
/// on EINTR with the time left.
pub fn wait_readable_until_ns(fd: std::os::fd::RawFd, deadline_ns: u64) -> std::io::Result<bool> {
    loop {
        let left_ns = deadline_ns.saturating_sub(monotonic_ns());
        let ts = libc::timespec {
            tv_sec: (left_ns / NS_PER_S) as libc::time_t,
            tv_nsec: (left_ns % NS_PER_S) as libc::c_long,
        };
        let mut pfd = libc::pollfd {
            fd,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask change (null).
        let rc = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        match rc {
            0 => return Ok(false),
            n if n > 0 => {
                if pfd.revents & (libc::POLLERR | libc::POLLNVAL) != 0 && pfd.revents & libc::POLLIN == 0 {
                    return Err(std::io::Error::other(format!(
                        "fd {fd}: poll revents {:#x}",
                        pfd.revents
                    )));
                }
                return Ok(true);
            }
            _ => {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() != Some(libc::EINTR) {
                    return Err(e);
                }
            }
        }
    }
}

/// Where a runtime reads the time: CLOCK_MONOTONIC in the processes ([`MonotonicClock`]), a
/// simulated clock in the runtimes' unit tests, so their policies are tested without waiting.
pub trait Clock {
    /// The current time (ns).
    fn now_ns(&self) -> u64;
}

/// CLOCK_MONOTONIC.
#[derive(Debug, Clone, Copy, Default)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        monotonic_ns()
    }
}

/// A clock that moves only when told to: the simulated time of the runtimes' unit tests (clones
/// share it, so a scripted peer and the runtime under test see the same time).
#[derive(Debug, Clone, Default)]
pub struct ManualClock(std::rc::Rc<std::cell::Cell<u64>>);

impl ManualClock {
    /// Moves the time forward to `t_ns` (never back).
    pub fn advance_to(&self, t_ns: u64) {
        if t_ns > self.0.get() {
            self.0.set(t_ns);
        }
    }
}

impl Clock for ManualClock {
    fn now_ns(&self) -> u64 {
        self.0.get()
    }
}

/// What paces a real-time loop: one [`Tick`] per period on absolute deadlines. [`Periodic`] is the
/// real one; the runtimes' tests script ticks (late ones, missed ones) on a simulated clock.
pub trait Pacer {
    /// Waits for the next deadline.
    fn wait(&mut self) -> Tick;
    /// The deadline after the one last returned (ns).
    fn next_deadline_ns(&self) -> u64;
}

impl Pacer for Periodic {
    fn wait(&mut self) -> Tick {
        Periodic::wait(self)
    }

    fn next_deadline_ns(&self) -> u64 {
        Periodic::next_deadline_ns(self)
    }
}

/// One wake-up of a [`Periodic`] timer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tick {
    /// Index of this deadline: `deadline_ns = start_ns + index * period_ns`. Skipped deadlines
    /// use up indices, so the index tells the loop's phase even after misses.
    pub index: u64,
    /// The absolute deadline this tick was due at (CLOCK_MONOTONIC ns).
    pub deadline_ns: u64,
    /// When the loop woke (CLOCK_MONOTONIC ns).
    pub woke_ns: u64,
    /// `woke_ns - deadline_ns` (0 if the clock read was not after the deadline).
    pub lateness_ns: u64,
    /// Deadlines skipped just before this tick because the loop came back more than a whole
    /// period after them (0 in normal operation).
    pub missed: u64,
}

/// Why a [`Periodic`] timer cannot be made.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PeriodicError {
    /// A period of 0 ns would make every deadline the same instant.
    ZeroPeriod,
}

impl std::fmt::Display for PeriodicError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::ZeroPeriod => write!(f, "period_ns = 0: a periodic timer needs a period of at least 1 ns"),
        }
    }
}

impl std::error::Error for PeriodicError {}

/// An absolute-deadline periodic timer: deadline `k` is `start_ns + k * period_ns`.
///
/// When the loop comes back late by less than a period, the next deadline is kept (the loop
/// catches up at once and keeps its phase). When it comes back after a whole period or more has
/// passed (a host stall, an overrun), the deadlines that are already past by a full period are
/// **skipped and counted** as missed rather than run back to back: a burst of catch-up cycles
/// would feed a controller stale, bunched-up samples and make the overload worse.
#[derive(Debug, Clone)]
pub struct Periodic {
    period_ns: u64,
    start_ns: u64,
    next_index: u64,
    missed_total: u64,
}

impl Periodic {
    /// A timer whose first deadline is `start_ns` (CLOCK_MONOTONIC ns) and then every `period_ns`.
    pub fn new(period_ns: u64, start_ns: u64) -> Result<Self, PeriodicError> {
        if period_ns == 0 {
            return Err(PeriodicError::ZeroPeriod);
        }
        Ok(Self {
            period_ns,
            start_ns,
            next_index: 0,
            missed_total: 0,
        })
    }

    /// The period (ns).
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The deadline the next [`wait`](Self::wait) sleeps to, before any skipping (ns).
    pub fn next_deadline_ns(&self) -> u64 {
        self.deadline_of(self.next_index)
    }

    /// Deadlines missed since the timer was made.
    pub fn missed_total(&self) -> u64 {
        self.missed_total
    }

    /// Sleeps to the next deadline on CLOCK_MONOTONIC and tells how the wake-up went.
    ///
    /// No allocation, no lock: safe in a real-time loop.
    pub fn wait(&mut self) -> Tick {
        self.wait_with(monotonic_ns, sleep_until_ns)
    }

    /// [`wait`](Self::wait) with the clock and the sleep supplied by the caller.
    ///
    /// `now` returns the current time (ns) and `sleep_until` sleeps to an absolute time (ns). This
    /// lets a simulated clock drive the timer (lock-step runs, tests) with exactly the deadline
    /// and miss logic of the real-time loop.
    pub fn wait_with(&mut self, mut now: impl FnMut() -> u64, mut sleep_until: impl FnMut(u64)) -> Tick {
        let before_ns = now();
        let mut index = self.next_index;
        let mut missed = 0;
        let due_ns = self.deadline_of(index);
        // Deadline `index` is "missed" when the next one is already due too: we came back at
        // least a whole period after it. Skip to the latest deadline not after `before_ns`.
        if before_ns >= due_ns.saturating_add(self.period_ns) {
            let latest = (before_ns - self.start_ns) / self.period_ns;
            missed = latest - index;
            index = latest;
        }
        let deadline_ns = self.deadline_of(index);
        sleep_until(deadline_ns);
        let woke_ns = now();
        self.next_index = index + 1;
        self.missed_total += missed;
        Tick {
            index,
            deadline_ns,
            woke_ns,
            lateness_ns: woke_ns.saturating_sub(deadline_ns),
            missed,
        }
    }

    fn deadline_of(&self, index: u64) -> u64 {
        self.start_ns.saturating_add(index.saturating_mul(self.period_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// A simulated clock: `sleep_until` jumps to the deadline (plus a chosen lateness) if it is in
    /// the future, and the test moves time forward by hand to simulate work or stalls.
    struct SimClock {
        now_ns: Cell<u64>,
        wake_lateness_ns: Cell<u64>,
    }

    impl SimClock {
        fn new(now_ns: u64) -> Self {
            Self {
                now_ns: Cell::new(now_ns),
                wake_lateness_ns: Cell::new(0),
            }
        }
        fn tick(&self, timer: &mut Periodic) -> Tick {
            timer.wait_with(
                || self.now_ns.get(),
                |deadline| {
                    if deadline > self.now_ns.get() {
                        self.now_ns.set(deadline + self.wake_lateness_ns.get());
                    }
                },
            )
        }
        fn advance(&self, dt_ns: u64) {
            self.now_ns.set(self.now_ns.get() + dt_ns);
        }
    }

    #[test]
    fn zero_period_is_an_error() {
        assert_eq!(Periodic::new(0, 5).unwrap_err(), PeriodicError::ZeroPeriod);
    }

    #[test]
    fn on_time_ticks_follow_absolute_deadlines() {
        let clock = SimClock::new(0);
        let mut timer = Periodic::new(1_000, 10_000).unwrap();
        clock.wake_lateness_ns.set(30);
        for k in 0..5 {
            let tick = clock.tick(&mut timer);
            assert_eq!(tick.index, k);
            assert_eq!(tick.deadline_ns, 10_000 + k * 1_000);
            assert_eq!(tick.lateness_ns, 30);
            assert_eq!(tick.missed, 0);
            // Work shorter than the period: the next deadline does not drift by the lateness.
            clock.advance(200);
        }
        assert_eq!(timer.missed_total(), 0);
    }

    #[test]
    fn late_by_less_than_a_period_keeps_the_deadline() {
        let clock = SimClock::new(0);
        let mut timer = Periodic::new(1_000, 0).unwrap();
        clock.tick(&mut timer); // deadline 0
        clock.advance(1_700); // overrun: now 1_700, deadline 1_000 is late by 700 < period
        let tick = clock.tick(&mut timer);
        assert_eq!(
            (tick.index, tick.deadline_ns, tick.lateness_ns, tick.missed),
            (1, 1_000, 700, 0)
        );
        // Then back on phase: deadline 2_000 is in the future.
        let tick = clock.tick(&mut timer);
        assert_eq!(
            (tick.index, tick.deadline_ns, tick.lateness_ns, tick.missed),
            (2, 2_000, 0, 0)
        );
    }

    #[test]
    fn a_stall_skips_and_counts_missed_deadlines_without_bursting() {
        let clock = SimClock::new(0);
        let mut timer = Periodic::new(1_000, 0).unwrap();
        clock.tick(&mut timer); // deadline 0 at t=0
        clock.advance(4_250); // stall: deadlines 1000, 2000, 3000 passed by a full period
        let tick = clock.tick(&mut timer);
        assert_eq!(tick.index, 4);
        assert_eq!(tick.deadline_ns, 4_000);
        assert_eq!(tick.lateness_ns, 250);
        assert_eq!(tick.missed, 3);
        // No burst: the next tick waits for 5_000.
        let tick = clock.tick(&mut timer);
        assert_eq!((tick.index, tick.deadline_ns, tick.missed), (5, 5_000, 0));
        assert_eq!(timer.missed_total(), 3);
    }

    #[test]
    fn exactly_one_period_late_counts_one_miss() {
        let clock = SimClock::new(0);
        let mut timer = Periodic::new(1_000, 0).unwrap();
        clock.tick(&mut timer);
        clock.advance(2_000); // deadline 1000 passed by exactly one period: 2000 is due now
        let tick = clock.tick(&mut timer);
        assert_eq!((tick.index, tick.missed, tick.lateness_ns), (2, 1, 0));
    }

    #[test]
    fn real_clock_is_monotonic_and_sleep_reaches_the_deadline() {
        let a = monotonic_ns();
        let deadline = a + 200_000;
        sleep_until_ns(deadline);
        let b = monotonic_ns();
        // Ordering only, never a wall-clock bound: the sleep never returns early.
        assert!(b >= deadline);
        sleep_until_ns(a); // a past deadline returns at once
        assert!(monotonic_ns() >= b);
    }

    #[test]
    fn wait_readable_times_out_at_the_deadline_or_sees_data() {
        use std::os::fd::AsRawFd;
        let (a, b) = std::os::unix::net::UnixDatagram::pair().unwrap();
        let deadline = monotonic_ns() + 300_000;
        assert!(!wait_readable_until_ns(b.as_raw_fd(), deadline).unwrap());
        assert!(
            monotonic_ns() >= deadline,
            "never returns before the deadline without data"
        );
        a.send(b"x").unwrap();
        assert!(wait_readable_until_ns(b.as_raw_fd(), monotonic_ns() + 10_000_000_000).unwrap());
        assert!(
            wait_readable_until_ns(b.as_raw_fd(), 0).unwrap(),
            "a past deadline still reports ready data"
        );
        // poll ignores negative fds: nothing is ever readable there.
        assert!(!wait_readable_until_ns(-1, 0).unwrap());
    }

    #[test]
    fn real_periodic_reports_consistent_ticks() {
        let start = monotonic_ns() + 100_000;
        let mut timer = Periodic::new(200_000, start).unwrap();
        let mut last_index = None;
        for _ in 0..5 {
            let tick = timer.wait();
            assert!(tick.woke_ns >= tick.deadline_ns);
            assert_eq!(tick.lateness_ns, tick.woke_ns - tick.deadline_ns);
            assert_eq!(tick.deadline_ns, start + tick.index * 200_000);
            if let Some(prev) = last_index {
                assert_eq!(tick.index, prev + 1 + tick.missed);
            }
            last_index = Some(tick.index);
        }
    }
}
