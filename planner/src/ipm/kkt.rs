//! The Newton system of the interior-point method, reduced to the normal matrix
//! `H = P + Gᵀ W⁻² G` and the equalities:
//!
//! `[H Aᵀ; A 0] [Δx; Δy] = [r_x; r_y]`
//!
//! `H = H_D + U Uᵀ`: `H_D` from [`ConeProgram::normal_matrix`], and one column `uᵣ = W⁻¹ᵣ gᵣ` of
//! `U` per row `r` the program names low-rank ([`ConeProgram::low_rank_rows`]: the separation
//! rows between airframes, without which `H_D` keeps the airframes' blocks apart). With
//! `Δv = Uᵀ Δx` as unknowns beside `Δy`, and `C = [U Aᵀ]`, the system is
//! `(Cᵀ H_D⁻¹ C + diag(I, 0)) (Δv, Δy) = Cᵀ H_D⁻¹ r_x − (0, r_y)`, `Δx = H_D⁻¹ (r_x − C (Δv, Δy))`,
//! solved by a Cholesky factorisation `H_D = L Lᵀ` (regularised by a small multiple of its
//! diagonal, only as much as it needs) and one of `S = Yᵀ Y + diag(I, 0)` with `Y = L⁻¹ C`:
//! with `u = L⁻¹ r_x`, `(Δv, Δy) = S⁻¹ (Yᵀ u − (0, r_y))` and `Δx = L⁻ᵀ (u − Y (Δv, Δy))`. Both
//! are dense ([`super::dense`]), on the envelope of `H_D` (block-diagonal over the airframes of a
//! coupled program but for `σ` and the slacks, which come last); `Y`'s rows are kept as the runs
//! where they are nonzero (a column of `C` concerns one or two airframes, and `σ`), so that `S`
//! costs the overlaps of those alone and not the square of the airframes. Up to two steps of iterative
//! refinement against the unregularised `H` recover the accuracy that an ill-conditioned `H`
//! (near the optimum, `W⁻²` spans many orders of magnitude) and the regularisation lose, where
//! they lost it. A program whose normal matrix is a block arrow ([`ConeProgram::arrow`]) is
//! factored by [`super::arrow`] instead, whose storage grows with the airframes, not with the
//! square of the variables.

use super::arrow::{ArrowError, ArrowKkt};
use super::cones::Cone;
use super::dense;
use super::program::{ConeBlocks, ConeProgram};

/// The residual, relative to the right-hand side (largest entries), below which a solve is not
/// refined: three in four solves on paper10 are already there, and refining those changed neither
/// the iterations nor the sweep's t_f (docs/planner.md).
pub const REFINE_TOL: f64 = 1e-10;

/// The largest magnitude in `v`.
pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

/// Why the Newton system could not be factored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KktError {
    /// The normal matrix is not positive definite (even regularised).
    NormalMatrix,
    /// The equalities' Schur complement is not positive definite (dependent equalities).
    Equalities,
}

/// Buffers of [`Kkt::factor`] kept between the factorisations of one solve: the scratch space of
/// [`ConeProgram::normal_matrix`], and the previous factorisation, whose storage the next one
/// reuses.
#[derive(Default)]
pub struct KktBuffers {
    work: Vec<f64>,
    spare: Option<Kkt>,
}

/// The vectors of [`Kkt::solve`]: the residual `(e_x, e_y)`, its correction `(c_x, c_y)`, `−Δy`,
/// and the Schur complement's right-hand side `t`.
#[derive(Debug, Default)]
struct SolveScratch {
    ex: Vec<f64>,
    ey: Vec<f64>,
    cx: Vec<f64>,
    cy: Vec<f64>,
    neg_dy: Vec<f64>,
    t: Vec<f64>,
}

