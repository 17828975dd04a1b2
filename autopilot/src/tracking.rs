//! Tracking statistics of one airframe over a flight, accumulated one sample at a time.
//!
//! ```
//! use autopilot::tracking::TrackingStats;
//! let mut s = TrackingStats::new(10.0); // a second window from t = 10 s on
//! for k in 0..2000 {
//!     let t = k as f64 * 0.01;
//!     let e = if t < 1.0 { 0.3 } else { 0.001 };
//!     s.add(t, &[e, 0.0, 0.0], &[0.01, 0.0, 0.0]);
//! }
//! let whole = s.whole();
//! assert_eq!((whole.max_pos_err_m, whole.max_pos_err_t_s), (0.3, 0.0));
//! assert_eq!(s.after_transient().unwrap().max_pos_err_m, 0.001);
//! ```

use crate::inner::wrap_pi;

pub use ipc_types::summary::TrackingSummary;

/// Accumulator of one window: running maximum with its time, sum of squares, per-axis maxima.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Window {
    from_s: f64,
    n: u64,
    sum_e2: f64,
    max_e: f64,
    t_max: f64,
    att: [f64; 3],
}

impl Window {
    fn new(from_s: f64) -> Self {
        Self {
            from_s,
            n: 0,
            sum_e2: 0.0,
            max_e: 0.0,
            t_max: f64::NAN,
            att: [0.0; 3],
        }
    }

    fn add(&mut self, t_s: f64, e: f64, att: &[f64; 3]) {
        if self.n == 0 && self.from_s.is_nan() {
            self.from_s = t_s;
        }
        self.n += 1;
        self.sum_e2 += e * e;
        if e > self.max_e || self.t_max.is_nan() {
            self.max_e = e;
            self.t_max = t_s;
        }
        for (m, a) in self.att.iter_mut().zip(att) {
            *m = m.max(*a);
        }
    }

    fn summary(&self) -> Option<TrackingSummary> {
        (self.n > 0).then(|| TrackingSummary {
            from_s: self.from_s,
            samples: self.n,
            max_pos_err_m: self.max_e,
            max_pos_err_t_s: self.t_max,
            rms_pos_err_m: (self.sum_e2 / self.n as f64).sqrt(),
            max_att_err_rad: self.att,
        })
    }
}

/// Per-airframe tracking statistics over a whole flight and over the part after a named transient
/// window (`t ≥ transient_s`): maximum position error and when, RMS, maximum attitude error per
/// axis. Pure and allocation-free: [`TrackingStats::add`] is a few comparisons and additions, so a
/// control loop may call it every step. Samples with a non-finite component are counted apart
/// ([`TrackingStats::rejected`]) and enter no figure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingStats {
    transient_s: f64,
    whole: Window,
    after: Window,
    rejected: u64,
}

impl TrackingStats {
    /// Statistics whose second window starts at `transient_s` (s, on the samples' clock).
    pub fn new(transient_s: f64) -> Self {
        Self {
            transient_s,
            whole: Window::new(f64::NAN),
            after: Window::new(transient_s),
            rejected: 0,
        }
    }

    /// One sample at `t_s`: position error `e_p_m = P_d − P` (m) and attitude error
    /// `e_att_rad = Θ_d − Θ` (rad, yaw wrapped here).
    pub fn add(&mut self, t_s: f64, e_p_m: &[f64; 3], e_att_rad: &[f64; 3]) {
        if !(t_s.is_finite() && e_p_m.iter().chain(e_att_rad).all(|v| v.is_finite())) {
            self.rejected += 1;
            return;
        }
        let e = (e_p_m[0] * e_p_m[0] + e_p_m[1] * e_p_m[1] + e_p_m[2] * e_p_m[2]).sqrt();
        let att = [e_att_rad[0].abs(), e_att_rad[1].abs(), wrap_pi(e_att_rad[2]).abs()];
        self.whole.add(t_s, e, &att);
        if t_s >= self.transient_s {
            self.after.add(t_s, e, &att);
        }
    }

    /// The whole flight (all samples); zeros with `samples = 0` before the first one.
    pub fn whole(&self) -> TrackingSummary {
        self.whole.summary().unwrap_or(TrackingSummary {
            from_s: 0.0,
            samples: 0,
            max_pos_err_m: 0.0,
            max_pos_err_t_s: 0.0,
            rms_pos_err_m: 0.0,
            max_att_err_rad: [0.0; 3],
        })
    }

    /// The samples at `t ≥ transient_s`; None if there were none.
    pub fn after_transient(&self) -> Option<TrackingSummary> {
        self.after.summary()
    }

    /// Where the second window starts (s).
    pub fn transient_s(&self) -> f64 {
        self.transient_s
    }

    /// Samples refused for a non-finite component.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against a direct computation over the stored samples.
    #[test]
    fn matches_a_direct_computation() {
        // A deterministic, irregular sequence (a linear congruential generator).
        let mut state = 12345u64;
        let mut rnd = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut s = TrackingStats::new(3.0);
        let mut samples = Vec::new();
        for k in 0..5000 {
            let t = k as f64 * 1e-3;
            let e = [rnd() * 0.1, rnd() * 0.05, rnd() * 0.02];
            let a = [rnd() * 0.2, rnd() * 0.1, rnd() * 7.0];
            s.add(t, &e, &a);
            samples.push((t, e, a));
        }
        s.add(5.5, &[f64::NAN, 0.0, 0.0], &[0.0; 3]);
        assert_eq!(s.rejected(), 1);
        for (from, got) in [(0.0, s.whole()), (3.0, s.after_transient().unwrap())] {
            let w: Vec<_> = samples.iter().filter(|(t, _, _)| *t >= from).collect();
            let norm = |e: &[f64; 3]| (e[0].powi(2) + e[1].powi(2) + e[2].powi(2)).sqrt();
            let (t_max, e_max) =
                w.iter()
                    .map(|(t, e, _)| (*t, norm(e)))
                    .fold((0.0, -1.0), |b, x| if x.1 > b.1 { x } else { b });
            let rms = (w.iter().map(|(_, e, _)| norm(e).powi(2)).sum::<f64>() / w.len() as f64).sqrt();
            assert_eq!(got.samples, w.len() as u64);
            assert_eq!(got.from_s, from);
            assert_eq!((got.max_pos_err_m, got.max_pos_err_t_s), (e_max, t_max));
            assert!((got.rms_pos_err_m - rms).abs() < 1e-12 * rms);
            for m in 0..3 {
                let direct = w
                    .iter()
                    .map(|(_, _, a)| {
                        let v = a[m];
                        if m == 2 {
                            // wrapped to (−π, π]
                            let w = (v + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
                            w.abs()
                        } else {
                            v.abs()
                        }
                    })
                    .fold(0.0, f64::max);
                assert!((got.max_att_err_rad[m] - direct).abs() < 1e-15, "axis {m}");
            }
        }
        // Yaw 7 rad wraps to 7 − 2π ≈ 0.717, so the ψ maximum stays below π.
        assert!(s.whole().max_att_err_rad[2] < std::f64::consts::PI);
    }

    #[test]
    fn empty_windows() {
        let mut s = TrackingStats::new(10.0);
        assert_eq!(s.whole().samples, 0);
        assert!(s.after_transient().is_none());
        s.add(1.0, &[0.0, 0.0, 0.2], &[0.0; 3]);
        assert_eq!(s.whole().max_pos_err_m, 0.2);
        assert_eq!(s.whole().from_s, 1.0);
        assert!(s.after_transient().is_none());
    }
}
