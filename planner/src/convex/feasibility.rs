//! Feasibility of an iterate against the whole convex program, and the report of why a program
//! admits no trajectory.

use super::assembly::{build, residual};
use super::layout::{column_scale, distance, from_transcription, Layout, Where};
use super::subproblem::solve_sub;
use crate::transcription::{PointConstraint, Transcription};
use clarabel::solver::SupportedConeT;

/// Why the convex constraints admit no trajectory: each airframe's own minimum `t_f` under the same
/// limits (one small cone program each, separation ignored) against the `t_f` range.
pub(super) fn infeasibility_report(tr: &Transcription) -> Vec<String> {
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
                        "airframe {i} alone needs t_f ≥ {tf:.3} s under these limits (the convex method's \
                         program at the nodes: the paper's attitude set, ψ free), but solver.tf_max_s = {tf_max}"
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
    // Residual r = b − A z per row; zero cone: |r|, non-negative: max(0, −r), cones: distance
    // below the cone's axis in the cone's own units.
    let (r, cones) = residual(tr, &lay, &z, &[]);
    let sig = z[lay.isig()].max(1e-12);
    let mut v = 0.0_f64;
    let mut row = 0;
    for cone in &cones {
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
    v.max(separation_violation(tr, &z, &lay, sep_hard, |_, _| true))
}

/// Largest shortfall of the separation below `sep_hard` (0 if none) over the node pairs and the
/// refinement separation points of the airframe pairs `(i, j)`, `i < j`, that `pair` selects, at
/// the convex layout's iterate `z`.
fn separation_violation(
    tr: &Transcription,
    z: &[f64],
    lay: &Layout,
    sep_hard: f64,
    pair: impl Fn(usize, usize) -> bool,
) -> f64 {
    let mut v = 0.0_f64;
    for i in 0..lay.na {
        for j in (i + 1..lay.na).filter(|&j| pair(i, j)) {
            for k in 0..lay.k {
                v = v.max(sep_hard - distance(tr, z, lay, i, j, &Where::Node(k)).1);
            }
        }
    }
    for pc in &tr.extra {
        if let PointConstraint::Separation { i, j, basis, .. } = pc {
            if pair(*i.min(j), *i.max(j)) {
                v = v.max(sep_hard - distance(tr, z, lay, *i, *j, &Where::Basis(basis)).1);
            }
        }
    }
    v
}

/// [`max_node_violation`] over the airframes `ids` of `tr` only: their own node constraints
/// (refinement points on them included) and the separation of every pair with one of them, at
/// the nodes and at the refinement separation points; the whole check when `ids` holds every
/// airframe. For an iterate that differs from a checked one only in the airframes `ids`.
pub fn max_node_violation_of(tr: &Transcription, x: &[f64], sep_hard: f64, ids: &[usize]) -> f64 {
    let na = tr.airframes();
    if ids.len() >= na {
        return max_node_violation(tr, x, sep_hard);
    }
    let (sub, y) = tr.subset(ids, tr.limits, x);
    let v = max_node_violation(&sub, &y, sep_hard);
    let lay = Layout { na, k: tr.lg.k };
    let z = from_transcription(tr, x, &lay);
    let map = tr.subset_map(ids);
    // The pairs within `ids` are the subset's own; those across its boundary here.
    v.max(separation_violation(tr, &z, &lay, sep_hard, |i, j| {
        map[i].is_some() != map[j].is_some()
    }))
}
