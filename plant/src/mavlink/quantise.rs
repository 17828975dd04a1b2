//! What the state messages carry, as pure functions: the field encodings of HIL_STATE_QUATERNION and
//! ODOMETRY, their decodings, and the quantisation a state undergoes on the way
//! ([`hil_state_quaternion`], [`odometry`]). The emulator encodes with these and the bridge decodes
//! with these, so a state that crossed the link equals the quantised state exactly, and the lead can
//! inject the same quantisation into the direct path to predict the difference.
//!
//! HIL_STATE_QUATERNION: latitude and longitude in 1e-7° (1.11 cm of latitude; of longitude 1.11 cm ·
//! cos lat), altitude in mm, velocity in cm/s (`i16`, so ±327.67 m/s), attitude as an `f32` quaternion
//! (w, x, y, z, body to NED), body rates `f32`. Each integer field is rounded to the nearest step, so
//! the position error is at most half a step per axis. ODOMETRY (`MAV_FRAME_LOCAL_NED` pose and
//! velocity): every field `f32`, so the difference is one `f32` rounding of each.

use super::geo::{Geodetic, LocalProjection};
use crate::dynamics::State;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// One latitude step of HIL_STATE_QUATERNION (deg).
pub const LAT_LON_STEP_DEG: f64 = 1e-7;
/// One altitude step (m).
pub const ALT_STEP_M: f64 = 1e-3;
/// One velocity step (m/s).
pub const VEL_STEP_M_S: f64 = 1e-2;

/// The fields of HIL_STATE_QUATERNION that carry the state (the rest are sent as 0).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HsqFields {
    pub lat_e7: i32,
    pub lon_e7: i32,
    pub alt_mm: i32,
    /// North, east, down (cm/s).
    pub v_cm_s: [i16; 3],
    /// w, x, y, z (body to NED).
    pub q_wxyz: [f32; 4],
    /// Body rates p, q, r (rad/s).
    pub rates_rad_s: [f32; 3],
}

/// The fields of ODOMETRY that carry the state (pose and velocity in `MAV_FRAME_LOCAL_NED`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OdometryFields {
    pub p_ned_m: [f32; 3],
    pub q_wxyz: [f32; 4],
    pub v_ned_m_s: [f32; 3],
    pub rates_rad_s: [f32; 3],
}

/// Body-to-NED attitude of ZYX Euler angles `[φ, θ, ψ]` (`R = Rz(ψ) Ry(θ) Rx(φ)`, E1) as w, x, y, z.
pub fn quaternion_of(theta_rad: &Vector3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_euler_angles(theta_rad.x, theta_rad.y, theta_rad.z);
    [q.w, q.i, q.j, q.k]
}

/// ZYX Euler angles of a quaternion w, x, y, z (normalised here; the caller rejects a zero one).
pub fn euler_of(q_wxyz: [f64; 4]) -> Vector3<f64> {
    let q = UnitQuaternion::from_quaternion(Quaternion::new(q_wxyz[0], q_wxyz[1], q_wxyz[2], q_wxyz[3]));
    let (r, p, y) = q.euler_angles();
    Vector3::new(r, p, y)
}

fn round_i32(v: f64) -> i32 {
    v.round() as i32
}

fn round_i16(v: f64) -> i16 {
    v.round().clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
}

/// A state as HIL_STATE_QUATERNION fields (rounded to the nearest step; out-of-range values saturate).
pub fn encode_hsq(x: &State, proj: &LocalProjection) -> HsqFields {
    let g = proj.to_geodetic(&x.p_ned);
    let q = quaternion_of(&x.theta_rad);
    HsqFields {
        lat_e7: round_i32(g.lat_deg / LAT_LON_STEP_DEG),
        lon_e7: round_i32(g.lon_deg / LAT_LON_STEP_DEG),
        alt_mm: round_i32(g.alt_m / ALT_STEP_M),
        v_cm_s: [0, 1, 2].map(|i| round_i16(x.v_ned[i] / VEL_STEP_M_S)),
        q_wxyz: q.map(|v| v as f32),
        rates_rad_s: [0, 1, 2].map(|i| x.omega_rad_s[i] as f32),
    }
}

/// The state HIL_STATE_QUATERNION fields stand for.
pub fn decode_hsq(f: &HsqFields, proj: &LocalProjection) -> State {
    let p_ned = proj.to_ned(&Geodetic {
        lat_deg: f64::from(f.lat_e7) * LAT_LON_STEP_DEG,
        lon_deg: f64::from(f.lon_e7) * LAT_LON_STEP_DEG,
        alt_m: f64::from(f.alt_mm) * ALT_STEP_M,
    });
    State {
        p_ned,
        v_ned: Vector3::from([0, 1, 2].map(|i| f64::from(f.v_cm_s[i]) * VEL_STEP_M_S)),
        theta_rad: euler_of(f.q_wxyz.map(f64::from)),
        omega_rad_s: Vector3::from(f.rates_rad_s.map(f64::from)),
    }
}

