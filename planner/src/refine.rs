//! Safety between the nodes (ERRATA E20): the dense-grid check of the delivered trajectories and the
//! refinement constraints it produces.
//!
//! The check samples every trajectory by its Lagrange interpolants (eq. 13-14, through
//! [`ipc_types::Trajectory::sample_full`]) at `samples` points per node interval (the intervals
//! between t0, the K LG times and t_f), and measures pairwise separation and the state bounds of
//! eq. 5 (position, altitude, speed) on the state polynomial (eq. 13). The control polynomial's
//! excess over the attitude and thrust bounds between the LG points is measured and reported only. For each violating pair or quantity and interval, the worst
//! sample becomes a [`PointConstraint`] at that τ on the same interpolants, which the SQP then enforces.

use crate::transcription::{Limits, PointConstraint, Transcription};
use ipc_types::Trajectory;

/// What the dense grid shows.
#[derive(Debug, Clone, PartialEq)]
pub struct DenseReport {
    /// Smallest pairwise distance over the grid (m); infinite for one airframe.
    pub min_separation_m: f64,
    /// Largest excess over a state bound (position, altitude, speed; in the bound's unit; 0 when
    /// all hold).
    pub max_bound_violation: f64,
    /// Largest excess of the control interpolant over an attitude or thrust bound between the
    /// first and last LG points (reported, not refined).
    pub max_control_excess: f64,
    /// Where the largest control excess occurs.
    pub worst_control: String,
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

/// Samples closer to a violation than this (m, m/s) are refined by a local search between their
/// neighbours, so a minimum that falls between two grid samples is found too.
pub const REFINE_BAND: f64 = 0.5;

/// Minimises `f` on `[a, b]` by golden-section search (60 steps: the bracket shrinks by ~1e-12).
fn golden_min(mut a: f64, mut b: f64, f: impl Fn(f64) -> f64) -> (f64, f64) {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut c, mut d) = (b - r * (b - a), a + r * (b - a));
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..60 {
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

fn grid(tr: &Transcription, samples: usize) -> Vec<f64> {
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

/// Checks `trajs` (from the solution of `tr`) on the dense grid against `sep_m` and `limits`.
pub fn dense_check(
    tr: &Transcription,
    trajs: &[Trajectory],
    limits: &Limits,
    sep_m: f64,
    samples: usize,
) -> DenseReport {
    let taus = grid(tr, samples);
    // Largest grid spacing: the local searches look this far on either side of a sample.
    let spacing = taus.windows(2).map(|w| w[1] - w[0]).fold(1e-9, f64::max);
    let na = trajs.len();
    let tf = trajs.first().map(|t| t.tf_s()).unwrap_or(1.0);
    let t0 = trajs.first().map(|t| t.t0_s()).unwrap_or(0.0);
    // Samples: [airframe][time] -> (p, v, u)
    let mut pos = vec![Vec::with_capacity(taus.len()); na];
    let mut worst_bound = String::new();
    let mut max_bound = 0.0_f64;
    let mut max_control = 0.0_f64;
    let mut worst_control = String::new();
    let mut points = Vec::new();
    let nint = tr.lg.k + 1;
    for (i, trj) in trajs.iter().enumerate() {
        // Per (quantity, interval): worst excess and where.
        let mut worst: Vec<(f64, f64, bool, bool)> = vec![(f64::NEG_INFINITY, 0.0, false, false); 10 * nint];
        for (s, &tau) in taus.iter().enumerate() {
            let t = t0 + 0.5 * (tau + 1.0) * (tf - t0);
            let (r, u) = trj.sample_full(t);
            pos[i].push(r.p_ned);
            let interval = (s / samples).min(nint - 1);
            let vals = [
                r.p_ned[0], r.p_ned[1], r.p_ned[2], r.v_ned[0], r.v_ned[1], r.v_ned[2], u[0], u[1], u[2], u[3],
            ];
            // Controls: measured where eq. 14 interpolates them (between the first and the last
            // LG point) and reported, but not refined: the minimum-time controls are bang-bang,
            // and a degree-(K−1) interpolant of a switching control overshoots between the nodes
            // whatever the refinement. Node controls are within bounds by construction.
            let inside = tau >= tr.lg.tau[0] && tau <= tr.lg.tau[tr.lg.k - 1];
            for (q, &v) in vals.iter().enumerate() {
                let (lo, hi) = if q < 6 { limits.state(q) } else { limits.control(q - 6) };
                let (ex, upper) = if v > hi { (v - hi, true) } else { (lo - v, false) };
                if q >= 6 {
                    if inside && ex > max_control {
                        max_control = ex;
                        worst_control = format!(
                            "airframe {i}: {} = {v:.6} at t = {t:.3} s outside [{lo:.6}, {hi:.6}]",
                            QUANTITY[q]
                        );
                    }
                    continue;
                }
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
        let tt = |tau: f64| t0 + 0.5 * (tau + 1.0) * (tf - t0);
        let state_of = |tau: f64, q: usize| {
            let (p, v) = trj.position_velocity(tt(tau));
            if q < 3 {
                p[q]
            } else {
                v[q - 3]
            }
        };
        for q in 0..6 {
            for iv in 0..nint {
                let (ex0, tau0, upper0, _) = worst[q * nint + iv];
                if !(ex0 > -REFINE_BAND) {
                    continue;
                }
                // Local search between the neighbouring samples for the largest excess.
                let h = spacing;
                let (lo, hi) = limits.state(q);
                let limit0 = if upper0 { hi } else { lo };
                let sgn = if upper0 { 1.0 } else { -1.0 };
                let (tau, m) = golden_min((tau0 - h).max(-1.0), (tau0 + h).min(1.0), |x| {
                    -sgn * (state_of(x, q) - limit0)
                });
                let ex = -m;
                let (tau, ex) = if ex > ex0 { (tau, ex) } else { (tau0, ex0) };
                if ex > max_bound {
                    max_bound = ex;
                    worst_bound = format!(
                        "airframe {i}: {} = {:.6} at t = {:.3} s outside [{lo:.6}, {hi:.6}]",
                        QUANTITY[q],
                        state_of(tau, q),
                        tt(tau)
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
    }
    let mut min_sep = f64::INFINITY;
    for i in 0..na {
        for j in i + 1..na {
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
                    let t = t0 + 0.5 * (x + 1.0) * (tf - t0);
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
        }
    }
    DenseReport {
        min_separation_m: min_sep,
        max_bound_violation: max_bound,
        worst_bound,
        max_control_excess: max_control,
        worst_control,
        points,
        samples: taus.len(),
    }
}

const QUANTITY: [&str; 10] = [
    "x (m)",
    "y (m)",
    "z (m)",
    "u (m/s)",
    "v (m/s)",
    "w (m/s)",
    "phi (rad)",
    "theta (rad)",
    "psi (rad)",
    "T (m/s^2)",
];
