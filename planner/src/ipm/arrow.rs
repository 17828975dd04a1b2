//! The Newton system of a program whose normal matrix is a block arrow: many airframes' coupled
//! subproblem, where [`super::kkt`]'s dense `n × n` storage would cost more than the work.
//!
//! `H_D` (module doc of [`super::kkt`]) of such a program has a dense block per airframe (its
//! force components, `size` of them), `σ`'s row and column (the one variable all airframes
//! share), and after `σ` the separation rows' slacks on the diagonal and a partial round's
//! keep-outs' slacks, each coupled to its airframe's block alone (an attached variable): the
//! shape [`ArrowShape`] names, the storage [`ArrowMatrix`] holds. Ordered variables after `σ`,
//! blocks, `σ`, its Cholesky factor keeps that shape: `√d` for each variable after `σ` (and an
//! attached one's column in its block, whose Schur complement it updates), `L_i` per block, and
//! `σ`'s row. A column of `C = [U Aᵀ]` concerns one or two airframes, `σ` and its own slack, so
//! a row of `Y = L⁻¹ C` is nonzero on those blocks, that slack and `σ` alone ([`Sparse`] rows),
//! and `S = Yᵀ Y + diag(I, 0)` is the rows' overlaps on the blocks they share plus the rank-one
//! term `ρρᵀ` of their entries at `σ`. Up to [`DENSE_S_MAX`] rows `S` is formed that way and
//! factored densely ([`super::dense`]); above, `S₀ = S − ρρᵀ`, nonzero only between rows that
//! share an airframe, by clarabel's QDLDL and `ρ` by Sherman-Morrison.

use super::dense;
use super::kkt::{max_abs, orthant_entries};
use clarabel::algebra::CscMatrix;
use clarabel::qdldl::{QDLDLFactorisation, QDLDLSettingsBuilder};

/// Order of `S` up to which it is formed and factored densely (`k³/3` flops); above, `S₀` by
/// QDLDL and `σ`'s term by Sherman-Morrison (docs/planner.md, stop 34: 2.8-5.1 ms against
/// 334-402 Mflop at N = 40's first subproblem, k ≈ 1000).
const DENSE_S_MAX: usize = 300;
use super::program::{ConeBlocks, ConeProgram, NormalTarget};

/// The block-arrow shape: `blocks` dense blocks of `size` variables from 0, `σ` at
/// `blocks · size`, and diagonal variables after it to `n`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArrowShape {
    /// Number of blocks (airframes).
    pub blocks: usize,
    /// Variables per block.
    pub size: usize,
}

impl ArrowShape {
    /// Index of `σ`.
    pub fn sigma(&self) -> usize {
        self.blocks * self.size
    }
}

/// A symmetric matrix of [`ArrowShape`]: the blocks (row-major, one after the other), `σ`'s row
/// over all `n` variables, and the diagonal after `σ`. Entries written outside the shape are
/// summed (in magnitude) into `outside`, so that a program whose matrix is not an arrow is found
/// rather than factored wrongly.
#[derive(Debug, Clone, Default)]
pub struct ArrowMatrix {
    shape: Option<ArrowShape>,
    n: usize,
    /// The blocks, `blocks · size²`.
    pub b: Vec<f64>,
    /// `σ`'s row (its column is the same; entries written to the column are not kept).
    pub sig: Vec<f64>,
    /// The diagonal after `σ`.
    pub diag: Vec<f64>,
    /// Per variable after `σ`, the block it is attached to (its row there at `att_vals[offset..]`,
    /// `size` entries): a keep-out's slack, coupled to its airframe's block and `σ` alone.
    pub att: Vec<Option<(usize, usize)>>,
    /// The attached variables' rows in their blocks.
    pub att_vals: Vec<f64>,
    /// Sum of the magnitudes written outside the shape.
    pub outside: f64,
}

