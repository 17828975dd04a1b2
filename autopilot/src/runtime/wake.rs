//! How an autopilot's loop wakes: [`Wake`], and for the timer wake its pacer ([`timer_pacer`]):
//! deadlines every inner period on the plant's period grid, shifted by a phase (`crate::phase`;
//! docs/latency.md says why a timer).

use crate::config::Rates;
use crate::phase::timer_phase_ns;
use ipc_types::clock::{Periodic, PeriodicError};
use ipc_types::mode::RunMode;

/// What wakes the loop in real time (`--wake`): its own timer ([`AutopilotLoop::run_timer`]) or the
/// plant's state event ([`AutopilotLoop::run_event`]).
///
/// [`AutopilotLoop::run_timer`]: super::AutopilotLoop::run_timer
/// [`AutopilotLoop::run_event`]: super::AutopilotLoop::run_event
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Wake {
    Timer,
    Event,
}

impl Wake {
    /// How the loop wakes in `mode`: lock-step always on the plant's state event.
    pub fn in_mode(self, mode: RunMode) -> Self {
        match mode {
            RunMode::Lockstep => Self::Event,
            RunMode::Realtime => self,
        }
    }

    /// `timer` or `event`, the spelling of `--wake` and of the summary's `wake`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Timer => "timer",
            Self::Event => "event",
        }
    }
}

/// Where the timer wake's phase after the plant's tick comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimerPhase {
    /// As given (ns; `--phase-us`), taken modulo the period.
    Fixed(u64),
    /// From the airframe's rank on its core, `step_ns` apart ([`timer_phase_ns`]).
    Rank {
        airframe: usize,
        airframes: usize,
        cores: usize,
        step_ns: u64,
    },
}

/// The pacer of a timer-woken autopilot: `rates`' inner period; the first deadline is the grid point
/// after next from `now_ns` (CLOCK_MONOTONIC ns; the plant's pacer starts the same way, so both share
/// the grid of multiples of the period) plus the phase, at least a period in the future.
pub fn timer_pacer(rates: &Rates, phase: TimerPhase, now_ns: u64) -> Result<Periodic, PeriodicError> {
    let period_ns = (rates.inner_dt_s() * 1e9).round() as u64;
    if period_ns == 0 {
        return Err(PeriodicError::ZeroPeriod);
    }
    let phase_ns = match phase {
        TimerPhase::Fixed(ns) => ns,
        TimerPhase::Rank {
            airframe,
            airframes,
            cores,
            step_ns,
        } => timer_phase_ns(airframe, airframes, cores, period_ns, step_ns),
    } % period_ns;
    Periodic::new(period_ns, (now_ns / period_ns + 2) * period_ns + phase_ns)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn lockstep_always_wakes_on_the_event() {
        use clap::ValueEnum;
        for w in [Wake::Timer, Wake::Event] {
            assert_eq!(w.in_mode(RunMode::Lockstep), Wake::Event);
            assert_eq!(w.in_mode(RunMode::Realtime), w);
            assert_eq!(Some(w.name()), w.to_possible_value().as_ref().map(|v| v.get_name()));
        }
    }

    #[test]
    fn the_first_deadline_is_on_the_grid_plus_the_phase_and_in_the_future() {
        let rates = Rates::default(); // 1 kHz inner
        let rank = TimerPhase::Rank {
            airframe: 3,
            airframes: 10,
            cores: 2,
            step_ns: 80_000,
        };
        for now in [0, 1, 5 * MS - 1, 5 * MS, 5 * MS + 1, 123_456_789_012] {
            for (phase, phase_ns) in [
                (TimerPhase::Fixed(0), 0),
                (TimerPhase::Fixed(250_000), 250_000),
                (TimerPhase::Fixed(MS + 250_000), 250_000),
                (rank, 180_000),
            ] {
                let start = timer_pacer(&rates, phase, now).unwrap().next_deadline_ns();
                assert_eq!(start % MS, phase_ns, "now {now}, {phase:?}");
                assert_eq!(start - phase_ns, (now / MS + 2) * MS, "now {now}, {phase:?}");
                assert!(start > now + MS, "now {now}, {phase:?}: start {start}");
            }
        }
        let rates = Rates {
            inner_hz: 400,
            outer_hz: 100,
        };
        let p = timer_pacer(&rates, TimerPhase::Fixed(0), 0).unwrap();
        assert_eq!((p.period_ns(), p.next_deadline_ns()), (2_500_000, 5_000_000));
    }
}
