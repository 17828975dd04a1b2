//! The plan's yaw (eq. 5, eq. 8 with E17): node yaws for a trajectory whose thrust vectors the
//! convex method chose.
//!
//! The convex method plans the thrust vector `F` (E23, [`crate::attitude`]); every yaw in the set
//! [`AttitudeSet::yaws`] of a node realises its `F` with `|φ|, |θ|` within the bound. The plan
//! carries one yaw per LG node, and its readers interpolate them (eq. 14); at `t0` that
//! interpolant must vanish (eq. 8, E17, extrapolated to `τ = −1`). Of the yaws that do, the plan
//! takes those nearest given yaws `a` (zero, or the previous refinement round's) in the
//! least-squares sense: `min Σ (ψ_k − a_k)²` over `ψ_k` in each node's interval nearest `a_k`,
//! with `Σ_k L_k(−1) ψ_k = 0`. Its solution is `ψ_k = clamp(a_k − λ L_k(−1), I_k)` for the one
//! multiplier λ at which the extrapolation vanishes, found by bisection (the extrapolation is
//! monotone in λ).
//!
//! Between the nodes the yaw interpolant must realise the interpolated thrust vector too (the dense
//! check recovers the attitude from both, [`crate::refine`]). Where it does not at some of the
//! given samples, those samples' yaw intervals join the problem as rows
//! `lo_s ≤ Σ_k L_k(τ_s) ψ_k ≤ hi_s`, a small QP solved exactly (`qp`, an active-set method),
//! until every sample is realised or the rows admit no yaws (then the dense check names what is
//! left).

use crate::attitude::{AttitudeSet, YawIntervals};
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};

/// A point between the nodes the yaw interpolant must realise: the control basis there (eq. 14)
/// and the interpolated thrust vector.
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Control basis over the K LG points.
    pub basis: &'a [f64],
    /// Thrust vector of the control interpolant (any positive scale).
    pub force: [f64; 3],
}

/// Why no yaws exist for a trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum YawError {
    /// The thrust vector at LG node `node` (0-based) has no attitude within the bounds.
    NoAttitude { node: usize },
    /// No yaws within the nodes' intervals extrapolate to zero at `t0`; `residual` (rad) is the
    /// smallest extrapolated yaw they reach.
    InitialYaw { residual: f64 },
}

impl std::fmt::Display for YawError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoAttitude { node } => write!(
                f,
                "the thrust vector at LG node {} has no attitude within the bounds of eq. 5",
                node + 1
            ),
            Self::InitialYaw { residual } => write!(
                f,
                "no node yaws within the bounds give ψ(t0) = 0 (eq. 8, E17): {residual:.3e} rad remains"
            ),
        }
    }
}

impl std::error::Error for YawError {}

