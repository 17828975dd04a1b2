//! The Newton system of the interior-point method, reduced to the normal matrix
//! `H = P + Gᵀ W⁻² G` and the equalities:
//!
//! `[H Aᵀ; A 0] [Δx; Δy] = [r_x; r_y]`
//!
//! solved by a Cholesky factorisation `H = L Lᵀ` (regularised by a small multiple of its diagonal,
//! only as much as it needs) and one of the Schur complement `S = A H⁻¹ Aᵀ = Yᵀ Y` with
//! `Y = L⁻¹ Aᵀ`: with `u = L⁻¹ r_x`, `Δy = S⁻¹ (Yᵀ u − r_y)` and `Δx = L⁻ᵀ (u − Y Δy)`. Both are
//! dense ([`super::dense`]): the programs this solves have tens of variables and a handful of
//! equalities. Up to two steps of iterative refinement against
//! the unregularised `H` recover the accuracy that an ill-conditioned `H` (near the optimum, `W⁻²`
//! spans many orders of magnitude) and the regularisation lose, where they lost it.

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

/// Buffers of [`Kkt::factor`] kept between the factorisations of one solve: the normal matrix,
/// the scratch space of [`ConeProgram::normal_matrix`], and the factors' storage.
#[derive(Debug, Default)]
pub struct KktBuffers {
    hm: Vec<f64>,
    work: Vec<f64>,
    l: Vec<f64>,
    y: Vec<f64>,
}

/// A factored Newton system.
pub struct Kkt {
    n: usize,
    m: usize,
    /// The unregularised normal matrix, row-major.
    hm: Vec<f64>,
    /// `L` (row-major, lower triangle) and `1 / L_ii`.
    l: Vec<f64>,
    l_inv_diag: Vec<f64>,
    /// `Y = L⁻¹ Aᵀ` by columns: row `r` holds `L⁻¹ a_r` (`m × n`).
    y: Vec<f64>,
    /// The Cholesky factor `L_S` of `S = Yᵀ Y` (`m × m`, lower) and its `1 / diagonal`.
    s: Vec<f64>,
    s_inv_diag: Vec<f64>,
}

impl Kkt {
    /// Factors the system of `prog` with the cone blocks `d` (`W⁻²` per cone); `reg` is the
    /// relative regularisation of `H`'s diagonal.
    /// The buffers move from `buf` into the result; [`Kkt::recycle`] gives them back.
    pub fn factor<P: ConeProgram>(prog: &P, d: &ConeBlocks, reg: f64, buf: &mut KktBuffers) -> Result<Self, KktError> {
        let (n, m) = (prog.n(), prog.m_eq());
        let mut hm = std::mem::take(&mut buf.hm);
        hm.resize(n * n, 0.0);
        prog.normal_matrix(d, &mut hm, &mut buf.work);
        let dmax = (0..n).map(|j| hm[j * n + j].abs()).fold(0.0, f64::max).max(1e-300);
        // The smallest regularisation that factors: near the optimum `H`'s diagonal spans many
        // orders of magnitude, and a regularisation relative to its largest entry would swamp the
        // directions only `P` (the proximal term) holds.
        let mut l = std::mem::take(&mut buf.l);
        let mut l_inv_diag = vec![0.0; n];
        let mut first = vec![0; n.max(m)];
        let mut factored = false;
        for r in [reg, 1e3 * reg, 1e6 * reg] {
            l.clear();
            l.extend_from_slice(&hm);
            for j in 0..n {
                l[j * n + j] += r * dmax;
            }
            if dense::cholesky(&mut l, n, &mut l_inv_diag, &mut first) {
                factored = true;
                break;
            }
        }
        if !factored {
            buf.hm = hm;
            buf.l = l;
            return Err(KktError::NormalMatrix);
        }
        // Row r of Y: L⁻¹ a_r (a_r = Aᵀ e_r, the r-th equality's coefficients).
        let mut y = std::mem::take(&mut buf.y);
        y.clear();
        y.resize(m * n, 0.0);
        let mut e = vec![0.0; m];
        for r in 0..m {
            e.iter_mut().for_each(|x| *x = 0.0);
            e[r] = 1.0;
            let row = &mut y[r * n..(r + 1) * n];
            prog.at_mul(&e, row);
            dense::forward(&l, n, &l_inv_diag, row);
        }
        let mut s = vec![0.0; m * m];
        let mut s_inv_diag = vec![0.0; m];
        for r in 0..m {
            for c in 0..=r {
                s[r * m + c] = dense::dot(&y[r * n..(r + 1) * n], &y[c * n..(c + 1) * n]);
            }
        }
        if m > 0 && !dense::cholesky(&mut s, m, &mut s_inv_diag, &mut first) {
            buf.hm = hm;
            buf.l = l;
            buf.y = y;
            return Err(KktError::Equalities);
        }
        Ok(Self {
            n,
            m,
            hm,
            l,
            l_inv_diag,
            y,
            s,
            s_inv_diag,
        })
    }

    /// Gives the buffers back to `buf` for the next factorisation.
    pub fn recycle(self, buf: &mut KktBuffers) {
        buf.hm = self.hm;
        buf.l = self.l;
        buf.y = self.y;
    }

    /// Solves for `(Δx, Δy)` given `(r_x, r_y)`, refined (at most twice) while the residual
    /// exceeds [`REFINE_TOL`] relative to the right-hand side.
    pub fn solve<P: ConeProgram>(&self, prog: &P, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        self.solve_once(rx, ry, dx, dy);
        let (n, m) = (self.n, self.m);
        let (mut ex, mut ey) = (vec![0.0; n], vec![0.0; m]);
        let (mut cx, mut cy) = (vec![0.0; n], vec![0.0; m]);
        let scale = max_abs(rx).max(max_abs(ry));
        for _ in 0..2 {
            // Residual of [H Aᵀ; A 0] [dx; dy] = [r_x; r_y].
            for r in 0..n {
                let row = &self.hm[r * n..(r + 1) * n];
                ex[r] = rx[r] - row.iter().zip(dx.iter()).map(|(h, x)| h * x).sum::<f64>();
            }
            let neg_dy: Vec<f64> = dy.iter().map(|v| -v).collect();
            prog.at_mul(&neg_dy, &mut ex);
            prog.a_mul(dx, &mut ey);
            for (e, r) in ey.iter_mut().zip(ry) {
                *e = r - *e;
            }
            if max_abs(&ex).max(max_abs(&ey)) <= REFINE_TOL * scale {
                break;
            }
            self.solve_once(&ex, &ey, &mut cx, &mut cy);
            for j in 0..n {
                dx[j] += cx[j];
            }
            for j in 0..m {
                dy[j] += cy[j];
            }
        }
    }

    /// One solve with the factorisation (module doc).
    fn solve_once(&self, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        let u = &mut dx[..n];
        u.copy_from_slice(rx);
        dense::forward(&self.l, n, &self.l_inv_diag, u);
        if m > 0 {
            for r in 0..m {
                dy[r] = dense::dot(&self.y[r * n..(r + 1) * n], u) - ry[r];
            }
            // S⁻¹ = L_S⁻ᵀ L_S⁻¹.
            dense::forward(&self.s, m, &self.s_inv_diag, dy);
            dense::backward(&self.s, m, &self.s_inv_diag, dy);
            for r in 0..m {
                let t = dy[r];
                for (uj, yj) in u.iter_mut().zip(&self.y[r * n..(r + 1) * n]) {
                    *uj -= t * yj;
                }
            }
        }
        dense::backward(&self.l, n, &self.l_inv_diag, u);
    }
}