impl ArrowMatrix {
    /// Zeroed storage of `shape` over `n` variables.
    pub fn reset(&mut self, shape: ArrowShape, n: usize) {
        self.shape = Some(shape);
        self.n = n;
        let (nb, bs) = (shape.blocks, shape.size);
        for (v, len) in [
            (&mut self.b, nb * bs * bs),
            (&mut self.sig, n),
            (&mut self.diag, n - shape.sigma() - 1),
        ] {
            v.clear();
            v.resize(len, 0.0);
        }
        self.att.clear();
        self.att.resize(n - shape.sigma() - 1, None);
        self.att_vals.clear();
        self.outside = 0.0;
    }

    /// The shape.
    pub fn shape(&self) -> ArrowShape {
        self.shape.expect("reset before use")
    }

    /// The values of `other` (of the same shape), its entries outside the shape included.
    pub fn copy_values_from(&mut self, other: &ArrowMatrix) {
        self.b.copy_from_slice(&other.b);
        self.sig.copy_from_slice(&other.sig);
        self.diag.copy_from_slice(&other.diag);
        self.att.clone_from(&other.att);
        self.att_vals.clone_from(&other.att_vals);
        self.outside = other.outside;
    }

    /// `y += H x`.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        let sh = self.shape();
        let (bs, is) = (sh.size, sh.sigma());
        for i in 0..sh.blocks {
            let blk = &self.b[i * bs * bs..(i + 1) * bs * bs];
            let xi = &x[i * bs..(i + 1) * bs];
            for (r, row) in blk.chunks_exact(bs).enumerate() {
                y[i * bs + r] += dense::dot(row, xi);
            }
        }
        for (j, (&h, &xj)) in self.sig.iter().zip(x).enumerate() {
            if j != is {
                y[j] += h * x[is];
            }
            y[is] += h * xj;
        }
        for (t, d) in self.diag.iter().enumerate() {
            y[is + 1 + t] += d * x[is + 1 + t];
            if let Some((b, off)) = self.att[t] {
                let a = &self.att_vals[off..off + bs];
                y[is + 1 + t] += dense::dot(a, &x[b * bs..(b + 1) * bs]);
                for (o, v) in y[b * bs..(b + 1) * bs].iter_mut().zip(a) {
                    *o += v * x[is + 1 + t];
                }
            }
        }
    }
}

impl NormalTarget for ArrowMatrix {
    fn add_row(&mut self, r: usize, c0: usize, w: f64, vals: &[f64]) {
        let is = self.shape().sigma();
        if r == is {
            for (o, a) in self.sig[c0..c0 + vals.len()].iter_mut().zip(vals) {
                *o += w * a;
            }
        } else {
            for (i, a) in vals.iter().enumerate() {
                self.add(r, c0 + i, w * a);
            }
        }
    }

    fn add_block(&mut self, r0: usize, c0: usize, k: usize, v: impl Fn(usize, usize) -> f64) {
        let sh = self.shape();
        let (bs, is) = (sh.size, sh.sigma());
        let one = |a: usize| a + k <= is && a / bs == (a + k - 1) / bs;
        if k > 0 && one(r0) && one(c0) && r0 / bs == c0 / bs {
            // Within one block: its rows directly.
            let base = (r0 / bs) * bs * bs;
            for i in 0..k {
                let row = base + (r0 % bs + i) * bs + c0 % bs;
                for (j, o) in self.b[row..row + k].iter_mut().enumerate() {
                    *o += v(i, j);
                }
            }
        } else {
            for i in 0..k {
                for j in 0..k {
                    self.add(r0 + i, c0 + j, v(i, j));
                }
            }
        }
    }

    #[inline]
    fn add(&mut self, r: usize, c: usize, v: f64) {
        let sh = self.shape();
        let (bs, is) = (sh.size, sh.sigma());
        if r < is && c < is {
            if r / bs == c / bs {
                let i = r / bs;
                self.b[i * bs * bs + (r % bs) * bs + c % bs] += v;
            } else {
                self.outside += v.abs();
            }
        } else if r == is {
            self.sig[c] += v;
        } else if c == is {
            // The mirror of `σ`'s row, written as well by a symmetric program.
        } else if r == c {
            self.diag[r - is - 1] += v;
        } else if r > is && c < is {
            // A variable after `σ` attached to the block of column `c` (its row kept; the
            // mirror below is the same entry).
            let (t, b) = (r - is - 1, c / bs);
            let off = match self.att[t] {
                Some((bb, off)) if bb == b => off,
                Some(_) => {
                    self.outside += v.abs();
                    return;
                }
                None => {
                    let off = self.att_vals.len();
                    self.att_vals.resize(off + bs, 0.0);
                    self.att[t] = Some((b, off));
                    off
                }
            };
            self.att_vals[off + c % bs] += v;
        } else if r < is && c > is {
            // The mirror of an attached variable's row.
        } else {
            self.outside += v.abs();
        }
    }
}