/// Yaws `ψ_k` for the thrust vectors `forces` (any positive scale) at the K LG nodes, with
/// `Σ_k e17[k] ψ_k = 0` (`e17`: the control basis at `τ = −1`), whose interpolant realises the
/// thrust vector at every one of `samples` it can, with the least `Σ ψ_k²`.
pub fn assign(
    set: &AttitudeSet,
    forces: &[[f64; 3]],
    e17: &[f64],
    samples: &[Sample<'_>],
) -> Result<Vec<f64>, YawError> {
    assign_near(set, forces, e17, samples, &vec![0.0; forces.len()])
}

/// [`assign`] nearest the yaws `anchor` (`min Σ (ψ_k − a_k)²`, module doc): the planner's rounds
/// pass the previous round's yaws, so that a trajectory whose thrust moved a little keeps yaws
/// near those its attitude points were asked at.
pub fn assign_near(
    set: &AttitudeSet,
    forces: &[[f64; 3]],
    e17: &[f64],
    samples: &[Sample<'_>],
    anchor: &[f64],
) -> Result<Vec<f64>, YawError> {
    let ivs = node_intervals(set, forces, anchor)?;
    let mut psi = least_squares(set, &ivs, e17, anchor)?;
    // Each sample's yaw intervals, the same on every pass below.
    let cands: Vec<YawIntervals> = samples.iter().map(|smp| set.yaws(smp.force)).collect();
    // Rows for the samples the interpolant misses, added until it misses none (or no yaws exist).
    let mut rows: Vec<(usize, [f64; 2])> = Vec::new();
    for _ in 0..20 {
        let mut added = false;
        for (s, (smp, cand)) in samples.iter().zip(&cands).enumerate() {
            let y: f64 = smp.basis.iter().zip(&psi).map(|(b, p)| b * p).sum();
            if cand.is_empty() || cand.iter().any(|iv| iv[0] - 1e-9 <= y && y <= iv[1] + 1e-9) {
                continue;
            }
            let iv = *cand
                .iter()
                .min_by(|a, b| dist(y, **a).total_cmp(&dist(y, **b)))
                .expect("not empty");
            match rows.iter_mut().find(|r| r.0 == s) {
                Some(r) => r.1 = iv,
                None => rows.push((s, iv)),
            }
            added = true;
        }
        if !added {
            break;
        }
        match qp(&ivs, e17, samples, &rows, anchor) {
            Some(p) => psi = p,
            None => break,
        }
    }
    Ok(psi)
}

/// Whether the yaws `psi` still serve the thrust vectors `forces`: every node's yaw realises its
/// thrust, the extrapolation to t0 vanishes, and the interpolant realises the thrust at every
/// sample it can (as [`assign`] leaves it). A plan flown slower keeps its yaws (its thrust
/// directions move towards hover, where the yaw intervals only widen).
pub fn realises(set: &AttitudeSet, forces: &[[f64; 3]], e17: &[f64], samples: &[Sample<'_>], psi: &[f64]) -> bool {
    let inside = |f: [f64; 3], y: f64| set.yaws(f).iter().any(|iv| iv[0] - 1e-9 <= y && y <= iv[1] + 1e-9);
    let at0: f64 = psi.iter().zip(e17).map(|(p, w)| p * w).sum();
    at0.abs() <= 1e-9
        && forces.iter().zip(psi).all(|(f, y)| inside(*f, *y))
        && samples.iter().all(|smp| {
            let y: f64 = smp.basis.iter().zip(psi).map(|(b, p)| b * p).sum();
            !set.contains(smp.force) || inside(smp.force, y)
        })
}

/// Distance of `y` to the interval `iv`.
fn dist(y: f64, iv: [f64; 2]) -> f64 {
    (iv[0] - y).max(y - iv[1]).max(0.0)
}

/// The rows `a ψ ≤ b` of the QP: `ψ_k ∈ ivs[k]` and the sample rows (the equality
/// `Σ e17[k] ψ_k = 0` is the QP's first row, apart).
fn qp_rows(ivs: &[[f64; 2]], samples: &[Sample<'_>], rows: &[(usize, [f64; 2])]) -> Vec<(Vec<f64>, f64)> {
    let k = ivs.len();
    let mut out = Vec::with_capacity(2 * (k + rows.len()));
    for (j, iv) in ivs.iter().enumerate() {
        let mut e = vec![0.0; k];
        e[j] = 1.0;
        out.push((e.clone(), iv[1]));
        e[j] = -1.0;
        out.push((e, -iv[0]));
    }
    for (s, iv) in rows {
        let c = samples[*s].basis.to_vec();
        let neg: Vec<f64> = c.iter().map(|v| -v).collect();
        out.push((c, iv[1]));
        out.push((neg, -iv[0]));
    }
    out
}

/// `min Σ (ψ_k − a_k)²` with `ψ_k ∈ ivs[k]`, `Σ e17[k] ψ_k = 0` and the sample rows, or `None` if they
/// admit no yaws. Solved exactly by the dual active-set method of Goldfarb and Idnani (the
/// `quadprog` crate): a strictly convex dense QP of K variables, where an interior-point solve
/// spent 18 M instructions (docs/planner.md); clarabel solves it where that one reports the rows
/// infeasible, so an answer is never lost to the active-set method's numerics.
fn qp(
    ivs: &[[f64; 2]],
    e17: &[f64],
    samples: &[Sample<'_>],
    rows: &[(usize, [f64; 2])],
    anchor: &[f64],
) -> Option<Vec<f64>> {
    let k = ivs.len();
    let ineq = qp_rows(ivs, samples, rows);
    let mut q = vec![0.0; k * k];
    for j in 0..k {
        q[j * k + j] = 2.0;
    }
    let mut amat = e17.to_vec();
    let mut b = vec![0.0];
    for (a, rhs) in &ineq {
        amat.extend_from_slice(a);
        b.push(*rhs);
    }
    let c: Vec<f64> = anchor.iter().map(|a| -2.0 * a).collect();
    match quadprog::solve_qp(&mut q, &c, &amat, &b, 1, false) {
        Ok(sol) => Some(sol.sol),
        Err(_) => qp_clarabel(k, e17, &ineq, anchor),
    }
}

/// [`qp`] by clarabel.
fn qp_clarabel(k: usize, e17: &[f64], ineq: &[(Vec<f64>, f64)], anchor: &[f64]) -> Option<Vec<f64>> {
    let p = crate::csc::from_triplets(k, k, (0..k).collect(), (0..k).collect(), vec![2.0; k]);
    let q: Vec<f64> = anchor.iter().map(|a| -2.0 * a).collect();
    let (mut ar, mut ac, mut av, mut b) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (row, (coef, rhs)) in std::iter::once((e17, 0.0))
        .chain(ineq.iter().map(|(a, r)| (&a[..], *r)))
        .enumerate()
    {
        for (c, &v) in coef.iter().enumerate().filter(|(_, v)| **v != 0.0) {
            ar.push(row);
            ac.push(c);
            av.push(v);
        }
        b.push(rhs);
    }
    let m = b.len();
    let a = crate::csc::from_triplets(m, k, ar, ac, av);
    let cones = [SupportedConeT::ZeroConeT(1), SupportedConeT::NonnegativeConeT(m - 1)];
    // Tolerances near the active-set method's exactness: the fallback's yaws should not differ.
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_threads(1)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .ok()?;
    let mut solver = DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?;
    solver.solve();
    match solver.solution.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => Some(solver.solution.x.clone()),
        _ => None,
    }
}

/// How far (relative) a node's horizontal thrust is drawn towards hover when its direction lies
/// outside the attitude set by no more than the cone solver's tolerance: clarabel meets its
/// pieces to about 1e-8 relative, the membership tests of [`AttitudeSet`] to 1e-9, and a node on a
/// corner of a piece (the end of an arc) may fall between the two. The set is star-shaped about
/// hover, so the nudged direction is inside; the yaw found for it realises the node's own thrust
/// within 1e-7 rad of the tilt bound.
const SOLVER_SLACK: f64 = 1e-7;

/// Each node's yaw interval nearest `anchor[k]`.
fn node_intervals(set: &AttitudeSet, forces: &[[f64; 3]], anchor: &[f64]) -> Result<Vec<[f64; 2]>, YawError> {
    let mut ivs = Vec::with_capacity(forces.len());
    for (node, f) in forces.iter().enumerate() {
        let mut yaws = set.yaws(*f);
        if yaws.is_empty() {
            yaws = set.yaws([f[0] * (1.0 - SOLVER_SLACK), f[1] * (1.0 - SOLVER_SLACK), f[2]]);
        }
        let iv = yaws
            .into_iter()
            .min_by(|a, b| dist(anchor[node], *a).total_cmp(&dist(anchor[node], *b)))
            .ok_or(YawError::NoAttitude { node })?;
        ivs.push(iv);
    }
    Ok(ivs)
}

/// `min Σ (ψ_k − a_k)²` with `ψ_k ∈ ivs[k]` and `Σ e17[k] ψ_k = 0` (module doc).
fn least_squares(set: &AttitudeSet, ivs: &[[f64; 2]], e17: &[f64], anchor: &[f64]) -> Result<Vec<f64>, YawError> {
    let at = |lambda: f64| -> Vec<f64> {
        ivs.iter()
            .zip(e17)
            .zip(anchor)
            .map(|((iv, w), a)| (a - lambda * w).clamp(iv[0], iv[1]))
            .collect()
    };
    let extrapolated = |psi: &[f64]| psi.iter().zip(e17).map(|(p, w)| p * w).sum::<f64>();
    // g(λ) = Σ w_k clamp(−λ w_k) falls with λ; it reaches its extremes once every node is clamped.
    let wmin = e17
        .iter()
        .map(|w| w.abs())
        .filter(|&w| w > 1e-12)
        .fold(f64::INFINITY, f64::min);
    let span = if wmin.is_finite() {
        10.0 * set.yaw.max(1e-3) / wmin
    } else {
        1.0
    };
    let (mut lo, mut hi) = (-span, span);
    let (g_lo, g_hi) = (extrapolated(&at(lo)), extrapolated(&at(hi)));
    if g_lo < -1e-12 || g_hi > 1e-12 {
        let residual = if g_lo < 0.0 { g_lo } else { g_hi };
        return Err(YawError::InitialYaw { residual });
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if extrapolated(&at(mid)) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-15 * span {
            break;
        }
    }
    // The extrapolation is piecewise linear in λ: interpolate inside the last bracket.
    let (glo, ghi) = (extrapolated(&at(lo)), extrapolated(&at(hi)));
    let lambda = if glo > ghi {
        lo + (hi - lo) * glo / (glo - ghi)
    } else {
        lo
    };
    Ok(at(lambda))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::thrust_vector;
    use crate::lg::LegendreGauss;

    /// Yaws for a trajectory that sits at a rotated corner at its first nodes (ψ = −25° forced
    /// there), in cruise in the middle and at the opposite corner at its end: each node's yaw
    /// realises its thrust vector within the tilt bound, the extrapolation to t0 vanishes, and
    /// the yaws are those of least squares (checked against a perturbation that keeps both).
    #[test]
    fn yaws_realise_every_node_and_vanish_at_t0() {
        let a = 25f64.to_radians();
        let set = AttitudeSet::new(a, a);
        let lg = LegendreGauss::new(20).unwrap();
        let e17 = lg.control_basis(-1.0);
        let forces: Vec<[f64; 3]> = (0..20)
            .map(|k| match k {
                0 | 1 => thrust_vector([a, -a, -a, -19.0]),
                18 | 19 => thrust_vector([-a, a, -a, -19.0]),
                _ => thrust_vector([0.02, 0.01 * k as f64, 0.0, -9.81]),
            })
            .collect();
        let psi = assign(&set, &forces, &e17, &[]).unwrap();
        for k in [0, 1, 18, 19] {
            assert!((psi[k] + a).abs() < 1e-6, "node {k}: ψ = {}", psi[k]);
        }
        for (k, (f, p)) in forces.iter().zip(&psi).enumerate() {
            let [phi, theta] = AttitudeSet::roll_pitch(*f, *p);
            assert!(
                phi.abs() <= a + 1e-9 && theta.abs() <= a + 1e-9 && p.abs() <= a + 1e-12,
                "node {k}"
            );
        }
        let x0: f64 = psi.iter().zip(&e17).map(|(p, w)| p * w).sum();
        assert!(x0.abs() < 1e-9, "ψ(t0) = {x0}");
        // Least squares: moving two free nodes along the constraint raises Σ ψ².
        let cost = |p: &[f64]| p.iter().map(|x| x * x).sum::<f64>();
        let (i, j) = (5, 9);
        for h in [1e-3, -1e-3] {
            let mut q = psi.clone();
            q[i] += h * e17[j];
            q[j] -= h * e17[i];
            assert!(cost(&q) >= cost(&psi) - 1e-15);
        }
    }

    /// Yaws nearest an anchor: an anchor that realises every node and vanishes at t0 comes back as
    /// it is; one that does not gives the yaws of least `Σ (ψ − a)²` (checked against perturbations
    /// that keep the extrapolation), which differ from those nearest zero.
    #[test]
    fn yaws_nearest_an_anchor() {
        let a = 25f64.to_radians();
        let set = AttitudeSet::new(a, a);
        let lg = LegendreGauss::new(12).unwrap();
        let e17 = lg.control_basis(-1.0);
        // Cruise with a small tilt: every node's interval is wide.
        let forces: Vec<[f64; 3]> = (0..12)
            .map(|k| thrust_vector([0.05, 0.02 * k as f64 / 12.0, 0.0, -9.81]))
            .collect();
        // An anchor that realises: zero at t0 through a yaw ramp orthogonal to e17.
        let ramp: Vec<f64> = lg.tau.iter().map(|t| 0.2 * (t + 1.0)).collect();
        let at0: f64 = ramp.iter().zip(&e17).map(|(p, w)| p * w).sum();
        let e2: f64 = e17.iter().map(|w| w * w).sum();
        let good: Vec<f64> = ramp.iter().zip(&e17).map(|(p, w)| p - at0 * w / e2).collect();
        assert!(
            realises(&set, &forces, &e17, &[], &good),
            "the test needs an anchor that realises"
        );
        let psi = assign_near(&set, &forces, &e17, &[], &good).unwrap();
        for (p, g) in psi.iter().zip(&good) {
            assert!((p - g).abs() < 1e-12, "{p} against {g}");
        }
        // An anchor that does not vanish at t0: least squares about it, not about zero.
        let bad: Vec<f64> = vec![0.3; 12];
        let psi = assign_near(&set, &forces, &e17, &[], &bad).unwrap();
        assert!(realises(&set, &forces, &e17, &[], &psi));
        let cost = |p: &[f64]| p.iter().zip(&bad).map(|(x, b)| (x - b) * (x - b)).sum::<f64>();
        for (i, j) in [(2, 7), (0, 11), (4, 5)] {
            for h in [1e-3, -1e-3] {
                let mut q = psi.clone();
                q[i] += h * e17[j];
                q[j] -= h * e17[i];
                assert!(cost(&q) >= cost(&psi) - 1e-15, "({i}, {j}, {h})");
            }
        }
        let zero = assign(&set, &forces, &e17, &[]).unwrap();
        assert!(psi.iter().zip(&zero).any(|(p, z)| (p - z).abs() > 1e-3));
    }

    /// The corner of the set at the end of an arc (φ = −θ = −ψ = 25°, the largest tilt), pushed
    /// out by the cone solver's 1e-8 (N = 40 seed 2 ended at such a node): a yaw that realises it
    /// within 1e-7 rad of the bound; 1e-5 out is still named.
    #[test]
    fn a_node_outside_by_the_solvers_tolerance_keeps_its_yaw() {
        let a = 25f64.to_radians();
        let set = AttitudeSet::new(a, a);
        let lg = LegendreGauss::new(4).unwrap();
        let corner = thrust_vector([-a, a, a, -19.0]);
        let out = |e: f64| [corner[0] * (1.0 + e), corner[1] * (1.0 + e), corner[2]];
        assert!(!set.contains(out(1e-8)), "the test needs a node outside the set");
        let mut forces = [[0.0, 0.0, -9.81]; 4];
        forces[1] = out(1e-8);
        let psi = assign(&set, &forces, &lg.control_basis(-1.0), &[]).unwrap();
        let [phi, theta] = AttitudeSet::roll_pitch(forces[1], psi[1]);
        assert!(
            phi.abs().max(theta.abs()) <= a + 1e-7 && psi[1].abs() <= a,
            "{phi} {theta} {}",
            psi[1]
        );
        forces[1] = out(1e-5);
        assert_eq!(
            assign(&set, &forces, &lg.control_basis(-1.0), &[]),
            Err(YawError::NoAttitude { node: 1 })
        );
    }

    #[test]
    fn a_thrust_vector_outside_the_set_is_named() {
        let a = 25f64.to_radians();
        let set = AttitudeSet::new(a, a);
        let lg = LegendreGauss::new(4).unwrap();
        let forces = [
            [0.0, 0.0, -9.81],
            [9.0, 0.0, -9.81],
            [0.0, 0.0, -9.81],
            [0.0, 0.0, -9.81],
        ];
        assert_eq!(
            assign(&set, &forces, &lg.control_basis(-1.0), &[]),
            Err(YawError::NoAttitude { node: 1 })
        );
    }

    /// The active-set QP against clarabel on 200 random yaw QPs of the shape `assign` builds
    /// (K = 20: node intervals, E17's equality, 0-12 sample rows on the control basis): feasible
    /// ones by construction (intervals about a point that meets E17): ours meets every row to
    /// 1e-12 and E17 to 1e-12, its objective (about zero, or about a random anchor) is not above
    /// clarabel's, and the two satisfy the
    /// optimality certificate of a 2-strongly convex objective, `‖ψ_clarabel − ψ‖² ≤ f(ψ_clarabel)
    /// − f(ψ)`; ones with a sample interval beyond every yaw the node intervals allow are
    /// infeasible for both.
    #[test]
    fn the_active_set_qp_matches_clarabel() {
        let lg = LegendreGauss::new(20).unwrap();
        let e17 = lg.control_basis(-1.0);
        let mut rng = crate::prng::SplitMix64::new(7);
        let ee: f64 = e17.iter().map(|w| w * w).sum();
        for case in 0..200 {
            let mut psi0: Vec<f64> = (0..20).map(|_| rng.uniform(-0.4, 0.4)).collect();
            let at0: f64 = psi0.iter().zip(&e17).map(|(p, w)| p * w).sum();
            psi0.iter_mut().zip(&e17).for_each(|(p, w)| *p -= at0 / ee * w);
            let ivs: Vec<[f64; 2]> = psi0
                .iter()
                .map(|p| [p - rng.uniform(0.0, 0.2), p + rng.uniform(0.0, 0.2)])
                .collect();
            let n_rows = case % 13;
            let bases: Vec<Vec<f64>> = (0..n_rows)
                .map(|_| lg.control_basis(rng.uniform(lg.tau[0], lg.tau[19])))
                .collect();
            let samples: Vec<Sample> = bases
                .iter()
                .map(|b| Sample {
                    basis: b,
                    force: [0.0, 0.0, -1.0],
                })
                .collect();
            let mut rows: Vec<(usize, [f64; 2])> = samples
                .iter()
                .enumerate()
                .map(|(s, smp)| {
                    let y: f64 = smp.basis.iter().zip(&psi0).map(|(b, p)| b * p).sum();
                    (s, [y - rng.uniform(0.0, 0.05), y + rng.uniform(0.0, 0.05)])
                })
                .collect();
            let infeasible = n_rows > 0 && case % 4 == 3;
            if infeasible {
                let smp = &samples[0];
                let reach: f64 = smp
                    .basis
                    .iter()
                    .zip(&ivs)
                    .map(|(b, iv)| (b * iv[0]).max(b * iv[1]))
                    .sum();
                rows[0].1 = [reach + 0.1, reach + 0.2];
            }
            // Every other case nearest a random anchor instead of zero.
            let anchor: Vec<f64> = (0..20)
                .map(|_| if case % 2 == 1 { rng.uniform(-0.4, 0.4) } else { 0.0 })
                .collect();
            let ours = qp(&ivs, &e17, &samples, &rows, &anchor);
            let theirs = qp_clarabel(20, &e17, &qp_rows(&ivs, &samples, &rows), &anchor);
            if infeasible {
                assert!(
                    ours.is_none() && theirs.is_none(),
                    "case {case}: found yaws for infeasible rows"
                );
                continue;
            }
            let (ours, theirs) = (ours.expect("feasible"), theirs.expect("feasible"));
            let obj = |p: &[f64]| p.iter().zip(&anchor).map(|(x, a)| (x - a) * (x - a)).sum::<f64>();
            let d2: f64 = ours.iter().zip(&theirs).map(|(a, b)| (a - b) * (a - b)).sum();
            let (fo, ft) = (obj(&ours), obj(&theirs));
            // At the optimum of the 2-strongly convex objective, every feasible ψ has
            // f(ψ) − f(ψ*) ≥ ‖ψ − ψ*‖²: clarabel's point (feasible to its tolerance) certifies ours.
            // Clarabel's point meets the rows to its 1e-10, which moves f by up to about 1e-10 ‖∇f‖.
            let tol = 1e-11 * (1.0 + ft);
            assert!(fo <= ft + tol, "case {case}: objective {fo} above clarabel's {ft}");
            assert!(
                d2 <= ft - fo + 10.0 * tol,
                "case {case}: ‖Δψ‖² = {d2:.2e} against f gap {:.2e}",
                ft - fo
            );
            let worst = qp_rows(&ivs, &samples, &rows)
                .iter()
                .map(|(a, rhs)| a.iter().zip(&ours).map(|(x, p)| x * p).sum::<f64>() - rhs)
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(worst <= 1e-12, "case {case}: a row is exceeded by {worst:.2e}");
            let at0: f64 = ours.iter().zip(&e17).map(|(p, w)| p * w).sum();
            assert!(at0.abs() < 1e-12, "case {case}: extrapolation {at0:.2e}");
        }
    }
}
