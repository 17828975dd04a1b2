//! The zero-copy samples the processes of the flight stack exchange over iceoryx2.
//!
//! Every type here is `#[repr(C)]`, [`ZeroCopySend`] and carries an explicit `type_name`: iceoryx2 stores
//! the type name, size and alignment with a service, and a binary that declares the "same" struct under
//! another name gets `IncompatibleTypes`. Declaring them once, here, with fixed names keeps every process
//! (and a later MAVLink bridge standing in for the plant) on one wire format.
//!
//! Every sample carries a sequence number and CLOCK_MONOTONIC timestamps in ns (`t_*_ns`, from
//! `clock_gettime(CLOCK_MONOTONIC)`, the same clock in every process of the machine); a command carries the
//! sequence number and sample time of the state it was computed from, so the plant can measure
//! sense-to-actuate and the autopilot can measure the age of the state it used.
//!
//! The plan travels as an iceoryx2 slice of [`PlanRow`]s with a [`PlanHeader`] user header: no node or
//! airframe capacity is baked into the type, and [`plan_to_rows`]/[`plan_from_rows`] convert losslessly
//! to and from [`Plan`] (every `f64` is copied bit for bit).

use crate::{Plan, Trajectory, TrajectoryData, TrajectoryError};
use iceoryx2::prelude::*;

/// `flags` bit of [`AirframeStateSample`]: the command being applied is a held (stale) command.
pub const STATE_FLAG_CMD_HELD: u32 = 1 << 0;
/// `flags` bit of [`AirframeStateSample`]: the plant fell back to zero deviation (trim) because the
/// autopilot's commands stopped for longer than the hold time.
pub const STATE_FLAG_CMD_TRIM: u32 = 1 << 1;
/// `flags` bit of [`AirframeStateSample`]: the plant considers this airframe's autopilot dead.
pub const STATE_FLAG_AUTOPILOT_DEAD: u32 = 1 << 2;
/// `flags` bit of [`AirframeStateSample`]: the run is over; the autopilot stops after this sample.
pub const STATE_FLAG_END: u32 = 1 << 3;

/// `flags` bit of [`ActuatorCommandSample`]: the autopilot's state input was stale and this command
/// holds attitude level (the autopilot's safe state) instead of tracking the plan.
pub const CMD_FLAG_HOLD_LEVEL: u32 = 1 << 0;

/// One airframe's true state, as the plant (or a bridge to a real airframe) publishes it after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("heli::AirframeState")]
pub struct AirframeStateSample {
    /// Sequence number of this airframe's state samples, +1 per sample, from 0.
    pub seq: u64,
    /// Plant step index the state belongs to (state after `step_index` steps). In lock-step mode the
    /// autopilot answers with a command for the same index.
    pub step_index: u64,
    /// CLOCK_MONOTONIC time at which the state was sampled (end of the integration step) (ns).
    pub t_sample_ns: u64,
    /// CLOCK_MONOTONIC time just before the sample was sent (ns).
    pub t_publish_ns: u64,
    /// Plant (simulation) time of the state (s): `step_index · dt`.
    pub sim_time_s: f64,
    /// Airframe index, 0-based.
    pub airframe: u32,
    /// `STATE_FLAG_*` bits.
    pub flags: u32,
    /// Position `P` (m, NED).
    pub p_ned_m: [f64; 3],
    /// Velocity `V` (m/s, NED).
    pub v_ned_m_s: [f64; 3],
    /// Euler angles `Θ = [φ, θ, ψ]` (rad, ZYX).
    pub theta_rad: [f64; 3],
    /// Body rates `Ω = [p, q, r]` (rad/s).
    pub omega_rad_s: [f64; 3],
    /// The command applied during the step that produced this state, after saturation:
    /// `[δcol, δlon, δlat, δped]` (rad).
    pub cmd_applied_rad: [f64; 4],
    /// `seq` of that command (`u64::MAX` when none has arrived yet or the plant fell back to trim).
    pub cmd_seq: u64,
    /// `state_t_sample_ns` of that command: the sample time of the state it was computed from (ns).
    pub cmd_state_t_sample_ns: u64,
    /// CLOCK_MONOTONIC time at which the plant latched (applied) that command (ns).
    pub cmd_applied_t_ns: u64,
}

