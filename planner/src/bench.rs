//! The Table-4-style benchmark: medians over repeated solves per K and initial guess.

use crate::scenario::{Guess, Scenario};
use crate::solve::{solve, Options, SolveError, Summary};

/// Medians of one (K, guess) cell.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRow {
    /// Number of LG points.
    pub k: usize,
    /// Initial guess.
    pub guess: Guess,
    /// Runs.
    pub runs: usize,
    /// Statuses of the runs, `name×count`.
    pub statuses: String,
    /// Median `t_f` (s).
    pub tf_s: f64,
    /// Median `t_f` of the first (nodes-only) SQP round (s).
    pub tf_nodes_s: f64,
    /// Median SQP iterations.
    pub iterations: f64,
    /// Median guess time (s).
    pub rrt_s: f64,
    /// Median NLP time (s).
    pub nlp_s: f64,
    /// Median time of the first, nodes-only SQP round (s).
    pub nodes_s: f64,
    /// Median total time (s).
    pub total_s: f64,
    /// Smallest dense-grid separation over the runs (m).
    pub dense_min_separation_m: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Runs `runs` solves of `scn` for each K in `ks` and each guess in `guesses`, with the other
/// settings of `base` (method, strict rounds). Run r uses RRT seed `scn.rrt.seed + r` so the RRT
/// median covers different trees.
/// `on_row` is called as each row completes (for progress output).
pub fn run(
    scn: &Scenario,
    ks: &[usize],
    guesses: &[Guess],
    base: &Options,
    runs: usize,
    mut on_row: impl FnMut(&BenchRow),
) -> Result<Vec<BenchRow>, SolveError> {
    let mut rows = Vec::new();
    for &k in ks {
        for &g in guesses {
            let mut sums: Vec<Summary> = Vec::new();
            for r in 0..runs.max(1) {
                let opts = Options {
                    k: Some(k),
                    guess: Some(g),
                    seed: Some(scn.rrt.seed + r as u64),
                    ..base.clone()
                };
                sums.push(solve(scn, &opts)?.summary);
            }
            let mut st: Vec<(String, usize)> = Vec::new();
            for s in &sums {
                match st.iter_mut().find(|e| e.0 == s.status.name()) {
                    Some(e) => e.1 += 1,
                    None => st.push((s.status.name().to_string(), 1)),
                }
            }
            rows.push(BenchRow {
                k,
                guess: g,
                runs: sums.len(),
                statuses: st.iter().map(|(n, c)| format!("{n}x{c}")).collect::<Vec<_>>().join(","),
                tf_s: median(sums.iter().map(|s| s.tf_s).collect()),
                tf_nodes_s: median(sums.iter().map(|s| s.tf_nodes_s).collect()),
                iterations: median(sums.iter().map(|s| s.iterations as f64).collect()),
                rrt_s: median(sums.iter().map(|s| s.rrt_s).collect()),
                nlp_s: median(sums.iter().map(|s| s.nlp_s).collect()),
                nodes_s: median(sums.iter().map(|s| s.nodes_s).collect()),
                total_s: median(sums.iter().map(|s| s.total_s).collect()),
                dense_min_separation_m: sums
                    .iter()
                    .map(|s| s.dense_min_separation_m)
                    .fold(f64::INFINITY, f64::min),
            });
            on_row(rows.last().expect("just pushed"));
        }
    }
    Ok(rows)
}

/// Header of [`table`].
pub const HEADER: &str =
    "  K  guess     runs  status            t_f (s)  t_f nodes (s)   iter   guess (s)  nodes (s)   NLP (s)   total (s)  dense min sep (m)";

/// One row of [`table`].
pub fn row(r: &BenchRow) -> String {
    format!(
        "{:3}  {:8} {:5}  {:16} {:9.4} {:14.4} {:6.1} {:11.4} {:10.4} {:9.4} {:11.4} {:10.4}",
        r.k,
        r.guess.name(),
        r.runs,
        r.statuses,
        r.tf_s,
        r.tf_nodes_s,
        r.iterations,
        r.rrt_s,
        r.nodes_s,
        r.nlp_s,
        r.total_s,
        r.dense_min_separation_m
    )
}

/// The rows as a table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut s = format!("{HEADER}\n");
    for r in rows {
        s += &row(r);
        s.push('\n');
    }
    s
}
