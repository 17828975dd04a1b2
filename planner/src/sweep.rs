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
