//! The topics of a flight log: their formats, rates and how a [`FlightRecord`] fills them.
//!
//! PX4's topic and field names where PX4 has the topic (so Flight Review and PlotJuggler layouts
//! work), and topics of our own, documented here, for the controller's internals. Every format
//! starts with `uint64_t timestamp` (plant time, µs) and none nests another.
//!
//! | topic | rate | fields (beyond `timestamp`) |
//! |---|---|---|
//! | `vehicle_attitude` | inner | `timestamp_sample`, `q[4]` (w, x, y, z; body FRD → NED, from Θ = [φ, θ, ψ] ZYX) |
//! | `vehicle_angular_velocity` | inner | `timestamp_sample`, `xyz[3]` (body rates p, q, r, rad/s) |
//! | `vehicle_attitude_setpoint` | inner | `q_d[4]` (Θ_d, the outer loop's desired attitude) |
//! | `actuator_servos` | inner | `timestamp_sample`, `control[8]`: [col, lon, lat, ped] sent, each over its limit (−1..1); 4-7 NaN |
//! | `attitude_control` | inner | `euler_rad[3]` Θ, `euler_d_rad[3]` Θ_d, `e_theta_rad[3]` e_Θ = Θ_1c − Θ (eq. 27), `s_theta[3]` s_Θ (eq. 28) |
//! | `helicopter_controls` | inner | `demand_rad[4]` before saturation, `command_rad[4]` sent, `applied_rad[4]` applied by the plant; [col, lon, lat, ped] |
//! | `loop_timing` | inner | `t_mono_ns`, `step_index`, `state_seq`, `cmd_seq`, `wake_lateness_ns`, `compute_ns`, `state_age_ns`, `state_flags`, `cmd_flags` |
//! | `vehicle_local_position` | outer | `timestamp_sample`, `xy_valid`, `z_valid`, `v_xy_valid`, `v_z_valid`, `x`, `y`, `z` (m, NED), `vx`, `vy`, `vz` (m/s), `heading` (ψ, rad) |
//! | `vehicle_local_position_setpoint` | outer | `x`, `y`, `z`, `vx`, `vy`, `vz`, `acceleration[3]`, `yaw`: the reference P_d, Ṗ_d, P̈_d, ψ_d |
//! | `tracking_error` | outer | `e_p_m[3]` ē_P = P_d − P (eq. 19), `e_p_norm_m` ‖ē_P‖, `e_v_m_s[3]` e_V = V_d − V (eq. 31), `v_d_m_s[3]` V_d (eq. 22) |
//! | `disturbance_estimate` | outer | `d_hat_m_s2[3]` Δ̂_V (extended law; NaN or 0 otherwise) |
//!
//! Rates: the attitude loop's topics at every inner step (1 kHz by default: its chattering and
//! saturation show only at that rate), the position loop's at the outer rate (250 Hz, the rate
//! at which the position loop acts; 4× fewer samples of the slow variables). A sample of an outer
//! topic is the first record of each outer period of plant time.
//!
//! Values are `float` (PX4's type) except times and counters. `tracking_error` carries the error
//! itself, computed in f64 before the cast: a float position near 240 m has a 15 µm step, too coarse
//! to subtract two of them for errors of 1e-4 m, while the error as a float keeps 7 digits.

use super::encode::Payload;
use crate::record::FlightRecord;

/// Which loop's rate a topic is logged at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rate {
    /// Every record (every inner step).
    Inner,
    /// The first record of every outer period.
    Outer,
}

/// The topics, in subscription (`msg_id`) order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Topic {
    VehicleAttitude,
    VehicleAngularVelocity,
    VehicleAttitudeSetpoint,
    ActuatorServos,
    AttitudeControl,
    HelicopterControls,
    LoopTiming,
    VehicleLocalPosition,
    VehicleLocalPositionSetpoint,
    TrackingError,
    DisturbanceEstimate,
}

impl Topic {
    pub const ALL: [Topic; 11] = [
        Topic::VehicleAttitude,
        Topic::VehicleAngularVelocity,
        Topic::VehicleAttitudeSetpoint,
        Topic::ActuatorServos,
        Topic::AttitudeControl,
        Topic::HelicopterControls,
        Topic::LoopTiming,
        Topic::VehicleLocalPosition,
        Topic::VehicleLocalPositionSetpoint,
        Topic::TrackingError,
        Topic::DisturbanceEstimate,
    ];

