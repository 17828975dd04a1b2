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

use clap::{Parser, Subcommand, ValueEnum};
use ipc_types::process::Exit;
use planner::iteration_log::IterationRecord;
use planner::{Guess, Method, Options, Scenario, Status};
use std::path::PathBuf;
use std::process::ExitCode;

/// The exit status of a solve that could not run: bad input (the scenario with its overrides, K)
/// or a failure at run time (a trajectory that is not finite).
fn solve_error_status(e: &planner::SolveError) -> Exit {
    match e {
        planner::SolveError::Scenario(_) | planner::SolveError::Lg(_) | planner::SolveError::PaperStartNeedsNlp => {
            Exit::BadInput
        }
        planner::SolveError::Trajectory { .. } => Exit::Failure,
    }
}

#[derive(Parser)]
#[command(
    name = "planner",
    about = "Formation trajectory planner: RRT guess, Gauss pseudospectral transcription, SQP on clarabel"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum GuessArg {
    Rrt,
    Straight,
}

impl From<GuessArg> for Guess {
    fn from(g: GuessArg) -> Self {
        match g {
            GuessArg::Rrt => Guess::Rrt,
            GuessArg::Straight => Guess::Straight,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum MethodArg {
    Convex,
    Nlp,
}

#[derive(Clone, Copy, ValueEnum)]
enum StartArg {
    Flown,
    Paper,
}

impl From<StartArg> for planner::Start {
    fn from(s: StartArg) -> Self {
        match s {
            StartArg::Flown => planner::Start::Flown,
            StartArg::Paper => planner::Start::Paper,
        }
    }
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Convex => Method::Convex,
            MethodArg::Nlp => Method::Nlp,
        }
    }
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
        guess: Option<GuessArg>,
        /// Number of LG points (default: the scenario's k).
        #[arg(long)]
        k: Option<usize>,
        /// Method (default: the scenario's solver.method): `convex`, the SQP on the thrust-vector
        /// reformulation with cone subproblems; `nlp`, the SQP on the Euler-angle NLP.
        #[arg(long, value_enum)]
        method: Option<MethodArg>,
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
        /// Solve the airframes of a round apart where no separation row couples them (each with a
        /// time scale of its own, merged at the largest), one airframe's subproblem by the planner's
        /// own interior-point method (experimental: its plans differ from the coupled rounds').
        #[arg(long)]
        separable: bool,
        /// Threads that solve the airframes of a separable round (with --separable; not with --verbose).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// How the trajectory starts: `flown`, at rest and level as flown (E22, E17 on the thrust
        /// vector); `paper`, E17 on the Euler angles with the start velocity of the position
        /// polynomial free (the plain GPM transcription; method `nlp` only).
        #[arg(long, value_enum, default_value = "flown")]
        start: StartArg,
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
        method: Option<MethodArg>,
        /// End every round at convergence (see `solve --strict-rounds`).
        #[arg(long)]
        strict_rounds: bool,
        /// Solve airframes apart where they are not coupled (see `solve --separable`).
        #[arg(long)]
        separable: bool,
        /// Threads for the parts of a separable round (see `solve --threads`).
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

/// The `sweep` subcommand: runs the cases on `jobs` threads, prints each line as it completes and
/// the totals, writes the ordered table to `out/sweep.txt`; true if every case passed.
fn sweep(
    airframes: &[usize],
    seeds: &[u64],
    k: usize,
    jobs: usize,
    out: Option<&std::path::Path>,
) -> Result<bool, String> {
    use planner::sweep;
    println!("{}", sweep::HEADER);
    let cases = sweep::cases(airframes, seeds);
    let results =
        sweep::run_all(&cases, k, jobs, |c, s| println!("{}", sweep::line(c, s))).map_err(|e| e.to_string())?;
    println!("{}", sweep::totals(&results));
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let path = dir.join("sweep.txt");
        std::fs::write(&path, sweep::table(&results)).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(results.iter().all(|(_, s)| sweep::passed(s)))
}

fn log_iteration(r: &IterationRecord) {
    if r.iter == 0 {
        eprintln!("{}", r.header());
    }
    eprintln!("{}", r.line());
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Sweep {
            airframes,
            seeds,
            k,
            jobs,
            out,
        } => {
            if let Some(&n) = airframes
                .iter()
                .find(|&&n| !(1..=planner::scenario::MAX_AIRFRAMES).contains(&n))
            {
                eprintln!(
                    "error: --airframes {n}: must be in 1..={}",
                    planner::scenario::MAX_AIRFRAMES
                );
                return Exit::BadInput.code();
            }
            if let Err(e) = planner::lg::LegendreGauss::new(k) {
                eprintln!("error: --k {k}: {e}");
                return Exit::BadInput.code();
            }
            match sweep(&airframes, &seeds, k, jobs, out.as_deref()) {
                Ok(true) => Exit::Ok.code(),
                Ok(false) => Exit::Failure.code(),
                Err(e) => {
                    eprintln!("error: {e}");
                    Exit::Failure.code()
                }
            }
        }
        Cmd::Gen {
            airframes,
            seed,
            k,
            out,
        } => {
            if !(1..=planner::scenario::MAX_AIRFRAMES).contains(&airframes) {
                eprintln!(
                    "error: --airframes = {airframes}: must be in 1..={}",
                    planner::scenario::MAX_AIRFRAMES
                );
                return Exit::BadInput.code();
            }
            let scn = Scenario::generated(airframes, seed, k);
            if let Err(e) = scn.validate(std::path::Path::new("<generated>")) {
                eprintln!("error: {e}");
                return Exit::BadInput.code();
            }
            let text = scn.to_toml();
            match out {
                Some(p) => {
                    if let Err(e) = std::fs::write(&p, text) {
                        eprintln!("error: {}: {e}", p.display());
                        return Exit::Failure.code();
                    }
                }
                None => print!("{text}"),
            }
            Exit::Ok.code()
        }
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
            separable,
            threads,
            start,
            publish,
        } => {
            let scn = match Scenario::load(&scenario) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Exit::BadInput.code();
                }
            };
            let opts = Options {
                guess: guess.map(Guess::from),
                k,
                flight_margin: if flight {
                    Some(scn.flight_margin.unwrap_or_default())
                } else {
                    None
                },
                seed: None,
                method: method.map(Method::from),
                on_iteration: if verbose { Some(log_iteration) } else { None },
                strict_rounds,
                no_repair,
                separable,
                threads,
                start: start.into(),
            };
            let sol = match planner::solve(&scn, &opts) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {}: {e}", scenario.display());
                    return solve_error_status(&e).code();
                }
            };
            if json {
                println!("{}", sol.summary.to_json());
                for c in &sol.summary.conflicts {
                    eprintln!("conflict: {c}");
                }
            } else {
                print!("{}", sol.summary.text());
            }
            match (&sol.plan, &out) {
                (Some(plan), Some(path)) => {
                    if let Err(e) = plan.write(path) {
                        eprintln!("error: {e}");
                        return Exit::Failure.code();
                    }
                }
                (None, Some(path)) => eprintln!("no plan written to {}: status {}", path.display(), sol.summary.status),
                _ => {}
            }
            if let (Some(prefix), Some(plan)) = (&publish, &sol.plan) {
                if let Err(e) = publish_and_serve(prefix, plan) {
                    eprintln!("error: --publish {prefix}: {e}");
                    return Exit::Failure.code();
                }
            }
            if sol.summary.status == Status::Converged {
                Exit::Ok.code()
            } else {
                Exit::Failure.code()
            }
        }
        Cmd::Bench {
            scenario,
            k,
            runs,
            method,
            strict_rounds,
            separable,
            threads,
        } => {
            let scn = match Scenario::load(&scenario) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {e}");
                    return Exit::BadInput.code();
                }
            };
            println!(
                "scenario {} ({} airframes), method {}, median of {runs} runs, single thread{}",
                scn.name,
                scn.airframes.len(),
                method.map(Method::from).unwrap_or(scn.solver.method).name(),
                if strict_rounds {
                    ", strict rounds"
                } else {
                    " (t_f nodes: the first round's first feasible step; --strict-rounds for the optimum)"
                },
            );
            if separable {
                println!("separable rounds (--separable), {threads} thread(s) for their parts");
            }
            println!("{}", planner::bench::HEADER);
            let res = planner::bench::run(
                &scn,
                &k,
                &[Guess::Rrt, Guess::Straight],
                &Options {
                    method: method.map(Method::from),
                    strict_rounds,
                    separable,
                    threads,
                    ..Options::default()
                },
                runs,
                |r| {
                    println!("{}", planner::bench::row(r));
                },
            );
            match res {
                Ok(_) => Exit::Ok.code(),
                Err(e) => {
                    eprintln!("error: {e}");
                    solve_error_status(&e).code()
                }
            }
        }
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
