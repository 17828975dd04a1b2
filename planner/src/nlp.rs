//! The `nlp` method: a line-search SQP for `min f(x)` s.t. `c_E(x) = 0`, `c_I(x) ≥ 0`, `l ≤ x ≤ u`, with convex QP
//! subproblems solved by clarabel and an ℓ1 exact-penalty merit function
//! `φ(x) = f(x) + ν (‖c_E‖₁ + ‖min(0, c_I)‖₁)` with Armijo backtracking.
//!
//! When the linearised constraints are inconsistent the QP is re-solved in elastic mode (ℓ1 slacks
//! on every constraint, Fletcher's Sℓ1QP); if the elastic QP cannot reduce the linearised violation
//! for several iterations the point is a stationary point of the violation and the problem is
//! declared infeasible.

use crate::iteration_log::IterationRecord;
use crate::status::Status;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::time::Instant;

/// Sparse matrix entries `(row, col, value)`; repeated entries add up.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    /// Row indices.
    pub rows: Vec<usize>,
    /// Column indices.
    pub cols: Vec<usize>,
    /// Values.
    pub vals: Vec<f64>,
}

impl Triplets {
    /// Appends one entry.
    #[inline]
    pub fn push(&mut self, r: usize, c: usize, v: f64) {
        self.rows.push(r);
        self.cols.push(c);
        self.vals.push(v);
    }

    /// Removes all entries.
    pub fn clear(&mut self) {
        self.rows.clear();
        self.cols.clear();
        self.vals.clear();
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.vals.len()
    }

    /// Whether there are no entries.
    pub fn is_empty(&self) -> bool {
        self.vals.is_empty()
    }

    /// `y += M x` for an `m × n` matrix given by these triplets.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        for ((&r, &c), &v) in self.rows.iter().zip(&self.cols).zip(&self.vals) {
            y[r] += v * x[c];
        }
    }
}

/// A nonlinear program the SQP can solve.
pub trait Nlp {
    /// Number of variables.
    fn n(&self) -> usize;
    /// Lower variable bounds.
    fn lower(&self) -> &[f64];
    /// Upper variable bounds.
    fn upper(&self) -> &[f64];
    /// Typical magnitude of each variable (for step norms and the proximal term).
    fn scale(&self) -> &[f64];
    /// Number of equality constraints.
    fn m_eq(&self) -> usize;
    /// Number of inequality constraints in the current working set.
    fn m_in(&self) -> usize;
    /// Chooses the inequalities that enter the QP at `x` (the others must be satisfied with margin
    /// and are counted by [`Nlp::outside_violation`]).
    fn select_working_set(&mut self, x: &[f64]);
    /// ℓ1 violation of the inequalities outside the working set.
    fn outside_violation(&self, x: &[f64]) -> f64;
    /// Objective.
    fn objective(&self, x: &[f64]) -> f64;
    /// Objective gradient.
    fn gradient(&self, x: &[f64], g: &mut [f64]);
    /// Equality values `c_E(x)` and working-set inequality values `c_I(x)` (≥ 0 is feasible).
    fn constraints(&self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]);
    /// Jacobians of `c_E` and `c_I`.
    fn jacobian(&self, x: &[f64], jeq: &mut Triplets, jin: &mut Triplets);
    /// A positive semidefinite approximation of the Hessian of the Lagrangian
    /// `f − λ_Eᵀ c_E − λ_Iᵀ c_I`, upper triangle, with a proximal term of strength `delta`.
    /// `lam_in` are the multipliers of the previous QP's working set (rows whose position in the
    /// working set does not change between iterations may use them).
    fn hessian(&self, x: &[f64], lam_eq: &[f64], lam_in: &[f64], delta: f64, h: &mut Triplets);
    /// Human-readable name of equality row `r`.
    fn describe_eq(&self, r: usize) -> String;
    /// Human-readable name of working-set inequality row `r`.
    fn describe_in(&self, r: usize) -> String;
}

/// SQP settings.
#[derive(Debug, Clone, Copy)]
pub struct NlpSettings {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Feasibility tolerance (∞-norm of the constraint violation).
    pub tol_feas: f64,
    /// Step tolerance (∞-norm of the step in scaled variables).
    pub tol_step: f64,
    /// Relative objective-change tolerance of the QP step (see the convergence test).
    pub tol_obj: f64,
    /// Base proximal strength of the Hessian (scaled variables).
    pub delta: f64,
    /// Penalty on the elastic slacks.
    pub elastic_penalty: f64,
}

