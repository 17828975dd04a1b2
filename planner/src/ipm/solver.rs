//! The iteration: an infeasible-start primal-dual path-following method with Nesterov-Todd
//! scaling and Mehrotra's predictor-corrector (as CVXOPT's `coneqp`, Vandenberghe 2010).
//!
//! At `(x, y, z, s)` with residuals `r_x = P x + q + Aᵀ y + Gᵀ z`, `r_y = A x − b`,
//! `r_z = G x + s − h` and `μ = sᵀz / ν`, each Newton step solves
//!
//! `P Δx + Aᵀ Δy + Gᵀ Δz = −r_x`, `A Δx = −r_y`, `G Δx + Δs = −r_z`,
//! `λ ∘ (W Δz + W⁻¹ Δs) = d_s`
//!
//! (`W` the scaling, `λ = W z = W⁻¹ s`), by the reduced system of [`super::kkt`] with
//! `t = λ \ d_s`: `(P + Gᵀ W⁻² G) Δx + Aᵀ Δy = −r_x − Gᵀ W⁻¹ (W⁻¹ r_z + t)`, then
//! `Δz = W⁻¹ (W⁻¹ (G Δx + r_z) + t)` and `Δs = W (t − W Δz)`. The predictor takes
//! `d_s = −λ ∘ λ`; the corrector `d_s = −λ ∘ λ − (W⁻¹ Δs_a) ∘ (W Δz_a) + σ μ e` with the centring
//! `σ = (μ_a / μ)³` of the predictor's step. Both use one factorisation.

use super::cones::{self, Cone, Run, Scalings};
use super::kkt::{max_abs, Kkt, KktBuffers, REFINE_TOL};
use super::program::{ConeBlocks, ConeProgram};

/// The complementarity `μ` below which the corrector's direction is refined
/// ([`Newton::direction`]): `W`'s condition grows as `μ` falls (its entries spread as `s / z`),
/// and above this the refinement, which costs a residual of the whole Newton system (`G x`,
/// `Gᵀ z` and the cones' products), changed no iteration count and no `t_f` over 24 paper10
/// cases, whose programs start at `μ` = 1e-2 (their rows scaled to a largest coefficient of one,
/// the objective near one); from 1e-8 down it did (docs/planner.md, issue 18 stop 32).
pub const REFINE_MU: f64 = 1e-6;

/// Settings of the method.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Iteration limit.
    pub max_iterations: usize,
    /// Relative primal and dual residual at which the iterate is feasible.
    pub tol_feas: f64,
    /// Absolute duality gap `sᵀz` at which it is optimal ...
    pub tol_gap_abs: f64,
    /// ... or this gap relative to the objective.
    pub tol_gap_rel: f64,
    /// Fraction of the largest step to the cones' boundary taken.
    pub step_fraction: f64,
    /// Regularisation of the normal matrix, relative to its largest diagonal entry.
    pub regularisation: f64,
    /// The relative dual residual [`IpmStatus::AlmostSolved`] accepts.
    pub tol_dual_reduced: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 80,
            tol_feas: 1e-8,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            step_fraction: 0.99,
            regularisation: 1e-16,
            tol_dual_reduced: 1e-6,
        }
    }
}

/// How the method ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IpmStatus {
    /// Feasible to `tol_feas` and optimal to the gap tolerances.
    Solved,
    /// Primal feasible to `tol_feas` and optimal to the gap tolerances, the dual residual within
    /// `tol_dual_reduced` where it stopped falling (the normal matrix's accuracy near the
    /// optimum); the point is the optimum of a program whose `q` moved by that residual.
    AlmostSolved,
    /// The iteration limit was reached first.
    MaxIterations,
    /// The steps became too short to make progress (an infeasible or ill-posed program).
    InsufficientProgress,
    /// A factorisation failed or a value became non-finite.
    NumericalError,
}

impl IpmStatus {
    /// `solved`, `almost_solved`, `max_iterations`, `insufficient_progress`, `numerical_error`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Solved => "solved",
            Self::AlmostSolved => "almost_solved",
            Self::MaxIterations => "max_iterations",
            Self::InsufficientProgress => "insufficient_progress",
            Self::NumericalError => "numerical_error",
        }
    }
}

