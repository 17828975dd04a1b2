//! Safety between the nodes (ERRATA E20): the dense-grid check of the delivered trajectories and the
//! refinement constraints it produces.
//!
//! The check samples every trajectory at `samples` points per node interval (the intervals between
//! t0, the K LG times and t_f). On the state polynomial (eq. 13, through
//! [`ipc_types::Trajectory::position_velocity`]) it measures pairwise separation and the state
//! bounds of eq. 5 (position, altitude, speed). On the control interpolant (eq. 14) between the
//! first and the last LG point it measures the controls as they are recovered from the plan: the
//! thrust vector `F = a − g e3` of the interpolated acceleration and the interpolated yaw `ψ` give
//! `T = −‖F‖` and `φ, θ` by eq. 4 inverted at `ψ` ([`AttitudeSet::roll_pitch`]), against eq. 5
//! and E16. For each violating pair or quantity and interval, the worst sample (refined by a
//! local search between its neighbours) becomes a [`PointConstraint`] at that τ on the same
//! interpolants, which the convex method then enforces: a separation or state point, the thrust
//! cone on the thrust-vector interpolant, or its attitude (in the attitude set, or, where the
//! direction is in the set but the interpolated yaw does not realise it, in the attitudes at that
//! yaw). The controls extrapolated before the first and after the last LG point are measured and
//! reported apart; the Euler-angle NLP's control excess is reported, not refined.

use crate::attitude::{thrust_vector, AttitudeSet};
use crate::transcription::{norm, Limits, PointConstraint, Transcription};
use ipc_types::Trajectory;

/// What the dense grid shows.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseReport {
    /// Smallest pairwise distance over the grid (m); infinite for one airframe.
    pub min_separation_m: f64,
    /// Largest excess over a state bound (position, altitude, speed; in the bound's unit; 0 when
    /// all hold).
    pub max_bound_violation: f64,
    /// Largest excess of the controls recovered from the plan's control interpolant (module doc)
    /// over an attitude or thrust bound between the first and the last LG point (rad or m/s²; 0
    /// when all hold).
    pub max_control_excess: f64,
    /// Where the largest control excess occurs.
    pub worst_control: String,
    /// The same before the first and after the last LG point, where the interpolant extrapolates
    /// (reported, not refined).
    pub max_control_excess_ends: f64,
    /// Where that occurs.
    pub worst_control_ends: String,
    /// Where the largest bound excess occurs.
    pub worst_bound: String,
    /// Refinement constraints for the violations found (empty when the grid is clean).
    pub points: Vec<PointConstraint>,
    /// Number of grid times.
    pub samples: usize,
}

/// Tolerance on state bounds in the dense check (m, m/s): the SQP meets its constraints to
/// `tol_feas` in scaled units, which is ~1e-4 m/s on speed for short plans.
pub const BOUND_TOL: f64 = 1e-3;

/// The largest tightening of a control point's bound, as a fraction of the bound (see
/// `control_check`): enough to stop an excess that slides along the bound, small beside it.
const MARGIN_CAP: f64 = 0.01;

/// Samples closer to a violation than this (m, m/s) are refined by a local search between their
/// neighbours, so a minimum that falls between two grid samples is found too.
pub const REFINE_BAND: f64 = 0.5;

/// Whether an excess sampled on the grid (`excess(s)` at sample `s`, NaN where not sampled)
/// could exceed [`BOUND_TOL`] between the samples in `[lo, hi]`, the window of a local search:
/// where its largest sample there, plus twice the largest change between neighbouring samples
/// there, does (a smooth excess rises above its largest sample by less than the change between
/// samples). Where it cannot, the search would find no point; it costs 40 evaluations, and an
/// attitude excess is within [`REFINE_BAND`] (rad) of its bound everywhere.
fn may_exceed(taus: &[f64], excess: impl Fn(usize) -> f64, lo: f64, hi: f64) -> bool {
    let (mut top, mut change, mut prev) = (f64::NEG_INFINITY, 0.0_f64, f64::NAN);
    // The grid's samples in the window (`taus` increases).
    let (from, to) = (taus.partition_point(|t| *t < lo), taus.partition_point(|t| *t <= hi));
    for s in from..to {
        let ex = excess(s);
        if ex.is_nan() {
            prev = f64::NAN;
            continue;
        }
        top = top.max(ex);
        if !prev.is_nan() {
            change = change.max((ex - prev).abs());
        }
        prev = ex;
    }
    top + 2.0 * change > BOUND_TOL
}

