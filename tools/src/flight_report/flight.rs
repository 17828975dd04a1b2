//! One airframe's flight as the report uses it, taken from its ULog file: positions, reference and
//! errors at the outer rate, attitude, desired attitude and commands at the inner rate.

use super::error::ReportError;
use ipc_types::ulog::{params, LogEnd, TopicSeries, ULogFile};
use std::path::{Path, PathBuf};

/// Series of one airframe (NED, SI; times in s of plant time).
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub airframe: usize,
    pub path: PathBuf,
    pub scenario: String,
    pub ver_sw: String,
    pub gains_preset: String,
    /// Outer-rate samples: `vehicle_local_position`, `vehicle_local_position_setpoint`,
    /// `tracking_error`.
    pub t_outer_s: Vec<f64>,
    pub p_ned_m: Vec<[f64; 3]>,
    pub ref_ned_m: Vec<[f64; 3]>,
    /// ē_P = P_d − P (m), and its norm.
    pub e_p_m: Vec<[f64; 3]>,
    pub e_p_norm_m: Vec<f64>,
    /// Inner-rate samples: `attitude_control`, `helicopter_controls`.
    pub t_inner_s: Vec<f64>,
    /// Θ_d − Θ (rad), ψ wrapped to (−π, π].
    pub att_err_rad: Vec<[f64; 3]>,
    /// Commands before and after saturation `[col, lon, lat, ped]` (rad).
    pub demand_rad: Vec<[f64; 4]>,
    pub command_rad: Vec<[f64; 4]>,
    /// Actuator limits from the parameters (rad).
    pub limits_rad: [f64; 4],
    /// Dropout messages: count and total duration (ms).
    pub dropouts: usize,
    pub dropout_ms: u64,
    pub end: LogEnd,
    pub bytes: u64,
}

/// `a − b` wrapped to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

fn columns<const N: usize>(
    path: &Path,
    t: &TopicSeries,
    topic: &str,
    names: [&str; N],
) -> Result<Vec<[f64; N]>, ReportError> {
    let mut cols = Vec::with_capacity(N);
    for n in names {
        cols.push(t.field(n).ok_or_else(|| ReportError::Log {
            path: path.to_path_buf(),
            what: format!("topic {topic} has no field {n}"),
        })?);
    }
    Ok((0..t.len()).map(|k| std::array::from_fn(|c| cols[c][k])).collect())
}

fn times(t: &TopicSeries) -> Vec<f64> {
    t.timestamp_us.iter().map(|us| *us as f64 * 1e-6).collect()
}

impl Flight {
    /// Reads airframe `airframe`'s log. A log that does not end with the writer's close message
    /// (truncated, cut between messages, malformed) is refused unless `allow_incomplete`.
    pub fn load(path: &Path, airframe: usize, allow_incomplete: bool) -> Result<Flight, ReportError> {
        let log = ULogFile::read(path).map_err(|e| ReportError::Log {
            path: path.to_path_buf(),
            what: match e {
                ipc_types::ulog::ULogReadError::Io { source, .. } => source.to_string(),
                other => {
                    let s = other.to_string();
                    s.strip_prefix(&format!("{}: ", path.display()))
                        .unwrap_or(&s)
                        .to_string()
                }
            },
        })?;
        Self::from_log(log, airframe, allow_incomplete)
    }

