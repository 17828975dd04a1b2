//! `plan-serve --plan plan.json --prefix P`: publishes a plan file on `heli/<P>/plan` (history 1) and
//! serves it to late subscribers until SIGINT/SIGTERM; the same publishing as `planner solve --publish`,
//! for flying a plan that was solved before (or by another machine).

use clap::Parser;
use ipc_types::services::{self, PlanPublisher, StackServices};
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
    /// Run prefix of the service names.
    #[arg(long, env = "HELI_PREFIX", default_value = "main")]
    prefix: String,
}

fn run(a: Args) -> Result<(), String> {
    ipc_types::shutdown::install().map_err(|e| e.to_string())?;
    let plan = ipc_types::Plan::read(&a.plan).map_err(|e| e.to_string())?;
    let svc = StackServices::new(&a.prefix, plan.trajectories.len()).map_err(|e| e.to_string())?;
    let node = services::create_node(&services::planner_node_name(&a.prefix)).map_err(|e| e.to_string())?;
    let mut publisher = PlanPublisher::new(&node, &svc).map_err(|e| e.to_string())?;
    publisher.publish(&plan).map_err(|e| e.to_string())?;
    eprintln!(
        "plan-serve: {} published on {}; serving until SIGINT/SIGTERM",
        a.plan.display(),
        svc.name("plan")
    );
    while !ipc_types::shutdown::requested() {
        publisher.serve_once();
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Args::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plan-serve: error: {e}");
            ExitCode::from(1)
        }
    }
}
