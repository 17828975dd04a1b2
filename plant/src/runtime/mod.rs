//! The plant side of the autopilot interface, as a library (feature `runtime`).
//!
//! * [`PlantSide`] (`side.rs`): the policies, generic over what produces the states
//!   ([`crate::StateSource`]: the emulator's [`crate::Fleet`], or a MAVLink bridge) and over its ports,
//!   clock and telemetry, so each policy is unit-tested with a stand-in source, scripted autopilots and a
//!   simulated clock (`plant/tests/plant_side.rs`).
//! * [`AutopilotPorts`] (`ports.rs`) and its iceoryx2 implementation [`IoxAutopilotPorts`] (`iox.rs`).
//! * [`Telemetry`] (`telemetry.rs`): records, events and latency leave through lock-free rings
//!   ([`RingTelemetry`]).

mod iox;
mod ports;
mod side;
mod telemetry;

pub use iox::IoxAutopilotPorts;
pub use ports::AutopilotPorts;
pub use side::{PlantSide, PlantSideConfig, RunMeta, Timeouts};
pub use telemetry::{PlantEvent, RingTelemetry, Telemetry};
