//! The flight record of one control step, filled from the autopilot's accessors: what an autopilot
//! process (`runtime::AutopilotLoop`) and the in-process flights log, one schema
//! (`ipc_types::record::FlightRecord`).

use crate::autopilot::Autopilot;
use ipc_types::record::FlightRecord;
use ipc_types::RefPoint;
use plant::{Command, State};

/// The record of the step `ap` has just taken on state `x` (plant time `t_s`, plant step
/// `step_index`) and reference `r`; `applied` is the command the plant applied over the step that
/// produced `x`. Flags, sequence numbers and timing are left to the caller (0 / unknown).
pub fn control_step(
    airframe: u32,
    step_index: u64,
    t_s: f64,
    x: &State,
    r: &RefPoint,
    ap: &Autopilot,
    applied: &Command,
) -> FlightRecord {
    let o = ap.outer_output();
    let i = ap.inner_output();
    let v3 = |v: &nalgebra::Vector3<f64>| [v[0], v[1], v[2]];
    FlightRecord {
        t_s,
        airframe,
        step_index,
        p_ned_m: v3(&x.p_ned),
        v_ned_m_s: v3(&x.v_ned),
        theta_rad: v3(&x.theta_rad),
        omega_rad_s: v3(&x.omega_rad_s),
        ref_p_ned_m: r.p_ned,
        ref_v_ned_m_s: r.v_ned,
        ref_a_ned_m_s2: r.a_ned,
        ref_yaw_rad: r.yaw_rad,
        theta_d_rad: v3(&o.theta_d_rad),
        v_d_m_s: v3(&o.v_d_m_s),
        e_v_m_s: v3(&o.e_v_m_s),
        s_theta: v3(&i.s),
        e_theta_rad: v3(&i.e_theta_rad),
        d_hat_m_s2: v3(&ap.disturbance_estimate()),
        u_demand_rad: [o.col_rad, i.u2_rad[0], i.u2_rad[1], i.u2_rad[2]],
        u_cmd_rad: ap.last_command().as_array(),
        u_applied_rad: applied.as_array(),
        ..FlightRecord::default()
    }
}
