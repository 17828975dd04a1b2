//! PX4's simulator MAVLink interface (issue 16): what the emulator's MAVLink mode and the MAVLink bridge
//! share.
//!
//! Pure (always built): [`geo`] (PX4's `lib/geo` projection, lat/lon/alt ↔ local NED), [`actuators`]
//! (the four controls on HIL_ACTUATOR_CONTROLS), [`quantise`] (what HIL_STATE_QUATERNION and ODOMETRY
//! carry, and the quantisation a state undergoes through them), [`sensors`] (the HIL_SENSOR readings
//! from the model), [`quantised`] (a state source seen through those messages: the direct path with the
//! MAVLink path's quantisation injected).
//!
//! With the `mavlink` feature: the wire format (`frames`, `codec`, `stream`, `signing`, `counters`), the
//! simulator side (`sim::MavlinkSim`) and its process (`serve`: `plant mavlink-sim`).

pub mod actuators;
pub mod geo;
pub mod quantise;
pub mod quantised;
pub mod sensors;

#[cfg(feature = "mavlink")]
pub mod codec;
#[cfg(feature = "mavlink")]
pub mod counters;
#[cfg(feature = "mavlink")]
pub mod frames;
#[cfg(feature = "mavlink")]
pub mod serve;
#[cfg(feature = "mavlink")]
pub mod signing;
#[cfg(feature = "mavlink")]
pub mod sim;
#[cfg(feature = "mavlink")]
pub mod stream;