/// A factored Newton system.
#[derive(Default)]
pub struct Kkt {
    n: usize,
    /// Equalities, and low-rank columns of `U`.
    m: usize,
    p: usize,
    /// `H_D`, unregularised, row-major.
    hm: Vec<f64>,
    /// `L` (row-major, lower triangle), `1 / L_ii`, and each row's first nonzero column.
    l: Vec<f64>,
    l_inv_diag: Vec<f64>,
    l_first: Vec<usize>,
    /// `U`'s columns as rows (`p × n`).
    u: Vec<f64>,
    /// `Y = L⁻¹ C` by columns: row `k` holds `L⁻¹ c_k` (`(p + m) × n`), nonzero in its runs
    /// `y_runs[y_run_at[k]..y_run_at[k + 1]]`: a row of `Y` is nonzero on the blocks of the
    /// airframes its column concerns, on `σ` and its own slack after them and on the keep-outs'
    /// slacks (whose rows in `H_D` reach back to `σ`), so `S`'s entries and the solves' products
    /// run over those alone.
    y: Vec<f64>,
    y_runs: Vec<(usize, usize)>,
    y_run_at: Vec<usize>,
    /// The Cholesky factor `L_S` of `S` (`(p + m)²`, lower), `1 / diagonal`, first nonzeros.
    s: Vec<f64>,
    s_inv_diag: Vec<f64>,
    s_first: Vec<usize>,
    sc: SolveScratch,
    /// The block-arrow system of a program that has the shape ([`ConeProgram::arrow`]), in place
    /// of the dense one; its storage kept between factorisations like the rest.
    arrow: Option<Box<ArrowKkt>>,
    use_arrow: bool,
}

/// The orthant entries of `d` (one per row of an orthant) at the rows `rows` (increasing) of the
/// program whose cones are `cones`.
pub(super) fn orthant_entries<'a>(
    cones: &'a [Cone],
    d: &'a ConeBlocks,
    rows: &'a [usize],
) -> impl Iterator<Item = f64> + 'a {
    let (mut c, mut r0) = (0, 0);
    rows.iter().map(move |&r| {
        while r >= r0 + cones[c].dim() {
            r0 += cones[c].dim();
            c += 1;
        }
        debug_assert!(
            matches!(cones[c], Cone::NonNegative(_)),
            "a low-rank row lies in an orthant"
        );
        d.block(c, cones[c])[r - r0]
    })
}

/// Zeros between two nonzero entries below which they stay in one run of `Y`'s row
/// ([`dense::nonzero_runs`]; a dot product over a few zeros costs less than a run's bookkeeping).
const RUN_GAP: usize = 8;

/// Variables from which `Y`'s rows are solved skipping the rows they do not reach and kept as
/// runs of nonzeros (below, as one span from the first nonzero to the last): the programs of one or two airframes at K = 20 (61 and 125 variables) have short,
/// nearly dense rows, where the bookkeeping costs more than it skips (1 % of paper10's
/// instructions); a coupled program's rows span many airframes' blocks of zeros.
const RUNS_FROM: usize = 160;

/// The intersections of two increasing lists of disjoint runs.
fn overlaps<'a>(a: &'a [(usize, usize)], b: &'a [(usize, usize)]) -> impl Iterator<Item = (usize, usize)> + 'a {
    let (mut i, mut j) = (0, 0);
    std::iter::from_fn(move || {
        while i < a.len() && j < b.len() {
            let (lo, hi) = (a[i].0.max(b[j].0), a[i].1.min(b[j].1));
            if a[i].1 <= b[j].1 {
                i += 1;
            } else {
                j += 1;
            }
            if lo < hi {
                return Some((lo, hi));
            }
        }
        None
    })
}

