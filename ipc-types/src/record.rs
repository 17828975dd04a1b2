//! The flight record: the one schema of every flight file the stack writes.
//!
//! A [`FlightRecord`] is what a control step of one airframe leaves behind: the state it acted on, the
//! reference, what the controller made of them (desired attitude, sliding variables, the disturbance
//! estimate), the command it sent and the command the plant applied, and the loop's timing. The plant,
//! the autopilots and the in-process `sim` fill the fields they know and leave the rest `NaN` (times and
//! counters 0); the CSV writers and the ULog logger take the same struct, so every file of a run has the
//! same columns and names.
//!
//! The struct is `Copy` and fixed-size: a real-time loop fills one on its stack and pushes it into a
//! lock-free ring without allocating.

use std::io::Write;

/// One airframe's record of one control step (NED, SI units; `NaN` where the writer does not know a
/// value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightRecord {
    /// Plant (simulation) time of the state (s).
    pub t_s: f64,
    /// CLOCK_MONOTONIC time the record was made (ns); 0 in the in-process simulation.
    pub t_mono_ns: u64,
    /// Airframe index, 0-based.
    pub airframe: u32,
    /// `STATE_FLAG_*` bits of the state sample (plant side).
    pub state_flags: u32,
    /// `CMD_FLAG_*` bits of the command (autopilot side).
    pub cmd_flags: u32,
    /// Plant step index of the state.
    pub step_index: u64,
    /// Sequence number of the state sample.
    pub state_seq: u64,
    /// Sequence number of the command sent (autopilot) or applied (plant; `u64::MAX` for none / trim).
    pub cmd_seq: u64,
    /// Position `P` (m, NED).
    pub p_ned_m: [f64; 3],
    /// Velocity `V` (m/s, NED).
    pub v_ned_m_s: [f64; 3],
    /// Euler angles `Θ = [φ, θ, ψ]` (rad, ZYX).
    pub theta_rad: [f64; 3],
    /// Body rates `Ω = [p, q, r]` (rad/s).
    pub omega_rad_s: [f64; 3],
    /// Reference position `P_d` (m, NED).
    pub ref_p_ned_m: [f64; 3],
    /// Reference velocity `Ṗ_d` (m/s, NED).
    pub ref_v_ned_m_s: [f64; 3],
    /// Reference acceleration `P̈_d` (m/s², NED).
    pub ref_a_ned_m_s2: [f64; 3],
    /// Reference yaw `ψ_d` (rad).
    pub ref_yaw_rad: f64,
    /// Desired attitude `Θ_d` from the outer loop (rad).
    pub theta_d_rad: [f64; 3],
    /// Virtual velocity `V_d` (eq. 22, m/s).
    pub v_d_m_s: [f64; 3],
    /// Velocity error `e_V = V_d − V` (eq. 31, m/s): the outer loop's sliding variable.
    pub e_v_m_s: [f64; 3],
    /// Attitude sliding variable `s_Θ` (eq. 28).
    pub s_theta: [f64; 3],
    /// Attitude error `e_Θ = Θ_1c − Θ` (rad), `Θ_1c` the filtered `Θ_d` (eq. 27).
    pub e_theta_rad: [f64; 3],
    /// Disturbance estimate `Δ̂_V` of the extended law (m/s²).
    pub d_hat_m_s2: [f64; 3],
    /// Command demanded before saturation `[δcol, δlon, δlat, δped]` (rad).
    pub u_demand_rad: [f64; 4],
    /// Command sent after saturation (rad).
    pub u_cmd_rad: [f64; 4],
    /// Command the plant applied over the step that produced the state (rad).
    pub u_applied_rad: [f64; 4],
    /// Wake-up lateness of the tick that made this record (ns; 0 when not timed).
    pub wake_lateness_ns: u64,
    /// Compute time of the control step (ns; 0 when not timed).
    pub compute_ns: u64,
    /// Age of the state when it was read: read time − the plant's publish time (ns; 0 when not timed).
    pub state_age_ns: u64,
}

impl Default for FlightRecord {
    /// Every value unknown: `NaN`, times and counters 0, sequence numbers `u64::MAX`.
    fn default() -> Self {
        const N3: [f64; 3] = [f64::NAN; 3];
        const N4: [f64; 4] = [f64::NAN; 4];
        Self {
            t_s: f64::NAN,
            t_mono_ns: 0,
            airframe: 0,
            state_flags: 0,
            cmd_flags: 0,
            step_index: 0,
            state_seq: u64::MAX,
            cmd_seq: u64::MAX,
            p_ned_m: N3,
            v_ned_m_s: N3,
            theta_rad: N3,
            omega_rad_s: N3,
            ref_p_ned_m: N3,
            ref_v_ned_m_s: N3,
            ref_a_ned_m_s2: N3,
            ref_yaw_rad: f64::NAN,
            theta_d_rad: N3,
            v_d_m_s: N3,
            e_v_m_s: N3,
            s_theta: N3,
            e_theta_rad: N3,
            d_hat_m_s2: N3,
            u_demand_rad: N4,
            u_cmd_rad: N4,
            u_applied_rad: N4,
            wake_lateness_ns: 0,
            compute_ns: 0,
            state_age_ns: 0,
        }
    }
}

