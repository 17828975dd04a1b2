//! The sequence of subproblems of one convex program (the convex-concave procedure of the module
//! doc): linearise the separation at the iterate, solve, accept or re-solve, until a feasible step
//! no longer lowers `σ`.
//!
//! A step that brings node pairs from outside the working set below `s_min` is not accepted: it is
//! re-solved with those pairs in the set, or, where they concern few airframes and the caller
//! allows it, handed back as a `Repair` for a partial round over them ([`super::rounds`], which
//! drives this iteration). The iteration itself never starts another.

use super::assembly::{build, PROXIMAL};
use super::condensed::{schur_order, Condensed};
use super::feasibility::infeasibility_report;
use super::layout::{column_scale, distance, from_transcription, to_transcription, Layout, Where, NZ};
use super::separation::{Keepout, SepRow};
use super::subproblem::{solve_sub, SubFail, SubOut};
use crate::ipm::{self, IpmStatus};
use crate::iteration_log::IterationRecord;
use crate::status::Status;
use crate::transcription::{PointConstraint, Transcription};
use std::time::Instant;

/// A linearised separation row with more margin than this (m) at a step does not bind.
const SEP_ACTIVE_M: f64 = 1e-3;

/// Settings of the convex method's iteration.
#[derive(Debug, Clone, Copy)]
pub struct ConvexSettings {
    /// Iteration limit (subproblems solved, re-solves and repairs included).
    pub max_iterations: usize,
    /// Feasibility tolerance on separation (m) and the node constraints.
    pub tol_feas: f64,
    /// Converged when the relative change of `σ` in one step is below this (1e-6 is about 5e-7 of
    /// `t_f`): where two airframes keep contact the iteration converges only linearly, each step
    /// sliding the pair a little along its linearised row, and a tighter tolerance buys
    /// subproblems, not `t_f` (docs/planner.md). In a provisional round (`provisional`) our
    /// interior-point method solves a subproblem of at most `ipm_max_airframes` airframes to
    /// this duality gap (a larger one to 1e-8, [`ConvexSettings::ipm`]), absolute and relative to
    /// its objective (σ / σ̄ ≈ 1 and small terms), for the same reason: a closer optimum moves σ
    /// by less than the test resolves. A strict round's subproblems go to the method's default
    /// 1e-8, as the dense check's control points between the nodes need the optimum itself to
    /// settle (docs/planner.md, issue 18 stop 32) ...
    pub tol_obj: f64,
    /// ... and no position moved more than this (m).
    pub tol_step_m: f64,
    /// Initial ℓ1 penalty on separation slacks (per metre, relative to the scaled objective).
    pub slack_penalty: f64,
    /// Node pairs closer than `s_min + band` (m) enter the subproblem.
    pub band_m: f64,
    /// End at the first accepted feasible step even if it does not meet the convergence test (a
    /// provisional end, [`ConvexResult::provisional`]). The planner's rounds do: where the dense
    /// check then adds points, the subproblem that would have confirmed σ is the next round's first
    /// one anyway; where it adds none, the planner confirms with a strict round ([`crate::solve()`]).
    pub provisional: bool,
    /// A step whose outside-pair violations (see `band_m`) involve at most this fraction of the
    /// airframes is repaired by a partial round over those airframes, the others held at the step
    /// ([`super::rounds`]), instead of re-solving the whole subproblem; 0 always re-solves. A
    /// repair over few airframes costs a fraction of a whole coupled re-solve; over most of them,
    /// at the step's crowded positions, it costs more (docs/planner.md).
    pub repair_max_fraction: f64,
    /// Solve the airframes of a round apart where no separation row couples them at its start,
    /// each part with a time scale of its own, merged at the largest ([`super::rounds`]); and
    /// solve a subproblem of at most `ipm_max_airframes` airframes by [`crate::ipm`] in the
    /// condensed variables ([`super::condensed`]), or of more with few rows between them
    /// (`ipm_max_schur`), or of many (`ipm_arrow`), clarabel where that does not
    /// end solved. Three by default: paper10's
    /// first round couples three airframes, whose normal matrix of 181 variables our method
    /// factors in fewer instructions than clarabel's sparse one.
    /// Off in these settings' default, the coupled iteration the convex tests check; `planner
    /// solve` turns it on unless told `--rounds coupled` ([`crate::Rounds`]).
    pub separable: bool,
    /// See `separable` (0 here and in `ipm_max_schur`, and `ipm_arrow` off: clarabel for every
    /// subproblem).
    pub ipm_max_airframes: usize,
    /// A subproblem of more airframes than `ipm_max_airframes` goes to [`crate::ipm`] too where
    /// its Newton system's Schur complement, which that method factors densely, has at most this
    /// order ([`super::condensed::schur_order`]: eleven equalities per airframe, fourteen with a
    /// level end, and the separation rows between them). 200 by default: on 524 coupled subproblems of the sweep and
    /// of paper10 and generated scenarios, solved both ways, our method took a median 0.26-0.97
    /// of clarabel's time up to about that order and 1.15-5.8 beyond it (docs/planner.md).
    pub ipm_max_schur: usize,
    /// A subproblem beyond `ipm_max_schur` goes to [`crate::ipm`] too where its Newton system is
    /// a block arrow ([`crate::ipm::arrow`]: at least [`super::condensed::ARROW_FROM`] airframes),
    /// from a cold start: generated N = 40's first subproblem (40 airframes, 574 separation rows)
    /// in 0.61 s against clarabel's 0.73 s, its 14-airframe repair (220 keep-outs) in a fraction
    /// of clarabel's 0.22 s (docs/planner.md, stop 34).
    pub ipm_arrow: bool,
    /// Threads that solve the parts of a separable round (1: one after the other).
    pub part_threads: usize,
}