impl Kkt {
    /// Factors the system of `prog` with the cone blocks `d` (`W⁻²` per cone); `reg` is the
    /// relative regularisation of `H`'s diagonal. The previous factorisation's storage moves from
    /// `buf` into the result; [`Kkt::recycle`] gives it back.
    pub fn factor<P: ConeProgram>(prog: &P, d: &ConeBlocks, reg: f64, buf: &mut KktBuffers) -> Result<Self, KktError> {
        let (n, m) = (prog.n(), prog.m_eq());
        let p = prog.low_rank_rows().len();
        let k = p + m;
        let mut me = buf.spare.take().unwrap_or_default();
        (me.n, me.m, me.p) = (n, m, p);
        me.use_arrow = false;
        if let Some(shape) = prog.arrow() {
            let ak = me.arrow.get_or_insert_with(Default::default);
            let out = ak.factor(prog, shape, d, reg, &mut buf.work);
            return match out {
                Ok(()) => {
                    me.use_arrow = true;
                    Ok(me)
                }
                Err(e) => {
                    buf.spare = Some(me);
                    Err(match e {
                        ArrowError::NotAnArrow | ArrowError::NormalMatrix => KktError::NormalMatrix,
                        ArrowError::Equalities => KktError::Equalities,
                    })
                }
            };
        }
        let Kkt {
            hm,
            l,
            l_inv_diag,
            l_first,
            u,
            y,
            y_runs,
            y_run_at,
            s,
            s_inv_diag,
            s_first,
            sc,
            ..
        } = &mut me;
        hm.resize(n * n, 0.0);
        prog.normal_matrix(d, hm, &mut buf.work);
        let dmax = (0..n).map(|j| hm[j * n + j].abs()).fold(0.0, f64::max).max(1e-300);
        // The smallest regularisation that factors: near the optimum `H`'s diagonal spans many
        // orders of magnitude, and a regularisation relative to its largest entry would swamp the
        // directions only `P` (the proximal term) holds.
        l.resize(n * n, 0.0);
        l_inv_diag.resize(n, 0.0);
        l_first.resize(n, 0);
        let mut factored = false;
        for r in [reg, 1e3 * reg, 1e6 * reg] {
            // The lower triangle: the factorisation neither reads nor writes the upper one.
            for (lr, hr) in l
                .chunks_exact_mut(n)
                .zip(hm.chunks_exact(n))
                .enumerate()
                .map(|(i, (lr, hr))| (&mut lr[..=i], &hr[..=i]))
            {
                lr.copy_from_slice(hr);
            }
            for j in 0..n {
                l[j * n + j] += r * dmax;
            }
            if dense::cholesky(l, n, l_inv_diag, l_first) {
                factored = true;
                break;
            }
        }
        if !factored {
            buf.spare = Some(me);
            return Err(KktError::NormalMatrix);
        }
        // The columns of C: U's (W⁻¹ᵣ gᵣ), then Aᵀ's (a_r = Aᵀ e_r).
        let low = prog.low_rank_rows();
        u.clear();
        u.resize(p * n, 0.0);
        for ((col, &r), w) in u
            .chunks_exact_mut(n)
            .zip(low)
            .zip(orthant_entries(prog.cones(), d, low))
        {
            prog.g_row(r, col);
            col.iter_mut().for_each(|v| *v *= w);
        }
        y.clear();
        y.resize(k * n, 0.0);
        y[..p * n].copy_from_slice(u);
        for r in 0..m {
            prog.a_row(r, &mut y[(p + r) * n..(p + r + 1) * n]);
        }
        y_runs.clear();
        y_run_at.clear();
        let sparse = n >= RUNS_FROM;
        let gap = if sparse { RUN_GAP } else { n };
        for row in y.chunks_exact_mut(n) {
            dense::forward_skipping(l, n, l_inv_diag, l_first, row, sparse);
            y_run_at.push(y_runs.len());
            y_runs.extend(dense::nonzero_runs(row, gap));
        }
        y_run_at.push(y_runs.len());
        s.clear();
        s.resize(k * k, 0.0);
        s_inv_diag.resize(k, 0.0);
        s_first.resize(k, 0);
        for a in 0..k {
            let ra = &y_runs[y_run_at[a]..y_run_at[a + 1]];
            for b in 0..=a {
                let rb = &y_runs[y_run_at[b]..y_run_at[b + 1]];
                let (ya, yb) = (&y[a * n..(a + 1) * n], &y[b * n..(b + 1) * n]);
                s[a * k + b] = overlaps(ra, rb).fold(0.0, |t, (lo, hi)| t + dense::dot(&ya[lo..hi], &yb[lo..hi]));
            }
            if a < p {
                s[a * k + a] += 1.0;
            }
        }
        if k > 0 && !dense::cholesky(s, k, s_inv_diag, s_first) {
            buf.spare = Some(me);
            return Err(KktError::Equalities);
        }
        for (v, len) in [
            (&mut sc.ex, n),
            (&mut sc.ey, m),
            (&mut sc.cx, n),
            (&mut sc.cy, m),
            (&mut sc.neg_dy, m),
            (&mut sc.t, k),
        ] {
            v.resize(len, 0.0);
        }
        Ok(me)
    }

    /// Gives the storage back to `buf` for the next factorisation.
    pub fn recycle(self, buf: &mut KktBuffers) {
        buf.spare = Some(self);
    }

