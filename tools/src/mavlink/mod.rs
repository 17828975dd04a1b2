//! The MAVLink bridge (issue 16): the flight-controller side of PX4's simulator interface, serving the
//! plant's iceoryx2 services so the autopilots fly any simulator made for PX4 SITL.
//!
//! * [`link`]: one link of PX4's simulator interface, the FC role.
//! * [`source`]: [`source::MavlinkSource`], N links as a `plant::StateSource`.
//! * [`pacer`]: [`pacer::SimPacer`], real-time ticks on the simulator's steps.
//! * [`shared`]: the source shared by the runtime's source, ports (commands forwarded as they arrive)
//!   and pacer.
//! * [`bridge`]: the `mavlink-bridge` process: `plant::host` over the links, `bridge-summary.json`.
//!
//! The wire format, geodesy and actuator mapping are `plant::mavlink`'s, shared with the emulator's
//! MAVLink mode.

pub mod bridge;
pub mod link;
pub mod pacer;
pub mod shared;
pub mod source;
