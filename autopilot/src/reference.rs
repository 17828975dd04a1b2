//! Analytic references: the rest-to-rest quintic.

use ipc_types::{RefPoint, Reference};
use nalgebra::Vector3;

/// Rest-to-rest quintic from `p0` to `p1` over `[t0, t0 + T]` with constant yaw:
/// `p(t) = p0 + (p1 - p0) (10 s³ - 15 s⁴ + 6 s⁵)`, `s = (t - t0)/T`; zero velocity and acceleration
/// at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    pub p0_ned: Vector3<f64>,
    pub p1_ned: Vector3<f64>,
    pub t0_s: f64,
    pub duration_s: f64,
    pub yaw_rad: f64,
}

impl Reference for Quintic {
    fn sample(&self, t_s: f64) -> RefPoint {
        let tt = self.duration_s;
        let s = ((t_s - self.t0_s) / tt).clamp(0.0, 1.0);
        let (s2, s3) = (s * s, s * s * s);
        let h = s3 * (10.0 - 15.0 * s + 6.0 * s2);
        let hd = 30.0 * s2 * (1.0 - s) * (1.0 - s) / tt;
        let hdd = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2) / (tt * tt);
        // Jerk and snap are zero outside the span (and s is clamped there).
        let inside = t_s > self.t0_s && t_s < self.t0_s + tt;
        let (h3, h4) = if inside {
            (
                60.0 * (1.0 - 6.0 * s + 6.0 * s2) / (tt * tt * tt),
                360.0 * (2.0 * s - 1.0) / (tt * tt * tt * tt),
            )
        } else {
            (0.0, 0.0)
        };
        let d = self.p1_ned - self.p0_ned;
        RefPoint {
            p_ned: (self.p0_ned + d * h).into(),
            v_ned: (d * hd).into(),
            a_ned: (d * hdd).into(),
            j_ned: (d * h3).into(),
            s_ned: (d * h4).into(),
            yaw_rad: self.yaw_rad,
            ..RefPoint::default()
        }
    }

    fn end_time_s(&self) -> f64 {
        self.t0_s + self.duration_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_derivatives_match_finite_differences_and_rest_at_ends() {
        let q = Quintic {
            p0_ned: Vector3::zeros(),
            p1_ned: Vector3::new(240.0, 240.0, -20.0),
            t0_s: 0.0,
            duration_s: 35.0,
            yaw_rad: 0.0,
        };
        let h = 1e-5;
        for &t in &[1.0, 10.0, 17.5, 30.0] {
            let (a, b, c) = (q.sample(t - h), q.sample(t), q.sample(t + h));
            for k in 0..3 {
                assert!(((c.p_ned[k] - a.p_ned[k]) / (2.0 * h) - b.v_ned[k]).abs() < 1e-6);
                assert!(((c.v_ned[k] - a.v_ned[k]) / (2.0 * h) - b.a_ned[k]).abs() < 1e-6);
                assert!(((c.a_ned[k] - a.a_ned[k]) / (2.0 * h) - b.j_ned[k]).abs() < 1e-6);
                assert!(((c.j_ned[k] - a.j_ned[k]) / (2.0 * h) - b.s_ned[k]).abs() < 1e-6);
            }
        }
        let end = q.sample(40.0);
        assert_eq!(end.p_ned, [240.0, 240.0, -20.0]);
        assert_eq!(end.v_ned, [0.0; 3]);
        assert_eq!(q.sample(0.0).v_ned, [0.0; 3]);
    }
}
