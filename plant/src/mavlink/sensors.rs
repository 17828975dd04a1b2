//! The sensor readings of HIL_SENSOR, from the model: what an IMU, a magnetometer and a barometer on
//! the airframe would read (noise-free).
//!
//! * Accelerometer: the specific force in body FRD, `Rᵀ (V̇ − g e3)` (m/s²), with `V̇` of eq. 1 at the
//!   current state under the command last applied and the disturbance at that time (E2, E5): at hover
//!   it reads `(0, 0, −g)`.
//! * Gyro: the body rates `Ω` (rad/s).
//! * Magnetometer: a constant Earth field `B_ned` (gauss) rotated into the body, `Rᵀ B_ned`.
//! * Barometer: the ICAO standard atmosphere at the AMSL altitude `h`:
//!   `p = 1013.25 hPa (1 − 0.0065 h / 288.15)^5.25588`, `T = 15 − 0.0065 h` °C, `pressure_alt = h`.

use crate::dynamics::derivative;
use crate::integrator::Airframe;
use crate::kinematics::{e3, rotation};
use crate::Disturbance;
use nalgebra::Vector3;

/// Sea-level pressure of the standard atmosphere (hPa).
pub const ISA_P0_HPA: f64 = 1013.25;
/// Sea-level temperature (K).
pub const ISA_T0_K: f64 = 288.15;
/// Temperature lapse rate (K/m).
pub const ISA_LAPSE_K_M: f64 = 0.0065;
/// `g M / (R L)` of the troposphere.
pub const ISA_EXPONENT: f64 = 5.25588;

/// The Earth field of [`SensorModel::default`] (gauss, NED): about that of PX4 SITL's default home
/// (Zürich: 0.216 G north, 0.011 G east, 0.425 G down).
pub const DEFAULT_MAG_NED_GAUSS: [f64; 3] = [0.216, 0.011, 0.425];

/// Parameters of the sensor model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    /// Earth field (gauss, NED).
    pub mag_ned_gauss: Vector3<f64>,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            mag_ned_gauss: Vector3::from(DEFAULT_MAG_NED_GAUSS),
        }
    }
}

/// One HIL_SENSOR's worth of readings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Specific force (m/s², body FRD).
    pub accel_frd_m_s2: Vector3<f64>,
    /// Body rates (rad/s).
    pub gyro_rad_s: Vector3<f64>,
    /// Magnetic field (gauss, body FRD).
    pub mag_frd_gauss: Vector3<f64>,
    /// Static pressure (hPa).
    pub abs_pressure_hpa: f64,
    /// Pressure altitude (m AMSL).
    pub pressure_alt_m: f64,
    /// Air temperature (°C).
    pub temperature_c: f64,
}

/// Standard-atmosphere pressure (hPa) and temperature (°C) at `alt_m` AMSL.
pub fn isa(alt_m: f64) -> (f64, f64) {
    let ratio = 1.0 - ISA_LAPSE_K_M * alt_m / ISA_T0_K;
    (
        ISA_P0_HPA * ratio.powf(ISA_EXPONENT),
        ISA_T0_K - ISA_LAPSE_K_M * alt_m - 273.15,
    )
}

impl SensorModel {
    /// The readings of airframe `a` at time `t_s` under disturbance `d`, at altitude `alt_m` AMSL.
    pub fn read(&self, a: &Airframe, d: &Disturbance, t_s: f64, alt_m: f64) -> SensorReading {
        let x = &a.state;
        let (dv, dw) = a.disturbance(d, t_s);
        let v_dot = derivative(&a.truth, x, &a.applied, &dv, &dw).v_ned;
        let rt = rotation(&x.theta_rad).transpose();
        let (p, t) = isa(alt_m);
        SensorReading {
            accel_frd_m_s2: rt * (v_dot - e3() * a.truth.g_m_s2),
            gyro_rad_s: x.omega_rad_s,
            mag_frd_gauss: rt * self.mag_ned_gauss,
            abs_pressure_hpa: p,
            pressure_alt_m: alt_m,
            temperature_c: t,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Command, PlantConfig};

    #[test]
    fn hover_reads_minus_g_on_body_z_and_the_field_rotates_with_the_body() {
        let cfg = PlantConfig::default();
        let mut a = Airframe::new(&cfg, Vector3::new(0.0, 0.0, -20.0));
        let m = SensorModel::default();
        let r = m.read(&a, &Disturbance::None, 0.0, 508.0);
        assert!((r.accel_frd_m_s2 - Vector3::new(0.0, 0.0, -9.81)).norm() < 1e-12);
        assert_eq!(r.mag_frd_gauss, m.mag_ned_gauss);
        // Yawed 90° right: north is on the body's left (−y), east ahead.
        a.state.theta_rad.z = std::f64::consts::FRAC_PI_2;
        let r = m.read(&a, &Disturbance::None, 0.0, 508.0);
        assert!((r.mag_frd_gauss - Vector3::new(0.011, -0.216, 0.425)).norm() < 1e-12);
        // More collective: the specific force grows along −z by Z_col δcol.
        a.state.theta_rad.z = 0.0;
        a.applied = Command {
            col_rad: 0.01,
            ..Command::default()
        };
        let r = m.read(&a, &Disturbance::None, 0.0, 508.0);
        assert!((r.accel_frd_m_s2.z - (-9.81 - 1.314125)).abs() < 1e-12);
    }

    /// Table values of the standard atmosphere: 1013.25 hPa at 0 m, 898.75 hPa (89 874.6 Pa) and 8.5 °C at 1000 m.
    #[test]
    fn barometer_follows_the_standard_atmosphere() {
        let (p0, t0) = isa(0.0);
        assert!((p0 - 1013.25).abs() < 1e-9 && (t0 - 15.0).abs() < 1e-12);
        let (p1, t1) = isa(1000.0);
        assert!((p1 - 898.746).abs() < 0.001 && (t1 - 8.5).abs() < 1e-12, "{p1}");
    }
}
