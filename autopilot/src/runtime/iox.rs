//! [`IoxPlantPorts`]: [`PlantPorts`] over the stack's iceoryx2 services, for the autopilot process.

use super::ports::PlantPorts;
use iceoryx2::prelude::*;
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns};
use ipc_types::peer_watch::PeerWatch;
use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample};
use ipc_types::services::{self, CmdPub, Event, Listener, Notifier, PortsError, PubSub, StackServices};
use ipc_types::services::{StateSub, StatusPub};
use ipc_types::supervision::PeerState;
use std::time::Duration;

/// Shortest time between two listings of the plant's node when the state is stale (ms). The answer
/// only decides when to exit (the stale state already holds attitude level), so it need not come at
/// the plant's 10 ms: at 20 airframes, 100 Hz listings from every autopilot under load took 8 % of the
/// machine.
pub const PLANT_POKE_MIN_MS: u64 = 250;
/// Routine listing of the plant's node (ms).
pub const PLANT_POLL_MS: u64 = 2_000;

/// Airframe I's ports: the state subscribers of every airframe (its own with room for `pending`
/// states), its `state_ready` listener, command publisher, the shared `cmd_ready` notifier and
/// `status` publisher, and a [`PeerWatch`] over the plant's node.
pub struct IoxPlantPorts {
    me: usize,
    subs: Vec<StateSub>,
    ready: Listener,
    cmd: CmdPub,
    cmd_ready: Notifier,
    status: StatusPub,
    watch: PeerWatch,
    _state_f: Vec<PubSub<AirframeStateSample>>,
    _ready_f: Event,
    _cmd_f: PubSub<ActuatorCommandSample>,
    _cmd_ready_f: Event,
    _status_f: PubSub<StatusSample>,
}

impl IoxPlantPorts {
    /// Opens airframe `me`'s services on `node` (before the plan, so the first lock-step state reaches
    /// it); `pending` is the own subscriber's buffer.
    pub fn open(node: &Node<ipc::Service>, svc: &StackServices, me: usize, pending: usize) -> Result<Self, PortsError> {
        let n = svc.n_airframes();
        let mut state_f = Vec::with_capacity(n);
        let mut subs = Vec::with_capacity(n);
        for j in 0..n {
            let f = svc.state(node, j)?;
            let depth = if j == me { pending } else { 2 };
            subs.push(services::port(
                svc.name("state"),
                f.subscriber_builder().buffer_size(depth).create(),
            )?);
            state_f.push(f);
        }
        let rf = svc.state_ready(node, me)?;
        let ready = services::port(svc.name("state_ready"), rf.listener_builder().create())?;
        let cf = svc.command(node, me)?;
        let cmd = services::port(svc.name("cmd"), cf.publisher_builder().max_loaned_samples(1).create())?;
        let crf = svc.command_ready(node)?;
        let cmd_ready = services::port(svc.name("cmd_ready"), crf.notifier_builder().create())?;
        let sf = svc.status(node)?;
        let status = services::port(svc.name("status"), sf.publisher_builder().create())?;
        let watch = PeerWatch::spawn_with(
            vec![services::plant_node_name(svc.prefix())],
            Duration::from_millis(PLANT_POLL_MS),
            Duration::from_millis(PLANT_POKE_MIN_MS),
        )
        .map_err(PortsError::Watch)?;
        Ok(Self {
            me,
            subs,
            ready,
            cmd,
            cmd_ready,
            status,
            watch,
            _state_f: state_f,
            _ready_f: rf,
            _cmd_f: cf,
            _cmd_ready_f: crf,
            _status_f: sf,
        })
    }
}

impl PlantPorts for IoxPlantPorts {
    fn receive_own(&mut self) -> Option<AirframeStateSample> {
        self.receive_neighbour(self.me)
    }

    fn receive_neighbour(&mut self, j: usize) -> Option<AirframeStateSample> {
        match self.subs[j].receive() {
            Ok(Some(s)) => Some(*s.payload()),
            _ => None,
        }
    }

    fn publish_command(&mut self, c: &ActuatorCommandSample) {
        let _ = self.cmd.send_copy(*c);
        let _ = self.cmd_ready.notify();
    }

    fn publish_status(&mut self, s: &StatusSample) {
        let _ = self.status.send_copy(*s);
    }

    /// Drains the listener first (iceoryx2 sends a wake-up datagram only while the listener is idle),
    /// then `ppoll`s its descriptor until a state is announced or `until_ns`.
    fn wait_state_until(&mut self, until_ns: u64) {
        let mut woken = false;
        let _ = self.ready.try_wait(|_| woken = true);
        if woken || monotonic_ns() >= until_ns {
            return;
        }
        // SAFETY: the descriptor belongs to `ready`, which lives as long as `self`.
        let fd = unsafe { self.ready.file_descriptor().native_handle() };
        if let Ok(true) = wait_readable_until_ns(fd, until_ns) {
            let _ = self.ready.try_wait(|_| {});
        }
    }

    fn yield_now(&mut self) {
        std::thread::yield_now();
    }

    fn plant(&self) -> PeerState {
        self.watch.state(0)
    }

    fn poke_plant(&self) {
        self.watch.poke();
    }
}