/// The result.
#[derive(Debug, Clone)]
pub struct IpmSolution {
    /// Primal variables.
    pub x: Vec<f64>,
    /// Multipliers of the equalities.
    pub y: Vec<f64>,
    /// Multipliers of the cone rows.
    pub z: Vec<f64>,
    /// Slacks of the cone rows.
    pub s: Vec<f64>,
    /// Outcome.
    pub status: IpmStatus,
    /// Iterations taken.
    pub iterations: usize,
    /// `½ xᵀ P x + qᵀ x` at the end.
    pub objective: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `a += b`.
fn add_to(a: &mut [f64], b: &[f64]) {
    for (a, b) in a.iter_mut().zip(b) {
        *a += b;
    }
}

/// Per-cone slices of a vector of the cone rows.
fn ranges(cones: &[Cone]) -> Vec<std::ops::Range<usize>> {
    let mut at = 0;
    cones
        .iter()
        .map(|c| {
            let r = at..at + c.dim();
            at += c.dim();
            r
        })
        .collect()
}

/// The program of one solve, with its cones' runs.
struct Newton<'a, P: ConeProgram> {
    prog: &'a P,
    runs: Vec<Run>,
}

/// Work buffers of [`Newton::reduced`], allocated once per solve (`n` variables, `m` cone rows).
struct Reduced {
    t: Vec<f64>,
    u: Vec<f64>,
    tmp: Vec<f64>,
    rhs: Vec<f64>,
    neg_ry: Vec<f64>,
}

/// Work buffers of [`Newton::direction`]'s refinement.
struct Refinement {
    e1: Vec<f64>,
    e2: Vec<f64>,
    e3: Vec<f64>,
    e4: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    cx: Vec<f64>,
    cy: Vec<f64>,
    cz: Vec<f64>,
    cs: Vec<f64>,
}

/// All work buffers of the directions.
struct Scratch {
    red: Reduced,
    refi: Refinement,
}

impl Scratch {
    fn new(n: usize, me: usize, m: usize) -> Self {
        let v = |len: usize| vec![0.0; len];
        Self {
            red: Reduced {
                t: v(m),
                u: v(m),
                tmp: v(m),
                rhs: v(n),
                neg_ry: v(me),
            },
            refi: Refinement {
                e1: v(n),
                e2: v(me),
                e3: v(m),
                e4: v(m),
                a: v(m),
                b: v(m),
                cx: v(n),
                cy: v(me),
                cz: v(m),
                cs: v(m),
            },
        }
    }
}

