//! Outer loop: position tracking through a virtual velocity, eq. 19-26 with E6-E9.

use crate::config::{AutopilotConfig, Law, OuterGains};
use crate::filter::FiniteTimeFilter;
use crate::flatness::{self, Jet};
use crate::potential::PotentialParams;
use crate::sig::{sig_half, sig_half_reg, sign, sign_reg};
use ipc_types::RefPoint;
use nalgebra::Vector3;
use plant::kinematics::{e3, thrust_axis};
use plant::{HeliParams, State};

/// What the outer loop hands to the inner loop (held between outer steps), with its diagnostics.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OuterOutput {
    /// Desired attitude `Θ_d = [φ_d, θ_d, ψ_d]` (rad).
    pub theta_d_rad: Vector3<f64>,
    /// Collective `δcol` (rad, deviation from trim).
    pub col_rad: f64,
    /// Position error `ē_P = P_d - P` (eq. 19, m).
    pub e_p_m: Vector3<f64>,
    /// Velocity error `e_V = V_d - V` (eq. 31, m/s).
    pub e_v_m_s: Vector3<f64>,
    /// Virtual velocity `V_d` (eq. 22, m/s).
    pub v_d_m_s: Vector3<f64>,
    /// Extended law with `flat_feed_forward`: the attitude `[φ, θ, ψ]` that the reference alone
    /// asks for (its acceleration less the disturbance estimate, no feedback), with its exact first
    /// and second derivatives from the reference's jerk and snap ([`crate::flatness`]). The inner
    /// loop filters only `Θ_d` minus this.
    pub attitude_ff: Option<[Jet; 3]>,
}

/// The outer (position / virtual-velocity) controller. Pure: no allocation, I/O or clock.
#[derive(Debug, Clone)]
pub struct OuterLoop {
    law: Law,
    gains: OuterGains,
    potential: PotentialParams,
    model: HeliParams,
    dt_s: f64,
    max_tilt_rad: f64,
    /// ε of the regularised sig½ on e_P (m) and e_V (m/s), extended law.
    eps_p: f64,
    eps_v: f64,
    /// Bound on the fed-forward reference acceleration (m/s², extended law).
    max_ref_accel: f64,
    /// Extended law: feed the reference's attitude, rate and acceleration forward (flatness).
    flat_ff: bool,
    /// Eq. 25: `ξ1 → V_d` (or its feedback part, extended law), `ξ2 ≈ its derivative`.
    xi: FiniteTimeFilter<2>,
    /// Extended law: the held feedback acceleration `k3V sig½(e_V) + k4V sign(e_V) + ξ2`.
    nu_fb: Vector3<f64>,
    /// The feedback acceleration in use when `nu_fb` was last updated, and the inner steps since:
    /// the extended law ramps from one to the other over an outer period (first-order hold).
    nu_fb_from: Vector3<f64>,
    since_outer: u32,
    ratio: u32,
    out: OuterOutput,
}

impl OuterLoop {
    pub fn new(cfg: &AutopilotConfig, model: HeliParams) -> Self {
        Self {
            law: cfg.law,
            gains: cfg.gains.outer,
            potential: cfg.potential,
            model,
            dt_s: cfg.rates.outer_dt_s(),
            max_tilt_rad: cfg.max_tilt_cmd_rad,
            eps_p: cfg.outer_sig_eps[0],
            eps_v: cfg.outer_sig_eps[1],
            max_ref_accel: cfg.max_ref_accel_m_s2,
            flat_ff: cfg.flat_feed_forward && cfg.law == Law::Extended,
            xi: FiniteTimeFilter::new(cfg.filters.outer(&cfg.rates)),
            nu_fb: Vector3::zeros(),
            nu_fb_from: Vector3::zeros(),
            since_outer: 0,
            ratio: cfg.rates.ratio(),
            out: OuterOutput::default(),
        }
    }