/// The index of the largest of `values` (the first of equals; 0 for none).
fn argmax(values: impl Iterator<Item = f64>) -> usize {
    let (mut at, mut best) = (0, f64::NEG_INFINITY);
    for (i, v) in values.enumerate() {
        if v > best {
            (at, best) = (i, v);
        }
    }
    at
}

/// Steps of [`golden_min`]: the bracket shrinks by 0.618⁴⁰ ≈ 4e-9, from two grid spacings to
/// about 1e-10 in τ on paper10's grid, below the √ε ≈ 1e-8 to which rounding resolves a smooth
/// maximum anyway (docs/planner.md, stop 27: 60 steps cost 2 % more of paper10's instructions).
const GOLDEN_STEPS: usize = 40;

/// Minimises `f` on `[a, b]` by golden-section search ([`GOLDEN_STEPS`] steps).
fn golden_min(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..GOLDEN_STEPS {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    if fc < fd {
        (c, fc)
    } else {
        (d, fd)
    }
}

/// The dense grid: `samples` points per node interval (t0, the K LG times, t_f), in τ.
pub(crate) fn grid(tr: &Transcription, samples: usize) -> Vec<f64> {
    let mut knots = tr.lg.support.clone();
    knots.push(1.0);
    let mut taus = Vec::new();
    for w in knots.windows(2) {
        for s in 0..samples {
            taus.push(w[0] + (w[1] - w[0]) * s as f64 / samples as f64);
        }
    }
    taus.push(1.0);
    taus
}

/// Checks `trajs` (from the solution of `tr`, with node controls `controls`) on the dense grid
/// against `sep_m` and `limits`; control points only when `refine_controls`. The airframes and
/// pairs on up to `threads` threads ([`crate::par::map`]); the report is the same on any number.
#[allow(clippy::too_many_arguments)]
pub fn dense_check(
    tr: &Transcription,
    trajs: &[Trajectory],
    controls: &[Vec<[f64; 4]>],
    limits: &Limits,
    sep_m: f64,
    samples: usize,
    refine_controls: bool,
    threads: usize,
) -> DenseReport {
    let taus = grid(tr, samples);
    // Largest grid spacing: the local searches look this far on either side of a sample.
    let spacing = taus.windows(2).map(|w| w[1] - w[0]).fold(1e-9, f64::max);
    let na = trajs.len();
    let tf = trajs.first().map(|t| t.tf_s()).unwrap_or(1.0);
    let t0 = trajs.first().map(|t| t.t0_s()).unwrap_or(0.0);
    let grid = Grid {
        taus: &taus,
        spacing,
        samples,
        t0,
        tf,
    };
    let mut points = Vec::new();
    let ctl = control_check(tr, controls, limits, &grid, threads);
    if refine_controls {
        points.extend(ctl.points);
    }
    // The first airframe with the largest excess names it, as one pass in airframe order would.
    let states = crate::par::map(threads, na, |i| state_check(tr, i, &trajs[i], limits, &grid));
    let mut worst_bound = String::new();
    let mut max_bound = 0.0_f64;
    let mut pos = Vec::with_capacity(na);
    for st in states {
        if st.max_bound > max_bound {
            max_bound = st.max_bound;
            worst_bound = st.worst_bound;
        }
        points.extend(st.points);
        pos.push(st.pos);
    }
    let pairs: Vec<(usize, usize)> = (0..na).flat_map(|i| (i + 1..na).map(move |j| (i, j))).collect();
    let seps = crate::par::map(threads, pairs.len(), |p| {
        let (i, j) = pairs[p];
        pair_check(tr, trajs, &pos, i, j, sep_m, &grid)
    });
    let mut min_sep = f64::INFINITY;
    for (d, pts) in seps {
        min_sep = min_sep.min(d);
        points.extend(pts);
    }
    DenseReport {
        min_separation_m: min_sep,
        max_bound_violation: max_bound,
        worst_bound,
        max_control_excess: ctl.max_excess,
        worst_control: ctl.worst,
        max_control_excess_ends: ctl.max_excess_ends,
        worst_control_ends: ctl.worst_ends,
        points,
        samples: taus.len(),
    }
}

/// The dense grid of one check: its times (τ), their largest spacing, the samples per node
/// interval, and the plan's time span.
struct Grid<'a> {
    taus: &'a [f64],
    spacing: f64,
    samples: usize,
    t0: f64,
    tf: f64,
}

