//! The messages of PX4's simulator interface as typed values: building them for the wire, and turning
//! received ones into [`Inbound`] after checking every field this interface uses (a message with a
//! non-finite or out-of-range field, or an undefined bit in a bitmask field, is counted and dropped,
//! so no state or command is ever taken from it).
//!
//! rust-mavlink 0.21 keeps undefined bitmask bits (`from_bits_retain`) instead of failing the decode,
//! so the checks for `HIL_SENSOR.fields_updated` and `HIL_ACTUATOR_CONTROLS.flags` are here. Undefined
//! enum values do fail its decode (`InvalidEnum`, counted as a parse error by the stream).

use super::counters::LinkCounters;
use super::quantise::{HsqFields, OdometryFields};
use super::sensors::SensorReading;
use mavlink::dialects::common::{
    HilActuatorControlsFlags, HilSensorUpdatedFlags, MavAutopilot, MavCmd, MavEstimatorType, MavFrame, MavMessage,
    MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA,
    HIL_ACTUATOR_CONTROLS_DATA, HIL_GPS_DATA, HIL_SENSOR_DATA, HIL_STATE_QUATERNION_DATA, ODOMETRY_DATA,
};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Message ids used.
pub const ID_HIL_STATE_QUATERNION: u32 = 115;
pub const ID_ODOMETRY: u32 = 331;

/// `fields_updated` of a full HIL_SENSOR as PX4 reads it: accelerometer (bits 0-2), gyro (3-5),
/// magnetometer (6-8), barometer (absolute pressure, pressure altitude, temperature: 9, 11, 12).
pub const FIELDS_FULL: u32 = 0b111 | 0b111 << 3 | 0b111 << 6 | 1 << 9 | 1 << 11 | 1 << 12;

/// Largest accepted |specific force| (m/s²) and |body rate| (rad/s): beyond any airframe's envelope.
pub const MAX_ACCEL_M_S2: f32 = 2000.0;
pub const MAX_RATE_RAD_S: f32 = 100.0;
/// Largest accepted distance of an ODOMETRY position from the origin (m).
pub const MAX_LOCAL_M: f32 = 1.0e6;
/// Accepted deviation of a received quaternion's norm from 1.
pub const QUATERNION_NORM_TOL: f32 = 1e-3;

/// A received message this interface uses, its fields checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inbound {
    Heartbeat,
    /// HIL_SENSOR: the step marker (`id` 0) and the readings.
    HilSensor {
        time_usec: u64,
        id: u8,
        accel_frd_m_s2: [f32; 3],
        gyro_rad_s: [f32; 3],
    },
    HilStateQuaternion {
        time_usec: u64,
        fields: HsqFields,
    },
    /// ODOMETRY, velocity already in NED (a `MAV_FRAME_BODY_FRD` velocity is rotated by `q`).
    Odometry {
        time_usec: u64,
        fields: OdometryFields,
    },
    HilGps {
        time_usec: u64,
        lat_e7: i32,
        lon_e7: i32,
        alt_mm: i32,
    },
    HilActuatorControls {
        time_usec: u64,
        controls: [f32; 16],
        mode: u8,
        flags: u64,
    },
    /// COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL (−1: stop, 0: default rate).
    SetMessageInterval {
        message_id: u32,
        interval_us: f32,
    },
    CommandAck,
}

