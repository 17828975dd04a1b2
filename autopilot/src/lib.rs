//! Finite-time sliding-mode autopilot of section III.B, and its extension.
//!
//! * [`outer`]: position tracking through the virtual velocity (eq. 19-23), the finite-time filter of
//!   eq. 25 and the attitude resolution of eq. 26 as resolved in E6.
//! * [`inner`]: the attitude sliding mode (eq. 27-30, E9-E12).
//! * [`observer`]: the finite-time disturbance observer of the extended (default) law.
//! * [`flatness`]: the desired attitude's exact rate and acceleration from the reference's jerk and
//!   snap (the extended law's attitude feed-forward).
//! * [`potential`]: the C¹ collision potential (eq. 20-21, E7-E8).
//! * [`Autopilot`]: the loop pair at an integer rate ratio. The paper's law holds the outer output
//!   (zero-order hold); the extended law ramps its feedback acceleration over the outer period
//!   (one period of lag) and resolves attitude and feed-forward at the inner rate.
//! * [`record`]: the flight record of a control step, from the accessors.
//! * [`config`]: laws, Table 2 / tuned gains, rates and limits, from TOML.
//! * [`phase`]: when a timer-woken autopilot wakes after the plant's tick.
//! * [`tracking`]: per-airframe tracking statistics over a flight (max, when, RMS, attitude), for
//!   summaries.
//! * `runtime` (feature `runtime`): the loop that runs the controller in a process
//!   (`runtime::AutopilotLoop`), over iceoryx2 or a scripted plant.
//!
//! Everything but `runtime` is pure: controllers are structs whose `step` methods take the measurement
//! and the reference and return the command, with no allocation, I/O, clock reads or locks.
//!
//! ```
//! use autopilot::{Autopilot, AutopilotConfig, Quintic};
//! use ipc_types::Reference;
//! use nalgebra::Vector3;
//! use plant::{Fleet, HeliParams, PlantConfig};
//!
//! let cfg = AutopilotConfig::default();
//! let mut ap = Autopilot::new(&cfg, HeliParams::table1());
//! let reference = Quintic {
//!     p0_ned: Vector3::zeros(),
//!     p1_ned: Vector3::new(10.0, 0.0, -5.0),
//!     t0_s: 0.0,
//!     duration_s: 10.0,
//!     yaw_rad: 0.0,
//! };
//! let mut fleet = Fleet::new(&PlantConfig::default(), &[Vector3::zeros()], cfg.rates.inner_dt_s());
//! for _ in 0..12_000 {
//!     let r = reference.sample(fleet.t_s);
//!     let u = ap.step(&fleet.airframes[0].state, &r, &[]);
//!     fleet.step(&[u]);
//! }
//! let err = (fleet.airframes[0].state.p_ned - Vector3::new(10.0, 0.0, -5.0)).norm();
//! assert!(err < 1e-3, "final error {err} m");
//! ```

pub mod autopilot;
pub mod config;
pub mod filter;
pub mod flatness;
pub mod inner;
pub mod observer;
pub mod outer;
pub mod phase;
pub mod potential;
pub mod record;
pub mod reference;
pub mod sig;
pub mod tracking;

#[cfg(feature = "runtime")]
pub mod runtime;

pub use crate::autopilot::{Autopilot, InvalidConfig};
pub use config::{AutopilotConfig, ConfigError, Gains, Law, Rates};
pub use reference::Quintic;
