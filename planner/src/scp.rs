//! The SQP on the convex reformulation of eq. 4 (the default method): every subproblem is a convex
//! quadratic cone program solved by clarabel.
//!
//! # Why a reformulation
//! In the time-scaled variables of [`crate::transcription`] (`W = sV`, `σ = s²`) write the control as
//! the specific thrust vector `F̂ = σ R(Θ) e3 T` instead of `(Θ, T̂)`. Then eq. 4 collocates linearly,
//!
//! * `Σ_m D_km P_m − W_k = 0`, `Σ_m D_km W_m − σ g e3 − F̂_k = 0` (eq. 17),
//! * end point by quadrature (eq. 15-16): `Σ_k w_k W_k = P_goal − P_0`, `Σ_k w_k (σ g e3 + F̂_k) = 0`,
//!
//! and every bound of eq. 5 and E16 becomes a convex cone:
//!
//! * speed `|V_c| ≤ v_max` ⇔ `W_c² ≤ v_max² σ` (a rotated second-order cone),
//! * thrust `|T| ≤ 2g` ⇔ `‖F̂‖ ≤ |T_min| σ` (a second-order cone); `T ≤ 0` follows from the tilt rows,
//! * tilt `|φ|, |θ| ≤ α` at `ψ = 0` ⇐ `|F̂_x|, |F̂_y| ≤ tan α · (−F̂_z)` (four half-spaces), and `Θ` is
//!   recovered exactly from `F̂` by `R e3 = −F̂ / ‖F̂‖` at `ψ = 0`;
//! * the initial attitude of eq. 8 / E17: `F̂_x, F̂_y` of the control interpolant vanish at `τ = −1`.
//!
//! The tilt square is a slight inner approximation of the set `|φ|, |θ| ≤ α` reaches at `ψ = 0` (it
//! gives up the corners where both angles are at their bound, up to a factor 1/cos α on one axis),
//! and `ψ = 0` gives up using yaw, with which the Euler-angle set reaches about 0.64 g of horizontal
//! acceleration along a diagonal against 0.47 g per axis here (α = 25°). Both can only lengthen
//! `t_f`: on paper10 at K = 20, 26.44 s at the nodes against 26.058 s of the Euler-angle NLP of
//! [`crate::transcription`] solved by [`crate::sqp`] (+1.5 %). The reachable set with yaw is not
//! convex, which is why it is not used here. A flight plan (`Transcription::level_at_end`) also
//! ends at hover thrust, `F̂(τ = 1) = −σ g e3`.
//!
//! # The iteration
//! Only the separation of eq. 9 / E18 stays nonconvex. Its Lagrangian curvature is negative
//! semidefinite (`‖·‖` is convex and the constraint is `‖·‖ ≥ s_min`), so the convexified Hessian
//! the SQP uses ([`crate::sqp`] clips it) is exactly the objective's own; the subproblem keeps the
//! convex constraints exact and linearises the separation at the current iterate,
//! `n̂ᵀ(P_i − P_j) ≥ s_min` with `n̂` the unit direction between the airframes. That half-space lies
//! inside the true feasible set, so from a feasible iterate every subproblem is feasible, every
//! step is feasible and `t_f` decreases monotonically (the convex-concave procedure): no merit
//! function or line search is needed. (A flight plan's control-rate weight trades σ against the
//! rate term, and σ then moves by up to about 1e-5 relative either way between late steps, as on
//! the generated 40-airframe flight plans.) From an infeasible guess the separation rows carry ℓ1
//! slacks with a growing penalty until they vanish.
//!
//! Separation rows enter for the node pairs closer than `s_min + band`; a step that brings an outside
//! pair below `s_min` is re-solved with that pair added, or, where those pairs concern few
//! airframes, repaired by a partial round over them with the others held at the step
//! ([`ScpSettings::repair_max_fraction`]; σ may then end above the previous iterate's, the one
//! exception to its monotone decrease). Refinement points (E20) enter as the
//! same rows on the interpolants of eq. 13-14. The iteration ends when a feasible step no longer
//! lowers σ (relative change below `tol_obj`), or at once when no separation row binds at the step:
//! then the step solves the true problem locally, since `‖Δ‖ ≥ n̂ᵀΔ > s_min` there. With
//! [`ScpSettings::provisional`] it ends at the first feasible step instead, and the caller goes on
//! from there.

use crate::model::{controls_for, ThrustAxis, G};
use crate::sqp::IterationRecord;
use crate::status::Status;
use crate::transcription::{norm, PointConstraint, Transcription, NV};
use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use std::time::Instant;

/// Variables per node of the convex program: `P (3), W (3), F̂ (3)`.
pub const NZ: usize = 9;

/// Strength of the proximal term (per squared typical magnitude of each variable). Without it the
/// subproblem is an SOCP whose minimiser is not unique for the airframes that do not set `t_f`, and
/// clarabel stalls on it; 1e-5 keeps it strictly convex while moving `t_f` by less than 1e-6.
const PROXIMAL: f64 = 1e-5;

/// A linearised separation row with more margin than this (m) at a step does not bind.
const SEP_ACTIVE_M: f64 = 1e-3;

/// Settings of the convex-subproblem SQP.
#[derive(Debug, Clone, Copy)]
pub struct ScpSettings {
    /// Iteration limit (subproblems solved, re-solves included).
    pub max_iterations: usize,
    /// Feasibility tolerance on separation (m) and the node constraints.
    pub tol_feas: f64,
    /// Converged when the relative change of `σ` in one step is below this ...
    ///
    /// 1e-6, i.e. about 5e-7 of `t_f` (20 µs on a 40 s plan). Where two airframes keep contact
    /// the iteration converges only linearly: each step slides the pair a little along the
    /// linearised row, σ falls by a few 1e-7 per step and positions move by about a metre. With
    /// 1e-7 a generated 3-airframe problem took 123 subproblems (66 with 1e-6); over 120
    /// generated problems (2-16 airframes, seeds 1-5, both guesses, with and without `--flight`)
    /// 1e-6 took 30 % fewer subproblems and moved `t_f` by at most 9e-5 relative, either way, and
    /// every plan still passed the dense-grid check. Plans that converge because no separation
    /// row binds (paper10, and its flight plan) are unchanged to the last bit.
    pub tol_obj: f64,
    /// ... and no position moved more than this (m).
    pub tol_step_m: f64,
    /// Initial ℓ1 penalty on separation slacks (per metre, relative to the scaled objective).
    pub slack_penalty: f64,
    /// Node pairs closer than `s_min + band` (m) enter the subproblem.
    pub band_m: f64,
    /// End at the first accepted feasible step even if it does not meet the convergence test (a
    /// provisional end, [`ScpResult::provisional`]). The planner's rounds do: where the dense check
    /// then adds points, the subproblem that would have confirmed σ is the next round's first one
    /// anyway; where it adds none, the planner confirms with a strict round ([`crate::solve()`]).
    pub provisional: bool,
    /// A step whose outside-pair violations (see `band_m`) involve at most this fraction of the
    /// airframes is repaired by a partial round over those airframes, the others held at the step
    /// ([`crate::scp_round`]), instead of re-solving the whole subproblem; 0 always re-solves.
    ///
    /// Why: one pair brought below `s_min` cost a whole coupled re-solve, as dear as the first
    /// subproblem (0.7-1.2 s at N = 40; generated N = 40 seed 3 re-solved three times for 5, 1
    /// and 1 pairs). The repair over the few airframes concerned takes about a tenth of that.
    /// Where many airframes are involved the whole re-solve is kept: a repair over most of them at
    /// the step's crowded positions cost more than the re-solve (docs/planner.md).
    pub repair_max_fraction: f64,
}

