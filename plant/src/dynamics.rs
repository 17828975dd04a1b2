//! The 6-DOF rigid-body equations of one airframe (eq. 1, NED, E2-E3).

use crate::kinematics::{e3, euler_rate, thrust_axis};
use crate::params::{ActuatorLimits, HeliParams};
use nalgebra::Vector3;

/// State of one airframe.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Position `P` (m, NED).
    pub p_ned: Vector3<f64>,
    /// Velocity `V` (m/s, NED).
    pub v_ned: Vector3<f64>,
    /// Euler angles `Θ = [φ, θ, ψ]` (rad, ZYX).
    pub theta_rad: Vector3<f64>,
    /// Body rates `Ω = [p, q, r]` (rad/s).
    pub omega_rad_s: Vector3<f64>,
}

impl State {
    /// At rest at `p_ned`, level, yaw 0.
    pub fn at_rest(p_ned: Vector3<f64>) -> Self {
        Self {
            p_ned,
            ..Self::default()
        }
    }

    /// `self + h k` component-wise (RK4 stages).
    pub fn add_scaled(&self, k: &State, h: f64) -> State {
        State {
            p_ned: self.p_ned + k.p_ned * h,
            v_ned: self.v_ned + k.v_ned * h,
            theta_rad: self.theta_rad + k.theta_rad * h,
            omega_rad_s: self.omega_rad_s + k.omega_rad_s * h,
        }
    }

    /// True if every component is finite.
    pub fn is_finite(&self) -> bool {
        [self.p_ned, self.v_ned, self.theta_rad, self.omega_rad_s]
            .iter()
            .all(|v| v.iter().all(|x| x.is_finite()))
    }
}

/// Actuator command: collective deviation from trim and the attitude controls `U2 = [δlon, δlat, δped]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Main-rotor collective `δcol` (rad, deviation from hover trim; > 0 is more thrust).
    pub col_rad: f64,
    /// Longitudinal cyclic `δlon` (rad).
    pub lon_rad: f64,
    /// Lateral cyclic `δlat` (rad).
    pub lat_rad: f64,
    /// Tail-rotor pedal `δped` (rad).
    pub ped_rad: f64,
}

impl Command {
    /// As `[col, lon, lat, ped]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.col_rad, self.lon_rad, self.lat_rad, self.ped_rad]
    }

    /// From `[col, lon, lat, ped]`.
    pub fn from_array(a: [f64; 4]) -> Self {
        Self {
            col_rad: a[0],
            lon_rad: a[1],
            lat_rad: a[2],
            ped_rad: a[3],
        }
    }

    /// `U2 = [δlon, δlat, δped]`.
    pub fn u2(&self) -> Vector3<f64> {
        Vector3::new(self.lon_rad, self.lat_rad, self.ped_rad)
    }

    /// Clipped to the actuator limits; a NaN channel becomes 0 (trim), so a broken command cannot
    /// poison the plant state.
    pub fn saturated(&self, l: &ActuatorLimits) -> Command {
        let c = |v: f64, lim: f64| if v.is_nan() { 0.0 } else { v.clamp(-lim, lim) };
        Command {
            col_rad: c(self.col_rad, l.col_rad),
            lon_rad: c(self.lon_rad, l.lon_rad),
            lat_rad: c(self.lat_rad, l.lat_rad),
            ped_rad: c(self.ped_rad, l.ped_rad),
        }
    }
}

/// Rotor thrust along `R e3` as an acceleration: `T = -T_trim + Z_w w + Z_col δcol` (eq. 1, E2).
/// `w` is the NED vertical velocity, as in the paper where `V = [u, v, w]` is inertial.
pub fn thrust_m_s2(p: &HeliParams, w_m_s: f64, col_rad: f64) -> f64 {
    -p.trim_thrust_m_s2 + p.z_w_per_s * w_m_s + p.z_col * col_rad
}

