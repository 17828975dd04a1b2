//! Rounds of the convex method that solve only the airframes they concern (refinement rounds, E20,
//! and repairs of steps that crowd few airframes), and the driver of the iteration that runs them.
//!
//! # Why
//! A round adds point constraints to some airframes, and the airframes are coupled only through
//! the common `σ` and the separation rows. So a round solves the airframes its new points are on
//! and holds the others, which enter the subproblem as fixed points to keep `s_min` from
//! ([`Keepout`]): their positions at the nodes where a pair is within the working set's band, and
//! at the refinement separation points of a solved and a held airframe.
//!
//! # Why the held airframes stay feasible
//! A round only adds constraints, so its `σ` is bounded below by the current one (imposed as
//! `t_f ≥` the current `t_f`). A held airframe keeps `P` and `W` at the nodes (its path in `τ`, and
//! its distance to every other held airframe, are unchanged) and takes `F̂ = D W − σ g e3` at the
//! new `σ`, which keeps eq. 17 and both end-point equations exact. With `Δσ ≥ 0` every convex
//! constraint of the program only loosens: `W² ≤ v² σ`; `‖F̂ − Δσ g e3‖ ≤ ‖F̂‖ + Δσ g ≤ 2g σ`; the
//! tilt rows `|F̂_x|, |F̂_y| ≤ tan α (−F̂_z)`; the hover end `F̂(1) = −σ g e3`; the control-rate term
//! (differences of `F̂`) does not change. The merged iterate is checked against every node
//! constraint of the whole program all the same (the separation of solved from held airframes
//! included), and a round whose subproblems do not converge, or whose merged iterate fails the
//! check, is solved again over all airframes. Between the nodes, the dense check that follows
//! every round sees a solved airframe too close to a held one and adds a separation point.
//!
//! What it gives up: a held airframe in contact with a solved one does not move aside for it, so
//! a round may end at a slightly different local optimum. A flight plan's objective also weighs
//! the control rates, and a whole round may trade `σ` down against them; a partial round keeps `σ`
//! at or above its current value, as the held airframes need.

use super::feasibility::{max_node_violation, max_node_violation_of};
use super::iteration::{ConvexResult, ConvexSettings, Iteration};
use super::layout::hold_at_sigma;
use super::separation::Keepout;
use crate::iteration_log::IterationRecord;
use crate::scenario::dist;
use crate::status::Status;
use crate::transcription::{Limits, PointConstraint, Transcription};

/// Largest node-constraint violation ([`max_node_violation`]) a merged round may have; the rounds
/// over all airframes end at 1e-8 to 5e-7, and a provisional round's parts of up to three
/// airframes, solved to the gap of `tol_obj` ([`ConvexSettings::tol_obj`]), stop as soon as they are feasible to the method's
/// tolerance, a little over 1e-6 in the merge on paper10 at K = 10 (docs/planner.md, issue 18
/// stop 32).
const HELD_TOL: f64 = 3e-6;

/// The airframes a point constraint is on.
pub fn point_airframes(pc: &PointConstraint) -> [Option<usize>; 2] {
    match pc {
        PointConstraint::Separation { i, j, .. } => [Some(*i), Some(*j)],
        PointConstraint::State { i, .. } | PointConstraint::Control { i, .. } | PointConstraint::Attitude { i, .. } => {
            [Some(*i), None]
        }
    }
}

/// What the solved airframes (`map[i]` is `Some`) keep `s_min` from: the held airframes'
/// positions in `x0` at the nodes where a pair is closer than `s_min + band_m`, and at every
/// refinement separation point between a solved and a held airframe; each with the held airframe.
fn keepouts(tr: &Transcription, x0: &[f64], map: &[Option<usize>], band_m: f64) -> Vec<(usize, Keepout)> {
    let na = tr.airframes();
    let p = |i: usize, k: usize| tr.node_pos(x0, i, k);
    let mut out = Vec::new();
    for i in 0..na {
        let Some(a) = map[i] else { continue };
        for j in (0..na).filter(|&j| map[j].is_none()) {
            for k in 0..tr.lg.k {
                if dist(p(i, k), p(j, k)) < tr.sep + band_m {
                    out.push((
                        j,
                        Keepout {
                            i: a,
                            node: Some(k),
                            basis: Vec::new(),
                            p: p(j, k),
                        },
                    ));
                }
            }
        }
    }
    for pc in &tr.extra {
        let PointConstraint::Separation { i, j, basis, .. } = pc else {
            continue;
        };
        let (solved, held) = match (map[*i], map[*j]) {
            (Some(a), None) => (a, *j),
            (None, Some(a)) => (a, *i),
            _ => continue,
        };
        out.push((
            held,
            Keepout {
                i: solved,
                node: None,
                basis: basis.clone(),
                // Summed as the separation rows sum the interpolant (start term apart), so that the
                // keep-out and the row agree to the bit (`Transcription::pos_at` sums in another order).
                p: {
                    let mut q = [0.0; 3];
                    for (c, qc) in q.iter_mut().enumerate() {
                        *qc = basis[0] * tr.starts[held][c]
                            + (1..basis.len()).map(|m| basis[m] * p(held, m - 1)[c]).sum::<f64>();
                    }
                    q
                },
            },
        ));
    }
    out
}

