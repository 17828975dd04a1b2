//! Initial guesses for the NLP variables from RRT paths or straight lines (section III.A.2, E21).
//!
//! Paths are given on a common clock (point k at iteration k). The guess maps time to the clock by a
//! smooth rest-to-rest scaling `σ(s) = 3s² − 2s³`, so velocities vanish at both ends, and each
//! airframe holds its goal once its path ends. Controls come from the acceleration of the state
//! polynomial (`D` applied to the velocity guess) through the inverse of eq. 4, clipped to the limits.

use crate::model::controls_for;
use crate::transcription::{NodeValues, Transcription};

fn sigma(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    (s * s * (3.0 - 2.0 * s), 6.0 * s * (1.0 - s))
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
/// traversed in `tf` seconds.
pub fn from_paths(tr: &Transcription, paths: &[Vec<[f64; 3]>], clock_len: f64, tf: f64) -> Vec<f64> {
    let k = tr.lg.k;
    let mut nodes = Vec::with_capacity(paths.len());
    for path in paths {
        let mut vel = vec![[0.0; 3]; k + 1];
        let mut af = Vec::with_capacity(k);
        for kk in 0..k {
            let s = 0.5 * (tr.lg.tau[kk] + 1.0);
            let (sg, dsg) = sigma(s);
            let (p, dp) = on_path(path, sg * clock_len);
            let rate = clock_len * dsg / tf;
            let v = [dp[0] * rate, dp[1] * rate, dp[2] * rate];
            vel[kk + 1] = v;
            af.push(NodeValues {
                p,
                v,
                u: [0.0, 0.0, 0.0, -crate::model::G],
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

/// Straight-line guess: every airframe on its segment with the common scaling; `t_f` such that the
/// peak speed of the slowest axis is `speed`, and at least `tf_min`.
pub fn straight(tr: &Transcription, speed: f64, tf_min: f64) -> Vec<f64> {
    let paths: Vec<Vec<[f64; 3]>> = tr.starts.iter().zip(&tr.goals).map(|(s, g)| vec![*s, *g]).collect();
    let dmax = tr
        .starts
        .iter()
        .zip(&tr.goals)
        .map(|(s, g)| (0..3).map(|c| (g[c] - s[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    let tf = (1.5 * dmax / speed).max(1.0).max(tf_min);
    from_paths(tr, &paths, 1.0, tf)
}

/// RRT guess: the common clock runs at one step per `step / speed` seconds, scaled so the peak
/// speed of the time scaling matches `speed`.
pub fn rrt(tr: &Transcription, paths: &[Vec<[f64; 3]>], step: f64, speed: f64, tf_min: f64) -> Vec<f64> {
    let len = paths
        .iter()
        .map(|p| p.len())
        .max()
        .unwrap_or(1)
        .saturating_sub(1)
        .max(1) as f64;
    let tf = (1.5 * len * step / speed).max(1.0).max(tf_min);
    from_paths(tr, paths, len, tf)
}
