//! One subproblem solved by clarabel.

use super::assembly::Subproblem;
use super::scaling::scaled;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus};

pub(super) enum SubFail {
    Infeasible,
    Numerical,
}

pub(super) struct SubOut {
    /// The program's variables at the solution.
    pub(super) z: Vec<f64>,
    /// The separation rows' slacks.
    pub(super) slack: Vec<f64>,
    /// Interior-point iterations.
    pub(super) iterations: u32,
    /// Ended `Solved` or `AlmostSolved` (not a usable early stop).
    pub(super) clean: bool,
}

/// Solves one subproblem. The first attempt runs without iterative refinement of the KKT solves;
/// a run that does not end `Solved` / `AlmostSolved` is repeated with it (clarabel's default).
///
/// Why: on these subproblems refinement costs a third of clarabel's time (each refinement step is
/// one more triangular solve and one product with the KKT matrix) and changes `t_f` by less than
/// 1e-5 relative (docs/planner.md); the repeat keeps the robustness refinement buys for the rare
/// subproblem where the unrefined directions stall.
pub(super) fn solve_sub(sp: &Subproblem, col: &[f64], n: usize) -> Result<SubOut, SubFail> {
    let col = &sp.full_scale(col);
    let sp = &scaled(sp, col);
    let first = solve_scaled(sp, col, n, false);
    if let Ok(SubOut { clean: true, .. }) = first {
        return first;
    }
    match (first, solve_scaled(sp, col, n, true)) {
        (first, Ok(mut again)) => {
            again.iterations += first.map_or(0, |f| f.iterations);
            Ok(again)
        }
        // The refined run's certificate of infeasibility outranks an early stop of the unrefined one.
        (_, Err(SubFail::Infeasible)) => Err(SubFail::Infeasible),
        // The refined run failed numerically where the unrefined one stopped early with small
        // residuals: that iterate is usable.
        (Ok(first), Err(_)) => Ok(first),
        (Err(_), Err(e)) => Err(e),
    }
}

/// One clarabel run on the scaled subproblem, with or without iterative refinement.
pub(super) fn solve_scaled(sp: &Subproblem, col: &[f64], n: usize, refine: bool) -> Result<SubOut, SubFail> {
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-8)
        .tol_gap_rel(1e-8)
        .tol_feas(1e-8)
        .iterative_refinement_enable(refine)
        .max_threads(1)
        .build()
        .map_err(|_| SubFail::Numerical)?;
    let mut solver =
        DefaultSolver::new(&sp.p, &sp.q, &sp.a, &sp.b, &sp.cones, settings).map_err(|_| SubFail::Numerical)?;
    solver.solve();
    let sol = &solver.solution;
    let clean = match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => true,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Err(SubFail::Infeasible),
        // Runs that stop on numerical grounds with small residuals are usable iterates: the next
        // subproblem starts from wherever this one ended.
        SolverStatus::NumericalError | SolverStatus::InsufficientProgress | SolverStatus::MaxIterations
            if sol.r_prim <= 1e-6 && sol.r_dual <= 1e-5 =>
        {
            false
        }
        _ => return Err(SubFail::Numerical),
    };
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(SubFail::Numerical);
    }
    let x: Vec<f64> = sol.x.iter().zip(col).map(|(x, c)| x * c).collect();
    Ok(SubOut {
        z: x[..n].to_vec(),
        slack: x[n..x.len() - sp.aux.len()].to_vec(),
        iterations: sol.iterations,
        clean,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convex::assembly::build;
    use crate::convex::layout::{column_scale, from_transcription, Layout, Where};
    use crate::convex::separation::SepRow;
    use crate::convex::tests::crossing;

    /// The first attempt of [`solve_sub`] skips iterative refinement: on the crossing problem's
    /// first subproblem (every node pair in the set) it ends `Solved`, agrees with clarabel's
    /// refined run to 1e-7 relative in `σ`, and meets every linearised separation row to 1e-6 m.
    /// Positions are not compared: the three airframes of this symmetric crossing all set `t_f`,
    /// the proximal term that picks one of their many optimal paths is weak (1e-5), and the two
    /// runs' positions differed by 0.25-10 mm over six starting points (1.0 mm from the default
    /// guess) while `σ` agreed to 2e-9.
    #[test]
    fn the_unrefined_subproblem_agrees_with_the_refined_one() {
        let tr = crossing();
        let lay = Layout { na: 3, k: 11 };
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let zb = from_transcription(&tr, &x0, &lay);
        let seps: Vec<SepRow> = [(0, 1), (0, 2), (1, 2)]
            .into_iter()
            .flat_map(|(i, j)| (0..lay.k).map(move |k| (i, j, k)))
            .map(|(i, j, k)| SepRow::linearised(&tr, &zb, &lay, i, j, Where::Node(k)).0)
            .collect();
        let sp = build(&tr, &lay, &zb, &seps, 10.0);
        let col = sp.full_scale(&column_scale(&tr, &lay, zb[lay.isig()], lay.n() + seps.len()));
        let scaled_sp = scaled(&sp, &col);
        let run = |refine| {
            solve_scaled(&scaled_sp, &col, lay.n(), refine)
                .unwrap_or_else(|_| panic!("subproblem failed (refinement {refine})"))
        };
        let (fast, refined) = (run(false), run(true));
        assert!(fast.clean && refined.clean);
        let isig = lay.isig();
        let rel = (fast.z[isig] - refined.z[isig]).abs() / refined.z[isig];
        assert!(rel < 1e-7, "σ {} against {}", fast.z[isig], refined.z[isig]);
        for r in &seps {
            let margin = r.margin(&tr, &fast.z, &lay);
            assert!(
                margin > -1e-6,
                "separation row of {} and {:?} violated by {margin} m",
                r.i,
                r.j
            );
        }
    }
}