    pub fn from_log(log: ULogFile, airframe: usize, allow_incomplete: bool) -> Result<Flight, ReportError> {
        let path = log.path.clone();
        let bad = |what: String| ReportError::Log {
            path: path.clone(),
            what,
        };
        if log.end != LogEnd::Closed && !allow_incomplete {
            return Err(bad(format!("{} (--allow-incomplete reports it anyway)", log.end)));
        }
        let topic = |name: &str| {
            log.topic(name).filter(|t| !t.is_empty()).ok_or_else(|| {
                bad(format!(
                    "no {name} samples: not a heli-formation flight log (sys_name {:?}){}",
                    log.info_str("sys_name").unwrap_or("not set"),
                    if log.end == LogEnd::Closed {
                        ""
                    } else {
                        ", or cut before its data"
                    }
                ))
            })
        };
        let pos = topic("vehicle_local_position")?;
        let sp = topic("vehicle_local_position_setpoint")?;
        let err = topic("tracking_error")?;
        let att = topic("attitude_control")?;
        let ctl = topic("helicopter_controls")?;
        let n_outer = pos.len().min(sp.len()).min(err.len());
        let n_inner = att.len().min(ctl.len());
        if pos.timestamp_us[..n_outer] != sp.timestamp_us[..n_outer]
            || pos.timestamp_us[..n_outer] != err.timestamp_us[..n_outer]
            || att.timestamp_us[..n_inner] != ctl.timestamp_us[..n_inner]
        {
            return Err(bad("the position (or attitude) topics are not sampled together".into()));
        }
        let mut limits_rad = [0.0; 4];
        for (k, name) in params::LIMITS_RAD.iter().enumerate() {
            limits_rad[k] = log
                .params
                .get(*name)
                .map(|v| v.as_f64())
                .ok_or_else(|| bad(format!("no parameter {name}")))?;
        }
        let mut p_ned_m = columns(&path, pos, "vehicle_local_position", ["x", "y", "z"])?;
        let mut ref_ned_m = columns(&path, sp, "vehicle_local_position_setpoint", ["x", "y", "z"])?;
        let mut e_p_m = columns(&path, err, "tracking_error", ["e_p_m[0]", "e_p_m[1]", "e_p_m[2]"])?;
        let mut e_p_norm_m: Vec<f64> = columns(&path, err, "tracking_error", ["e_p_norm_m"])?
            .into_iter()
            .map(|[v]| v)
            .collect();
        let th = columns(
            &path,
            att,
            "attitude_control",
            ["euler_rad[0]", "euler_rad[1]", "euler_rad[2]"],
        )?;
        let thd = columns(
            &path,
            att,
            "attitude_control",
            ["euler_d_rad[0]", "euler_d_rad[1]", "euler_d_rad[2]"],
        )?;
        let names = |f: &str| std::array::from_fn::<String, 4, _>(|k| format!("{f}[{k}]"));
        let dn = names("demand_rad");
        let cn = names("command_rad");
        let mut demand_rad = columns(&path, ctl, "helicopter_controls", dn.each_ref().map(|s| s.as_str()))?;
        let mut command_rad = columns(&path, ctl, "helicopter_controls", cn.each_ref().map(|s| s.as_str()))?;
        let mut t_outer_s = times(pos);
        let mut t_inner_s = times(att);
        t_outer_s.truncate(n_outer);
        p_ned_m.truncate(n_outer);
        ref_ned_m.truncate(n_outer);
        e_p_m.truncate(n_outer);
        e_p_norm_m.truncate(n_outer);
        t_inner_s.truncate(n_inner);
        demand_rad.truncate(n_inner);
        command_rad.truncate(n_inner);
        let att_err_rad = th
            .iter()
            .zip(&thd)
            .take(n_inner)
            .map(|(a, d)| [d[0] - a[0], d[1] - a[1], wrap_pi(d[2] - a[2])])
            .collect();
        let s = |k: &str| log.info_str(k).unwrap_or("").to_string();
        Ok(Flight {
            airframe,
            scenario: s("scenario"),
            ver_sw: s("ver_sw"),
            gains_preset: s("gains_preset"),
            t_outer_s,
            p_ned_m,
            ref_ned_m,
            e_p_m,
            e_p_norm_m,
            t_inner_s,
            att_err_rad,
            demand_rad,
            command_rad,
            limits_rad,
            dropouts: log.dropouts_ms.len(),
            dropout_ms: log.dropouts_ms.iter().map(|d| *d as u64).sum(),
            end: log.end.clone(),
            bytes: log.bytes,
            path,
        })
    }

    /// Plant time of the last sample (s).
    pub fn duration_s(&self) -> f64 {
        self.t_outer_s.last().copied().unwrap_or(0.0)
    }
}