/// A row of `C` or `Y` over the arrow's variables: the blocks it is nonzero on (values in
/// `vals[at..]`, `size` per block), its diagonal entries and its entry at `σ`.
#[derive(Debug, Clone, Default)]
struct Sparse {
    blocks: smallvec::SmallVec<[usize; 2]>,
    at: usize,
    diag: smallvec::SmallVec<[(usize, f64); 1]>,
    sig: f64,
}

/// Block `i`'s factor, `1 / L_ii` and first nonzeros (of [`dense::cholesky`]) in the storage of
/// blocks of `bs` variables.
fn block_factor<'a>(
    l: &'a [f64],
    inv: &'a [f64],
    first: &'a [usize],
    bs: usize,
    i: usize,
) -> (&'a [f64], &'a [f64], &'a [usize]) {
    (
        &l[i * bs * bs..(i + 1) * bs * bs],
        &inv[i * bs..(i + 1) * bs],
        &first[i * bs..(i + 1) * bs],
    )
}

/// Row `d`'s entry on diagonal variable `t` (one of its own).
fn diag_of(d: &[(usize, f64)], t: usize) -> f64 {
    d.iter().find(|e| e.0 == t).map_or(0.0, |e| e.1)
}

/// A factored block-arrow Newton system (module doc), with the rows `C` of its low-rank update
/// and equalities.
#[derive(Debug, Default)]
pub struct ArrowKkt {
    n: usize,
    m: usize,
    p: usize,
    /// `H_D`, unregularised.
    h: ArrowMatrix,
    /// The blocks' factors, `1 / L_ii`, first nonzeros (of [`dense::cholesky`]).
    l: Vec<f64>,
    l_inv: Vec<f64>,
    l_first: Vec<usize>,
    /// `L`'s diagonal after `σ`, and `σ`'s row of `L`: over the blocks, over the diagonal, and
    /// its own entry.
    ld: Vec<f64>,
    gb: Vec<f64>,
    /// An attached variable's column of `L` in its block (`ArrowMatrix::att_vals`' layout).
    ea: Vec<f64>,
    gd: Vec<f64>,
    lss: f64,
    /// `C`'s rows (`U`'s columns, then `Aᵀ`'s) and `Y`'s, the same pattern.
    rows: Vec<Sparse>,
    cv: Vec<f64>,
    yv: Vec<f64>,
    ysig: Vec<f64>,
    ydiag: Vec<smallvec::SmallVec<[(usize, f64); 1]>>,
    /// Per block and per diagonal variable, the rows nonzero on it (increasing).
    by_block: Vec<Vec<usize>>,
    by_diag: Vec<Vec<usize>>,
    /// Above [`DENSE_S_MAX`] rows: `S₀` (without `σ`'s rank-one term) factored by QDLDL, and the
    /// Sherman-Morrison terms `w = S₀⁻¹ ρ`, `γ = 1 + ρᵀ w` (`ρ` = `ysig`).
    s0: Option<QDLDLFactorisation<f64>>,
    s0_pattern: (Vec<usize>, Vec<usize>),
    s0_idx: Vec<usize>,
    sm_w: Vec<f64>,
    sm_gamma: f64,
    /// `S`'s Cholesky factor, `1 / diagonal`, first nonzeros (up to [`DENSE_S_MAX`] rows).
    s: Vec<f64>,
    s_inv: Vec<f64>,
    s_first: Vec<usize>,
    /// A dense row of `n`, zero between uses.
    scratch: Vec<f64>,
    /// The solves' vectors: `S`'s right-hand side, the residual `(e_x, e_y)`, its correction, `−Δy`.
    sv: [Vec<f64>; 6],
}