/// A state as ODOMETRY fields.
pub fn encode_odometry(x: &State) -> OdometryFields {
    let v = |a: &Vector3<f64>| [a.x as f32, a.y as f32, a.z as f32];
    OdometryFields {
        p_ned_m: v(&x.p_ned),
        q_wxyz: quaternion_of(&x.theta_rad).map(|v| v as f32),
        v_ned_m_s: v(&x.v_ned),
        rates_rad_s: v(&x.omega_rad_s),
    }
}

/// The state ODOMETRY fields stand for.
pub fn decode_odometry(f: &OdometryFields) -> State {
    let v = |a: &[f32; 3]| Vector3::from(a.map(f64::from));
    State {
        p_ned: v(&f.p_ned_m),
        v_ned: v(&f.v_ned_m_s),
        theta_rad: euler_of(f.q_wxyz.map(f64::from)),
        omega_rad_s: v(&f.rates_rad_s),
    }
}

/// `x` as it arrives through HIL_STATE_QUATERNION: exactly what the bridge decodes from what the
/// emulator sends.
pub fn hil_state_quaternion(x: &State, proj: &LocalProjection) -> State {
    decode_hsq(&encode_hsq(x, proj), proj)
}

/// `x` as it arrives through ODOMETRY.
pub fn odometry(x: &State) -> State {
    decode_odometry(&encode_odometry(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::rotation;
    use crate::mavlink::geo::{Home, EARTH_RADIUS_M};

    fn state() -> State {
        State {
            p_ned: Vector3::new(123.456789, -98.7654321, -20.123456),
            v_ned: Vector3::new(3.1375, -2.7241, 0.5772),
            theta_rad: Vector3::new(0.1, -0.2, 2.5),
            omega_rad_s: Vector3::new(0.3, -0.4, 0.05),
        }
    }

    #[test]
    fn the_quaternion_is_the_zyx_rotation() {
        for th in [
            Vector3::new(0.1, -0.2, 2.5),
            Vector3::new(-0.4, 0.43, -2.9),
            Vector3::zeros(),
        ] {
            let q = quaternion_of(&th);
            let r = UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])).to_rotation_matrix();
            assert!((r.matrix() - rotation(&th)).norm() < 1e-14);
            assert!((euler_of(q) - th).norm() < 1e-13);
        }
    }

    /// The HIL_STATE_QUATERNION quantisation is within half a step per field of the truth.
    #[test]
    fn hil_state_quaternion_error_is_within_half_a_step() {
        let proj = LocalProjection::new(Home::default()).unwrap();
        let x = state();
        let f = encode_hsq(&x, &proj);
        let y = hil_state_quaternion(&x, &proj);
        let step_n = EARTH_RADIUS_M * LAT_LON_STEP_DEG.to_radians();
        let step_e = step_n * Home::default().lat_deg.to_radians().cos();
        let d = y.p_ned - x.p_ned;
        assert!(
            d.x.abs() <= 0.5 * step_n + 1e-6 && d.y.abs() <= 0.5 * step_e + 1e-6,
            "{d}"
        );
        assert!(d.z.abs() <= 0.5 * ALT_STEP_M + 1e-9, "{d}");
        assert!(d.norm() > 0.0, "the quantisation must show");
        for i in 0..3 {
            assert!((y.v_ned[i] - x.v_ned[i]).abs() <= 0.5 * VEL_STEP_M_S + 1e-12);
            assert!((y.omega_rad_s[i] - x.omega_rad_s[i]).abs() <= 1e-7);
        }
        assert!((y.theta_rad - x.theta_rad).norm() < 1e-6);
        assert_eq!(f.v_cm_s, [314, -272, 58]);
        // Quantising twice changes nothing more than rounding the projection again (sub-µm).
        assert!((hil_state_quaternion(&y, &proj).p_ned - y.p_ned).norm() < 1e-6);
    }

    #[test]
    fn odometry_is_f32_round_off_and_velocity_saturates_in_hsq() {
        let x = state();
        let y = odometry(&x);
        for (a, b) in [(y.p_ned, x.p_ned), (y.v_ned, x.v_ned), (y.omega_rad_s, x.omega_rad_s)] {
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() <= b[i].abs() * f64::from(f32::EPSILON));
            }
        }
        assert!((y.theta_rad - x.theta_rad).norm() < 1e-6);
        let proj = LocalProjection::new(Home::default()).unwrap();
        let mut fast = x;
        fast.v_ned.x = 400.0;
        assert_eq!(encode_hsq(&fast, &proj).v_cm_s[0], i16::MAX);
    }
}
