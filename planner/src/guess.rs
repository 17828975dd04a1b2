//! Initial guesses for the NLP variables from RRT paths or straight lines (section III.A.2, E21).
//!
//! Paths are given on a common clock (point k at iteration k). The guess maps time to the clock by
//! one rest-to-rest [`Scaling`] shared by every airframe (so the RRT's collision strategy, which
//! compares the airframes at equal clock values, still holds), and each airframe holds its goal once
//! its path ends. Controls come from the acceleration of the state polynomial (`D` applied to the
//! velocity guess) through the inverse of eq. 4, clipped to the limits.

use crate::model::{controls_for, G};
use crate::transcription::{NodeValues, Transcription};

/// A rest-to-rest time scaling `s ↦ c(s)` of the unit interval: constant acceleration over the first
/// fraction `f` of the time, constant speed, constant deceleration over the last `f` (a trapezoidal
/// speed profile; a triangle at `f = 1/2`).
///
/// Why this shape and not a smooth polynomial: it is the minimum-time profile of a double
/// integrator under a speed and an acceleration bound, which is what the critical airframe of a
/// minimum-time problem flies, so the guess starts close in time to the optimum, and the first
/// step moves the airframes less (fewer outside pairs collide at it; docs/planner.md, "The
/// initial guess's time scaling").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// Fraction of the time spent accelerating (and decelerating), in `(0, 1/2]`.
    pub accel_fraction: f64,
}

impl Scaling {
    /// The fastest rest-to-rest traversal of `distance_m` at speed ≤ `speed_m_s` and acceleration
    /// ≤ `accel_m_s2`: its duration (s) and its scaling.
    pub fn fastest(distance_m: f64, speed_m_s: f64, accel_m_s2: f64) -> (f64, Scaling) {
        let (v, a) = (speed_m_s, accel_m_s2);
        if distance_m <= v * v / a {
            let t = 2.0 * (distance_m / a).sqrt();
            (t, Scaling { accel_fraction: 0.5 })
        } else {
            let t = distance_m / v + v / a;
            (
                t,
                Scaling {
                    accel_fraction: (v / a) / t,
                },
            )
        }
    }

    /// Clock fraction `c(s)` and its rate `dc/ds` at time fraction `s ∈ [0, 1]`.
    pub fn at(&self, s: f64) -> (f64, f64) {
        let s = s.clamp(0.0, 1.0);
        let f = self.accel_fraction;
        // Peak rate: the area under the trapezoid is 1.
        let vp = 1.0 / (1.0 - f);
        if s < f {
            (vp * s * s / (2.0 * f), vp * s / f)
        } else if s <= 1.0 - f {
            (vp * (s - 0.5 * f), vp)
        } else {
            let r = 1.0 - s;
            (1.0 - vp * r * r / (2.0 * f), vp * r / f)
        }
    }
}

/// The acceleration bound of the guess on every axis: `g tan α`, what the tilt bound (eq. 5) allows
/// horizontally in level flight. Vertically the thrust bounds allow about `g`, so this is the
/// tighter of the two.
fn accel_bound(tr: &Transcription) -> f64 {
    G * tr.limits.tilt.tan()
}

/// Position and clock velocity (per unit clock) on `path` at clock value `c`.
fn on_path(path: &[[f64; 3]], c: f64) -> ([f64; 3], [f64; 3]) {
    let last = path.len() - 1;
    if last == 0 || c >= last as f64 {
        return (path[last], [0.0; 3]);
    }
    let c = c.max(0.0);
    let k = (c.floor() as usize).min(last - 1);
    let t = c - k as f64;
    let (a, b) = (path[k], path[k + 1]);
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    ([a[0] + t * d[0], a[1] + t * d[1], a[2] + t * d[2]], d)
}

/// The variable vector for `paths` (one per airframe, common clock of `clock_len` iterations)
/// traversed in `tf` seconds on the time scaling `scaling`.
pub fn from_paths(tr: &Transcription, paths: &[Vec<[f64; 3]>], clock_len: f64, tf: f64, scaling: Scaling) -> Vec<f64> {
    let k = tr.lg.k;
    let mut nodes = Vec::with_capacity(paths.len());
    for path in paths {
        let mut vel = vec![[0.0; 3]; k + 1];
        let mut af = Vec::with_capacity(k);
        for kk in 0..k {
            let s = 0.5 * (tr.lg.tau[kk] + 1.0);
            let (sg, dsg) = scaling.at(s);
            let (p, dp) = on_path(path, sg * clock_len);
            let rate = clock_len * dsg / tf;
            let v = [dp[0] * rate, dp[1] * rate, dp[2] * rate];
            vel[kk + 1] = v;
            af.push(NodeValues {
                p,
                v,
                u: [0.0, 0.0, 0.0, -G],
            });
        }
        for (kk, nv) in af.iter_mut().enumerate() {
            let mut a = [0.0; 3];
            for (m, v) in vel.iter().enumerate() {
                for c in 0..3 {
                    a[c] += 2.0 / tf * tr.lg.d[kk][m] * v[c];
                }
            }
            let u = controls_for(a);
            for c in 0..4 {
                let (lo, hi) = tr.limits.control(c);
                nv.u[c] = u[c].clamp(lo, hi);
            }
        }
        nodes.push(af);
    }
    tr.pack(tf, &nodes)
}