/// `ẋ` of eq. 1 for parameters `p`, command `u` and disturbance accelerations `d_v` (m/s², NED) and
/// `d_omega` (rad/s², body).
pub fn derivative(p: &HeliParams, x: &State, u: &Command, d_v: &Vector3<f64>, d_omega: &Vector3<f64>) -> State {
    let th = &x.theta_rad;
    let om = &x.omega_rad_s;
    let t = thrust_m_s2(p, x.v_ned[2], u.col_rad);
    let v_dot = e3() * p.g_m_s2 + thrust_axis(th) * t + d_v;
    let theta_dot = euler_rate(th) * om;
    let j = p.j();
    // -J⁻¹ S(Ω) J Ω = -J⁻¹ (Ω × JΩ)  (E3)
    let gyro = -(om.cross(&j.component_mul(om))).component_div(&j);
    let omega_dot = gyro + p.a().component_mul(om) + e3() * (p.n_col_per_s2 * u.col_rad) + p.b() * u.u2() + d_omega;
    State {
        p_ned: x.v_ned,
        v_ned: v_dot,
        theta_rad: theta_dot,
        omega_rad_s: omega_dot,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Uncertainty;

    /// The nominal airframe hovers at zero command (δcol is a deviation from trim, E2).
    #[test]
    fn hover_trim_is_an_equilibrium() {
        let p = HeliParams::table1();
        let x = State::at_rest(Vector3::new(1.0, 2.0, -30.0));
        let d = derivative(&p, &x, &Command::default(), &Vector3::zeros(), &Vector3::zeros());
        assert_eq!(d.v_ned.norm(), 0.0);
        assert_eq!(d.omega_rad_s.norm(), 0.0);
        // Hover with yaw: still an equilibrium.
        let mut x2 = x;
        x2.theta_rad[2] = 1.2;
        let d2 = derivative(&p, &x2, &Command::default(), &Vector3::zeros(), &Vector3::zeros());
        assert!(d2.v_ned.norm() < 1e-15);
    }

    /// Under a 30 % mass bias the trim collective leaves the 2.26 m/s² sink of E13, and the
    /// collective that restores hover is `g (1 - 1/1.3) / |Z_col/1.3|`.
    #[test]
    fn biased_airframe_sinks_and_more_collective_climbs() {
        let p = HeliParams::table1().biased(&Uncertainty::uniform(0.3));
        let x = State::default();
        let d = derivative(&p, &x, &Command::default(), &Vector3::zeros(), &Vector3::zeros());
        assert!((d.v_ned[2] - 9.81 * (1.0 - 1.0 / 1.3)).abs() < 1e-12);
        let col = 9.81 * (1.0 - 1.0 / 1.3) / (131.4125 / 1.3);
        let u = Command {
            col_rad: col,
            ..Command::default()
        };
        let d = derivative(&p, &x, &u, &Vector3::zeros(), &Vector3::zeros());
        assert!(d.v_ned[2].abs() < 1e-12);
    }

    #[test]
    fn saturation_clips_and_neutralises_nan() {
        let l = ActuatorLimits::default();
        let u = Command {
            col_rad: 1.0,
            lon_rad: -1.0,
            lat_rad: f64::NAN,
            ped_rad: 0.01,
        }
        .saturated(&l);
        assert_eq!(
            u,
            Command {
                col_rad: 0.15,
                lon_rad: -0.15,
                lat_rad: 0.0,
                ped_rad: 0.01
            }
        );
    }

    /// Cyclic moves roll/pitch rates through B: δlon drives q̇, δlat drives ṗ (Table 1).
    #[test]
    fn cyclic_channels_follow_b() {
        let p = HeliParams::table1();
        let x = State::default();
        let u = Command {
            lon_rad: 0.01,
            ..Command::default()
        };
        let d = derivative(&p, &x, &u, &Vector3::zeros(), &Vector3::zeros());
        assert!((d.omega_rad_s[1] - 8.945).abs() < 1e-12 && d.omega_rad_s[0] == 0.0);
    }
}