/// The CSV columns of [`FlightRecord`], in [`FlightRecord::write_csv`] order.
pub const CSV_HEADER: &str = "t_s,t_mono_ns,airframe,state_flags,cmd_flags,step_index,state_seq,cmd_seq,\
n_m,e_m,d_m,vn_m_s,ve_m_s,vd_m_s,phi_rad,theta_rad,psi_rad,p_rad_s,q_rad_s,r_rad_s,\
ref_n_m,ref_e_m,ref_d_m,ref_vn_m_s,ref_ve_m_s,ref_vd_m_s,ref_an_m_s2,ref_ae_m_s2,ref_ad_m_s2,ref_yaw_rad,\
err_m,phi_d_rad,theta_d_rad,psi_d_rad,vd_n_m_s,vd_e_m_s,vd_d_m_s,ev_n_m_s,ev_e_m_s,ev_d_m_s,\
s_phi,s_theta,s_psi,e_phi_rad,e_theta_rad,e_psi_rad,dhat_n_m_s2,dhat_e_m_s2,dhat_d_m_s2,\
dem_col_rad,dem_lon_rad,dem_lat_rad,dem_ped_rad,col_rad,lon_rad,lat_rad,ped_rad,\
app_col_rad,app_lon_rad,app_lat_rad,app_ped_rad,wake_lateness_ns,compute_ns,state_age_ns";

impl FlightRecord {
    /// Position error `‖P_d − P‖` (m); `NaN` when either is unknown.
    pub fn pos_err_m(&self) -> f64 {
        let d = |k: usize| self.ref_p_ned_m[k] - self.p_ned_m[k];
        (d(0) * d(0) + d(1) * d(1) + d(2) * d(2)).sqrt()
    }

    /// Writes the record as one CSV line in [`CSV_HEADER`] order (an unknown value is an empty field,
    /// a sequence number of `u64::MAX` too).
    pub fn write_csv(&self, w: &mut impl Write) -> std::io::Result<()> {
        let seq = |s: u64| if s == u64::MAX { String::new() } else { s.to_string() };
        write!(
            w,
            "{},{},{},{},{},{},{},{}",
            num(self.t_s, 6),
            self.t_mono_ns,
            self.airframe,
            self.state_flags,
            self.cmd_flags,
            self.step_index,
            seq(self.state_seq),
            seq(self.cmd_seq)
        )?;
        let err = self.pos_err_m();
        let groups: [(&[f64], usize); 9] = [
            (&self.p_ned_m, 6),
            (&self.v_ned_m_s, 6),
            (&self.theta_rad, 7),
            (&self.omega_rad_s, 7),
            (&self.ref_p_ned_m, 6),
            (&self.ref_v_ned_m_s, 6),
            (&self.ref_a_ned_m_s2, 6),
            (std::slice::from_ref(&self.ref_yaw_rad), 7),
            (std::slice::from_ref(&err), 9),
        ];
        for (vals, digits) in groups {
            for v in vals {
                write!(w, ",{}", num(*v, digits))?;
            }
        }
        let rest: [&[f64]; 9] = [
            &self.theta_d_rad,
            &self.v_d_m_s,
            &self.e_v_m_s,
            &self.s_theta,
            &self.e_theta_rad,
            &self.d_hat_m_s2,
            &self.u_demand_rad,
            &self.u_cmd_rad,
            &self.u_applied_rad,
        ];
        for vals in rest {
            for v in vals {
                write!(w, ",{}", num(*v, 7))?;
            }
        }
        writeln!(
            w,
            ",{},{},{}",
            self.wake_lateness_ns, self.compute_ns, self.state_age_ns
        )
    }
}

/// `v` with `digits` decimals, or an empty field for `NaN`.
fn num(v: f64, digits: usize) -> String {
    if v.is_nan() {
        String::new()
    } else {
        format!("{v:.digits$}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_row_has_one_field_per_header_column_and_empty_unknowns() {
        let mut r = FlightRecord {
            t_s: 1.5,
            airframe: 3,
            p_ned_m: [1.0, 2.0, -3.0],
            ref_p_ned_m: [1.0, 2.0, -7.0],
            ..FlightRecord::default()
        };
        r.u_cmd_rad = [0.01, -0.02, 0.03, 0.0];
        let mut buf = Vec::new();
        r.write_csv(&mut buf).unwrap();
        let line = String::from_utf8(buf).unwrap();
        let fields: Vec<&str> = line.trim_end().split(',').collect();
        let cols: Vec<&str> = CSV_HEADER.split(',').collect();
        assert_eq!(fields.len(), cols.len(), "{line}");
        let at = |name: &str| fields[cols.iter().position(|c| *c == name).unwrap()];
        assert_eq!(at("t_s"), "1.500000");
        assert_eq!(at("airframe"), "3");
        assert_eq!(at("d_m"), "-3.000000");
        assert_eq!(at("err_m"), "4.000000000");
        assert_eq!(at("lon_rad"), "-0.0200000");
        assert_eq!(at("vn_m_s"), "", "unknown values are empty");
        assert_eq!(at("state_seq"), "", "no sequence number is empty");
    }

    #[test]
    fn the_error_is_unknown_without_a_reference() {
        let r = FlightRecord {
            p_ned_m: [0.0; 3],
            ..FlightRecord::default()
        };
        assert!(r.pos_err_m().is_nan());
    }
}