impl Default for ScpSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tol_feas: 1e-6,
            tol_obj: 1e-6,
            tol_step_m: 1e-3,
            slack_penalty: 10.0,
            band_m: 3.0,
            provisional: false,
            repair_max_fraction: 0.5,
        }
    }
}

/// What the iteration returns.
#[derive(Debug, Clone)]
pub struct ScpResult {
    /// Final iterate in the layout of [`Transcription`] (`Θ, T̂` recovered from `F̂` at `ψ = 0`).
    pub x: Vec<f64>,
    /// `Converged`, `Infeasible`, `IterationLimit` or `NumericalFailure`.
    pub status: Status,
    /// Subproblems solved.
    pub iterations: usize,
    /// Constraints that conflict (for `Infeasible`).
    pub conflicts: Vec<String>,
    /// Seconds in clarabel.
    pub qp_s: f64,
    /// Seconds assembling the subproblems.
    pub eval_s: f64,
    /// Airframes the iteration solved (fewer than all in a partial refinement round,
    /// [`crate::scp_round`]).
    pub airframes_solved: usize,
    /// The iteration ended at a feasible step that did not meet the convergence test
    /// ([`ScpSettings::provisional`]).
    pub provisional: bool,
    /// Steps repaired by a partial round instead of a re-solve ([`ScpSettings::repair_max_fraction`]).
    pub repairs: usize,
}

/// A point an airframe of the program keeps `s_min` from: a held airframe's position at a node
/// or at a refinement point, in a partial refinement round ([`crate::scp_round`]).
#[derive(Debug, Clone)]
pub struct Keepout {
    /// Airframe of the program.
    pub i: usize,
    /// Node `k`, or `None` for a refinement point at `basis`.
    pub node: Option<usize>,
    /// State basis over the K+1 support points (index 0 is the start); empty for a node.
    pub basis: Vec<f64>,
    /// The point (m, NED).
    pub p: [f64; 3],
}

/// The other side of a separation row.
#[derive(Debug, Clone, Copy)]
enum Partner {
    Airframe(usize),
    Fixed([f64; 3]),
}

/// One separation row `n̂ᵀ(P_i(τ) − P_j(τ)) ≥ s_min − e`, or `n̂ᵀ(P_i(τ) − p) ≥ s_min − e` for a
/// fixed point `p`.
#[derive(Debug, Clone)]
struct SepRow<'a> {
    i: usize,
    j: Partner,
    /// Node `k` (a single unit weight) or a refinement point's state basis over the K+1 support
    /// points (index 0 is the start).
    at: Where<'a>,
    n: [f64; 3],
}

impl<'a> SepRow<'a> {
    /// The row of pair (i, j) at `at`, linearised at the iterate `z`, and the pair's distance there.
    fn linearised(tr: &Transcription, z: &[f64], lay: &Layout, i: usize, j: usize, at: Where<'a>) -> (Self, f64) {
        let (dv, dn) = distance(tr, z, lay, i, j, &at);
        (
            Self {
                i,
                j: Partner::Airframe(j),
                n: direction(dv, dn, i, j),
                at,
            },
            dn,
        )
    }

    /// The row of keep-out `ko`, linearised at the iterate `z`.
    fn keepout(tr: &Transcription, z: &[f64], lay: &Layout, ko: &'a Keepout) -> Self {
        let at = match ko.node {
            Some(k) => Where::Node(k),
            None => Where::Basis(&ko.basis),
        };
        let mut row = Self {
            i: ko.i,
            j: Partner::Fixed(ko.p),
            n: [0.0; 3],
            at,
        };
        let (dv, dn) = row.gap(tr, z, lay);
        row.n = direction(dv, dn, ko.i, usize::MAX);
        row
    }

    /// The row's margin at `z`: `n̂ᵀ(P_i − P_j) − s_min` (m), negative where it is violated.
    fn margin(&self, tr: &Transcription, z: &[f64], lay: &Layout) -> f64 {
        let (dv, _) = self.gap(tr, z, lay);
        self.n[0] * dv[0] + self.n[1] * dv[1] + self.n[2] * dv[2] - tr.sep
    }

    /// `P_i − P_j` (or `P_i − p`) at the row's point in `z`, and its norm.
    fn gap(&self, tr: &Transcription, z: &[f64], lay: &Layout) -> ([f64; 3], f64) {
        match self.j {
            Partner::Airframe(j) => distance(tr, z, lay, self.i, j, &self.at),
            Partner::Fixed(p) => {
                let a = pos(tr, z, lay, self.i, &self.at);
                let d = [a[0] - p[0], a[1] - p[1], a[2] - p[2]];
                (d, norm(d))
            }
        }
    }
}

#[derive(Debug, Clone)]
enum Where<'a> {
    Node(usize),
    Basis(&'a [f64]),
}

/// The iterate of the convex program: `z` of length `N K NZ + 1` (σ last).
struct Layout {
    na: usize,
    k: usize,
}

impl Layout {
    #[inline]
    fn iz(&self, i: usize, k: usize, c: usize) -> usize {
        (i * self.k + k) * NZ + c
    }
    #[inline]
    fn isig(&self) -> usize {
        self.na * self.k * NZ
    }
    fn n(&self) -> usize {
        self.isig() + 1
    }
}

/// The control of the convex program at node `k` of airframe `i` of `x`: `F̂ = R(Θ) e3 T̂`.
pub(crate) fn f_hat(tr: &Transcription, x: &[f64], i: usize, k: usize) -> [f64; 3] {
    let th = [x[tr.ix(i, k, 6)], x[tr.ix(i, k, 7)], x[tr.ix(i, k, 8)]];
    let t_hat = x[tr.ix(i, k, 9)];
    ThrustAxis::new(th).r.map(|rc| rc * t_hat)
}