/// An autopilot's actuator command for its airframe.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("heli::ActuatorCommand")]
pub struct ActuatorCommandSample {
    /// Sequence number of this airframe's commands, +1 per command, from 0.
    pub seq: u64,
    /// Plant step index of the state the command was computed from.
    pub step_index: u64,
    /// CLOCK_MONOTONIC time just before the sample was sent (ns).
    pub t_publish_ns: u64,
    /// `seq` of the state the command was computed from.
    pub state_seq: u64,
    /// `t_sample_ns` of the state the command was computed from (ns).
    pub state_t_sample_ns: u64,
    /// Airframe index, 0-based.
    pub airframe: u32,
    /// `CMD_FLAG_*` bits.
    pub flags: u32,
    /// `[δcol, δlon, δlat, δped]` (rad): collective deviation from hover trim, cyclic and pedal.
    pub u_rad: [f64; 4],
}

/// Who sent a [`StatusSample`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum StatusSource {
    Plant = 0,
    Autopilot = 1,
    Planner = 2,
}

/// What a process is doing, as its heartbeat says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum StatusMode {
    /// Waiting for its inputs (plan, first state).
    Starting = 0,
    /// Running normally.
    Running = 1,
    /// Running on a safe state because an input is stale (autopilot: state; plant: a command).
    Degraded = 2,
    /// Shutting down after a termination request or the end of the run.
    Stopping = 3,
}

impl StatusMode {
    /// `starting`, `running`, `degraded` or `stopping`, as reports and monitors print it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Starting => "starting",
            Self::Running => "running",
            Self::Degraded => "degraded",
            Self::Stopping => "stopping",
        }
    }

    /// Decodes the `mode` field of a [`StatusSample`].
    pub fn from_u32(v: u32) -> Option<Self> {
        match v {
            0 => Some(Self::Starting),
            1 => Some(Self::Running),
            2 => Some(Self::Degraded),
            3 => Some(Self::Stopping),
            _ => None,
        }
    }
}

/// A heartbeat with a process's status, published at a low rate (10 Hz) by every process.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("heli::Status")]
pub struct StatusSample {
    /// Sequence number of this sender's heartbeats.
    pub seq: u64,
    /// CLOCK_MONOTONIC time just before the sample was sent (ns).
    pub t_publish_ns: u64,
    /// Last step index the sender processed.
    pub step_index: u64,
    /// Deadline misses counted so far (real-time mode; 0 in lock-step).
    pub deadline_misses: u64,
    /// Plant only: bit `i` set when airframe `i`'s autopilot is considered dead (airframes ≥ 64 are not
    /// represented).
    pub dead_mask: u64,
    /// [`StatusSource`] as `u32`.
    pub source: u32,
    /// Airframe index for an autopilot, `u32::MAX` otherwise.
    pub airframe: u32,
    /// [`StatusMode`] as `u32`.
    pub mode: u32,
    /// Plant: airframes within the arrival tolerance of their goal; autopilot: 0.
    pub count: u32,
    /// Plant time of the sender's last step (s).
    pub sim_time_s: f64,
    /// Autopilot: its largest tracking error so far, ‖P_d − P‖ (m); plant: the smallest separation so
    /// far (m).
    pub metric_m: f64,
}

/// Steps (plant periods) between two heartbeats of a sender: 10 Hz at 1 kHz in real time.
pub const HEARTBEAT_EVERY_STEPS: u64 = 100;

impl StatusSample {
    /// The sequence number of the heartbeat a sender sends after `steps` steps in `mode`: it counts
    /// heartbeats (one per [`HEARTBEAT_EVERY_STEPS`]), and the last one, `Stopping`, follows the last
    /// periodic one, so a monitor sees no gap at a clean stop.
    pub fn heartbeat_seq(steps: u64, mode: StatusMode) -> u64 {
        steps / HEARTBEAT_EVERY_STEPS + u64::from(mode == StatusMode::Stopping)
    }
}

/// User header of a plan sample: what the rows that follow describe.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("heli::PlanHeader")]
pub struct PlanHeader {
    /// Sequence number of the plans this publisher sent.
    pub seq: u64,
    /// CLOCK_MONOTONIC time just before the sample was sent (ns).
    pub t_publish_ns: u64,
    /// Common final time `t_f` (s, eq. 10).
    pub tf_s: f64,
    /// Number of airframes (trajectories).
    pub n_airframes: u32,
    /// Number of [`PlanRow`]s in the slice.
    pub n_rows: u32,
}

