//! The subproblem of one airframe, or of a few that separation rows couple, with its positions
//! and velocities eliminated, solved by the interior-point method of [`crate::ipm`] (clarabel
//! solves the same subproblem as assembled by [`super::assembly`]; this is the same program in
//! other variables).
//!
//! # Variables
//! With `A = D_{1:K}⁻¹` (the inverse of eq. 17's differentiation matrix without its start column,
//! the integration matrix: `D [X_0; X] = Ẋ` and `D 1 = 0` give `X = X_0 + A Ẋ`), eq. 17 reads
//! `W = A (F̂ + σ g e3)` and `P = P_0 + A W` per axis, exactly. So the program's variables are
//! `f = F̂ / (g σ̄)` per airframe, node and axis, `s = σ / σ̄` (σ̄ the iterate's σ), and the slacks
//! of the separation rows; `P` and `W` are linear in them. What is left of the equalities, per
//! airframe: the end point by quadrature (eq. 15-16, six rows), the position collocated at the
//! start (E22, three), the initial attitude (E17, two) and, for a flight plan, the level end (three).
//!
//! # Structure
//! Every cone of the subproblem acts on a local quantity `q = B x` of a few components, each the
//! product of one K-vector `v` with one airframe's axis block of `f`, or a single variable (`s`,
//! a slack): the thrust vector at a node or at a point between the nodes (`v` the control basis
//! there, on three axes), a position or a velocity component (`v` a row of `A` or `A²` times the
//! state basis, on one axis), the positions of two airframes for a separation row (on six). The
//! normal matrix of [`crate::ipm::kkt`] is then `P + Σ_g Bᵀ M_g B` with `M_g = Σ_cones Cᵀ W⁻² C`
//! of each group's cones `u = c + C q`: a `v vᵀ` block per pair of components, 9 of them for a
//! point between the nodes whatever its number of rows. The blocks that fall on the same pair of
//! axis blocks are summed as one matrix product `(diag(w) V)ᵀ V` of the groups' stacked `v`
//! (`Gram`), `w` the entries of the `M_g`.

use super::assembly::PROXIMAL;
use super::layout::{column_scale, Layout, Where};
use super::separation::{Partner, SepRow};
use crate::attitude::AttitudeSet;
use crate::ipm::arrow::{ArrowMatrix, ArrowShape};
use crate::ipm::dense::nonzero_runs;
use crate::ipm::program::{Dense, NormalTarget};
use crate::ipm::{row_of_g, Cone, ConeBlocks, ConeProgram};
use crate::model::G;
use crate::transcription::{norm, PointConstraint, Transcription};
use nalgebra::{DMatrix, DMatrixView, DMatrixViewMut};

/// Most components a local quantity has (a separation row between two airframes and its slack).
const QMAX: usize = 7;

/// One component of a local quantity.
#[derive(Debug, Clone, Copy)]
enum Comp {
    /// `v · x[base..base + K]` (one airframe's axis block of `f`).
    Block(usize),
    /// `x[j]`.
    Var(usize),
}

/// A cone on a group's local quantity: `u = c + C q ∈ cone`, `C` row-major `d × dim(q)`.
#[derive(Debug, Clone)]
struct LocalCone {
    cone: Cone,
    c: Vec<f64>,
    cm: Vec<f64>,
}

/// A K-vector kept as the span between its first and last nonzero entry: contiguous, so the
/// products with it over an axis block vectorise (most are dense; a node's own is one entry).
#[derive(Debug, Clone, Default)]
struct Span {
    lo: usize,
    vals: Vec<f64>,
}

impl Span {
    fn new(v: Vec<f64>) -> Self {
        match v.iter().position(|x| *x != 0.0) {
            None => Self::default(),
            Some(lo) => {
                let hi = v.iter().rposition(|x| *x != 0.0).expect("a nonzero entry") + 1;
                Self {
                    lo,
                    vals: v[lo..hi].to_vec(),
                }
            }
        }
    }

    /// `v · x[base..base + K]`.
    #[inline]
    fn dot(&self, x: &[f64], base: usize) -> f64 {
        let at = base + self.lo;
        self.vals
            .iter()
            .zip(&x[at..at + self.vals.len()])
            .map(|(a, b)| a * b)
            .sum()
    }

    /// `x[base..base + K] += t v`.
    #[inline]
    fn axpy(&self, t: f64, x: &mut [f64], base: usize) {
        let at = base + self.lo;
        for (o, a) in x[at..at + self.vals.len()].iter_mut().zip(&self.vals) {
            *o += t * a;
        }
    }
}

/// Each row's product with `x` over its nonzero runs `(row, from, to)` (by rows, as
/// [`nonzero_runs`] gives them with a gap of 1), row by row from the first: in the dense row's order and from the
/// empty sum's −0, so the sums are the dense row's.
fn run_dots<'a>(
    runs: &'a [(usize, usize, usize)],
    row: impl Fn(usize) -> &'a [f64] + 'a,
    x: &'a [f64],
) -> impl Iterator<Item = f64> + 'a {
    let mut runs = runs.iter().peekable();
    (0..).map(move |i| {
        let mut t = -0.0;
        while let Some(&(_, from, to)) = runs.next_if(|r| r.0 == i) {
            t = row(i)[from..to].iter().zip(&x[from..to]).fold(t, |t, (a, b)| t + a * b);
        }
        t
    })
}

/// Cones on one local quantity `q` (its components `comps`, with the group's one K-vector `v`).
#[derive(Debug, Clone)]
struct Group {
    v: Span,
    comps: Vec<Comp>,
    cones: Vec<LocalCone>,
}

/// The equalities [`Condensed::new`] writes per airframe: the end point (six), the position
/// collocated at the start (three), the initial attitude (two) and a level end (three).
fn equalities_per_airframe(tr: &Transcription) -> usize {
    if tr.level_at_end {
        14
    } else {
        11
    }
}

