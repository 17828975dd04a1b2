//! [`SimPacer`]: the bridge's real-time clock is the simulator. The emulator's real-time loop ticks on
//! its own deadlines because it makes the states; a simulator behind MAVLink makes them on its own
//! clock, so a tick on the bridge's clock would find zero or two new states as the two clocks' phases
//! wander (a state published twice, or one lost). The pacer ticks when the simulator's next step is in:
//! when every fresh link delivered a step newer than the one last reported, or [`SimPacer::gather_ns`]
//! after the first did (a late link does not hold the others back for long: a simulator sends its
//! airframes one after another, 10 of them took up to 0.4 ms on the shared VM), or, if none came,
//! [`SIMULATOR_SILENT_PERIODS`] periods after the last tick and every period after that (so the runtime
//! keeps supervising a silent simulator: heartbeats, dead autopilots, termination; those ticks publish
//! nothing). A simulator late by less than that is waited for: its late step is published, not lost.
//!
//! Its [`Tick`]: `deadline_ns` is one period after the last tick (the expected arrival; `lateness_ns`
//! is how much later the step came), `missed` the simulator's steps that arrived in between and are
//! not published (the bridge was late by a period or more). `next_deadline_ns` is a quarter period
//! before the expected arrival: the runtime latches (and the bridge forwards) commands until then,
//! and then the pacer watches the links.

use super::source::MavlinkSource;
use ipc_types::clock::{monotonic_ns, Pacer, Tick};
use plant::StateSource;
use std::cell::RefCell;
use std::rc::Rc;

/// Periods without a new step after which the pacer ticks anyway.
pub const SIMULATOR_SILENT_PERIODS: u64 = 5;

/// Ticks on the simulator's steps (see the module doc).
pub struct SimPacer {
    src: Rc<RefCell<MavlinkSource>>,
    period_ns: u64,
    /// How long after the first link's new step the others are waited for (ns).
    pub gather_ns: u64,
    index: u64,
    expected_ns: u64,
    /// The last tick found no new step.
    silent: bool,
}

impl SimPacer {
    /// A pacer over `src` whose simulator steps every `period_ns`; the first step is expected at
    /// `start_ns`. The others are gathered for half a period.
    pub fn new(src: Rc<RefCell<MavlinkSource>>, period_ns: u64, start_ns: u64) -> Self {
        Self {
            src,
            period_ns,
            gather_ns: period_ns / 2,
            index: 0,
            expected_ns: start_ns,
            silent: false,
        }
    }
}

impl Pacer for SimPacer {
    fn wait(&mut self) -> Tick {
        let expected = self.expected_ns;
        // Once silent, a tick every period.
        let silent_at = if self.silent {
            expected
        } else {
            expected + (SIMULATOR_SILENT_PERIODS - 1) * self.period_ns
        };
        let mut first_new: Option<u64> = None;
        loop {
            let a = self.src.borrow_mut().arrivals();
            let now = monotonic_ns();
            if a.new > 0 && first_new.is_none() {
                first_new = Some(now);
            }
            let gathered = matches!(first_new, Some(t) if a.waiting == 0 || now >= t + self.gather_ns);
            if gathered || (first_new.is_none() && now >= silent_at) {
                let mut src = self.src.borrow_mut();
                let step = src.step_index();
                let missed = match (first_new, a.newest_step) {
                    (Some(_), Some(n)) => n.saturating_sub(step + 1),
                    _ => 0,
                };
                let t = &mut src.ticks;
                match first_new {
                    None => t.silent += 1,
                    Some(_) if a.waiting == 0 => t.complete += 1,
                    Some(_) => t.gathered += 1,
                }
                t.skipped += missed;
                drop(src);
                let tick = Tick {
                    index: self.index,
                    deadline_ns: expected,
                    woke_ns: now,
                    lateness_ns: now.saturating_sub(expected),
                    missed,
                };
                self.index += 1;
                self.expected_ns = now + self.period_ns;
                self.silent = first_new.is_none();
                return tick;
            }
            let until = match first_new {
                Some(t) => t + self.gather_ns,
                None => silent_at,
            };
            self.src.borrow_mut().wait_links(until.saturating_sub(now));
        }
    }

    fn next_deadline_ns(&self) -> u64 {
        self.expected_ns - self.period_ns / 4
    }
}
