//! One airframe's planned trajectory, as the Gauss pseudospectral planner delivers it.

use crate::{Barycentric, RefPoint, Reference};
use serde::{Deserialize, Serialize};

/// The serialisable content of a [`Trajectory`]: node times, states and controls.
///
/// States are given at the state support points (the initial time `τ0 = -1` followed by the K
/// Legendre-Gauss points, eq. 13); controls at the K LG points (eq. 14). Times are seconds on the
/// plan's clock, positions NED.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryData {
    /// Airframe index (0-based) in the formation.
    pub airframe: u32,
    /// Start time `t0` (s).
    pub t0_s: f64,
    /// Final time `t_f` (s).
    pub tf_s: f64,
    /// State support times (s): `t0` and the K LG points, increasing.
    pub state_t_s: Vec<f64>,
    /// Position at the state support times (m, NED).
    pub p_ned_m: Vec<[f64; 3]>,
    /// Velocity at the state support times (m/s, NED).
    pub v_ned_m_s: Vec<[f64; 3]>,
    /// Control support times (s): the K LG points, increasing.
    pub control_t_s: Vec<f64>,
    /// Controls of the particle model (eq. 4) at the control support times: `[φ, θ, ψ] (rad), T (m/s²)`.
    pub controls: Vec<[f64; 4]>,
    /// Acceleration `V̇ = g e3 + R e3 T` (eq. 4) at the control support times (m/s², NED).
    pub a_ned_m_s2: Vec<[f64; 3]>,
}

/// Why a [`TrajectoryData`] is not a usable trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum TrajectoryError {
    /// `t0_s` and `tf_s` must be finite with `tf_s > t0_s`.
    BadTimeSpan { t0_s: f64, tf_s: f64 },
    /// An array does not have the length its support times ask for.
    LengthMismatch {
        field: &'static str,
        expected: usize,
        found: usize,
    },
    /// Support times must be finite, distinct, increasing and inside `[t0, tf]`.
    BadSupportTimes { field: &'static str },
    /// A value is NaN or infinite.
    NotFinite { field: &'static str, index: usize },
}

impl std::fmt::Display for TrajectoryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BadTimeSpan { t0_s, tf_s } => {
                write!(
                    f,
                    "time span t0_s = {t0_s}, tf_s = {tf_s} is not a finite interval with tf_s > t0_s"
                )
            }
            Self::LengthMismatch { field, expected, found } => {
                write!(f, "field `{field}` has {found} entries, expected {expected}")
            }
            Self::BadSupportTimes { field } => {
                write!(
                    f,
                    "field `{field}` must hold finite, increasing times inside [t0_s, tf_s]"
                )
            }
            Self::NotFinite { field, index } => write!(f, "field `{field}`[{index}] is not finite"),
        }
    }
}

impl std::error::Error for TrajectoryError {}

/// A validated trajectory with its interpolants, evaluable at any time.
///
/// Inside `[t0, tf]`, position and velocity come from the degree-K state polynomial (eq. 13), the
/// acceleration and yaw from the degree-(K-1) control polynomial (eq. 14), the yaw held at its last
/// node value after the last LG point. Before `t0` and after `tf`
/// the trajectory holds its end point at rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TrajectoryData", into = "TrajectoryData")]
pub struct Trajectory {
    data: TrajectoryData,
    state: Barycentric,
    control: Barycentric,
    /// State at the two ends (position, velocity), evaluated once.
    p_start: [f64; 3],
    p_end: [f64; 3],
    yaw_start: f64,
    /// Yaw at the last control node, held from there on (see [`Reference::sample`]).
    yaw_end: f64,
    /// τ of the last control node.
    x_last_control: f64,
}

