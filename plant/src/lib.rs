//! The helicopter model of section II.A of the paper, made runnable.
//!
//! * [`params`]: Table 1 parameters ([`HeliParams`]), the parameter bias of section IV (E4) and the
//!   actuator limits, loadable from TOML ([`PlantConfig`]).
//! * [`kinematics`]: the rotation `R` (eq. 2 corrected, E1), the Euler-rate matrix `Π`, its inverse and
//!   time derivative (E3). The autopilot uses these too, with nominal parameters.
//! * [`dynamics`]: the 6-DOF rigid-body equations (eq. 1) in NED (E2).
//! * [`disturbance`]: the wind and moment disturbances of section IV read as forces/torques (E5).
//! * [`integrator`]: fixed-step RK4 with sub-steps, and [`Fleet`]: N airframes stepped together.
//! * [`source`]: [`StateSource`], what the plant side of the autopilot interface drives; the emulator
//!   ([`Fleet`]) is one, a MAVLink bridge another.
//! * [`mavlink`]: PX4's simulator MAVLink interface: geodesy, the actuator mapping, the quantisation of
//!   the state messages, the sensor model; with the `mavlink` feature, the wire format and the
//!   emulator's MAVLink mode (the simulator side).
//! * `host` (feature `runtime`): the plant side as a process, shared by the `plant` binary and the
//!   MAVLink bridge.
//!
//! Frames and units: positions and velocities are NED (z down) in m and m/s, Euler angles
//! `Θ = [φ, θ, ψ]` (ZYX) in rad, body rates `Ω = [p, q, r]` in rad/s. The collective `δcol` is the
//! deviation from hover trim (E2): `δcol = 0` hovers the nominal airframe.

pub mod disturbance;
pub mod dynamics;
pub mod integrator;
pub mod kinematics;
pub mod mavlink;
pub mod params;
pub mod source;

#[cfg(feature = "runtime")]
pub mod host;
#[cfg(feature = "runtime")]
pub mod runtime;

pub use disturbance::Disturbance;
pub use dynamics::{Command, State};
pub use integrator::{Airframe, Fleet};
pub use params::{ActuatorLimits, HeliParams, PlantConfig, PlantConfigError, Uncertainty};
pub use source::{Readiness, SourceState, StateSource};
