//! A refinement round (E20) of the convex method that re-solves only the airframes it concerns.
//!
//! # Why
//! A round adds point constraints to some airframes, yet every subproblem of [`scp::solve`] is a
//! cold-started cone program over all of them. On paper10 at K = 20 the last two of its five
//! rounds touch four airframes and one; solving those (and the airframes in contact with them)
//! instead of all ten takes 4.67 G instructions against 5.97 G for the whole solve, and moves
//! `t_f` by 9e-9 s. The airframes are coupled only through the common `σ` and separation rows
//! that bind, so a round solves the touched airframes closed under node pairs within
//! [`CONTACT_M`] of `s_min` and under refinement separation points, and holds the others.
//!
//! # Why the held airframes stay feasible
//! A round only adds constraints, so its `σ` is bounded below by the current one (imposed as
//! `t_f ≥` the current `t_f`). A held airframe keeps `P` and `W` at the nodes (its path in `τ`, and
//! its distance to every other held airframe, are unchanged) and takes `F̂ = D W − σ g e3` at the
//! new `σ`, which keeps eq. 17 and both end-point equations exact. With `Δσ ≥ 0` every convex
//! constraint of [`scp`] only loosens: `W² ≤ v² σ`; `‖F̂ − Δσ g e3‖ ≤ ‖F̂‖ + Δσ g ≤ 2g σ`; the
//! tilt rows `|F̂_x|, |F̂_y| ≤ tan α (−F̂_z)`; the hover end `F̂(1) = −σ g e3`; the control-rate term
//! (differences of `F̂`) does not change. A round whose subproblems do not converge, or whose
//! step brings a solved airframe within `s_min` of a held one at a node (their rows are not in the
//! subproblem), is solved again over all airframes; between the nodes, the dense check that
//! follows every round sees it and adds a separation point, which joins the two.
//!
//! [`scp::solve`]: crate::scp::solve
//! [`scp`]: crate::scp

use crate::scenario::dist;
use crate::scp::{self, ScpResult, ScpSettings};
use crate::sqp::IterationRecord;
use crate::status::Status;
use crate::transcription::{Limits, PointConstraint, Transcription, NV};

/// Node pairs closer than `s_min` + this (m) at the round's start are in contact: a round that
/// solves one of them solves both. A row with more margin does not bind (the SCP's own test is
/// 1 mm), and a step that closes it is caught by the node check of [`solve_round`]. The 3 m band
/// of the SCP's working set instead joined every airframe of a crossing formation into one round.
pub const CONTACT_M: f64 = 0.1;

/// Largest node-constraint violation ([`scp::max_node_violation`]) a merged round may have; the
/// rounds over all airframes end at 1e-8 to 5e-7.
const HELD_TOL: f64 = 1e-6;

/// The airframes a refinement round must solve: those in `touched`, closed under node pairs of
/// the iterate `x` in contact ([`CONTACT_M`]) and under refinement separation points.
pub fn round_airframes(tr: &Transcription, x: &[f64], touched: &[usize]) -> Vec<bool> {
    let na = tr.airframes();
    let mut solve = vec![false; na];
    let mut queue: Vec<usize> = Vec::new();
    for &i in touched {
        if !solve[i] {
            solve[i] = true;
            queue.push(i);
        }
    }
    let p = |i: usize, k: usize| [x[tr.ix(i, k, 0)], x[tr.ix(i, k, 1)], x[tr.ix(i, k, 2)]];
    while let Some(i) = queue.pop() {
        for j in 0..na {
            if solve[j] {
                continue;
            }
            let contact = (0..tr.lg.k).any(|k| dist(p(i, k), p(j, k)) < tr.sep + CONTACT_M)
                || tr.extra.iter().any(|pc| {
                    matches!(pc, PointConstraint::Separation { i: a, j: b, .. }
                        if (*a == i && *b == j) || (*a == j && *b == i))
                });
            if contact {
                solve[j] = true;
                queue.push(j);
            }
        }
    }
    solve
}

/// The airframes a point constraint is on.
pub fn point_airframes(pc: &PointConstraint) -> [Option<usize>; 2] {
    match pc {
        PointConstraint::Separation { i, j, .. } => [Some(*i), Some(*j)],
        PointConstraint::State { i, .. } | PointConstraint::Control { i, .. } => [Some(*i), None],
    }
}

/// `pc` with its airframe indices mapped by `map`, or `None` if one is not mapped.
fn remapped(pc: &PointConstraint, map: &[Option<usize>]) -> Option<PointConstraint> {
    let mut out = pc.clone();
    match &mut out {
        PointConstraint::Separation { i, j, .. } => {
            *i = map[*i]?;
            *j = map[*j]?;
        }
        PointConstraint::State { i, .. } | PointConstraint::Control { i, .. } => *i = map[*i]?,
    }
    Some(out)
}