    /// The format (and topic) name.
    pub fn name(self) -> &'static str {
        match self {
            Self::VehicleAttitude => "vehicle_attitude",
            Self::VehicleAngularVelocity => "vehicle_angular_velocity",
            Self::VehicleAttitudeSetpoint => "vehicle_attitude_setpoint",
            Self::ActuatorServos => "actuator_servos",
            Self::AttitudeControl => "attitude_control",
            Self::HelicopterControls => "helicopter_controls",
            Self::LoopTiming => "loop_timing",
            Self::VehicleLocalPosition => "vehicle_local_position",
            Self::VehicleLocalPositionSetpoint => "vehicle_local_position_setpoint",
            Self::TrackingError => "tracking_error",
            Self::DisturbanceEstimate => "disturbance_estimate",
        }
    }

    pub fn rate(self) -> Rate {
        match self {
            Self::VehicleLocalPosition
            | Self::VehicleLocalPositionSetpoint
            | Self::TrackingError
            | Self::DisturbanceEstimate => Rate::Outer,
            _ => Rate::Inner,
        }
    }

    /// The fields after `uint64_t timestamp`, as `(type, name)`; `type` may be an array `float[4]`.
    pub fn fields(self) -> &'static [(&'static str, &'static str)] {
        match self {
            Self::VehicleAttitude => &[("uint64_t", "timestamp_sample"), ("float[4]", "q")],
            Self::VehicleAngularVelocity => &[("uint64_t", "timestamp_sample"), ("float[3]", "xyz")],
            Self::VehicleAttitudeSetpoint => &[("float[4]", "q_d")],
            Self::ActuatorServos => &[("uint64_t", "timestamp_sample"), ("float[8]", "control")],
            Self::AttitudeControl => &[
                ("float[3]", "euler_rad"),
                ("float[3]", "euler_d_rad"),
                ("float[3]", "e_theta_rad"),
                ("float[3]", "s_theta"),
            ],
            Self::HelicopterControls => &[
                ("float[4]", "demand_rad"),
                ("float[4]", "command_rad"),
                ("float[4]", "applied_rad"),
            ],
            Self::LoopTiming => &[
                ("uint64_t", "t_mono_ns"),
                ("uint64_t", "step_index"),
                ("uint64_t", "state_seq"),
                ("uint64_t", "cmd_seq"),
                ("uint64_t", "wake_lateness_ns"),
                ("uint64_t", "compute_ns"),
                ("uint64_t", "state_age_ns"),
                ("uint32_t", "state_flags"),
                ("uint32_t", "cmd_flags"),
            ],
            Self::VehicleLocalPosition => &[
                ("uint64_t", "timestamp_sample"),
                ("bool", "xy_valid"),
                ("bool", "z_valid"),
                ("bool", "v_xy_valid"),
                ("bool", "v_z_valid"),
                ("float", "x"),
                ("float", "y"),
                ("float", "z"),
                ("float", "vx"),
                ("float", "vy"),
                ("float", "vz"),
                ("float", "heading"),
            ],
            Self::VehicleLocalPositionSetpoint => &[
                ("float", "x"),
                ("float", "y"),
                ("float", "z"),
                ("float", "vx"),
                ("float", "vy"),
                ("float", "vz"),
                ("float[3]", "acceleration"),
                ("float", "yaw"),
            ],
            Self::TrackingError => &[
                ("float[3]", "e_p_m"),
                ("float", "e_p_norm_m"),
                ("float[3]", "e_v_m_s"),
                ("float[3]", "v_d_m_s"),
            ],
            Self::DisturbanceEstimate => &[("float[3]", "d_hat_m_s2")],
        }
    }

    /// The 'F' message text: `name:uint64_t timestamp;type field;...`.
    pub fn format(self) -> String {
        let mut s = format!("{}:uint64_t timestamp;", self.name());
        for (ty, name) in self.fields() {
            s.push_str(ty);
            s.push(' ');
            s.push_str(name);
            s.push(';');
        }
        s
    }

    /// Bytes of one sample (timestamp included).
    pub fn payload_len(self) -> usize {
        8 + self.fields().iter().map(|(ty, _)| type_len(ty)).sum::<usize>()
    }

    /// Appends this topic's payload for record `r` at `t_us`; `limits_rad` normalise the servo
    /// outputs.
    pub fn encode(self, r: &FlightRecord, t_us: u64, limits_rad: &[f64; 4], buf: &mut Vec<u8>) {
        let mut p = Payload(buf);
        p.u64(t_us);
        match self {
            Self::VehicleAttitude => {
                p.u64(t_us).f32s(&quaternion(&r.theta_rad));
            }
            Self::VehicleAngularVelocity => {
                p.u64(t_us).f32s(&r.omega_rad_s);
            }
            Self::VehicleAttitudeSetpoint => {
                p.f32s(&quaternion(&r.theta_d_rad));
            }
            Self::ActuatorServos => {
                p.u64(t_us);
                for k in 0..4 {
                    p.f32(r.u_cmd_rad[k] / limits_rad[k]);
                }
                p.f32s(&[f64::NAN; 4]);
            }
            Self::AttitudeControl => {
                p.f32s(&r.theta_rad)
                    .f32s(&r.theta_d_rad)
                    .f32s(&r.e_theta_rad)
                    .f32s(&r.s_theta);
            }
            Self::HelicopterControls => {
                p.f32s(&r.u_demand_rad).f32s(&r.u_cmd_rad).f32s(&r.u_applied_rad);
            }
            Self::LoopTiming => {
                p.u64(r.t_mono_ns)
                    .u64(r.step_index)
                    .u64(r.state_seq)
                    .u64(r.cmd_seq)
                    .u64(r.wake_lateness_ns)
                    .u64(r.compute_ns)
                    .u64(r.state_age_ns)
                    .u32(r.state_flags)
                    .u32(r.cmd_flags);
            }
            Self::VehicleLocalPosition => {
                let (pos, vel) = (&r.p_ned_m, &r.v_ned_m_s);
                p.u64(t_us)
                    .bool(pos[0].is_finite() && pos[1].is_finite())
                    .bool(pos[2].is_finite())
                    .bool(vel[0].is_finite() && vel[1].is_finite())
                    .bool(vel[2].is_finite())
                    .f32s(pos)
                    .f32s(vel)
                    .f32(r.theta_rad[2]);
            }
            Self::VehicleLocalPositionSetpoint => {
                p.f32s(&r.ref_p_ned_m)
                    .f32s(&r.ref_v_ned_m_s)
                    .f32s(&r.ref_a_ned_m_s2)
                    .f32(r.ref_yaw_rad);
            }
            Self::TrackingError => {
                let e: [f64; 3] = std::array::from_fn(|k| r.ref_p_ned_m[k] - r.p_ned_m[k]);
                p.f32s(&e).f32(r.pos_err_m()).f32s(&r.e_v_m_s).f32s(&r.v_d_m_s);
            }
            Self::DisturbanceEstimate => {
                p.f32s(&r.d_hat_m_s2);
            }
        }
    }
}

