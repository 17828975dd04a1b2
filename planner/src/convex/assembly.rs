//! One subproblem of the convex method: the convex constraints of eq. 4-8 (E15-E17) exact as cones
//! in the thrust-vector controls, the separation rows linearised at the iterate, the refinement
//! points (E20) on the interpolants of eq. 13-14, and the objective `σ / σ̄` with a proximal term.

use super::layout::{column_scale, Layout, Where};
use super::separation::{Partner, SepRow};
use crate::attitude::AttitudeSet;
use crate::model::G;
use crate::transcription::{norm, PointConstraint, Transcription};
use clarabel::algebra::CscMatrix;
use clarabel::solver::SupportedConeT;

/// Strength of the proximal term (per squared typical magnitude of each variable). Without it the
/// subproblem is an SOCP whose minimiser is not unique for the airframes that do not set `t_f`, and
/// clarabel stalls on it; 1e-5 keeps it strictly convex while moving `t_f` by less than 1e-6.
pub(super) const PROXIMAL: f64 = 1e-5;

/// Where [`constraints`] puts the rows of `A z + s = b` it generates, one after the other: a
/// subproblem's sparse rows ([`Rows`]) or their residual at a point ([`Residual`]).
trait RowSink {
    /// Rows so far.
    fn m(&self) -> usize;
    /// Appends one row `Σ a_c z_c (+ s) = b` (zero coefficients left out).
    fn row(&mut self, entries: &[(usize, f64)], b: f64);
    /// Opens or extends a run of `m` rows of the cone `kind`.
    fn cone(&mut self, kind: ConeKind, m: usize);
    /// The next auxiliary column is `Σ w_j z_j` over `def`; called before a row uses it.
    fn aux(&mut self, def: &[(usize, f64)]);
}

/// Appends `m` rows of the cone `kind` to `cones`, extending the last run where it is the same.
fn push_cone(cones: &mut Vec<SupportedConeT<f64>>, kind: ConeKind, m: usize) {
    use SupportedConeT::*;
    match (kind, cones.last_mut()) {
        (ConeKind::Zero, Some(ZeroConeT(n))) => *n += m,
        (ConeKind::NonNeg, Some(NonnegativeConeT(n))) => *n += m,
        (ConeKind::Zero, _) => cones.push(ZeroConeT(m)),
        (ConeKind::NonNeg, _) => cones.push(NonnegativeConeT(m)),
        (ConeKind::Soc, _) => cones.push(SecondOrderConeT(m)),
    }
}

/// Room for the rows and entries of [`constraints`] (measured on paper10 at K = 20 and 40 and on
/// generated scenarios: about 34 rows and 6 K + 58 entries per node, seven rows and 45 entries
/// per point constraint), so that they are not copied as they grow.
fn capacity(tr: &Transcription, lay: &Layout, ns: usize) -> (usize, usize) {
    let (nk, pts) = (lay.na * lay.k, tr.extra.len() + ns);
    (nk * 36 + 8 * pts, nk * (6 * lay.k + 64) + 64 * pts)
}

/// Sparse rows of `A z + s = b` grouped by cone, assembled once per subproblem.
struct Rows {
    r: Vec<usize>,
    c: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl Rows {
    fn with_capacity((m, nnz): (usize, usize)) -> Self {
        Self {
            r: Vec::with_capacity(nnz),
            c: Vec::with_capacity(nnz),
            v: Vec::with_capacity(nnz),
            b: Vec::with_capacity(m),
            cones: Vec::new(),
        }
    }
}

impl RowSink for Rows {
    fn m(&self) -> usize {
        self.b.len()
    }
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
    fn cone(&mut self, kind: ConeKind, m: usize) {
        push_cone(&mut self.cones, kind, m);
    }
    fn aux(&mut self, _def: &[(usize, f64)]) {}
}

/// The residual `b − A z` of each row at `z` as the rows come (the auxiliary columns at their
/// defining values): a check of a plan needs no matrix.
struct Residual<'a> {
    z: &'a [f64],
    aux: Vec<f64>,
    r: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
}

