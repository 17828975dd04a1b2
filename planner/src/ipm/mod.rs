//! An interior-point method of our own for the cone programs of one to three airframes, of more
//! with few rows between them, and of many whose Newton system is a block arrow (the convex
//! method's subproblems when a round solves airframes apart).
//!
//! `min ½ xᵀ P x + qᵀ x` s.t. `A x = b`, `G x + s = h`, `s ∈ K`, with `K` a product of
//! nonnegative orthants and second-order cones: the problem clarabel solves, with the same
//! notation (and clarabel stays the solver of the coupled subproblems this one does not take,
//! many airframes with keep-outs, the reference, and the fallback of this one). Why our own: clarabel factors a sparse KKT matrix of a few thousand rows, while a
//! single airframe's program, with its positions and velocities eliminated, has 61 variables at
//! K = 20 and a handful of equalities, so its Newton system is a dense 61 × 61 normal matrix
//! whose structure (per-axis blocks, node-local cones) its [`ConeProgram`] exploits; a few
//! airframes' programs keep their blocks apart but for σ, the slacks and the separation rows
//! between them, which the Newton system takes as a low-rank update.
//!
//! Roles, one file each: [`cones`] (the cones' algebra and Nesterov-Todd scaling), [`dense`] (the
//! dense Cholesky factor and triangular solves), [`program`]
//! (the problem as a trait, and a general sparse implementation), [`kkt`] (the reduced Newton
//! system), [`arrow`] (the same system where the normal matrix is a block arrow: many airframes'
//! coupled subproblem), [`solver`] (the predictor-corrector iteration and its [`IpmStatus`]).

pub mod arrow;
pub mod cones;
pub mod dense;
pub mod kkt;
pub mod program;
pub mod solver;

