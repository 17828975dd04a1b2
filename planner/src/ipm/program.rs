//! The problem the interior-point method solves, as a small trait its users implement with the
//! structure they have, and a general sparse implementation.
//!
//! `min ½ xᵀ P x + qᵀ x` s.t. `A x = b`, `G x + s = h`, `s ∈ K` (`K` the product of
//! [`Cone`]s in row order of `G`).

use super::arrow::{ArrowMatrix, ArrowShape};
use super::cones::Cone;

/// Where a program writes its normal matrix: the dense `n × n` rows of [`Dense`] or the block
/// arrow of [`ArrowMatrix`]. Entries are added one by one, both triangles.
pub trait NormalTarget {
    /// Adds `v` at `(r, c)`.
    fn add(&mut self, r: usize, c: usize, v: f64);
    /// Adds `w · vals` along row `r` from column `c0`.
    fn add_row(&mut self, r: usize, c0: usize, w: f64, vals: &[f64]) {
        for (i, a) in vals.iter().enumerate() {
            self.add(r, c0 + i, w * a);
        }
    }
    /// Adds `v(i, j)` at `(r0 + i, c0 + j)` for `i, j < k`, row by row.
    fn add_block(&mut self, r0: usize, c0: usize, k: usize, v: impl Fn(usize, usize) -> f64)
    where
        Self: Sized,
    {
        for i in 0..k {
            for j in 0..k {
                self.add(r0 + i, c0 + j, v(i, j));
            }
        }
    }
}

/// The dense normal matrix, row-major `n × n`.
pub struct Dense<'a> {
    /// The entries.
    pub hm: &'a mut [f64],
    /// Its order.
    pub n: usize,
}

impl NormalTarget for Dense<'_> {
    #[inline(always)]
    fn add(&mut self, r: usize, c: usize, v: f64) {
        self.hm[r * self.n + c] += v;
    }

    #[inline(always)]
    fn add_row(&mut self, r: usize, c0: usize, w: f64, vals: &[f64]) {
        let at = r * self.n + c0;
        for (o, a) in self.hm[at..at + vals.len()].iter_mut().zip(vals) {
            *o += w * a;
        }
    }

    #[inline(always)]
    fn add_block(&mut self, r0: usize, c0: usize, k: usize, v: impl Fn(usize, usize) -> f64) {
        for i in 0..k {
            let at = (r0 + i) * self.n + c0;
            for (j, o) in self.hm[at..at + k].iter_mut().enumerate() {
                *o += v(i, j);
            }
        }
    }
}

/// One matrix per cone, in cone order: its diagonal (`d` entries) for an orthant, the dense
/// row-major `d × d` block for a second-order cone.
#[derive(Debug, Clone, Default)]
pub struct ConeBlocks {
    /// All blocks, one after the other.
    pub data: Vec<f64>,
    /// Where each block starts in `data`.
    pub offsets: Vec<usize>,
}

impl ConeBlocks {
    /// Blocks for `cones`, zeroed.
    pub fn for_cones(cones: &[Cone]) -> Self {
        let mut offsets = Vec::with_capacity(cones.len());
        let mut at = 0;
        for c in cones {
            offsets.push(at);
            at += Self::len(*c);
        }
        Self {
            data: vec![0.0; at],
            offsets,
        }
    }

    /// Entries stored for `cone`.
    pub fn len(cone: Cone) -> usize {
        match cone {
            Cone::NonNegative(d) => d,
            Cone::SecondOrder(d) => d * d,
        }
    }

    /// Block `c` (of `cone`).
    pub fn block(&self, c: usize, cone: Cone) -> &[f64] {
        &self.data[self.offsets[c]..self.offsets[c] + Self::len(cone)]
    }

    /// Block `c` (of `cone`), mutable.
    pub fn block_mut(&mut self, c: usize, cone: Cone) -> &mut [f64] {
        let o = self.offsets[c];
        &mut self.data[o..o + Self::len(cone)]
    }
}

