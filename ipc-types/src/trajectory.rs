//! One airframe's planned trajectory, as the Gauss pseudospectral planner delivers it.

mod chebyshev;

use crate::{Barycentric, RefPoint, Reference};
use chebyshev::{Bundle, Series};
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
/// **What is flown between the nodes (E22).** The Gauss pseudospectral transcription enforces
/// `Ṗ = V` and `V̇ = a` only at the LG points, so its two state polynomials (eq. 13) disagree between
/// them: the position polynomial's derivative differs from the velocity polynomial by a multiple of
/// the Legendre polynomial `P_K(τ)` (zero at the LG points, largest at the ends: on paper10's flight
/// plan 0.02-0.32 m/s at `t0`, where the plan starts at rest). A trajectory therefore takes one
/// source, the **velocity polynomial** `V(τ)` of degree K (through `V(t0)` and the K LG values), and
/// derives everything else from it exactly:
///
/// * position `P(t) = P(t0) + ∫_{t0}^{t} V`, which meets the end point of eq. 15 (`P_0 + Σ w_k V_k`,
///   Gauss quadrature being exact for degree K) and differs from the position polynomial between
///   the nodes by `∫ (V − Ṗ)` (up to 5 cm on paper10's flight plan, 9 cm on a generated 20-airframe
///   one, mid-flight);
/// * acceleration `V̇`, which equals the control interpolant of eq. 14 evaluated through eq. 4
///   (`g e3 + R e3 T` at the LG points, a polynomial of degree K−1 through them) to the collocation
///   residual, and its derivatives jerk `V̈` and snap `V⃛`, what a differentially flat feed-forward of
///   attitude rate and acceleration needs.
///
/// So `ṗ = v`, `v̇ = a`, `ȧ = j`, `j̇ = s` hold identically in [`Reference::sample`], the start is
/// at rest and the end at the planned goal at rest (to the planner's tolerance), and the speed is
/// the polynomial the planner's dense check bounds. Yaw and the controls `[φ, θ, ψ, T]` come from
/// the control polynomial (eq. 14), the yaw held at its last node value after the last LG point.
/// Before `t0` and after `tf` the trajectory holds its end point at rest.
///
/// The planner's checks ([`Trajectory::sample_full`], [`Trajectory::position_velocity`]) keep the
/// position polynomial, because the transcription's node and refinement constraints act on it;
/// [`Trajectory::max_reference_offset_m`] says how far the flown position is from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "TrajectoryData", into = "TrajectoryData")]
pub struct Trajectory {
    data: TrajectoryData,
    state: Barycentric,
    control: Barycentric,
    /// Position, velocity, acceleration, jerk and snap as Chebyshev series in τ (time units).
    flight: Bundle<3, 5>,
    /// Yaw and its first two time derivatives from the control polynomial.
    yaw: Bundle<1, 3>,
    p_start: [f64; 3],
    /// End point of the flown reference (`P(t0) + ∫V`) and of the position polynomial (eq. 13).
    p_end: [f64; 3],
    p_end_state: [f64; 3],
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
        // dt/dτ
        let h = 0.5 * (tf - t0);
        let p_start = state.eval(-1.0, &data.p_ned_m);
        let v = Series::interpolate(ns - 1, |x| state.eval(x, &data.v_ned_m_s));
        let p = v.clone().scaled(h).integral(p_start);
        let a = v.derivative().scaled(1.0 / h);
        let j = a.derivative().scaled(1.0 / h);
        let s = j.derivative().scaled(1.0 / h);
        let flight = Bundle::new([&p, &v, &a, &j, &s]);
        let p_end = flight.eval(1.0, 1)[0];
        let p_end_state = state.eval(1.0, &data.p_ned_m);
        let psi = Series::interpolate(nc - 1, |x| [control_yaw(&control, &data.controls, x)]);
        let psi_dot = psi.derivative().scaled(1.0 / h);
        let psi_ddot = psi_dot.derivative().scaled(1.0 / h);
        let yaw = Bundle::new([&psi, &psi_dot, &psi_ddot]);
        let yaw_start = control_yaw(&control, &data.controls, -1.0);
        let x_last = *ct.last().expect("validated: at least one control time");
        let yaw_end = control_yaw(&control, &data.controls, x_last);
        Ok(Self {
            data,
            state,
            control,
            flight,
            yaw,
            p_start,
            p_end,
            p_end_state,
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

    /// The node polynomials at `t_s`, for the planner's checks of the continuous-time solution
    /// (its dense-grid check uses this): position and velocity of the state polynomials (eq. 13),
    /// the ones the transcription's node and refinement constraints act on, acceleration and yaw of
    /// the control polynomial (eq. 14), no jerk or snap; and the controls `[φ, θ, ψ, T]`. The
    /// velocity and yaw are [`Reference::sample`]'s and its acceleration equals this one to the
    /// collocation residual, but the flown position is the velocity's integral, which differs from
    /// the position polynomial between the nodes (see [`Trajectory`] and
    /// [`Trajectory::max_reference_offset_m`]). Held at the ends as [`Reference::sample`] does,
    /// with the controls of the nearest end.
    pub fn sample_full(&self, t_s: f64) -> (RefPoint, [f64; 4]) {
        let x = self.tau(t_s);
        let r = if !(x > -1.0) {
            RefPoint {
                p_ned: self.p_start,
                yaw_rad: self.yaw_start,
                ..RefPoint::default()
            }
        } else if x >= 1.0 {
            RefPoint {
                p_ned: self.p_end_state,
                yaw_rad: self.yaw_end,
                ..RefPoint::default()
            }
        } else {
            let (p, v) = self.state_at(x);
            let yaw = if x > self.x_last_control {
                self.yaw_end
            } else {
                control_yaw(&self.control, &self.data.controls, x)
            };
            RefPoint {
                p_ned: p,
                v_ned: v,
                a_ned: self.control.eval(x, &self.data.a_ned_m_s2),
                yaw_rad: yaw,
                ..RefPoint::default()
            }
        };
        let u = self.control.eval(x.clamp(-1.0, 1.0), &self.data.controls);
        (r, u)
    }

    /// Position and velocity of the node polynomials (eq. 13) at `t_s`, as
    /// [`Trajectory::sample_full`] gives them (held at the ends): the planner's local searches
    /// between grid samples need only these.
    pub fn position_velocity(&self, t_s: f64) -> ([f64; 3], [f64; 3]) {
        let x = self.tau(t_s);
        if !(x > -1.0) {
            return (self.p_start, [0.0; 3]);
        }
        if x >= 1.0 {
            return (self.p_end_state, [0.0; 3]);
        }
        self.state_at(x)
    }

    /// The largest distance (m) between the flown position ([`Reference::sample`]) and the
    /// position polynomial (eq. 13) over `samples` evenly spaced times of `[t0, tf]`: how far what
    /// is flown may be from what the transcription constrained (E22).
    pub fn max_reference_offset_m(&self, samples: usize) -> f64 {
        let n = samples.max(2);
        let (t0, tf) = (self.data.t0_s, self.data.tf_s);
        (0..=n)
            .map(|i| {
                let t = t0 + (tf - t0) * i as f64 / n as f64;
                let (a, b) = (self.sample(t).p_ned, self.position_velocity(t).0);
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    }

    /// Position and velocity of the state polynomials at `x ∈ (−1, 1)`.
    fn state_at(&self, x: f64) -> ([f64; 3], [f64; 3]) {
        self.state.eval_pair(x, &self.data.p_ned_m, &self.data.v_ned_m_s)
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
        let [p, v, a, j, s] = self.flight.eval(x, 5);
        // The final attitude is free (eq. 8), so nothing constrains the control polynomial beyond the
        // last LG node: extrapolated to τ = 1 a bang-bang solution's yaw reached 1.1 rad (the bound
        // is 0.44). Hold the last node's yaw instead; the start is pinned by E17.
        let (yaw, yaw_rate, yaw_acc) = if x > self.x_last_control {
            (self.yaw_end, 0.0, 0.0)
        } else {
            let y = self.yaw.eval(x, 3);
            (y[0][0], y[1][0], y[2][0])
        };
        RefPoint {
            p_ned: p,
            v_ned: v,
            a_ned: a,
            j_ned: j,
            s_ned: s,
            yaw_rad: yaw,
            yaw_rate_rad_s: yaw_rate,
            yaw_acc_rad_s2: yaw_acc,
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

    /// A trajectory like a pseudospectral solution: the velocity nodes lie on a known quartic
    /// (V(t0) = 0) and the acceleration nodes on its derivative, but the position nodes are off the
    /// velocity's integral, so the position polynomial's derivative is not the velocity.
    fn gpm_like_trajectory() -> Trajectory {
        let (t0, tf) = (0.0, 8.0);
        let lg = [
            -0.8611363115940526,
            -0.3399810435848563,
            0.3399810435848563,
            0.8611363115940526,
        ];
        let lg_t: Vec<f64> = lg.iter().map(|x| 0.5 * (x + 1.0) * (tf - t0)).collect();
        let mut st = vec![t0];
        st.extend(&lg_t);
        Trajectory::new(TrajectoryData {
            airframe: 0,
            t0_s: t0,
            tf_s: tf,
            p_ned_m: st
                .iter()
                .enumerate()
                .map(|(k, &t)| {
                    let p = gpm_p(t);
                    let d = if k == 0 { 0.0 } else { 1.0 };
                    [
                        p[0] + 0.05 * d * (-1f64).powi(k as i32),
                        p[1],
                        p[2] + 0.02 * d * k as f64,
                    ]
                })
                .collect(),
            v_ned_m_s: st.iter().map(|&t| gpm_v(t)).collect(),
            state_t_s: st,
            controls: lg_t.iter().map(|&t| [0.0, 0.0, 0.02 * t * t, -9.81]).collect(),
            a_ned_m_s2: lg_t.iter().map(|&t| gpm_a(t)).collect(),
            control_t_s: lg_t,
        })
        .unwrap()
    }
    fn gpm_p(t: f64) -> [f64; 3] {
        [
            1.0 + 0.1 * (8.0 * t.powi(3) / 3.0 - t.powi(4) / 4.0),
            2.0 + 0.01 * (t.powi(5) / 5.0 - 15.0 * t.powi(4) / 4.0 + 22.0 * t.powi(3) - 40.0 * t * t),
            -3.0 - 0.1 * t * t,
        ]
    }
    fn gpm_v(t: f64) -> [f64; 3] {
        [
            0.1 * t * t * (8.0 - t),
            0.01 * t * (t - 2.0) * (t - 5.0) * (t - 8.0),
            -0.2 * t,
        ]
    }
    fn gpm_a(t: f64) -> [f64; 3] {
        [
            0.1 * (16.0 * t - 3.0 * t * t),
            0.01 * (4.0 * t.powi(3) - 45.0 * t * t + 132.0 * t - 80.0),
            -0.2,
        ]
    }
    fn gpm_j(t: f64) -> [f64; 3] {
        [0.1 * (16.0 - 6.0 * t), 0.01 * (12.0 * t * t - 90.0 * t + 132.0), 0.0]
    }
    fn gpm_s(t: f64) -> [f64; 3] {
        [-0.6, 0.01 * (24.0 * t - 90.0), 0.0]
    }

    /// The flown reference is the exact integral of the velocity polynomial, with its exact
    /// derivatives; the planner's methods keep the node polynomials (E22).
    #[test]
    fn the_flown_reference_integrates_the_velocity_and_differentiates_it() {
        let tr = gpm_like_trajectory();
        let close = |a: [f64; 3], b: [f64; 3], tol: f64, what: &str, t: f64| {
            for m in 0..3 {
                assert!((a[m] - b[m]).abs() < tol, "{what}[{m}] at {t}: {} vs {}", a[m], b[m]);
            }
        };
        for &t in &[1e-9, 0.3, 1.1, 2.5, 4.0, 5.77, 7.2, 8.0 - 1e-9] {
            let r = tr.sample(t);
            close(r.p_ned, gpm_p(t), 1e-12, "p", t);
            close(r.v_ned, gpm_v(t), 1e-12, "v", t);
            close(r.a_ned, gpm_a(t), 1e-11, "a", t);
            close(r.j_ned, gpm_j(t), 1e-10, "j", t);
            close(r.s_ned, gpm_s(t), 1e-9, "s", t);
            // Yaw 0.02 t² and its derivatives, up to the last control node.
            if t < 7.4 {
                assert!((r.yaw_rad - 0.02 * t * t).abs() < 1e-12);
                assert!((r.yaw_rate_rad_s - 0.04 * t).abs() < 1e-11);
                assert!((r.yaw_acc_rad_s2 - 0.04).abs() < 1e-10);
            }
            // The velocity is the state polynomial's; the position is not the position polynomial.
            let (p_state, v_state) = tr.position_velocity(t);
            close(v_state, r.v_ned, 1e-12, "state v", t);
            let (full, _) = tr.sample_full(t);
            assert_eq!((full.p_ned, full.v_ned), (p_state, v_state));
            close(full.a_ned, r.a_ned, 1e-11, "node a", t);
        }
        // At the nodes the two positions differ by the perturbation of the position nodes.
        let mut worst = 0.0_f64;
        for (k, &t) in tr.data().state_t_s.iter().enumerate().skip(1) {
            let (p, node) = (tr.sample(t).p_ned, tr.data().p_ned_m[k]);
            let d = [p[0] - node[0], p[1] - node[1], p[2] - node[2]];
            let expected = (0.05f64.powi(2) + (0.02 * k as f64).powi(2)).sqrt();
            assert!(((d[0] * d[0] + d[2] * d[2]).sqrt() - expected).abs() < 1e-12 && d[1].abs() < 1e-12);
            worst = worst.max(expected);
        }
        assert!(tr.max_reference_offset_m(400) >= worst);
        // Start at rest at the first state node, end at rest where the velocity's integral ends.
        let start = tr.sample(-1.0);
        assert_eq!((start.p_ned, start.v_ned), ([1.0, 2.0, -3.0], [0.0; 3]));
        let end = tr.sample(9.0);
        close(end.p_ned, gpm_p(8.0), 1e-12, "end", 8.0);
        assert_eq!((end.v_ned, end.j_ned), ([0.0; 3], [0.0; 3]));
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