impl<P: ConeProgram> Newton<'_, P> {
    /// The Newton direction for `d_s` at the scaling `w` with point `lambda` and residuals,
    /// with `refine` refined once on the whole Newton system where its residual exceeds
    /// [`REFINE_TOL`] relative to the right-hand side: the elimination of `Δz` applies
    /// `W⁻¹` twice, which loses accuracy where `W` is ill-conditioned near the optimum. The
    /// predictor's direction only sets the step to the boundary and the centring, and goes
    /// unrefined; the corrector's, the step taken, is refined once `μ` is below [`REFINE_MU`].
    #[allow(clippy::too_many_arguments)]
    fn direction(
        &self,
        sc: &mut Scratch,
        kkt: &mut Kkt,
        w: &Scalings,
        lambda: &[f64],
        ds: &[f64],
        r: (&[f64], &[f64], &[f64]),
        out: (&mut [f64], &mut [f64], &mut [f64], &mut [f64]),
        refine: bool,
    ) {
        let (rx, ry, rz) = r;
        let (dx, dy, dz, dsl) = out;
        self.reduced(&mut sc.red, kkt, w, lambda, ds, (rx, ry, rz), (dx, dy, dz, dsl));
        if !refine {
            return;
        }
        let Refinement {
            e1,
            e2,
            e3,
            e4,
            a,
            b,
            cx,
            cy,
            cz,
            cs,
        } = &mut sc.refi;
        // Residuals of P Δx + AᵀΔy + GᵀΔz = −r_x, AΔx = −r_y, GΔx + Δs = −r_z,
        // λ∘(WΔz + W⁻¹Δs) = d_s, as the right-hand sides of a correction.
        e1.iter_mut().for_each(|v| *v = 0.0);
        self.prog.p_mul(dx, e1);
        self.prog.at_mul(dy, e1);
        self.prog.gt_mul(dz, e1);
        add_to(e1, rx);
        self.prog.a_mul(dx, e2);
        add_to(e2, ry);
        self.prog.g_mul(dx, e3);
        for ((e, s), r) in e3.iter_mut().zip(dsl.iter()).zip(rz) {
            *e += s + r;
        }
        for run in &self.runs {
            let (c, r) = (&run.cone, run.rows.clone());
            let wc = w.get(run);
            wc.apply(&dz[r.clone()], &mut a[r.clone()]);
            wc.apply_inverse(&dsl[r.clone()], &mut b[r.clone()]);
            add_to(&mut a[r.clone()], &b[r.clone()]);
            cones::product(*c, &lambda[r.clone()], &a[r.clone()], &mut e4[r.clone()]);
            for (e, d) in e4[r.clone()].iter_mut().zip(&ds[r]) {
                *e = d - *e;
            }
        }
        let scale = [rx, ry, rz, ds].iter().fold(0.0_f64, |a, v| a.max(max_abs(v)));
        let err = [&e1[..], &e2[..], &e3[..], &e4[..]]
            .iter()
            .fold(0.0_f64, |a, v| a.max(max_abs(v)));
        if err <= REFINE_TOL * scale {
            return;
        }
        self.reduced(&mut sc.red, kkt, w, lambda, e4, (e1, e2, e3), (cx, cy, cz, cs));
        add_to(dx, cx);
        add_to(dy, cy);
        add_to(dz, cz);
        add_to(dsl, cs);
    }

    /// The Newton direction by the reduced system (module doc).
    #[allow(clippy::too_many_arguments)]
    fn reduced(
        &self,
        red: &mut Reduced,
        kkt: &mut Kkt,
        w: &Scalings,
        lambda: &[f64],
        ds: &[f64],
        r: (&[f64], &[f64], &[f64]),
        out: (&mut [f64], &mut [f64], &mut [f64], &mut [f64]),
    ) {
        let (rx, ry, rz) = r;
        let (dx, dy, dz, dsl) = out;
        let n = self.prog.n();
        let Reduced { t, u, tmp, rhs, neg_ry } = red;
        for run in &self.runs {
            let r = run.rows.clone();
            cones::divide(run.cone, &lambda[r.clone()], &ds[r.clone()], &mut t[r]);
        }
        for run in &self.runs {
            let r = run.rows.clone();
            w.get(run)
                .apply_inverse_twice(&rz[r.clone()], &t[r.clone()], &mut tmp[r.clone()], &mut u[r]);
        }
        for (o, r) in rhs[..n].iter_mut().zip(rx) {
            *o = -r;
        }
        u.iter_mut().for_each(|x| *x = -*x);
        self.prog.gt_mul(u, rhs);
        for (v, r) in neg_ry.iter_mut().zip(ry) {
            *v = -r;
        }
        kkt.solve(self.prog, rhs, neg_ry, dx, dy);
        // Δz = W⁻¹ (W⁻¹ (G Δx + r_z) + t), and Δs = −r_z − G Δx (equal to W (t − W Δz), but
        // keeps the primal residual consistent where W is ill-conditioned near the optimum).
        let gdx = u;
        self.prog.g_mul(dx, gdx);
        for run in &self.runs {
            let r = run.rows.clone();
            let gdx = &mut gdx[r.clone()];
            for ((g, z), s) in gdx.iter_mut().zip(&rz[r.clone()]).zip(&mut dsl[r.clone()]) {
                *g += z;
                *s = -*g;
            }
            w.get(run)
                .apply_inverse_twice(gdx, &t[r.clone()], &mut tmp[r.clone()], &mut dz[r]);
        }
    }

    /// The largest step in `(0, 1]` that keeps `s + α Δs` and `z + α Δz` in the cones.
    fn step(&self, s: &[f64], ds: &[f64], z: &[f64], dz: &[f64]) -> f64 {
        let mut a = f64::INFINITY;
        for run in &self.runs {
            let (c, r) = (run.cone, run.rows.clone());
            a = a
                .min(cones::max_step(c, &s[r.clone()], &ds[r.clone()]))
                .min(cones::max_step(c, &z[r.clone()], &dz[r]));
        }
        a
    }
}