/// A cone program (module doc). The method calls these with vectors of the right lengths.
pub trait ConeProgram {
    /// Number of variables `n`.
    fn n(&self) -> usize;
    /// Number of equality rows (`A` is `m_eq × n`).
    fn m_eq(&self) -> usize;
    /// The cones of the rows of `G`, in order.
    fn cones(&self) -> &[Cone];
    /// The linear objective `q`.
    fn q(&self) -> &[f64];
    /// The right-hand side `b` of the equalities.
    fn b(&self) -> &[f64];
    /// The right-hand side `h` of the cone rows.
    fn h(&self) -> &[f64];
    /// `out += P x`.
    fn p_mul(&self, x: &[f64], out: &mut [f64]);
    /// `out = A x`.
    fn a_mul(&self, x: &[f64], out: &mut [f64]);
    /// `out += Aᵀ y`.
    fn at_mul(&self, y: &[f64], out: &mut [f64]);
    /// `out = G x`.
    fn g_mul(&self, x: &[f64], out: &mut [f64]);
    /// `out += Gᵀ z`.
    fn gt_mul(&self, z: &[f64], out: &mut [f64]);
    /// `hm = P + Σ_c (V_c G_c)ᵀ (V_c G_c)` (dense `n × n`, row-major, both triangles), `G_c` the
    /// rows of cone `c` and `V_c` its block in `v` (`W_c⁻¹`: the diagonal of an orthant, dense and
    /// symmetric for a second-order cone). Forming `V G` before the product keeps more of the
    /// accuracy an ill-conditioned `W` leaves than forming `W⁻²`. `work` is scratch space the
    /// implementation may use as it likes; the method keeps it between calls, so that forming
    /// the matrix allocates nothing once it has grown.
    fn normal_matrix(&self, v: &ConeBlocks, hm: &mut [f64], work: &mut Vec<f64>);
    /// Rows of `G`, in increasing order and each in an orthant, whose terms `normal_matrix`
    /// leaves out: the Newton system adds them as a low-rank update instead ([`super::kkt`]).
    /// For rows that couple blocks of variables the normal matrix otherwise keeps apart (the
    /// separation rows between two airframes), so that its factor keeps the blocks apart too.
    /// The default: none.
    fn low_rank_rows(&self) -> &[usize] {
        &[]
    }
    /// `out += gᵣ`, row `r` of `G` as a vector of the variables. The default: [`row_of_g`].
    fn g_row(&self, r: usize, out: &mut [f64]) {
        row_of_g(self, r, out)
    }
    /// `out += aᵣ`, row `r` of `A` as a vector of the variables. The default: through
    /// [`ConeProgram::at_mul`] with the unit vector `eᵣ`.
    fn a_row(&self, r: usize, out: &mut [f64]) {
        let mut e = vec![0.0; self.m_eq()];
        e[r] = 1.0;
        self.at_mul(&e, out);
    }
    /// The block-arrow shape of the normal matrix ([`super::arrow`]) where the program has it and
    /// would rather be factored that way: `None` (the default) keeps the dense Newton system of
    /// [`super::kkt`].
    fn arrow(&self) -> Option<ArrowShape> {
        None
    }
    /// The normal matrix of [`ConeProgram::normal_matrix`] into the block-arrow storage `out`
    /// (reset to the program's [`ConeProgram::arrow`] shape). The default, for a program without
    /// the shape, marks everything outside it.
    fn normal_arrow(&self, _v: &ConeBlocks, out: &mut ArrowMatrix, _work: &mut Vec<f64>) {
        out.outside = f64::INFINITY;
    }
    /// A warm start's point where the program knows better than the method's generic one
    /// ([`super::solve_from`]: `s = h − G x` pushed into the cones, `z = μ s⁻¹`): it may move `x`,
    /// `s` and `z`, keeping `s` and `z` inside the cones. The default leaves them.
    fn warm_start(&self, _mu: f64, _x: &mut [f64], _s: &mut [f64], _z: &mut [f64]) {}
}

/// `out += Gᵀ eᵣ` (row `r` of `prog`'s `G`) through [`ConeProgram::gt_mul`].
pub fn row_of_g<P: ConeProgram + ?Sized>(prog: &P, r: usize, out: &mut [f64]) {
    let mut e = vec![0.0; prog.h().len()];
    e[r] = 1.0;
    prog.gt_mul(&e, out);
}

