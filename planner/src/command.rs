//! The `planner` binary's subcommands as library calls: the checks of their arguments, what they
//! print and write, and how they end ([`CommandError`] carries the project's exit status,
//! [`ipc_types::process::Exit`]). The binary parses the command line, wires the iteration log and
//! `--publish` (iceoryx2), and calls these.

use crate::bench;
use crate::lg::{LegendreGauss, LgError};
use crate::scenario::{Guess, Method, Scenario, ScenarioError, MAX_AIRFRAMES};
use crate::solve::{solve, Options, Rounds, Solution, SolveError};
use crate::sweep;
use ipc_types::process::{BadArg, Classified, Exit};
use std::io::Write;
use std::path::Path;

/// Why a subcommand ended without doing its work.
#[derive(Debug)]
pub enum CommandError {
    /// A command-line value out of range.
    Arg(BadArg),
    /// A scenario file that cannot be read or is invalid.
    Scenario(ScenarioError),
    /// The solve could not run (its own classification: bad input or a failure at run time).
    Solve(SolveError),
    /// A case of the sweep that could not be solved.
    Case(sweep::CaseError),
    /// An output (a file or standard output) that could not be written: what and why.
    Output(String),
}

impl std::fmt::Display for CommandError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Arg(e) => write!(f, "{e}"),
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Solve(e) => write!(f, "{e}"),
            Self::Case(e) => write!(f, "{e}"),
            Self::Output(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for CommandError {}

impl Classified for CommandError {
    fn exit(&self) -> Exit {
        match self {
            Self::Arg(_) | Self::Scenario(_) => Exit::BadInput,
            Self::Solve(e) => e.exit(),
            Self::Case(_) | Self::Output(_) => Exit::Failure,
        }
    }
}

fn output(what: &Path, e: impl std::fmt::Display) -> CommandError {
    CommandError::Output(format!("{}: {e}", what.display()))
}

fn stdout_failed(e: std::io::Error) -> CommandError {
    CommandError::Output(format!("standard output: {e}"))
}

/// `--airframes`: a count the scenarios accept (1..=[`MAX_AIRFRAMES`]).
pub fn check_airframes(n: usize) -> Result<(), CommandError> {
    if (1..=MAX_AIRFRAMES).contains(&n) {
        Ok(())
    } else {
        Err(CommandError::Arg(BadArg::new(
            "airframes",
            n,
            format!("must be in 1..={MAX_AIRFRAMES}"),
        )))
    }
}

/// `--k`: a number of LG points the transcription can be built with.
pub fn check_k(k: usize) -> Result<(), CommandError> {
    LegendreGauss::new(k)
        .map(|_| ())
        .map_err(|e: LgError| CommandError::Arg(BadArg::new("k", k, e.to_string())))
}

/// `planner gen`: the generated scenario's TOML, to `out` or to `w`.
pub fn gen(airframes: usize, seed: u64, k: usize, out: Option<&Path>, w: &mut impl Write) -> Result<(), CommandError> {
    check_airframes(airframes)?;
    let scn = Scenario::generated(airframes, seed, k);
    scn.validate(Path::new("<generated>")).map_err(CommandError::Scenario)?;
    let text = scn.to_toml();
    match out {
        Some(p) => std::fs::write(p, text).map_err(|e| output(p, e)),
        None => w.write_all(text.as_bytes()).map_err(stdout_failed),
    }
}

/// The scenario file at `path`.
pub fn load(path: &Path) -> Result<Scenario, CommandError> {
    Scenario::load(path).map_err(CommandError::Scenario)
}

/// What `planner solve` prints and writes besides the solve's own options.
#[derive(Debug, Clone, Default)]
pub struct SolveOutput<'a> {
    /// Plan inside the scenario's flight margin (its default if it has none).
    pub flight: bool,
    /// The summary as one JSON object (conflicts on standard error) instead of text.
    pub json: bool,
    /// Plan file, written only when the solve converged.
    pub out: Option<&'a Path>,
}

/// `planner solve`: solves `scenario` with `opts`, prints the summary to `w`, writes the plan
/// where `how.out` asks (only a converged one: otherwise says so on standard error).
pub fn solve_scenario(
    scenario: &Path,
    mut opts: Options,
    how: &SolveOutput,
    w: &mut impl Write,
) -> Result<Solution, CommandError> {
    let scn = load(scenario)?;
    if how.flight {
        opts.flight_margin = Some(scn.flight_margin.unwrap_or_default());
    }
    let sol = solve(&scn, &opts).map_err(CommandError::Solve)?;
    if how.json {
        writeln!(w, "{}", sol.summary.to_json()).map_err(stdout_failed)?;
        for c in &sol.summary.conflicts {
            eprintln!("conflict: {c}");
        }
    } else {
        write!(w, "{}", sol.summary.text()).map_err(stdout_failed)?;
    }
    match (&sol.plan, how.out) {
        (Some(plan), Some(path)) => plan.write(path).map_err(|e| output(path, e))?,
        (None, Some(path)) => eprintln!("no plan written to {}: status {}", path.display(), sol.summary.status),
        _ => {}
    }
    Ok(sol)
}