/// `kind` of a [`PlanRow`]: a trajectory's time span; `t_s = t0_s`, `v[0] = tf_s`. Exactly one per
/// airframe, before its nodes.
pub const ROW_SPAN: u32 = 0;
/// `kind` of a [`PlanRow`]: a state support point; `t_s`, `v = [P (3), V (3), 0]` (m, m/s, NED).
pub const ROW_STATE: u32 = 1;
/// `kind` of a [`PlanRow`]: a control support point; `t_s`, `v = [φ, θ, ψ, T, V̇ (3)]`
/// (rad, m/s², m/s² NED).
pub const ROW_CONTROL: u32 = 2;

/// One row of a plan sample. A plan is, per airframe in order, one [`ROW_SPAN`] row, its state rows and
/// its control rows, each in increasing time.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("heli::PlanRow")]
pub struct PlanRow {
    /// Airframe index the row belongs to.
    pub airframe: u32,
    /// `ROW_*`.
    pub kind: u32,
    /// Time of the support point, or `t0_s` for a span row (s).
    pub t_s: f64,
    /// Values, laid out per `kind`.
    pub v: [f64; 7],
}

/// Why rows received over the plan service are not a plan.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanSampleError {
    /// The header's `n_rows` does not match the slice length.
    RowCount { header: u32, slice: usize },
    /// Row `index` has an unknown `kind`.
    UnknownKind { index: usize, kind: u32 },
    /// Row `index` belongs to airframe `found` where airframe `expected` (or its span row) was due.
    Order { index: usize, expected: u32, found: u32 },
    /// The header announced `header` airframes, the rows hold `rows`.
    AirframeCount { header: u32, rows: u32 },
    /// Airframe `airframe`'s rows do not form a valid trajectory.
    Trajectory { airframe: u32, error: TrajectoryError },
    /// The header's `tf_s` is not finite.
    BadTf { tf_s: f64 },
}

impl std::fmt::Display for PlanSampleError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::RowCount { header, slice } => {
                write!(
                    f,
                    "plan sample: header n_rows = {header} but the slice holds {slice} rows"
                )
            }
            Self::UnknownKind { index, kind } => write!(f, "plan sample: row {index} has unknown kind {kind}"),
            Self::Order { index, expected, found } => write!(
                f,
                "plan sample: row {index} belongs to airframe {found}, expected airframe {expected} (rows must \
                 be grouped per airframe, span row first)"
            ),
            Self::AirframeCount { header, rows } => {
                write!(
                    f,
                    "plan sample: header n_airframes = {header} but the rows hold {rows} airframes"
                )
            }
            Self::Trajectory { airframe, error } => write!(f, "plan sample: airframe {airframe}: {error}"),
            Self::BadTf { tf_s } => write!(f, "plan sample: header tf_s = {tf_s} is not finite"),
        }
    }
}

impl std::error::Error for PlanSampleError {}

/// Number of rows [`plan_to_rows`] produces for `plan`.
pub fn plan_row_count(plan: &Plan) -> usize {
    plan.trajectories
        .iter()
        .map(|t| 1 + t.data().state_t_s.len() + t.data().control_t_s.len())
        .sum()
}

/// Flattens `plan` into its header (with `seq` and `t_publish_ns` left 0 for the publisher to fill) and
/// rows.
pub fn plan_to_rows(plan: &Plan) -> (PlanHeader, Vec<PlanRow>) {
    let mut rows = Vec::with_capacity(plan_row_count(plan));
    for (i, t) in plan.trajectories.iter().enumerate() {
        let d = t.data();
        let airframe = i as u32;
        let mut span = [0.0; 7];
        span[0] = d.tf_s;
        rows.push(PlanRow {
            airframe,
            kind: ROW_SPAN,
            t_s: d.t0_s,
            v: span,
        });
        for k in 0..d.state_t_s.len() {
            let (p, v) = (d.p_ned_m[k], d.v_ned_m_s[k]);
            rows.push(PlanRow {
                airframe,
                kind: ROW_STATE,
                t_s: d.state_t_s[k],
                v: [p[0], p[1], p[2], v[0], v[1], v[2], 0.0],
            });
        }
        for k in 0..d.control_t_s.len() {
            let (c, a) = (d.controls[k], d.a_ned_m_s2[k]);
            rows.push(PlanRow {
                airframe,
                kind: ROW_CONTROL,
                t_s: d.control_t_s[k],
                v: [c[0], c[1], c[2], c[3], a[0], a[1], a[2]],
            });
        }
    }
    let header = PlanHeader {
        seq: 0,
        t_publish_ns: 0,
        tf_s: plan.tf_s,
        n_airframes: plan.trajectories.len() as u32,
        n_rows: rows.len() as u32,
    };
    (header, rows)
}