    /// Solves for `(Δx, Δy)` given `(r_x, r_y)`, refined (at most twice) while the residual
    /// exceeds [`REFINE_TOL`] relative to the right-hand side.
    pub fn solve<P: ConeProgram>(&mut self, prog: &P, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        if self.use_arrow {
            let ak = self.arrow.as_mut().expect("factored as an arrow");
            ak.solve(prog, rx, ry, dx, dy, (REFINE_TOL, 2));
            return;
        }
        let mut sc = std::mem::take(&mut self.sc);
        self.solve_once(rx, ry, dx, dy, &mut sc.t);
        let (n, m) = (self.n, self.m);
        let SolveScratch {
            ex,
            ey,
            cx,
            cy,
            neg_dy,
            t,
        } = &mut sc;
        let scale = max_abs(rx).max(max_abs(ry));
        for _ in 0..2 {
            // Residual of [H Aᵀ; A 0] [dx; dy] = [r_x; r_y].
            for r in 0..n {
                ex[r] = rx[r] - dense::dot(&self.hm[r * n..(r + 1) * n], dx);
            }
            for col in self.u.chunks_exact(n) {
                let tc = dense::dot(col, dx);
                for (e, c) in ex.iter_mut().zip(col) {
                    *e -= tc * c;
                }
            }
            for (o, v) in neg_dy.iter_mut().zip(dy.iter()) {
                *o = -v;
            }
            prog.at_mul(neg_dy, ex);
            prog.a_mul(dx, ey);
            for (e, r) in ey.iter_mut().zip(ry) {
                *e = r - *e;
            }
            if max_abs(ex).max(max_abs(ey)) <= REFINE_TOL * scale {
                break;
            }
            self.solve_once(ex, ey, cx, cy, t);
            for j in 0..n {
                dx[j] += cx[j];
            }
            for j in 0..m {
                dy[j] += cy[j];
            }
        }
        self.sc = sc;
    }

    /// The nonzero runs of `Y`'s row `a`.
    fn runs_of(&self, a: usize) -> &[(usize, usize)] {
        &self.y_runs[self.y_run_at[a]..self.y_run_at[a + 1]]
    }

    /// One solve with the factorisation (module doc).
    fn solve_once(&self, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64], t: &mut [f64]) {
        let (n, p, k) = (self.n, self.p, self.p + self.m);
        let u = &mut dx[..n];
        u.copy_from_slice(rx);
        dense::forward(&self.l, n, &self.l_inv_diag, &self.l_first, u);
        if k > 0 {
            // (Δv, Δy) = S⁻¹ (Yᵀ u − (0, r_y)), S⁻¹ = L_S⁻ᵀ L_S⁻¹.
            for (a, ta) in t.iter_mut().enumerate() {
                let ya = &self.y[a * n..(a + 1) * n];
                let yu = self
                    .runs_of(a)
                    .iter()
                    .fold(0.0, |acc, &(lo, hi)| acc + dense::dot(&ya[lo..hi], &u[lo..hi]));
                *ta = if a < p { yu } else { yu - ry[a - p] };
            }
            dense::forward(&self.s, k, &self.s_inv_diag, &self.s_first, t);
            dense::backward(&self.s, k, &self.s_inv_diag, &self.s_first, t);
            for (a, ta) in t.iter().enumerate() {
                for &(lo, hi) in self.runs_of(a) {
                    for (uj, yj) in u[lo..hi].iter_mut().zip(&self.y[a * n + lo..a * n + hi]) {
                        *uj -= ta * yj;
                    }
                }
            }
            dy.copy_from_slice(&t[p..]);
        }
        dense::backward(&self.l, n, &self.l_inv_diag, &self.l_first, u);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs cover every nonzero entry, merge across gaps shorter than `RUN_GAP` and not across
    /// longer ones (with a gap of 1, only adjacent entries; with the row's length, one span);
    /// their overlaps are exactly the entries both lists cover.
    #[test]
    fn runs_cover_the_nonzeros_and_overlaps_intersect_them() {
        let mut row = vec![0.0; 60];
        for j in [3, 4, 9, 30, 31, 59] {
            row[j] = 1.0;
        }
        let r: Vec<_> = dense::nonzero_runs(&row, RUN_GAP).collect();
        assert_eq!(r, [(3, 10), (30, 32), (59, 60)]);
        let exact: Vec<_> = dense::nonzero_runs(&row, 1).collect();
        assert_eq!(exact, [(3, 5), (9, 10), (30, 32), (59, 60)]);
        assert_eq!(dense::nonzero_runs(&row, 60).collect::<Vec<_>>(), [(3, 60)]);
        assert_eq!(dense::nonzero_runs(&[0.0; 5], RUN_GAP).count(), 0);
        let other = [(0, 4), (8, 31), (40, 60)];
        let o: Vec<_> = overlaps(&r, &other).collect();
        assert_eq!(o, [(3, 4), (8, 10), (30, 31), (59, 60)]);
        for j in 0..60 {
            let inside = |l: &[(usize, usize)]| l.iter().any(|&(a, b)| a <= j && j < b);
            assert_eq!(inside(&o), inside(&r) && inside(&other), "entry {j}");
        }
    }
}
