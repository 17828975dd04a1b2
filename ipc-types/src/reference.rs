//! The reference an autopilot tracks.

/// One point of a reference trajectory, NED frame, SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RefPoint {
    /// Desired position `P_d` (m, NED).
    pub p_ned: [f64; 3],
    /// Desired velocity `Ṗ_d` (m/s, NED).
    pub v_ned: [f64; 3],
    /// Desired acceleration `P̈_d` (m/s², NED).
    pub a_ned: [f64; 3],
    /// Desired yaw `ψ_d` (rad).
    pub yaw_rad: f64,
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
