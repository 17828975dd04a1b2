//! Inner loop: attitude tracking by the second-order sliding mode of eq. 26-30 with E9-E12.

use crate::config::{AutopilotConfig, InnerGains};
use crate::filter::FiniteTimeFilter;
use crate::flatness::Jet;
use crate::sig::{sig_half_reg, sig_half_reg_deriv, unit_pow};
use nalgebra::{Matrix3, Vector3};
use plant::kinematics::{e3, euler_rate, euler_rate_dot, euler_rate_inv};
use plant::{HeliParams, State};

/// Share of the angular acceleration the actuator limits allow (`|B| u_max` per axis) that the
/// feed-forward reference model may ask for; the rest stays for the feedback and the rate damping
/// (holding 1.6 rad/s against Table 1's `A` takes 30 % of the cyclic range).
pub const FF_MODEL_AUTHORITY: f64 = 0.5;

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
    /// Natural frequency (rad/s) of the reference model that follows the feed-forward attitude.
    ff_model_rad_s: f64,
    /// Bound on each component of `Θ̈_m` (rad/s²): [`FF_MODEL_AUTHORITY`] of what the cyclic and
    /// pedal limits can give through `B`.
    ff_model_max_acc: Vector3<f64>,
    /// Its state `(Θ_m, Θ̇_m)`, None until the first feed-forward step (and after one without).
    ff_model: Option<(Vector3<f64>, Vector3<f64>)>,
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
            ff_model_rad_s: cfg.ff_model_rad_s,
            ff_model_max_acc: {
                let lim = Vector3::new(cfg.limits.lon_rad, cfg.limits.lat_rad, cfg.limits.ped_rad);
                model.b().abs() * lim * FF_MODEL_AUTHORITY
            },
            ff_model: None,
        }
    }

    /// The reference model `Θ̈_m = Θ̈_ff + 2ω (Θ̇_ff − Θ̇_m) + ω² (Θ_ff − Θ_m)`, started at the
    /// airframe's attitude and attitude rate: it follows a smooth feed-forward exactly (its error
    /// obeys a critically damped linear equation that starts at zero), and where the feed-forward's
    /// rate jumps (a plan that leaves rest with non-zero jerk, the end of a plan) it joins it within
    /// a few `1/ω` with an angular acceleration bounded by `ff_model_max_acc` instead of asking for
    /// a rate step.
    /// Returns `(Θ_m, Θ̇_m, Θ̈_m)`.
    fn follow(&mut self, x: &State, ff: &[Jet; 3]) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let w = self.ff_model_rad_s;
        let v = Vector3::new(ff[0].v, ff[1].v, ff[2].v);
        let d = Vector3::new(ff[0].d, ff[1].d, ff[2].d);
        let dd = Vector3::new(ff[0].dd, ff[1].dd, ff[2].dd);
        let (th, thd) = self
            .ff_model
            .unwrap_or_else(|| (x.theta_rad, euler_rate(&x.theta_rad) * x.omega_rad_s));
        let mut e = v - th;
        e[2] = wrap_pi(e[2]);
        let a = &self.ff_model_max_acc;
        let thdd = (dd + (d - thd) * (2.0 * w) + e * (w * w)).zip_map(a, |v, m| v.clamp(-m, m));
        let thd_next = thd + thdd * self.dt_s;
        let th_next = th + thd_next * self.dt_s;
        self.ff_model = Some((th_next, thd_next));
        (th, thd, thdd)
    }

    /// One inner step towards `theta_d` with collective `col_rad`. The integral term of eq. 30 is the
    /// inner loop's own disturbance compensation (the second state of Lemma 1's system).
    ///
    /// With a feed-forward attitude `ff` (its value, rate and acceleration known exactly), the
    /// filter of eq. 27 runs on `Θ_d − ff` alone and the reference model of `InnerLoop::follow` on
    /// `ff` is added back to its three outputs, so the filter's lag and its numerical derivatives
    /// act only on the feedback part of `Θ_d`.
    pub fn step(&mut self, x: &State, theta_d: &Vector3<f64>, ff: Option<&[Jet; 3]>, col_rad: f64) -> InnerOutput {
        let (th1, th2, th3) = match ff {
            Some(ff) => {
                let mut delta = theta_d - Vector3::new(ff[0].v, ff[1].v, ff[2].v);
                delta[2] = wrap_pi(delta[2]);
                self.theta_c.step(&delta, self.dt_s);
                let (m0, m1, m2) = self.follow(x, ff);
                (
                    self.theta_c.output(0) + m0,
                    self.theta_c.output(1) + m1,
                    self.theta_c.output(2) + m2,
                )
            }
            None => {
                self.ff_model = None;
                self.theta_c.step(theta_d, self.dt_s);
                (self.theta_c.output(0), self.theta_c.output(1), self.theta_c.output(2))
            }
        };
        let k = &self.gains;
        let m = &self.model;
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