/// Straight-line guess: every airframe on its segment with the common scaling, which is the
/// fastest one ([`Scaling::fastest`]) of the airframe with the longest distance on one axis (the
/// speed bound is per axis), at `speed` and `g tan α`; `t_f` is its duration, at least `tf_min`.
pub fn straight(tr: &Transcription, speed: f64, tf_min: f64) -> Vec<f64> {
    let paths: Vec<Vec<[f64; 3]>> = tr.starts.iter().zip(&tr.goals).map(|(s, g)| vec![*s, *g]).collect();
    let dmax = tr
        .starts
        .iter()
        .zip(&tr.goals)
        .map(|(s, g)| (0..3).map(|c| (g[c] - s[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    on_fastest(tr, &paths, 1.0, dmax, speed, tf_min)
}

/// RRT guess: the common clock as a path of `step` per iteration (an RRT step moves at most `step`
/// on any axis), traversed by [`Scaling::fastest`] at `speed` and `g tan α`; `t_f` is its
/// duration, at least `tf_min`.
pub fn rrt(tr: &Transcription, paths: &[Vec<[f64; 3]>], step: f64, speed: f64, tf_min: f64) -> Vec<f64> {
    let len = paths
        .iter()
        .map(|p| p.len())
        .max()
        .unwrap_or(1)
        .saturating_sub(1)
        .max(1) as f64;
    on_fastest(tr, paths, len, len * step, speed, tf_min)
}

/// [`from_paths`] on the fastest scaling ([`Scaling::fastest`]) of `distance_m` at `speed` and
/// `g tan α`, in its duration but at least 1 s and `tf_min`.
fn on_fastest(
    tr: &Transcription,
    paths: &[Vec<[f64; 3]>],
    clock_len: f64,
    distance_m: f64,
    speed: f64,
    tf_min: f64,
) -> Vec<f64> {
    let (tf, scaling) = Scaling::fastest(distance_m, speed, accel_bound(tr));
    from_paths(tr, paths, clock_len, tf.max(1.0).max(tf_min), scaling)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scaling runs from rest to rest over the unit interval, its rate is continuous, and the
    /// fastest traversal meets its bounds: peak speed `v` (or `√(a d)` on a triangle) and
    /// acceleration `a`, on a distance of 400 m (cruise) and of 5 m (triangle).
    #[test]
    fn fastest_scaling_meets_its_bounds_and_ends_at_rest() {
        for (d, v, a) in [(400.0, 10.0, 4.5), (5.0, 10.0, 4.5)] {
            let (t, sc) = Scaling::fastest(d, v, a);
            assert_eq!(sc.at(0.0), (0.0, 0.0));
            let (c1, r1) = sc.at(1.0);
            assert!((c1 - 1.0).abs() < 1e-12 && r1.abs() < 1e-12);
            let n = 10_000;
            let (mut vmax, mut amax, mut prev) = (0.0_f64, 0.0_f64, 0.0);
            for i in 0..=n {
                let s = i as f64 / n as f64;
                let (c, r) = sc.at(s);
                // Position rate by finite differences agrees with the returned rate.
                if i > 0 {
                    let (cp, _) = sc.at(s - 1.0 / n as f64);
                    assert!(((c - cp) * n as f64 - r).abs() < 2e-3 * (1.0 + r), "rate at s = {s}");
                }
                let speed = d * r / t;
                vmax = vmax.max(speed);
                if i > 0 {
                    amax = amax.max((speed - prev).abs() / (t / n as f64));
                }
                prev = speed;
            }
            let v_peak = if d <= v * v / a { (a * d).sqrt() } else { v };
            assert!(
                (vmax - v_peak).abs() < 1e-9 * v_peak,
                "d = {d}: peak {vmax} against {v_peak}"
            );
            assert!(amax <= a * (1.0 + 1e-9), "d = {d}: acceleration {amax} against {a}");
            assert!(
                amax >= a * (1.0 - 1e-6),
                "d = {d}: the bound is not used: {amax} against {a}"
            );
        }
    }
}