/// Why [`ArrowKkt::factor`] failed (as [`super::kkt::KktError`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrowError {
    /// The program's normal matrix is not of its arrow shape.
    NotAnArrow,
    /// `H_D` is not positive definite, even regularised.
    NormalMatrix,
    /// `S` is not positive definite.
    Equalities,
}

impl ArrowKkt {
    /// Factors the system of `prog` (shape `shape`) with the cone blocks `d` and relative
    /// regularisation `reg` (as [`super::kkt::Kkt::factor`]).
    pub fn factor<P: ConeProgram>(
        &mut self,
        prog: &P,
        shape: ArrowShape,
        d: &ConeBlocks,
        reg: f64,
        work: &mut Vec<f64>,
    ) -> Result<(), ArrowError> {
        let low = prog.low_rank_rows();
        let w: Vec<f64> = orthant_entries(prog.cones(), d, low).collect();
        let (n, m, p) = (prog.n(), prog.m_eq(), low.len());
        let k = p + m;
        (self.n, self.m, self.p) = (n, m, p);
        let (nb, bs, is) = (shape.blocks, shape.size, shape.sigma());
        let nd = n - is - 1;
        self.h.reset(shape, n);
        prog.normal_arrow(d, &mut self.h, work);
        if !(self.h.outside == 0.0) {
            return Err(ArrowError::NotAnArrow);
        }
        let h = &self.h;
        let dmax = (0..nb * bs)
            .map(|j| h.b[(j / bs) * bs * bs + (j % bs) * (bs + 1)].abs())
            .chain(h.diag.iter().map(|v| v.abs()))
            .chain([h.sig[is].abs()])
            .fold(0.0, f64::max)
            .max(1e-300);
        self.l.resize(nb * bs * bs, 0.0);
        self.l_inv.resize(nb * bs, 0.0);
        self.l_first.resize(nb * bs, 0);
        self.ld.resize(nd, 0.0);
        self.gb.resize(nb * bs, 0.0);
        self.gd.resize(nd, 0.0);
        let mut factored = false;
        self.ea.resize(h.att_vals.len(), 0.0);
        for r in [reg, 1e3 * reg, 1e6 * reg] {
            let add = r * dmax;
            self.l.copy_from_slice(&h.b);
            self.gb.copy_from_slice(&h.sig[..nb * bs]);
            let mut pivot = h.sig[is] + add;
            // The variables after σ first: their square roots, their columns' entries at σ and,
            // for an attached one, in its block, whose Schur complement (and σ's row there) the
            // column updates.
            let mut ok = true;
            for t in 0..nd {
                let dt = h.diag[t] + add;
                if !(dt > 0.0 && dt.is_finite()) {
                    ok = false;
                    break;
                }
                let lt = dt.sqrt();
                self.ld[t] = lt;
                self.gd[t] = h.sig[is + 1 + t] / lt;
                pivot -= self.gd[t] * self.gd[t];
                if let Some((b, off)) = h.att[t] {
                    let e = &mut self.ea[off..off + bs];
                    for (x, a) in e.iter_mut().zip(&h.att_vals[off..off + bs]) {
                        *x = a / lt;
                    }
                    let lb = &mut self.l[b * bs * bs..(b + 1) * bs * bs];
                    for (rr, er) in e.iter().enumerate() {
                        for (x, ec) in lb[rr * bs..rr * bs + rr + 1].iter_mut().zip(&e[..=rr]) {
                            *x -= er * ec;
                        }
                    }
                    let g = self.gd[t];
                    for (x, ec) in self.gb[b * bs..(b + 1) * bs].iter_mut().zip(e.iter()) {
                        *x -= g * ec;
                    }
                }
            }
            if !ok {
                continue;
            }
            for i in 0..nb {
                let li = &mut self.l[i * bs * bs..(i + 1) * bs * bs];
                for j in 0..bs {
                    li[j * bs + j] += add;
                }
                ok &= dense::cholesky(
                    li,
                    bs,
                    &mut self.l_inv[i * bs..(i + 1) * bs],
                    &mut self.l_first[i * bs..(i + 1) * bs],
                );
                if !ok {
                    break;
                }
                let g = &mut self.gb[i * bs..(i + 1) * bs];
                let (li, inv, first) = block_factor(&self.l, &self.l_inv, &self.l_first, bs, i);
                dense::forward(li, bs, inv, first, g);
                pivot -= dense::dot(g, g);
            }
            if ok && pivot > 0.0 && pivot.is_finite() {
                self.lss = pivot.sqrt();
                factored = true;
                break;
            }
        }
        if !factored {
            return Err(ArrowError::NormalMatrix);
        }
        // C's rows, compressed; Y's by the factor.
        self.scratch.clear();
        self.scratch.resize(n, 0.0);
        self.rows.clear();
        self.cv.clear();
        self.ydiag.clear();
        self.ysig.clear();
        self.by_block.iter_mut().for_each(Vec::clear);
        self.by_block.resize(nb, Vec::new());
        self.by_diag.iter_mut().for_each(Vec::clear);
        self.by_diag.resize(nd, Vec::new());
        for a in 0..k {
            let sc = &mut self.scratch;
            // A low-rank column is `w g` (scaled below, on its nonzeros alone).
            let scale = if a < p { w[a] } else { 1.0 };
            if a < p {
                prog.g_row(low[a], sc);
            } else {
                prog.a_row(a - p, sc);
            }
            let mut row = Sparse {
                at: self.cv.len(),
                sig: sc[is] * scale,
                ..Sparse::default()
            };
            for i in 0..nb {
                let seg = &mut sc[i * bs..(i + 1) * bs];
                // Any nonzero (of either sign; −0 counts as zero), as a fold the compiler
                // vectorises: the scan of every row over every block is the factorisation's
                // largest cost outside the factors.
                if seg.iter().fold(0u64, |acc, v| acc | (v.to_bits() << 1)) != 0 {
                    row.blocks.push(i);
                    self.cv.extend(seg.iter().map(|v| v * scale));
                    seg.iter_mut().for_each(|v| *v = 0.0);
                    self.by_block[i].push(a);
                }
            }
            for t in 0..nd {
                let v = sc[is + 1 + t];
                if v != 0.0 {
                    if self.h.att[t].is_some() {
                        // A row of C on an attached variable: not the shape this factor solves.
                        return Err(ArrowError::NotAnArrow);
                    }
                    row.diag.push((t, v * scale));
                    self.by_diag[t].push(a);
                    sc[is + 1 + t] = 0.0;
                }
            }
            sc[is] = 0.0;
            self.rows.push(row);
        }
        self.yv.clear();
        self.yv.extend_from_slice(&self.cv);
        for row in &self.rows {
            let mut ysig = row.sig;
            for (b, &i) in row.blocks.iter().enumerate() {
                let y = &mut self.yv[row.at + b * bs..row.at + (b + 1) * bs];
                let (li, inv, first) = block_factor(&self.l, &self.l_inv, &self.l_first, bs, i);
                dense::forward(li, bs, inv, first, y);
                ysig -= dense::dot(&self.gb[i * bs..(i + 1) * bs], y);
            }
            let yd: smallvec::SmallVec<[(usize, f64); 1]> =
                row.diag.iter().map(|&(t, v)| (t, v / self.ld[t])).collect();
            for &(t, y) in &yd {
                ysig -= self.gd[t] * y;
            }
            self.ysig.push(ysig / self.lss);
            self.ydiag.push(yd);
        }
        if k > DENSE_S_MAX {
            return self.factor_s0(k);
        }
        self.s0 = None;
        // S = Yᵀ Y + diag(I, 0): the overlaps on shared blocks and diagonal entries, and σ's
        // rank-one term, in the lower triangle.
        self.s.clear();
        self.s.resize(k * k, 0.0);
        for a in 0..k {
            for b in 0..=a {
                self.s[a * k + b] = self.ysig[a] * self.ysig[b];
            }
            if a < p {
                self.s[a * k + a] += 1.0;
            }
        }
        let mut s = std::mem::take(&mut self.s);
        self.overlaps(|a, b, v| s[a * k + b] += v);
        self.s = s;
        self.s_inv.resize(k, 0.0);
        self.s_first.resize(k, 0);
        if k > 0 && !dense::cholesky(&mut self.s, k, &mut self.s_inv, &mut self.s_first) {
            return Err(ArrowError::Equalities);
        }
        Ok(())
    }