impl Default for NlpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tol_feas: 1e-6,
            tol_step: 1e-6,
            tol_obj: 1e-9,
            delta: 3e-2,
            elastic_penalty: 1e3,
        }
    }
}

/// What the SQP returns.
#[derive(Debug, Clone)]
pub struct NlpResult {
    /// Final iterate.
    pub x: Vec<f64>,
    /// Outcome: `Converged`, `Infeasible`, `IterationLimit` or `NumericalFailure`.
    pub status: Status,
    /// Iterations done.
    pub iterations: usize,
    /// Final constraint violation (∞-norm, working set plus outside violation).
    pub violation: f64,
    /// Equality multipliers of the last QP.
    pub lam_eq: Vec<f64>,
    /// For `Infeasible` (and other failures): the constraints with the largest violation.
    pub conflicts: Vec<String>,
    /// Seconds in clarabel.
    pub qp_s: f64,
    /// Seconds in function, Jacobian and Hessian evaluations.
    pub eval_s: f64,
}

struct Eval {
    f: f64,
    c_eq: Vec<f64>,
    c_in: Vec<f64>,
    outside: f64,
}

impl Eval {
    fn l1(&self) -> f64 {
        self.c_eq.iter().map(|v| v.abs()).sum::<f64>()
            + self.c_in.iter().map(|v| (-v).max(0.0)).sum::<f64>()
            + self.outside
    }
    fn inf(&self) -> f64 {
        let a = self.c_eq.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let b = self.c_in.iter().fold(0.0_f64, |m, v| m.max(-v));
        a.max(b).max(if self.outside > 0.0 { self.outside } else { 0.0 })
    }
}

fn evaluate<P: Nlp>(nlp: &P, x: &[f64]) -> Eval {
    let mut c_eq = vec![0.0; nlp.m_eq()];
    let mut c_in = vec![0.0; nlp.m_in()];
    nlp.constraints(x, &mut c_eq, &mut c_in);
    Eval {
        f: nlp.objective(x),
        c_eq,
        c_in,
        outside: nlp.outside_violation(x),
    }
}

struct QpOut {
    d: Vec<f64>,
    lam_eq: Vec<f64>,
    lam_in: Vec<f64>,
    iterations: u32,
    /// ℓ1 violation of the linearised constraints at the step.
    lin_l1: f64,
}

enum QpFail {
    Infeasible,
    Numerical,
}

