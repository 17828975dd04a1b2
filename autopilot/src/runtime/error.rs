//! [`ApError`]: why an autopilot process stops with an error, and which exit status that is
//! (`ipc_types::process`: 2 bad input, 1 failure).

use crate::ConfigError;
use ipc_types::process::{BadArg, Classified, Exit};
use ipc_types::services::PlanServiceError;

/// Why the autopilot process stopped with an error. The message is the cause's own.
#[derive(Debug)]
pub enum ApError {
    /// A command-line value, or a configuration value, out of range (exit 2).
    Arg(BadArg),
    /// The configuration file could not be read or parsed (exit 2).
    Config(ConfigError),
    /// The signal handlers, the node or the ports could not be set up (exit 1).
    Service(String),
    /// No plan arrived (exit 1), or the plan does not fit the run (exit 2).
    Plan(PlanServiceError),
    /// An output file, the summary or the timer failed (exit 1).
    Output(String),
}

impl ApError {
    /// [`ApError::Arg`]: `--name = value: why`.
    pub fn arg(name: &'static str, value: impl ToString, why: impl Into<String>) -> Self {
        Self::Arg(BadArg::new(name, value, why))
    }
}

impl std::fmt::Display for ApError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Arg(e) => write!(f, "{e}"),
            Self::Config(e) => write!(f, "{e}"),
            Self::Service(e) | Self::Output(e) => write!(f, "{e}"),
            Self::Plan(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for ApError {}

impl Classified for ApError {
    fn exit(&self) -> Exit {
        use PlanServiceError as P;
        match self {
            Self::Arg(_) | Self::Config(_) | Self::Plan(P::AirframeCount { .. } | P::Sample(_)) => Exit::BadInput,
            _ => Exit::Failure,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_input_exits_2_and_failures_1_with_the_causes_message() {
        let e = ApError::arg("cores", 0, "must be at least 1");
        assert_eq!(e.to_string(), "--cores = 0: must be at least 1");
        assert_eq!(e.exit(), Exit::BadInput);
        let e = ApError::Plan(PlanServiceError::AirframeCount { plan: 3, run: 2 });
        assert_eq!(e.exit(), Exit::BadInput);
        for e in [
            ApError::Plan(PlanServiceError::Interrupted),
            ApError::Service("node: gone".into()),
            ApError::Output("ap0.csv: disk full".into()),
        ] {
            assert_eq!(e.exit(), Exit::Failure, "{e}");
        }
        let e = ApError::Output("ap0.csv: disk full".into());
        assert_eq!(e.to_string(), "ap0.csv: disk full");
    }
}