    /// `f(a, b, Σ y_a y_b)` over the pairs `b ≤ a` of rows that share a block (once per block) or
    /// a diagonal variable: `S₀`'s terms but the identity.
    fn overlaps(&self, mut f: impl FnMut(usize, usize, f64)) {
        for (i, rows) in self.by_block.iter().enumerate() {
            for (x, &a) in rows.iter().enumerate() {
                let ya = self.block_of(a, i);
                for &b in &rows[..=x] {
                    f(a, b, dense::dot(ya, self.block_of(b, i)));
                }
            }
        }
        for (t, rows) in self.by_diag.iter().enumerate() {
            for (x, &a) in rows.iter().enumerate() {
                let ya = diag_of(&self.ydiag[a], t);
                for &b in &rows[..=x] {
                    f(a, b, ya * diag_of(&self.ydiag[b], t));
                }
            }
        }
    }

    /// `S₀ = S − ρ ρᵀ` factored by QDLDL (its upper triangle by columns: column `a` holds the rows
    /// `b ≤ a` that share a block or a diagonal variable with `a`), and the Sherman-Morrison terms.
    fn factor_s0(&mut self, k: usize) -> Result<(), ArrowError> {
        let p = self.p;
        let mut cols: Vec<Vec<(usize, f64)>> = vec![Vec::new(); k];
        self.overlaps(|a, b, v| cols[a].push((b, v)));
        let (mut colptr, mut rowval, mut nzval) = (Vec::with_capacity(k + 1), Vec::new(), Vec::new());
        colptr.push(0);
        for (a, col) in cols.iter_mut().enumerate() {
            col.push((a, if a < p { 1.0 } else { 0.0 }));
            col.sort_by_key(|e| e.0);
            let mut last = usize::MAX;
            for &(b, v) in col.iter() {
                if b == last {
                    *nzval.last_mut().expect("an entry") += v;
                } else {
                    rowval.push(b);
                    nzval.push(v);
                    last = b;
                }
            }
            colptr.push(rowval.len());
        }
        // The pattern is the rows' blocks, the same at every iteration of a solve: the symbolic
        // factorisation (AMD ordering, elimination tree) once, then new values.
        let same = self.s0.is_some() && self.s0_pattern.0 == colptr && self.s0_pattern.1 == rowval;
        // The factor leaves `self.s0` until it has passed its checks: a failed one leaves none,
        // so that a later pattern is never matched against a factor of another.
        let previous = self.s0.take();
        let mut f = if let (true, Some(mut f)) = (same, previous) {
            if self.s0_idx.len() != nzval.len() {
                self.s0_idx = (0..nzval.len()).collect();
            }
            f.update_values(&self.s0_idx, &nzval);
            if f.refactor().is_err() {
                return Err(ArrowError::Equalities);
            }
            f
        } else {
            let m = CscMatrix::new(k, k, colptr.clone(), rowval.clone(), nzval);
            let settings = QDLDLSettingsBuilder::default()
                .regularize_enable(false)
                .build()
                .expect("settings");
            let Ok(f) = QDLDLFactorisation::new(&m, Some(settings)) else {
                return Err(ArrowError::Equalities);
            };
            self.s0_pattern = (colptr, rowval);
            f
        };
        if f.D.iter().any(|d| !(*d > 0.0 && d.is_finite())) {
            return Err(ArrowError::Equalities);
        }
        self.sm_w.clear();
        self.sm_w.extend_from_slice(&self.ysig);
        f.solve(&mut self.sm_w);
        self.sm_gamma = 1.0 + dense::dot(&self.ysig, &self.sm_w);
        if !(self.sm_gamma.is_finite() && self.sm_gamma > 0.0) {
            return Err(ArrowError::Equalities);
        }
        self.s0 = Some(f);
        Ok(())
    }

