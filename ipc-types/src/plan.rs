//! A formation's plan: the JSON file the planner writes and the simulators and processes read.

use crate::Trajectory;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The trajectories of a whole formation with their common final time (eq. 10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    /// Common final time `t_f` (s).
    pub tf_s: f64,
    /// One trajectory per airframe, in airframe order.
    pub trajectories: Vec<Trajectory>,
}

/// Why a plan file could not be read or written.
#[derive(Debug)]
pub enum PlanFileError {
    /// The file could not be opened, read or written.
    Io { path: PathBuf, source: std::io::Error },
    /// The file is not a valid plan (the message names the field).
    Parse { path: PathBuf, message: String },
    /// Trajectories are not numbered 0..n in order.
    AirframeOrder { path: PathBuf, index: usize, found: u32 },
}

impl std::fmt::Display for PlanFileError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Parse { path, message } => write!(f, "{}: not a valid plan: {message}", path.display()),
            Self::AirframeOrder { path, index, found } => write!(
                f,
                "{}: trajectories[{index}] has airframe = {found}, expected {index}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for PlanFileError {}

impl Plan {
    /// Reads and validates a plan file.
    pub fn read(path: &Path) -> Result<Self, PlanFileError> {
        let text = std::fs::read_to_string(path).map_err(|source| PlanFileError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let plan: Plan = serde_json::from_str(&text).map_err(|e| PlanFileError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (index, t) in plan.trajectories.iter().enumerate() {
            if t.airframe() as usize != index {
                return Err(PlanFileError::AirframeOrder {
                    path: path.to_path_buf(),
                    index,
                    found: t.airframe(),
                });
            }
        }
        Ok(plan)
    }

    /// Writes the plan as pretty JSON, through a temporary file so a reader never sees half a plan.
    pub fn write(&self, path: &Path) -> Result<(), PlanFileError> {
        let io = |source| PlanFileError::Io {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).expect("a plan always serialises");
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }
}
