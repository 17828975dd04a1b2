//! The robustness sweep (docs/planner.md): generated scenarios over airframe counts and seeds,
//! both initial guesses, the paper's problem and the flight plan; every case must converge to a
//! plan that is safe on the dense grid, controls included.

use crate::scenario::{Guess, Scenario};
use crate::solve::{solve, Options, SolveError, Summary};
use crate::status::Status;

/// One case of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    /// Airframes of the generated scenario.
    pub airframes: usize,
    /// Its seed (goal assignment and RRT).
    pub seed: u64,
    /// Initial guess.
    pub guess: Guess,
    /// The flight plan (`--flight`) rather than the paper's problem.
    pub flight: bool,
}

impl Case {
    /// `nodes` or `flight`.
    pub fn problem(&self) -> &'static str {
        if self.flight {
            "flight"
        } else {
            "nodes"
        }
    }
}

/// The cases for `airframes × seeds`, both guesses, the paper's problem and the flight plan, in
/// the order they are reported.
pub fn cases(airframes: &[usize], seeds: &[u64]) -> Vec<Case> {
    let mut out = Vec::new();
    for &n in airframes {
        for &seed in seeds {
            for flight in [false, true] {
                for guess in [Guess::Rrt, Guess::Straight] {
                    out.push(Case {
                        airframes: n,
                        seed,
                        guess,
                        flight,
                    });
                }
            }
        }
    }
    out
}

/// Solves one case with K LG points (the generated scenario's own settings otherwise).
pub fn run(case: &Case, k: usize) -> Result<Summary, SolveError> {
    let scn = Scenario::generated(case.airframes, case.seed, k);
    let opts = Options {
        guess: Some(case.guess),
        flight_margin: case.flight.then(|| scn.flight_margin.unwrap_or_default()),
        ..Options::default()
    };
    Ok(solve(&scn, &opts)?.summary)
}

/// Whether a case passed: converged (which implies the dense check passed, states, separation
/// and controls).
pub fn passed(s: &Summary) -> bool {
    s.status == Status::Converged
}

/// Header of [`line()`].
pub const HEADER: &str =
    "# airframes seed guess problem status tf_s subproblems total_s dense_min_sep_m dense_max_bound dense_max_control";

/// One line of the table.
pub fn line(case: &Case, s: &Summary) -> String {
    format!(
        "{} {} {} {} {} {:.6} {} {:.2} {:.4} {:.2e} {:.2e}",
        case.airframes,
        case.seed,
        case.guess.name(),
        case.problem(),
        s.status,
        s.tf_s,
        s.iterations,
        s.total_s,
        s.dense_min_separation_m,
        s.dense_max_bound_violation,
        s.dense_max_control_excess
    )
}

/// The closing line: cases, how many passed, subproblems and solve time over all.
pub fn totals(results: &[(Case, Summary)]) -> String {
    let ok = results.iter().filter(|(_, s)| passed(s)).count();
    let it: usize = results.iter().map(|(_, s)| s.iterations).sum();
    let t: f64 = results.iter().map(|(_, s)| s.total_s).sum();
    format!(
        "# {} cases, {ok} converged and dense-grid safe (controls included), {it} subproblems, {t:.1} s of solve time",
        results.len()
    )
}

/// A case that could not be solved at all (bad input, not a failed plan): which, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseError {
    pub case: Case,
    pub error: String,
}

impl std::fmt::Display for CaseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.case;
        write!(
            f,
            "{} airframes seed {} {} {}: {}",
            c.airframes,
            c.seed,
            c.guess.name(),
            c.problem(),
            self.error
        )
    }
}

/// Runs `cases` at `k` nodes on `jobs` threads (each takes the next case), calls `on_done` with each
/// result as it completes (in completion order), and returns the results in case order, or the
/// first case that could not be solved.
pub fn run_all(
    cases: &[Case],
    k: usize,
    jobs: usize,
    mut on_done: impl FnMut(&Case, &Summary),
) -> Result<Vec<(Case, Summary)>, CaseError> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, Result<Summary, String>)>();
    let mut results: Vec<Option<(Case, Summary)>> = vec![None; cases.len()];
    let mut failure = None;
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            let tx = tx.clone();
            let next = &next;
            scope.spawn(move || loop {
                let c = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(c) else { break };
                if tx.send((c, run(case, k).map_err(|e| e.to_string()))).is_err() {
                    break;
                }
            });
        }
        drop(tx);
        for (c, r) in rx {
            match r {
                Ok(s) => {
                    on_done(&cases[c], &s);
                    results[c] = Some((cases[c], s));
                }
                Err(error) => {
                    failure.get_or_insert(CaseError { case: cases[c], error });
                }
            }
        }
    });
    match failure {
        Some(e) => Err(e),
        None => Ok(results.into_iter().flatten().collect()),
    }
}

/// The sweep's table as written to `sweep.txt`: header, one line per case in case order, totals.
pub fn table(results: &[(Case, Summary)]) -> String {
    let mut text = format!("{HEADER}\n");
    for (c, s) in results {
        text += &line(c, s);
        text.push('\n');
    }
    text += &totals(results);
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On two threads the results come back in case order, every one reported once as it finished,
    /// and the table holds the header, a line per case and the totals.
    #[test]
    fn run_all_keeps_the_case_order_on_two_threads() {
        let cases = cases(&[2], &[1]);
        let mut seen = Vec::new();
        let results = run_all(&cases, 10, 2, |c, _| seen.push(*c)).unwrap();
        assert_eq!(results.iter().map(|(c, _)| *c).collect::<Vec<_>>(), cases);
        assert_eq!(seen.len(), cases.len());
        assert!(cases.iter().all(|c| seen.contains(c)));
        let table = table(&results);
        let lines: Vec<&str> = table.lines().collect();
        assert_eq!(lines.len(), cases.len() + 2);
        assert_eq!(lines[0], HEADER);
        assert_eq!(lines[cases.len() + 1], totals(&results));
    }
}