/// Rebuilds and validates the plan from a received header and rows (the inverse of [`plan_to_rows`]).
pub fn plan_from_rows(header: &PlanHeader, rows: &[PlanRow]) -> Result<Plan, PlanSampleError> {
    if header.n_rows as usize != rows.len() {
        return Err(PlanSampleError::RowCount {
            header: header.n_rows,
            slice: rows.len(),
        });
    }
    if !header.tf_s.is_finite() {
        return Err(PlanSampleError::BadTf { tf_s: header.tf_s });
    }
    let mut trajectories = Vec::with_capacity(header.n_airframes as usize);
    let mut idx = 0;
    while idx < rows.len() {
        let airframe = trajectories.len() as u32;
        let span = &rows[idx];
        if span.kind != ROW_SPAN || span.airframe != airframe {
            if span.kind > ROW_CONTROL {
                return Err(PlanSampleError::UnknownKind {
                    index: idx,
                    kind: span.kind,
                });
            }
            return Err(PlanSampleError::Order {
                index: idx,
                expected: airframe,
                found: span.airframe,
            });
        }
        let mut d = TrajectoryData {
            airframe,
            t0_s: span.t_s,
            tf_s: span.v[0],
            state_t_s: Vec::new(),
            p_ned_m: Vec::new(),
            v_ned_m_s: Vec::new(),
            control_t_s: Vec::new(),
            controls: Vec::new(),
            a_ned_m_s2: Vec::new(),
        };
        idx += 1;
        while idx < rows.len() && rows[idx].kind != ROW_SPAN {
            let r = &rows[idx];
            if r.airframe != airframe {
                return Err(PlanSampleError::Order {
                    index: idx,
                    expected: airframe,
                    found: r.airframe,
                });
            }
            let v = r.v;
            match r.kind {
                ROW_STATE => {
                    d.state_t_s.push(r.t_s);
                    d.p_ned_m.push([v[0], v[1], v[2]]);
                    d.v_ned_m_s.push([v[3], v[4], v[5]]);
                }
                ROW_CONTROL => {
                    d.control_t_s.push(r.t_s);
                    d.controls.push([v[0], v[1], v[2], v[3]]);
                    d.a_ned_m_s2.push([v[4], v[5], v[6]]);
                }
                kind => return Err(PlanSampleError::UnknownKind { index: idx, kind }),
            }
            idx += 1;
        }
        let t = Trajectory::new(d).map_err(|error| PlanSampleError::Trajectory { airframe, error })?;
        trajectories.push(t);
    }
    if trajectories.len() != header.n_airframes as usize {
        return Err(PlanSampleError::AirframeCount {
            header: header.n_airframes,
            rows: trajectories.len() as u32,
        });
    }
    Ok(Plan {
        tf_s: header.tf_s,
        trajectories,
    })
}

