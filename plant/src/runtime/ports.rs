//! [`AutopilotPorts`]: the autopilot-facing side of the plant runtime, as a trait, so the runtime's
//! policies run against iceoryx2 in the processes and against a scripted stand-in in the unit tests.

use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample};
use ipc_types::supervision::PeerState;

/// What the plant side needs from its transport to the autopilots (the services of
/// `ipc_types::services`: `af<I>/state`, `af<I>/state_ready`, `af<I>/cmd`, `cmd_ready`, `status`).
///
/// Every method is real-time safe in the implementation the processes use: no allocation, no lock,
/// and no blocking beyond [`AutopilotPorts::wait_commands_until`]'s bounded wait.
pub trait AutopilotPorts {
    /// Publishes airframe `i`'s state sample.
    fn publish_state(&mut self, i: usize, s: &AirframeStateSample);
    /// Wakes autopilot `i` (its `state_ready` event).
    fn notify(&mut self, i: usize);
    /// The oldest command from autopilot `i` not yet taken.
    fn receive_command(&mut self, i: usize) -> Option<ActuatorCommandSample>;
    /// Lets a subscriber of airframe `i`'s state that connected after the last publish receive it (the
    /// history sample), for an autopilot still starting.
    fn update_connections(&mut self, i: usize);
    /// Returns when a command may have arrived (a `cmd_ready` event) or at `until_ns` on the runtime's
    /// clock, whichever is first.
    fn wait_commands_until(&mut self, until_ns: u64);
    /// Autopilot `i`'s process, as the peer watch last saw it.
    fn peer(&self, i: usize) -> PeerState;
    /// Asks the peer watch for a listing soon (an answer is late).
    fn poke_peers(&self);
    /// Publishes a heartbeat.
    fn publish_status(&mut self, s: &StatusSample);
}