fn finite(v: &[f32]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn within(v: &[f32], max: f32) -> bool {
    v.iter().all(|x| x.abs() <= max)
}

fn unit_quaternion(q: &[f32; 4]) -> bool {
    finite(q) && ((q.iter().map(|v| v * v).sum::<f32>()).sqrt() - 1.0).abs() <= QUATERNION_NORM_TOL
}

/// Checks and converts a decoded message; `None` for kinds not used (counted `ignored`) and for
/// refused ones (counted by reason).
pub fn classify(m: &MavMessage, c: &mut LinkCounters) -> Option<Inbound> {
    let invalid = |c: &mut LinkCounters| {
        c.invalid_fields += 1;
        None
    };
    match m {
        MavMessage::HEARTBEAT(_) => Some(Inbound::Heartbeat),
        MavMessage::HIL_SENSOR(s) => {
            if s.fields_updated.bits() & !HilSensorUpdatedFlags::all().bits() != 0 {
                c.undefined_flag_bits += 1;
                return None;
            }
            let accel = [s.xacc, s.yacc, s.zacc];
            let gyro = [s.xgyro, s.ygyro, s.zgyro];
            let rest = [s.xmag, s.ymag, s.zmag, s.abs_pressure, s.pressure_alt, s.temperature];
            let ok = finite(&accel)
                && finite(&gyro)
                && finite(&rest)
                && within(&accel, MAX_ACCEL_M_S2)
                && within(&gyro, MAX_RATE_RAD_S);
            if !ok {
                return invalid(c);
            }
            Some(Inbound::HilSensor {
                time_usec: s.time_usec,
                id: s.id,
                accel_frd_m_s2: accel,
                gyro_rad_s: gyro,
            })
        }
        MavMessage::HIL_STATE_QUATERNION(s) => {
            let rates = [s.rollspeed, s.pitchspeed, s.yawspeed];
            let ok = unit_quaternion(&s.attitude_quaternion)
                && finite(&rates)
                && within(&rates, MAX_RATE_RAD_S)
                && s.lat.unsigned_abs() <= 900_000_000
                && s.lon.unsigned_abs() <= 1_800_000_000;
            if !ok {
                return invalid(c);
            }
            Some(Inbound::HilStateQuaternion {
                time_usec: s.time_usec,
                fields: HsqFields {
                    lat_e7: s.lat,
                    lon_e7: s.lon,
                    alt_mm: s.alt,
                    v_cm_s: [s.vx, s.vy, s.vz],
                    q_wxyz: s.attitude_quaternion,
                    rates_rad_s: rates,
                },
            })
        }
        MavMessage::ODOMETRY(o) => {
            let p = [o.x, o.y, o.z];
            let v = [o.vx, o.vy, o.vz];
            let rates = [o.rollspeed, o.pitchspeed, o.yawspeed];
            let frames_ok = o.frame_id == MavFrame::MAV_FRAME_LOCAL_NED
                && matches!(
                    o.child_frame_id,
                    MavFrame::MAV_FRAME_LOCAL_NED | MavFrame::MAV_FRAME_BODY_FRD
                );
            let ok = frames_ok
                && unit_quaternion(&o.q)
                && finite(&p)
                && finite(&v)
                && finite(&rates)
                && within(&p, MAX_LOCAL_M)
                && within(&rates, MAX_RATE_RAD_S);
            if !ok {
                return invalid(c);
            }
            let v_ned = if o.child_frame_id == MavFrame::MAV_FRAME_BODY_FRD {
                let q = UnitQuaternion::from_quaternion(Quaternion::new(
                    f64::from(o.q[0]),
                    f64::from(o.q[1]),
                    f64::from(o.q[2]),
                    f64::from(o.q[3]),
                ));
                let w = q * Vector3::from(v.map(f64::from));
                [w.x as f32, w.y as f32, w.z as f32]
            } else {
                v
            };
            Some(Inbound::Odometry {
                time_usec: o.time_usec,
                fields: OdometryFields {
                    p_ned_m: p,
                    q_wxyz: o.q,
                    v_ned_m_s: v_ned,
                    rates_rad_s: rates,
                },
            })
        }
        MavMessage::HIL_GPS(g) => {
            if g.lat.unsigned_abs() > 900_000_000 || g.lon.unsigned_abs() > 1_800_000_000 {
                return invalid(c);
            }
            Some(Inbound::HilGps {
                time_usec: g.time_usec,
                lat_e7: g.lat,
                lon_e7: g.lon,
                alt_mm: g.alt,
            })
        }
        MavMessage::HIL_ACTUATOR_CONTROLS(a) => {
            if a.flags.bits() & !HilActuatorControlsFlags::all().bits() != 0 {
                c.undefined_flag_bits += 1;
                return None;
            }
            if !finite(&a.controls) {
                return invalid(c);
            }
            Some(Inbound::HilActuatorControls {
                time_usec: a.time_usec,
                controls: a.controls,
                mode: a.mode.bits(),
                flags: a.flags.bits(),
            })
        }
        MavMessage::COMMAND_LONG(cmd) if cmd.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
            let (id, iv) = (cmd.param1, cmd.param2);
            if !(iv.is_finite() && (0.0..=16_777_215.0).contains(&id) && id.fract() == 0.0) {
                return invalid(c);
            }
            Some(Inbound::SetMessageInterval {
                message_id: id as u32,
                interval_us: iv,
            })
        }
        MavMessage::COMMAND_ACK(_) => Some(Inbound::CommandAck),
        _ => {
            c.ignored += 1;
            None
        }
    }
}

/// HEARTBEAT of a flight controller (`MAV_TYPE_HELICOPTER`, armed) or of the simulator (generic).
pub fn heartbeat(flight_controller: bool) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: if flight_controller {
            MavType::MAV_TYPE_HELICOPTER
        } else {
            MavType::MAV_TYPE_GENERIC
        },
        autopilot: if flight_controller {
            MavAutopilot::MAV_AUTOPILOT_GENERIC
        } else {
            MavAutopilot::MAV_AUTOPILOT_INVALID
        },
        base_mode: if flight_controller {
            MavModeFlag::from_bits_retain(super::actuators::MODE_ARMED)
        } else {
            MavModeFlag::empty()
        },
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

