//! [`PlantPorts`]: the plant-facing side of an autopilot's runtime, as a trait, so the loop's policies
//! run against iceoryx2 in the process and against a scripted plant in the unit tests.

use ipc_types::samples::{ActuatorCommandSample, AirframeStateSample, StatusSample};
use ipc_types::supervision::PeerState;

/// What an autopilot needs from its transport (the services of `ipc_types::services`: its own
/// `af<I>/state` and the neighbours' `af<J>/state`, `af<I>/state_ready`, `af<I>/cmd`, `cmd_ready`,
/// `status`). Real-time safe in the implementation the process uses: no allocation, no lock, and no
/// blocking beyond the bounded waits.
pub trait PlantPorts {
    /// The oldest state of the own airframe not yet taken.
    fn receive_own(&mut self) -> Option<AirframeStateSample>;
    /// The oldest state of airframe `j` (a neighbour) not yet taken.
    fn receive_neighbour(&mut self, j: usize) -> Option<AirframeStateSample>;
    /// Publishes a command and wakes the plant (`cmd_ready`).
    fn publish_command(&mut self, c: &ActuatorCommandSample);
    /// Publishes a heartbeat.
    fn publish_status(&mut self, s: &StatusSample);
    /// Returns when the plant announced a state (`state_ready`) or at `until_ns` on the loop's clock.
    fn wait_state_until(&mut self, until_ns: u64);
    /// Gives up the CPU briefly (lock-step, waiting for the neighbours' states of a step).
    fn yield_now(&mut self);
    /// The plant's process, as the peer watch last saw it.
    fn plant(&self) -> PeerState;
    /// Asks the peer watch for a listing soon (the state is stale).
    fn poke_plant(&self);
}
