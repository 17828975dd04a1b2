//! Collision-avoidance potential of eq. 20-21, made C¹ (E7, E8).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Parameters of the potential `γ_ij` (eq. 21), which the paper leaves unset except `r_a = 8 m`.
///
/// The printed potential `η ε_a^((ρ_a - d)/(ρ_a - r_a))` jumps from `η ε_a` to 0 at `d = r_a`; the
/// filters differentiate that jump into tilt commands of more than 80° (E8). We subtract its value and
/// slope at `r_a`: `γ(d) = g(d) - g(r_a) - g'(r_a)(d - r_a)` for `d < r_a`, 0 beyond, with
/// `g(d) = η ε_a^((ρ_a - d)/(ρ_a - r_a))`. `g` is convex, so `γ ≥ 0`, and `γ`, `γ'` vanish at `r_a`.
///
/// Defaults (r_a = 5 m, ρ_a = 1 m, ε_a = 0.01, η = 1 m², E7: η carries m² so that `∂γ/∂P` is a
/// length): no effect at or beyond 5 m, the scenarios' separation `s_min`, which every plan keeps
/// (flight plans keep `s_min` + 1 m); the gradient is 2.5 cm at 4 m, 0.35 m at 2 m and 3.6 m at
/// contact. Separation comes from the planned trajectories; this is the last-resort term, for an
/// airframe that has left its plan. Table 2's r_a = 8 m (with ρ_a = 2 m; [`PotentialParams::table2`])
/// acts on every planned close approach under 8 m and pushes the airframes off their references
/// there (docs/tracking.md, "The collision potential").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PotentialParams {
    /// Safe flight radius `r_a` (m): no effect beyond.
    pub r_a_m: f64,
    /// `ρ_a` (m), `0 < ρ_a < r_a`.
    pub rho_a_m: f64,
    /// `ε_a`, `0 < ε_a < 1`.
    pub eps_a: f64,
    /// `η` (m²).
    pub eta_m2: f64,
}

impl Default for PotentialParams {
    fn default() -> Self {
        Self {
            r_a_m: 5.0,
            rho_a_m: 1.0,
            eps_a: 0.01,
            eta_m2: 1.0,
        }
    }
}

impl PotentialParams {
    /// Table 2's safe radius `r_a` = 8 m, with ρ_a = 2 m (η and ε_a as the default: the paper gives
    /// neither, E8): what the `paper` and `printed` laws fly, so they stay the paper's. The default
    /// (5 m, 1 m: the extended law's) departs from Table 2 for the reason above.
    pub fn table2() -> Self {
        Self {
            r_a_m: 8.0,
            rho_a_m: 2.0,
            ..Self::default()
        }
    }

    /// `c = ln ε_a / (ρ_a - r_a) > 0`, so `g(d) = η exp(c (ρ_a - d))`.
    fn c(&self) -> f64 {
        self.eps_a.ln() / (self.rho_a_m - self.r_a_m)
    }

    /// `γ(d)` (m²).
    pub fn gamma(&self, d: f64) -> f64 {
        if d >= self.r_a_m {
            return 0.0;
        }
        let c = self.c();
        let g = |d: f64| self.eta_m2 * (c * (self.rho_a_m - d)).exp();
        let gr = self.eta_m2 * self.eps_a;
        g(d) - gr + c * gr * (d - self.r_a_m)
    }

    /// `dγ/dd` (m), ≤ 0.
    pub fn dgamma(&self, d: f64) -> f64 {
        if d >= self.r_a_m {
            return 0.0;
        }
        let c = self.c();
        -c * (self.eta_m2 * (c * (self.rho_a_m - d)).exp() - self.eta_m2 * self.eps_a)
    }

    /// `Σ_{j≠i} ∂γ_ij/∂P_i` (m) for airframe `i` at `p_i` among `others` (eq. 20, summed over j ≠ i
    /// as E7 reads it). Coincident positions contribute nothing (no direction to push in).
    pub fn gradient(&self, p_i: &Vector3<f64>, others: &[Vector3<f64>]) -> Vector3<f64> {
        let mut g = Vector3::zeros();
        for p_j in others {
            let d_vec = p_i - p_j;
            let d = d_vec.norm();
            if d > 0.0 && d < self.r_a_m {
                g += d_vec * (self.dgamma(d) / d);
            }
        }
        g
    }

    /// Checks `0 < ρ_a < r_a`, `0 < ε_a < 1`, `η ≥ 0`; the error names the field.
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        if !(self.r_a_m.is_finite() && self.r_a_m > 0.0) {
            return Err(("r_a_m".into(), self.r_a_m, "must be finite and > 0"));
        }
        if !(self.rho_a_m > 0.0 && self.rho_a_m < self.r_a_m) {
            return Err(("rho_a_m".into(), self.rho_a_m, "must satisfy 0 < rho_a_m < r_a_m"));
        }
        if !(self.eps_a > 0.0 && self.eps_a < 1.0) {
            return Err(("eps_a".into(), self.eps_a, "must satisfy 0 < eps_a < 1"));
        }
        if !(self.eta_m2.is_finite() && self.eta_m2 >= 0.0) {
            return Err(("eta_m2".into(), self.eta_m2, "must be finite and >= 0"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn potential_is_c1_at_r_a_and_gradient_matches_finite_difference() {
        let p = PotentialParams::default();
        let r = p.r_a_m;
        assert!(p.gamma(r - 1e-9).abs() < 1e-9 && p.dgamma(r - 1e-9).abs() < 1e-9);
        assert_eq!(p.gamma(r + 1.0), 0.0);
        for &d in &[0.5, 2.0, 4.0, 4.9] {
            let h = 1e-6;
            let fd = (p.gamma(d + h) - p.gamma(d - h)) / (2.0 * h);
            assert!((fd - p.dgamma(d)).abs() < 1e-6, "at {d}");
            assert!(p.gamma(d) > 0.0 && p.dgamma(d) < 0.0);
        }
        assert!((p.dgamma(4.0) + 0.025).abs() < 0.001, "{}", p.dgamma(4.0));
        assert!((p.dgamma(2.0) + 0.352).abs() < 0.001, "{}", p.dgamma(2.0));
        assert!((p.dgamma(0.0) + 3.62).abs() < 0.01, "{}", p.dgamma(0.0));
        // Table 2's r_a = 8 m with ρ_a = 2 m, for comparison: 2.8 cm at 6 m.
        let t2 = PotentialParams {
            r_a_m: 8.0,
            rho_a_m: 2.0,
            ..p
        };
        assert!((t2.dgamma(6.0) + 0.028).abs() < 0.001, "{}", t2.dgamma(6.0));
        // The gradient points from i towards j (so -∂γ/∂P_i in e_P pushes i away from j).
        let pi = Vector3::new(0.0, 0.0, 0.0);
        let pj = Vector3::new(3.0, 0.0, 0.0);
        let g = p.gradient(&pi, &[pj]);
        assert!(g[0] > 0.0 && g[1] == 0.0);
        assert!(p.validate().is_ok());
        assert!(PotentialParams { rho_a_m: 9.0, ..p }.validate().is_err());
    }
}
