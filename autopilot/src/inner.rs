//! Inner loop: attitude tracking by the second-order sliding mode of eq. 26-30 with E9-E12.

use crate::config::{AutopilotConfig, InnerGains};
use crate::filter::FiniteTimeFilter;
use crate::sig::{sig_half_reg, sig_half_reg_deriv, unit_pow};
use nalgebra::{Matrix3, Vector3};
use plant::kinematics::{e3, euler_rate, euler_rate_dot, euler_rate_inv};
use plant::{HeliParams, State};

/// Diagnostics of one inner step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InnerOutput {
    /// `U2 = [δlon, δlat, δped]` before saturation (rad).
    pub u2_rad: Vector3<f64>,
    /// Attitude error `e_Θ = Θ_1c - Θ` (rad).
    pub e_theta_rad: Vector3<f64>,
    /// Sliding variable `s_Θ` (eq. 28).
    pub s: Vector3<f64>,
}

/// The inner (attitude) controller. Pure: no allocation, I/O or clock.
#[derive(Debug, Clone)]
pub struct InnerLoop {
    gains: InnerGains,
    model: HeliParams,
    b_inv: Matrix3<f64>,
    dt_s: f64,
    eps: f64,
    integral_limit: f64,
    /// Eq. 27: `Θ1c → Θ_d`, `Θ2c ≈ Θ̇_d`, `Θ3c ≈ Θ̈_d` (E9).
    theta_c: FiniteTimeFilter<3>,
    /// `∫ (k3 s/‖s‖ + k4 s) dt` of eq. 30.
    integral: Vector3<f64>,
}

impl InnerLoop {
    pub fn new(cfg: &AutopilotConfig, model: HeliParams) -> Self {
        Self {
            gains: cfg.gains.inner,
            b_inv: model.b().try_inverse().expect("B is invertible (validated, E12)"),
            model,
            dt_s: cfg.rates.inner_dt_s(),
            eps: cfg.sig_eps,
            integral_limit: cfg.integral_limit,
            theta_c: FiniteTimeFilter::new(cfg.filters.inner(&cfg.rates)),
            integral: Vector3::zeros(),
        }
    }

    /// One inner step towards `theta_d` with collective `col_rad`. The integral term of eq. 30 is the
    /// inner loop's own disturbance compensation (the second state of Lemma 1's system).
    pub fn step(&mut self, x: &State, theta_d: &Vector3<f64>, col_rad: f64) -> InnerOutput {
        let k = &self.gains;
        let m = &self.model;
        self.theta_c.step(theta_d, self.dt_s);
        let (th1, th2, th3) = (self.theta_c.output(0), self.theta_c.output(1), self.theta_c.output(2));
        let th = &x.theta_rad;
        let om = &x.omega_rad_s;
        let pi = euler_rate(th);
        let theta_dot = pi * om;
        let mut e = th1 - th;
        // Yaw error on the circle, so ψ_d = π - δ and ψ = -π + δ are 2δ apart, not 2π - 2δ.
        e[2] = wrap_pi(e[2]);
        let e_dot = th2 - theta_dot;
        // eq. 28 with the regularised sig½ (E11).
        let s = e_dot + sig_half_reg(&e, self.eps) * k.beta2;
        let ds_extra = sig_half_reg_deriv(&e, self.eps).component_mul(&e_dot) * k.beta2;
        let j = m.j();
        let f_nom = -(om.cross(&j.component_mul(om))).component_div(&j)
            + m.a().component_mul(om)
            + e3() * (m.n_col_per_s2 * col_rad);
        let lim = self.integral_limit;
        self.integral += (unit_pow(&s, 1.0) * k.k3 + s * k.k4) * self.dt_s;
        self.integral = self.integral.map(|v| v.clamp(-lim, lim));
        // eq. 30 with Π̇ for Π̈ (E10): Π B U2 = Θ3c - Π̇Ω + β2 σ'(e) ė - Π f + k1 s/‖s‖^½ + k2 s + ∫...
        let bracket = th3 - euler_rate_dot(th, &theta_dot) * om + ds_extra - pi * f_nom
            + unit_pow(&s, 0.5) * k.k1
            + s * k.k2
            + self.integral;
        let u2 = self.b_inv * euler_rate_inv(th) * bracket;
        InnerOutput {
            u2_rad: u2,
            e_theta_rad: e,
            s,
        }
    }
}

/// `a` wrapped to (-π, π].
pub fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w == -PI {
        PI
    } else {
        w
    }
}