impl Grid<'_> {
    /// The plan's time (s) at `tau`.
    fn time(&self, tau: f64) -> f64 {
        self.t0 + 0.5 * (tau + 1.0) * (self.tf - self.t0)
    }
}

/// What the dense grid shows of one airframe's states: its positions at the grid's times, its
/// largest bound excess (0 when all hold) and where, and its state points.
struct StateReport {
    pos: Vec<[f64; 3]>,
    max_bound: f64,
    worst_bound: String,
    points: Vec<PointConstraint>,
}

/// The state part of [`dense_check`] for airframe `i` (trajectory `trj`): per quantity and
/// interval the worst sample, refined by a local search, and a point where it exceeds
/// [`BOUND_TOL`].
fn state_check(tr: &Transcription, i: usize, trj: &Trajectory, limits: &Limits, grid: &Grid<'_>) -> StateReport {
    let (taus, spacing, samples) = (grid.taus, grid.spacing, grid.samples);
    let nint = tr.lg.k + 1;
    let mut pos = Vec::with_capacity(taus.len());
    let mut worst_bound = String::new();
    let mut max_bound = 0.0_f64;
    let mut points = Vec::new();
    // Per (quantity, interval): worst excess and where; per sample, each quantity's excess.
    let mut worst: Vec<(f64, f64, bool, bool)> = vec![(f64::NEG_INFINITY, 0.0, false, false); 6 * nint];
    let mut sampled = vec![[0.0; 6]; taus.len()];
    for (s, &tau) in taus.iter().enumerate() {
        let t = grid.time(tau);
        let (p, v) = trj.position_velocity(t);
        pos.push(p);
        let interval = (s / samples).min(nint - 1);
        let vals = [p[0], p[1], p[2], v[0], v[1], v[2]];
        for (q, &v) in vals.iter().enumerate() {
            let (lo, hi) = limits.state(q);
            let (ex, upper) = if v > hi { (v - hi, true) } else { (lo - v, false) };
            sampled[s][q] = ex;
            if ex > max_bound {
                max_bound = ex;
                worst_bound = format!(
                    "airframe {i}: {} = {v:.6} at t = {t:.3} s outside [{lo:.6}, {hi:.6}]",
                    QUANTITY[q]
                );
            }
            let w = &mut worst[q * nint + interval];
            if ex > w.0 {
                *w = (ex, tau, upper, true);
            }
        }
    }
    let state_of = |tau: f64, q: usize| {
        let (p, v) = trj.position_velocity(grid.time(tau));
        if q < 3 {
            p[q]
        } else {
            v[q - 3]
        }
    };
    for q in 0..6 {
        let top = argmax(worst[q * nint..(q + 1) * nint].iter().map(|w| w.0));
        for iv in 0..nint {
            let (ex0, tau0, upper0, _) = worst[q * nint + iv];
            if !(ex0 > -REFINE_BAND) {
                continue;
            }
            // Local search between the neighbouring samples for the largest excess, where one
            // could find a point ([`may_exceed`]), and in the worst interval (the report's).
            let (w_lo, w_hi) = ((tau0 - spacing).max(-1.0), (tau0 + spacing).min(1.0));
            if iv != top && !may_exceed(taus, |s| sampled[s][q], w_lo, w_hi) {
                continue;
            }
            let (lo, hi) = limits.state(q);
            let limit0 = if upper0 { hi } else { lo };
            let sgn = if upper0 { 1.0 } else { -1.0 };
            let (tau, m) = golden_min(w_lo, w_hi, |x| -sgn * (state_of(x, q) - limit0));
            let ex = -m;
            let (tau, ex) = if ex > ex0 { (tau, ex) } else { (tau0, ex0) };
            if ex > max_bound {
                max_bound = ex;
                worst_bound = format!(
                    "airframe {i}: {} = {:.6} at t = {:.3} s outside [{lo:.6}, {hi:.6}]",
                    QUANTITY[q],
                    state_of(tau, q),
                    grid.time(tau)
                );
            }
            if ex <= BOUND_TOL {
                continue;
            }
            let upper = upper0;
            let limit = limit0;
            points.push(PointConstraint::State {
                i,
                comp: q,
                tau,
                basis: tr.lg.state_basis(tau),
                upper,
                limit,
            });
        }
    }
    StateReport {
        pos,
        max_bound,
        worst_bound,
        points,
    }
}