/// Bytes of a field type such as `float` or `float[4]`.
fn type_len(ty: &str) -> usize {
    let (base, n) = match ty.split_once('[') {
        Some((b, rest)) => (b, rest.trim_end_matches(']').parse::<usize>().expect("array length")),
        None => (ty, 1),
    };
    let size = match base {
        "uint64_t" | "int64_t" | "double" => 8,
        "uint32_t" | "int32_t" | "float" => 4,
        "uint16_t" | "int16_t" => 2,
        "uint8_t" | "int8_t" | "bool" | "char" => 1,
        other => panic!("no such ULog type {other}"),
    };
    size * n
}

/// Unit quaternion `[w, x, y, z]` of the ZYX Euler angles `[φ, θ, ψ]`: `q = q_z(ψ) q_y(θ) q_x(φ)`,
/// the rotation body → NED that `R = Rz(ψ) Ry(θ) Rx(φ)` (eq. 2, E1) is (PX4's convention for
/// `vehicle_attitude.q`). NaN in, NaN out.
pub fn quaternion(theta_rad: &[f64; 3]) -> [f64; 4] {
    let (sf, cf) = (0.5 * theta_rad[0]).sin_cos();
    let (st, ct) = (0.5 * theta_rad[1]).sin_cos();
    let (sp, cp) = (0.5 * theta_rad[2]).sin_cos();
    [
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_payload_matches_its_format_and_starts_with_the_timestamp() {
        let r = FlightRecord::default();
        for t in Topic::ALL {
            let mut b = Vec::new();
            t.encode(&r, 42, &[0.15, 0.15, 0.15, 0.3], &mut b);
            assert_eq!(b.len(), t.payload_len(), "{}", t.name());
            assert_eq!(&b[..8], &42u64.to_le_bytes(), "{}", t.name());
            assert!(t.format().starts_with(&format!("{}:uint64_t timestamp;", t.name())));
        }
    }

    /// The quaternion rotates as R = Rz Ry Rx does: checked on a vector against the matrix product of
    /// the three elementary rotations.
    #[test]
    fn the_quaternion_is_the_zyx_rotation() {
        let th = [0.3, -0.4, 2.5];
        let q = quaternion(&th);
        let n: f64 = q.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-15);
        let rot_q = |v: [f64; 3]| {
            let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
            let m = [
                [
                    1.0 - 2.0 * (y * y + z * z),
                    2.0 * (x * y - w * z),
                    2.0 * (x * z + w * y),
                ],
                [
                    2.0 * (x * y + w * z),
                    1.0 - 2.0 * (x * x + z * z),
                    2.0 * (y * z - w * x),
                ],
                [
                    2.0 * (x * z - w * y),
                    2.0 * (y * z + w * x),
                    1.0 - 2.0 * (x * x + y * y),
                ],
            ];
            std::array::from_fn::<f64, 3, _>(|i| (0..3).map(|j| m[i][j] * v[j]).sum())
        };
        let rx = |a: f64, v: [f64; 3]| [v[0], a.cos() * v[1] - a.sin() * v[2], a.sin() * v[1] + a.cos() * v[2]];
        let ry = |a: f64, v: [f64; 3]| [a.cos() * v[0] + a.sin() * v[2], v[1], -a.sin() * v[0] + a.cos() * v[2]];
        let rz = |a: f64, v: [f64; 3]| [a.cos() * v[0] - a.sin() * v[1], a.sin() * v[0] + a.cos() * v[1], v[2]];
        for v in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.2, -0.7, 1.1]] {
            let want = rz(th[2], ry(th[1], rx(th[0], v)));
            let got = rot_q(v);
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() < 1e-14, "{got:?} vs {want:?}");
            }
        }
    }
}