/// Runs a refinement round of the convex method on `tr` from `x0` (the previous round's solution),
/// solving the airframes marked in `solve` ([`round_airframes`]) and holding the others; over all
/// airframes when `solve` marks every one, or when the partial round fails (module doc).
pub fn solve_round(
    tr: &Transcription,
    x0: &[f64],
    solve: &[bool],
    s: &ScpSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ScpResult {
    let na = tr.airframes();
    let kk = tr.lg.k;
    let ids: Vec<usize> = (0..na).filter(|&i| solve[i]).collect();
    if ids.len() == na || ids.is_empty() {
        return scp::solve(tr, x0, s, log);
    }
    let mut map = vec![None; na];
    for (a, &i) in ids.iter().enumerate() {
        map[i] = Some(a);
    }
    let mut sub = Transcription::new(
        tr.lg.clone(),
        ids.iter().map(|&i| tr.starts[i]).collect(),
        ids.iter().map(|&i| tr.goals[i]).collect(),
        Limits {
            tf_min: tr.limits.tf_min.max(tr.tf(x0)),
            ..tr.limits
        },
        tr.sep,
        tr.rate_weight,
    );
    sub.level_at_end = tr.level_at_end;
    sub.band = tr.band;
    sub.extra = tr.extra.iter().filter_map(|pc| remapped(pc, &map)).collect();
    let copy = |from: &[f64], ft: &Transcription, fi: usize, to: &mut [f64], tt: &Transcription, ti: usize| {
        for k in 0..kk {
            for c in 0..NV {
                to[tt.ix(ti, k, c)] = from[ft.ix(fi, k, c)];
            }
        }
    };
    let mut y0 = vec![0.0; sub.isig() + 1];
    for (a, &i) in ids.iter().enumerate() {
        copy(x0, tr, i, &mut y0, &sub, a);
    }
    y0[sub.isig()] = x0[tr.isig()];
    let r = {
        let mut fwd = |rec: &IterationRecord| {
            if let Some(f) = log.as_mut() {
                f(rec)
            }
        };
        scp::solve(&sub, &y0, s, Some(&mut fwd))
    };
    let pos = |x: &[f64], t: &Transcription, i: usize, k: usize| [x[t.ix(i, k, 0)], x[t.ix(i, k, 1)], x[t.ix(i, k, 2)]];
    let clear = (0..ids.len()).all(|a| {
        (0..na)
            .filter(|&j| !solve[j])
            .all(|j| (0..kk).all(|k| dist(pos(&r.x, &sub, a, k), pos(x0, tr, j, k)) >= tr.sep - s.tol_feas))
    });
    let full_round = move |part: ScpResult| {
        let mut full = scp::solve(tr, x0, s, log);
        full.iterations += part.iterations;
        full.qp_s += part.qp_s;
        full.eval_s += part.eval_s;
        full
    };
    if r.status != Status::Converged || !clear {
        return full_round(r);
    }
    let mut x = scp::hold_at_sigma(tr, x0, r.x[sub.isig()]);
    for (a, &i) in ids.iter().enumerate() {
        copy(&r.x, &sub, a, &mut x, tr, i);
    }
    // The argument above, checked on the merged iterate (it also covers what the argument does
    // not: the linearised lower thrust bound of a scenario with `thrust_max < 0`).
    if scp::max_node_violation(tr, &x, tr.sep) > HELD_TOL {
        return full_round(r);
    }
    ScpResult {
        x,
        airframes_solved: ids.len(),
        ..r
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lg::LegendreGauss;

    /// Three airframes crossing at the origin and a fourth, 200 m away, on the longest leg: it
    /// sets `t_f`, and no node pair of it comes near the others.
    fn four() -> Transcription {
        let lim = crate::scp::tests::limits();
        Transcription::new(
            LegendreGauss::new(11).unwrap(),
            vec![
                [-40.0, 0.0, -10.0],
                [40.0, 0.0, -10.0],
                [0.0, -40.0, -10.0],
                [200.0, -60.0, -10.0],
            ],
            vec![
                [40.0, 0.0, -10.0],
                [-40.0, 0.0, -10.0],
                [0.0, 40.0, -10.0],
                [200.0, 60.0, -10.0],
            ],
            lim,
            5.0,
            0.0,
        )
    }

    fn solved() -> (Transcription, Vec<f64>) {
        let tr = four();
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let r = scp::solve(&tr, &x0, &ScpSettings::default(), None);
        assert_eq!(r.status, Status::Converged);
        (tr, r.x)
    }

    /// The argument of the module doc, checked on the constraints themselves: a solution held at a
    /// 10 % larger σ meets every node constraint of the convex program; at a 10 % smaller one it
    /// does not (the speed and thrust cones tighten), so the direction of the argument matters.
    #[test]
    fn held_airframes_stay_feasible_only_when_sigma_rises() {
        let (tr, x) = solved();
        let sig = x[tr.isig()];
        assert!(scp::max_node_violation(&tr, &x, tr.sep) < 1e-6);
        let up = scp::hold_at_sigma(&tr, &x, 1.1 * sig);
        assert!((up[tr.isig()] - 1.1 * sig).abs() < 1e-12 * sig);
        let v_up = scp::max_node_violation(&tr, &up, tr.sep);
        assert!(v_up < 1e-6, "held at 1.1 σ: violation {v_up}");
        let down = scp::hold_at_sigma(&tr, &x, 0.9 * sig);
        let v_down = scp::max_node_violation(&tr, &down, tr.sep);
        assert!(v_down > 1e-2, "held at 0.9 σ: violation only {v_down}");
    }

    /// A round that adds a speed point (0.9 v_max between two nodes mid-flight) to the airframe
    /// that sets t_f solves that airframe alone, and ends where the round over all four ends: same
    /// t_f to 1e-7 relative, every node constraint of the full program met.
    #[test]
    fn a_partial_round_matches_the_full_round() {
        let (mut tr, x) = solved();
        let tau = 0.5 * (tr.lg.tau[4] + tr.lg.tau[5]);
        tr.add_points(vec![PointConstraint::State {
            i: 3,
            comp: 4,
            tau,
            basis: tr.lg.state_basis(tau),
            upper: true,
            limit: 9.0,
        }]);
        let which = round_airframes(&tr, &x, &[3]);
        assert_eq!(which, vec![false, false, false, true]);
        let s = ScpSettings::default();
        let part = solve_round(&tr, &x, &which, &s, None);
        let full = scp::solve(&tr, &x, &s, None);
        assert_eq!(part.status, Status::Converged);
        assert_eq!(full.status, Status::Converged);
        let (tp, tfull) = (tr.tf(&part.x), tr.tf(&full.x));
        assert!(
            tfull > tr.tf(&x) * (1.0 + 1e-4),
            "the point did not bind: t_f {tfull} from {}",
            tr.tf(&x)
        );
        assert!(
            (tp - tfull).abs() < 1e-7 * tfull,
            "partial t_f {tp} against full {tfull}"
        );
        let v = scp::max_node_violation(&tr, &part.x, tr.sep);
        assert!(v < 1e-6, "partial round: node violation {v}");
    }

    /// Airframes in contact (a node pair within `CONTACT_M` of s_min) join the round together, also
    /// through a third; a pair with more margin, or far away, does not.
    #[test]
    fn airframes_in_contact_join_the_round() {
        let (tr, mut x) = solved();
        let gap = |x: &[f64], i: usize, j: usize| {
            (0..tr.lg.k)
                .map(|k| {
                    let d: f64 = (0..3).map(|c| (x[tr.ix(i, k, c)] - x[tr.ix(j, k, c)]).powi(2)).sum();
                    d.sqrt() - tr.sep
                })
                .fold(f64::INFINITY, f64::min)
        };
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            assert!(gap(&x, i, j) > 2.0 * CONTACT_M, "pair ({i}, {j}) already in contact");
        }
        assert_eq!(round_airframes(&tr, &x, &[0]), vec![true, false, false, false]);
        // Airframe 1 at s_min + 0.05 m from 0 at node 5, airframe 2 at s_min + 0.2 m from 1 at node 6.
        let place = |x: &mut Vec<f64>, from: usize, to: usize, k: usize, d: f64| {
            for c in 0..3 {
                x[tr.ix(to, k, c)] = x[tr.ix(from, k, c)] + if c == 0 { d } else { 0.0 };
            }
        };
        place(&mut x, 0, 1, 5, tr.sep + 0.5 * CONTACT_M);
        place(&mut x, 1, 2, 6, tr.sep + 2.0 * CONTACT_M);
        assert_eq!(round_airframes(&tr, &x, &[0]), vec![true, true, false, false]);
        place(&mut x, 1, 2, 6, tr.sep + 0.5 * CONTACT_M);
        assert_eq!(round_airframes(&tr, &x, &[0]), vec![true, true, true, false]);
        assert_eq!(round_airframes(&tr, &x, &[3]), vec![false, false, false, true]);
    }
}
