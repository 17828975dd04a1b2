//! `plan-serve --plan plan.json --prefix P [--airframes N] [--check]`: publishes a plan file on
//! `heli/<P>/plan` (history 1) and serves it to late subscribers until SIGINT/SIGTERM
//! (`ipc_types::services::serve_plan`, the same publishing as `planner solve --publish`), for flying a
//! plan solved before. `--check` only reads and validates the file (and its airframe count against
//! `--airframes`), so `tools/run.sh` can refuse a bad plan before it starts anything.
//!
//! Exit status (`ipc_types::process`): 0 served until asked to stop (or checked), 1 the service could not
//! be set up, 2 the plan file is unreadable, malformed or for another airframe count.

use clap::Parser;
use ipc_types::process::{self, Classified, Exit, PrefixArg};
use ipc_types::services::PlanServiceError;
use ipc_types::{Plan, PlanFileError};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "plan-serve",
    about = "Publish a plan file on the stack's plan service and serve it"
)]
struct Args {
    /// Plan JSON file (as `planner solve --out` writes it).
    #[arg(long)]
    plan: PathBuf,
    #[command(flatten)]
    prefix: PrefixArg,
    /// The airframe count the run expects (the plan must have as many trajectories).
    #[arg(long)]
    airframes: Option<usize>,
    /// Validate the file and exit.
    #[arg(long)]
    check: bool,
}

#[derive(Debug)]
enum ServeError {
    Plan(PlanFileError),
    Count { path: PathBuf, plan: usize, run: usize },
    Serve(PlanServiceError),
}

impl std::fmt::Display for ServeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Plan(e) => write!(f, "{e}"),
            Self::Count { path, plan, run } => {
                write!(
                    f,
                    "{}: {plan} trajectories, but the run is for {run} airframes",
                    path.display()
                )
            }
            Self::Serve(e) => write!(f, "{e}"),
        }
    }
}

impl Classified for ServeError {
    fn exit(&self) -> Exit {
        match self {
            Self::Plan(_) | Self::Count { .. } => Exit::BadInput,
            Self::Serve(_) => Exit::Failure,
        }
    }
}

fn run(a: Args) -> Result<(), ServeError> {
    let plan = Plan::read(&a.plan).map_err(ServeError::Plan)?;
    if let Some(n) = a.airframes.filter(|n| *n != plan.trajectories.len()) {
        return Err(ServeError::Count {
            path: a.plan.clone(),
            plan: plan.trajectories.len(),
            run: n,
        });
    }
    if a.check {
        println!(
            "{}: {} airframes, t_f = {:.3} s",
            a.plan.display(),
            plan.trajectories.len(),
            plan.tf_s
        );
        return Ok(());
    }
    ipc_types::shutdown::install().map_err(|e| ServeError::Serve(PlanServiceError::Send { reason: e.to_string() }))?;
    ipc_types::services::serve_plan(&a.prefix.prefix, &plan, "plan-serve", &ipc_types::shutdown::requested)
        .map_err(ServeError::Serve)
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => process::fail("plan-serve", &e),
    }
}