/// `planner bench`: the title, the header and a row per (K, guess) cell to `w` as each completes.
pub fn bench_scenario(
    scenario: &Path,
    ks: &[usize],
    runs: usize,
    opts: &Options,
    w: &mut impl Write,
) -> Result<(), CommandError> {
    let scn = load(scenario)?;
    let method = opts.method.unwrap_or(scn.solver.method);
    writeln!(
        w,
        "scenario {} ({} airframes), method {}, median of {runs} runs, {}{}",
        scn.name,
        scn.airframes.len(),
        method.name(),
        if method == Method::Convex && opts.rounds == Rounds::Separable && opts.threads > 1 {
            format!("{} threads", opts.threads)
        } else {
            "single thread".to_string()
        },
        if opts.strict_rounds {
            ", strict rounds"
        } else {
            " (t_f nodes: the first round's first feasible step; --strict-rounds for the optimum)"
        },
    )
    .map_err(stdout_failed)?;
    if method == Method::Convex {
        match opts.rounds {
            Rounds::Separable => writeln!(
                w,
                "separable rounds (--rounds separable), {} thread(s) for their parts",
                opts.threads.max(1)
            ),
            Rounds::Coupled => writeln!(w, "coupled rounds (--rounds coupled)"),
        }
        .map_err(stdout_failed)?;
    }
    writeln!(w, "{}", bench::HEADER).map_err(stdout_failed)?;
    let mut failed = None;
    bench::run(&scn, ks, &[Guess::Rrt, Guess::Straight], opts, runs, |r| {
        if let Err(e) = writeln!(w, "{}", bench::row(r)) {
            failed.get_or_insert(e);
        }
    })
    .map_err(CommandError::Solve)?;
    failed.map_or(Ok(()), |e| Err(stdout_failed(e)))
}

/// `planner sweep`: checks the counts and K, runs the cases on `jobs` threads, prints each line
/// as it completes and the totals, writes the ordered table to `out/sweep.txt`; true if every
/// case passed.
pub fn sweep_cases(
    airframes: &[usize],
    seeds: &[u64],
    k: usize,
    jobs: usize,
    out: Option<&Path>,
) -> Result<bool, CommandError> {
    for &n in airframes {
        check_airframes(n)?;
    }
    check_k(k)?;
    println!("{}", sweep::HEADER);
    let cases = sweep::cases(airframes, seeds);
    let results =
        sweep::run_all(&cases, k, jobs, |c, s| println!("{}", sweep::line(c, s))).map_err(CommandError::Case)?;
    println!("{}", sweep::totals(&results));
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| output(dir, e))?;
        let path = dir.join("sweep.txt");
        std::fs::write(&path, sweep::table(&results)).map_err(|e| output(&path, e))?;
    }
    Ok(results.iter().all(|(_, s)| sweep::passed(s)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_counts_and_k_are_bad_input_naming_the_value() {
        for n in [0, MAX_AIRFRAMES + 1] {
            let e = check_airframes(n).unwrap_err();
            assert_eq!(e.exit(), Exit::BadInput);
            assert!(e.to_string().contains(&format!("--airframes = {n}")), "{e}");
        }
        assert!(check_airframes(MAX_AIRFRAMES).is_ok());
        let e = check_k(0).unwrap_err();
        assert_eq!(e.exit(), Exit::BadInput);
        assert!(e.to_string().contains("--k = 0"), "{e}");
    }

    #[test]
    fn gen_writes_a_scenario_that_loads_and_refuses_a_bad_count() {
        let mut text = Vec::new();
        gen(4, 2, 10, None, &mut text).unwrap();
        let scn = Scenario::parse(std::str::from_utf8(&text).unwrap(), Path::new("gen.toml")).unwrap();
        assert_eq!((scn.airframes.len(), scn.k), (4, 10));
        let mut none = Vec::new();
        assert_eq!(gen(0, 2, 10, None, &mut none).unwrap_err().exit(), Exit::BadInput);
        assert!(none.is_empty());
    }

    #[test]
    fn solve_errors_keep_their_classification() {
        assert_eq!(
            CommandError::Solve(SolveError::PaperStartNeedsNlp).exit(),
            Exit::BadInput
        );
        let e = output(Path::new("/nonexistent/plan.json"), "No such file or directory");
        assert_eq!(e.exit(), Exit::Failure);
        assert!(e.to_string().starts_with("/nonexistent/plan.json: "), "{e}");
    }
}
