//! The four helicopter controls on HIL_ACTUATOR_CONTROLS, shared by the emulator's MAVLink mode and the
//! bridge so both ends use one mapping.
//!
//! | `controls[i]` | control | normalised by |
//! |---|---|---|
//! | 0 | collective `δcol` (deviation from hover trim, E2; > 0 is more thrust) | `limits.col_rad` |
//! | 1 | longitudinal cyclic `δlon` | `limits.lon_rad` |
//! | 2 | lateral cyclic `δlat` | `limits.lat_rad` |
//! | 3 | pedal `δped` | `limits.ped_rad` |
//! | 4..16 | unused, sent as 0 | |
//!
//! So `controls[i] = u_i / limit_i ∈ [−1, 1]` (MAVLink's servo range; 0 is trim on every channel, and a
//! PX4-style simulator that reads channel 0 as a motor in 0..1 must map it itself). The sender clamps to
//! [−1, 1] and sends a non-finite channel as 0 (trim); the receiver does the same to what it reads
//! (a bad frame cannot command beyond the limits) and multiplies by the limits. The values travel as
//! `f32`: the round trip differs from the command by at most one `f32` rounding (≤ 0.3 · 2⁻²⁴ rad).
//!
//! `mode` is [`MODE_ARMED`] (`MAV_MODE_FLAG_SAFETY_ARMED | MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`, as PX4's
//! `simulator_mavlink` sends when armed); `flags` bit 0 ([`FLAG_LOCKSTEP`]) says the sender runs
//! lock-step and that `time_usec` echoes the HIL_SENSOR it answers.

use crate::dynamics::Command;
use crate::params::ActuatorLimits;

/// `MAV_MODE_FLAG_SAFETY_ARMED` (128) | `MAV_MODE_FLAG_CUSTOM_MODE_ENABLED` (1).
pub const MODE_ARMED: u8 = 128 | 1;
/// `HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP`.
pub const FLAG_LOCKSTEP: u64 = 1;
/// Channels of HIL_ACTUATOR_CONTROLS.
pub const CHANNELS: usize = 16;

fn unit(v: f64) -> f64 {
    if v.is_finite() {
        v.clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// The command as `controls[0..16]` (see the module doc).
pub fn to_controls(u: &Command, limits: &ActuatorLimits) -> [f32; CHANNELS] {
    let mut c = [0.0f32; CHANNELS];
    for (i, (v, l)) in u.as_array().iter().zip(limits.as_array()).enumerate() {
        c[i] = unit(v / l) as f32;
    }
    c
}

/// The command `controls` stands for, within `limits` (a non-finite channel is trim).
pub fn from_controls(c: &[f32; CHANNELS], limits: &ActuatorLimits) -> Command {
    let l = limits.as_array();
    Command::from_array([0, 1, 2, 3].map(|i| unit(f64::from(c[i])) * l[i])).saturated(limits)
}

/// The command as the other end applies it: [`to_controls`] then [`from_controls`] (one `f32` rounding
/// per channel). With [`super::quantise`] this lets the direct path reproduce the MAVLink path.
pub fn through_the_wire(u: &Command, limits: &ActuatorLimits) -> Command {
    from_controls(&to_controls(u, limits), limits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mapping_is_normalised_by_the_limits_and_round_trips_to_f32() {
        let l = ActuatorLimits::default();
        let u = Command {
            col_rad: 0.075,
            lon_rad: -0.15,
            lat_rad: 0.01,
            ped_rad: 0.3,
        };
        let c = to_controls(&u, &l);
        assert_eq!(&c[..4], &[0.5, -1.0, (0.01f64 / 0.15) as f32, 1.0]);
        assert!(c[4..].iter().all(|v| *v == 0.0));
        let back = from_controls(&c, &l);
        for (a, b) in back.as_array().iter().zip(u.as_array()) {
            assert!((a - b).abs() <= 0.3 * f64::from(f32::EPSILON), "{a} vs {b}");
        }
        assert_eq!(MODE_ARMED, 129);
    }

    #[test]
    fn beyond_the_limits_and_non_finite_channels_are_clamped_or_trim() {
        let l = ActuatorLimits::default();
        let u = Command {
            col_rad: 9.0,
            lon_rad: f64::NAN,
            lat_rad: f64::NEG_INFINITY,
            ped_rad: -0.6,
        };
        assert_eq!(&to_controls(&u, &l)[..4], &[1.0, 0.0, 0.0, -1.0]);
        let mut c = [0.0f32; CHANNELS];
        c[..4].copy_from_slice(&[f32::NAN, 7.0, -f32::INFINITY, -2.0]);
        assert_eq!(
            from_controls(&c, &l),
            Command {
                col_rad: 0.0,
                lon_rad: 0.15,
                lat_rad: 0.0,
                ped_rad: -0.3
            }
        );
    }
}