impl RowSink for Residual<'_> {
    fn m(&self) -> usize {
        self.r.len()
    }
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let n = self.z.len();
        let mut r = b;
        for &(c, v) in entries {
            if v != 0.0 {
                let x = if c < n {
                    self.z[c]
                } else {
                    self.aux.get(c - n).copied().unwrap_or(0.0)
                };
                r -= v * x;
            }
        }
        self.r.push(r);
    }
    fn cone(&mut self, kind: ConeKind, m: usize) {
        push_cone(&mut self.cones, kind, m);
    }
    fn aux(&mut self, def: &[(usize, f64)]) {
        self.aux.push(aux_value(def, self.z));
    }
}

/// An auxiliary column's value `Σ w_j z_j` at the variables `z` (its defining row met exactly).
fn aux_value(def: &[(usize, f64)], z: &[f64]) -> f64 {
    def.iter().map(|&(j, w)| w * z[j]).sum()
}

#[derive(Clone, Copy)]
enum ConeKind {
    Zero,
    NonNeg,
    Soc,
}

/// The subproblem at the iterate `zb` with separation rows `seps`. Slack `e_r ≥ 0` of row `r` is
/// variable `n + r`.
pub(super) struct Subproblem {
    /// Quadratic objective (upper triangle).
    pub(super) p: CscMatrix<f64>,
    /// Linear objective.
    pub(super) q: Vec<f64>,
    /// Constraint matrix of `A z + s = b`, `s` in `cones`.
    pub(super) a: CscMatrix<f64>,
    /// Right-hand side.
    pub(super) b: Vec<f64>,
    /// Cones of the rows of `A`, in order.
    pub(super) cones: Vec<SupportedConeT<f64>>,
    /// Auxiliary columns after the slacks, one per component of the thrust vector's control
    /// interpolant at a refinement point (E20): column `n + ns + a` is defined by the equality row
    /// `z_a = Σ_k L_k(τ*) F̂_k` with the columns and weights `aux[a]`, and the point's cones act on
    /// it alone. Why: cones written on the interpolant directly are dense in an airframe's K
    /// thrust vectors, and their rows' fill dominated the factorisation (docs/planner.md).
    pub(super) aux: Vec<Vec<(usize, f64)>>,
    /// Typical magnitude of each auxiliary column (that of `F̂`).
    pub(super) aux_scale: Vec<f64>,
}

impl Subproblem {
    /// The column scales `col` of the variables and slacks, followed by the auxiliary columns'.
    pub(super) fn full_scale(&self, col: &[f64]) -> Vec<f64> {
        col.iter().chain(&self.aux_scale).copied().collect()
    }

    /// The auxiliary columns' values at the variables `z` (their defining rows met exactly).
    #[cfg(test)]
    pub(super) fn aux_values(&self, z: &[f64]) -> Vec<f64> {
        self.aux.iter().map(|d| aux_value(d, z)).collect()
    }
}