    /// One outer step. `neighbors` are the other airframes' positions (for eq. 20).
    pub fn step(&mut self, x: &State, r: &RefPoint, neighbors: &[Vector3<f64>]) -> OuterOutput {
        let k = &self.gains;
        let p_d = Vector3::from(r.p_ned);
        let pd_dot = Vector3::from(r.v_ned);
        // eq. 19, and eq. 20 (E7): the assist error, minus Σ_j ∂γ_ij/∂P_i.
        let e_bar = p_d - x.p_ned;
        let e_p = e_bar - self.potential.gradient(&x.p_ned, neighbors);
        // Extended law: regularised sig½ (the E11 form) so the small-signal gain stays finite; see
        // `AutopilotConfig::outer_sig_eps`.
        let sig_p = if self.law == Law::Extended {
            sig_half_reg(&e_p, self.eps_p)
        } else {
            sig_half(&e_p)
        };
        // Extended law: `sign` regularised with the same ε, so that no term of ν jumps when an
        // error crosses zero (a jump of k4V sign(e_V) is a cyclic bump the attitude loop flies).
        let extended = self.law == Law::Extended;
        let sgn = |v: &Vector3<f64>, eps: f64| if extended { sign_reg(v, eps) } else { sign(v) };
        let fb = sig_p * k.k1v + sgn(&e_p, self.eps_p) * k.k2v;
        let v_d = fb + pd_dot; // eq. 22
        let e_v = v_d - x.v_ned; // eq. 31
        let sig_v = if self.law == Law::Extended {
            sig_half_reg(&e_v, self.eps_v)
        } else {
            sig_half(&e_v)
        };
        let sm = sig_v * k.k3v + sgn(&e_v, self.eps_v) * k.k4v;
        self.out.e_p_m = e_bar;
        self.out.e_v_m_s = e_v;
        self.out.v_d_m_s = v_d;
        match self.law {
            Law::Extended => {
                // The reference acceleration is known exactly: filter only the feedback part of V_d
                // (so the filter lag acts on the small term only) and hold the feedback acceleration;
                // `refresh` adds P̈_d and the disturbance estimate at the inner rate.
                self.xi.step(&fb, self.dt_s);
                self.nu_fb_from = self.ramp();
                self.nu_fb = sm + self.xi.output(1);
                self.since_outer = 0;
                // The attitude is resolved by the next `refresh`, at the inner rate.
                self.out
            }
            Law::Paper | Law::Printed => {
                // ν: the commanded acceleration V̇ (eq. 23 rearranged, E6); ξ2 stands for V̇_d (E9).
                self.xi.step(&v_d, self.dt_s);
                let nu = sm + self.xi.output(1);
                self.resolve(x, &nu, r.yaw_rad);
                self.out
            }
        }
    }

    /// Extended law, every inner period: `ν = ν_fb + P̈_d(t) - Δ̂_V(t)` with the held feedback part, and
    /// the attitude and collective resolved from it at the inner rate. The dominant, smooth terms then
    /// reach the attitude loop without the outer loop's staircase, which the attitude filter of eq. 27
    /// would otherwise differentiate twice. Paper/printed laws: returns the held output.
    pub fn refresh(&mut self, x: &State, r: &RefPoint, d_hat_v: &Vector3<f64>) -> OuterOutput {
        if self.law == Law::Extended {
            self.since_outer = self.since_outer.saturating_add(1);
            let (a_ff, clipped) = self.feed_forward(&r.a_ned);
            let nu = self.ramp() + a_ff - d_hat_v;
            self.resolve(x, &nu, r.yaw_rad);
            self.out.attitude_ff = if self.flat_ff {
                self.attitude_ff(x, r, &a_ff, clipped)
            } else {
                None
            };
        }
        self.out
    }

    /// The attitude the reference alone asks for, with its derivatives: the reference's specific
    /// force (acceleration `a_ff`, jerk and snap, with the disturbance estimate held) resolved as in
    /// [`Self::resolve`] at the measured yaw, whose rate and acceleration are the reference's. None
    /// where the force does not point upward by a margin (no attitude defined) or exceeds the tilt
    /// limit (the limited `Θ_d` is then filtered whole). A clipped acceleration has no derivatives.
    fn attitude_ff(&self, x: &State, r: &RefPoint, a_ff: &Vector3<f64>, clipped: bool) -> Option<[Jet; 3]> {
        let (j, s) = if clipped {
            ([0.0; 3], [0.0; 3])
        } else {
            (r.j_ned, r.s_ned)
        };
        let f = flatness::specific_force(a_ff, &j, &s, self.model.g_m_s2);
        let up = -f[2].v;
        if !(up > 1.0) || f[0].v.hypot(f[1].v) > up * self.max_tilt_rad.tan() {
            return None;
        }
        let psi = Jet::new(x.theta_rad[2], r.yaw_rate_rad_s, r.yaw_acc_rad_s2);
        let [phi, theta] = flatness::attitude(&f, psi);
        Some([phi, theta, Jet::new(r.yaw_rad, r.yaw_rate_rad_s, r.yaw_acc_rad_s2)])
    }

    /// The reference acceleration, its norm limited to `max_ref_accel_m_s2`. A plan's acceleration
    /// between its last LG node and `t_f` is the control polynomial extrapolated there, which
    /// nothing bounds: on a minimum-time paper10 plan it reaches 19-25 m/s² at `t_f`. Limited, the
    /// feedback absorbs the rest of that stop.
    /// Returns the (limited) acceleration and whether it was limited.
    fn feed_forward(&self, a_ned: &[f64; 3]) -> (Vector3<f64>, bool) {
        let a = Vector3::from(*a_ned);
        let n = a.norm();
        if n > self.max_ref_accel {
            (a * (self.max_ref_accel / n), true)
        } else {
            (a, false)
        }
    }