/// The separation part of [`dense_check`] for the pair `(i, j)` (`pos` the airframes' positions
/// at the grid's times): the smallest distance, and a point per interval where the closest
/// approach, refined by a local search, is below `sep_m`.
fn pair_check(
    tr: &Transcription,
    trajs: &[Trajectory],
    pos: &[Vec<[f64; 3]>],
    i: usize,
    j: usize,
    sep_m: f64,
    grid: &Grid<'_>,
) -> (f64, Vec<PointConstraint>) {
    let (taus, spacing, samples) = (grid.taus, grid.spacing, grid.samples);
    let nint = tr.lg.k + 1;
    let mut min_sep = f64::INFINITY;
    let mut points = Vec::new();
    let mut worst = vec![(f64::INFINITY, 0.0); nint];
    for (s, &tau) in taus.iter().enumerate() {
        let (a, b) = (pos[i][s], pos[j][s]);
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        min_sep = min_sep.min(d);
        let iv = (s / samples).min(nint - 1);
        if d < worst[iv].0 {
            worst[iv] = (d, tau);
        }
    }
    let h = spacing;
    for &(d0, tau0) in &worst {
        if !(d0 < sep_m + REFINE_BAND) {
            continue;
        }
        // Local search between the neighbouring samples for the closest approach.
        let f = |x: f64| {
            let t = grid.time(x);
            let (a, b) = (trajs[i].position_velocity(t).0, trajs[j].position_velocity(t).0);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let (tau, d) = golden_min((tau0 - h).max(-1.0), (tau0 + h).min(1.0), f);
        let (tau, d) = if d < d0 { (tau, d) } else { (tau0, d0) };
        min_sep = min_sep.min(d);
        if d < sep_m {
            points.push(PointConstraint::Separation {
                i,
                j,
                tau,
                basis: tr.lg.state_basis(tau),
            });
        }
    }
    (min_sep, points)
}

const QUANTITY: [&str; 6] = ["x (m)", "y (m)", "z (m)", "u (m/s)", "v (m/s)", "w (m/s)"];

/// What the dense grid shows of the controls (nothing, by default).
#[derive(Default)]
struct ControlReport {
    max_excess: f64,
    worst: String,
    max_excess_ends: f64,
    worst_ends: String,
    points: Vec<PointConstraint>,
}

/// The controls recovered from a plan's control interpolant at `τ` (module doc).
#[derive(Debug, Clone, Copy)]
struct Recovered {
    /// Thrust vector (specific force, m/s², NED).
    f: [f64; 3],
    /// `[φ, θ, ψ, T]`.
    u: [f64; 4],
}

/// The interpolated thrust vector and yaw at `tau`, its control basis on the stack (for K ≤ 64):
/// a local search evaluates it 42 times, a check thousands of times.
fn interpolate_at(tr: &Transcription, forces: &[[f64; 3]], yaws: &[f64], tau: f64) -> ([f64; 3], f64) {
    let mut b = smallvec::SmallVec::<[f64; 64]>::from_elem(0.0, tr.lg.k);
    tr.lg.control_basis_into(tau, &mut b);
    interpolate(&b, forces, yaws)
}

/// The interpolated thrust vector and yaw of the point whose control basis is `b`.
fn interpolate(b: &[f64], forces: &[[f64; 3]], yaws: &[f64]) -> ([f64; 3], f64) {
    let mut f = [0.0; 3];
    let mut psi = 0.0;
    for (k, w) in b.iter().enumerate() {
        for c in 0..3 {
            f[c] += w * forces[k][c];
        }
        psi += w * yaws[k];
    }
    (f, psi)
}

/// Excess over the thrust bounds of the thrust `t` (m/s²; which one: true for the upper `T ≤ T_max`).
fn thrust_excess(t: f64, limits: &Limits) -> (f64, bool) {
    if t > limits.thrust_max {
        (t - limits.thrust_max, true)
    } else {
        (limits.thrust_min - t, false)
    }
}

impl Recovered {
    fn at(tr: &Transcription, forces: &[[f64; 3]], yaws: &[f64], tau: f64) -> Self {
        let (f, psi) = interpolate_at(tr, forces, yaws, tau);
        Self {
            f,
            u: AttitudeSet::controls(f, psi),
        }
    }

    /// At the point whose control basis is `b`.
    fn with_basis(b: &[f64], forces: &[[f64; 3]], yaws: &[f64]) -> Self {
        let (f, psi) = interpolate(b, forces, yaws);
        Self {
            f,
            u: AttitudeSet::controls(f, psi),
        }
    }

    /// The thrust excess at `tau` alone (as [`Recovered::excess`] gives it), without the attitude's
    /// trigonometry: what a local search over the thrust needs.
    fn thrust_excess_at(tr: &Transcription, forces: &[[f64; 3]], yaws: &[f64], limits: &Limits, tau: f64) -> f64 {
        let (f, _) = interpolate_at(tr, forces, yaws, tau);
        thrust_excess(-norm(f), limits).0
    }

    /// Excess over the thrust bounds (m/s²; which one: true for the upper `T ≤ T_max`) and over
    /// the attitude bounds (rad).
    fn excess(&self, limits: &Limits) -> ((f64, bool), f64) {
        let thrust = thrust_excess(self.u[3], limits);
        let tilt = self.u[0].abs().max(self.u[1].abs()) - limits.tilt;
        (thrust, tilt.max(self.u[2].abs() - limits.yaw))
    }
}

/// The control part of [`dense_check`]: per airframe, interval and kind (thrust, attitude), the
/// worst sample, refined by a local search, and a point where it exceeds [`BOUND_TOL`] between
/// the first and the last LG point; the airframes on up to `threads` threads.
fn control_check(
    tr: &Transcription,
    controls: &[Vec<[f64; 4]>],
    limits: &Limits,
    grid: &Grid<'_>,
    threads: usize,
) -> ControlReport {
    let set = AttitudeSet::new(limits.tilt, limits.yaw);
    // The grid's control bases, the same for every airframe.
    let bases: Vec<Vec<f64>> = grid.taus.iter().map(|&tau| tr.lg.control_basis(tau)).collect();
    let each = crate::par::map(threads, controls.len(), |i| {
        control_check_one(tr, i, &controls[i], limits, &set, &bases, grid)
    });
    // The first airframe with the largest excess names it, as one pass in airframe order would.
    let mut out = ControlReport::default();
    for r in each {
        if r.max_excess > out.max_excess {
            out.max_excess = r.max_excess;
            out.worst = r.worst;
        }
        if r.max_excess_ends > out.max_excess_ends {
            out.max_excess_ends = r.max_excess_ends;
            out.worst_ends = r.worst_ends;
        }
        out.points.extend(r.points);
    }
    out
}

/// [`control_check`] of airframe `i` with node controls `nodes` (`bases` the control bases at
/// the grid's times).
fn control_check_one(
    tr: &Transcription,
    i: usize,
    nodes: &[[f64; 4]],
    limits: &Limits,
    set: &AttitudeSet,
    bases: &[Vec<f64>],
    grid: &Grid<'_>,
) -> ControlReport {
    let (taus, spacing, samples) = (grid.taus, grid.spacing, grid.samples);
    let (first, last) = (tr.lg.tau[0], tr.lg.tau[tr.lg.k - 1]);
    let nint = tr.lg.k + 1;
    let mut out = ControlReport::default();
    let describe = |i: usize, tau: f64, r: &Recovered| {
        format!(
            "airframe {i} at t = {:.3} s: (phi, theta, psi, T) = ({:.5}, {:.5}, {:.5} rad, {:.4} m/s^2) against |phi|, |theta| <= {:.5}, |psi| <= {:.5} rad, T in [{:.3}, {:.3}] m/s^2",
            grid.time(tau),
            r.u[0],
            r.u[1],
            r.u[2],
            r.u[3],
            limits.tilt,
            limits.yaw,
            limits.thrust_min,
            limits.thrust_max
        )
    };
    let forces: Vec<[f64; 3]> = nodes.iter().map(|&u| thrust_vector(u)).collect();
    let yaws: Vec<f64> = nodes.iter().map(|u| u[2]).collect();
    // Per interval and kind (0 thrust, 1 attitude): worst excess and its τ; per sample between
    // the first and the last LG point, both excesses (NaN outside).
    let mut worst = vec![(f64::NEG_INFINITY, 0.0); 2 * nint];
    let mut sampled = vec![[f64::NAN; 2]; taus.len()];
    for (s, (&tau, b)) in taus.iter().zip(bases).enumerate() {
        let r = Recovered::with_basis(b, &forces, &yaws);
        let ((thrust, _), att) = r.excess(limits);
        let inside = tau >= first && tau <= last;
        if inside {
            sampled[s] = [thrust, att];
        }
        for (kind, ex) in [(0, thrust), (1, att)] {
            if inside {
                let iv = (s / samples).min(nint - 1);
                let w = &mut worst[kind * nint + iv];
                if ex > w.0 {
                    *w = (ex, tau);
                }
            } else if ex > out.max_excess_ends {
                out.max_excess_ends = ex;
                out.worst_ends = describe(i, tau, &r);
            }
        }
    }
    for kind in 0..2 {
        let top = argmax(worst[kind * nint..(kind + 1) * nint].iter().map(|w| w.0));
        for iv in 0..nint {
            let (ex0, tau0) = worst[kind * nint + iv];
            if !(ex0 > -REFINE_BAND) {
                continue;
            }
            let (lo, hi) = ((tau0 - spacing).max(first), (tau0 + spacing).min(last));
            if iv != top && !may_exceed(taus, |s| sampled[s][kind], lo, hi) {
                continue;
            }
            let excess = |x: f64| {
                if kind == 0 {
                    Recovered::thrust_excess_at(tr, &forces, &yaws, limits, x)
                } else {
                    Recovered::at(tr, &forces, &yaws, x).excess(limits).1
                }
            };
            let (tau, m) = golden_min(lo, hi, |x| -excess(x));
            let (tau, ex) = if -m > ex0 { (tau, -m) } else { (tau0, ex0) };
            let r = Recovered::at(tr, &forces, &yaws, tau);
            if ex > out.max_excess {
                out.max_excess = ex;
                out.worst = describe(i, tau, &r);
            }
            if ex <= BOUND_TOL {
                continue;
            }
            let basis = tr.lg.control_basis(tau);
            // Each point asks for the bound tightened by the excess it found (up to [`MARGIN_CAP`]
            // of the bound): the excess of an interpolant that rides its bound slides along
            // it from round to round, each round's point pushing its maximum a little aside,
            // and the margin ends the slide.
            out.points.push(if kind == 0 {
                let ((_, upper), _) = r.excess(limits);
                // T ≤ 0 holds by construction (T = −‖F‖); only the magnitude is a point.
                let _ = upper;
                let t_max = limits.thrust_min.abs();
                PointConstraint::Control {
                    i,
                    comp: 3,
                    tau,
                    basis,
                    upper: false,
                    limit: -(t_max - ex.min(MARGIN_CAP * t_max)),
                }
            } else {
                // The direction outside the set: into it; in the set but not at the plan's
                // yaw there: into the attitudes at that yaw (within its bound). The margin is
                // in gnomonic coordinates, `d tan = (1 + tan²) dθ`.
                let q = limits.tilt.tan();
                PointConstraint::Attitude {
                    i,
                    tau,
                    basis,
                    yaw: if set.contains(r.f) {
                        Some(r.u[2].clamp(-limits.yaw, limits.yaw))
                    } else {
                        None
                    },
                    margin: ((1.0 + q * q) * ex).min(MARGIN_CAP * q),
                }
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The local search's thrust-only excess is the full recovery's, bit for bit, at random
    /// points of a random plan (K = 20), the LG points included; and on the stack or the heap
    /// (K = 70 > 64) the interpolated thrust vector is the one of the allocated basis.
    #[test]
    fn the_thrust_alone_is_the_recovered_thrust() {
        let mut rng = crate::prng::SplitMix64::new(11);
        let limits = crate::convex::tests::limits();
        for k in [20, 70] {
            let tr = Transcription::new(
                crate::lg::LegendreGauss::new(k).unwrap(),
                vec![[0.0; 3]],
                vec![[10.0, 0.0, 0.0]],
                limits,
                5.0,
                0.0,
            );
            let forces: Vec<[f64; 3]> = (0..k)
                .map(|_| [rng.uniform(-8.0, 8.0), rng.uniform(-8.0, 8.0), rng.uniform(-21.0, -2.0)])
                .collect();
            let yaws: Vec<f64> = (0..k).map(|_| rng.uniform(-0.4, 0.4)).collect();
            let taus = (0..200).map(|_| rng.uniform(tr.lg.tau[0], tr.lg.tau[k - 1]));
            for tau in taus.chain(tr.lg.tau.iter().copied()) {
                let r = Recovered::at(&tr, &forces, &yaws, tau);
                let full = Recovered::with_basis(&tr.lg.control_basis(tau), &forces, &yaws);
                assert_eq!((r.f, r.u), (full.f, full.u), "K {k}, tau {tau}");
                let alone = Recovered::thrust_excess_at(&tr, &forces, &yaws, &limits, tau);
                assert_eq!(alone, r.excess(&limits).0 .0, "K {k}, tau {tau}");
            }
        }
    }

    /// The golden-section search against known minima in a bracket of two grid spacings (0.01):
    /// a quadratic to 1e-10 in the argument (the bracket's width after its steps); the same with
    /// an offset of −1, to the 1e-7 that the values' rounding resolves (√ε); a minimum at the
    /// bracket's end, found there.
    #[test]
    fn golden_min_finds_known_minima() {
        let (x, v) = golden_min(0.3, 0.31, |x: f64| (x - 0.3037).powi(2));
        assert!((x - 0.3037).abs() < 1e-10 && v < 1e-20, "quadratic: {x}, {v}");
        let (x, _) = golden_min(0.3, 0.31, |x: f64| (x - 0.3011).powi(2) - 1.0);
        assert!((x - 0.3011).abs() < 1e-7, "offset quadratic: {x}");
        let (x, _) = golden_min(0.0, 0.01, |x| x);
        assert!(x < 1e-10, "monotone: {x}");
    }
}
