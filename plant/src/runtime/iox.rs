//! [`IoxAutopilotPorts`]: [`AutopilotPorts`] over the stack's iceoryx2 services, for the plant process
//! and any bridge that takes its place.

use super::ports::AutopilotPorts;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns};
use ipc_types::peer_watch::PeerWatch;
use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample};
use ipc_types::services::{self, CmdSub, Event, Listener, Notifier, PortsError, PubSub, StackServices};
use ipc_types::services::{StatePub, StatusPub};
use ipc_types::supervision::PeerState;

/// The plant side's ports: per airframe a state publisher, a `state_ready` notifier and a command
/// subscriber; the shared `cmd_ready` listener and `status` publisher; a [`PeerWatch`] over the
/// autopilots' nodes. Dropping it removes the ports (and with the node, their shared memory).
pub struct IoxAutopilotPorts {
    state_pubs: Vec<StatePub>,
    ready: Vec<Notifier>,
    cmd_subs: Vec<CmdSub>,
    cmd_ready: Listener,
    status: StatusPub,
    watch: PeerWatch,
    // Port factories outlive their ports.
    _state_f: Vec<PubSub<AirframeStateSample>>,
    _ready_f: Vec<Event>,
    _cmd_f: Vec<PubSub<ActuatorCommandSample>>,
    _cmd_ready_f: Event,
    _status_f: PubSub<StatusSample>,
}

impl IoxAutopilotPorts {
    /// Opens (or creates) every service of `svc` the plant side uses, on `node`, and starts watching
    /// the autopilots' nodes. Call before waiting for the plan, so autopilots that start early find the
    /// services.
    pub fn open(node: &Node<ipc::Service>, svc: &StackServices) -> Result<Self, PortsError> {
        let n = svc.n_airframes();
        let (mut fs, mut fe, mut fc) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        let (mut state_pubs, mut ready, mut cmd_subs) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            let s = svc.state(node, i)?;
            state_pubs.push(services::port(
                svc.name("state"),
                s.publisher_builder().max_loaned_samples(1).create(),
            )?);
            let e = svc.state_ready(node, i)?;
            ready.push(services::port(svc.name("state_ready"), e.notifier_builder().create())?);
            let c = svc.command(node, i)?;
            cmd_subs.push(services::port(
                svc.name("cmd"),
                c.subscriber_builder().buffer_size(services::SAMPLE_BUFFER).create(),
            )?);
            fs.push(s);
            fe.push(e);
            fc.push(c);
        }
        let cr = svc.command_ready(node)?;
        let cmd_ready = services::port(svc.name("cmd_ready"), cr.listener_builder().create())?;
        let st = svc.status(node)?;
        let status = services::port(svc.name("status"), st.publisher_builder().create())?;
        let watch = PeerWatch::spawn((0..n).map(|i| services::autopilot_node_name(svc.prefix(), i)).collect())
            .map_err(PortsError::Watch)?;
        Ok(Self {
            state_pubs,
            ready,
            cmd_subs,
            cmd_ready,
            status,
            watch,
            _state_f: fs,
            _ready_f: fe,
            _cmd_f: fc,
            _cmd_ready_f: cr,
            _status_f: st,
        })
    }
}

impl AutopilotPorts for IoxAutopilotPorts {
    fn publish_state(&mut self, i: usize, s: &AirframeStateSample) {
        let _ = self.state_pubs[i].send_copy(*s);
    }

    fn notify(&mut self, i: usize) {
        let _ = self.ready[i].notify();
    }

    fn receive_command(&mut self, i: usize) -> Option<ActuatorCommandSample> {
        match self.cmd_subs[i].receive() {
            Ok(Some(s)) => Some(*s.payload()),
            _ => None,
        }
    }

    fn update_connections(&mut self, i: usize) {
        let _ = self.state_pubs[i].update_connections();
    }

    /// Drains the `cmd_ready` listener (iceoryx2 sends a wake-up datagram only while the listener is
    /// idle, so an undrained notification would silence the later ones), then waits on its descriptor
    /// with `ppoll`, whose timeout has ns resolution (a socket timeout rounds to a scheduler tick).
    fn wait_commands_until(&mut self, until_ns: u64) {
        let _ = self.cmd_ready.try_wait(|_| {});
        if monotonic_ns() >= until_ns {
            return;
        }
        // SAFETY: the descriptor belongs to `cmd_ready`, which lives as long as `self`.
        let fd = unsafe { self.cmd_ready.file_descriptor().native_handle() };
        let _ = wait_readable_until_ns(fd, until_ns);
    }

    fn peer(&self, i: usize) -> PeerState {
        self.watch.state(i)
    }

    fn poke_peers(&self) {
        self.watch.poke();
    }

    fn publish_status(&mut self, s: &StatusSample) {
        let _ = self.status.send_copy(*s);
    }
}
