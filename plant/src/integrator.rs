//! Fixed-step RK4 with sub-steps, and a fleet of airframes stepped together.

use crate::dynamics::{derivative, Command, State};
use crate::params::{ActuatorLimits, HeliParams, PlantConfig};
use crate::Disturbance;
use nalgebra::Vector3;

/// One emulated airframe: its true parameters, state and the command it last applied.
#[derive(Debug, Clone)]
pub struct Airframe {
    /// Nominal (Table 1) parameters: the disturbance's `Δm`, `ΔJ` refer to these (E5).
    pub nominal: HeliParams,
    /// True parameters the plant integrates (nominal with the bias of E4).
    pub truth: HeliParams,
    pub limits: ActuatorLimits,
    pub state: State,
    /// The command after saturation, as last applied.
    pub applied: Command,
}

impl Airframe {
    /// An airframe at rest at `p0`.
    pub fn new(cfg: &PlantConfig, p0: Vector3<f64>) -> Self {
        Self {
            nominal: cfg.params,
            truth: cfg.params.biased(&cfg.uncertainty),
            limits: cfg.limits,
            state: State::at_rest(p0),
            applied: Command::default(),
        }
    }

    /// Disturbance accelerations `(d_V, d_Ω)` on this airframe at `t_s` (E5).
    pub fn disturbance(&self, d: &Disturbance, t_s: f64) -> (Vector3<f64>, Vector3<f64>) {
        let dv = d.force_n(t_s, self.nominal.m_kg) / self.truth.m_kg;
        let dw = d.torque_n_m(t_s, &self.nominal.j_kg_m2).component_div(&self.truth.j());
        (dv, dw)
    }

    /// Advances `dt_s` from `t_s` by `substeps` RK4 steps, holding the saturated command `u`.
    pub fn step(&mut self, d: &Disturbance, t_s: f64, dt_s: f64, substeps: u32, u: &Command) {
        let u = u.saturated(&self.limits);
        self.applied = u;
        let h = dt_s / substeps as f64;
        let mut x = self.state;
        let mut t = t_s;
        let f = |t: f64, x: &State| {
            let (dv, dw) = self.disturbance(d, t);
            derivative(&self.truth, x, &u, &dv, &dw)
        };
        for _ in 0..substeps {
            let k1 = f(t, &x);
            let k2 = f(t + 0.5 * h, &x.add_scaled(&k1, 0.5 * h));
            let k3 = f(t + 0.5 * h, &x.add_scaled(&k2, 0.5 * h));
            let k4 = f(t + h, &x.add_scaled(&k3, h));
            x = State {
                p_ned: x.p_ned + (k1.p_ned + 2.0 * k2.p_ned + 2.0 * k3.p_ned + k4.p_ned) * (h / 6.0),
                v_ned: x.v_ned + (k1.v_ned + 2.0 * k2.v_ned + 2.0 * k3.v_ned + k4.v_ned) * (h / 6.0),
                theta_rad: x.theta_rad
                    + (k1.theta_rad + 2.0 * k2.theta_rad + 2.0 * k3.theta_rad + k4.theta_rad) * (h / 6.0),
                omega_rad_s: x.omega_rad_s
                    + (k1.omega_rad_s + 2.0 * k2.omega_rad_s + 2.0 * k3.omega_rad_s + k4.omega_rad_s) * (h / 6.0),
            };
            t += h;
        }
        self.state = x;
    }
}

/// N airframes sharing one clock, disturbance and step size, stepped together.
#[derive(Debug, Clone)]
pub struct Fleet {
    pub airframes: Vec<Airframe>,
    pub disturbance: Disturbance,
    /// Plant time (s).
    pub t_s: f64,
    /// Plant step (s).
    pub dt_s: f64,
    pub substeps: u32,
    /// Steps taken so far.
    pub step_index: u64,
}

impl Fleet {
    /// A fleet at rest at the given start positions.
    pub fn new(cfg: &PlantConfig, starts: &[Vector3<f64>], dt_s: f64) -> Self {
        Self {
            airframes: starts.iter().map(|p| Airframe::new(cfg, *p)).collect(),
            disturbance: cfg.disturbance,
            t_s: 0.0,
            dt_s,
            substeps: cfg.substeps,
            step_index: 0,
        }
    }

    /// Applies `commands[i]` to airframe `i` for one step. `commands.len()` must equal the number of
    /// airframes.
    pub fn step(&mut self, commands: &[Command]) {
        assert_eq!(commands.len(), self.airframes.len(), "one command per airframe");
        for (a, u) in self.airframes.iter_mut().zip(commands) {
            a.step(&self.disturbance, self.t_s, self.dt_s, self.substeps, u);
        }
        self.step_index += 1;
        // Time from the step count, so long runs do not accumulate rounding.
        self.t_s = self.step_index as f64 * self.dt_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RK4 on a free fall with constant collective deviation matches the closed form.
    #[test]
    fn rk4_matches_closed_form_vertical_motion() {
        let cfg = PlantConfig::default();
        let mut a = Airframe::new(&cfg, Vector3::zeros());
        let col = 0.01;
        let dt = 1e-3;
        for k in 0..2000 {
            a.step(
                &Disturbance::None,
                k as f64 * dt,
                dt,
                2,
                &Command {
                    col_rad: col,
                    ..Command::default()
                },
            );
        }
        // ẇ = Z_w w + Z_col col  (nominal, level): w(t) = c/Z_w (e^{Z_w t} - 1)
        let (zw, c, t) = (cfg.params.z_w_per_s, cfg.params.z_col * col, 2.0);
        let w = c / zw * ((zw * t).exp() - 1.0);
        let z = c / zw * (((zw * t).exp() - 1.0) / zw - t);
        assert!((a.state.v_ned[2] - w).abs() < 1e-9, "{} vs {w}", a.state.v_ned[2]);
        assert!((a.state.p_ned[2] - z).abs() < 1e-9);
    }

    #[test]
    fn fleet_steps_all_airframes_and_keeps_time() {
        let cfg = PlantConfig {
            disturbance: Disturbance::paper(0.05),
            ..PlantConfig::default()
        };
        let mut f = Fleet::new(&cfg, &[Vector3::zeros(), Vector3::new(10.0, 0.0, 0.0)], 1e-3);
        for _ in 0..1000 {
            f.step(&[Command::default(); 2]);
        }
        assert!((f.t_s - 1.0).abs() < 1e-15);
        assert!(f
            .airframes
            .iter()
            .all(|a| a.state.is_finite() && a.state.v_ned.norm() > 0.0));
        assert_eq!(f.airframes[0].state.v_ned, f.airframes[1].state.v_ned);
    }
}