impl ConvexSettings {
    /// The settings of our interior-point method for a subproblem of `na` airframes: in a
    /// provisional round and of at most `ipm_max_airframes` to the gap at which the iteration
    /// judges σ (`tol_obj`), otherwise to the method's default (a larger part's control points
    /// between the nodes need its optimum to settle, as clarabel gave it: docs/planner.md, stop
    /// 33); feasible to the default either way.
    fn ipm(&self, na: usize) -> ipm::Settings {
        let d = ipm::Settings::default();
        let gap = if self.provisional && na <= self.ipm_max_airframes {
            self.tol_obj
        } else {
            d.tol_gap_rel
        };
        ipm::Settings {
            tol_gap_abs: gap,
            tol_gap_rel: gap,
            ..d
        }
    }
}

impl Default for ConvexSettings {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            tol_feas: 1e-6,
            tol_obj: 1e-6,
            tol_step_m: 1e-3,
            slack_penalty: 10.0,
            band_m: 3.0,
            provisional: false,
            repair_max_fraction: 0.5,
            separable: false,
            ipm_max_airframes: 3,
            ipm_max_schur: 200,
            ipm_arrow: true,
            part_threads: 1,
        }
    }
}

/// What the iteration returns.
#[derive(Debug, Clone)]
pub struct ConvexResult {
    /// Final iterate in the layout of [`Transcription`] (`Θ, T̂` recovered from `F̂`).
    pub x: Vec<f64>,
    /// `Converged`, `Infeasible`, `IterationLimit` or `NumericalFailure`.
    pub status: Status,
    /// Subproblems solved.
    pub iterations: usize,
    /// Constraints that conflict (for `Infeasible`).
    pub conflicts: Vec<String>,
    /// Seconds in clarabel.
    pub qp_s: f64,
    /// Seconds assembling the subproblems.
    pub eval_s: f64,
    /// Airframes the iteration solved (fewer than all in a partial round, [`super::rounds`]).
    pub airframes_solved: usize,
    /// The iteration ended at a feasible step that did not meet the convergence test
    /// ([`ConvexSettings::provisional`]).
    pub provisional: bool,
    /// Steps repaired by a partial round instead of a re-solve
    /// ([`ConvexSettings::repair_max_fraction`]).
    pub repairs: usize,
}