/// Test fixtures shared with the service tests.
#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;

    /// A plan of `n` airframes with slightly irrational node values, so a lossy conversion would show.
    pub(crate) fn test_plan(n: usize, k: usize) -> Plan {
        let (t0, tf) = (0.0, 26.06);
        let lg: Vec<f64> = (1..=k).map(|i| t0 + (tf - t0) * (i as f64 - 0.5) / k as f64).collect();
        let mut st = vec![t0];
        st.extend(&lg);
        let trajectories = (0..n)
            .map(|a| {
                let s = a as f64 * std::f64::consts::PI;
                Trajectory::new(TrajectoryData {
                    airframe: a as u32,
                    t0_s: t0,
                    tf_s: tf,
                    p_ned_m: st
                        .iter()
                        .map(|&t| [s + t.sqrt(), 2.0 * t / 3.0, -20.0 - t / 7.0])
                        .collect(),
                    v_ned_m_s: st.iter().map(|&t| [1.0 / (1.0 + t), 2.0 / 3.0, -1.0 / 7.0]).collect(),
                    state_t_s: st.clone(),
                    controls: lg
                        .iter()
                        .map(|&t| [0.01 * t, -0.02 * t, 0.1 / 3.0, -9.81 - t.sin()])
                        .collect(),
                    a_ned_m_s2: lg.iter().map(|&t| [t.cos(), 0.0, 1.0 / 3.0]).collect(),
                    control_t_s: lg.clone(),
                })
                .unwrap()
            })
            .collect();
        Plan { tf_s: tf, trajectories }
    }
}

#[cfg(test)]
mod tests {
    use super::tests_support::test_plan;
    use super::*;

    #[test]
    fn heartbeat_sequence_counts_heartbeats_and_a_clean_stop_leaves_no_gap() {
        let seq = |k, m| StatusSample::heartbeat_seq(k * HEARTBEAT_EVERY_STEPS, m);
        assert_eq!((seq(0, StatusMode::Running), seq(7, StatusMode::Running)), (0, 7));
        assert_eq!(
            StatusSample::heartbeat_seq(7 * HEARTBEAT_EVERY_STEPS + 42, StatusMode::Stopping),
            8
        );
    }
    use crate::Reference;

    #[test]
    fn plan_round_trips_losslessly() {
        let plan = test_plan(10, 20);
        let (h, rows) = plan_to_rows(&plan);
        assert_eq!(rows.len(), plan_row_count(&plan));
        assert_eq!(rows.len(), 10 * (1 + 21 + 20));
        assert_eq!(h.n_airframes, 10);
        let back = plan_from_rows(&h, &rows).unwrap();
        assert_eq!(back, plan);
        for (a, b) in back.trajectories.iter().zip(&plan.trajectories) {
            assert_eq!(a.sample(7.3), b.sample(7.3));
        }
    }

    #[test]
    fn malformed_rows_are_rejected_with_the_row() {
        let plan = test_plan(3, 5);
        let (h, rows) = plan_to_rows(&plan);
        assert_eq!(
            plan_from_rows(&h, &rows[..rows.len() - 1]).unwrap_err(),
            PlanSampleError::RowCount {
                header: h.n_rows,
                slice: rows.len() - 1
            }
        );
        let mut bad = rows.clone();
        bad[3].kind = 9;
        assert_eq!(
            plan_from_rows(&h, &bad).unwrap_err(),
            PlanSampleError::UnknownKind { index: 3, kind: 9 }
        );
        let mut bad = rows.clone();
        bad[4].airframe = 2;
        assert_eq!(
            plan_from_rows(&h, &bad).unwrap_err(),
            PlanSampleError::Order {
                index: 4,
                expected: 0,
                found: 2
            }
        );
        let mut bad = rows.clone();
        bad[2].v[1] = f64::NAN;
        assert!(matches!(
            plan_from_rows(&h, &bad).unwrap_err(),
            PlanSampleError::Trajectory {
                airframe: 0,
                error: TrajectoryError::NotFinite {
                    field: "p_ned_m",
                    index: 1
                }
            }
        ));
        let h2 = PlanHeader { n_airframes: 4, ..h };
        assert_eq!(
            plan_from_rows(&h2, &rows).unwrap_err(),
            PlanSampleError::AirframeCount { header: 4, rows: 3 }
        );
        let msg = PlanSampleError::Order {
            index: 4,
            expected: 0,
            found: 2,
        }
        .to_string();
        assert!(msg.contains("row 4") && msg.contains("airframe 2"), "{msg}");
    }

    #[test]
    fn status_mode_decodes() {
        for m in [
            StatusMode::Starting,
            StatusMode::Running,
            StatusMode::Degraded,
            StatusMode::Stopping,
        ] {
            assert_eq!(StatusMode::from_u32(m as u32), Some(m));
        }
        assert_eq!(StatusMode::from_u32(7), None);
    }
}