/// Assembles and solves the QP `min gᵀd + ½ dᵀHd` s.t. `c_E + J_E d = 0`, `c_I + J_I d ≥ 0`,
/// `l − x ≤ d ≤ u − x`; in elastic mode with ℓ1 slacks of weight `rho` on the linearised rows.
#[allow(clippy::too_many_arguments)]
fn solve_qp(
    n: usize,
    g: &[f64],
    h: &Triplets,
    jeq: &Triplets,
    jin: &Triplets,
    ev: &Eval,
    x: &[f64],
    lb: &[f64],
    ub: &[f64],
    elastic: Option<f64>,
) -> Result<QpOut, QpFail> {
    let me = ev.c_eq.len();
    let mi = ev.c_in.len();
    let ne = if elastic.is_some() { 2 * me + mi } else { 0 };
    let nt = n + ne;
    // P, upper triangle.
    let (mut pr, mut pc, mut pv) = (
        Vec::with_capacity(h.len()),
        Vec::with_capacity(h.len()),
        Vec::with_capacity(h.len()),
    );
    for ((&r, &c), &v) in h.rows.iter().zip(&h.cols).zip(&h.vals) {
        let (r, c) = if r <= c { (r, c) } else { (c, r) };
        pr.push(r);
        pc.push(c);
        pv.push(v);
    }
    let p = crate::csc::from_triplets(nt, nt, pr, pc, pv);
    let mut q = g.to_vec();
    if let Some(rho) = elastic {
        q.extend(std::iter::repeat_n(rho, ne));
    }
    let cap = jeq.len() + jin.len() + 2 * n + 3 * ne;
    let (mut ar, mut ac, mut av) = (
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
        Vec::with_capacity(cap),
    );
    let mut b = Vec::with_capacity(me + mi + 2 * n + ne);
    for ((&r, &c), &v) in jeq.rows.iter().zip(&jeq.cols).zip(&jeq.vals) {
        ar.push(r);
        ac.push(c);
        av.push(v);
    }
    b.extend(ev.c_eq.iter().map(|v| -v));
    for ((&r, &c), &v) in jin.rows.iter().zip(&jin.cols).zip(&jin.vals) {
        ar.push(me + r);
        ac.push(c);
        av.push(-v);
    }
    b.extend_from_slice(&ev.c_in);
    if elastic.is_some() {
        for r in 0..me {
            ar.push(r);
            ac.push(n + r);
            av.push(-1.0);
            ar.push(r);
            ac.push(n + me + r);
            av.push(1.0);
        }
        for r in 0..mi {
            ar.push(me + r);
            ac.push(n + 2 * me + r);
            av.push(-1.0);
        }
    }
    let mut row = me + mi;
    for j in 0..n {
        if ub[j].is_finite() {
            ar.push(row);
            ac.push(j);
            av.push(1.0);
            b.push((ub[j] - x[j]).max(0.0));
            row += 1;
        }
        if lb[j].is_finite() {
            ar.push(row);
            ac.push(j);
            av.push(-1.0);
            b.push((x[j] - lb[j]).max(0.0));
            row += 1;
        }
    }
    for e in 0..ne {
        ar.push(row);
        ac.push(n + e);
        av.push(-1.0);
        b.push(0.0);
        row += 1;
    }
    let a = crate::csc::from_triplets(row, nt, ar, ac, av);
    let cones = [
        SupportedConeT::ZeroConeT(me),
        SupportedConeT::NonnegativeConeT(row - me),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        // Looser than clarabel's 1e-8 defaults: the SQP needs steps, not 8-digit QP optima (fewer
        // interior-point iterations); the SQP's own tolerances decide convergence.
        .tol_gap_abs(1e-7)
        .tol_gap_rel(1e-7)
        .tol_feas(1e-7)
        .iterative_refinement_max_iter(3)
        .direct_solve_method(QP_METHOD.to_string())
        .max_threads(1)
        .build()
        .map_err(|_| QpFail::Numerical)?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).map_err(|_| QpFail::Numerical)?;
    solver.solve();
    let sol = &solver.solution;
    // Interior-point runs that stop on numerical grounds with tiny residuals are usable steps.
    let usable = matches!(
        sol.status,
        SolverStatus::NumericalError | SolverStatus::InsufficientProgress | SolverStatus::MaxIterations
    ) && sol.r_prim <= 1e-7
        && sol.r_dual <= 1e-5;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        _ if usable => {}
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => return Err(QpFail::Infeasible),
        _ => return Err(QpFail::Numerical),
    }
    if sol.x.iter().any(|v| !v.is_finite()) {
        return Err(QpFail::Numerical);
    }
    let d = sol.x[..n].to_vec();
    let lam_eq: Vec<f64> = sol.z[..me].iter().map(|z| -z).collect();
    let lam_in = sol.z[me..me + mi].to_vec();
    // Linearised violation at d.
    let mut le = ev.c_eq.clone();
    jeq.mul_add(&d, &mut le);
    let mut li = ev.c_in.clone();
    jin.mul_add(&d, &mut li);
    let lin_l1 = le.iter().map(|v| v.abs()).sum::<f64>() + li.iter().map(|v| (-v).max(0.0)).sum::<f64>();
    Ok(QpOut {
        d,
        lam_eq,
        lam_in,
        iterations: sol.iterations,
        lin_l1,
    })
}

/// Clarabel's sparse LDLᵀ: QDLDL (faer's supernodal solver was no faster on these KKT systems,
/// docs/planner.md).
const QP_METHOD: &str = "qdldl";

fn project(x: &mut [f64], lb: &[f64], ub: &[f64]) {
    for j in 0..x.len() {
        x[j] = x[j].clamp(lb[j], ub[j]);
    }
}

fn conflicts<P: Nlp>(nlp: &P, ev: &Eval) -> Vec<String> {
    let mut v: Vec<(f64, String)> = Vec::new();
    for (r, c) in ev.c_eq.iter().enumerate() {
        if c.abs() > 1e-6 {
            v.push((c.abs(), format!("{} (residual {:.3e})", nlp.describe_eq(r), c)));
        }
    }
    for (r, c) in ev.c_in.iter().enumerate() {
        if *c < -1e-6 {
            v.push((-c, format!("{} (short by {:.3e})", nlp.describe_in(r), -c)));
        }
    }
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    v.into_iter().take(6).map(|(_, s)| s).collect()
}