    /// Row `a`'s values of `Y` on block `i` (one of its blocks).
    fn block_of(&self, a: usize, i: usize) -> &[f64] {
        let bs = self.h.shape().size;
        let row = &self.rows[a];
        let b = row.blocks.iter().position(|&x| x == i).expect("a block of the row");
        &self.yv[row.at + b * bs..row.at + (b + 1) * bs]
    }

    /// `u ← L⁻¹ u`: the variables after `σ`, the blocks, `σ`.
    fn forward(&self, u: &mut [f64]) {
        let sh = self.h.shape();
        let (bs, is) = (sh.size, sh.sigma());
        let mut us = u[is];
        for (t, (l, g)) in self.ld.iter().zip(&self.gd).enumerate() {
            let ut = u[is + 1 + t] / l;
            u[is + 1 + t] = ut;
            us -= g * ut;
            if let Some((b, off)) = self.h.att[t] {
                for (x, e) in u[b * bs..(b + 1) * bs].iter_mut().zip(&self.ea[off..off + bs]) {
                    *x -= e * ut;
                }
            }
        }
        for i in 0..sh.blocks {
            let ui = &mut u[i * bs..(i + 1) * bs];
            let (li, inv, first) = block_factor(&self.l, &self.l_inv, &self.l_first, bs, i);
            dense::forward(li, bs, inv, first, ui);
            us -= dense::dot(&self.gb[i * bs..(i + 1) * bs], ui);
        }
        u[is] = us / self.lss;
    }

