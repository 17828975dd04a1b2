//! Differential flatness of the attitude reference: the desired roll and pitch (eq. 26 as resolved
//! in E6) and their first two time derivatives, exactly, from the reference's specific force and its
//! derivatives (acceleration, jerk, snap) and the yaw's.
//!
//! The attitude filter of eq. 27 estimates `Θ̇_d` and `Θ̈_d` by differentiating `Θ_d` numerically,
//! with a lag of a few filter constants; on a polynomial plan they are known. Derivatives are carried
//! by second-order jets (truncated Taylor series `v + d ε + ½ dd ε²`), so the chain rule through
//! `asin` and `atan2` is exact rather than approximated.

use nalgebra::Vector3;

/// A value with its first and second time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Jet {
    pub v: f64,
    pub d: f64,
    pub dd: f64,
}

impl Jet {
    pub fn new(v: f64, d: f64, dd: f64) -> Self {
        Self { v, d, dd }
    }

    fn add(self, o: Self) -> Self {
        Self::new(self.v + o.v, self.d + o.d, self.dd + o.dd)
    }

    fn sub(self, o: Self) -> Self {
        Self::new(self.v - o.v, self.d - o.d, self.dd - o.dd)
    }

    fn neg(self) -> Self {
        Self::new(-self.v, -self.d, -self.dd)
    }

    fn mul(self, o: Self) -> Self {
        Self::new(
            self.v * o.v,
            self.d * o.v + self.v * o.d,
            self.dd * o.v + 2.0 * self.d * o.d + self.v * o.dd,
        )
    }

    fn div(self, o: Self) -> Self {
        let w = self.v / o.v;
        let wd = (self.d - w * o.d) / o.v;
        let wdd = (self.dd - 2.0 * wd * o.d - w * o.dd) / o.v;
        Self::new(w, wd, wdd)
    }

    fn sqrt(self) -> Self {
        let s = self.v.sqrt();
        let sd = self.d / (2.0 * s);
        Self::new(s, sd, (self.dd - 2.0 * sd * sd) / (2.0 * s))
    }

    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        let d2 = self.d * self.d;
        (
            Self::new(s, c * self.d, c * self.dd - s * d2),
            Self::new(c, -s * self.d, -s * self.dd - c * d2),
        )
    }

    /// `asin`, its argument kept inside `[-1, 1]` (derivatives then taken at the clamped value, with
    /// `1 - u²` kept away from 0).
    fn asin(self) -> Self {
        let u = self.v.clamp(-1.0, 1.0);
        let q = (1.0 - u * u).max(1e-12);
        let r = q.sqrt();
        Self::new(u.asin(), self.d / r, self.dd / r + u * self.d * self.d / (q * r))
    }

    /// `atan2(self, x)`.
    fn atan2(self, x: Self) -> Self {
        let (b, c) = (self, x);
        let n = c.v * b.d - b.v * c.d;
        let den = b.v * b.v + c.v * c.v;
        let nd = c.v * b.dd - b.v * c.dd;
        let dend = 2.0 * (b.v * b.d + c.v * c.d);
        Self::new(b.v.atan2(c.v), n / den, (nd * den - n * dend) / (den * den))
    }
}

/// Roll and pitch `[φ_d, θ_d]` that point the thrust axis along the specific force `f` at yaw `ψ`
/// (eq. 26 resolved as in E6: `f = R(φ, θ, ψ) e3 T`, `T < 0`), with their first two derivatives.
/// `f` must point upward (`f_z < 0`), which the outer loop's tilt limit guarantees.
pub fn attitude(f: &[Jet; 3], psi: Jet) -> [Jet; 2] {
    let (sp, cp) = psi.sin_cos();
    let n = f[0].mul(f[0]).add(f[1].mul(f[1])).add(f[2].mul(f[2])).sqrt();
    let phi = sp.mul(f[0]).sub(cp.mul(f[1])).div(n).neg().asin();
    let theta = cp.mul(f[0]).add(sp.mul(f[1])).neg().atan2(f[2].neg());
    [phi, theta]
}

/// The jets of the specific force `a − g e3` of a reference with acceleration `a`, jerk `j` and
/// snap `s` (NED).
pub fn specific_force(a: &Vector3<f64>, j: &[f64; 3], s: &[f64; 3], g_m_s2: f64) -> [Jet; 3] {
    [
        Jet::new(a[0], j[0], s[0]),
        Jet::new(a[1], j[1], s[1]),
        Jet::new(a[2] - g_m_s2, j[2], s[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The jets' derivatives match central differences of the value along a smooth path.
    #[test]
    fn attitude_derivatives_match_finite_differences() {
        // f(t), ψ(t): a curving, climbing, yawing flight.
        let f = |t: f64| {
            [
                2.0 * (0.7 * t).sin() + 0.3 * t,
                -1.5 * (1.1 * t).cos(),
                -9.81 - 2.0 * (0.5 * t).sin(),
            ]
        };
        let fd = |t: f64| [1.4 * (0.7 * t).cos() + 0.3, 1.65 * (1.1 * t).sin(), -(0.5 * t).cos()];
        let fdd = |t: f64| [-0.98 * (0.7 * t).sin(), 1.815 * (1.1 * t).cos(), 0.5 * (0.5 * t).sin()];
        let psi = |t: f64| 0.4 * (0.3 * t).sin() + 1.0;
        let jet_at = |t: f64| {
            let (a, b, c) = (f(t), fd(t), fdd(t));
            let fj = [
                Jet::new(a[0], b[0], c[0]),
                Jet::new(a[1], b[1], c[1]),
                Jet::new(a[2], b[2], c[2]),
            ];
            let p = Jet::new(psi(t), 0.12 * (0.3 * t).cos(), -0.036 * (0.3 * t).sin());
            attitude(&fj, p)
        };
        let h = 1e-4;
        for &t in &[0.0, 0.8, 2.3, 5.0] {
            let (m, z, p) = (jet_at(t - h), jet_at(t), jet_at(t + h));
            for k in 0..2 {
                let d1 = (p[k].v - m[k].v) / (2.0 * h);
                let d2 = (p[k].v - 2.0 * z[k].v + m[k].v) / (h * h);
                assert!((z[k].d - d1).abs() < 1e-7, "axis {k} rate at {t}: {} vs {d1}", z[k].d);
                assert!((z[k].dd - d2).abs() < 1e-5, "axis {k} acc at {t}: {} vs {d2}", z[k].dd);
            }
            // The value is the resolution of E6: R(φ, θ, ψ) e3 is along f.
            let th = Vector3::new(z[0].v, z[1].v, psi(t));
            let axis = plant::kinematics::thrust_axis(&th);
            let fv = Vector3::from(f(t));
            assert!(
                (axis + fv / fv.norm()).norm() < 1e-12,
                "thrust axis along -f/|f| at {t}"
            );
        }
    }
}