impl Trajectory {
    /// Validates `data` and builds the interpolants.
    pub fn new(data: TrajectoryData) -> Result<Self, TrajectoryError> {
        let (t0, tf) = (data.t0_s, data.tf_s);
        if !(t0.is_finite() && tf.is_finite() && tf > t0) {
            return Err(TrajectoryError::BadTimeSpan { t0_s: t0, tf_s: tf });
        }
        let ns = data.state_t_s.len();
        let nc = data.control_t_s.len();
        check_len("p_ned_m", ns, data.p_ned_m.len())?;
        check_len("v_ned_m_s", ns, data.v_ned_m_s.len())?;
        check_len("controls", nc, data.controls.len())?;
        check_len("a_ned_m_s2", nc, data.a_ned_m_s2.len())?;
        check_times("state_t_s", &data.state_t_s, t0, tf)?;
        check_times("control_t_s", &data.control_t_s, t0, tf)?;
        check_finite("p_ned_m", data.p_ned_m.iter().map(|v| v.as_slice()))?;
        check_finite("v_ned_m_s", data.v_ned_m_s.iter().map(|v| v.as_slice()))?;
        check_finite("controls", data.controls.iter().map(|v| v.as_slice()))?;
        check_finite("a_ned_m_s2", data.a_ned_m_s2.iter().map(|v| v.as_slice()))?;
        let tau = |t: &f64| (2.0 * t - (tf + t0)) / (tf - t0);
        let st: Vec<f64> = data.state_t_s.iter().map(tau).collect();
        let ct: Vec<f64> = data.control_t_s.iter().map(tau).collect();
        let state = Barycentric::new(&st).ok_or(TrajectoryError::BadSupportTimes { field: "state_t_s" })?;
        let control = Barycentric::new(&ct).ok_or(TrajectoryError::BadSupportTimes { field: "control_t_s" })?;
        let p_start = state.eval(-1.0, &data.p_ned_m);
        let p_end = state.eval(1.0, &data.p_ned_m);
        let yaw_start = control_yaw(&control, &data.controls, -1.0);
        let x_last = *ct.last().expect("validated: at least one control time");
        let yaw_end = control_yaw(&control, &data.controls, x_last);
        Ok(Self {
            data,
            state,
            control,
            p_start,
            p_end,
            yaw_start,
            yaw_end,
            x_last_control: x_last,
        })
    }

    /// The node data.
    pub fn data(&self) -> &TrajectoryData {
        &self.data
    }

    /// Airframe index.
    pub fn airframe(&self) -> u32 {
        self.data.airframe
    }

    /// Start time (s).
    pub fn t0_s(&self) -> f64 {
        self.data.t0_s
    }

    /// Final time (s).
    pub fn tf_s(&self) -> f64 {
        self.data.tf_s
    }

    /// Position, velocity, acceleration and controls `[φ, θ, ψ, T]` at `t_s`, for checks of the
    /// continuous-time solution (the planner's dense-grid check uses this). Held at the ends as
    /// [`Reference::sample`] does, with the controls of the nearest end.
    pub fn sample_full(&self, t_s: f64) -> (RefPoint, [f64; 4]) {
        let x = self.tau(t_s);
        let r = self.sample(t_s);
        let u = self.control.eval(x.clamp(-1.0, 1.0), &self.data.controls);
        (r, u)
    }

    /// Position and velocity at `t_s` alone, as [`Reference::sample`] gives them (held at the ends):
    /// the planner's local searches between grid samples need only these.
    pub fn position_velocity(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let x = self.tau(t_s);
        if !(x > -1.0) {
            return (self.p_start, [0.0; 3]);
        }
        if x >= 1.0 {
            return (self.p_end, [0.0; 3]);
        }
        self.state_at(x)
    }

    /// Position and velocity of the state polynomial at `x ∈ (−1, 1)`.
    fn state_at(&self, x: f64) -> ([f64; 3], [f64; 3]) {
        (
            self.state.eval(x, &self.data.p_ned_m),
            self.state.eval(x, &self.data.v_ned_m_s),
        )
    }

    fn tau(&self, t_s: f64) -> f64 {
        let (t0, tf) = (self.data.t0_s, self.data.tf_s);
        (2.0 * t_s - (tf + t0)) / (tf - t0)
    }
}

fn control_yaw(control: &Barycentric, controls: &[[f64; 4]], x: f64) -> f64 {
    control.eval(x, controls)[2]
}

impl Reference for Trajectory {
    fn sample(&self, t_s: f64) -> RefPoint {
        let x = self.tau(t_s);
        if !(x > -1.0) {
            return RefPoint {
                p_ned: self.p_start,
                yaw_rad: self.yaw_start,
                ..RefPoint::default()
            };
        }
        if x >= 1.0 {
            return RefPoint {
                p_ned: self.p_end,
                yaw_rad: self.yaw_end,
                ..RefPoint::default()
            };
        }
        let (p, v) = self.state_at(x);
        let a = self.control.eval(x, &self.data.a_ned_m_s2);
        // The final attitude is free (eq. 8), so nothing constrains the control polynomial beyond the
        // last LG node: extrapolated to τ = 1 a bang-bang solution's yaw reached 1.1 rad (the bound
        // is 0.44). Hold the last node's yaw instead; the start is pinned by E17.
        let yaw = if x > self.x_last_control {
            self.yaw_end
        } else {
            control_yaw(&self.control, &self.data.controls, x)
        };
        RefPoint {
            p_ned: p,
            v_ned: v,
            a_ned: a,
            yaw_rad: yaw,
        }
    }

    fn end_time_s(&self) -> f64 {
        self.data.tf_s
    }
}

impl TryFrom<TrajectoryData> for Trajectory {
    type Error = TrajectoryError;
    fn try_from(d: TrajectoryData) -> Result<Self, Self::Error> {
        Self::new(d)
    }
}

impl From<Trajectory> for TrajectoryData {
    fn from(t: Trajectory) -> Self {
        t.data
    }
}

