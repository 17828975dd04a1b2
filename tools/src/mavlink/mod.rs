//! The MAVLink bridge's flight-controller side (issue 16): [`link`] (one link of PX4's simulator
//! interface, the FC role) and [`source`] ([`source::MavlinkSource`], N links as a
//! `plant::StateSource`). The wire format, geodesy and actuator mapping are `plant::mavlink`'s, shared
//! with the emulator's MAVLink mode.

pub mod link;
pub mod source;