impl ConvexResult {
    /// Adds the subproblems and times `other` spent (a part, or an earlier attempt of the round).
    pub(super) fn add_counts(&mut self, other: &ConvexResult) {
        self.iterations += other.iterations;
        self.qp_s += other.qp_s;
        self.eval_s += other.eval_s;
    }
}

/// A step to repair by a partial round: its iterate and the airframes of its violated pairs.
#[derive(Debug, Clone)]
pub(super) struct Repair {
    /// The step, in the layout of [`Transcription`].
    pub(super) step: Vec<f64>,
    /// Airframes of the outside pairs the step brought below `s_min` (some, not all).
    pub(super) airframes: Vec<usize>,
}

/// The iteration's state between subproblems.
pub(super) struct Iteration<'a> {
    tr: &'a Transcription,
    s: ConvexSettings,
    keepouts: &'a [Keepout],
    lay: Layout,
    start: Instant,
    /// The iterate.
    zb: Vec<f64>,
    penalty: f64,
    /// Node pairs forced into the working set after a step violated them.
    forced: Vec<bool>,
    iterations: usize,
    status: Status,
    conflicts: Vec<String>,
    last_slack: f64,
    provisional: bool,
    repairs: usize,
    qp_s: f64,
    eval_s: f64,
    /// Set when the iteration has ended.
    finished: bool,
}

impl<'a> Iteration<'a> {
    /// The iteration on `tr` from the transcription variables `x0`, with separation rows to the
    /// fixed points `keepouts` besides those between the airframes.
    pub(super) fn new(tr: &'a Transcription, x0: &[f64], s: &ConvexSettings, keepouts: &'a [Keepout]) -> Self {
        let lay = Layout {
            na: tr.airframes(),
            k: tr.lg.k,
        };
        let npairs = lay.na * lay.na.saturating_sub(1) / 2;
        Self {
            tr,
            s: *s,
            keepouts,
            start: Instant::now(),
            zb: from_transcription(tr, x0, &lay),
            penalty: s.slack_penalty,
            forced: vec![false; npairs * lay.k],
            lay,
            iterations: 0,
            status: Status::IterationLimit,
            conflicts: Vec::new(),
            last_slack: f64::INFINITY,
            provisional: false,
            repairs: 0,
            qp_s: 0.0,
            eval_s: 0.0,
            finished: false,
        }
    }

    /// Subproblems left in the budget.
    pub(super) fn iterations_left(&self) -> usize {
        self.s.max_iterations - self.iterations
    }