/// `z` from transcription variables: `F̂ = R(Θ) e3 T̂`.
fn from_transcription(tr: &Transcription, x: &[f64], lay: &Layout) -> Vec<f64> {
    let mut z = vec![0.0; lay.n()];
    for i in 0..lay.na {
        for k in 0..lay.k {
            for c in 0..6 {
                z[lay.iz(i, k, c)] = x[tr.ix(i, k, c)];
            }
            let f = f_hat(tr, x, i, k);
            for c in 0..3 {
                z[lay.iz(i, k, 6 + c)] = f[c];
            }
        }
    }
    z[lay.isig()] = x[tr.isig()];
    z
}

/// Transcription variables from `z`: `T̂ = −‖F̂‖`, `R e3 = −F̂/‖F̂‖` at `ψ = 0` (eq. 4 inverted).
fn to_transcription(tr: &Transcription, z: &[f64], lay: &Layout) -> Vec<f64> {
    let mut x = vec![0.0; tr.isig() + 1];
    for i in 0..lay.na {
        for k in 0..lay.k {
            for c in 0..6 {
                x[tr.ix(i, k, c)] = z[lay.iz(i, k, c)];
            }
            // F̂ is σ times the specific thrust, and the inverse of eq. 4 is homogeneous in it:
            // `controls_for` of the "acceleration" F̂ + g e3 gives Θ at ψ = 0 and T̂ = −‖F̂‖.
            let u = controls_for([z[lay.iz(i, k, 6)], z[lay.iz(i, k, 7)], z[lay.iz(i, k, 8)] + G]);
            for (c, uc) in u.iter().enumerate() {
                x[tr.ix(i, k, 6 + c)] = *uc;
            }
        }
    }
    x[tr.isig()] = z[lay.isig()];
    debug_assert_eq!(NV, 10);
    x
}

/// `x` at `σ_new` with every airframe held: `P` and `W` at the nodes kept, `F̂ = D W − σ g e3`
/// shifted by `−(σ_new − σ) g e3` so eq. 17 and the end-point equations stay exact
/// (see [`crate::scp_round`] for why the convex constraints then still hold when `σ_new ≥ σ`).
pub(crate) fn hold_at_sigma(tr: &Transcription, x: &[f64], sigma_new: f64) -> Vec<f64> {
    let lay = Layout {
        na: tr.airframes(),
        k: tr.lg.k,
    };
    let mut z = from_transcription(tr, x, &lay);
    let dsig = sigma_new - z[lay.isig()];
    for i in 0..lay.na {
        for k in 0..lay.k {
            z[lay.iz(i, k, 8)] -= dsig * G;
        }
    }
    z[lay.isig()] = sigma_new;
    to_transcription(tr, &z, &lay)
}

/// Position of airframe `i` at `at` in `z`.
fn pos(tr: &Transcription, z: &[f64], lay: &Layout, i: usize, at: &Where) -> [f64; 3] {
    match at {
        Where::Node(k) => [z[lay.iz(i, *k, 0)], z[lay.iz(i, *k, 1)], z[lay.iz(i, *k, 2)]],
        Where::Basis(b) => {
            let mut p = [0.0; 3];
            for c in 0..3 {
                p[c] = b[0] * tr.starts[i][c] + (1..b.len()).map(|m| b[m] * z[lay.iz(i, m - 1, c)]).sum::<f64>();
            }
            p
        }
    }
}

fn distance(tr: &Transcription, z: &[f64], lay: &Layout, i: usize, j: usize, at: &Where) -> ([f64; 3], f64) {
    let (a, b) = (pos(tr, z, lay, i, at), pos(tr, z, lay, j, at));
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d, norm(d))
}

/// The unit direction of `d`, or, for coincident points, a horizontal direction fixed by the pair
/// (any unit vector is a valid linearisation of `‖·‖` there).
fn direction(d: [f64; 3], n: f64, i: usize, j: usize) -> [f64; 3] {
    if n > 1e-6 {
        [d[0] / n, d[1] / n, d[2] / n]
    } else {
        let a = (i * 7 + j * 13) as f64;
        [a.cos(), a.sin(), 0.0]
    }
}

/// Sparse rows of `A z + s = b` grouped by cone, assembled once per subproblem.
#[derive(Default)]
struct Rows {
    r: Vec<usize>,
    c: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    fn m(&self) -> usize {
        self.b.len()
    }
    /// Appends one row `Σ a_c z_c (+ s) = b`.
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(c, v) in entries {
            if v != 0.0 {
                self.r.push(r);
                self.c.push(c);
                self.v.push(v);
            }
        }
        self.b.push(b);
    }
    /// Opens or extends a run of `m` rows of the cone `kind`.
    fn cone(&mut self, kind: ConeKind, m: usize) {
        use SupportedConeT::*;
        match (kind, self.cones.last_mut()) {
            (ConeKind::Zero, Some(ZeroConeT(n))) => *n += m,
            (ConeKind::NonNeg, Some(NonnegativeConeT(n))) => *n += m,
            (ConeKind::Zero, _) => self.cones.push(ZeroConeT(m)),
            (ConeKind::NonNeg, _) => self.cones.push(NonnegativeConeT(m)),
            (ConeKind::Soc, _) => self.cones.push(SecondOrderConeT(m)),
        }
    }
}

#[derive(Clone, Copy)]
enum ConeKind {
    Zero,
    NonNeg,
    Soc,
}

