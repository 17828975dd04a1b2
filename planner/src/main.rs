//! `planner`: a thin command-line adapter over the planner library (issue 3).
//!
//! * `planner gen --airframes N --seed S [--out FILE]`: a generated crossing scenario.
//! * `planner solve --scenario FILE [--out plan.json] [--guess rrt|straight] [--k K] [--flight]
//!   [--method convex|nlp] [--start flown|paper] [--json] [--verbose] [--strict-rounds] [--no-repair]`: solve
//!   and print the summary; the plan is written only on `converged`.
//! * `planner bench --scenario FILE [--k 10,20,30,40] [--runs 5] [--strict-rounds]`: Table-4-style
//!   medians.
//! * `planner sweep [--airframes 2,3,5,8,12,16] [--seeds 1,2,3,4,5] [--jobs 1] [--out DIR]`: the
//!   robustness sweep over generated scenarios (exit 1 if a case does not converge safely).
//!
//! Exit status (the project's table): 0 converged (the plan written where `--out` asks), 1 solved
//! without a plan (infeasible, iteration limit, numerical failure, unsafe between nodes) or a
//! failure at run time (a plan or scenario file that cannot be written, `--publish`), 2 bad input
//! or usage (a malformed or invalid scenario, a bad option; clap's usage errors are 2 too).