    /// `u ← L⁻ᵀ u`: `σ`, the blocks, the variables after `σ`.
    fn backward(&self, u: &mut [f64]) {
        let sh = self.h.shape();
        let (bs, is) = (sh.size, sh.sigma());
        u[is] /= self.lss;
        let xs = u[is];
        for i in 0..sh.blocks {
            let ui = &mut u[i * bs..(i + 1) * bs];
            for (x, g) in ui.iter_mut().zip(&self.gb[i * bs..(i + 1) * bs]) {
                *x -= g * xs;
            }
            let (li, inv, first) = block_factor(&self.l, &self.l_inv, &self.l_first, bs, i);
            dense::backward(li, bs, inv, first, ui);
        }
        for (t, (l, g)) in self.ld.iter().zip(&self.gd).enumerate() {
            let mut v = u[is + 1 + t] - g * xs;
            if let Some((b, off)) = self.h.att[t] {
                v -= dense::dot(&self.ea[off..off + bs], &u[b * bs..(b + 1) * bs]);
            }
            u[is + 1 + t] = v / l;
        }
    }

    /// `Y`'s row `a` (or `C`'s, with `vals` its values) dotted with `u`.
    fn row_dot(&self, a: usize, vals: &[f64], sig: f64, diag: &[(usize, f64)], u: &[f64]) -> f64 {
        let sh = self.h.shape();
        let (bs, is) = (sh.size, sh.sigma());
        let row = &self.rows[a];
        let mut t = sig * u[is];
        for (b, &i) in row.blocks.iter().enumerate() {
            t += dense::dot(&vals[row.at + b * bs..row.at + (b + 1) * bs], &u[i * bs..(i + 1) * bs]);
        }
        for &(j, v) in diag {
            t += v * u[is + 1 + j];
        }
        t
    }

    /// `u −= c · row a` (of `Y`, or of `C` with `vals`).
    fn row_axpy(&self, a: usize, c: f64, vals: &[f64], sig: f64, diag: &[(usize, f64)], u: &mut [f64]) {
        let sh = self.h.shape();
        let (bs, is) = (sh.size, sh.sigma());
        let row = &self.rows[a];
        u[is] -= c * sig;
        for (b, &i) in row.blocks.iter().enumerate() {
            for (x, v) in u[i * bs..(i + 1) * bs]
                .iter_mut()
                .zip(&vals[row.at + b * bs..row.at + (b + 1) * bs])
            {
                *x -= c * v;
            }
        }
        for &(j, v) in diag {
            u[is + 1 + j] -= c * v;
        }
    }

