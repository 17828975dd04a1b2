//! [`StateSource`]: what produces the airframes' states behind the plant side of the autopilot interface.
//!
//! The plant side (lock-step barrier, held-then-trim commands, dead-autopilot detection, end condition,
//! records) is one runtime; what it drives is a state source. The emulator's [`Fleet`] is one (it
//! integrates the model); a MAVLink bridge is another (its states come from an external simulator, one
//! link per airframe). The autopilots cannot tell them apart.
//!
//! # Contract
//!
//! * **Steps.** The source holds the states of step [`StateSource::step_index`] (step 0: the initial
//!   states). [`StateSource::advance`] hands it the commands for that step; the states of the next step
//!   are there once [`StateSource::poll`] says [`Readiness::Ready`]. The runtime never calls `advance`
//!   twice without a `Ready` in between.
//! * **Who owns time.** The source does: [`SourceState::t_s`] is its time of the state (the emulator's
//!   `k · dt`, a simulator's `time_usec`), and the runtime publishes it unchanged. In lock-step the runtime
//!   reads no clock for plant time at all. In real time the runtime's clock paces the calls: one
//!   `advance` per period, with `periods` = 1 + the missed periods the emulator should integrate to keep
//!   up with the clock; a source fed by a free-running simulator ignores `periods`, sends the commands
//!   and reports the newest states it has.
//! * **Waiting.** `poll(wait_ns)` returns within `wait_ns` (plus the cost of reading what arrived); the
//!   emulator is always `Ready`, a lock-step bridge waits for every link's next step. So the runtime
//!   keeps its supervision (heartbeats, termination, dead peers) running while a simulator is slow.
//! * **Freshness.** An airframe whose source has nothing new (a silent or reconnecting link) reports
//!   `fresh = false`; the runtime marks its state stale so its autopilot holds its safe state.
//! * **Real-time safety.** After construction, `advance`, `poll` and `state` allocate nothing, take no
//!   lock and do no blocking I/O beyond `poll`'s bounded wait.

use crate::dynamics::{Command, State};
use crate::integrator::Fleet;

/// One airframe's state as the source delivers it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SourceState {
    /// The rigid-body state.
    pub state: State,
    /// The command the source applied over the step that produced this state (after its limits).
    pub applied: Command,
    /// The source's time of this state (s).
    pub t_s: f64,
    /// False when the source has no fresh state for this airframe (see the module doc).
    pub fresh: bool,
}

/// What [`StateSource::poll`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Readiness {
    /// Every airframe's state of the current step is there.
    Ready,
    /// Still waiting for some airframe's state of the step (`missing` of them).
    Waiting { missing: usize },
}

/// Produces the airframes' states (see the module doc for the contract).
pub trait StateSource {
    /// Number of airframes.
    fn airframes(&self) -> usize;
    /// Step period (s).
    fn dt_s(&self) -> f64;
    /// Index of the step whose states the source holds.
    fn step_index(&self) -> u64;
    /// Airframe `i`'s state at the current step.
    fn state(&self, i: usize) -> SourceState;
    /// Applies `commands` (one per airframe) from the current step on, for `periods` periods.
    fn advance(&mut self, commands: &[Command], periods: u32);
    /// Waits at most `wait_ns` for the states of the step `advance` started (or, before the first
    /// `advance`, for the initial states).
    fn poll(&mut self, wait_ns: u64) -> Readiness;
}

/// The emulator: every step integrates the model (RK4 with sub-steps), always ready.
impl StateSource for Fleet {
    fn airframes(&self) -> usize {
        self.airframes.len()
    }

    fn dt_s(&self) -> f64 {
        self.dt_s
    }

    fn step_index(&self) -> u64 {
        self.step_index
    }

    fn state(&self, i: usize) -> SourceState {
        let a = &self.airframes[i];
        SourceState {
            state: a.state,
            applied: a.applied,
            t_s: self.t_s,
            fresh: true,
        }
    }

    fn advance(&mut self, commands: &[Command], periods: u32) {
        for _ in 0..periods.max(1) {
            self.step(commands);
        }
    }

    fn poll(&mut self, _wait_ns: u64) -> Readiness {
        Readiness::Ready
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PlantConfig;
    use nalgebra::Vector3;

    #[test]
    fn the_emulator_integrates_the_periods_it_is_given() {
        let cfg = PlantConfig::default();
        let starts = [Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0)];
        let mut a = Fleet::new(&cfg, &starts, 1e-3);
        let mut b = Fleet::new(&cfg, &starts, 1e-3);
        let u = [
            Command {
                col_rad: 0.01,
                ..Command::default()
            },
            Command::default(),
        ];
        assert_eq!(StateSource::poll(&mut a, 0), Readiness::Ready);
        StateSource::advance(&mut a, &u, 3);
        for _ in 0..3 {
            b.step(&u);
        }
        assert_eq!(StateSource::step_index(&a), 3);
        assert_eq!(a.state(0), b.state(0));
        assert!(a.state(0).fresh && a.state(0).t_s == b.t_s);
        assert_eq!(a.state(0).applied.col_rad, 0.01);
    }
}
