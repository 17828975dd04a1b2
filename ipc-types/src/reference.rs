//! The reference an autopilot tracks.

/// One point of a reference trajectory, NED frame, SI units.
///
/// A reference is dynamically consistent when each field is the time derivative of the one before
/// (`v = ṗ`, `a = v̇`, `j = ȧ`, `s = j̇`, and likewise for yaw): [`crate::Trajectory`] and the
/// autopilot's analytic references are built so (E22). Jerk and snap are what a feed-forward of
/// the desired attitude's rate and acceleration needs (differential flatness); a reference that
/// does not know them leaves them at zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefPoint {
    /// Desired position `P_d` (m, NED).
    pub p_ned: [f64; 3],
    /// Desired velocity `Ṗ_d` (m/s, NED).
    pub v_ned: [f64; 3],
    /// Desired acceleration `P̈_d` (m/s², NED).
    pub a_ned: [f64; 3],
    /// Desired jerk `P⃛_d` (m/s³, NED).
    pub j_ned: [f64; 3],
    /// Desired snap `P⁽⁴⁾_d` (m/s⁴, NED).
    pub s_ned: [f64; 3],
    /// Desired yaw `ψ_d` (rad).
    pub yaw_rad: f64,
    /// `ψ̇_d` (rad/s).
    pub yaw_rate_rad_s: f64,
    /// `ψ̈_d` (rad/s²).
    pub yaw_acc_rad_s2: f64,
}

/// Anything an autopilot can track: a function of time to a [`RefPoint`].
///
/// Implementations must be real-time safe: `sample` may not allocate, lock or do I/O.
pub trait Reference {
    /// The reference at time `t_s` (s, on the reference's own clock). Outside the reference's time
    /// span it holds the nearest end point at rest.
    fn sample(&self, t_s: f64) -> RefPoint;
    /// The time (s) after which the reference holds its final point.
    fn end_time_s(&self) -> f64;
}
