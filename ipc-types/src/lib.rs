//! Types shared by every part of the flight stack.
//!
//! * [`RefPoint`] and [`Reference`]: what an autopilot tracks (position, velocity, acceleration and
//!   yaw as functions of time, NED frame, SI units).
//! * [`Trajectory`]: one airframe's planned trajectory as the planner produces it (node times, states
//!   and controls of the Gauss pseudospectral solution), evaluated anywhere by barycentric Lagrange
//!   interpolation (eq. 13-14 of the paper).
//! * [`Plan`]: the trajectories of a whole formation, the JSON file the planner writes.
//! * [`record::FlightRecord`]: the one schema of every flight file (CSV and ULog).
//! * [`ulog`]: flight logs in PX4's ULog format (the record writer's `ULogSink`, and a reader).

pub mod clock;
pub mod lock_trap;
pub mod mode;
pub mod record;
pub mod rt;
pub mod shutdown;
pub mod summary;
pub mod supervision;
pub mod ulog;
pub mod writer;

#[cfg(feature = "ipc")]
pub mod latency;
#[cfg(feature = "ipc")]
pub mod outputs;
#[cfg(feature = "ipc")]
pub mod peer_watch;
#[cfg(feature = "ipc")]
pub mod process;
#[cfg(feature = "ipc")]
pub mod samples;
#[cfg(feature = "ipc")]
pub mod services;

mod barycentric;
mod plan;
mod reference;
mod trajectory;

pub use barycentric::Barycentric;
pub use plan::{Plan, PlanFileError};
pub use reference::{RefPoint, Reference};
pub use trajectory::{Trajectory, TrajectoryData, TrajectoryError};