/// The subproblem at the iterate `zb` with separation rows `seps`. Slack `e_r ≥ 0` of row `r` is
/// variable `n + r`.
struct Subproblem {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

#[allow(clippy::too_many_arguments)]
fn build(tr: &Transcription, lay: &Layout, zb: &[f64], seps: &[SepRow<'_>], penalty: f64) -> Subproblem {
    let lim = &tr.limits;
    let (na, kk) = (lay.na, lay.k);
    let n = lay.n();
    let ns = seps.len();
    let nt = n + ns;
    let isig = lay.isig();
    let sig_ref = zb[isig].max(1e-6);
    let d = &tr.lg.d;
    let w = &tr.lg.w;
    let mut rw = Rows::default();
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(kk + 2);
    let end_basis = if tr.level_at_end {
        tr.lg.control_basis(1.0)
    } else {
        Vec::new()
    };
    // Equalities: collocation (eq. 17), quadrature end point (eq. 15-16), initial attitude (E17).
    let zero_start = rw.m();
    for i in 0..na {
        for k in 0..kk {
            for c in 0..3 {
                e.clear();
                for m in 1..=kk {
                    e.push((lay.iz(i, m - 1, c), d[k][m]));
                }
                e.push((lay.iz(i, k, 3 + c), -1.0));
                rw.row(&e, -d[k][0] * tr.starts[i][c]);
            }
            for c in 0..3 {
                e.clear();
                for m in 1..=kk {
                    e.push((lay.iz(i, m - 1, 3 + c), d[k][m]));
                }
                e.push((lay.iz(i, k, 6 + c), -1.0));
                if c == 2 {
                    e.push((isig, -G));
                }
                rw.row(&e, 0.0);
            }
        }
        for c in 0..3 {
            e.clear();
            for k in 0..kk {
                e.push((lay.iz(i, k, 3 + c), w[k]));
            }
            rw.row(&e, tr.goals[i][c] - tr.starts[i][c]);
        }
        for c in 0..3 {
            e.clear();
            for k in 0..kk {
                e.push((lay.iz(i, k, 6 + c), w[k]));
            }
            if c == 2 {
                e.push((isig, G * w.iter().sum::<f64>()));
            }
            rw.row(&e, 0.0);
        }
        for c in 0..2 {
            e.clear();
            for k in 0..kk {
                e.push((lay.iz(i, k, 6 + c), tr.theta0_basis()[k]));
            }
            rw.row(&e, 0.0);
        }
        if tr.level_at_end {
            // F̂(τ = 1) = −σ g e3: hover thrust at t_f, the reference acceleration ends at zero.
            for c in 0..3 {
                e.clear();
                for k in 0..kk {
                    e.push((lay.iz(i, k, 6 + c), end_basis[k]));
                }
                if c == 2 {
                    e.push((isig, G));
                }
                rw.row(&e, 0.0);
            }
        }
    }
    rw.cone(ConeKind::Zero, rw.m() - zero_start);
    // Linear inequalities `A z ≤ b`.
    let nn_start = rw.m();
    let tan_a = lim.tilt.tan();
    for i in 0..na {
        for k in 0..kk {
            let (px, py, pz) = (lay.iz(i, k, 0), lay.iz(i, k, 1), lay.iz(i, k, 2));
            rw.row(&[(px, 1.0)], lim.xy);
            rw.row(&[(px, -1.0)], lim.xy);
            rw.row(&[(py, 1.0)], lim.xy);
            rw.row(&[(py, -1.0)], lim.xy);
            rw.row(&[(pz, 1.0)], 0.0);
            rw.row(&[(pz, -1.0)], lim.alt_max);
            let (fx, fy, fz) = (lay.iz(i, k, 6), lay.iz(i, k, 7), lay.iz(i, k, 8));
            for (f, s) in [(fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0)] {
                rw.row(&[(f, s), (fz, tan_a)], 0.0);
            }
            if lim.thrust_max < 0.0 {
                // ‖F̂‖ ≥ |T_max| σ is nonconvex: linearised like the separation (an inner half-space).
                let fb = [zb[fx], zb[fy], zb[fz]];
                let nb = norm(fb).max(1e-9);
                rw.row(
                    &[
                        (fx, fb[0] / nb),
                        (fy, fb[1] / nb),
                        (fz, fb[2] / nb),
                        (isig, -lim.thrust_max.abs()),
                    ],
                    0.0,
                );
            }
        }
    }
    rw.row(&[(isig, -1.0)], -(0.5 * lim.tf_min).powi(2));
    rw.row(&[(isig, 1.0)], (0.5 * lim.tf_max).powi(2));
    for (r, s) in seps.iter().enumerate() {
        // −n̂ᵀ(P_i − P_j) − e ≤ −s_min (or −n̂ᵀ(P_i − p) for a fixed point p), with the start
        // positions of a basis row and the fixed point moved to b.
        e.clear();
        let mut rhs = -tr.sep;
        match (&s.at, s.j) {
            (Where::Node(k), Partner::Airframe(j)) => {
                for c in 0..3 {
                    e.push((lay.iz(s.i, *k, c), -s.n[c]));
                    e.push((lay.iz(j, *k, c), s.n[c]));
                }
            }
            (Where::Basis(bs), Partner::Airframe(j)) => {
                for c in 0..3 {
                    rhs += s.n[c] * bs[0] * (tr.starts[s.i][c] - tr.starts[j][c]);
                    for m in 1..bs.len() {
                        e.push((lay.iz(s.i, m - 1, c), -s.n[c] * bs[m]));
                        e.push((lay.iz(j, m - 1, c), s.n[c] * bs[m]));
                    }
                }
            }
            (Where::Node(k), Partner::Fixed(p)) => {
                for c in 0..3 {
                    rhs -= s.n[c] * p[c];
                    e.push((lay.iz(s.i, *k, c), -s.n[c]));
                }
            }
            (Where::Basis(bs), Partner::Fixed(p)) => {
                for c in 0..3 {
                    rhs += s.n[c] * (bs[0] * tr.starts[s.i][c] - p[c]);
                    for m in 1..bs.len() {
                        e.push((lay.iz(s.i, m - 1, c), -s.n[c] * bs[m]));
                    }
                }
            }
        }
        e.push((n + r, -1.0));
        rw.row(&e, rhs);
        rw.row(&[(n + r, -1.0)], 0.0);
    }
    let mut socs: Vec<PointCone> = Vec::new();
    for pc in &tr.extra {
        match pc {
            PointConstraint::State {
                i,
                comp,
                basis,
                upper,
                limit,
                ..
            } if *comp < 3 => {
                e.clear();
                let sgn = if *upper { 1.0 } else { -1.0 };
                for m in 1..basis.len() {
                    e.push((lay.iz(*i, m - 1, *comp), sgn * basis[m]));
                }
                rw.row(&e, sgn * (limit - basis[0] * tr.starts[*i][*comp]));
            }
            PointConstraint::State {
                i, comp, basis, limit, ..
            } => socs.push(PointCone::Speed {
                i: *i,
                c: *comp - 3,
                basis: basis.clone(),
                v: limit.abs(),
            }),
            PointConstraint::Control { i, comp, basis, .. } => match comp {
                0 | 1 => {
                    // Tilt at τ* on the F̂ interpolant (ψ ≡ 0).
                    for s in [1.0, -1.0] {
                        e.clear();
                        for k in 0..kk {
                            e.push((lay.iz(*i, k, 6 + comp), s * basis[k]));
                            e.push((lay.iz(*i, k, 8), tan_a * basis[k]));
                        }
                        rw.row(&e, 0.0);
                    }
                }
                3 => socs.push(PointCone::Thrust {
                    i: *i,
                    basis: basis.clone(),
                }),
                // ψ is identically zero in this formulation.
                _ => {}
            },
            // Separation points are linearised by the caller into `seps`.
            PointConstraint::Separation { .. } => {}
        }
    }
    rw.cone(ConeKind::NonNeg, rw.m() - nn_start);
    // Second-order cones, `s = b − A z`.
    let s_ref = sig_ref.sqrt();
    let speed_cone = |rw: &mut Rows, v: f64, wrow: &[(usize, f64)]| {
        // 2 y c ≥ W² with y = v² σ / (2c), c ≈ y at the reference: ‖(W, (y − c)/√2)‖ ≤ (y + c)/√2.
        let cc = v * s_ref / 2f64.sqrt();
        let a = v * v / (2.0 * cc * 2f64.sqrt());
        rw.row(&[(isig, -a)], cc / 2f64.sqrt());
        let neg: Vec<(usize, f64)> = wrow.iter().map(|&(j, x)| (j, -x)).collect();
        rw.row(&neg, 0.0);
        rw.row(&[(isig, -a)], -cc / 2f64.sqrt());
        rw.cone(ConeKind::Soc, 3);
    };
    let thrust_cone = |rw: &mut Rows, f: [Vec<(usize, f64)>; 3]| {
        rw.row(&[(isig, -lim.thrust_min.abs())], 0.0);
        for fc in f {
            let neg: Vec<(usize, f64)> = fc.iter().map(|&(j, x)| (j, -x)).collect();
            rw.row(&neg, 0.0);
        }
        rw.cone(ConeKind::Soc, 4);
    };
    for i in 0..na {
        for k in 0..kk {
            for c in 0..3 {
                speed_cone(&mut rw, lim.speed, &[(lay.iz(i, k, 3 + c), 1.0)]);
            }
            thrust_cone(
                &mut rw,
                [
                    vec![(lay.iz(i, k, 6), 1.0)],
                    vec![(lay.iz(i, k, 7), 1.0)],
                    vec![(lay.iz(i, k, 8), 1.0)],
                ],
            );
        }
    }
    for pcn in socs {
        match pcn {
            PointCone::Speed { i, c, basis, v } => {
                // W at the start is zero (rest), so only the LG nodes enter.
                let wrow: Vec<(usize, f64)> = (1..basis.len()).map(|m| (lay.iz(i, m - 1, 3 + c), basis[m])).collect();
                speed_cone(&mut rw, v, &wrow);
            }
            PointCone::Thrust { i, basis } => {
                let f = [0, 1, 2].map(|c| (0..kk).map(|k| (lay.iz(i, k, 6 + c), basis[k])).collect::<Vec<_>>());
                thrust_cone(&mut rw, f);
            }
        }
    }
    // Objective: σ / σ_ref, slack penalty, and the control-rate term ρ Σ ((F̂_{k+1} − F̂_k) / (σ_ref g))².
    let mut q = vec![0.0; nt];
    q[isig] = 1.0 / sig_ref;
    for r in 0..ns {
        q[n + r] = penalty;
    }
    let (mut pr, mut pcol, mut pv) = (Vec::new(), Vec::new(), Vec::new());
    // Proximal term δ Σ ((z − z̄)/scale)²: makes the subproblem strictly convex, so its solution is
    // unique and the interior-point method converges fast, without changing the fixed points.
    let delta = PROXIMAL;
    for (j, scj) in column_scale(tr, lay, sig_ref, n).iter().enumerate() {
        let h = 2.0 * delta / (scj * scj);
        pr.push(j);
        pcol.push(j);
        pv.push(h);
        q[j] -= h * zb[j];
    }
    if tr.rate_weight > 0.0 {
        let wgt = 2.0 * tr.rate_weight / (sig_ref * G).powi(2);
        for i in 0..na {
            for k in 0..kk - 1 {
                for c in 6..9 {
                    let (a, b) = (lay.iz(i, k, c), lay.iz(i, k + 1, c));
                    pr.extend([a, b, a]);
                    pcol.extend([a, b, b]);
                    pv.extend([wgt, wgt, -wgt]);
                }
            }
        }
    }
    Subproblem {
        p: crate::csc::from_triplets(nt, nt, pr, pcol, pv),
        q,
        a: crate::csc::from_triplets(rw.m(), nt, rw.r, rw.c, rw.v),
        b: rw.b,
        cones: rw.cones,
    }
}

enum PointCone {
    Speed {
        i: usize,
        c: usize,
        basis: Vec<f64>,
        v: f64,
    },
    Thrust {
        i: usize,
        basis: Vec<f64>,
    },
}

enum SubFail {
    Infeasible,
    Numerical,
}

struct SubOut {
    z: Vec<f64>,
    slack: Vec<f64>,
    iterations: u32,
    /// Ended `Solved` or `AlmostSolved` (not a usable early stop).
    clean: bool,
}

/// Typical magnitude of each variable of the subproblem at the reference `σ̄` (slacks: 1 m).
fn column_scale(tr: &Transcription, lay: &Layout, sig_ref: f64, nt: usize) -> Vec<f64> {
    let s_ref = sig_ref.sqrt();
    let v = tr.limits.speed;
    let sc = [
        100.0,
        100.0,
        100.0,
        v * s_ref,
        v * s_ref,
        v * s_ref,
        G * sig_ref,
        G * sig_ref,
        G * sig_ref,
    ];
    let mut out = vec![1.0; nt];
    for (j, o) in out.iter_mut().enumerate().take(lay.isig()) {
        *o = sc[j % NZ];
    }
    out[lay.isig()] = sig_ref;
    out
}

/// The subproblem in the variables `z̃ = z / scale`, with every linear row and every cone divided by
/// its largest coefficient, so clarabel's own equilibration starts from O(1) data.
fn scaled(sp: &Subproblem, col: &[f64]) -> Subproblem {
    let mut a = sp.a.clone();
    let mut b = sp.b.clone();
    for c in 0..a.n {
        for idx in a.colptr[c]..a.colptr[c + 1] {
            a.nzval[idx] *= col[c];
        }
    }
    let mut rmax = vec![0.0_f64; a.m];
    for idx in 0..a.nzval.len() {
        let r = a.rowval[idx];
        rmax[r] = rmax[r].max(a.nzval[idx].abs());
    }
    // Rows of one second-order cone share one factor.
    let mut rs = vec![1.0; a.m];
    let mut row = 0;
    for cone in &sp.cones {
        match cone {
            SupportedConeT::SecondOrderConeT(m) => {
                let f = rmax[row..row + m].iter().fold(0.0_f64, |x, &y| x.max(y));
                let f = if f > 0.0 { 1.0 / f } else { 1.0 };
                rs[row..row + m].iter_mut().for_each(|x| *x = f);
                row += m;
            }
            SupportedConeT::ZeroConeT(m) | SupportedConeT::NonnegativeConeT(m) => {
                for r in row..row + m {
                    rs[r] = if rmax[r] > 0.0 { 1.0 / rmax[r] } else { 1.0 };
                }
                row += m;
            }
            _ => unreachable!("the subproblem uses zero, non-negative and second-order cones only"),
        }
    }
    for idx in 0..a.nzval.len() {
        a.nzval[idx] *= rs[a.rowval[idx]];
    }
    for (bi, r) in b.iter_mut().zip(&rs) {
        *bi *= r;
    }
    let mut p = sp.p.clone();
    for c in 0..p.n {
        for idx in p.colptr[c]..p.colptr[c + 1] {
            p.nzval[idx] *= col[c] * col[p.rowval[idx]];
        }
    }
    let q = sp.q.iter().zip(col).map(|(q, c)| q * c).collect();
    Subproblem {
        p,
        q,
        a,
        b,
        cones: sp.cones.clone(),
    }
}

/// Solves one subproblem. The first attempt runs without iterative refinement of the KKT solves;
/// a run that does not end `Solved` / `AlmostSolved` is repeated with it (clarabel's default).
///
/// Why: on these subproblems refinement costs a third of clarabel's time (each refinement step is
/// one more triangular solve and one product with the KKT matrix) and changes nothing that
/// matters: `t_f` agrees to within 1e-5 relative (paper10 1.2e-6, generated N = 20 7.4e-6, N = 40
/// 2.9e-7 against always refining, measured with the SCP's tolerance on σ at 1e-7 per step), while
/// the planner runs 1.25-1.75x faster (medians of three interleaved runs: paper10 0.84 -> 0.67 s,
/// N = 20 5.8 -> 3.9 s, N = 40 22.6 -> 12.9 s). The repeat keeps the robustness refinement buys
/// for the rare subproblem where the unrefined directions stall (one in the 40 solves of
/// `planner bench`).
fn solve_sub(sp: &Subproblem, col: &[f64], n: usize) -> Result<SubOut, SubFail> {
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
fn solve_scaled(sp: &Subproblem, col: &[f64], n: usize, refine: bool) -> Result<SubOut, SubFail> {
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
        slack: x[n..].to_vec(),
        iterations: sol.iterations,
        clean,
    })
}

/// Runs the iteration on `tr` from the transcription variables `x0`.
pub fn solve(
    tr: &Transcription,
    x0: &[f64],
    s: &ScpSettings,
    log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ScpResult {
    iterate(tr, x0, s, &[], log, true)
}

/// [`solve`] with separation rows to fixed points besides those between the airframes.
pub fn solve_with(
    tr: &Transcription,
    x0: &[f64],
    s: &ScpSettings,
    keepouts: &[Keepout],
    log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ScpResult {
    iterate(tr, x0, s, keepouts, log, false)
}

/// The iteration; `repair` allows repairs by partial rounds ([`ScpSettings::repair_max_fraction`]),
/// which the partial rounds themselves, and a repair's fallback, do not make.
pub(crate) fn iterate(
    tr: &Transcription,
    x0: &[f64],
    s: &ScpSettings,
    keepouts: &[Keepout],
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    repair: bool,
) -> ScpResult {
    let start = Instant::now();
    let lay = Layout {
        na: tr.airframes(),
        k: tr.lg.k,
    };
    let n = lay.n();
    let mut zb = from_transcription(tr, x0, &lay);
    let isig = lay.isig();
    let (mut qp_s, mut eval_s) = (0.0, 0.0);
    let mut penalty = s.slack_penalty;
    // Node pairs forced into the working set after a step violated them.
    let npairs = lay.na * lay.na.saturating_sub(1) / 2;
    let mut forced = vec![false; npairs * lay.k];
    let mut iterations = 0;
    let mut status = Status::IterationLimit;
    let mut conflicts = Vec::new();
    let mut last_slack = f64::INFINITY;
    let mut provisional = false;
    let mut repairs = 0;
    while iterations < s.max_iterations {
        let t_eval = Instant::now();
        let mut seps = Vec::new();
        let mut p = 0;
        for i in 0..lay.na {
            for j in i + 1..lay.na {
                for k in 0..lay.k {
                    let (row, dn) = SepRow::linearised(tr, &zb, &lay, i, j, Where::Node(k));
                    if dn < tr.sep + s.band_m || forced[p * lay.k + k] {
                        seps.push(row);
                    }
                }
                p += 1;
            }
        }
        for pc in &tr.extra {
            if let PointConstraint::Separation { i, j, basis, .. } = pc {
                seps.push(SepRow::linearised(tr, &zb, &lay, *i, *j, Where::Basis(basis)).0);
            }
        }
        seps.extend(keepouts.iter().map(|ko| SepRow::keepout(tr, &zb, &lay, ko)));
        let sp = build(tr, &lay, &zb, &seps, penalty);
        eval_s += t_eval.elapsed().as_secs_f64();
        let t_qp = Instant::now();
        let col = column_scale(tr, &lay, zb[isig].max(1e-6), n + seps.len());
        let out = solve_sub(&sp, &col, n);
        qp_s += t_qp.elapsed().as_secs_f64();
        iterations += 1;
        let out = match out {
            Ok(o) => o,
            Err(SubFail::Infeasible) => {
                status = Status::Infeasible;
                conflicts = infeasibility_report(tr);
                break;
            }
            Err(SubFail::Numerical) => {
                status = Status::NumericalFailure;
                break;
            }
        };
        // A step that takes an outside pair below s_min is re-solved with that pair in the set.
        let mut added = 0;
        let mut involved = vec![false; lay.na];
        let mut p = 0;
        for i in 0..lay.na {
            for j in i + 1..lay.na {
                for k in 0..lay.k {
                    let f = &mut forced[p * lay.k + k];
                    if !*f {
                        let (_, dn) = distance(tr, &out.z, &lay, i, j, &Where::Node(k));
                        let (_, db) = distance(tr, &zb, &lay, i, j, &Where::Node(k));
                        if dn < tr.sep - s.tol_feas && db >= tr.sep + s.band_m {
                            *f = true;
                            added += 1;
                            involved[i] = true;
                            involved[j] = true;
                        }
                    }
                }
                p += 1;
            }
        }
        let slack = out.slack.iter().fold(0.0_f64, |a, &v| a.max(v));
        // Smallest margin of a linearised separation row at the step (m).
        let sep_margin = seps
            .iter()
            .map(|r| r.margin(tr, &out.z, &lay))
            .fold(f64::INFINITY, f64::min);
        let dsig = (out.z[isig] - zb[isig]).abs() / zb[isig].max(1e-9);
        let dpos = (0..lay.na * lay.k)
            .flat_map(|nk| (0..3).map(move |c| nk * NZ + c))
            .fold(0.0_f64, |a, j| a.max((out.z[j] - zb[j]).abs()));
        if let Some(f) = log.as_mut() {
            f(&IterationRecord {
                iter: iterations - 1,
                objective: out.z[isig],
                inf_pr: slack,
                step: dpos,
                alpha: if added == 0 { 1.0 } else { 0.0 },
                ls: added,
                qp_iterations: out.iterations,
                working: seps.len(),
                elastic: slack > s.tol_feas,
                penalty,
                delta: PROXIMAL,
                elapsed_s: start.elapsed().as_secs_f64(),
                convex: true,
            });
        }
        // A feasible step (but for its outside pairs) that concerns few airframes is repaired over
        // those: the held ones keep the step, which meets every row among them, and stay feasible
        // at the repaired σ, which the partial round keeps at or above the step's.
        let ids: Vec<usize> = if added > 0 {
            (0..lay.na).filter(|&i| involved[i]).collect()
        } else {
            Vec::new()
        };
        if added > 0
            && repair
            && iterations < s.max_iterations
            && slack <= s.tol_feas
            && ids.len() < lay.na
            && ids.len() as f64 <= s.repair_max_fraction * lay.na as f64
        {
            // A partial round from the step, falling back to the whole program from the step
            // (within the iterations left, without repairs of its own, so they do not nest).
            let r = crate::scp_round::round(
                tr,
                &to_transcription(tr, &out.z, &lay),
                &ids,
                &ScpSettings {
                    max_iterations: s.max_iterations - iterations,
                    ..*s
                },
                log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
                false,
            );
            iterations += r.iterations;
            qp_s += r.qp_s;
            eval_s += r.eval_s;
            if r.status == Status::Converged {
                repairs += usize::from(r.airframes_solved < lay.na);
                zb = from_transcription(tr, &r.x, &lay);
                last_slack = 0.0;
                // The repaired iterate is feasible; the next subproblem (or, for a provisional
                // end, the next round) judges convergence from it.
                if s.provisional {
                    status = Status::Converged;
                    provisional = true;
                    break;
                }
                continue;
            }
            // Out of iterations or no converged repair: the whole re-solve below (the loop ends
            // at the budget).
        }
        if added > 0 {
            continue;
        }
        zb = out.z;
        if slack > s.tol_feas {
            // Slacks that do not shrink by half get a tenfold penalty.
            if slack > 0.5 * last_slack {
                penalty *= 10.0;
            }
            last_slack = slack;
            if penalty > 1e8 {
                status = Status::Infeasible;
                conflicts.push(format!(
                    "separation cannot be met: slack {slack:.3e} m remains at penalty {penalty:.1e}"
                ));
                break;
            }
            continue;
        }
        last_slack = slack;
        // Every accepted iterate is feasible and σ decreases monotonically (without a rate weight,
        // and but for a repair, which may end above the previous σ), so a step that no longer
        // moves σ ends the iteration. Judging the whole objective instead
        // (σ/σ̄ plus the rate term) ended the 20-airframe flight plan later, after 45 subproblems
        // against 34 (both at tol_obj 1e-7), because the rate term keeps moving while σ has
        // settled. Positions of airframes that do not set t_f may still move (the minimiser is not
        // unique for them); that is not a lack of convergence.
        // A step at which no linearised separation row binds solves the true problem locally
        // (‖Δ‖ ≥ n̂ᵀΔ > s_min there): no second subproblem is needed to confirm it.
        let unbound = sep_margin > SEP_ACTIVE_M;
        if unbound || (dsig <= s.tol_obj && (dpos <= s.tol_step_m || iterations >= 2)) {
            status = Status::Converged;
            break;
        }
        if s.provisional {
            status = Status::Converged;
            provisional = true;
            break;
        }
    }
    ScpResult {
        x: to_transcription(tr, &zb, &lay),
        status,
        iterations,
        conflicts,
        qp_s,
        eval_s,
        airframes_solved: lay.na,
        provisional,
        repairs,
    }
}

/// Why the convex constraints admit no trajectory: each airframe's own minimum `t_f` under the same
/// limits (one small cone program each, separation ignored) against the `t_f` range.
fn infeasibility_report(tr: &Transcription) -> Vec<String> {
    let tf_max = tr.limits.tf_max;
    let mut out = Vec::new();
    for i in 0..tr.airframes() {
        let alone = Transcription::new(
            tr.lg.clone(),
            vec![tr.starts[i]],
            vec![tr.goals[i]],
            crate::transcription::Limits {
                tf_max: f64::max(10.0 * tf_max, 1e4),
                ..tr.limits
            },
            tr.sep,
            0.0,
        );
        let lay = Layout { na: 1, k: tr.lg.k };
        let x0 = crate::guess::straight(&alone, tr.limits.speed, 1.0);
        let zb = from_transcription(&alone, &x0, &lay);
        let sp = build(&alone, &lay, &zb, &[], 0.0);
        let col = column_scale(&alone, &lay, zb[lay.isig()].max(1e-6), lay.n());
        match solve_sub(&sp, &col, lay.n()) {
            Ok(o) => {
                let tf = 2.0 * o.z[lay.isig()].max(0.0).sqrt();
                if tf > tf_max {
                    out.push(format!(
                        "airframe {i} alone needs t_f ≥ {tf:.3} s under these limits (ψ held at 0, tilt square \
                         of the convex method), but solver.tf_max_s = {tf_max}"
                    ));
                }
            }
            Err(_) => out.push(format!(
                "airframe {i}: bounds and boundary values admit no trajectory for any t_f"
            )),
        }
    }
    if out.is_empty() {
        out.push(format!(
            "every airframe alone reaches its goal within solver.tf_max_s = {tf_max}; the conflict is among \
             the separation and refinement constraints"
        ));
    }
    out
}

/// Largest violation of the node constraints of the convex program at the transcription variables
/// `x` (collocation, end point, initial attitude on `F̂`, bounds and cones in physical units, node
/// separation against `sep_hard`, refinement points).
pub fn max_node_violation(tr: &Transcription, x: &[f64], sep_hard: f64) -> f64 {
    let lay = Layout {
        na: tr.airframes(),
        k: tr.lg.k,
    };
    let z = from_transcription(tr, x, &lay);
    let sp = build(tr, &lay, &z, &[], 0.0);
    // Residual r = b − A z per row; zero cone: |r|, non-negative: max(0, −r), cones: distance
    // below the cone's axis in the cone's own units.
    let mut r = sp.b.clone();
    let a = &sp.a;
    for col in 0..a.n {
        for idx in a.colptr[col]..a.colptr[col + 1] {
            r[a.rowval[idx]] -= a.nzval[idx] * z.get(col).copied().unwrap_or(0.0);
        }
    }
    let sig = z[lay.isig()].max(1e-12);
    let mut v = 0.0_f64;
    let mut row = 0;
    for cone in &sp.cones {
        match cone {
            SupportedConeT::ZeroConeT(m) => {
                v = r[row..row + m].iter().fold(v, |a, x| a.max(x.abs()));
                row += m;
            }
            SupportedConeT::NonnegativeConeT(m) => {
                v = r[row..row + m].iter().fold(v, |a, x| a.max(-x));
                row += m;
            }
            SupportedConeT::SecondOrderConeT(m) => {
                let t = r[row];
                let nx = r[row + 1..row + m].iter().map(|x| x * x).sum::<f64>().sqrt();
                // Speed cones are in m (W), thrust cones in m (F̂ = σ F): divide by s or σ for m/s, m/s².
                let scale = if *m == 3 { sig.sqrt() } else { sig };
                v = v.max((nx - t) / scale);
                row += m;
            }
            _ => {}
        }
    }
    for i in 0..lay.na {
        for j in i + 1..lay.na {
            for k in 0..lay.k {
                v = v.max(sep_hard - distance(tr, &z, &lay, i, j, &Where::Node(k)).1);
            }
        }
    }
    for pc in &tr.extra {
        if let PointConstraint::Separation { i, j, basis, .. } = pc {
            v = v.max(sep_hard - distance(tr, &z, &lay, *i, *j, &Where::Basis(basis)).1);
        }
    }
    v.max(0.0)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::lg::LegendreGauss;
    use crate::sqp::Nlp;
    use crate::transcription::Limits;

    /// The limits of the unit tests' small problems: the paper's, in a 300 m box.
    pub(crate) fn limits() -> Limits {
        Limits {
            xy: 300.0,
            alt_max: 300.0,
            speed: 10.0,
            tilt: 25f64.to_radians(),
            yaw: 25f64.to_radians(),
            thrust_min: -2.0 * G,
            thrust_max: 0.0,
            tf_min: 1e-2,
            tf_max: 1000.0,
        }
    }

    fn crossing() -> Transcription {
        let lim = limits();
        Transcription::new(
            // Odd K: a node at τ = 0, where the straight-line guesses of all three meet.
            LegendreGauss::new(11).unwrap(),
            vec![[-40.0, 0.0, -10.0], [40.0, 0.0, -10.0], [0.0, -40.0, -10.0]],
            vec![[40.0, 0.0, -10.0], [-40.0, 0.0, -10.0], [0.0, 40.0, -10.0]],
            lim,
            5.0,
            0.0,
        )
    }

    /// The cone program's solution, mapped back to `(Θ, T̂)`, satisfies the Euler-angle NLP's own
    /// collocation and end-point equations (eq. 15-17), evaluated by the independent code of
    /// [`Transcription`]: the reformulation is exact at the nodes.
    #[test]
    fn solution_satisfies_the_euler_angle_collocation() {
        let mut tr = crossing();
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let res = solve(&tr, &x0, &ScpSettings::default(), None);
        assert_eq!(res.status, Status::Converged);
        tr.select_working_set(&res.x);
        let mut ceq = vec![0.0; tr.m_eq()];
        let mut cin = vec![0.0; tr.m_in()];
        tr.constraints(&res.x, &mut ceq, &mut cin);
        let per = 6 * tr.lg.k + 9;
        for (r, c) in ceq.iter().enumerate() {
            // The last three rows per airframe are E17 on Θ, which this method imposes on F̂.
            if r % per < 6 * tr.lg.k + 6 {
                assert!(c.abs() < 1e-6, "row {r}: {}", tr.describe_eq(r));
            }
        }
        // Node separation and the bounds hold too.
        let (worst, ..) = tr.worst_node_separation(&res.x);
        assert!(worst <= 1e-6, "separation short by {worst}");
        assert!(max_node_violation(&tr, &res.x, 5.0) < 1e-6);
    }

    /// Every accepted iterate is feasible, so t_f never increases (the convex-concave argument of
    /// the module doc), logged iteration by iteration; without repairs, the one exception.
    #[test]
    fn t_f_never_rises_once_the_iterates_are_feasible() {
        let tr = crossing();
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let mut sig = Vec::new();
        let mut log = |r: &IterationRecord| {
            if r.ls == 0 && r.inf_pr <= 1e-6 {
                sig.push(r.objective)
            }
        };
        let st = ScpSettings {
            repair_max_fraction: 0.0,
            ..ScpSettings::default()
        };
        let res = solve(&tr, &x0, &st, Some(&mut log));
        assert_eq!(res.status, Status::Converged);
        assert!(sig.len() >= 2, "{} feasible iterates", sig.len());
        for w in sig.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-7), "σ rose from {} to {}", w[0], w[1]);
        }
    }