/// The residual `b − A z` of the subproblem's rows at `z` (variables and slacks; the auxiliary
/// columns at their defining values), with the rows' cones: the node constraints of the convex
/// program at a point, as [`super::feasibility`] checks them.
pub(super) fn residual(
    tr: &Transcription,
    lay: &Layout,
    z: &[f64],
    seps: &[SepRow<'_>],
) -> (Vec<f64>, Vec<SupportedConeT<f64>>) {
    let mut res = Residual {
        z,
        aux: Vec::new(),
        r: Vec::with_capacity(capacity(tr, lay, seps.len()).0),
        cones: Vec::new(),
    };
    constraints(tr, lay, z, seps, &mut res);
    (res.r, res.cones)
}

pub(super) fn build(tr: &Transcription, lay: &Layout, zb: &[f64], seps: &[SepRow<'_>], penalty: f64) -> Subproblem {
    let n = lay.n();
    let ns = seps.len();
    let isig = lay.isig();
    let sig_ref = zb[isig].max(1e-6);
    let (na, kk) = (lay.na, lay.k);
    let mut rw = Rows::with_capacity(capacity(tr, lay, ns));
    let aux = constraints(tr, lay, zb, seps, &mut rw);
    let n_all = n + ns + aux.len();
    // Objective: σ / σ_ref, slack penalty, and the control-rate term ρ Σ ((F̂_{k+1} − F̂_k) / (σ_ref g))².
    let mut q = vec![0.0; n_all];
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
    let aux_scale = vec![G * sig_ref; aux.len()];
    Subproblem {
        p: crate::csc::from_triplets(n_all, n_all, pr, pcol, pv),
        q,
        a: crate::csc::from_triplets(rw.m(), n_all, rw.r, rw.c, rw.v),
        b: rw.b,
        cones: rw.cones,
        aux,
        aux_scale,
    }
}

/// The rows of the subproblem at `zb` (module doc, and [`build`]'s doc for the columns).
/// Returns the auxiliary columns' definitions (`Σ w_j z_j`, in the order of their columns after
/// the variables and slacks).
fn constraints<S: RowSink>(
    tr: &Transcription,
    lay: &Layout,
    zb: &[f64],
    seps: &[SepRow<'_>],
    rw: &mut S,
) -> Vec<Vec<(usize, f64)>> {
    let lim = &tr.limits;
    let (na, kk) = (lay.na, lay.k);
    let n = lay.n();
    let ns = seps.len();
    let nt = n + ns;
    let isig = lay.isig();
    let sig_ref = zb[isig].max(1e-6);
    let d = &tr.lg.d;
    let w = &tr.lg.w;
    let mut e: Vec<(usize, f64)> = Vec::with_capacity(kk + 2);
    let end_basis = if tr.level_at_end {
        tr.lg.control_basis(1.0)
    } else {
        Vec::new()
    };
    // Equalities: collocation (eq. 17, the position also at τ_0: E22), quadrature end point
    // (eq. 15-16), initial attitude (E17).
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
        // The position collocated at the start too (E22): `Ṗ(τ_0) = W_0`, `W_0 = 0` (rest). With
        // it `V − Ṗ` (a multiple of the Legendre polynomial P_K, zero at the LG points) vanishes at
        // τ_0 as well, so the position polynomial is the velocity polynomial's integral and the
        // reference flown is the one checked. Eq. 17's row at τ_0, `Σ_m D_0m P_m`, equals
        // `Σ_k L_k(−1) W_k` (Ṗ is the degree-(K−1) interpolant of the W_k, by the LG rows); the
        // latter is the row, its coefficients O(1) where D_0m's grow as K².
        for c in 0..3 {
            e.clear();
            for k in 0..kk {
                e.push((lay.iz(i, k, 3 + c), tr.theta0_basis()[k]));
            }
            rw.row(&e, 0.0);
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
    // The thrust vector's interpolant at each control point (E20) as three auxiliary columns,
    // shared by the thrust and the attitude point at the same τ*.
    let mut aux: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut aux_at: Vec<(usize, u64, usize)> = Vec::new();
    for pc in &tr.extra {
        let (i, tau, basis) = match pc {
            PointConstraint::Control { i, tau, basis, .. } | PointConstraint::Attitude { i, tau, basis, .. } => {
                (*i, *tau, basis)
            }
            _ => continue,
        };
        if aux_at.iter().any(|&(a, t, _)| a == i && t == tau.to_bits()) {
            continue;
        }
        aux_at.push((i, tau.to_bits(), nt + aux.len()));
        for c in 0..3 {
            let def: Vec<(usize, f64)> = (0..kk).map(|k| (lay.iz(i, k, 6 + c), basis[k])).collect();
            e.clear();
            e.push((nt + aux.len(), 1.0));
            e.extend(def.iter().map(|&(j, wgt)| (j, -wgt)));
            rw.aux(&def);
            rw.row(&e, 0.0);
            aux.push(def);
        }
    }
    let aux_col = |i: usize, tau: f64| {
        let g = aux_at
            .iter()
            .find(|&&(a, t, _)| a == i && t == tau.to_bits())
            .map(|&(.., g)| g)
            .expect("every control point has its auxiliary columns");
        [0, 1, 2].map(|c| vec![(g + c, 1.0)])
    };
    rw.cone(ConeKind::Zero, rw.m() - zero_start);
    // Linear inequalities `A z ≤ b`.
    let nn_start = rw.m();
    let att = AttitudeSet::new(lim.tilt, lim.yaw);
    let mut socs: Vec<PointCone> = Vec::new();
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
            // The attitude set (eq. 5, E23): the piece the iterate's thrust vector selects.
            let piece = att.select([zb[fx], zb[fy], zb[fz]]);
            let (rows, disc) = att.rows(piece);
            for a in rows {
                rw.row(&[(fx, a[0]), (fy, a[1]), (fz, a[2])], 0.0);
            }
            if let Some(rho) = disc {
                socs.push(PointCone::Attitude {
                    f: [vec![(fx, 1.0)], vec![(fy, 1.0)], vec![(fz, 1.0)]],
                    rho,
                });
            }
            if lim.thrust_max < 0.0 {
                // ‖F̂‖ ≥ |T_max| σ is nonconvex: linearised like the separation, an inner half-space
                // −n̂·F̂ + |T_max| σ ≤ 0 (n̂·F̂ ≤ ‖F̂‖).
                let fb = [zb[fx], zb[fy], zb[fz]];
                let nb = norm(fb).max(1e-9);
                rw.row(
                    &[
                        (fx, -fb[0] / nb),
                        (fy, -fb[1] / nb),
                        (fz, -fb[2] / nb),
                        (isig, lim.thrust_max.abs()),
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
            PointConstraint::Control { i, tau, limit, .. } => {
                // The thrust at τ* (the convex method's only control point, `comp` 3), within
                // `limit` (the bound, or tighter).
                socs.push(PointCone::Thrust {
                    f: aux_col(*i, *tau),
                    t_max: limit.abs(),
                });
            }
            PointConstraint::Attitude {
                i,
                tau,
                basis,
                yaw,
                margin,
            } => {
                // The attitude at τ* of the F̂ interpolant (eq. 14): the piece its value selects,
                // or the square turned to the plan's yaw there.
                let f = aux_col(*i, *tau);
                let at = |c: usize| (0..kk).map(|k| basis[k] * zb[lay.iz(*i, k, 6 + c)]).sum::<f64>();
                let (rows, disc) = match yaw {
                    Some(psi) => (att.square_at(*psi), None),
                    None => att.rows(att.select([at(0), at(1), at(2)])),
                };
                let disc = disc.map(|rho| rho - margin);
                for mut a in rows {
                    a[2] -= margin;
                    e.clear();
                    for c in 0..3 {
                        e.extend(f[c].iter().map(|&(j, b)| (j, a[c] * b)));
                    }
                    rw.row(&e, 0.0);
                }
                if let Some(rho) = disc {
                    socs.push(PointCone::Attitude { f, rho });
                }
            }
            // Separation points are linearised by the caller into `seps`.
            PointConstraint::Separation { .. } => {}
        }
    }
    rw.cone(ConeKind::NonNeg, rw.m() - nn_start);
    // Second-order cones, `s = b − A z`.
    let s_ref = sig_ref.sqrt();
    let speed_cone = |rw: &mut S, v: f64, wrow: &[(usize, f64)]| {
        // 2 y c ≥ W² with y = v² σ / (2c), c ≈ y at the reference: ‖(W, (y − c)/√2)‖ ≤ (y + c)/√2.
        let cc = v * s_ref / 2f64.sqrt();
        let a = v * v / (2.0 * cc * 2f64.sqrt());
        rw.row(&[(isig, -a)], cc / 2f64.sqrt());
        let neg: Vec<(usize, f64)> = wrow.iter().map(|&(j, x)| (j, -x)).collect();
        rw.row(&neg, 0.0);
        rw.row(&[(isig, -a)], -cc / 2f64.sqrt());
        rw.cone(ConeKind::Soc, 3);
    };
    let thrust_cone = |rw: &mut S, f: [Vec<(usize, f64)>; 3], t_max: f64| {
        rw.row(&[(isig, -t_max)], 0.0);
        for fc in f {
            let neg: Vec<(usize, f64)> = fc.iter().map(|&(j, x)| (j, -x)).collect();
            rw.row(&neg, 0.0);
        }
        rw.cone(ConeKind::Soc, 4);
    };
    for i in 0..na {
        for k in 0..kk {
            for c in 0..3 {
                speed_cone(rw, lim.speed, &[(lay.iz(i, k, 3 + c), 1.0)]);
            }
            thrust_cone(
                rw,
                [
                    vec![(lay.iz(i, k, 6), 1.0)],
                    vec![(lay.iz(i, k, 7), 1.0)],
                    vec![(lay.iz(i, k, 8), 1.0)],
                ],
                lim.thrust_min.abs(),
            );
        }
    }
    let attitude_cone = |rw: &mut S, f: &[Vec<(usize, f64)>; 3], rho: f64| {
        // ‖F̂_h‖ ≤ ρ (−F̂_z).
        let top: Vec<(usize, f64)> = f[2].iter().map(|&(j, x)| (j, rho * x)).collect();
        rw.row(&top, 0.0);
        for fc in &f[..2] {
            let neg: Vec<(usize, f64)> = fc.iter().map(|&(j, x)| (j, -x)).collect();
            rw.row(&neg, 0.0);
        }
        rw.cone(ConeKind::Soc, 3);
    };
    for pcn in socs {
        match pcn {
            PointCone::Speed { i, c, basis, v } => {
                // W at the start is zero (rest), so only the LG nodes enter.
                let wrow: Vec<(usize, f64)> = (1..basis.len()).map(|m| (lay.iz(i, m - 1, 3 + c), basis[m])).collect();
                speed_cone(rw, v, &wrow);
            }
            PointCone::Thrust { f, t_max } => thrust_cone(rw, f, t_max),
            PointCone::Attitude { f, rho } => attitude_cone(rw, &f, rho),
        }
    }
    aux
}

/// A second-order cone on the interpolants (or at a node), assembled after the linear rows.
enum PointCone {
    /// Speed component `c` of airframe `i` at a point with state basis `basis`, within `v`.
    Speed {
        i: usize,
        c: usize,
        basis: Vec<f64>,
        v: f64,
    },
    /// Thrust `‖F̂‖ ≤ t_max σ` of the thrust vector with components `f` (columns and weights).
    Thrust { f: [Vec<(usize, f64)>; 3], t_max: f64 },
    /// Attitude `‖F̂_h‖ ≤ ρ (−F̂_z)` of the thrust vector with components `f`.
    Attitude { f: [Vec<(usize, f64)>; 3], rho: f64 },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convex::layout::from_transcription;
    use crate::lg::LegendreGauss;

    /// The residual sink against the sparse rows it replaced: on three airframes with refinement
    /// points of every kind on each (control and attitude points use auxiliary columns), `residual` at a
    /// point equals `b − A [z; aux(z)]` by the subproblem's CSC matrix to 1e-12 of the largest
    /// term, with the same cones.
    #[test]
    fn the_residual_sink_matches_the_sparse_rows() {
        let mut tr = Transcription::new(
            LegendreGauss::new(10).unwrap(),
            vec![[0.0, 0.0, 0.0], [30.0, 0.0, -5.0], [0.0, 40.0, -2.0]],
            vec![[120.0, 40.0, -10.0], [-50.0, 60.0, -20.0], [80.0, -30.0, -6.0]],
            crate::convex::tests::limits(),
            5.0,
            1e-2,
        );
        for i in 0..3 {
            let points = crate::convex::tests::points_of_every_kind(&tr, i);
            tr.add_points(points);
        }
        let lay = Layout {
            na: tr.airframes(),
            k: tr.lg.k,
        };
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let z = from_transcription(&tr, &x0, &lay);
        let (r, cones) = residual(&tr, &lay, &z, &[]);
        let sp = build(&tr, &lay, &z, &[], 10.0);
        assert_eq!(cones, sp.cones);
        assert!(!sp.aux.is_empty(), "the points use auxiliary columns");
        let zf: Vec<f64> = z.iter().copied().chain(sp.aux_values(&z)).collect();
        let mut reference = sp.b.clone();
        let mut scale = sp.b.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        for (col, x) in zf.iter().enumerate() {
            for k in sp.a.colptr[col]..sp.a.colptr[col + 1] {
                let t = sp.a.nzval[k] * x;
                reference[sp.a.rowval[k]] -= t;
                scale = scale.max(t.abs());
            }
        }
        assert_eq!(r.len(), reference.len());
        for (i, (a, b)) in r.iter().zip(&reference).enumerate() {
            assert!((a - b).abs() <= 1e-12 * scale, "row {i}: {a:e} against {b:e}");
        }
    }
}