/// Solves `prog` (module doc) from the least-squares start.
pub fn solve<P: ConeProgram>(prog: &P, st: &Settings) -> IpmSolution {
    solve_from(prog, st, None)
}

/// Solves `prog` from `x0` if given (a point near the solution, such as the previous
/// subproblem's): the slacks `h − G x0` moved into the cones' interior by a margin, and
/// multipliers that centre them; the least-squares start otherwise.
pub fn solve_from<P: ConeProgram>(prog: &P, st: &Settings, x0: Option<&[f64]>) -> IpmSolution {
    let (n, me) = (prog.n(), prog.m_eq());
    let cones = prog.cones();
    let rng = ranges(cones);
    let m: usize = cones.iter().map(|c| c.dim()).sum();
    let nu: usize = cones.iter().map(|c| c.degree()).sum::<usize>().max(1);
    let newton = Newton {
        prog,
        runs: cones::runs(cones),
    };
    let mut out = IpmSolution {
        x: vec![0.0; n],
        y: vec![0.0; me],
        z: vec![0.0; m],
        s: vec![0.0; m],
        status: IpmStatus::NumericalError,
        iterations: 0,
        objective: f64::NAN,
    };
    let mut blocks = ConeBlocks::for_cones(cones);
    let mut kbuf = KktBuffers::default();
    // Start (as ECOS does): with W = I, the primal point nearest `h` in the rows,
    // `[H Aᵀ; A 0] [x; y] = [Gᵀh; b]`, `s = h − G x`, and the dual point of least norm,
    // `[H Aᵀ; A 0] [w; y] = [−q; 0]`, `z = G w`; both shifted into the cones' interior.
    for (ci, c) in cones.iter().enumerate() {
        let blk = blocks.block_mut(ci, *c);
        match *c {
            Cone::NonNegative(_) => blk.iter_mut().for_each(|x| *x = 1.0),
            Cone::SecondOrder(d) => {
                for j in 0..d {
                    blk[j * d + j] = 1.0;
                }
            }
        }
    }
    let mut gx = vec![0.0; m];
    // (A start `x0` replaces the point, so it goes without this one: one factorisation less.)
    if x0.is_none() {
        let Ok(mut kkt) = Kkt::factor(prog, &blocks, st.regularisation, &mut kbuf) else {
            return out;
        };
        let mut rhs = vec![0.0; n];
        prog.gt_mul(prog.h(), &mut rhs);
        let (x, y) = (&mut out.x, &mut out.y);
        kkt.solve(prog, &rhs, prog.b(), x, y);
        prog.g_mul(&out.x, &mut gx);
        for j in 0..m {
            out.s[j] = prog.h()[j] - gx[j];
        }
        let neg_q: Vec<f64> = prog.q().iter().map(|q| -q).collect();
        let (mut wd, mut yd) = (vec![0.0; n], vec![0.0; me]);
        kkt.solve(prog, &neg_q, &vec![0.0; me], &mut wd, &mut yd);
        prog.g_mul(&wd, &mut out.z);
        kkt.recycle(&mut kbuf);
        for (c, r) in cones.iter().zip(&rng) {
            for v in [&mut out.s, &mut out.z] {
                let a = cones::distance_to_boundary(*c, &v[r.clone()]);
                if a >= -1e-8 {
                    cones::add_identity(*c, 1.0 + a, &mut v[r.clone()]);
                }
            }
        }
    }
    if let Some(x0) = x0 {
        const MARGIN: f64 = 1e-2;
        out.x.copy_from_slice(x0);
        out.y.iter_mut().for_each(|v| *v = 0.0);
        prog.g_mul(x0, &mut gx);
        for j in 0..m {
            out.s[j] = prog.h()[j] - gx[j];
        }
        for (c, r) in cones.iter().zip(&rng) {
            let sv = &mut out.s[r.clone()];
            let a = cones::distance_to_boundary(*c, sv);
            if a > -MARGIN {
                cones::add_identity(*c, MARGIN + a, sv);
            }
            // z = μ0 s⁻¹ (the Jordan inverse), so that s ∘ z = μ0 e.
            let zv = &mut out.z[r.clone()];
            match c {
                Cone::NonNegative(_) => {
                    for (z, s) in zv.iter_mut().zip(sv.iter()) {
                        *z = MARGIN / s;
                    }
                }
                Cone::SecondOrder(_) => {
                    let det = sv[0] * sv[0] - sv[1..].iter().map(|x| x * x).sum::<f64>();
                    zv[0] = MARGIN * sv[0] / det;
                    for j in 1..sv.len() {
                        zv[j] = -MARGIN * sv[j] / det;
                    }
                }
            }
        }
        prog.warm_start(MARGIN, &mut out.x, &mut out.s, &mut out.z);
    }
    let (mut rx, mut ry, mut rz) = (vec![0.0; n], vec![0.0; me], vec![0.0; m]);
    let (mut dx, mut dy, mut dz, mut dsl) = (vec![0.0; n], vec![0.0; me], vec![0.0; m], vec![0.0; m]);
    let (mut dxa, mut dya, mut dza, mut dsa) = (vec![0.0; n], vec![0.0; me], vec![0.0; m], vec![0.0; m]);
    let (mut lambda, mut ds, mut tmp, mut tmp2) = (vec![0.0; m], vec![0.0; m], vec![0.0; m], vec![0.0; m]);
    let mut scratch = Scratch::new(n, me, m);
    let mut scalings = Scalings::for_cones(cones);
    let mut corr = vec![0.0; newton.runs.iter().map(|r| r.cone.dim()).max().unwrap_or(0)];
    let mut px = vec![0.0; n];
    let scale_p = 1f64.max(norm(prog.b()).hypot(norm(prog.h())));
    let scale_d = 1f64.max(norm(prog.q()));
    // The best iterate so far (smallest of its worst relative residual and gap), returned if the
    // iteration breaks down: close to the optimum the scaling is extreme and a step can lose the
    // accuracy the previous one had.
    let mut best: Option<(f64, IpmSolution)> = None;
    let mut last_dres = f64::INFINITY;
    let fallback = |best: Option<(f64, IpmSolution)>, mut out: IpmSolution, status: IpmStatus| match best {
        Some((_, mut b)) => {
            b.status = status;
            b
        }
        None => {
            out.status = status;
            out
        }
    };
    for it in 0..st.max_iterations {
        out.iterations = it;
        // Residuals and the objective.
        px.iter_mut().for_each(|v| *v = 0.0);
        prog.p_mul(&out.x, &mut px);
        let xpx = dot(&out.x, &px);
        for ((r, p), q) in rx.iter_mut().zip(&px).zip(prog.q()) {
            *r = p + q;
        }
        prog.at_mul(&out.y, &mut rx);
        prog.gt_mul(&out.z, &mut rx);
        prog.a_mul(&out.x, &mut ry);
        for (r, b) in ry.iter_mut().zip(prog.b()) {
            *r -= b;
        }
        prog.g_mul(&out.x, &mut rz);
        for ((r, s), h) in rz.iter_mut().zip(&out.s).zip(prog.h()) {
            *r += s - h;
        }
        let gap = dot(&out.s, &out.z);
        let mu = gap / nu as f64;
        out.objective = 0.5 * xpx + dot(prog.q(), &out.x);
        let pres = norm(&ry).hypot(norm(&rz)) / scale_p;
        let dres = norm(&rx) / scale_d;
        if !(pres.is_finite() && dres.is_finite() && gap.is_finite()) {
            return fallback(best, out, IpmStatus::NumericalError);
        }
        let gap_rel = gap / out.objective.abs().max(st.tol_gap_abs / st.tol_gap_rel);
        let solved = |p: f64, d: f64, g: f64, gr: f64| {
            p <= st.tol_feas && d <= st.tol_feas && (g <= st.tol_gap_abs || gr <= st.tol_gap_rel)
        };
        if solved(pres, dres, gap, gap_rel) {
            out.status = IpmStatus::Solved;
            return out;
        }
        if solved(pres, st.tol_feas, gap, gap_rel) && dres <= st.tol_dual_reduced && dres >= 0.5 * last_dres {
            out.status = IpmStatus::AlmostSolved;
            return out;
        }
        last_dres = dres;
        let merit = (pres / st.tol_feas)
            .max(dres / st.tol_feas)
            .max((gap / st.tol_gap_abs).min(gap_rel / st.tol_gap_rel));
        if best.as_ref().is_none_or(|(m, _)| merit < *m) {
            match &mut best {
                // Into the previous best's storage.
                Some((m, b)) => {
                    *m = merit;
                    b.x.copy_from_slice(&out.x);
                    b.y.copy_from_slice(&out.y);
                    b.z.copy_from_slice(&out.z);
                    b.s.copy_from_slice(&out.s);
                    b.iterations = out.iterations;
                    b.objective = out.objective;
                    b.status = out.status;
                }
                None => best = Some((merit, out.clone())),
            }
        } else if merit > 1e3 * best.as_ref().map_or(f64::INFINITY, |b| b.0) {
            return fallback(best, out, IpmStatus::InsufficientProgress);
        }
        // Scaling and the factorisation.
        scalings.update(&newton.runs, &out.s, &out.z);
        let w = &scalings;
        for run in &newton.runs {
            let r = run.rows.clone();
            let wc = w.get(run);
            wc.apply(&out.z[r.clone()], &mut lambda[r]);
            // A run of orthants' blocks lie one after the other, as one orthant's would.
            wc.inverse(blocks.block_mut(run.first, run.cone));
        }
        let Ok(mut kkt) = Kkt::factor(prog, &blocks, st.regularisation, &mut kbuf) else {
            return fallback(best, out, IpmStatus::NumericalError);
        };
        // Predictor.
        for run in &newton.runs {
            let r = run.rows.clone();
            cones::product(run.cone, &lambda[r.clone()], &lambda[r.clone()], &mut ds[r]);
        }
        ds.iter_mut().for_each(|v| *v = -*v);
        newton.direction(
            &mut scratch,
            &mut kkt,
            w,
            &lambda,
            &ds,
            (&rx, &ry, &rz),
            (&mut dxa, &mut dya, &mut dza, &mut dsa),
            false,
        );
        let alpha_a = newton.step(&out.s, &dsa, &out.z, &dza).min(1.0);
        let mu_a = (0..m)
            .map(|j| (out.s[j] + alpha_a * dsa[j]) * (out.z[j] + alpha_a * dza[j]))
            .sum::<f64>()
            / nu as f64;
        let centring = (mu_a / mu).clamp(0.0, 1.0).powi(3);
        // Corrector: d_s = −λ∘λ − (W⁻¹Δs_a)∘(WΔz_a) + σ μ e.
        for run in &newton.runs {
            let (c, r) = (&run.cone, run.rows.clone());
            let wc = w.get(run);
            wc.apply_inverse(&dsa[r.clone()], &mut tmp[r.clone()]);
            wc.apply(&dza[r.clone()], &mut tmp2[r.clone()]);
            let corr = &mut corr[..c.dim()];
            cones::product(*c, &tmp[r.clone()], &tmp2[r.clone()], corr);
            for (k, j) in r.clone().enumerate() {
                ds[j] -= corr[k];
            }
            cones::add_identity(*c, centring * mu, &mut ds[r.clone()]);
        }
        newton.direction(
            &mut scratch,
            &mut kkt,
            w,
            &lambda,
            &ds,
            (&rx, &ry, &rz),
            (&mut dx, &mut dy, &mut dz, &mut dsl),
            mu < REFINE_MU,
        );
        kkt.recycle(&mut kbuf);
        let alpha = (st.step_fraction * newton.step(&out.s, &dsl, &out.z, &dz)).min(1.0);
        if !(alpha > 1e-10) {
            return fallback(best, out, IpmStatus::InsufficientProgress);
        }
        for (v, d) in [
            (&mut out.x, &dx),
            (&mut out.y, &dy),
            (&mut out.z, &dz),
            (&mut out.s, &dsl),
        ] {
            for (v, d) in v.iter_mut().zip(d.iter()) {
                *v += alpha * d;
            }
        }
    }
    out.iterations = st.max_iterations;
    out.status = IpmStatus::MaxIterations;
    out
}