    /// `t ← S⁻¹ t`.
    fn s_solve(&mut self, t: &mut [f64]) {
        match &mut self.s0 {
            Some(f) => {
                f.solve(t);
                let c = dense::dot(&self.ysig, t) / self.sm_gamma;
                for (x, w) in t.iter_mut().zip(&self.sm_w) {
                    *x -= c * w;
                }
            }
            None => {
                let k = t.len();
                dense::forward(&self.s, k, &self.s_inv, &self.s_first, t);
                dense::backward(&self.s, k, &self.s_inv, &self.s_first, t);
            }
        }
    }

    /// One solve with the factorisation ([`super::kkt`]'s, on this storage).
    fn solve_once(&mut self, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64], t: &mut [f64]) {
        let (p, k) = (self.p, self.p + self.m);
        dx.copy_from_slice(rx);
        self.forward(dx);
        if k > 0 {
            for (a, ta) in t.iter_mut().enumerate() {
                let yu = self.row_dot(a, &self.yv, self.ysig[a], &self.ydiag[a], dx);
                *ta = if a < p { yu } else { yu - ry[a - p] };
            }
            self.s_solve(t);
            for (a, &ta) in t.iter().enumerate() {
                self.row_axpy(a, ta, &self.yv, self.ysig[a], &self.ydiag[a], dx);
            }
            dy.copy_from_slice(&t[p..]);
        }
        self.backward(dx);
    }

    /// Solves for `(Δx, Δy)`, refined at most `steps` times against the unregularised system while
    /// the residual exceeds `tol` relative to the right-hand side (as [`super::kkt::Kkt::solve`],
    /// which asks for two); returns that relative residual, the last one computed.
    pub fn solve<P: ConeProgram>(
        &mut self,
        prog: &P,
        rx: &[f64],
        ry: &[f64],
        dx: &mut [f64],
        dy: &mut [f64],
        (tol, steps): (f64, usize),
    ) -> f64 {
        let (n, m, k) = (self.n, self.m, self.p + self.m);
        let mut sv = std::mem::take(&mut self.sv);
        let [t, ex, ey, cx, cy, neg_dy] = &mut sv;
        for (v, len) in [
            (&mut *t, k),
            (&mut *ex, n),
            (&mut *ey, m),
            (&mut *cx, n),
            (&mut *cy, m),
            (&mut *neg_dy, m),
        ] {
            v.resize(len, 0.0);
        }
        self.solve_once(rx, ry, dx, dy, t);
        let scale = max_abs(rx).max(max_abs(ry));
        let mut residual = f64::NAN;
        for step in 0..=steps {
            ex.iter_mut().for_each(|v| *v = 0.0);
            self.h.mul_add(dx, ex);
            for a in 0..self.p {
                let row = &self.rows[a];
                let tc = self.row_dot(a, &self.cv, row.sig, &row.diag, dx);
                self.row_axpy(a, -tc, &self.cv, row.sig, &row.diag, ex);
            }
            for (e, r) in ex.iter_mut().zip(rx) {
                *e = r - *e;
            }
            for (o, v) in neg_dy.iter_mut().zip(dy.iter()) {
                *o = -v;
            }
            prog.at_mul(neg_dy, ex);
            prog.a_mul(dx, ey);
            for (e, r) in ey.iter_mut().zip(ry) {
                *e = r - *e;
            }
            residual = max_abs(ex).max(max_abs(ey)) / scale;
            if !(residual > tol) || step == steps {
                break;
            }
            self.solve_once(ex, ey, cx, cy, t);
            for (x, c) in dx.iter_mut().zip(cx.iter()) {
                *x += c;
            }
            for (y, c) in dy.iter_mut().zip(cy.iter()) {
                *y += c;
            }
        }
        self.sv = sv;
        residual
    }
}