/// Runs the iteration on `tr` from the transcription variables `x0`, repairing steps that crowd
/// few airframes ([`ConvexSettings::repair_max_fraction`]); with [`ConvexSettings::separable`],
/// the airframes apart where no separation row couples them at `x0` (`components`), merged at
/// the largest t_f, or all together where they are coupled or the merge fails.
pub fn solve(
    tr: &Transcription,
    x0: &[f64],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ConvexResult {
    if !s.separable {
        return drive(tr, x0, s, &[], log, true);
    }
    let ids: Vec<usize> = (0..tr.airframes()).collect();
    let spent = match decomposed(
        tr,
        x0,
        &ids,
        s,
        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
        false,
        false,
    ) {
        Ok(r) => return r,
        Err(spent) => spent,
    };
    with_spent(spent, s, x0, |st| drive(tr, x0, st, &[], log, true))
}

/// `run` with the iterations `spent` has left, its counts added; the round ending where it began
/// (`x0`) when none are left.
fn with_spent(
    spent: Option<ConvexResult>,
    s: &ConvexSettings,
    x0: &[f64],
    run: impl FnOnce(&ConvexSettings) -> ConvexResult,
) -> ConvexResult {
    let Some(spent) = spent else {
        return run(s);
    };
    let Some(budget) = budget_after(s, &spent) else {
        return ConvexResult {
            x: x0.to_vec(),
            status: Status::IterationLimit,
            conflicts: Vec::new(),
            ..spent
        };
    };
    let mut r = run(&budget);
    r.add_counts(&spent);
    r
}

/// `s` with the iterations `spent` has left, `None` when none are.
fn budget_after(s: &ConvexSettings, spent: &ConvexResult) -> Option<ConvexSettings> {
    let left = s.max_iterations.saturating_sub(spent.iterations);
    (left > 0).then_some(ConvexSettings {
        max_iterations: left,
        ..*s
    })
}

/// `s` with the iterations left after `spent` (all of them when nothing is spent), or `spent`
/// ending at its iteration limit when none are.
fn budget_left(s: &ConvexSettings, spent: Option<&ConvexResult>) -> Result<ConvexSettings, ConvexResult> {
    let Some(sp) = spent else {
        return Ok(*s);
    };
    budget_after(s, sp).ok_or_else(|| ConvexResult {
        status: Status::IterationLimit,
        ..sp.clone()
    })
}

/// [`solve`] with separation rows to fixed points besides those between the airframes, without
/// repairs.
pub fn solve_with(
    tr: &Transcription,
    x0: &[f64],
    s: &ConvexSettings,
    keepouts: &[Keepout],
    log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ConvexResult {
    drive(tr, x0, s, keepouts, log, false)
}

/// Runs a refinement round of the convex method on `tr` from `x0` (the previous round's solution),
/// solving the airframes in `touched` (those the round's new points are on) and holding the
/// others; over all airframes when `touched` holds every one, or when the partial round fails
/// (module doc).
pub fn solve_round(
    tr: &Transcription,
    x0: &[f64],
    touched: &[usize],
    s: &ConvexSettings,
    log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> ConvexResult {
    round(tr, x0, touched, s, log, true, true)
}

/// The iteration, with repairs when `repair`: a step that asks for one gets a round over its
/// airframes from the step (whose own whole-program fallback does not repair, so repairs do not
/// nest), within the iterations the step left. Its coupled airframes are solved in turn
/// ([`in_turn`]) as in a refinement round: the step meets every node constraint but the
/// separation of the pairs the repair concerns, whose airframes are all solved, so the held ones
/// meet theirs as the sweep needs.
fn drive(
    tr: &Transcription,
    x0: &[f64],
    s: &ConvexSettings,
    keepouts: &[Keepout],
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    repair: bool,
) -> ConvexResult {
    let mut it = Iteration::new(tr, x0, s, keepouts);
    while let Some(rep) = it.run(
        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
        repair,
    ) {
        let r = round(
            tr,
            &rep.step,
            &rep.airframes,
            &ConvexSettings {
                max_iterations: it.iterations_left(),
                ..*s
            },
            log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
            false,
            true,
        );
        it.repaired(r);
    }
    it.finish()
}

/// [`solve_round`], whose whole-program fallback repairs steps only when `repair`; with
/// [`ConvexSettings::separable`], the touched airframes apart where no separation row couples
/// them ([`decomposed`]), else together.
fn round(
    tr: &Transcription,
    x0: &[f64],
    touched: &[usize],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    repair: bool,
    in_turn_coupled: bool,
) -> ConvexResult {
    if !s.separable {
        return round_together(tr, x0, touched, s, log, repair);
    }
    let na = tr.airframes();
    let ids: Vec<usize> = (0..na).filter(|i| touched.is_empty() || touched.contains(i)).collect();
    let spent = match decomposed(
        tr,
        x0,
        &ids,
        s,
        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
        true,
        in_turn_coupled,
    ) {
        Ok(r) => return r,
        Err(spent) => spent,
    };
    with_spent(spent, s, x0, |st| round_together(tr, x0, touched, st, log, repair))
}

/// A round over the airframes in `touched` as one program (all of them when `touched` is empty
/// or holds every one), falling back to the whole program when a partial round fails.
fn round_together(
    tr: &Transcription,
    x0: &[f64],
    touched: &[usize],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    repair: bool,
) -> ConvexResult {
    let na = tr.airframes();
    if touched.is_empty() || (0..na).all(|i| touched.contains(&i)) {
        return drive(tr, x0, s, &[], log, repair);
    }
    let part = match partial(
        tr,
        x0,
        touched,
        s,
        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
    ) {
        Ok(merged) => return merged,
        Err(part) => part,
    };
    // The whole round, within the iterations the partial one left.
    let left = s.max_iterations.saturating_sub(part.iterations);
    if left == 0 {
        // Out of iterations: the round ends where it began (`part.x` is the partial program's).
        return ConvexResult {
            x: x0.to_vec(),
            status: Status::IterationLimit,
            conflicts: Vec::new(),
            ..part
        };
    }
    let mut full = drive(
        tr,
        x0,
        &ConvexSettings {
            max_iterations: left,
            ..*s
        },
        &[],
        log,
        repair,
    );
    full.add_counts(&part);
    full
}

/// The partial round of [`solve_round`] alone: the airframes in `touched` (some, not all)
/// solved, the others held at `x0`. `Ok` with the merged iterate when the partial round converged
/// and the merge meets every node constraint of `tr`; `Err` with the partial round's own result
/// (for its iteration count and times) otherwise. Its iteration never repairs a step itself.
fn partial(
    tr: &Transcription,
    x0: &[f64],
    touched: &[usize],
    s: &ConvexSettings,
    log: Option<&mut dyn FnMut(&IterationRecord)>,
) -> Result<ConvexResult, ConvexResult> {
    let ids: Vec<usize> = (0..tr.airframes()).filter(|i| touched.contains(i)).collect();
    debug_assert!(
        !ids.is_empty() && ids.len() < tr.airframes(),
        "a partial round solves some airframes, not all"
    );
    let part = solve_part(tr, x0, &ids, s, log, true, Crowding::Check);
    merge(tr, x0, std::slice::from_ref(&part), Check::All)
}

/// One part of a round: the airframes `ids` of `tr` solved as a program of their own from `x0`,
/// keeping `s_min` from the others held at `x0` ([`keepouts`]), with `t_f` at least the current
/// one when `floor` (a refinement round only adds constraints).
struct Part {
    ids: Vec<usize>,
    sub: Transcription,
    /// The program's start (`x0` on `ids`).
    y0: Vec<f64>,
    r: ConvexResult,
    /// Some held airframe was near enough to enter the program as keep-outs (or crowded by it,
    /// [`Crowding::Retry`]).
    held_near: bool,
}

impl Part {
    /// The part's `σ` at its solution.
    fn sigma(&self) -> f64 {
        self.r.x[self.sub.isig()]
    }

    /// Whether the part raised `σ` above `sigma` (by more than [`RAISE_TOL`]) with held airframes
    /// near: a raise they may have made ([`settle_raise`]).
    fn raises_beside_held(&self, sigma: f64) -> bool {
        self.sigma() > sigma * (1.0 + RAISE_TOL) && self.held_near
    }
}

fn solve_part(
    tr: &Transcription,
    x0: &[f64],
    ids: &[usize],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    floor: bool,
    crowding: Crowding,
) -> Part {
    let map = tr.subset_map(ids);
    let limits = Limits {
        tf_min: if floor {
            tr.limits.tf_min.max(tr.tf(x0))
        } else {
            tr.limits.tf_min
        },
        ..tr.limits
    };
    let (sub, y0) = tr.subset(ids, limits, x0);
    let mut ko: Vec<Keepout> = keepouts(tr, x0, &map, s.band_m).into_iter().map(|(_, o)| o).collect();
    let mut fwd = |rec: &IterationRecord| {
        if let Some(f) = log.as_mut() {
            f(rec)
        }
    };
    let mut r = solve_with(&sub, &y0, s, &ko, Some(&mut fwd));
    let retries = match crowding {
        Crowding::Retry if tr.rate_weight == 0.0 => CROWD_SOLVES,
        _ => 0,
    };
    for _ in 0..retries {
        if r.status != Status::Converged {
            break;
        }
        let crowd: Vec<Keepout> = crowded(tr, x0, &map, &sub, &r.x)
            .into_iter()
            .map(|(_, o)| o)
            .filter(|o| !ko.contains(o))
            .collect();
        if crowd.is_empty() {
            break;
        }
        ko.extend(crowd);
        let Ok(left) = budget_left(s, Some(&r)) else { break };
        let mut again = solve_with(&sub, &y0, &left, &ko, Some(&mut fwd));
        again.add_counts(&r);
        r = again;
    }
    Part {
        ids: ids.to_vec(),
        sub,
        y0,
        r,
        held_near: !ko.is_empty(),
    }
}

/// What [`solve_part`] does where its solution crowds a held airframe beyond the band's keep-outs
/// (comes within `s_min` of it at a node or point that is not a keep-out). With a control-rate
/// term (a flight plan) it always checks: a part then moves wherever that term prefers at its
/// floor, and on the sweep's 12-airframe seed-2 flight plan the retries left it crowding the held
/// airframes between the nodes round after round, to the round limit (docs/planner.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Crowding {
    /// Solves again keeping from those points too, up to [`CROWD_SOLVES`] times: for a step of
    /// [`in_turn`], whose held airframes stay where they are and whose raises of `σ` are settled
    /// ([`settle_raise`]); the merge's check would otherwise fail and the round fall back to a
    /// whole one.
    Retry,
    /// Leaves it to the merge's check: the parts of a round solved apart move together, and a
    /// keep-out from where another part was would raise `σ` for nothing.
    Check,
}

/// Solves of a part beyond its first that [`Crowding::Retry`] spends on the points crowded.
const CROWD_SOLVES: usize = 2;

/// The held airframes' points (every node and refinement separation point, as [`keepouts`] with
/// no band) that `y`, a solution of the program `sub` of the airframes `map` marks, comes within
/// `s_min` of; each with the held airframe.
fn crowded(
    tr: &Transcription,
    x0: &[f64],
    map: &[Option<usize>],
    sub: &Transcription,
    y: &[f64],
) -> Vec<(usize, Keepout)> {
    keepouts(tr, x0, map, f64::INFINITY)
        .into_iter()
        .filter(|(_, o)| {
            let at = match o.node {
                Some(k) => sub.node_pos(y, o.i, k),
                None => sub.pos_at(y, o.i, &o.basis),
            };
            dist(at, o.p) < tr.sep
        })
        .collect()
}

/// Relative rise of `σ` in a merge below which the held airframes count as unchanged for its
/// check ([`Check::Parts`]): it moves their constraints by about that fraction of their
/// magnitude (a thrust of 20 m/s² by 2e-8 m/s²), far below [`HELD_TOL`]; parts that end at their
/// floor end within about 1e-10 of it.
const STRETCH_TOL: f64 = 1e-9;

/// What [`merge`] checks of the merged iterate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Check {
    /// Every node constraint of the program.
    All,
    /// Those the parts change, where `σ` rose by at most [`STRETCH_TOL`] (the held airframes then
    /// are as in `x0`, up to that stretch): the parts' own constraints and their separation from
    /// every airframe. For an `x0` that itself meets the program's constraints on the held
    /// airframes.
    Parts,
}

/// The parts merged into `tr`'s iterate: every airframe at the largest σ of the parts (each
/// stretched to it, which keeps it feasible, module doc), the airframes of no part held at `x0`.
/// `Ok` if every part converged and the merge meets the node constraints of `tr` that `check`
/// names (the separation between parts and from the held airframes included); `Err` with the
/// parts' summed counts otherwise.
fn merge(tr: &Transcription, x0: &[f64], parts: &[Part], check: Check) -> Result<ConvexResult, ConvexResult> {
    let sigma = parts.iter().map(Part::sigma).fold(f64::NEG_INFINITY, f64::max);
    let mut sum = parts[0].r.clone();
    for p in &parts[1..] {
        sum.add_counts(&p.r);
        sum.provisional |= p.r.provisional;
        if p.r.status != Status::Converged && sum.status == Status::Converged {
            sum.status = p.r.status;
            sum.conflicts = p.r.conflicts.clone();
        }
    }
    if parts.iter().any(|p| p.r.status != Status::Converged) {
        return Err(sum);
    }
    let mut x = hold_at_sigma(tr, x0, sigma);
    for p in parts {
        // The part at the common σ as it is (stretching by nothing is not exact in floating point).
        let y = if p.sigma() == sigma {
            p.r.x.clone()
        } else {
            hold_at_sigma(&p.sub, &p.r.x, sigma)
        };
        for (a, &i) in p.ids.iter().enumerate() {
            p.sub.copy_airframe_to(&y, a, tr, &mut x, i);
        }
    }
    // The argument above, checked on the merged iterate: it also covers the node separation of
    // the parts from each other and from the held airframes beyond the keep-outs' band, and the
    // linearised lower thrust bound of a scenario with `thrust_max < 0`, which the argument does
    // not.
    let violation = if check == Check::Parts && sigma <= x0[tr.isig()] * (1.0 + STRETCH_TOL) {
        let ids: Vec<usize> = parts.iter().flat_map(|p| p.ids.iter().copied()).collect();
        max_node_violation_of(tr, &x, tr.sep, &ids)
    } else {
        max_node_violation(tr, &x, tr.sep)
    };
    if violation > HELD_TOL {
        return Err(sum);
    }
    Ok(ConvexResult {
        x,
        airframes_solved: parts.iter().map(|p| p.ids.len()).sum(),
        repairs: 0,
        ..sum
    })
}

/// The airframes `ids` in groups that no separation row of the coming subproblems couples at
/// `x0`: two airframes join when a node pair of them is within `s_min + band_m` or a refinement
/// separation point joins them.
fn components(tr: &Transcription, x0: &[f64], ids: &[usize], band_m: f64) -> Vec<Vec<usize>> {
    let na = tr.airframes();
    let mut root: Vec<usize> = (0..na).collect();
    fn find(root: &mut [usize], i: usize) -> usize {
        let mut r = i;
        while root[r] != r {
            r = root[r];
        }
        root[i] = r;
        r
    }
    let join = |root: &mut Vec<usize>, i: usize, j: usize| {
        let (a, b) = (find(root, i), find(root, j));
        if a != b {
            root[a.max(b)] = a.min(b);
        }
    };
    for (n, &i) in ids.iter().enumerate() {
        for &j in &ids[n + 1..] {
            if (0..tr.lg.k).any(|k| dist(tr.node_pos(x0, i, k), tr.node_pos(x0, j, k)) < tr.sep + band_m) {
                join(&mut root, i, j);
            }
        }
    }
    for pc in &tr.extra {
        if let PointConstraint::Separation { i, j, .. } = pc {
            if ids.contains(i) && ids.contains(j) {
                join(&mut root, *i, *j);
            }
        }
    }
    let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
    for &i in ids {
        let r = find(&mut root, i);
        match groups.iter_mut().find(|g| g.0 == r) {
            Some(g) => g.1.push(i),
            None => groups.push((r, vec![i])),
        }
    }
    let groups: Vec<Vec<usize>> = groups.into_iter().map(|g| g.1).collect();
    groups
}

/// A round over the airframes `ids` solved apart by [`components`], merged ([`merge`]), or `None`
/// if they form one component, or a part does not converge, or the merge fails its check (the
/// caller then solves them together); with the parts' counts spent either way. With
/// `in_turn_coupled` (a refinement round), where separation rows couple some of them, they are
/// first solved one airframe at a time ([`in_turn`]), and apart by components only where that
/// raised `t_f`.
fn decomposed(
    tr: &Transcription,
    x0: &[f64],
    ids: &[usize],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    floor: bool,
    in_turn_coupled: bool,
) -> Result<ConvexResult, Option<ConvexResult>> {
    let comps = components(tr, x0, ids, s.band_m);
    let mut spent = None;
    if in_turn_coupled && comps.iter().any(|c| c.len() > 1) {
        match in_turn(
            tr,
            x0,
            &comps,
            s,
            log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
            floor,
        ) {
            Turn::Done(r) => return Ok(r),
            Turn::Failed(r) => return Err(Some(r)),
            Turn::Raised(r) => spent = Some(r),
        }
    }
    if comps.len() < 2 {
        return Err(spent);
    }
    let budget = match budget_left(s, spent.as_ref()) {
        Ok(b) => b,
        Err(r) => return Err(Some(r)),
    };
    let out = solve_parts(tr, x0, &comps, &budget, log, floor, Crowding::Check)
        .and_then(|parts| merge(tr, x0, &parts, Check::All));
    let add = |mut r: ConvexResult| {
        if let Some(sp) = &spent {
            r.add_counts(sp);
        }
        r
    };
    out.map(add).map_err(|r| Some(add(r)))
}

/// How a round [`in_turn`] ended, each with the counts spent: done; a step needed a larger `t_f`
/// than the round had reached while a held airframe was in the way and settling it failed
/// ([`settle_raise`]: the round is solved by components instead); a step did not converge or its
/// merge failed the check.
enum Turn {
    Done(ConvexResult),
    Raised(ConvexResult),
    Failed(ConvexResult),
}

/// Relative rise of `σ` in a step of a coupled component that [`in_turn`] takes for a raise of
/// `t_f` (a part ends at its floor to about 1e-10).
const RAISE_TOL: f64 = 1e-7;

/// A round whose touched airframes separation rows couple, solved as one Gauss-Seidel sweep: the
/// airframes no row couples first, apart and merged as in [`decomposed`]; then each airframe of a
/// coupled component alone, in turn, keeping `s_min` from the others where the round has put them
/// so far, each merged before the next starts. Each step only adds constraints to what the held
/// airframes already meet, so the argument of the module doc holds at every step, and the merge
/// checks it (until its turn, an airframe of a coupled component does not meet the round's new
/// points on it, so the merges before the last are checked without them). An airframe does not
/// move one held beside it aside, so a step that needs a larger `t_f` than the round had reached
/// with a held airframe near is settled ([`settle_raise`]): it stands where the raise is its own,
/// the airframes in its way join it where they are not, and the sweep ends ([`Turn::Raised`])
/// where neither holds. A step alone keeps from the held points it crowds as well
/// ([`Crowding::Retry`]). On paper10 the coupled pair (airframes 7 and 8) then costs two
/// one-airframe programs of our interior-point method per round instead of one of two airframes
/// in clarabel (docs/planner.md, stop 25); on 40 generated airframes a round is a sweep of
/// one-airframe programs and a group or two instead of one clarabel program over a component of
/// 14-40 airframes (stop 28).
fn in_turn(
    tr: &Transcription,
    x0: &[f64],
    comps: &[Vec<usize>],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    floor: bool,
) -> Turn {
    let mut apart: Vec<Vec<usize>> = comps.iter().filter(|c| c.len() == 1).cloned().collect();
    // The coupled airframes yet to have their turn, in order; a step removes those it solved (a
    // group those of its airframes it took in, [`settle_raise`]).
    let mut pending: Vec<usize> = comps.iter().filter(|c| c.len() > 1).flatten().copied().collect();
    // The airframes the round solves: its components', and those a group took in.
    let mut solved: Vec<usize> = comps.concat();
    let mut x = x0.to_vec();
    let mut spent: Option<ConvexResult> = None;
    loop {
        let step = match (apart.is_empty(), pending.first()) {
            (false, _) => std::mem::take(&mut apart),
            (true, Some(&i)) => vec![vec![i]],
            (true, None) => break,
        };
        let budget = match budget_left(s, spent.as_ref()) {
            Ok(b) => b,
            Err(sum) => return Turn::Failed(sum),
        };
        let sigma_before = x[tr.isig()];
        let mut raised = false;
        // One part alone holds every other airframe where it is.
        let crowding = if step.len() == 1 {
            Crowding::Retry
        } else {
            Crowding::Check
        };
        let merged = solve_parts(
            tr,
            &x,
            &step,
            &budget,
            log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
            floor,
            crowding,
        )
        .and_then(|mut parts| {
            if let [p] = &mut parts[..] {
                if p.raises_beside_held(sigma_before) {
                    match settle_raise(
                        tr,
                        &x,
                        p,
                        &budget,
                        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
                        floor,
                    ) {
                        Settled::Stands => {}
                        Settled::Group(group) => {
                            for &i in &group.ids {
                                if !solved.contains(&i) {
                                    solved.push(i);
                                }
                            }
                            *p = *group;
                        }
                        Settled::Raised => raised = true,
                    }
                }
            } else {
                raised = parts.iter().any(|p| p.raises_beside_held(sigma_before));
            }
            pending.retain(|i| !parts.iter().any(|p| p.ids.contains(i)));
            let check = (!pending.is_empty()).then(|| without_points_on(tr, &pending));
            merge(check.as_ref().unwrap_or(tr), &x, &parts, Check::Parts)
        });
        // This step's outcome, with the counts of the steps before it.
        let (mut sum, ok) = match merged {
            Ok(r) => (r, true),
            Err(r) => (r, false),
        };
        if let Some(before) = spent.take() {
            sum.add_counts(&before);
            sum.provisional |= before.provisional;
        }
        if !ok {
            return Turn::Failed(sum);
        }
        if raised {
            return Turn::Raised(sum);
        }
        x.clone_from(&sum.x);
        spent = Some(sum);
    }
    let mut r = spent.expect("a coupled component has airframes");
    r.airframes_solved = solved.len();
    Turn::Done(r)
}

/// A step of [`in_turn`] whose part `p` raised `σ` with keep-outs from held airframes on it,
/// settled where the held airframes do not make that raise: `p` solved again without them needs as
/// large a `σ` (the raise is its own; a joint program over it and them cannot end lower, its
/// airframes' own constraints being the same), and `p` stands; or, where that free solution needs
/// less, the held airframes it comes within `s_min` of were in the way, they join `p`, and the
/// group, solved as one part keeping from the rest, stands where its raise is its own in the same
/// sense. `p`, or the group, carries the probes' counts.
fn settle_raise(
    tr: &Transcription,
    x: &[f64],
    p: &mut Part,
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    floor: bool,
) -> Settled {
    let free_solve = |part: &Part, log: &mut Option<&mut dyn FnMut(&IterationRecord)>| {
        solve_with(
            &part.sub,
            &part.y0,
            s,
            &[],
            log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
        )
    };
    let free = free_solve(p, &mut log);
    p.r.add_counts(&free);
    if own_raise(p, &free) {
        return Settled::Stands;
    }
    let way = match free.status {
        Status::Converged => in_the_way(tr, x, p, &free.x),
        _ => Vec::new(),
    };
    if way.is_empty() {
        return Settled::Raised;
    }
    let mut ids: Vec<usize> = p.ids.iter().chain(&way).copied().collect();
    ids.sort_unstable();
    let mut group = solve_part(
        tr,
        x,
        &ids,
        s,
        log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
        floor,
        Crowding::Retry,
    );
    group.r.add_counts(&p.r);
    if group.r.status == Status::Converged && group.raises_beside_held(x[tr.isig()]) {
        let free = free_solve(&group, &mut log);
        group.r.add_counts(&free);
        if !own_raise(&group, &free) {
            p.r.clone_from(&group.r);
            return Settled::Raised;
        }
    }
    Settled::Group(Box::new(group))
}

/// How [`settle_raise`] settled a step's raise of `σ`.
enum Settled {
    /// The raise is the step's own: its part stands.
    Stands,
    /// Held airframes were in the way: this part over the step's airframes and theirs replaces
    /// the step's.
    Group(Box<Part>),
    /// Neither: the sweep ends ([`Turn::Raised`]).
    Raised,
}

/// Whether `free`, part `p` solved without its keep-outs, needs as large a `σ` as `p` did.
fn own_raise(p: &Part, free: &ConvexResult) -> bool {
    free.status == Status::Converged && free.x[p.sub.isig()] >= p.sigma() * (1.0 - RAISE_TOL)
}

/// The held airframes (those of no part) that `y`, a solution of part `p`'s program, comes
/// within `s_min` of at a node or a refinement separation point, their positions as in `x`.
fn in_the_way(tr: &Transcription, x: &[f64], p: &Part, y: &[f64]) -> Vec<usize> {
    let mut way: Vec<usize> = crowded(tr, x, &tr.subset_map(&p.ids), &p.sub, y)
        .into_iter()
        .map(|(j, _)| j)
        .collect();
    way.sort_unstable();
    way.dedup();
    way
}

/// `tr` without the refinement points on the airframes `ids`.
fn without_points_on(tr: &Transcription, ids: &[usize]) -> Transcription {
    let mut out = tr.clone();
    out.extra
        .retain(|pc| !point_airframes(pc).iter().flatten().any(|i| ids.contains(i)));
    out
}

/// The parts `comps` of a round solved from `x0`, on [`ConvexSettings::part_threads`] threads
/// when there is no log to write; `Err` with `IterationLimit` when they need more iterations than
/// `s` leaves.
fn solve_parts(
    tr: &Transcription,
    x0: &[f64],
    comps: &[Vec<usize>],
    s: &ConvexSettings,
    mut log: Option<&mut dyn FnMut(&IterationRecord)>,
    floor: bool,
    crowding: Crowding,
) -> Result<Vec<Part>, ConvexResult> {
    let threads = s.part_threads.clamp(1, comps.len());
    if threads > 1 && log.is_none() {
        // The parts are independent: each on the next free thread ([`crate::par::map`]), with the
        // whole budget (a part's result does not depend on its limit unless it reaches it), the
        // sum checked after; the largest first, so that a coupled component is not left to start
        // last (paper10's first round: three airframes in clarabel, 27 ms, beside seven of 3 ms).
        let mut order: Vec<usize> = (0..comps.len()).collect();
        order.sort_by_key(|&c| std::cmp::Reverse(comps[c].len()));
        let solved = crate::par::map(threads, comps.len(), |n| {
            solve_part(tr, x0, &comps[order[n]], s, None, floor, crowding)
        });
        let mut by_comp: Vec<(usize, Part)> = order.into_iter().zip(solved).collect();
        by_comp.sort_by_key(|&(c, _)| c);
        let parts: Vec<Part> = by_comp.into_iter().map(|(_, p)| p).collect();
        if parts.iter().map(|p| p.r.iterations).sum::<usize>() > s.max_iterations {
            let mut sum = parts[0].r.clone();
            sum.iterations = s.max_iterations;
            sum.status = Status::IterationLimit;
            return Err(sum);
        }
        return Ok(parts);
    }
    let mut parts = Vec::with_capacity(comps.len());
    let mut left = s.max_iterations;
    for c in comps {
        let budget = ConvexSettings {
            max_iterations: left,
            ..*s
        };
        if left == 0 {
            break;
        }
        let part = solve_part(
            tr,
            x0,
            c,
            &budget,
            log.as_mut().map(|f| &mut **f as &mut dyn FnMut(&IterationRecord)),
            floor,
            crowding,
        );
        left = left.saturating_sub(part.r.iterations);
        parts.push(part);
    }
    if parts.len() < comps.len() {
        let mut sum = parts[0].r.clone();
        sum.iterations = s.max_iterations;
        sum.status = Status::IterationLimit;
        return Err(sum);
    }
    Ok(parts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lg::LegendreGauss;

    /// Three airframes crossing at the origin and a fourth, 200 m away, on the longest leg: it
    /// sets `t_f`, and no node pair of it comes near the others.
    fn four() -> Transcription {
        four_with_rate(0.0)
    }

    fn four_with_rate(rate_weight: f64) -> Transcription {
        let lim = crate::convex::tests::limits();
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
            rate_weight,
        )
    }

    fn solved() -> (Transcription, Vec<f64>) {
        solved_from(four())
    }

    fn solved_from(tr: Transcription) -> (Transcription, Vec<f64>) {
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let r = solve(&tr, &x0, &ConvexSettings::default(), None);
        assert_eq!(r.status, Status::Converged);
        (tr, r.x)
    }

    /// A speed point (0.9 v_max between two nodes mid-flight) on airframe 3, the one that sets t_f.
    fn speed_point(tr: &mut Transcription) {
        let tau = 0.5 * (tr.lg.tau[4] + tr.lg.tau[5]);
        tr.add_points(vec![PointConstraint::State {
            i: 3,
            comp: 4,
            tau,
            basis: tr.lg.state_basis(tau),
            upper: true,
            limit: 9.0,
        }]);
    }

    /// [`in_turn`] over `comps` (a refinement round, `t_f` floored), which must end `Done`, with
    /// the number of subproblems its log saw: every subproblem it solved is counted (the steps'
    /// counts, and their probes', add up).
    fn done_in_turn(tr: &Transcription, x: &[f64], comps: &[Vec<usize>], s: &ConvexSettings) -> (ConvexResult, usize) {
        let mut logged = 0;
        let mut count = |_: &IterationRecord| logged += 1;
        let turn = match in_turn(tr, x, comps, s, Some(&mut count), true) {
            Turn::Done(r) => r,
            Turn::Raised(_) => panic!("raised t_f"),
            Turn::Failed(r) => panic!("failed: {:?}", r.status),
        };
        assert_eq!(turn.iterations, logged);
        (turn, logged)
    }

    /// The argument of the module doc, checked on the constraints themselves: a solution held at a
    /// 10 % larger σ meets every node constraint of the convex program; at a 10 % smaller one it
    /// does not (the speed and thrust cones tighten), so the direction of the argument matters.
    #[test]
    fn held_airframes_stay_feasible_only_when_sigma_rises() {
        let (tr, x) = solved();
        let sig = x[tr.isig()];
        assert!(max_node_violation(&tr, &x, tr.sep) < 1e-6);
        let up = hold_at_sigma(&tr, &x, 1.1 * sig);
        assert!((up[tr.isig()] - 1.1 * sig).abs() < 1e-12 * sig);
        let v_up = max_node_violation(&tr, &up, tr.sep);
        assert!(v_up < 1e-6, "held at 1.1 σ: violation {v_up}");
        let down = hold_at_sigma(&tr, &x, 0.9 * sig);
        let v_down = max_node_violation(&tr, &down, tr.sep);
        assert!(v_down > 1e-2, "held at 0.9 σ: violation only {v_down}");
    }

    /// The check of a merge over some airframes ([`max_node_violation_of`]) against the whole
    /// check, on the solved four with airframe 1 moved: up onto airframe 0 at one node (their
    /// separation), beyond the speed bound at another (its own rows), and 0 and 1 joined by a
    /// refinement separation point. Over `[1]` it finds the whole check's violation; over `[3]`
    /// and `[2, 3]` (untouched, far from 1) what the whole check finds on the solved iterate; with
    /// airframe 0 moved next to 1 instead, over `[1]`, their distance.
    #[test]
    fn a_merge_checked_over_its_parts_finds_what_the_whole_check_finds() {
        let (mut tr, x) = solved();
        let tau = 0.5 * (tr.lg.tau[2] + tr.lg.tau[3]);
        tr.extra.push(PointConstraint::Separation {
            i: 0,
            j: 1,
            tau,
            basis: tr.lg.state_basis(tau),
        });
        let base = max_node_violation(&tr, &x, tr.sep);
        let mut y = x.clone();
        let (k0, k1) = (3, 8);
        let p0 = tr.node_pos(&x, 0, k0);
        for c in 0..3 {
            y[tr.ix(1, k0, c)] = p0[c] + [1.0, 0.5, 0.0][c];
        }
        let b = tr.ix(1, k1, 3);
        y[b] *= 3.0;
        let whole = max_node_violation(&tr, &y, tr.sep);
        assert!(whole > 1.0, "the moves must violate: {whole}");
        let over_1 = max_node_violation_of(&tr, &y, tr.sep, &[1]);
        assert!(
            (over_1 - whole).abs() <= 1e-12 * whole,
            "over [1]: {over_1} against {whole}"
        );
        for ids in [&[3][..], &[2, 3][..]] {
            let v = max_node_violation_of(&tr, &y, tr.sep, ids);
            assert!(v <= base + 1e-12, "over {ids:?}: {v} against {base} before the moves");
        }
        // Airframe 0 (outside the check) moved 0.5 m from airframe 1 at node k0: its own rows
        // are not checked, its separation from 1 is, to the distance computed here.
        let mut w = x.clone();
        let p1 = tr.node_pos(&x, 1, k0);
        for c in 0..3 {
            w[tr.ix(0, k0, c)] = p1[c] + [0.3, 0.4, 0.0][c];
        }
        let over = max_node_violation_of(&tr, &w, tr.sep, &[1]);
        assert!(
            (over - (tr.sep - 0.5)).abs() < 1e-9,
            "separation from a held airframe: {over}"
        );
    }

    /// A round that adds a speed point (0.9 v_max between two nodes mid-flight) to the airframe
    /// that sets t_f solves that airframe alone, and ends where the round over all four ends: same
    /// t_f to 1e-7 relative, every node constraint of the full program met.
    #[test]
    fn a_partial_round_matches_the_full_round() {
        let (mut tr, x) = solved();
        speed_point(&mut tr);
        let s = ConvexSettings::default();
        let part = solve_round(&tr, &x, &[3], &s, None);
        assert_eq!(part.airframes_solved, 1);
        let full = solve(&tr, &x, &s, None);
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
        let v = max_node_violation(&tr, &part.x, tr.sep);
        assert!(v < 1e-6, "partial round: node violation {v}");
    }

    /// A refinement round over two airframes that separation rows couple (0 and 1 cross at the
    /// origin), each held back 0.5 m by a new point at the crossing: solved in turn, one airframe
    /// at a time, to the t_f it started from (airframe 3 sets it), with every node constraint of
    /// the whole program and both points met; the round that solves the two together (clarabel)
    /// ends at no smaller t_f, so the pair lost nothing by being solved apart.
    #[test]
    fn a_coupled_pair_is_solved_in_turn() {
        let (mut tr, x) = solved();
        let s = ConvexSettings {
            separable: true,
            ..ConvexSettings::default()
        };
        let comps = components(&tr, &x, &[0, 1], s.band_m);
        assert_eq!(comps, vec![vec![0, 1]], "the test needs 0 and 1 coupled");
        let tau = 0.5 * (tr.lg.tau[4] + tr.lg.tau[5]);
        let basis = tr.lg.state_basis(tau);
        let (p0, p1) = (tr.pos_at(&x, 0, &basis)[0], tr.pos_at(&x, 1, &basis)[0]);
        let point = |i: usize, upper: bool, limit: f64| PointConstraint::State {
            i,
            comp: 0,
            tau,
            basis: basis.clone(),
            upper,
            limit,
        };
        tr.add_points(vec![point(0, true, p0 - 0.5), point(1, false, p1 + 0.5)]);
        assert!(max_node_violation(&tr, &x, tr.sep) > 0.4, "the points must bind at x");
        let (turn, logged) = done_in_turn(&tr, &x, &comps, &s);
        assert!(logged >= 2, "one subproblem at least per airframe: {logged}");
        let together = round(&tr, &x, &[0, 1], &s, None, true, false);
        for (name, r) in [("in turn", &turn), ("together", &together)] {
            assert_eq!(r.status, Status::Converged, "{name}");
            assert_eq!(r.airframes_solved, 2, "{name}");
            let v = max_node_violation(&tr, &r.x, tr.sep);
            assert!(v < 1e-6, "{name}: node violation {v}");
        }
        let (t0, tt, tj) = (tr.tf(&x), tr.tf(&turn.x), tr.tf(&together.x));
        assert!(tt >= t0 && tt <= t0 * (1.0 + 1e-7), "in turn: t_f {t0} -> {tt}");
        assert!(tj >= tt * (1.0 - 1e-7), "together {tj} below in turn {tt}");
        // The public round takes the same path.
        let public = solve_round(&tr, &x, &[0, 1], &s, None);
        assert_eq!(public.x, turn.x);
    }

    /// A flight plan's round (control-rate weight, level arrival) solves the touched airframe alone
    /// too: the held ones keep their node positions and velocities and their thrust differences (the
    /// rate term), t_f does not fall, every node constraint of the full program holds, and t_f ends
    /// within 1e-4 relative of the round over all four.
    #[test]
    fn a_partial_flight_round_holds_the_others_and_their_rate_term() {
        let mut tr = four_with_rate(1e-2);
        tr.level_at_end = true;
        let (mut tr, x) = solved_from(tr);
        speed_point(&mut tr);
        let s = ConvexSettings::default();
        let part = solve_round(&tr, &x, &[3], &s, None);
        assert_eq!(part.status, Status::Converged);
        assert_eq!(part.airframes_solved, 1);
        let v = max_node_violation(&tr, &part.x, tr.sep);
        assert!(v < 1e-6, "partial flight round: node violation {v}");
        assert!(
            tr.tf(&part.x) >= tr.tf(&x),
            "t_f fell: {} from {}",
            tr.tf(&part.x),
            tr.tf(&x)
        );
        // F̂, the control the rate term weighs.
        let thrust = |x: &[f64], i: usize, k: usize| crate::convex::layout::f_hat(&tr, x, i, k);
        for i in 0..3 {
            for k in 0..tr.lg.k {
                for c in 0..6 {
                    assert_eq!(
                        part.x[tr.ix(i, k, c)],
                        x[tr.ix(i, k, c)],
                        "airframe {i} node {k} state {c}"
                    );
                }
                if k + 1 < tr.lg.k {
                    let (a0, a1) = (thrust(&x, i, k), thrust(&x, i, k + 1));
                    let (b0, b1) = (thrust(&part.x, i, k), thrust(&part.x, i, k + 1));
                    for c in 0..3 {
                        let (da, db) = (a1[c] - a0[c], b1[c] - b0[c]);
                        assert!(
                            (da - db).abs() < 1e-9 * (1.0 + da.abs()),
                            "airframe {i} node {k}: ΔF̂ {db} against {da}"
                        );
                    }
                }
            }
        }
        let full = solve(&tr, &x, &s, None);
        assert_eq!(full.status, Status::Converged);
        let (tp, tfull) = (tr.tf(&part.x), tr.tf(&full.x));
        assert!(
            (tp - tfull).abs() < 1e-4 * tfull,
            "partial t_f {tp} against full {tfull}"
        );
        // Airframe 0 alone would trade σ down against its rate term; the round keeps t_f, which
        // the held airframe 3 needs, and solves airframe 0 alone.
        let other = solve_round(&tr, &part.x, &[0], &s, None);
        assert_eq!(other.status, Status::Converged);
        assert_eq!(other.airframes_solved, 1);
        assert!(tr.tf(&other.x) >= tp, "t_f fell: {} from {tp}", tr.tf(&other.x));
    }

    /// The keep-outs of a round that solves airframe 0: the held positions at every node where a
    /// held airframe is within `s_min + band` of it (the crossing two), none of the far fourth.
    #[test]
    fn keepouts_are_the_held_positions_near_a_solved_airframe() {
        let (tr, x) = solved();
        let band = ConvexSettings::default().band_m;
        let ko: Vec<Keepout> = keepouts(&tr, &x, &[Some(0), None, None, None], band)
            .into_iter()
            .map(|(_, o)| o)
            .collect();
        let p = |i: usize, k: usize| tr.node_pos(&x, i, k);
        let mut want = Vec::new();
        for j in 1..4 {
            for k in 0..tr.lg.k {
                if dist(p(0, k), p(j, k)) < tr.sep + band {
                    want.push((j, k));
                }
            }
        }
        assert!(want.iter().any(|w| w.0 == 1) && want.iter().any(|w| w.0 == 2));
        assert!(want.iter().all(|w| w.0 != 3));
        assert_eq!(ko.len(), want.len());
        for (o, (j, k)) in ko.iter().zip(&want) {
            assert_eq!((o.i, o.node), (0, Some(*k)));
            assert_eq!(o.p, p(*j, *k));
        }
    }

    /// A keep-out holds an airframe off a fixed point on its straight path, at a node and at a
    /// point between nodes (a state basis); without it the path passes within 1 m.
    #[test]
    fn a_keepout_holds_an_airframe_off_a_fixed_point() {
        let tr = Transcription::new(
            LegendreGauss::new(11).unwrap(),
            vec![[-40.0, 0.0, -10.0]],
            vec![[40.0, 0.0, -10.0]],
            crate::convex::tests::limits(),
            5.0,
            0.0,
        );
        let x0 = crate::guess::straight(&tr, 10.0, 8.0);
        let s = ConvexSettings::default();
        let at = |x: &[f64], b: &[f64]| tr.pos_at(x, 0, b);
        let node = tr.lg.state_basis(tr.lg.tau[5]);
        let tau = 0.5 * (tr.lg.tau[6] + tr.lg.tau[7]);
        let between = tr.lg.state_basis(tau);
        let free = solve(&tr, &x0, &s, None);
        assert_eq!(free.status, Status::Converged);
        let (p_node, p_between) = (at(&free.x, &node), at(&free.x, &between));
        let near = |q: [f64; 3]| [q[0], q[1] + 1.0, q[2]];
        assert!(dist(p_node, near(p_node)) < 1.5);
        let ko = [
            Keepout {
                i: 0,
                node: Some(5),
                basis: Vec::new(),
                p: near(p_node),
            },
            Keepout {
                i: 0,
                node: None,
                basis: between.clone(),
                p: near(p_between),
            },
        ];
        let held = solve_with(&tr, &x0, &s, &ko, None);
        assert_eq!(held.status, Status::Converged);
        for (k, b) in [(0, &node), (1, &between)] {
            let d = dist(at(&held.x, b), ko[k].p);
            assert!(d >= tr.sep - 1e-6, "keep-out {k}: {d} m");
        }
        assert!(held.x[tr.isig()] > free.x[tr.isig()], "the detour costs no time");
    }

    /// The in-turn sweep over one component forced to hold all four airframes (every held
    /// airframe near, a band of 1 km): a speed point on airframe 3, which sets `t_f` far from the
    /// others, raises `σ` by airframe 3's own constraints. The raise stands (the sweep goes on to
    /// `Done`; it ended `Raised` before it was settled), at the `t_f` the round over all four
    /// together reaches, with every node constraint met.
    #[test]
    fn a_raise_of_its_own_stands_and_the_sweep_goes_on() {
        let (mut tr, x) = solved();
        speed_point(&mut tr);
        let s = ConvexSettings {
            separable: true,
            band_m: 1000.0,
            ..ConvexSettings::default()
        };
        let (turn, _) = done_in_turn(&tr, &x, &[vec![0, 1, 2, 3]], &s);
        let together = round(&tr, &x, &[0, 1, 2, 3], &s, None, true, false);
        assert_eq!(together.status, Status::Converged);
        let (t0, tt, tj) = (tr.tf(&x), tr.tf(&turn.x), tr.tf(&together.x));
        assert!(tt > t0 * (1.0 + 1e-4), "the speed point must raise t_f: {t0} -> {tt}");
        assert!((tt - tj).abs() <= 1e-6 * tj, "in turn {tt} against together {tj}");
        let v = max_node_violation(&tr, &turn.x, tr.sep);
        assert!(v < 1e-6, "node violation {v}");
    }

    /// Airframe 0 flies 80 m along the x axis and sets `t_f`; airframe 1 hovers 6 m off its line
    /// halfway; a third is far off. A point puts airframe 0, mid-flight, 2 m from where airframe
    /// 1 hovers. Held, airframe 1 is in the way: airframe 0 alone must pass it ahead or behind, at a
    /// larger `t_f`. The sweep finds it in the way, solves the two as a group (airframe 1 moves
    /// aside), and ends at the `t_f` of the round over all together, below what airframe 0 alone
    /// needs; also where airframe 1 is outside the round's components.
    #[test]
    fn an_airframe_in_the_way_joins_the_step_it_blocks() {
        let tr = Transcription::new(
            LegendreGauss::new(11).unwrap(),
            vec![[-40.0, 0.0, -10.0], [0.0, 6.0, -10.0], [200.0, -20.0, -10.0]],
            vec![[40.0, 0.0, -10.0], [0.0, 6.0, -10.0], [200.0, 20.0, -10.0]],
            crate::convex::tests::limits(),
            5.0,
            0.0,
        );
        let (mut tr, x) = solved_from(tr);
        let tau = tr.lg.tau[5];
        let point = |comp: usize, limit: f64| PointConstraint::State {
            i: 0,
            comp,
            tau,
            basis: tr.lg.state_basis(tau),
            upper: false,
            limit,
        };
        // y ≥ 4 m, and no more than 1 m below airframe 1 (NED: z ≥ z₁ − 1).
        let z1 = tr.node_pos(&x, 1, 5)[2];
        let points = vec![point(1, 4.0), point(2, z1 - 1.0)];
        tr.add_points(points);
        // A band wide enough to couple the two at x (airframe 0 passes 9.5 m from airframe 1).
        let s = ConvexSettings {
            separable: true,
            band_m: 10.0,
            ..ConvexSettings::default()
        };
        let comps = components(&tr, &x, &[0, 1, 2], s.band_m);
        assert_eq!(comps, vec![vec![0, 1], vec![2]], "the test needs 0 and 1 coupled");
        let alone = solve_part(&tr, &x, &[0], &s, None, true, Crowding::Check);
        assert_eq!(alone.r.status, Status::Converged);
        let (turn, _) = done_in_turn(&tr, &x, &comps, &s);
        let together = round(&tr, &x, &[0, 1, 2], &s, None, true, false);
        assert_eq!(together.status, Status::Converged);
        let (t_alone, tt, tj) = (alone.sub.tf(&alone.r.x), tr.tf(&turn.x), tr.tf(&together.x));
        assert!(tt <= tj * (1.0 + 1e-6), "in turn {tt} above together {tj}");
        assert!(
            t_alone > tt * (1.0 + 1e-3),
            "airframe 0 alone {t_alone} against the group's {tt}"
        );
        let v = max_node_violation(&tr, &turn.x, tr.sep);
        assert!(v < 1e-6, "node violation {v}");
        assert_eq!(turn.airframes_solved, 3);
        // Airframe 1 outside the round's components (a partial round that holds it): the group
        // takes it in all the same, and the round counts it among the airframes it solved.
        let (outside, _) = done_in_turn(&tr, &x, &[vec![0, 2]], &s);
        assert_eq!(outside.airframes_solved, 3);
        let to = tr.tf(&outside.x);
        assert!((to - tt).abs() <= 1e-6 * tt, "{to} against {tt}");
        let v = max_node_violation(&tr, &outside.x, tr.sep);
        assert!(v < 1e-6, "node violation {v}");
    }

    /// The held airframes a part's solution crowds: one node of airframe 0 put 1 m from airframe
    /// 1's there (and nothing else moved) crowds airframe 1 at that node alone.
    #[test]
    fn a_crowded_node_names_the_airframe_it_crowds() {
        let (tr, x) = solved();
        let s = ConvexSettings::default();
        let part = solve_part(&tr, &x, &[0], &s, None, true, Crowding::Check);
        assert_eq!(part.r.status, Status::Converged);
        assert!(
            in_the_way(&tr, &x, &part, &part.r.x).is_empty(),
            "the solution crowds none"
        );
        let mut y = part.r.x.clone();
        let q = tr.node_pos(&x, 1, 4);
        let b = part.sub.ix(0, 4, 0);
        y[b..b + 3].copy_from_slice(&[q[0] + 1.0, q[1], q[2]]);
        assert_eq!(in_the_way(&tr, &x, &part, &y), vec![1]);
        let crowd = crowded(&tr, &x, &tr.subset_map(&[0]), &part.sub, &y);
        assert_eq!(crowd.len(), 1, "{crowd:?}");
        assert_eq!(crowd[0].0, 1);
        assert_eq!((crowd[0].1.i, crowd[0].1.node, crowd[0].1.p), (0, Some(4), q));
    }
}