    /// A provisional end stops at the first feasible step, before the step that would confirm σ:
    /// fewer subproblems, a feasible iterate, and a strict run from it ends where the strict run
    /// from the guess ends (t_f within 1e-6 relative).
    #[test]
    fn a_provisional_end_stops_at_the_first_feasible_step() {
        let tr = crossing();
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let strict = solve(&tr, &x0, &ScpSettings::default(), None);
        assert_eq!(strict.status, Status::Converged);
        assert!(
            !strict.provisional && strict.iterations >= 2,
            "{} subproblems",
            strict.iterations
        );
        let quick = ScpSettings {
            provisional: true,
            ..ScpSettings::default()
        };
        let prov = solve(&tr, &x0, &quick, None);
        assert_eq!(prov.status, Status::Converged);
        assert!(prov.provisional);
        assert!(
            prov.iterations < strict.iterations,
            "{} against {}",
            prov.iterations,
            strict.iterations
        );
        let v = max_node_violation(&tr, &prov.x, tr.sep);
        assert!(v < 1e-6, "provisional iterate: node violation {v}");
        let confirmed = solve(&tr, &prov.x, &ScpSettings::default(), None);
        assert_eq!(confirmed.status, Status::Converged);
        assert!(!confirmed.provisional);
        let (tc, ts) = (tr.tf(&confirmed.x), tr.tf(&strict.x));
        assert!((tc - ts).abs() < 1e-6 * ts, "confirmed t_f {tc} against {ts}");
    }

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
        let col = column_scale(&tr, &lay, zb[lay.isig()], lay.n() + seps.len());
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

    #[test]
    fn thrust_vector_round_trip() {
        let tr = crossing();
        let lay = Layout { na: 3, k: 11 };
        let mut x = crate::guess::straight(&tr, 10.0, 8.0);
        x[tr.ix(1, 3, 6)] = 0.2;
        x[tr.ix(1, 3, 7)] = -0.3;
        let z = from_transcription(&tr, &x, &lay);
        let back = to_transcription(&tr, &z, &lay);
        for j in 0..x.len() {
            assert!((x[j] - back[j]).abs() < 1e-12, "variable {j}: {} vs {}", x[j], back[j]);
        }
    }
}