fn check_len(field: &'static str, expected: usize, found: usize) -> Result<(), TrajectoryError> {
    if expected == found {
        Ok(())
    } else {
        Err(TrajectoryError::LengthMismatch { field, expected, found })
    }
}

fn check_times(field: &'static str, t: &[f64], t0: f64, tf: f64) -> Result<(), TrajectoryError> {
    let ok =
        !t.is_empty() && t.iter().all(|v| v.is_finite() && *v >= t0 && *v <= tf) && t.windows(2).all(|w| w[1] > w[0]);
    if ok {
        Ok(())
    } else {
        Err(TrajectoryError::BadSupportTimes { field })
    }
}

fn check_finite<'a>(field: &'static str, rows: impl Iterator<Item = &'a [f64]>) -> Result<(), TrajectoryError> {
    for (index, r) in rows.enumerate() {
        if r.iter().any(|v| !v.is_finite()) {
            return Err(TrajectoryError::NotFinite { field, index });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A trajectory whose support values come from a cubic in t is reproduced exactly between nodes.
    fn cubic_trajectory() -> Trajectory {
        let (t0, tf) = (0.0, 10.0);
        let k = 6;
        // Any distinct interior points work for this test; the planner uses LG points.
        let lg: Vec<f64> = (1..=k).map(|i| t0 + (tf - t0) * (i as f64 - 0.5) / k as f64).collect();
        let mut st = vec![t0];
        st.extend(&lg);
        let p = |t: f64| [t * t * (3.0 - t / 5.0), 2.0 * t, -0.1 * t * t];
        let v = |t: f64| [6.0 * t - 0.6 * t * t, 2.0, -0.2 * t];
        let a = |t: f64| [6.0 - 1.2 * t, 0.0, -0.2];
        Trajectory::new(TrajectoryData {
            airframe: 3,
            t0_s: t0,
            tf_s: tf,
            p_ned_m: st.iter().map(|&t| p(t)).collect(),
            v_ned_m_s: st.iter().map(|&t| v(t)).collect(),
            state_t_s: st,
            controls: lg.iter().map(|&t| [0.0, 0.0, 0.01 * t, -9.81]).collect(),
            a_ned_m_s2: lg.iter().map(|&t| a(t)).collect(),
            control_t_s: lg,
        })
        .unwrap()
    }

    #[test]
    fn interpolates_between_nodes_and_holds_outside() {
        let tr = cubic_trajectory();
        for &t in &[0.3, 2.2, 5.0, 9.7] {
            let r = tr.sample(t);
            let ex = t * t * (3.0 - t / 5.0);
            assert!((r.p_ned[0] - ex).abs() < 1e-9, "x at {t}");
            assert!((r.v_ned[0] - (6.0 * t - 0.6 * t * t)).abs() < 1e-9);
            assert!((r.a_ned[0] - (6.0 - 1.2 * t)).abs() < 1e-9);
            // Yaw follows its polynomial up to the last control node (t = 9.1667 s), then holds.
            let t_yaw = t.min(10.0 * 5.5 / 6.0);
            assert!((r.yaw_rad - 0.01 * t_yaw).abs() < 1e-12, "yaw at {t}");
        }
        let end = tr.sample(12.0);
        assert!((end.p_ned[0] - 100.0 * (3.0 - 2.0)).abs() < 1e-9);
        assert_eq!(end.v_ned, [0.0; 3]);
        let start = tr.sample(-1.0);
        assert_eq!(start.p_ned, [0.0; 3]);
    }

    #[test]
    fn json_round_trip_and_validation() {
        let tr = cubic_trajectory();
        let s = serde_json::to_string(&tr).unwrap();
        let back: Trajectory = serde_json::from_str(&s).unwrap();
        assert_eq!(back.sample(4.2), tr.sample(4.2));

        let mut d = tr.data().clone();
        d.v_ned_m_s.pop();
        assert_eq!(
            Trajectory::new(d).unwrap_err(),
            TrajectoryError::LengthMismatch {
                field: "v_ned_m_s",
                expected: 7,
                found: 6
            }
        );
        let mut d = tr.data().clone();
        d.p_ned_m[2][1] = f64::NAN;
        assert_eq!(
            Trajectory::new(d).unwrap_err(),
            TrajectoryError::NotFinite {
                field: "p_ned_m",
                index: 2
            }
        );
        let mut d = tr.data().clone();
        d.tf_s = -1.0;
        assert!(matches!(Trajectory::new(d), Err(TrajectoryError::BadTimeSpan { .. })));
        let mut d = tr.data().clone();
        d.control_t_s.swap(0, 1);
        assert_eq!(
            Trajectory::new(d).unwrap_err(),
            TrajectoryError::BadSupportTimes { field: "control_t_s" }
        );
    }
}
