//! Scaling of a subproblem before clarabel sees it: variables by their typical magnitudes, every
//! row and every cone by its largest coefficient.

use super::assembly::Subproblem;
use clarabel::solver::SupportedConeT;

/// The subproblem in the variables `z̃ = z / scale`, with every linear row and every cone divided by
/// its largest coefficient, so clarabel's own equilibration starts from O(1) data.
pub(super) fn scaled(sp: &Subproblem, col: &[f64]) -> Subproblem {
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
        aux: sp.aux.clone(),
        aux_scale: sp.aux_scale.clone(),
    }
}
