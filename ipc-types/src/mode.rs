//! [`RunMode`]: how the processes of a run are timed, the one spelling every binary and summary uses.

use serde::{Deserialize, Serialize};

/// How a run is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "ipc", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum RunMode {
    /// Deterministic: the plant steps once every autopilot has answered; no clock decides anything
    /// but the supervision timeouts.
    Lockstep,
    /// Absolute CLOCK_MONOTONIC deadlines at the loop rates.
    Realtime,
}

impl RunMode {
    /// `lockstep` or `realtime`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lockstep => "lockstep",
            Self::Realtime => "realtime",
        }
    }
}

impl std::fmt::Display for RunMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