/// Runs the SQP from `x0` (projected onto the bounds). `log` receives one record per iteration.
pub fn solve<P: Nlp>(
    nlp: &mut P,
    x0: &[f64],
    s: &NlpSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> NlpResult {
    let start = Instant::now();
    let n = nlp.n();
    let lb = nlp.lower().to_vec();
    let ub = nlp.upper().to_vec();
    let scale = nlp.scale().to_vec();
    let mut x = x0.to_vec();
    project(&mut x, &lb, &ub);
    let (mut qp_s, mut eval_s) = (0.0, 0.0);
    let t = Instant::now();
    nlp.select_working_set(&x);
    let mut ev = evaluate(nlp, &x);
    eval_s += t.elapsed().as_secs_f64();
    let mut lam_eq = vec![0.0; nlp.m_eq()];
    let mut lam_in: Vec<f64> = Vec::new();
    // The first QP runs twice: once with zero multipliers to estimate them, then with the Hessian
    // they give (a Hessian without multipliers has no curvature in the constraint nonlinearities).
    let mut warm = true;
    let mut filter: Vec<(f64, f64)> = Vec::new();
    let theta_ref = ev.l1();
    let mut nu = 1.0_f64;
    let mut delta = s.delta;
    let mut g = vec![0.0; n];
    let (mut jeq, mut jin, mut h) = (Triplets::default(), Triplets::default(), Triplets::default());
    let mut elastic_stall = 0;
    let mut failures = 0;
    let finish = |x: Vec<f64>, status, it, ev: &Eval, lam_eq: Vec<f64>, conf, qp_s, eval_s| NlpResult {
        x,
        status,
        iterations: it,
        violation: ev.inf(),
        lam_eq,
        conflicts: conf,
        qp_s,
        eval_s,
    };
    let mut it = 0;
    while it < s.max_iterations {
        let t = Instant::now();
        nlp.gradient(&x, &mut g);
        nlp.jacobian(&x, &mut jeq, &mut jin);
        nlp.hessian(&x, &lam_eq, &lam_in, delta, &mut h);
        eval_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let mut elastic = false;
        let qp = match solve_qp(n, &g, &h, &jeq, &jin, &ev, &x, &lb, &ub, None) {
            Ok(q) => Ok(q),
            Err(QpFail::Infeasible) => {
                elastic = true;
                solve_qp(
                    n,
                    &g,
                    &h,
                    &jeq,
                    &jin,
                    &ev,
                    &x,
                    &lb,
                    &ub,
                    Some(s.elastic_penalty.max(nu)),
                )
            }
            Err(e) => Err(e),
        };
        qp_s += t.elapsed().as_secs_f64();
        let qp = match qp {
            Ok(q) => q,
            Err(_) => {
                failures += 1;
                delta *= 10.0;
                if failures > 4 {
                    let c = conflicts(nlp, &ev);
                    return finish(x, Status::NumericalFailure, it, &ev, lam_eq, c, qp_s, eval_s);
                }
                continue;
            }
        };
        if warm && !elastic {
            warm = false;
            lam_eq = qp.lam_eq;
            lam_in = qp.lam_in;
            continue;
        }
        warm = false;
        let step = qp.d.iter().zip(&scale).fold(0.0_f64, |m, (d, s)| m.max((d / s).abs()));
        let gd: f64 = g.iter().zip(&qp.d).map(|(a, b)| a * b).sum();
        let inf = ev.inf();
        // KKT test: with the proximal term, the dual residual of the NLP at x is about δ·‖d‖, so
        // the step must be small relative to δ / δ_base as well.
        let kkt_step = step * (delta / s.delta).max(1.0);
        // Or: the QP predicts a relative objective change below `tol_obj` with a proximal term not
        // much above its base (degenerate, bang-bang controls leave near-null directions in which
        // steps need not vanish while the objective no longer changes).
        let flat = gd.abs() <= s.tol_obj * (1.0 + ev.f.abs()) && delta <= 1e3 * s.delta;
        if !elastic && inf <= s.tol_feas && (kkt_step <= s.tol_step || flat) {
            if let Some(l) = log.as_mut() {
                l(&IterationRecord {
                    iter: it,
                    objective: ev.f,
                    inf_pr: inf,
                    step,
                    alpha: 0.0,
                    ls: 0,
                    delta,
                    qp_iterations: qp.iterations,
                    working: nlp.m_in(),
                    elastic,
                    penalty: nu,
                    elapsed_s: start.elapsed().as_secs_f64(),
                    convex: false,
                });
            }
            return finish(x, Status::Converged, it, &ev, qp.lam_eq, Vec::new(), qp_s, eval_s);
        }
        // Penalty update: ν above the multipliers so the QP step is a descent direction of φ.
        let lmax = qp.lam_eq.iter().chain(&qp.lam_in).fold(0.0_f64, |m, l| m.max(l.abs()));
        if elastic {
            nu = nu.max(s.elastic_penalty.max(nu));
        } else if nu < 1.1 * lmax {
            nu = (1.5 * lmax).max(nu);
        }
        let theta = ev.l1();
        let dphi = gd + nu * (qp.lin_l1 - theta);
        if elastic {
            if qp.lin_l1 >= theta * (1.0 - 1e-3) {
                elastic_stall += 1;
            } else {
                elastic_stall = 0;
            }
            if elastic_stall >= 3 || step <= s.tol_step {
                let c = conflicts(nlp, &ev);
                return finish(x, Status::Infeasible, it, &ev, qp.lam_eq, c, qp_s, eval_s);
            }
        } else {
            elastic_stall = 0;
        }
        // Filter line search (Fletcher-Leyffer, in the form of Wächter & Biegler): a trial point is
        // acceptable if no filter entry dominates it and it improves either the violation θ or the
        // objective f over the current point; when θ is small and the step is a descent direction
        // for f, an Armijo decrease of f is required instead (f-type step, filter unchanged).
        let _ = dphi;
        let theta_min = 1e-4 * theta_ref.max(1.0);
        let theta_max = 1e4 * theta_ref.max(1.0);
        let (g_th, g_f) = (1e-5, 1e-5);
        let mut alpha = 1.0;
        let mut ls = 0;
        let mut accepted = None;
        let mut f_type = false;
        let t = Instant::now();
        while ls < 40 {
            ls += 1;
            let mut xt: Vec<f64> = x.iter().zip(&qp.d).map(|(a, b)| a + alpha * b).collect();
            project(&mut xt, &lb, &ub);
            let et = evaluate(nlp, &xt);
            let (th_t, f_t) = (et.l1(), et.f);
            let ok_filter = th_t.is_finite()
                && f_t.is_finite()
                && th_t <= theta_max
                && filter
                    .iter()
                    .all(|&(tj, fj): &(f64, f64)| th_t < (1.0 - g_th) * tj || f_t < fj - g_f * tj);
            if ok_filter {
                let switching = gd < 0.0 && alpha * (-gd) > theta.powf(1.1) && theta <= theta_min;
                if switching {
                    if f_t <= ev.f + 1e-4 * alpha * gd {
                        f_type = true;
                        accepted = Some((xt, et));
                        break;
                    }
                } else if th_t <= (1.0 - g_th) * theta || f_t <= ev.f - g_f * theta {
                    accepted = Some((xt, et));
                    break;
                }
            }
            alpha *= 0.5;
        }
        if accepted.is_some() && !f_type {
            filter.push(((1.0 - g_th) * theta, ev.f - g_f * theta));
        }
        eval_s += t.elapsed().as_secs_f64();
        let accepted_inf = accepted.as_ref().map(|a| a.1.inf()).unwrap_or(f64::INFINITY);
        let Some((xt, _)) = accepted else {
            failures += 1;
            delta *= 10.0;
            if failures > 6 {
                let c = conflicts(nlp, &ev);
                return finish(x, Status::NumericalFailure, it, &ev, lam_eq, c, qp_s, eval_s);
            }
            it += 1;
            continue;
        };
        if let Some(l) = log.as_mut() {
            l(&IterationRecord {
                iter: it,
                objective: ev.f,
                inf_pr: inf,
                step,
                alpha,
                ls,
                delta,
                qp_iterations: qp.iterations,
                working: nlp.m_in(),
                elastic,
                penalty: nu,
                elapsed_s: start.elapsed().as_secs_f64(),
                convex: false,
            });
        }
        // Levenberg-style trust: a short step means the QP model overreached, so strengthen the
        // proximal term; a full step relaxes it towards the base value.
        // Likewise when the violation does not at least halve: the linearisation error of the
        // step is what keeps the iterate infeasible, and a shorter step shrinks it quadratically.
        let inf_new = accepted_inf;
        if alpha < 0.25 || (inf > 1e4 * s.tol_feas && inf_new > 0.5 * inf) {
            delta = (delta * 4.0).min(1e8);
        } else if alpha == 1.0 {
            delta = (delta / 2.0).max(s.delta);
        }
        x = xt;
        lam_eq = qp.lam_eq;
        lam_in = qp.lam_in;
        let t = Instant::now();
        nlp.select_working_set(&x);
        ev = evaluate(nlp, &x);
        eval_s += t.elapsed().as_secs_f64();
        it += 1;
    }
    let c = conflicts(nlp, &ev);
    finish(x, Status::IterationLimit, it, &ev, lam_eq, c, qp_s, eval_s)
}