/// HIL_SENSOR with every field PX4 reads ([`FIELDS_FULL`]), `id` 0: the lock-step step marker.
pub fn hil_sensor(time_usec: u64, r: &SensorReading) -> MavMessage {
    MavMessage::HIL_SENSOR(HIL_SENSOR_DATA {
        time_usec,
        xacc: r.accel_frd_m_s2.x as f32,
        yacc: r.accel_frd_m_s2.y as f32,
        zacc: r.accel_frd_m_s2.z as f32,
        xgyro: r.gyro_rad_s.x as f32,
        ygyro: r.gyro_rad_s.y as f32,
        zgyro: r.gyro_rad_s.z as f32,
        xmag: r.mag_frd_gauss.x as f32,
        ymag: r.mag_frd_gauss.y as f32,
        zmag: r.mag_frd_gauss.z as f32,
        abs_pressure: r.abs_pressure_hpa as f32,
        diff_pressure: 0.0,
        pressure_alt: r.pressure_alt_m as f32,
        temperature: r.temperature_c as f32,
        fields_updated: HilSensorUpdatedFlags::from_bits_retain(FIELDS_FULL),
        id: 0,
    })
}

/// HIL_STATE_QUATERNION from its state fields (airspeeds and accelerations 0).
pub fn hil_state_quaternion(time_usec: u64, f: &HsqFields) -> MavMessage {
    MavMessage::HIL_STATE_QUATERNION(HIL_STATE_QUATERNION_DATA {
        time_usec,
        attitude_quaternion: f.q_wxyz,
        rollspeed: f.rates_rad_s[0],
        pitchspeed: f.rates_rad_s[1],
        yawspeed: f.rates_rad_s[2],
        lat: f.lat_e7,
        lon: f.lon_e7,
        alt: f.alt_mm,
        vx: f.v_cm_s[0],
        vy: f.v_cm_s[1],
        vz: f.v_cm_s[2],
        ind_airspeed: 0,
        true_airspeed: 0,
        xacc: 0,
        yacc: 0,
        zacc: 0,
    })
}

/// ODOMETRY in `MAV_FRAME_LOCAL_NED` (pose and velocity), ground truth (`MAV_ESTIMATOR_TYPE_MOCAP`),
/// covariances unknown (first element NaN, as the message definition asks).
pub fn odometry(time_usec: u64, f: &OdometryFields) -> MavMessage {
    let mut cov = [0.0f32; 21];
    cov[0] = f32::NAN;
    MavMessage::ODOMETRY(ODOMETRY_DATA {
        time_usec,
        x: f.p_ned_m[0],
        y: f.p_ned_m[1],
        z: f.p_ned_m[2],
        q: f.q_wxyz,
        vx: f.v_ned_m_s[0],
        vy: f.v_ned_m_s[1],
        vz: f.v_ned_m_s[2],
        rollspeed: f.rates_rad_s[0],
        pitchspeed: f.rates_rad_s[1],
        yawspeed: f.rates_rad_s[2],
        pose_covariance: cov,
        velocity_covariance: cov,
        frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        child_frame_id: MavFrame::MAV_FRAME_LOCAL_NED,
        reset_counter: 0,
        estimator_type: MavEstimatorType::MAV_ESTIMATOR_TYPE_MOCAP,
        quality: 100,
    })
}

/// HIL_GPS with a 3D fix: position (degE7, mm), NED velocity (cm/s), ground speed and course.
pub fn hil_gps(time_usec: u64, f: &HsqFields) -> MavMessage {
    let [vn, ve, vd] = f.v_cm_s.map(f64::from);
    let ground = vn.hypot(ve);
    let cog = if ground < 1.0 {
        u16::MAX
    } else {
        (ve.atan2(vn).to_degrees().rem_euclid(360.0) * 100.0)
            .round()
            .min(35_999.0) as u16
    };
    MavMessage::HIL_GPS(HIL_GPS_DATA {
        time_usec,
        lat: f.lat_e7,
        lon: f.lon_e7,
        alt: f.alt_mm,
        eph: 30,
        epv: 40,
        vel: ground.round().min(f64::from(u16::MAX - 1)) as u16,
        vn: f.v_cm_s[0],
        ve: f.v_cm_s[1],
        vd: vd as i16,
        cog,
        fix_type: 3,
        satellites_visible: 12,
        id: 0,
        yaw: 0,
    })
}

/// HIL_ACTUATOR_CONTROLS.
pub fn actuator_controls(time_usec: u64, controls: &[f32; 16], mode: u8, flags: u64) -> MavMessage {
    MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
        time_usec,
        flags: HilActuatorControlsFlags::from_bits_retain(flags),
        controls: *controls,
        mode: MavModeFlag::from_bits_retain(mode),
    })
}

/// COMMAND_LONG MAV_CMD_SET_MESSAGE_INTERVAL for `message_id` every `interval_us` µs.
pub fn set_message_interval(target_system: u8, message_id: u32, interval_us: f32) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: message_id as f32,
        param2: interval_us,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system,
        target_component: 0,
        confirmation: 0,
    })
}

/// COMMAND_ACK of MAV_CMD_SET_MESSAGE_INTERVAL.
pub fn ack_message_interval(accepted: bool, target_system: u8, target_component: u8) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        result: if accepted {
            MavResult::MAV_RESULT_ACCEPTED
        } else {
            MavResult::MAV_RESULT_DENIED
        },
        progress: 0,
        result_param2: 0,
        target_system,
        target_component,
    })
}