    /// Solves subproblems until the iteration ends (`None`) or, when `repairable`, a step asks for
    /// a repair over few airframes (`Some`): then the caller runs the repair and reports it with
    /// [`Iteration::repaired`] before running on.
    pub(super) fn run(
        &mut self,
        mut log: Option<&mut dyn FnMut(&IterationRecord)>,
        repairable: bool,
    ) -> Option<Repair> {
        let (tr, lay) = (self.tr, &self.lay);
        let n = lay.n();
        let isig = lay.isig();
        while !self.finished && self.iterations < self.s.max_iterations {
            let s = &self.s;
            let zb = &self.zb;
            let t_eval = Instant::now();
            let mut seps = Vec::new();
            let mut p = 0;
            for i in 0..lay.na {
                for j in i + 1..lay.na {
                    for k in 0..lay.k {
                        let (row, dn) = SepRow::linearised(tr, zb, lay, i, j, Where::Node(k));
                        if dn < tr.sep + s.band_m || self.forced[p * lay.k + k] {
                            seps.push(row);
                        }
                    }
                    p += 1;
                }
            }
            for pc in &tr.extra {
                if let PointConstraint::Separation { i, j, basis, .. } = pc {
                    seps.push(SepRow::linearised(tr, zb, lay, *i, *j, Where::Basis(basis)).0);
                }
            }
            seps.extend(self.keepouts.iter().map(|ko| SepRow::keepout(tr, zb, lay, ko)));
            // With `separable`, the subproblem of a few airframes, or of more with few rows between
            // them, goes to our interior-point method in the condensed variables; clarabel solves
            // it where that does not end solved, and every other one.
            // And, with `ipm_arrow`, one of many airframes and many rows whose Newton system is a
            // block arrow, from a cold start.
            let small = lay.na <= s.ipm_max_airframes || schur_order(tr, lay.na, &seps) <= s.ipm_max_schur;
            let large = !small && s.ipm_arrow && Condensed::has_arrow(lay.na);
            let ours = s.separable && (small || large);
            let one = ours.then(|| Condensed::new(tr, lay, zb, &seps, self.penalty));
            self.eval_s += t_eval.elapsed().as_secs_f64();
            let t_qp = Instant::now();
            let mut out = None;
            if let Some(prog) = &one {
                let warm = prog.start(zb, lay);
                // From the iterate, but a large part cold: at N = 40's first subproblem the
                // iterate's crowded pairs left the first dozen steps short (38 iterations from it,
                // 32 cold; docs/planner.md, stop 34).
                let sol = ipm::solve_from(prog, &s.ipm(lay.na), (!large).then_some(&warm));
                if matches!(sol.status, IpmStatus::Solved | IpmStatus::AlmostSolved) {
                    let (z, slack) = prog.to_layout(&sol.x, lay);
                    out = Some(Ok(SubOut {
                        z,
                        slack,
                        iterations: sol.iterations as u32,
                        clean: true,
                    }));
                }
            }
            let out = out.unwrap_or_else(|| {
                let sp = build(tr, lay, zb, &seps, self.penalty);
                let col = column_scale(tr, lay, zb[isig].max(1e-6), n + seps.len());
                solve_sub(&sp, &col, n)
            });
            self.qp_s += t_qp.elapsed().as_secs_f64();
            self.iterations += 1;
            let out = match out {
                Ok(o) => o,
                Err(SubFail::Infeasible) => {
                    self.status = Status::Infeasible;
                    self.conflicts = infeasibility_report(tr);
                    self.finished = true;
                    break;
                }
                Err(SubFail::Numerical) => {
                    self.status = Status::NumericalFailure;
                    self.finished = true;
                    break;
                }
            };
            // Outside pairs the step took below s_min enter the set (a re-solve or a repair).
            let mut added = 0;
            let mut involved = vec![false; lay.na];
            let mut p = 0;
            for i in 0..lay.na {
                for j in i + 1..lay.na {
                    for k in 0..lay.k {
                        let f = &mut self.forced[p * lay.k + k];
                        if !*f {
                            let (_, dn) = distance(tr, &out.z, lay, i, j, &Where::Node(k));
                            let (_, db) = distance(tr, zb, lay, i, j, &Where::Node(k));
                            if dn < tr.sep - s.tol_feas && db >= tr.sep + s.band_m {
                                *f = true;
                                added += 1;
                                involved[i] = true;
                                involved[j] = true;
                            }
                        }
                    }
                    p += 1;
                }
            }
            let slack = out.slack.iter().fold(0.0_f64, |a, &v| a.max(v));
            // Smallest margin of a linearised separation row at the step (m).
            let sep_margin = seps
                .iter()
                .map(|r| r.margin(tr, &out.z, lay))
                .fold(f64::INFINITY, f64::min);
            let dsig = (out.z[isig] - zb[isig]).abs() / zb[isig].max(1e-9);
            let dpos = (0..lay.na * lay.k)
                .flat_map(|nk| (0..3).map(move |c| nk * NZ + c))
                .fold(0.0_f64, |a, j| a.max((out.z[j] - zb[j]).abs()));
            if let Some(f) = log.as_mut() {
                f(&IterationRecord {
                    iter: self.iterations - 1,
                    objective: out.z[isig],
                    inf_pr: slack,
                    step: dpos,
                    alpha: if added == 0 { 1.0 } else { 0.0 },
                    ls: added,
                    qp_iterations: out.iterations,
                    working: seps.len(),
                    elastic: slack > s.tol_feas,
                    penalty: self.penalty,
                    delta: PROXIMAL,
                    elapsed_s: self.start.elapsed().as_secs_f64(),
                    convex: true,
                });
            }
            // A feasible step (but for its outside pairs) that concerns few airframes is repaired
            // over those: the held ones keep the step, which meets every row among them, and stay
            // feasible at the repaired σ, which the partial round keeps at or above the step's.
            if added > 0 && repairable && self.iterations < s.max_iterations && slack <= s.tol_feas {
                let ids: Vec<usize> = (0..lay.na).filter(|&i| involved[i]).collect();
                if ids.len() < lay.na && ids.len() as f64 <= s.repair_max_fraction * lay.na as f64 {
                    return Some(Repair {
                        step: to_transcription(tr, &out.z, lay),
                        airframes: ids,
                    });
                }
            }
            if added > 0 {
                continue;
            }
            self.zb = out.z;
            if slack > s.tol_feas {
                // Slacks that do not shrink by half get a tenfold penalty.
                if slack > 0.5 * self.last_slack {
                    self.penalty *= 10.0;
                }
                self.last_slack = slack;
                if self.penalty > 1e8 {
                    self.status = Status::Infeasible;
                    self.conflicts.push(format!(
                        "separation cannot be met: slack {slack:.3e} m remains at penalty {:.1e}",
                        self.penalty
                    ));
                    self.finished = true;
                    break;
                }
                continue;
            }
            self.last_slack = slack;
            // Every accepted iterate is feasible and σ decreases monotonically (without a rate
            // weight, and but for a repair, which may end above the previous σ), so a step that no
            // longer moves σ ends the iteration; σ, not the whole objective, because a flight
            // plan's rate term keeps moving after σ has settled. Positions of airframes that do
            // not set t_f may still move (their minimiser is not unique): that is no lack of
            // convergence. A step at which no linearised separation row binds solves the true
            // problem locally (‖Δ‖ ≥ n̂ᵀΔ > s_min there): no second subproblem is needed.
            let unbound = sep_margin > SEP_ACTIVE_M;
            if unbound || (dsig <= s.tol_obj && (dpos <= s.tol_step_m || self.iterations >= 2)) {
                self.status = Status::Converged;
                self.finished = true;
                break;
            }
            if s.provisional {
                self.status = Status::Converged;
                self.provisional = true;
                self.finished = true;
                break;
            }
        }
        None
    }

