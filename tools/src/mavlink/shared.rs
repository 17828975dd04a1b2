//! The bridge's [`MavlinkSource`] shared by the three places of the runtime that touch the simulator:
//! the state source ([`SharedSource`]), the ports, which in real time forward each command to the
//! simulator as it arrives ([`ForwardingPorts`]), and the pacer (`super::pacer::SimPacer`). They are
//! called one after another from the runtime's one thread, never inside each other, so a `RefCell`
//! (no lock, no allocation) is enough.
//!
//! Why commands are forwarded as they arrive: the simulator steps on its own clock with the newest
//! command it has. The runtime latches a command between ticks and hands it to the source at the next
//! tick, which for the bridge is the simulator's next step, after the simulator has already integrated
//! it with the older command. Forwarding at once gives the simulator the command computed from step k
//! before it integrates step k → k+1, as the emulator's real-time loop applies it; the tick sends the
//! latched command only where nothing was forwarded since the last tick (a held or trim command), so
//! every link carries one command per period at least, as PX4's does.

use super::source::MavlinkSource;
use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample};
use ipc_types::supervision::PeerState;
use plant::runtime::AutopilotPorts;
use plant::{Command, Readiness, SourceState, StateSource};
use std::cell::{Cell, RefCell};
use std::rc::Rc;

/// The bridge's source, shared.
#[derive(Clone)]
pub struct SharedSource(pub Rc<RefCell<MavlinkSource>>);

impl StateSource for SharedSource {
    fn airframes(&self) -> usize {
        self.0.borrow().airframes()
    }

    fn dt_s(&self) -> f64 {
        self.0.borrow().dt_s()
    }

    fn step_index(&self) -> u64 {
        self.0.borrow().step_index()
    }

    fn state(&self, i: usize) -> SourceState {
        self.0.borrow().state(i)
    }

    fn advance(&mut self, commands: &[Command], periods: u32) {
        self.0.borrow_mut().advance(commands, periods);
    }

    fn poll(&mut self, wait_ns: u64) -> Readiness {
        self.0.borrow_mut().poll(wait_ns)
    }
}

/// `inner`'s ports. In real time (`realtime`) they read the links while the runtime waits for commands
/// and, once `forward` is set (from the first tick: during the start barrier the simulator holds the
/// airframes at their initial states too), send every command taken to its simulator at once (see
/// the module doc). In lock-step they are `inner`'s: the simulator waits for the answers.
pub struct ForwardingPorts<A> {
    pub inner: A,
    src: Rc<RefCell<MavlinkSource>>,
    realtime: bool,
    forward: Rc<Cell<bool>>,
}

impl<A: AutopilotPorts> ForwardingPorts<A> {
    pub fn new(inner: A, src: Rc<RefCell<MavlinkSource>>, realtime: bool, forward: Rc<Cell<bool>>) -> Self {
        Self {
            inner,
            src,
            realtime,
            forward,
        }
    }
}

impl<A: AutopilotPorts> AutopilotPorts for ForwardingPorts<A> {
    fn publish_state(&mut self, i: usize, s: &AirframeStateSample) {
        self.inner.publish_state(i, s);
    }

    fn notify(&mut self, i: usize) {
        self.inner.notify(i);
    }

    fn receive_command(&mut self, i: usize) -> Option<ActuatorCommandSample> {
        let c = self.inner.receive_command(i)?;
        if self.forward.get() {
            self.src
                .borrow_mut()
                .forward(i, &Command::from_array(c.u_rad), c.step_index);
        }
        Some(c)
    }

    fn update_connections(&mut self, i: usize) {
        self.inner.update_connections(i);
    }

    /// Reads the links first, so what the simulator sends while the runtime waits for commands (the
    /// start barrier, the latch window) does not pile up in the sockets.
    fn wait_commands_until(&mut self, until_ns: u64) {
        if self.realtime {
            self.src.borrow_mut().service();
        }
        self.inner.wait_commands_until(until_ns);
    }

    fn peer(&self, i: usize) -> PeerState {
        self.inner.peer(i)
    }

    fn poke_peers(&self) {
        self.inner.poke_peers();
    }

    fn publish_status(&mut self, s: &StatusSample) {
        self.inner.publish_status(s);
    }
}
