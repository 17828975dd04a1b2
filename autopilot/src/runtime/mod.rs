//! An autopilot's runtime, as a library (feature `runtime`).
//!
//! * [`AutopilotLoop`] (`looper.rs`): catch-up over missed states, neighbour bookkeeping, the
//!   stale-state level hold, the exits; generic over its ports, clock, pacer and telemetry, so every
//!   policy is unit-tested with a scripted plant and a simulated clock (`autopilot/tests/autopilot_loop.rs`).
//! * [`PlantPorts`] (`ports.rs`) and its iceoryx2 implementation [`IoxPlantPorts`] (`iox.rs`).
//! * [`LoopTelemetry`] (`telemetry.rs`): records and timing leave through lock-free rings.
//! * [`RunFiles`] (`files.rs`): the files of `--out` behind that telemetry, and the summary.
//! * [`Wake`] (`wake.rs`): what wakes the loop, and [`timer_pacer`], the timer wake's deadlines on the
//!   plant's period grid.
//! * [`ApError`] (`error.rs`): why the `autopilot` process stops, and its exit status.

mod error;
mod files;
mod iox;
mod looper;
mod ports;
mod telemetry;
mod wake;

pub use error::ApError;
pub use files::{FilesError, LogInfo, RunFiles};
pub use iox::{IoxPlantPorts, PLANT_POKE_MIN_MS, PLANT_POLL_MS};
pub use looper::{
    gap_periods, AutopilotLoop, EVENT_WAIT_LOCKSTEP_NS, EVENT_WAIT_REALTIME_NS, MAX_GAP_PERIODS, NEIGHBOUR_WAIT_NS,
    PENDING,
};
pub use ports::PlantPorts;
pub use telemetry::{LoopTelemetry, RingTelemetry};
pub use wake::{timer_pacer, TimerPhase, Wake};