/// A cone program with sparse rows: the general implementation (tests, and programs without
/// structure to exploit).
#[derive(Debug, Clone, Default)]
pub struct SparseProgram {
    /// Variables.
    pub n: usize,
    /// `P` as `(row, col, value)`, both triangles (a symmetric matrix given in full).
    pub p: Vec<(usize, usize, f64)>,
    /// `q`.
    pub q: Vec<f64>,
    /// Rows of `A`, sparse.
    pub a: Vec<Vec<(usize, f64)>>,
    /// `b`.
    pub b: Vec<f64>,
    /// Rows of `G`, sparse.
    pub g: Vec<Vec<(usize, f64)>>,
    /// `h`.
    pub h: Vec<f64>,
    /// Cones of the rows of `G`.
    pub cones: Vec<Cone>,
    /// [`ConeProgram::low_rank_rows`] (orthant rows, increasing).
    pub low_rank: Vec<usize>,
}

impl ConeProgram for SparseProgram {
    fn n(&self) -> usize {
        self.n
    }
    fn m_eq(&self) -> usize {
        self.a.len()
    }
    fn cones(&self) -> &[Cone] {
        &self.cones
    }
    fn q(&self) -> &[f64] {
        &self.q
    }
    fn b(&self) -> &[f64] {
        &self.b
    }
    fn h(&self) -> &[f64] {
        &self.h
    }
    fn p_mul(&self, x: &[f64], out: &mut [f64]) {
        for &(r, c, v) in &self.p {
            out[r] += v * x[c];
        }
    }
    fn a_mul(&self, x: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(&self.a) {
            *o = row.iter().map(|&(c, v)| v * x[c]).sum();
        }
    }
    fn at_mul(&self, y: &[f64], out: &mut [f64]) {
        for (row, yr) in self.a.iter().zip(y) {
            for &(c, v) in row {
                out[c] += v * yr;
            }
        }
    }
    fn g_mul(&self, x: &[f64], out: &mut [f64]) {
        for (o, row) in out.iter_mut().zip(&self.g) {
            *o = row.iter().map(|&(c, v)| v * x[c]).sum();
        }
    }
    fn gt_mul(&self, z: &[f64], out: &mut [f64]) {
        for (row, zr) in self.g.iter().zip(z) {
            for &(c, v) in row {
                out[c] += v * zr;
            }
        }
    }
    fn low_rank_rows(&self) -> &[usize] {
        &self.low_rank
    }
    fn normal_matrix(&self, v: &ConeBlocks, hm: &mut [f64], _work: &mut Vec<f64>) {
        let n = self.n;
        hm.iter_mut().for_each(|x| *x = 0.0);
        for &(r, c, v) in &self.p {
            hm[r * n + c] += v;
        }
        let mut row = 0;
        for (ci, cone) in self.cones.iter().enumerate() {
            let dim = cone.dim();
            let vb = v.block(ci, *cone);
            if let Cone::NonNegative(_) = cone {
                // V is diagonal: one row at a time.
                for a in 0..dim {
                    if self.low_rank.contains(&(row + a)) {
                        continue;
                    }
                    let w = vb[a] * vb[a];
                    for &(i, gi) in &self.g[row + a] {
                        for &(j, gj) in &self.g[row + a] {
                            hm[i * n + j] += w * gi * gj;
                        }
                    }
                }
                row += dim;
                continue;
            }
            // D = Vᵀ V.
            let mut blk = vec![0.0; dim * dim];
            for a in 0..dim {
                for b in 0..dim {
                    blk[a * dim + b] = (0..dim).map(|k| vb[k * dim + a] * vb[k * dim + b]).sum();
                }
            }
            for a in 0..dim {
                for b in 0..dim {
                    let w = blk[a * dim + b];
                    if w == 0.0 {
                        continue;
                    }
                    for &(i, gi) in &self.g[row + a] {
                        for &(j, gj) in &self.g[row + b] {
                            hm[i * n + j] += w * gi * gj;
                        }
                    }
                }
            }
            row += dim;
        }
    }
}