    /// Accounts a repair's partial round `r` (run on the step of the last [`Repair`] with at most
    /// [`Iteration::iterations_left`] subproblems): a converged repair becomes the iterate; one
    /// that did not converge leaves the whole re-solve with the step's pairs to the next
    /// [`Iteration::run`].
    pub(super) fn repaired(&mut self, r: ConvexResult) {
        self.iterations += r.iterations;
        self.qp_s += r.qp_s;
        self.eval_s += r.eval_s;
        if r.status == Status::Converged {
            self.repairs += usize::from(r.airframes_solved < self.lay.na);
            self.zb = from_transcription(self.tr, &r.x, &self.lay);
            self.last_slack = 0.0;
            // The repaired iterate is feasible; the next subproblem (or, for a provisional end,
            // the next round) judges convergence from it.
            if self.s.provisional {
                self.status = Status::Converged;
                self.provisional = true;
                self.finished = true;
            }
        }
    }

    /// The result.
    pub(super) fn finish(self) -> ConvexResult {
        ConvexResult {
            x: to_transcription(self.tr, &self.zb, &self.lay),
            status: self.status,
            iterations: self.iterations,
            conflicts: self.conflicts,
            qp_s: self.qp_s,
            eval_s: self.eval_s,
            airframes_solved: self.lay.na,
            provisional: self.provisional,
            repairs: self.repairs,
        }
    }
}
