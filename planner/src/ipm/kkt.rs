//! The Newton system of the interior-point method, reduced to the normal matrix
//! `H = P + Gᵀ W⁻² G` and the equalities:
//!
//! `[H Aᵀ; A 0] [Δx; Δy] = [r_x; r_y]`
//!
//! solved by a Cholesky factorisation of `H` (regularised by a small multiple of its diagonal, only
//! as much as it needs)
//! and one of the Schur complement `S = A H⁻¹ Aᵀ`: `Δy = S⁻¹ (A H⁻¹ r_x − r_y)`,
//! `Δx = H⁻¹ (r_x − Aᵀ Δy)`. Both are dense (nalgebra's Cholesky): the programs this solves have
//! tens of variables and a handful of equalities. Up to two steps of iterative refinement against
//! the unregularised `H` recover the accuracy that an ill-conditioned `H` (near the optimum, `W⁻²`
//! spans many orders of magnitude) and the regularisation lose, where they lost it.

use super::program::{ConeBlocks, ConeProgram};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn};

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

/// Buffers of [`Kkt::factor`] kept between the factorisations of one solve: the normal matrix
/// and the scratch space of [`ConeProgram::normal_matrix`].
#[derive(Debug, Default)]
pub struct KktBuffers {
    hm: Vec<f64>,
    work: Vec<f64>,
}

/// A factored Newton system.
pub struct Kkt {
    n: usize,
    m: usize,
    /// The unregularised normal matrix, row-major.
    hm: Vec<f64>,
    h: Cholesky<f64, Dyn>,
    /// `H⁻¹ Aᵀ`, `n × m`.
    hinv_at: DMatrix<f64>,
    s: Option<Cholesky<f64, Dyn>>,
}

impl Kkt {
    /// Factors the system of `prog` with the cone blocks `d` (`W⁻²` per cone); `reg` is the
    /// relative regularisation of `H`'s diagonal.
    /// The normal matrix moves from `buf` into the result; [`Kkt::recycle`] gives it back.
    pub fn factor<P: ConeProgram>(prog: &P, d: &ConeBlocks, reg: f64, buf: &mut KktBuffers) -> Result<Self, KktError> {
        let (n, m) = (prog.n(), prog.m_eq());
        let mut hm = std::mem::take(&mut buf.hm);
        hm.resize(n * n, 0.0);
        prog.normal_matrix(d, &mut hm, &mut buf.work);
        let dmax = (0..n).map(|j| hm[j * n + j].abs()).fold(0.0, f64::max).max(1e-300);
        // The smallest regularisation that factors: near the optimum `H`'s diagonal spans many
        // orders of magnitude, and a regularisation relative to its largest entry would swamp the
        // directions only `P` (the proximal term) holds.
        let mut h = None;
        for r in [reg, 1e3 * reg, 1e6 * reg] {
            let mut hr = DMatrix::from_row_slice(n, n, &hm);
            for j in 0..n {
                hr[(j, j)] += r * dmax;
            }
            if let Some(c) = Cholesky::new(hr) {
                h = Some(c);
                break;
            }
        }
        let h = h.ok_or(KktError::NormalMatrix)?;
        // Column r of Aᵀ, then H⁻¹ on it in place (a column of the column-major matrix is a slice).
        let mut hinv_at = DMatrix::zeros(n, m);
        let mut e = vec![0.0; m];
        for r in 0..m {
            e.iter_mut().for_each(|x| *x = 0.0);
            e[r] = 1.0;
            let mut col = hinv_at.column_mut(r);
            prog.at_mul(&e, col.as_mut_slice());
            h.solve_mut(&mut col);
        }
        let s = if m > 0 {
            let mut a_hinv_at = DMatrix::zeros(m, m);
            for r in 0..m {
                prog.a_mul(hinv_at.column(r).as_slice(), a_hinv_at.column_mut(r).as_mut_slice());
            }
            let sym = (&a_hinv_at + a_hinv_at.transpose()) * 0.5;
            Some(Cholesky::new(sym).ok_or(KktError::Equalities)?)
        } else {
            None
        };
        Ok(Self {
            n,
            m,
            hm,
            h,
            hinv_at,
            s,
        })
    }

    /// Gives the normal matrix's storage back to `buf` for the next factorisation.
    pub fn recycle(self, buf: &mut KktBuffers) {
        buf.hm = self.hm;
    }

    /// Solves for `(Δx, Δy)` given `(r_x, r_y)`, refined (at most twice) while the residual
    /// exceeds [`REFINE_TOL`] relative to the right-hand side.
    pub fn solve<P: ConeProgram>(&self, prog: &P, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        self.solve_once(prog, rx, ry, dx, dy);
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
            self.solve_once(prog, &ex, &ey, &mut cx, &mut cy);
            for j in 0..n {
                dx[j] += cx[j];
            }
            for j in 0..m {
                dy[j] += cy[j];
            }
        }
    }

    /// One solve with the factorisation.
    fn solve_once<P: ConeProgram>(&self, prog: &P, rx: &[f64], ry: &[f64], dx: &mut [f64], dy: &mut [f64]) {
        let mut v = DVector::from_column_slice(rx);
        self.h.solve_mut(&mut v);
        if let Some(s) = &self.s {
            // Δy = S⁻¹ (A H⁻¹ r_x − r_y).
            let vx: Vec<f64> = v.iter().copied().collect();
            let mut ahr = vec![0.0; self.m];
            prog.a_mul(&vx, &mut ahr);
            let mut w = DVector::from_iterator(self.m, ahr.iter().zip(ry).map(|(a, r)| a - r));
            s.solve_mut(&mut w);
            dy.copy_from_slice(w.as_slice());
            v -= &self.hinv_at * &w;
        }
        dx[..self.n].copy_from_slice(v.as_slice());
    }
}