pub use cones::Cone;
pub use program::{row_of_g, ConeBlocks, ConeProgram, SparseProgram};
pub use solver::{solve, solve_from, IpmSolution, IpmStatus, Settings};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prng::SplitMix64;
    use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

    /// A random strictly feasible, strongly convex program: `P = B Bᵀ / 10 + I`, `A x0 = b`,
    /// `G x0 + s0 = h` with `s0` inside the cones.
    fn random_program(rng: &mut SplitMix64, n: usize, me: usize, cones: &[Cone]) -> SparseProgram {
        let mut u = |a: f64, b: f64| rng.uniform(a, b);
        let x0: Vec<f64> = (0..n).map(|_| u(-1.0, 1.0)).collect();
        let bm: Vec<Vec<f64>> = (0..n).map(|_| (0..n).map(|_| u(-1.0, 1.0)).collect()).collect();
        let mut p = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let v: f64 = (0..n).map(|k| bm[i][k] * bm[j][k]).sum::<f64>() * 0.1 + if i == j { 1.0 } else { 0.0 };
                p.push((i, j, v));
            }
        }
        let q: Vec<f64> = (0..n).map(|_| u(-1.0, 1.0)).collect();
        let dense_row = |u: &mut dyn FnMut(f64, f64) -> f64| -> Vec<(usize, f64)> {
            let mut row = Vec::new();
            for j in 0..n {
                if u(0.0, 1.0) < 0.6 {
                    row.push((j, u(-1.0, 1.0)));
                }
            }
            row
        };
        let a: Vec<Vec<(usize, f64)>> = (0..me).map(|_| dense_row(&mut u)).collect();
        let b: Vec<f64> = a.iter().map(|r| r.iter().map(|&(j, v)| v * x0[j]).sum()).collect();
        let mut g = Vec::new();
        let mut h = Vec::new();
        for c in cones {
            let d = c.dim();
            let mut s0: Vec<f64> = (0..d).map(|_| u(0.1, 1.0)).collect();
            if let Cone::SecondOrder(_) = c {
                s0[0] = s0[1..].iter().map(|x| x * x).sum::<f64>().sqrt() + u(0.05, 1.0);
            }
            for s in s0 {
                let row = dense_row(&mut u);
                h.push(row.iter().map(|&(j, v)| v * x0[j]).sum::<f64>() + s);
                g.push(row);
            }
        }
        SparseProgram {
            n,
            p,
            q,
            a,
            b,
            g,
            h,
            cones: cones.to_vec(),
            low_rank: Vec::new(),
        }
    }

    /// The same program solved by clarabel: its `x` and objective.
    fn clarabel(prog: &SparseProgram) -> (Vec<f64>, f64) {
        let n = prog.n;
        let (mut pr, mut pc, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for &(r, c, v) in &prog.p {
            if r <= c {
                pr.push(r);
                pc.push(c);
                pv.push(v);
            }
        }
        let p = crate::csc::from_triplets(n, n, pr, pc, pv);
        let (mut ar, mut ac, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for (r, row) in prog.a.iter().chain(&prog.g).enumerate() {
            for &(c, v) in row {
                ar.push(r);
                ac.push(c);
                av.push(v);
            }
        }
        b.extend_from_slice(&prog.b);
        b.extend_from_slice(&prog.h);
        let a = crate::csc::from_triplets(b.len(), n, ar, ac, av);
        let mut cones = vec![SupportedConeT::ZeroConeT(prog.a.len())];
        for c in &prog.cones {
            cones.push(match c {
                Cone::NonNegative(d) => SupportedConeT::NonnegativeConeT(*d),
                Cone::SecondOrder(d) => SupportedConeT::SecondOrderConeT(*d),
            });
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .build()
            .unwrap();
        let mut solver = DefaultSolver::new(&p, &prog.q, &a, &b, &cones, settings).unwrap();
        solver.solve();
        assert!(matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ));
        (solver.solution.x.clone(), solver.solution.obj_val)
    }

    /// Random programs with equalities, orthants and second-order cones of several sizes, each
    /// solved as it is and with every other orthant row a low-rank update of the Newton system
    /// ([`ConeProgram::low_rank_rows`]): the method ends `Solved` and agrees with clarabel to 1e-8 in the objective and to 3e-6 in every
    /// variable (gap and feasibility tolerances 1e-10 here, 1e-11 for clarabel). `x` is fixed by
    /// the gap only to about its square root over the smallest eigenvalue of `P` (1 here), so the
    /// variables cannot be compared to the objective's accuracy; the largest difference found is
    /// 1.8e-6 (9.6e-7 at tolerances 1e-11, where some programs end `AlmostSolved`).
    #[test]
    fn random_programs_match_clarabel() {
        let mut rng = SplitMix64::new(17);
        let shapes: [(usize, usize, Vec<Cone>); 5] = [
            (5, 0, vec![Cone::NonNegative(8)]),
            (
                8,
                2,
                vec![Cone::NonNegative(4), Cone::SecondOrder(3), Cone::SecondOrder(4)],
            ),
            (
                12,
                3,
                vec![Cone::SecondOrder(5), Cone::NonNegative(10), Cone::SecondOrder(3)],
            ),
            (20, 4, vec![Cone::SecondOrder(4); 10]),
            (
                30,
                6,
                vec![
                    Cone::NonNegative(20),
                    Cone::SecondOrder(3),
                    Cone::SecondOrder(4),
                    Cone::SecondOrder(3),
                ],
            ),
        ];
        let mut worst = 0.0_f64;
        for (n, me, cones) in &shapes {
            for _ in 0..20 {
                let mut prog = random_program(&mut rng, *n, *me, cones);
                let tight = Settings {
                    tol_feas: 1e-10,
                    tol_gap_abs: 1e-10,
                    tol_gap_rel: 1e-10,
                    ..Settings::default()
                };
                let (x, obj) = clarabel(&prog);
                // As is, and with every other orthant row a low-rank update of the Newton system.
                let mut orthant_rows = Vec::new();
                let mut row = 0;
                for c in cones {
                    if let Cone::NonNegative(d) = c {
                        orthant_rows.extend(row..row + d);
                    }
                    row += c.dim();
                }
                for low_rank in [false, true] {
                    prog.low_rank = if low_rank {
                        orthant_rows.iter().copied().step_by(2).collect()
                    } else {
                        Vec::new()
                    };
                    let sol = solve(&prog, &tight);
                    assert_eq!(sol.status, IpmStatus::Solved, "n {n}, {cones:?}, low rank {low_rank}");
                    for j in 0..*n {
                        let e = (sol.x[j] - x[j]).abs() / (1.0 + x[j].abs());
                        worst = worst.max(e);
                        assert!(e < 3e-6, "x[{j}] {} against {} (low rank {low_rank})", sol.x[j], x[j]);
                    }
                    assert!(
                        (sol.objective - obj).abs() < 1e-8 * (1.0 + obj.abs()),
                        "objective {} against {obj} (low rank {low_rank})",
                        sol.objective
                    );
                }
            }
        }
        eprintln!("largest relative difference in x: {worst:.2e}");
    }
}