use clap::{Parser, Subcommand};
use ipc_types::process::{Classified, Exit};
use planner::iteration_log::IterationRecord;
use planner::{command, Guess, Method, Options, Rounds, Start, Status};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "planner",
    about = "Formation trajectory planner: RRT guess, Gauss pseudospectral transcription, SQP on clarabel"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Write a generated scenario whose straight-line paths cross.
    Gen {
        /// Number of airframes.
        #[arg(long)]
        airframes: usize,
        /// Seed of the goal assignment and of the RRT.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Number of LG points in the scenario.
        #[arg(long, default_value_t = 20)]
        k: usize,
        /// Output file (default: standard output).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Solve a scenario and print the summary.
    Solve {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
        /// Plan JSON file, written only when the status is `converged`.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Initial guess (default: the scenario's solver.guess).
        #[arg(long, value_enum)]
        guess: Option<Guess>,
        /// Number of LG points (default: the scenario's k).
        #[arg(long)]
        k: Option<usize>,
        /// Method (default: the scenario's solver.method): `convex`, the SQP on the thrust-vector
        /// reformulation with cone subproblems; `nlp`, the SQP on the Euler-angle NLP.
        #[arg(long, value_enum)]
        method: Option<Method>,
        /// Plan inside the flight margin (scenario's [flight_margin], else 20° tilt, 8 m/s, control-rate weight 1e-2).
        #[arg(long)]
        flight: bool,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
        /// Print the SQP iteration log on standard error.
        #[arg(long)]
        verbose: bool,
        /// End every round at convergence, not at its first feasible step (the first round's t_f is
        /// then the nodes-only optimum, comparable with another GPM solver; slower).
        #[arg(long)]
        strict_rounds: bool,
        /// Re-solve the whole subproblem after every step that brings node pairs from outside the
        /// working set below the separation, instead of repairing a step that concerns few
        /// airframes over those (for comparison; slower on crowded scenarios).
        #[arg(long)]
        no_repair: bool,
        /// How the convex method solves a round's airframes: `separable`, apart where no separation
        /// row couples them (each with a time scale of its own, merged at the largest; a part of up
        /// to three airframes, of more with at most 200 equalities and separation rows between
        /// them, or of four or more, by the planner's own interior-point method);
        /// `coupled`, all in one
        /// subproblem by clarabel (the plans differ at the airframes that do not set t_f).
        #[arg(long, value_enum, default_value = "separable")]
        rounds: Rounds,
        /// Threads that solve the parts of a separable round (not with --verbose), and that run the
        /// dense check and the plan's controls by airframe; the plan is the same on any number.
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// How the trajectory starts: `flown`, at rest and level as flown (E22, E17 on the thrust
        /// vector); `paper`, E17 on the Euler angles with the start velocity of the position
        /// polynomial free (the plain GPM transcription; method `nlp` only).
        #[arg(long, value_enum, default_value = "flown")]
        start: Start,
        /// After a converged solve, publish the plan on iceoryx2 service `heli/<PREFIX>/plan` (history 1)
        /// and stay up serving it to late subscribers until SIGINT/SIGTERM (see ipc_types::services).
        #[arg(long, value_name = "PREFIX")]
        publish: Option<String>,
    },
    /// Benchmark: medians over runs for each K and both guesses.
    Bench {
        /// Scenario TOML file.
        #[arg(long)]
        scenario: PathBuf,
        /// Comma-separated K values.
        #[arg(long, value_delimiter = ',', default_values_t = vec![10usize, 20, 30, 40])]
        k: Vec<usize>,
        /// Runs per cell.
        #[arg(long, default_value_t = 5)]
        runs: usize,
        /// Method (default: the scenario's solver.method).
        #[arg(long, value_enum)]
        method: Option<Method>,
        /// End every round at convergence (see `solve --strict-rounds`).
        #[arg(long)]
        strict_rounds: bool,
        /// How the convex method solves a round's airframes (see `solve --rounds`).
        #[arg(long, value_enum, default_value = "separable")]
        rounds: Rounds,
        /// Threads for the parts of a separable round, the dense check and the plan's controls (see
        /// `solve --threads`).
        #[arg(long, default_value_t = 1)]
        threads: usize,
    },
    /// The robustness sweep: generated scenarios, both guesses, the paper's problem and the
    /// flight plan; every case must converge to a dense-grid-safe plan (exit 1 otherwise).
    Sweep {
        /// Comma-separated airframe counts.
        #[arg(long, value_delimiter = ',', default_values_t = vec![2usize, 3, 5, 8, 12, 16])]
        airframes: Vec<usize>,
        /// Comma-separated seeds.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1u64, 2, 3, 4, 5])]
        seeds: Vec<u64>,
        /// Number of LG points of the generated scenarios.
        #[arg(long, default_value_t = 20)]
        k: usize,
        /// Cases solved at once (each on its own thread).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Directory for the ordered table (`sweep.txt`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

fn log_iteration(r: &IterationRecord) {
    if r.iter == 0 {
        eprintln!("{}", r.header());
    }
    eprintln!("{}", r.line());
}

fn main() -> ExitCode {
    let stdout = &mut std::io::stdout();
    let done = match Cli::parse().cmd {
        Cmd::Sweep {
            airframes,
            seeds,
            k,
            jobs,
            out,
        } => command::sweep_cases(&airframes, &seeds, k, jobs, out.as_deref()).map(|all| all.then_some(())),
        Cmd::Gen {
            airframes,
            seed,
            k,
            out,
        } => command::gen(airframes, seed, k, out.as_deref(), stdout).map(Some),
        Cmd::Solve {
            scenario,
            out,
            guess,
            k,
            method,
            flight,
            json,
            verbose,
            strict_rounds,
            no_repair,
            rounds,
            threads,
            start,
            publish,
        } => {
            let opts = Options {
                guess,
                k,
                method,
                on_iteration: if verbose { Some(log_iteration) } else { None },
                strict_rounds,
                no_repair,
                rounds,
                threads,
                start,
                ..Options::default()
            };
            let how = command::SolveOutput {
                flight,
                json,
                out: out.as_deref(),
            };
            match command::solve_scenario(&scenario, opts, &how, stdout) {
                Ok(sol) => match (&publish, &sol.plan) {
                    (Some(prefix), Some(plan)) => match publish_and_serve(prefix, plan) {
                        Ok(()) => Ok(Some(())),
                        Err(e) => {
                            eprintln!("planner: error: --publish {prefix}: {e}");
                            return Exit::Failure.code();
                        }
                    },
                    _ => Ok((sol.summary.status == Status::Converged).then_some(())),
                },
                // A solve that could not run is named with its scenario file (a file that cannot be
                // loaded names itself).
                Err(e @ command::CommandError::Solve(_)) => {
                    eprintln!("planner: error: {}: {e}", scenario.display());
                    return e.exit().code();
                }
                Err(e) => Err(e),
            }
        }
        Cmd::Bench {
            scenario,
            k,
            runs,
            method,
            strict_rounds,
            rounds,
            threads,
        } => {
            let opts = Options {
                method,
                strict_rounds,
                rounds,
                threads,
                ..Options::default()
            };
            command::bench_scenario(&scenario, &k, runs, &opts, stdout).map(Some)
        }
    };
    match done {
        Ok(Some(())) => Exit::Ok.code(),
        // Ran, but without the result asked for (a solve without a plan, a sweep case that failed).
        Ok(None) => Exit::Failure.code(),
        Err(e) => ipc_types::process::fail("planner", &e),
    }
}

/// `--publish`: publishes `plan` with history and serves it until SIGINT/SIGTERM
/// (`ipc_types::services::serve_plan`, shared with `plan-serve`).
fn publish_and_serve(prefix: &str, plan: &ipc_types::Plan) -> Result<(), String> {
    ipc_types::shutdown::install().map_err(|e| e.to_string())?;
    ipc_types::services::serve_plan(prefix, plan, "planner", &ipc_types::shutdown::requested)
        .map_err(|e| e.to_string())?;
    eprintln!("planner: stopping");
    Ok(())
}