    /// The feedback acceleration ramped linearly over the outer period towards the latest outer
    /// output. Stepping it instead makes the attitude filter (eq. 27) differentiate every step twice
    /// into a command ripple at the outer rate.
    fn ramp(&self) -> Vector3<f64> {
        let a = (self.since_outer as f64 / self.ratio as f64).min(1.0);
        self.nu_fb_from + (self.nu_fb - self.nu_fb_from) * a
    }

    /// Attitude and collective from the commanded acceleration `nu` (eq. 24 and 26 as resolved in E6,
    /// or as printed for [`Law::Printed`]).
    fn resolve(&mut self, x: &State, nu: &Vector3<f64>, yaw_d: f64) {
        let psi = x.theta_rad[2];
        let (sp, cp) = psi.sin_cos();
        let m = &self.model;
        let w = x.v_ned[2];
        let (phi_d, theta_d, col) = match self.law {
            Law::Paper | Law::Extended => {
                // E6: resolve the attitude from the total specific force f = ν - g e3 (f = R e3 T, T < 0).
                let f = self.limit_tilt(nu - e3() * m.g_m_s2);
                let fn_ = f.norm();
                let phi = ((sp * f[0] - cp * f[1]) / -fn_).clamp(-1.0, 1.0).asin();
                let theta = (-(cp * f[0] + sp * f[1])).atan2(-f[2]);
                let col = (m.trim_thrust_m_s2 - m.z_w_per_s * w - fn_) / m.z_col;
                (phi, theta, col)
            }
            Law::Printed => {
                // Eq. 23, 24, 26 as printed (E6), with |Z_col| so that eq. 24 is real.
                let u1 = -e3() * m.g_m_s2 - thrust_axis(&x.theta_rad) * (-m.g_m_s2 + m.z_w_per_s * w) + nu;
                let n = u1.norm().max(1e-12);
                let col = (u1.dot(&u1) / m.z_col.abs()).sqrt();
                let phi = ((sp * u1[0] - cp * u1[1]) / n).clamp(-1.0, 1.0).asin();
                let theta = ((cp * u1[0] + sp * u1[1]) / u1[2]).atan();
                (phi, theta, col)
            }
        };
        // The resolved laws are tilt-limited through f already; this bounds the printed law too.
        let lim = self.max_tilt_rad;
        self.out.theta_d_rad = Vector3::new(phi_d.clamp(-lim, lim), theta_d.clamp(-lim, lim), yaw_d);
        self.out.col_rad = col;
    }

    /// `f` with its tilt from vertical limited to `max_tilt_cmd_rad`: the horizontal part is scaled
    /// down and the vertical part kept, so the collective (from `‖f‖`) still holds altitude. A
    /// commanded upward or zero thrust (`f_z ≥ 0`, faster than free fall) keeps a minimal upward
    /// thrust of 0.1 m/s² so the attitude stays defined.
    fn limit_tilt(&self, mut f: Vector3<f64>) -> Vector3<f64> {
        const MIN_UP_M_S2: f64 = 0.1;
        if f[2] > -MIN_UP_M_S2 {
            f[2] = -MIN_UP_M_S2;
        }
        let h = (f[0] * f[0] + f[1] * f[1]).sqrt();
        let h_max = -f[2] * self.max_tilt_rad.tan();
        if h > h_max {
            let k = h_max / h;
            f[0] *= k;
            f[1] *= k;
        }
        f
    }

    /// Level-attitude safe state (stale input): `Θ_d = [0, 0, ψ]`, collective holding the vertical
    /// speed at zero with the current disturbance estimate. Resets nothing, so tracking can resume.
    pub fn level_hold(&mut self, x: &State, d_hat_v: &Vector3<f64>) -> OuterOutput {
        let m = &self.model;
        let w = x.v_ned[2];
        // Vertical specific force that damps w (1/s) and cancels the estimated disturbance.
        let f_z = -w - d_hat_v[2] - m.g_m_s2;
        let col = (m.trim_thrust_m_s2 - m.z_w_per_s * w - f_z.abs()) / m.z_col;
        self.out.theta_d_rad = Vector3::new(0.0, 0.0, x.theta_rad[2]);
        self.out.col_rad = col;
        self.out
    }

    /// The last output.
    pub fn output(&self) -> &OuterOutput {
        &self.out
    }
}