/// The order of the Schur complement that [`crate::ipm::kkt`] factors densely for the subproblem
/// of `na` airframes of `tr` with the separation rows `seps`, without building it: its equalities
/// and its separation rows between two airframes (`m_eq() + low_rank_rows().len()` of the
/// [`Condensed`] program).
pub(super) fn schur_order(tr: &Transcription, na: usize, seps: &[SepRow<'_>]) -> usize {
    na * equalities_per_airframe(tr) + seps.iter().filter(|r| matches!(r.j, Partner::Airframe(_))).count()
}

/// The subproblem in the condensed variables (module doc).
pub(super) struct Condensed {
    k: usize,
    na: usize,
    n: usize,
    /// Scale of `F̂` (`g σ̄`) and of `σ` (`σ̄`).
    cf: f64,
    cs: f64,
    /// The integration matrix `A` and `A²`, row-major `K × K`, and `A 1`, `A² 1`.
    a1: Vec<f64>,
    a2: Vec<f64>,
    a1_one: Vec<f64>,
    a2_one: Vec<f64>,
    starts: Vec<[f64; 3]>,
    groups: Vec<Group>,
    cones: Vec<Cone>,
    h: Vec<f64>,
    /// Equalities, dense rows over `x`.
    a_eq: Vec<Vec<f64>>,
    b_eq: Vec<f64>,
    p: Vec<f64>,
    /// `P` as a block arrow instead, where the Newton system takes one (`arrow`; `p` is then empty).
    p_arrow: ArrowMatrix,
    /// `P`'s nonzero runs `(row, from, to)`, by rows: an axis block's rows hold their block and
    /// σ's column, so that a product over the runs skips the other blocks.
    p_runs: Vec<(usize, usize, usize)>,
    /// The equality rows' nonzero runs, as `p_runs`.
    a_runs: Vec<(usize, usize, usize)>,
    q: Vec<f64>,
    /// Offset of each group's cones in the cone rows.
    row0: Vec<usize>,
    /// The groups' `v vᵀ` terms of the normal matrix, gathered by the pair of axis blocks they
    /// fall on.
    grams: Vec<Gram>,
    /// The largest `V C` of one cone (`dim × dim(q)`) and the largest Gram product's `Vᵀ`: the
    /// normal matrix's scratch beside the groups' `M` and a `K × K` block.
    ct_len: usize,
    vtw_len: usize,
    /// The separation rows between two airframes (each its group's first row), and per group
    /// whether it is one: the Newton system takes those rows as a low-rank update
    /// ([`ConeProgram::low_rank_rows`]), so that the normal matrix keeps the airframes' blocks
    /// apart.
    low_rank: Vec<usize>,
    coupling: Vec<bool>,
    /// Whether the Newton system takes the normal matrix as a block arrow ([`crate::ipm::arrow`]):
    /// a program of [`ARROW_FROM`] airframes or more.
    arrow: bool,
}

/// Airframes from which a coupled program's Newton system is a block arrow: below, the dense
/// system of [`crate::ipm::kkt`] (its storage grows as the square of the variables, the arrow's
/// as the airframes).
pub(super) const ARROW_FROM: usize = 4;

/// The terms `Σ_g w_g v_g v_gᵀ` of the normal matrix on one pair of axis blocks `(ba, bb)`,
/// `ba ≤ bb`, as one product `(diag(w) V)ᵀ V` of the stacked `v_g` (rows of `V`): a matrix
/// product vectorises where one rank-one update per group and pair of components does not.
/// The sum is symmetric, so it also gives the block `(bb, ba)`.
#[derive(Debug, Clone)]
struct Gram {
    ba: usize,
    bb: usize,
    /// `Vᵀ`, one column per group (the group's `v` over the whole axis block).
    vt: DMatrix<f64>,
    /// `(group, a, b)`: row `r`'s weight sums `M_g[a, b]` over `terms[term_at[r]..term_at[r + 1]]`.
    terms: Vec<(usize, usize, usize)>,
    term_at: Vec<usize>,
}

impl Condensed {
    /// Index of `f` of airframe `i`, axis `c`, node `k`.
    #[inline]
    fn ix(&self, i: usize, c: usize, k: usize) -> usize {
        (3 * i + c) * self.k + k
    }

    /// Whether the program of `na` airframes has a block-arrow normal matrix that the Newton
    /// system takes as one: from [`ARROW_FROM`] airframes (a keep-out's slack is a variable
    /// attached to its airframe's block, [`ArrowMatrix::att`]).
    pub(super) fn has_arrow(na: usize) -> bool {
        na >= ARROW_FROM
    }

    /// Index of `s`.
    #[inline]
    fn is(&self) -> usize {
        3 * self.k * self.na
    }

    /// The linear map of a position component at the support point weights `b` (over the K+1
    /// support points, index 0 the start): `P_c = b0 P0_c + Σ_m b_m P_m`, as `(v, s coefficient)`
    /// on the axis block of `f` (the same for every airframe) and the constant `(Σ b) P0_c`.
    fn position_map(&self, i: usize, b: &[f64], c: usize) -> (Vec<f64>, f64, f64) {
        let k = self.k;
        let mut v = vec![0.0; k];
        let mut sc = 0.0;
        // (A node's basis has one nonzero weight: the zero ones add nothing, to the bit.)
        for m in (1..=k).filter(|&m| b[m] != 0.0) {
            for j in 0..k {
                v[j] += b[m] * self.cf * self.a2[(m - 1) * k + j];
            }
            if c == 2 {
                sc += b[m] * self.cs * G * self.a2_one[m - 1];
            }
        }
        (v, sc, self.position_offset(i, b, c))
    }

    /// The constant of [`Self::position_map`]: `(Σ b) P0_c`.
    fn position_offset(&self, i: usize, b: &[f64], c: usize) -> f64 {
        b.iter().sum::<f64>() * self.starts[i][c]
    }

    /// The same for a velocity component: `W_c = Σ_m b_m W_m` (`W_0 = 0`).
    fn velocity_map(&self, b: &[f64], c: usize) -> (Vec<f64>, f64) {
        let k = self.k;
        let mut v = vec![0.0; k];
        let mut sc = 0.0;
        for m in (1..=k).filter(|&m| b[m] != 0.0) {
            for j in 0..k {
                v[j] += b[m] * self.cf * self.a1[(m - 1) * k + j];
            }
            if c == 2 {
                sc += b[m] * self.cs * G * self.a1_one[m - 1];
            }
        }
        (v, sc)
    }

    /// The subproblem of the airframes of `tr` at the iterate `zb` with the separation rows
    /// `seps`, as [`super::assembly::build`] assembles it.
    pub(super) fn new(tr: &Transcription, lay: &Layout, zb: &[f64], seps: &[SepRow<'_>], penalty: f64) -> Self {
        let lim = &tr.limits;
        let (k, na) = (lay.k, lay.na);
        let isig = lay.isig();
        let sig_ref = zb[isig].max(1e-6);
        let (cf, cs) = (G * sig_ref, sig_ref);
        let ns = seps.len();
        let n = 3 * k * na + 1 + ns;
        // A = D_{1:K}⁻¹.
        let d1 = DMatrix::from_fn(k, k, |r, c| tr.lg.d[r][c + 1]);
        let a = d1
            .try_inverse()
            .expect("the LG differentiation matrix without its start column is invertible");
        let a2m = &a * &a;
        let row_major = |m: &DMatrix<f64>| (0..k * k).map(|e| m[(e / k, e % k)]).collect::<Vec<f64>>();
        let (a1, a2) = (row_major(&a), row_major(&a2m));
        let a1_one: Vec<f64> = (0..k).map(|r| a.row(r).sum()).collect();
        let a2_one: Vec<f64> = (0..k).map(|r| a2m.row(r).sum()).collect();
        let mut me = Self {
            k,
            na,
            n,
            cf,
            cs,
            a1,
            a2,
            a1_one,
            a2_one,
            starts: tr.starts.clone(),
            groups: Vec::new(),
            cones: Vec::new(),
            h: Vec::new(),
            a_eq: Vec::new(),
            b_eq: Vec::new(),
            p: Vec::new(),
            p_arrow: ArrowMatrix::default(),
            p_runs: Vec::new(),
            a_runs: Vec::new(),
            q: vec![0.0; n],
            row0: Vec::new(),
            grams: Vec::new(),
            ct_len: 0,
            vtw_len: 0,
            low_rank: Vec::new(),
            coupling: Vec::new(),
            arrow: Self::has_arrow(lay.na),
        };
        if me.arrow {
            me.p_arrow.reset(
                ArrowShape {
                    blocks: na,
                    size: 3 * k,
                },
                n,
            );
        } else {
            me.p = vec![0.0; n * n];
        }
        let is = me.is();
        let node_basis = |kk: usize| {
            let mut b = vec![0.0; k + 1];
            b[kk + 1] = 1.0;
            b
        };
        let att = AttitudeSet::new(lim.tilt, lim.yaw);
        let s_ref = sig_ref.sqrt();
        // Per airframe and node seven groups, a point at most one, σ's bounds and the separation
        // rows.
        me.groups.reserve(na * (7 * k + tr.extra.len()) + 1 + ns);
        me.a_eq.reserve(na * equalities_per_airframe(tr));
        me.b_eq.reserve(na * equalities_per_airframe(tr));
        let w = &tr.lg.w;
        let wsum: f64 = w.iter().sum();
        for i in 0..na {
            let base = |c: usize| (3 * i + c) * k;
            // Equalities: end point (eq. 15-16), E17, level end.
            for c in 0..3 {
                let mut row = vec![0.0; n];
                let mut sc = 0.0;
                for kk in 0..k {
                    let (v, s) = me.velocity_map(&node_basis(kk), c);
                    for j in 0..k {
                        row[base(c) + j] += w[kk] * v[j];
                    }
                    sc += w[kk] * s;
                }
                row[is] = sc;
                me.a_eq.push(row);
                me.b_eq.push(tr.goals[i][c] - tr.starts[i][c]);
            }
            for c in 0..3 {
                let mut row = vec![0.0; n];
                for kk in 0..k {
                    row[base(c) + kk] = w[kk] * cf;
                }
                if c == 2 {
                    row[is] = G * wsum * cs;
                }
                me.a_eq.push(row);
                me.b_eq.push(0.0);
            }
            // The position collocated at the start (E22): `Σ_k L_k(−1) W_k = W_0 = 0`, as assembled.
            for c in 0..3 {
                let mut row = vec![0.0; n];
                for kk in 0..k {
                    let (v, s) = me.velocity_map(&node_basis(kk), c);
                    for j in 0..k {
                        row[base(c) + j] += tr.theta0_basis()[kk] * v[j];
                    }
                    row[is] += tr.theta0_basis()[kk] * s;
                }
                me.a_eq.push(row);
                me.b_eq.push(0.0);
            }
            for c in 0..2 {
                let mut row = vec![0.0; n];
                for kk in 0..k {
                    row[base(c) + kk] = tr.theta0_basis()[kk] * cf;
                }
                me.a_eq.push(row);
                me.b_eq.push(0.0);
            }
            if tr.level_at_end {
                let end = tr.lg.control_basis(1.0);
                for c in 0..3 {
                    let mut row = vec![0.0; n];
                    for kk in 0..k {
                        row[base(c) + kk] = end[kk] * cf;
                    }
                    if c == 2 {
                        row[is] = G * cs;
                    }
                    me.a_eq.push(row);
                    me.b_eq.push(0.0);
                }
            }
            // The speed cone of a velocity (v·f_c + sc s): (c'/√2 + a σ, W, a σ − c'/√2), as
            // assembled.
            let speed = |v: Vec<f64>, sc: f64, c: usize, vmax: f64| {
                let cc = vmax * s_ref / 2f64.sqrt();
                let a = vmax * vmax / (2.0 * cc * 2f64.sqrt());
                let r = 2f64.sqrt();
                Group {
                    v: Span::new(v),
                    comps: vec![Comp::Block(base(c)), Comp::Var(is)],
                    cones: vec![LocalCone {
                        cone: Cone::SecondOrder(3),
                        c: vec![cc / r, 0.0, -cc / r],
                        // q = (v·f, s): W = q0 + sc q1 (σ = cs q1).
                        cm: vec![0.0, a * cs, 1.0, sc, 0.0, a * cs],
                    }],
                }
            };
            // The thrust and attitude cones of a thrust vector with weights `b` over the nodes,
            // on q = (b·f_x, b·f_y, b·f_z, s).
            let thrust_attitude =
                |b: &[f64], t_max: Option<f64>, facets: &[[f64; 3]], disc: Option<f64>, margin: f64| {
                    let mut cones = Vec::new();
                    if let Some(t_max) = t_max {
                        // (t_max σ, F̂): σ = cs q3, F̂ = cf q0..2.
                        cones.push(LocalCone {
                            cone: Cone::SecondOrder(4),
                            c: vec![0.0; 4],
                            cm: vec![
                                0.0,
                                0.0,
                                0.0,
                                t_max * cs, //
                                cf,
                                0.0,
                                0.0,
                                0.0, //
                                0.0,
                                cf,
                                0.0,
                                0.0, //
                                0.0,
                                0.0,
                                cf,
                                0.0,
                            ],
                        });
                    }
                    if !facets.is_empty() {
                        let mut cm = Vec::with_capacity(4 * facets.len());
                        for a in facets {
                            // −a·F̂ ≥ 0, the offset less the margin.
                            cm.extend_from_slice(&[-a[0] * cf, -a[1] * cf, -(a[2] - margin) * cf, 0.0]);
                        }
                        cones.push(LocalCone {
                            cone: Cone::NonNegative(facets.len()),
                            c: vec![0.0; facets.len()],
                            cm,
                        });
                    }
                    if let Some(rho) = disc {
                        cones.push(LocalCone {
                            cone: Cone::SecondOrder(3),
                            c: vec![0.0; 3],
                            cm: vec![
                                0.0,
                                0.0,
                                -(rho - margin) * cf,
                                0.0, //
                                cf,
                                0.0,
                                0.0,
                                0.0, //
                                0.0,
                                cf,
                                0.0,
                                0.0,
                            ],
                        });
                    }
                    Group {
                        v: Span::new(b.to_vec()),
                        comps: vec![
                            Comp::Block(base(0)),
                            Comp::Block(base(1)),
                            Comp::Block(base(2)),
                            Comp::Var(is),
                        ],
                        cones,
                    }
                };
            // Nodes: positions, speed, thrust and attitude.
            for kk in 0..k {
                let b = node_basis(kk);
                for c in 0..3 {
                    let (v, sc, c0) = me.position_map(i, &b, c);
                    let (lo, hi) = lim.state(c);
                    // hi − P ≥ 0 and P − lo ≥ 0.
                    me.groups.push(Group {
                        v: Span::new(v),
                        comps: vec![Comp::Block(base(c)), Comp::Var(is)],
                        cones: vec![LocalCone {
                            cone: Cone::NonNegative(2),
                            c: vec![hi - c0, c0 - lo],
                            cm: vec![-1.0, -sc, 1.0, sc],
                        }],
                    });
                }
                for c in 0..3 {
                    let (v, sc) = me.velocity_map(&b, c);
                    me.groups.push(speed(v, sc, c, lim.speed));
                }
                let f = [zb[lay.iz(i, kk, 6)], zb[lay.iz(i, kk, 7)], zb[lay.iz(i, kk, 8)]];
                let (rows, disc) = att.rows(att.select(f));
                let mut cb = vec![0.0; k];
                cb[kk] = 1.0;
                let mut g = thrust_attitude(&cb, Some(lim.thrust_min.abs()), &rows, disc, 0.0);
                if lim.thrust_max < 0.0 {
                    // ‖F̂‖ ≥ |T_max| σ linearised: n̂·F̂ − |T_max| σ ≥ 0 (an inner half-space).
                    let nb = norm(f).max(1e-9);
                    g.cones.push(LocalCone {
                        cone: Cone::NonNegative(1),
                        c: vec![0.0],
                        cm: vec![
                            f[0] / nb * cf,
                            f[1] / nb * cf,
                            f[2] / nb * cf,
                            -lim.thrust_max.abs() * cs,
                        ],
                    });
                }
                me.groups.push(g);
            }
            // Refinement points of this airframe. The thrust and attitude points at one τ share one
            // local quantity (`by_tau`: τ's bits to its group), so their normal-matrix blocks are
            // formed once.
            let mut by_tau: Vec<(u64, usize)> = Vec::new();
            let at_tau = |groups: &mut Vec<Group>, by_tau: &mut Vec<(u64, usize)>, tau: f64, g: Group| match by_tau
                .iter()
                .find(|e| e.0 == tau.to_bits())
            {
                Some(&(_, gi)) => groups[gi].cones.extend(g.cones),
                None => {
                    by_tau.push((tau.to_bits(), groups.len()));
                    groups.push(g);
                }
            };
            for pc in &tr.extra {
                match pc {
                    PointConstraint::State {
                        i: a,
                        comp,
                        basis,
                        upper,
                        limit,
                        ..
                    } if *a == i && *comp < 3 => {
                        let (v, sc, c0) = me.position_map(i, basis, *comp);
                        let sgn = if *upper { 1.0 } else { -1.0 };
                        me.groups.push(Group {
                            v: Span::new(v),
                            comps: vec![Comp::Block(base(*comp)), Comp::Var(is)],
                            cones: vec![LocalCone {
                                cone: Cone::NonNegative(1),
                                c: vec![sgn * (limit - c0)],
                                cm: vec![-sgn, -sgn * sc],
                            }],
                        });
                    }
                    PointConstraint::State {
                        i: a,
                        comp,
                        basis,
                        limit,
                        ..
                    } if *a == i => {
                        let (v, sc) = me.velocity_map(basis, comp - 3);
                        me.groups.push(speed(v, sc, comp - 3, limit.abs()));
                    }
                    PointConstraint::Control {
                        i: a,
                        tau,
                        basis,
                        limit,
                        ..
                    } if *a == i => {
                        let g = thrust_attitude(basis, Some(limit.abs()), &[], None, 0.0);
                        at_tau(&mut me.groups, &mut by_tau, *tau, g);
                    }
                    PointConstraint::Attitude {
                        i: a,
                        tau,
                        basis,
                        yaw,
                        margin,
                        ..
                    } if *a == i => {
                        let fb: Vec<f64> = (0..3)
                            .map(|c| (0..k).map(|kk| basis[kk] * zb[lay.iz(i, kk, 6 + c)]).sum())
                            .collect();
                        let (rows, disc) = match yaw {
                            Some(psi) => (att.square_at(*psi), None),
                            None => att.rows(att.select([fb[0], fb[1], fb[2]])),
                        };
                        let g = thrust_attitude(basis, None, &rows, disc, *margin);
                        at_tau(&mut me.groups, &mut by_tau, *tau, g);
                    }
                    _ => {}
                }
            }
        }
        // σ's bounds.
        me.groups.push(Group {
            v: Span::default(),
            comps: vec![Comp::Var(is)],
            cones: vec![LocalCone {
                cone: Cone::NonNegative(2),
                c: vec![-(0.5 * lim.tf_min).powi(2), (0.5 * lim.tf_max).powi(2)],
                cm: vec![cs, -cs],
            }],
        });
        // Separation rows: n̂·(P_i(at) − P_j(at)) − s_min + e ≥ 0 (P_j a fixed point for a
        // keep-out) and e ≥ 0.
        let mut coupling_groups = Vec::new();
        for (r, sr) in seps.iter().enumerate() {
            let b = match &sr.at {
                Where::Node(kk) => node_basis(*kk),
                Where::Basis(bs) => bs.to_vec(),
            };
            let e = 3 * k * na + 1 + r;
            let i = sr.i;
            let (v, sc, _) = me.position_map(i, &b, 2);
            let c0 = |a: usize| [0, 1, 2].map(|c| me.position_offset(a, &b, c));
            let ci = c0(i);
            let (partner, rhs) = match sr.j {
                Partner::Fixed(p) => (None, (0..3).map(|c| sr.n[c] * (ci[c] - p[c])).sum::<f64>() - tr.sep),
                Partner::Airframe(j) => {
                    let cj = c0(j);
                    (Some(j), (0..3).map(|c| sr.n[c] * (ci[c] - cj[c])).sum::<f64>() - tr.sep)
                }
            };
            let mut comps: Vec<Comp> = (0..3).map(|c| Comp::Block((3 * i + c) * k)).collect();
            let mut cm: Vec<f64> = sr.n.to_vec();
            match partner {
                // σ enters P_i's z component: n̂_z sc s.
                None => {
                    comps.push(Comp::Var(is));
                    cm.push(sr.n[2] * sc);
                }
                // Both airframes' σ terms cancel.
                Some(j) => {
                    comps.extend((0..3).map(|c| Comp::Block((3 * j + c) * k)));
                    cm.extend(sr.n.iter().map(|x| -x));
                }
            }
            comps.push(Comp::Var(e));
            cm.push(1.0);
            if partner.is_some() {
                coupling_groups.push(me.groups.len());
            }
            let qd = comps.len();
            let mut second = vec![0.0; qd];
            second[qd - 1] = 1.0;
            cm.extend(second);
            me.groups.push(Group {
                v: Span::new(v),
                comps,
                cones: vec![LocalCone {
                    cone: Cone::NonNegative(2),
                    c: vec![rhs, 0.0],
                    cm,
                }],
            });
            me.q[e] = penalty;
        }
        // Objective: σ / σ_ref, the proximal term on every variable of the sparse layout (P, W, F̂,
        // σ) and the control-rate term.
        me.q[is] += cs / sig_ref;
        let col = column_scale(tr, lay, sig_ref, lay.n());
        let delta = PROXIMAL;
        // A quadratic term ½ h (α·x + β − z̄)² adds h α αᵀ to P and h (β − z̄) α to q.
        let add_sq = |me: &mut Self, alpha: &[(usize, f64)], beta: f64, target: f64, h: f64| {
            for &(i, ai) in alpha {
                for &(j, aj) in alpha {
                    if me.arrow {
                        me.p_arrow.add(i, j, h * ai * aj);
                    } else {
                        me.p[i * n + j] += h * ai * aj;
                    }
                }
                me.q[i] += h * (beta - target) * ai;
            }
        };
        // One buffer for every term's coefficients (`K` entries and σ's).
        let mut alpha: Vec<(usize, f64)> = Vec::with_capacity(k + 1);
        for i in 0..na {
            for kk in 0..k {
                let b = node_basis(kk);
                for c in 0..3 {
                    let (v, sc, c0) = me.position_map(i, &b, c);
                    alpha.clear();
                    alpha.extend(v.iter().enumerate().map(|(j, x)| (me.ix(i, c, j), *x)));
                    alpha.push((is, sc));
                    let h = 2.0 * delta / col[lay.iz(i, kk, c)].powi(2);
                    add_sq(&mut me, &alpha, c0, zb[lay.iz(i, kk, c)], h);
                    let (v, sc) = me.velocity_map(&b, c);
                    alpha.clear();
                    alpha.extend(v.iter().enumerate().map(|(j, x)| (me.ix(i, c, j), *x)));
                    alpha.push((is, sc));
                    let h = 2.0 * delta / col[lay.iz(i, kk, 3 + c)].powi(2);
                    add_sq(&mut me, &alpha, 0.0, zb[lay.iz(i, kk, 3 + c)], h);
                    let h = 2.0 * delta / col[lay.iz(i, kk, 6 + c)].powi(2);
                    let ixc = me.ix(i, c, kk);
                    add_sq(&mut me, &[(ixc, cf)], 0.0, zb[lay.iz(i, kk, 6 + c)], h);
                }
            }
            if tr.rate_weight > 0.0 {
                let wgt = 2.0 * tr.rate_weight / (sig_ref * G).powi(2);
                for kk in 0..k - 1 {
                    for c in 0..3 {
                        let (i0, i1) = (me.ix(i, c, kk), me.ix(i, c, kk + 1));
                        add_sq(&mut me, &[(i1, cf), (i0, -cf)], 0.0, 0.0, wgt);
                    }
                }
            }
        }
        let h = 2.0 * delta / col[isig].powi(2);
        add_sq(&mut me, &[(is, cs)], 0.0, zb[isig], h);
        // Every row (a second-order cone as a whole) and every equality divided by its largest
        // coefficient: the method is not scale-invariant, and the rows in metres and in g σ̄ differ
        // by orders of magnitude.
        for g in &mut me.groups {
            let qd = g.comps.len();
            for lc in &mut g.cones {
                let d = lc.cone.dim();
                let largest = |rows: std::ops::Range<usize>, cm: &[f64]| {
                    rows.flat_map(|r| cm[r * qd..(r + 1) * qd].iter().map(|x| x.abs()))
                        .fold(0.0_f64, f64::max)
                };
                match lc.cone {
                    Cone::SecondOrder(_) => {
                        let f = largest(0..d, &lc.cm);
                        if f > 0.0 {
                            lc.cm.iter_mut().for_each(|x| *x /= f);
                            lc.c.iter_mut().for_each(|x| *x /= f);
                        }
                    }
                    Cone::NonNegative(_) => {
                        for r in 0..d {
                            let f = largest(r..r + 1, &lc.cm);
                            if f > 0.0 {
                                lc.cm[r * qd..(r + 1) * qd].iter_mut().for_each(|x| *x /= f);
                                lc.c[r] /= f;
                            }
                        }
                    }
                }
            }
        }
        for (row, b) in me.a_eq.iter_mut().zip(&mut me.b_eq) {
            let f = row.iter().fold(0.0_f64, |a, x| a.max(x.abs()));
            if f > 0.0 {
                row.iter_mut().for_each(|x| *x /= f);
                *b /= f;
            }
        }
        // The cone rows' order and right-hand side.
        let mut at = 0;
        for g in &me.groups {
            me.row0.push(at);
            for lc in &g.cones {
                me.cones.push(lc.cone);
                me.h.extend_from_slice(&lc.c);
                at += lc.cone.dim();
            }
        }
        debug_assert_eq!(me.a_eq.len(), na * equalities_per_airframe(tr));
        me.coupling = vec![false; me.groups.len()];
        for g in coupling_groups {
            me.coupling[g] = true;
            me.low_rank.push(me.row0[g]);
        }
        me.grams = grams(&me.groups, &me.coupling, k);
        for (i, row) in me.p.chunks_exact(n.max(1)).enumerate() {
            me.p_runs.extend(nonzero_runs(row, 1).map(|(from, to)| (i, from, to)));
        }
        for (i, row) in me.a_eq.iter().enumerate() {
            me.a_runs.extend(nonzero_runs(row, 1).map(|(from, to)| (i, from, to)));
        }
        me.ct_len = me
            .groups
            .iter()
            .flat_map(|g| g.cones.iter().map(|lc| lc.cone.dim() * g.comps.len()))
            .max()
            .unwrap_or(0);
        me.vtw_len = me.grams.iter().map(|gr| gr.vt.len()).max().unwrap_or(0);
        me
    }

    /// `q = B x` of a group of `qd` components (inlined, so that a constant `qd` unrolls it).
    #[inline(always)]
    fn local(&self, g: &Group, qd: usize, x: &[f64], q: &mut [f64; QMAX]) {
        for (j, c) in g.comps[..qd].iter().enumerate() {
            q[j] = match *c {
                Comp::Block(b) => g.v.dot(x, b),
                Comp::Var(e) => x[e],
            };
        }
    }

    /// `x += Bᵀ t` of a group of `qd` components (as [`Condensed::local`]).
    #[inline(always)]
    fn local_t(&self, g: &Group, qd: usize, t: &[f64; QMAX], x: &mut [f64]) {
        for (j, c) in g.comps[..qd].iter().enumerate() {
            match *c {
                Comp::Block(b) => g.v.axpy(t[j], x, b),
                Comp::Var(e) => x[e] += t[j],
            }
        }
    }

    /// `G x` on a group's rows (from `r0`), `qd` its components: `G = −C B`. Inlined so that a
    /// constant `qd` unrolls the loops.
    #[inline(always)]
    fn g_group(&self, qd: usize, g: &Group, r0: usize, x: &[f64], out: &mut [f64]) {
        let mut q = [0.0; QMAX];
        self.local(g, qd, x, &mut q);
        let q = &q[..qd];
        let mut row = r0;
        for lc in &g.cones {
            for cm in lc.cm.chunks_exact(qd).take(lc.cone.dim()) {
                out[row] = -cm.iter().zip(q).map(|(c, q)| c * q).sum::<f64>();
                row += 1;
            }
        }
    }

    /// `x += Gᵀ z` from a group's rows (from `r0`), as [`Condensed::g_group`].
    #[inline(always)]
    fn gt_group(&self, qd: usize, g: &Group, r0: usize, z: &[f64], out: &mut [f64]) {
        let mut t = [0.0; QMAX];
        let mut row = r0;
        for lc in &g.cones {
            for cm in lc.cm.chunks_exact(qd).take(lc.cone.dim()) {
                for (t, c) in t.iter_mut().zip(cm) {
                    *t -= c * z[row];
                }
                row += 1;
            }
        }
        self.local_t(g, qd, &t, out);
    }

    /// The program's variables at the layout's iterate `zb` (`f = F̂ / (g σ̄)`, `s = 1`, slacks 0):
    /// a start near the solution.
    pub(super) fn start(&self, zb: &[f64], lay: &Layout) -> Vec<f64> {
        let mut x = vec![0.0; self.n];
        for i in 0..self.na {
            for kk in 0..self.k {
                for c in 0..3 {
                    x[self.ix(i, c, kk)] = zb[lay.iz(i, kk, 6 + c)] / self.cf;
                }
            }
        }
        x[self.is()] = zb[lay.isig()] / self.cs;
        x
    }

    /// The sparse layout's variables (P, W, F̂ per airframe and node, σ) and the slacks, from the
    /// solution `x`.
    pub(super) fn to_layout(&self, x: &[f64], lay: &Layout) -> (Vec<f64>, Vec<f64>) {
        let k = self.k;
        let mut z = vec![0.0; lay.n()];
        let s = x[self.is()];
        for i in 0..self.na {
            for kk in 0..k {
                let mut b = vec![0.0; k + 1];
                b[kk + 1] = 1.0;
                for c in 0..3 {
                    let (v, sc, c0) = self.position_map(i, &b, c);
                    z[lay.iz(i, kk, c)] = c0 + (0..k).map(|j| v[j] * x[self.ix(i, c, j)]).sum::<f64>() + sc * s;
                    let (v, sc) = self.velocity_map(&b, c);
                    z[lay.iz(i, kk, 3 + c)] = (0..k).map(|j| v[j] * x[self.ix(i, c, j)]).sum::<f64>() + sc * s;
                    z[lay.iz(i, kk, 6 + c)] = self.cf * x[self.ix(i, c, kk)];
                }
            }
        }
        z[lay.isig()] = self.cs * s;
        (z, x[self.is() + 1..].to_vec())
    }
}

impl ConeProgram for Condensed {
    fn n(&self) -> usize {
        self.n
    }
    fn m_eq(&self) -> usize {
        self.a_eq.len()
    }
    fn cones(&self) -> &[Cone] {
        &self.cones
    }
    fn q(&self) -> &[f64] {
        &self.q
    }
    fn b(&self) -> &[f64] {
        &self.b_eq
    }
    fn h(&self) -> &[f64] {
        &self.h
    }
    fn p_mul(&self, x: &[f64], out: &mut [f64]) {
        if self.arrow {
            return self.p_arrow.mul_add(x, out);
        }
        let n = self.n;
        for (o, t) in out
            .iter_mut()
            .zip(run_dots(&self.p_runs, |i| &self.p[i * n..(i + 1) * n], x))
        {
            *o += t;
        }
    }
    fn a_mul(&self, x: &[f64], out: &mut [f64]) {
        for (o, t) in out.iter_mut().zip(run_dots(&self.a_runs, |i| &self.a_eq[i][..], x)) {
            *o = t;
        }
    }
    fn at_mul(&self, y: &[f64], out: &mut [f64]) {
        for &(i, from, to) in &self.a_runs {
            let yr = y[i];
            for (o, a) in out[from..to].iter_mut().zip(&self.a_eq[i][from..to]) {
                *o += a * yr;
            }
        }
    }
    fn g_mul(&self, x: &[f64], out: &mut [f64]) {
        for (g, &r0) in self.groups.iter().zip(&self.row0) {
            // The loops specialised to the components most groups have (normal_matrix).
            match g.comps.len() {
                2 => self.g_group(2, g, r0, x, out),
                4 => self.g_group(4, g, r0, x, out),
                qd => self.g_group(qd, g, r0, x, out),
            }
        }
    }
    fn gt_mul(&self, z: &[f64], out: &mut [f64]) {
        for (g, &r0) in self.groups.iter().zip(&self.row0) {
            match g.comps.len() {
                2 => self.gt_group(2, g, r0, z, out),
                4 => self.gt_group(4, g, r0, z, out),
                qd => self.gt_group(qd, g, r0, z, out),
            }
        }
    }
    fn low_rank_rows(&self) -> &[usize] {
        &self.low_rank
    }
    fn a_row(&self, r: usize, out: &mut [f64]) {
        for (o, a) in out.iter_mut().zip(&self.a_eq[r]) {
            *o += a;
        }
    }
    fn g_row(&self, r: usize, out: &mut [f64]) {
        // The group whose rows hold `r` (`row0` increases); a row other than a low-rank one,
        // which are their groups' first rows, as the trait's default has it.
        let gi = self.row0.partition_point(|&r0| r0 <= r) - 1;
        if !(self.coupling[gi] && self.row0[gi] == r) {
            return row_of_g(self, r, out);
        }
        let g = &self.groups[gi];
        let qd = g.comps.len();
        // G = −C B: the row is −Bᵀ c₀ (c₀ the cone's first row of C).
        let mut t = [0.0; QMAX];
        for j in 0..qd {
            t[j] = -g.cones[0].cm[j];
        }
        self.local_t(g, qd, &t, out);
    }
    /// The separation rows' slacks `e` where their dual residual vanishes: with no quadratic
    /// term on `e`, that residual is `q_e − a₀ z_row − a₁ z_e` (`a₀`, `a₁` the scaled
    /// coefficients of `e` in its row and in `e ≥ 0`), which the generic `z = μ s⁻¹` leaves near
    /// the penalty `q_e`, so that the first steps are spent raising `z` (paper10: a one-airframe
    /// program with 16 keep-outs took 18-25 iterations, 9-16 from this start). `z_e` zeroes it,
    /// and `e = μ / (a₁ z_e)` keeps the pair `s_e z_e = μ` centred.
    fn warm_start(&self, mu: f64, x: &mut [f64], s: &mut [f64], z: &mut [f64]) {
        let first = self.is() + 1;
        for (g, &r0) in self.groups.iter().zip(&self.row0) {
            let Some(&Comp::Var(e)) = g.comps.last() else {
                continue;
            };
            if e < first || g.cones.len() != 1 || g.cones[0].cone != Cone::NonNegative(2) {
                continue;
            }
            let qd = g.comps.len();
            let cm = &g.cones[0].cm;
            let (a0, a1) = (cm[qd - 1], cm[2 * qd - 1]);
            let ze = ((self.q[e] - a0 * z[r0]) / a1).max(mu);
            let se = mu / ze;
            let de = se / a1 - x[e];
            x[e] += de;
            s[r0] += a0 * de;
            s[r0 + 1] = se;
            z[r0 + 1] = ze;
        }
    }

    fn normal_matrix(&self, v: &ConeBlocks, hm: &mut [f64], work: &mut Vec<f64>) {
        let n = self.n;
        hm.copy_from_slice(&self.p);
        self.normal_into(v, &mut Dense { hm, n }, work);
    }
    fn arrow(&self) -> Option<ArrowShape> {
        self.arrow.then_some(ArrowShape {
            blocks: self.na,
            size: 3 * self.k,
        })
    }
    fn normal_arrow(&self, v: &ConeBlocks, out: &mut ArrowMatrix, work: &mut Vec<f64>) {
        out.copy_values_from(&self.p_arrow);
        self.normal_into(v, out, work);
    }
}

impl Condensed {
    /// [`ConeProgram::normal_matrix`]'s terms but `P` into `hm` (which holds `P`), dense or a
    /// block arrow.
    fn normal_into<T: NormalTarget>(&self, v: &ConeBlocks, hm: &mut T, work: &mut Vec<f64>) {
        let k = self.k;
        const QQ: usize = QMAX * QMAX;
        // `work`: the groups' M (QQ entries each), one cone's V C, the scaled Vᵀ of the largest
        // Gram product, and a K × K block.
        let (ct_len, vtw_len) = (self.ct_len, self.vtw_len);
        work.resize(self.groups.len() * QQ + ct_len + vtw_len + k * k, 0.0);
        let (ms, rest) = work.split_at_mut(self.groups.len() * QQ);
        let (ct, rest) = rest.split_at_mut(ct_len);
        let (vtw_buf, blk_buf) = rest.split_at_mut(vtw_len);
        let mut ci = 0;
        for (gi, g) in self.groups.iter().enumerate() {
            let qd = g.comps.len();
            // M = Σ (V C)ᵀ (V C) over the group's cones; its loops specialised to the
            // components most groups have (a bound's two, a node's four).
            let m = &mut ms[gi * QQ..gi * QQ + qd * qd];
            let from = usize::from(self.coupling[gi]);
            match qd {
                2 => group_m(2, g, v, &mut ci, from, ct, m),
                4 => group_m(4, g, v, &mut ci, from, ct, m),
                _ => group_m(qd, g, v, &mut ci, from, ct, m),
            }
            // H += Bᵀ M B: the terms on two axis blocks through the Gram products below.
            for (a, ca) in g.comps.iter().enumerate() {
                for (b, cb) in g.comps.iter().enumerate() {
                    let w = m[a * qd + b];
                    if w == 0.0 {
                        continue;
                    }
                    match (*ca, *cb) {
                        // A node's own entry (one nonzero in `v`): one entry of the block, here;
                        // wider `v`s through the Gram products below.
                        (Comp::Block(ba), Comp::Block(bb)) => {
                            if let [v] = g.v.vals[..] {
                                let lo = g.v.lo;
                                hm.add(ba + lo, bb + lo, w * v * v);
                            }
                        }
                        (Comp::Block(ba), Comp::Var(eb)) => {
                            let lo = g.v.lo;
                            for (i, vi) in g.v.vals.iter().enumerate() {
                                hm.add(ba + lo + i, eb, w * vi);
                            }
                        }
                        (Comp::Var(ea), Comp::Block(bb)) => hm.add_row(ea, bb + g.v.lo, w, &g.v.vals),
                        (Comp::Var(ea), Comp::Var(eb)) => hm.add(ea, eb, w),
                    }
                }
            }
        }
        let mut blk = DMatrixViewMut::from_slice(blk_buf, k, k);
        for gr in &self.grams {
            let r = gr.vt.ncols();
            // diag(w) V, as its transpose: column `row` of `Vᵀ` times the row's weight.
            let vtw_s = &mut vtw_buf[..k * r];
            for (row, col) in gr.vt.as_slice().chunks_exact(k).enumerate() {
                let w: f64 = gr.terms[gr.term_at[row]..gr.term_at[row + 1]]
                    .iter()
                    .map(|&(g, a, b)| ms[g * QQ + a * self.groups[g].comps.len() + b])
                    .sum();
                for (o, x) in vtw_s[row * k..(row + 1) * k].iter_mut().zip(col) {
                    *o = x * w;
                }
            }
            let vtw = DMatrixView::from_slice(vtw_s, k, r);
            // V itself, as a view of `Vᵀ` with the strides swapped.
            let v = DMatrixView::from_slice_with_strides(gr.vt.as_slice(), r, k, k, 1);
            blk.gemm(1.0, &vtw, &v, 0.0);
            hm.add_block(gr.ba, gr.bb, k, |i, j| blk[(i, j)]);
            if gr.ba != gr.bb {
                hm.add_block(gr.bb, gr.ba, k, |i, j| blk[(i, j)]);
            }
        }
    }
}

/// A group's `M = Σ (V C)ᵀ (V C)` over its cones (`V` their blocks of `v`, from the `ci`-th),
/// leaving out the first `from` rows of each (a separation row between airframes, the first row
/// of its group's one cone, is the Newton system's low-rank update). The upper triangle is
/// summed, the lower one mirrors it. Inlined so that a constant `qd` unrolls the loops.
#[inline(always)]
fn group_m(qd: usize, g: &Group, v: &ConeBlocks, ci: &mut usize, from: usize, ct: &mut [f64], m: &mut [f64]) {
    m.iter_mut().for_each(|x| *x = 0.0);
    for lc in &g.cones {
        let dim = lc.cone.dim();
        let vb = v.block(*ci, lc.cone);
        *ci += 1;
        let ct = &mut ct[..dim * qd];
        match lc.cone {
            Cone::NonNegative(_) => {
                for ((row, cm), w) in ct.chunks_exact_mut(qd).zip(lc.cm.chunks_exact(qd)).zip(vb) {
                    for (o, c) in row.iter_mut().zip(cm) {
                        *o = w * c;
                    }
                }
            }
            Cone::SecondOrder(_) => {
                ct.iter_mut().for_each(|x| *x = 0.0);
                for (row, vrow) in ct.chunks_exact_mut(qd).zip(vb.chunks_exact(dim)) {
                    for (w, cm) in vrow.iter().zip(lc.cm.chunks_exact(qd)) {
                        for (o, c) in row.iter_mut().zip(cm) {
                            *o += w * c;
                        }
                    }
                }
            }
        }
        for row in ct.chunks_exact(qd).skip(from) {
            for (i, &ca) in row.iter().enumerate() {
                if ca == 0.0 {
                    continue;
                }
                for (mj, cj) in m[i * qd + i..(i + 1) * qd].iter_mut().zip(&row[i..]) {
                    *mj += ca * cj;
                }
            }
        }
    }
    for i in 0..qd {
        for j in i + 1..qd {
            m[j * qd + i] = m[i * qd + j];
        }
    }
}

/// The Gram products of `groups` (K-vectors of length `k`) whose `v` spans more than one entry:
/// one per pair of axis blocks that a group's two components fall on, the lower block first.
fn grams(groups: &[Group], coupling: &[bool], k: usize) -> Vec<Gram> {
    // Per pair of blocks: the rows' K-vectors, one after the other, and each row's terms.
    type Rows = (Vec<f64>, Vec<Vec<(usize, usize, usize)>>);
    let mut by: std::collections::BTreeMap<(usize, usize), Rows> = std::collections::BTreeMap::new();
    // A group whose `v` has one nonzero entry (or none) adds one entry per pair of blocks, which
    // `normal_matrix` adds directly: a row of the product would cost `K²` for it.
    // A separation row between airframes adds no block term either (`Condensed::low_rank`).
    for (gi, g) in groups
        .iter()
        .enumerate()
        .filter(|(gi, g)| g.v.vals.len() > 1 && !coupling[*gi])
    {
        for (a, ca) in g.comps.iter().enumerate() {
            for (b, cb) in g.comps.iter().enumerate() {
                let (Comp::Block(ba), Comp::Block(bb)) = (*ca, *cb) else {
                    continue;
                };
                if ba > bb {
                    continue;
                }
                let (vs, terms) = by.entry((ba, bb)).or_default();
                // The group's row in this product: the last one if the group opened it.
                if terms.last().is_none_or(|t: &Vec<(usize, usize, usize)>| t[0].0 != gi) {
                    let at = vs.len();
                    vs.resize(at + k, 0.0);
                    vs[at + g.v.lo..at + g.v.lo + g.v.vals.len()].copy_from_slice(&g.v.vals);
                    terms.push(Vec::new());
                }
                terms.last_mut().expect("a row").push((gi, a, b));
            }
        }
    }
    by.into_iter()
        .map(|((ba, bb), (vs, rows))| {
            let mut term_at = vec![0];
            let mut terms = Vec::new();
            for t in rows {
                terms.extend(t);
                term_at.push(terms.len());
            }
            Gram {
                ba,
                bb,
                vt: DMatrix::from_column_slice(k, vs.len() / k, &vs),
                terms,
                term_at,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convex::assembly::build;
    use crate::convex::layout::from_transcription;
    use crate::convex::scaling::scaled;
    use crate::convex::subproblem::solve_scaled;
    use crate::ipm::{solve, solve_from, IpmStatus, Settings};
    use crate::lg::LegendreGauss;

    fn one(start: [f64; 3], goal: [f64; 3], rate: f64) -> Transcription {
        let mut tr = Transcription::new(
            LegendreGauss::new(12).unwrap(),
            vec![start],
            vec![goal],
            crate::convex::tests::limits(),
            5.0,
            rate,
        );
        tr.level_at_end = rate > 0.0;
        tr
    }

    /// One airframe with refinement points of every kind.
    fn refined_one() -> Transcription {
        let mut tr = one([0.0, 0.0, 0.0], [120.0, 40.0, -10.0], 0.0);
        let points = crate::convex::tests::points_of_every_kind(&tr, 0);
        tr.add_points(points);
        tr
    }

    /// Six airframes from a circle to its opposite points, at altitudes 1 m apart: every pair's
    /// node rows make a coupled program of 364 variables, whose Newton system keeps `Y`'s rows
    /// as runs ([`crate::ipm::kkt`]).
    fn crossing_six() -> Transcription {
        crossing_ring(6)
    }

    /// `na` airframes on a ring of 40 m, each flying to the opposite point: every pair crosses.
    fn crossing_ring(na: usize) -> Transcription {
        let at = |i: usize, r: f64| {
            let a = i as f64 * 2.0 * std::f64::consts::PI / na as f64;
            [r * a.cos(), r * a.sin(), -10.0 - i as f64]
        };
        Transcription::new(
            LegendreGauss::new(11).unwrap(),
            (0..na).map(|i| at(i, 40.0)).collect(),
            (0..na).map(|i| at(i, -40.0)).collect(),
            crate::convex::tests::limits(),
            5.0,
            0.0,
        )
    }

    /// A program seen without its block-arrow shape: the dense Newton system of `ipm::kkt`.
    struct Dense<'a>(&'a Condensed);

    impl ConeProgram for Dense<'_> {
        fn n(&self) -> usize {
            self.0.n()
        }
        fn m_eq(&self) -> usize {
            self.0.m_eq()
        }
        fn cones(&self) -> &[Cone] {
            self.0.cones()
        }
        fn q(&self) -> &[f64] {
            self.0.q()
        }
        fn b(&self) -> &[f64] {
            self.0.b()
        }
        fn h(&self) -> &[f64] {
            self.0.h()
        }
        fn p_mul(&self, x: &[f64], out: &mut [f64]) {
            self.0.p_mul(x, out)
        }
        fn a_mul(&self, x: &[f64], out: &mut [f64]) {
            self.0.a_mul(x, out)
        }
        fn at_mul(&self, y: &[f64], out: &mut [f64]) {
            self.0.at_mul(y, out)
        }
        fn g_mul(&self, x: &[f64], out: &mut [f64]) {
            self.0.g_mul(x, out)
        }
        fn gt_mul(&self, z: &[f64], out: &mut [f64]) {
            self.0.gt_mul(z, out)
        }
        fn normal_matrix(&self, v: &ConeBlocks, hm: &mut [f64], work: &mut Vec<f64>) {
            // `P` as the arrow holds it, dense.
            let n = self.0.n;
            hm.iter_mut().for_each(|x| *x = 0.0);
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                let mut col = vec![0.0; n];
                self.0.p_mul(&e, &mut col);
                for (r, c) in col.iter().enumerate() {
                    hm[r * n + j] = *c;
                }
            }
            self.0.normal_into(v, &mut super::Dense { hm, n }, work);
        }
        fn low_rank_rows(&self) -> &[usize] {
            self.0.low_rank_rows()
        }
        fn g_row(&self, r: usize, out: &mut [f64]) {
            self.0.g_row(r, out)
        }
        fn a_row(&self, r: usize, out: &mut [f64]) {
            self.0.a_row(r, out)
        }
    }

    /// The block-arrow Newton system against the dense one on the same programs: 6 airframes at
    /// K = 11 with every pair's rows (S of order 231, factored densely) and 8 (order 396, `S₀` by
    /// QDLDL and σ's term by Sherman-Morrison), each without and with three keep-outs (attached
    /// variables). The arrow's normal matrix holds the dense one's entries exactly and nothing
    /// outside its shape, the keep-outs' slacks are its attached variables, one unrefined solve
    /// leaves a residual below 1e-5 relative to its right-hand side, and the refined solves of
    /// random right-hand sides agree with the dense system's to 1e-9 (relative to the largest entry); the whole
    /// interior-point solve on the 8-airframe programs agrees with clarabel's on the sparse one in
    /// σ to 1e-8.
    #[test]
    fn the_arrow_newton_system_matches_the_dense_one() {
        let mut rng = crate::prng::SplitMix64::new(19);
        // Keep-outs (a partial round's) near three of the airframes, at nodes and between them.
        let kos: Vec<crate::convex::Keepout> = (0..3)
            .map(|i| crate::convex::Keepout {
                i,
                node: Some(2 + i),
                basis: Vec::new(),
                p: [10.0 * i as f64, 5.0, -8.0],
            })
            .collect();
        for (na, with_keepouts) in [(6, false), (8, false), (6, true), (8, true)] {
            let tr = crossing_ring(na);
            let lay = Layout { na, k: tr.lg.k };
            let x0 = crate::guess::straight(&tr, 10.0, 8.0);
            let zb = from_transcription(&tr, &x0, &lay);
            let mut seps: Vec<SepRow<'_>> = (0..na)
                .flat_map(|i| (i + 1..na).map(move |j| (i, j)))
                .flat_map(|(i, j)| (0..lay.k).map(move |k| (i, j, k)))
                .map(|(i, j, k)| SepRow::linearised(&tr, &zb, &lay, i, j, Where::Node(k)).0)
                .collect();
            if with_keepouts {
                seps.extend(kos.iter().map(|ko| SepRow::keepout(&tr, &zb, &lay, ko)));
            }
            let prog = Condensed::new(&tr, &lay, &zb, &seps, 10.0);
            let shape = prog.arrow().expect("an arrow");
            let (n, cones) = (prog.n(), prog.cones());
            // W⁻¹ blocks: positive diagonals (symmetric positive definite for either cone).
            let mut blocks = ConeBlocks::for_cones(cones);
            for (ci, c) in cones.iter().enumerate() {
                let d = c.dim();
                let b = blocks.block_mut(ci, *c);
                match c {
                    Cone::NonNegative(_) => b.iter_mut().for_each(|v| *v = rng.uniform(0.1, 3.0)),
                    Cone::SecondOrder(_) => (0..d).for_each(|a| b[a * d + a] = rng.uniform(0.1, 3.0)),
                }
            }
            let dense = Dense(&prog);
            let mut hm = vec![0.0; n * n];
            dense.normal_matrix(&blocks, &mut hm, &mut Vec::new());
            let mut am = ArrowMatrix::default();
            am.reset(shape, n);
            prog.normal_arrow(&blocks, &mut am, &mut Vec::new());
            assert_eq!(am.outside, 0.0, "{na} airframes: entries outside the arrow");
            let (bs, is) = (shape.size, shape.sigma());
            for r in 0..n {
                for c in 0..n {
                    let a = if r < is && c < is {
                        if r / bs == c / bs {
                            am.b[(r / bs) * bs * bs + (r % bs) * bs + c % bs]
                        } else {
                            0.0
                        }
                    } else if r == is {
                        am.sig[c]
                    } else if c == is {
                        am.sig[r]
                    } else if r == c {
                        am.diag[r - is - 1]
                    } else if r > is && c < is || r < is && c > is {
                        let (t, v) = if r > is { (r - is - 1, c) } else { (c - is - 1, r) };
                        match am.att[t] {
                            Some((b, off)) if b == v / bs => am.att_vals[off + v % bs],
                            _ => 0.0,
                        }
                    } else {
                        0.0
                    };
                    assert_eq!(a, hm[r * n + c], "{na} airframes: H[{r}][{c}]");
                }
            }
            let mut buf = crate::ipm::kkt::KktBuffers::default();
            let mut buf_d = crate::ipm::kkt::KktBuffers::default();
            let mut ka = crate::ipm::kkt::Kkt::factor(&prog, &blocks, 1e-16, &mut buf).expect("the arrow factors");
            let mut kd = crate::ipm::kkt::Kkt::factor(&dense, &blocks, 1e-16, &mut buf_d).expect("the dense factors");
            let m = prog.m_eq();
            // The factor itself, before any refinement: the residual of one unrefined solve
            // against the unregularised system (a wrong factor leaves 1e-2 and more; two
            // refinement steps would hide it from the comparison below).
            let mut ak = crate::ipm::arrow::ArrowKkt::default();
            assert!(ak.factor(&prog, shape, &blocks, 1e-16, &mut Vec::new()).is_ok());
            let rx: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let ry: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
            let (mut xa, mut ya) = (vec![0.0; n], vec![0.0; m]);
            let res = ak.solve(&prog, &rx, &ry, &mut xa, &mut ya, (0.0, 0));
            assert!(
                res < 1e-5,
                "{na} airframes, keep-outs {with_keepouts}: unrefined residual {res:.2e}"
            );
            for _ in 0..3 {
                let rx: Vec<f64> = (0..n).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let ry: Vec<f64> = (0..m).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let (mut xa, mut ya, mut xd, mut yd) = (vec![0.0; n], vec![0.0; m], vec![0.0; n], vec![0.0; m]);
                ka.solve(&prog, &rx, &ry, &mut xa, &mut ya);
                kd.solve(&dense, &rx, &ry, &mut xd, &mut yd);
                let scale = xd.iter().chain(&yd).fold(0.0_f64, |a, v| a.max(v.abs()));
                for (a, d) in xa.iter().chain(&ya).zip(xd.iter().chain(&yd)) {
                    assert!(
                        (a - d).abs() <= 1e-9 * scale,
                        "{na} airframes: {a} against {d} (scale {scale})"
                    );
                }
            }
            assert_eq!(
                am.att.iter().filter(|a| a.is_some()).count(),
                if with_keepouts { kos.len() } else { 0 },
                "{na} airframes: the keep-outs' slacks are the attached variables"
            );
            if na == 8 {
                let sp = build(&tr, &lay, &zb, &seps, 10.0);
                let col = sp.full_scale(&column_scale(&tr, &lay, zb[lay.isig()], lay.n() + seps.len()));
                let Ok(reference) = solve_scaled(&scaled(&sp, &col), &col, lay.n(), true) else {
                    panic!("clarabel failed")
                };
                let sol = solve(&prog, &Settings::default());
                assert_eq!(sol.status, IpmStatus::Solved);
                let z = prog.to_layout(&sol.x, &lay).0;
                let isig = lay.isig();
                assert!(
                    (z[isig] - reference.z[isig]).abs() < 1e-8 * reference.z[isig],
                    "σ {} against {}",
                    z[isig],
                    reference.z[isig]
                );
            }
        }
    }

    /// Two airframes crossing: separation rows between them.
    fn crossing_two() -> Transcription {
        Transcription::new(
            LegendreGauss::new(11).unwrap(),
            vec![[-40.0, 0.0, -10.0], [40.0, 2.0, -10.0]],
            vec![[40.0, 0.0, -10.0], [-40.0, 2.0, -10.0]],
            crate::convex::tests::limits(),
            5.0,
            0.0,
        )
    }

    /// The normal matrix from the groups' Gram products against `P + Σ_c (V_c G_c)ᵀ (V_c G_c)`
    /// formed column by column from `p_mul` and `g_mul` (`V_c` the cone's block: a diagonal for an
    /// orthant, a dense square for a second-order cone) over every row but the low-rank ones, with
    /// random blocks: one airframe with refinement points of every kind, and two airframes with
    /// node separation rows and a keep-out, and one with a level end, to 1e-12 of the largest
    /// entry; the low-rank rows are the separation
    /// rows between the airframes, and `g_row` gives each as `g_mul`'s columns do; `a_row`, `a_mul`
    /// and `at_mul` give the same equality rows.
    #[test]
    fn the_normal_matrix_matches_the_rows_it_sums() {
        let mut rng = crate::prng::SplitMix64::new(7);
        let level_end = one([0.0, 0.0, 0.0], [80.0, -30.0, 5.0], 1.0);
        for (case, tr) in [refined_one(), crossing_two(), level_end].iter().enumerate() {
            let lay = Layout {
                na: tr.airframes(),
                k: tr.lg.k,
            };
            let x0 = crate::guess::straight(tr, 10.0, 8.0);
            let zb = from_transcription(tr, &x0, &lay);
            let ko = crate::convex::Keepout {
                i: 0,
                node: Some(3),
                basis: Vec::new(),
                p: [25.0, 10.0, -4.0],
            };
            let mut seps: Vec<SepRow<'_>> = (0..lay.na)
                .flat_map(|i| (i + 1..lay.na).map(move |j| (i, j)))
                .flat_map(|(i, j)| (0..lay.k).map(move |k| (i, j, k)))
                .map(|(i, j, k)| SepRow::linearised(tr, &zb, &lay, i, j, Where::Node(k)).0)
                .collect();
            if case == 1 {
                seps.push(SepRow::keepout(tr, &zb, &lay, &ko));
            }
            let prog = Condensed::new(tr, &lay, &zb, &seps, 10.0);
            let (n, cones) = (prog.n(), prog.cones());
            let mut blocks = ConeBlocks::for_cones(cones);
            for (ci, c) in cones.iter().enumerate() {
                blocks
                    .block_mut(ci, *c)
                    .iter_mut()
                    .for_each(|v| *v = rng.uniform(0.1, 3.0));
            }
            let mut hm = vec![0.0; n * n];
            prog.normal_matrix(&blocks, &mut hm, &mut Vec::new());
            // G and P column by column.
            let m: usize = cones.iter().map(|c| c.dim()).sum();
            let mut g = vec![0.0; m * n];
            let mut p = vec![0.0; n * n];
            for j in 0..n {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                let (mut gc, mut pc) = (vec![0.0; m], vec![0.0; n]);
                prog.g_mul(&e, &mut gc);
                prog.p_mul(&e, &mut pc);
                for r in 0..m {
                    g[r * n + j] = gc[r];
                }
                for r in 0..n {
                    p[r * n + j] = pc[r];
                }
            }
            let mut reference = p;
            let mut row0 = 0;
            for (ci, c) in cones.iter().enumerate() {
                let (d, b) = (c.dim(), blocks.block(ci, *c));
                // V_c G_c, d × n.
                let mut vg = vec![0.0; d * n];
                for a in 0..d {
                    for j in 0..n {
                        vg[a * n + j] = match c {
                            Cone::NonNegative(_) => b[a] * g[(row0 + a) * n + j],
                            Cone::SecondOrder(_) => (0..d).map(|e| b[a * d + e] * g[(row0 + e) * n + j]).sum(),
                        };
                    }
                }
                for a in 0..d {
                    // The low-rank rows are the Newton system's, not the normal matrix's.
                    if prog.low_rank_rows().contains(&(row0 + a)) {
                        continue;
                    }
                    for i in 0..n {
                        for j in 0..n {
                            reference[i * n + j] += vg[a * n + i] * vg[a * n + j];
                        }
                    }
                }
                row0 += d;
            }
            // Those rows are the separation rows between airframes, and `g_row` gives them.
            // Every pair's node rows, not the keep-out.
            let between = lay.na * (lay.na - 1) / 2 * lay.k;
            assert_eq!(prog.low_rank_rows().len(), between, "case {case}");
            assert_eq!(
                schur_order(tr, lay.na, &seps),
                prog.m_eq() + between,
                "case {case}: the Schur complement's order"
            );
            for &r in prog.low_rank_rows() {
                let mut row = vec![0.0; n];
                prog.g_row(r, &mut row);
                for j in 0..n {
                    assert!(
                        (row[j] - g[r * n + j]).abs() <= 1e-14 * (1.0 + g[r * n + j].abs()),
                        "case {case}: row {r}"
                    );
                }
            }
            // The equality rows: `a_row` against `a_mul`'s columns and `at_mul`'s unit products.
            let me = prog.m_eq();
            assert!(me > 0, "case {case}: the end point's equalities");
            let mut acols = vec![vec![0.0; me]; n];
            for (j, col) in acols.iter_mut().enumerate() {
                let mut e = vec![0.0; n];
                e[j] = 1.0;
                prog.a_mul(&e, col);
            }
            for i in 0..me {
                let (mut row, mut at) = (vec![0.0; n], vec![0.0; n]);
                prog.a_row(i, &mut row);
                let mut e = vec![0.0; me];
                e[i] = 1.0;
                prog.at_mul(&e, &mut at);
                for j in 0..n {
                    assert_eq!(row[j], acols[j][i], "case {case}: A[{i}, {j}]");
                    assert_eq!(at[j], row[j], "case {case}: Aᵀ e_{i} at {j}");
                }
            }
            let scale = reference.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let worst = hm
                .iter()
                .zip(&reference)
                .fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(
                worst <= 1e-12 * scale,
                "case {case}: normal matrix off by {worst:.3e} (largest entry {scale:.3e})"
            );
        }
    }

    /// The warm start of the separation slacks ([`ConeProgram::warm_start`]), on two airframes
    /// crossing with node separation rows and a keep-out: from a generic interior point, each
    /// slack's dual residual `(q + P x + Gᵀ z)_e` (by `p_mul` and `gt_mul`, not the method's
    /// formula) is zero to 1e-12 of the penalty, its pair `s_e z_e` is `μ`, `s = h − G x` holds on
    /// its rows wherever it held before, and our method solves from that start to clarabel's σ.
    #[test]
    fn the_warm_start_zeroes_the_dual_residual_of_the_separation_slacks() {
        let tr = crossing_two();
        let lay = Layout {
            na: tr.airframes(),
            k: tr.lg.k,
        };
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let zb = from_transcription(&tr, &x0, &lay);
        let ko = crate::convex::Keepout {
            i: 0,
            node: Some(4),
            basis: Vec::new(),
            p: [30.0, 12.0, -3.0],
        };
        let mut seps: Vec<SepRow<'_>> = (0..tr.lg.k)
            .map(|k| SepRow::linearised(&tr, &zb, &lay, 0, 1, Where::Node(k)).0)
            .collect();
        seps.push(SepRow::keepout(&tr, &zb, &lay, &ko));
        let prog = Condensed::new(&tr, &lay, &zb, &seps, 10.0);
        let (n, m) = (prog.n(), prog.h().len());
        let first = 3 * lay.k * lay.na + 1;
        assert_eq!(n, first + seps.len());
        // A generic interior point: s = h − G x where that is inside by 0.1, else the cone's
        // identity; z the identity.
        let mut x = prog.start(&zb, &lay);
        let mut gx = vec![0.0; m];
        prog.g_mul(&x, &mut gx);
        let (mut s, mut z) = (vec![0.0; m], vec![0.0; m]);
        let mut at = 0;
        let mut consistent = vec![false; m];
        for c in prog.cones() {
            let r = at..at + c.dim();
            for j in r.clone() {
                s[j] = prog.h()[j] - gx[j];
            }
            if crate::ipm::cones::distance_to_boundary(*c, &s[r.clone()]) < -0.1 {
                r.clone().for_each(|j| consistent[j] = true);
            } else {
                s[r.clone()].iter_mut().for_each(|v| *v = 0.0);
                crate::ipm::cones::add_identity(*c, 1.0, &mut s[r.clone()]);
            }
            crate::ipm::cones::add_identity(*c, 1.0, &mut z[r.clone()]);
            at += c.dim();
        }
        let mu = 1e-2;
        prog.warm_start(mu, &mut x, &mut s, &mut z);
        let mut rx = prog.q().to_vec();
        prog.p_mul(&x, &mut rx);
        prog.gt_mul(&z, &mut rx);
        for e in first..n {
            assert!(
                rx[e].abs() <= 1e-12 * prog.q()[e],
                "slack {e}: dual residual {:.3e}",
                rx[e]
            );
        }
        prog.g_mul(&x, &mut gx);
        let mut at = 0;
        let mut pairs = 0;
        for c in prog.cones() {
            let r = at..at + c.dim();
            assert!(
                crate::ipm::cones::distance_to_boundary(*c, &s[r.clone()]) < 0.0,
                "s left its cone"
            );
            assert!(
                crate::ipm::cones::distance_to_boundary(*c, &z[r.clone()]) < 0.0,
                "z left its cone"
            );
            for j in r.clone() {
                if consistent[j] {
                    assert!(
                        (s[j] - (prog.h()[j] - gx[j])).abs() < 1e-12,
                        "row {j}: s = h − G x lost"
                    );
                }
                if (s[j] * z[j] - mu).abs() < 1e-15 {
                    pairs += 1;
                }
            }
            at += c.dim();
        }
        assert!(pairs >= seps.len(), "{pairs} centred pairs for {} slacks", seps.len());
        let warm = solve_from(&prog, &Settings::default(), Some(&prog.start(&zb, &lay)));
        let cold = solve(&prog, &Settings::default());
        assert_eq!(warm.status, IpmStatus::Solved);
        let is = prog.is();
        assert!(
            (warm.x[is] - cold.x[is]).abs() < 1e-8 * cold.x[is],
            "σ {} against {}",
            warm.x[is],
            cold.x[is]
        );
    }

    /// The subproblem of one airframe or of a few, condensed and solved by our method, against the sparse
    /// subproblem solved by clarabel: σ to 1e-8 relative, the sparse subproblem's objective at
    /// both solutions to 1e-8, and our solution, mapped back to the sparse layout, within every
    /// constraint of the sparse subproblem to 1e-6 (in the units of its scaled rows); at the
    /// straight-line guess, with refinement points of every kind and a keep-out, for a flight
    /// plan's rate term and level end, for two airframes crossing (separation rows between
    /// them), for three crossing at one point (every node pair's row: the size of part the
    /// separable rounds give our method, `ConvexSettings::ipm_max_airframes`) and for six (a
    /// larger coupled part, whose Newton system keeps `Y`'s rows as runs, `ipm::kkt`). Positions and velocities are not compared one by one: where
    /// no constraint binds only the weak proximal term (1e-5) fixes them, so a gap of 1e-8 leaves
    /// them free to about 3 % of their scale, in either solver.
    #[test]
    fn the_condensed_subproblem_matches_clarabel_on_the_sparse_one() {
        let mut cases = Vec::new();
        cases.push(one([0.0, 0.0, 0.0], [120.0, 40.0, -10.0], 0.0));
        cases.push(one([0.0, 0.0, -5.0], [-60.0, 90.0, -30.0], 1e-2));
        cases.push(refined_one());
        cases.push(crossing_two());
        cases.push(crate::convex::tests::crossing());
        cases.push(crossing_six());
        for (case, tr) in cases.iter().enumerate() {
            let lay = Layout {
                na: tr.airframes(),
                k: tr.lg.k,
            };
            let x0 = crate::guess::straight(tr, 10.0, 8.0);
            let zb = from_transcription(tr, &x0, &lay);
            let ko_p = [30.0, 12.0, -3.0];
            let ko = crate::convex::Keepout {
                i: 0,
                node: Some(4),
                basis: Vec::new(),
                p: ko_p,
            };
            let seps = match case {
                0 => vec![SepRow::keepout(tr, &zb, &lay, &ko)],
                3 => (0..tr.lg.k)
                    .map(|k| SepRow::linearised(tr, &zb, &lay, 0, 1, Where::Node(k)).0)
                    .collect(),
                4 => [(0, 1), (0, 2), (1, 2)]
                    .into_iter()
                    .flat_map(|(i, j)| (0..tr.lg.k).map(move |k| (i, j, k)))
                    .map(|(i, j, k)| SepRow::linearised(tr, &zb, &lay, i, j, Where::Node(k)).0)
                    .collect(),
                5 => (0..6)
                    .flat_map(|i| (i + 1..6).map(move |j| (i, j)))
                    .flat_map(|(i, j)| (0..tr.lg.k).map(move |k| (i, j, k)))
                    .map(|(i, j, k)| SepRow::linearised(tr, &zb, &lay, i, j, Where::Node(k)).0)
                    .collect(),
                _ => Vec::new(),
            };
            let sp = build(tr, &lay, &zb, &seps, 10.0);
            let col = sp.full_scale(&column_scale(tr, &lay, zb[lay.isig()], lay.n() + seps.len()));
            let reference = solve_scaled(&scaled(&sp, &col), &col, lay.n(), true)
                .unwrap_or_else(|_| panic!("case {case}: clarabel failed"));
            let prog = Condensed::new(tr, &lay, &zb, &seps, 10.0);
            let sol = solve(&prog, &Settings::default());
            assert_eq!(sol.status, IpmStatus::Solved, "case {case}");
            let (z, slack) = prog.to_layout(&sol.x, &lay);
            let isig = lay.isig();
            assert!(
                (z[isig] - reference.z[isig]).abs() < 1e-8 * reference.z[isig],
                "case {case}: σ {} against {}",
                z[isig],
                reference.z[isig]
            );
            // The sparse subproblem (scaled as clarabel sees it) at our solution: objective and rows.
            let ssp = scaled(&sp, &col);
            // The auxiliary columns of the sparse form (control points) at their definitions.
            let (aux_m, aux_r) = (sp.aux_values(&z), sp.aux_values(&reference.z));
            let zt: Vec<f64> = z
                .iter()
                .chain(&slack)
                .chain(&aux_m)
                .zip(&col)
                .map(|(v, c)| v / c)
                .collect();
            let zr: Vec<f64> = reference
                .z
                .iter()
                .chain(&reference.slack)
                .chain(&aux_r)
                .zip(&col)
                .map(|(v, c)| v / c)
                .collect();
            let objective = |x: &[f64]| {
                let mut v = x.iter().zip(&ssp.q).map(|(a, b)| a * b).sum::<f64>();
                for c in 0..ssp.p.n {
                    for e in ssp.p.colptr[c]..ssp.p.colptr[c + 1] {
                        let r = ssp.p.rowval[e];
                        let f = if r == c { 0.5 } else { 1.0 };
                        v += f * ssp.p.nzval[e] * x[r] * x[c];
                    }
                }
                v
            };
            let (om, or) = (objective(&zt), objective(&zr));
            assert!(
                (om - or).abs() < 1e-8 * (1.0 + or.abs()),
                "case {case}: objective {om} against {or}"
            );
            let mut r = ssp.b.clone();
            for c in 0..ssp.a.n {
                for e in ssp.a.colptr[c]..ssp.a.colptr[c + 1] {
                    r[ssp.a.rowval[e]] -= ssp.a.nzval[e] * zt[c];
                }
            }
            let mut row = 0;
            let mut worst = 0.0_f64;
            for cone in &ssp.cones {
                use clarabel::solver::SupportedConeT::*;
                match cone {
                    ZeroConeT(m) => {
                        worst = r[row..row + m].iter().fold(worst, |a, x| a.max(x.abs()));
                        row += m;
                    }
                    NonnegativeConeT(m) => {
                        worst = r[row..row + m].iter().fold(worst, |a, x| a.max(-x));
                        row += m;
                    }
                    SecondOrderConeT(m) => {
                        let t = r[row];
                        let nx = r[row + 1..row + m].iter().map(|x| x * x).sum::<f64>().sqrt();
                        worst = worst.max(nx - t);
                        row += m;
                    }
                    _ => unreachable!(),
                }
            }
            assert!(
                worst < 1e-6,
                "case {case}: the sparse subproblem's rows at our solution: worst violation {worst:.2e}"
            );
            for (a, b) in slack.iter().zip(&reference.slack) {
                assert!((a - b).abs() < 1e-6, "case {case}: slack {a} against {b}");
            }
        }
    }
}
