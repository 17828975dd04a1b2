//! Flight plots from the per-airframe CSV logs `ap<I>.csv` of a run folder (`sim --log` and
//! `tools/run.sh` alike), in the flight-record schema (`ipc_types::record::CSV_HEADER`), read by
//! column name.
//!
//! One PNG, six panels: ground track (N-E, reference dashed), altitude, ‖e_P‖ on a log axis, minimum
//! separation over time (when the logs share a time grid), and the chosen airframe's attitude and
//! commands.

use crate::plot_style::{palette, range};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The columns read, by their names in `ipc_types::record::CSV_HEADER`.
const T: &str = "t_s";
const POS: [&str; 3] = ["n_m", "e_m", "d_m"];
const REF: [&str; 3] = ["ref_n_m", "ref_e_m", "ref_d_m"];
const ERR: &str = "err_m";
const ATT: [&str; 3] = ["phi_rad", "theta_rad", "psi_rad"];
const CMD: [&str; 4] = ["col_rad", "lon_rad", "lat_rad", "ped_rad"];

/// One airframe's log, reduced to what the plot shows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FlightLog {
    pub airframe: usize,
    pub path: PathBuf,
    pub t_s: Vec<f64>,
    /// Position (m, NED) per row.
    pub p_ned: Vec<[f64; 3]>,
    /// Reference position (m, NED) per row.
    pub ref_ned: Vec<[f64; 3]>,
    /// ‖e_P‖ (m) per row, as logged (from the f64 values, finer than the positions' decimals).
    pub err_m: Vec<f64>,
    /// `[φ, θ, ψ]` (rad) per row.
    pub att_rad: Vec<[f64; 3]>,
    /// `[col, lon, lat, ped]` (rad) per row.
    pub cmd_rad: Vec<[f64; 4]>,
}

/// Why a log could not be read or the plot not drawn.
#[derive(Debug)]
pub enum FlightPlotError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file lacks a column (the message says which names were looked for) or has a bad value.
    Format {
        path: PathBuf,
        message: String,
    },
    /// No `ap<I>.csv` in the folder.
    NoLogs {
        dir: PathBuf,
    },
    Draw {
        path: PathBuf,
        message: String,
    },
}

impl std::fmt::Display for FlightPlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Format { path, message } => write!(f, "{}: {message}", path.display()),
            Self::NoLogs { dir } => {
                write!(
                    f,
                    "{}: no ap<I>.csv flight logs (written by sim --log and tools/run.sh)",
                    dir.display()
                )
            }
            Self::Draw { path, message } => write!(f, "{}: plot not drawn: {message}", path.display()),
        }
    }
}

impl std::error::Error for FlightPlotError {}

/// The airframe index of a log file name `ap3.csv`.
fn airframe_of(name: &str) -> Option<usize> {
    name.strip_suffix(".csv")?.strip_prefix("ap")?.parse().ok()
}

/// Reads every airframe log of `dir`, in airframe order.
pub fn read_dir(dir: &Path) -> Result<Vec<FlightLog>, FlightPlotError> {
    let entries = std::fs::read_dir(dir).map_err(|source| FlightPlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<(usize, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .filter_map(|e| airframe_of(&e.file_name().to_string_lossy()).map(|i| (i, e.path())))
        .collect();
    if files.is_empty() {
        return Err(FlightPlotError::NoLogs { dir: dir.to_path_buf() });
    }
    files.sort();
    files.into_iter().map(|(i, p)| read_log(&p, i)).collect()
}

/// Reads one log: the columns `t_s`, `n_m,e_m,d_m`, `ref_n_m,ref_e_m,ref_d_m`, `err_m`,
/// `phi_rad,theta_rad,psi_rad` and `col_rad,lon_rad,lat_rad,ped_rad` of the flight-record schema. An
/// empty field is a value the writer did not know (`NaN`, left out of the plots); `t_s` must be known.
pub fn read_log(path: &Path, airframe: usize) -> Result<FlightLog, FlightPlotError> {
    let text = std::fs::read_to_string(path).map_err(|source| FlightPlotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let fmt = |message: String| FlightPlotError::Format {
        path: path.to_path_buf(),
        message,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| fmt("empty file".into()))?
        .split(',')
        .collect();
    let col = |name: &str| -> Result<usize, FlightPlotError> {
        header.iter().position(|h| h.trim() == name).ok_or_else(|| {
            fmt(format!(
                "no column {name} (not a flight-record CSV: ipc_types::record::CSV_HEADER)"
            ))
        })
    };
    let cols = |names: &[&str]| -> Result<Vec<usize>, FlightPlotError> { names.iter().map(|n| col(n)).collect() };
    let (t, err) = (col(T)?, col(ERR)?);
    let (p, r, a, u) = (cols(&POS)?, cols(&REF)?, cols(&ATT)?, cols(&CMD)?);
    let mut log = FlightLog {
        airframe,
        path: path.to_path_buf(),
        ..FlightLog::default()
    };
    for (ln, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != header.len() {
            return Err(fmt(format!(
                "line {}: {} fields under a header of {}",
                ln + 2,
                f.len(),
                header.len()
            )));
        }
        let num = |k: usize| -> Result<f64, FlightPlotError> {
            let s = f[k].trim();
            if s.is_empty() {
                return Ok(f64::NAN);
            }
            s.parse::<f64>()
                .map_err(|_| fmt(format!("line {}: column {} `{s}` is not a number", ln + 2, header[k])))
        };
        let time = num(t)?;
        if time.is_nan() {
            return Err(fmt(format!("line {}: no {T}", ln + 2)));
        }
        log.t_s.push(time);
        log.p_ned.push([num(p[0])?, num(p[1])?, num(p[2])?]);
        log.ref_ned.push([num(r[0])?, num(r[1])?, num(r[2])?]);
        log.err_m.push(num(err)?);
        log.att_rad.push([num(a[0])?, num(a[1])?, num(a[2])?]);
        log.cmd_rad.push([num(u[0])?, num(u[1])?, num(u[2])?, num(u[3])?]);
    }
    if log.t_s.is_empty() {
        return Err(fmt("no data rows".into()));
    }
    Ok(log)
}

/// Minimum pairwise distance per row, if every log has the same times; otherwise `None`.
pub fn min_separation(logs: &[FlightLog]) -> Option<Vec<(f64, f64)>> {
    if logs.len() < 2 || logs.iter().any(|l| l.t_s != logs[0].t_s) {
        return None;
    }
    let mut p = vec![[0.0; 3]; logs.len()];
    let row = |k: usize, p: &mut Vec<[f64; 3]>| {
        for (x, l) in p.iter_mut().zip(logs) {
            *x = l.p_ned[k];
        }
        (logs[0].t_s[k], ipc_types::supervision::min_separation(p).0)
    };
    Some((0..logs[0].t_s.len()).map(|k| row(k, &mut p)).collect())
}

/// The points of a series both of whose coordinates are known (an unknown value is `NaN`).
fn finite(pts: impl Iterator<Item = (f64, f64)> + Clone) -> impl Iterator<Item = (f64, f64)> + Clone {
    pts.filter(|(x, y)| x.is_finite() && y.is_finite())
}

/// At most `n` evenly spaced points of a series (plots of 40 000-row logs stay fast and readable).
fn thin<T: Copy>(v: &[T], n: usize) -> impl Iterator<Item = T> + Clone + '_ {
    let step = v.len().div_ceil(n.max(1)).max(1);
    v.iter().step_by(step).copied()
}

/// A time-series panel with one labelled line per series and a legend.
fn labelled_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    caption: &str,
    (t0, t1): (f64, f64),
    series: &[(&str, Vec<(f64, f64)>)],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    const N: usize = 4000;
    let (v0, v1) = range(series.iter().flat_map(|(_, pts)| pts.iter().map(|p| p.1)));
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, v0..v1)?;
    c.configure_mesh().x_desc("t (s)").draw()?;
    for (k, (name, pts)) in series.iter().enumerate() {
        let col = palette(k);
        c.draw_series(LineSeries::new(finite(thin(pts, N)), col.stroke_width(1)))?
            .label(*name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
}

/// Draws the six panels into `out` (PNG); `focus` is the airframe whose attitude and commands show.
pub fn draw(logs: &[FlightLog], focus: usize, out: &Path) -> Result<(), FlightPlotError> {
    let e = |m: &dyn std::fmt::Display| FlightPlotError::Draw {
        path: out.to_path_buf(),
        message: m.to_string(),
    };
    let f = logs
        .iter()
        .find(|l| l.airframe == focus)
        .ok_or_else(|| e(&format!("no log for airframe {focus}")))?;
    let root = BitMapBackend::new(out, (1800, 1500)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let areas = root.split_evenly((3, 2));
    let (t0, t1) = range(logs.iter().flat_map(|l| [l.t_s[0], *l.t_s.last().unwrap()]));
    const N: usize = 4000;

    // Ground track.
    let (x0, x1) = range(logs.iter().flat_map(|l| l.p_ned.iter().chain(&l.ref_ned).map(|p| p[1])));
    let (y0, y1) = range(logs.iter().flat_map(|l| l.p_ned.iter().chain(&l.ref_ned).map(|p| p[0])));
    let mut c = ChartBuilder::on(&areas[0])
        .caption("ground track (east, north), reference dashed", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("east (m)")
        .y_desc("north (m)")
        .draw()
        .map_err(|x| e(&x))?;
    for l in logs {
        let col = palette(l.airframe);
        c.draw_series(DashedLineSeries::new(
            finite(thin(&l.ref_ned, N).map(|p| (p[1], p[0]))),
            6,
            4,
            col.mix(0.5).stroke_width(1),
        ))
        .map_err(|x| e(&x))?;
        c.draw_series(LineSeries::new(
            finite(thin(&l.p_ned, N).map(|p| (p[1], p[0]))),
            col.stroke_width(2),
        ))
        .map_err(|x| e(&x))?
        .label(format!("airframe {}", l.airframe))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|x| e(&x))?;

    // Altitude.
    let (a0, a1) = range(logs.iter().flat_map(|l| l.p_ned.iter().map(|p| -p[2])));
    let mut c = ChartBuilder::on(&areas[1])
        .caption("altitude −z (m)", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, a0..a1)
        .map_err(|x| e(&x))?;
    c.configure_mesh().x_desc("t (s)").draw().map_err(|x| e(&x))?;
    for l in logs {
        let pts: Vec<(f64, f64)> = l.t_s.iter().zip(&l.p_ned).map(|(t, p)| (*t, -p[2])).collect();
        c.draw_series(LineSeries::new(
            finite(thin(&pts, N)),
            palette(l.airframe).stroke_width(2),
        ))
        .map_err(|x| e(&x))?;
    }

    // Position error, log axis.
    let emax = logs.iter().flat_map(|l| l.err_m.iter().copied()).fold(1e-6, f64::max) * 2.0;
    let mut c = ChartBuilder::on(&areas[2])
        .caption("position error ‖e_P‖ (m)", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, (1e-7f64..emax).log_scale())
        .map_err(|x| e(&x))?;
    c.configure_mesh()
        .x_desc("t (s)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|x| e(&x))?;
    for l in logs {
        let pts: Vec<(f64, f64)> = finite(l.t_s.iter().zip(&l.err_m).map(|(t, v)| (*t, *v)))
            .map(|(t, v)| (t, v.max(1e-7)))
            .collect();
        c.draw_series(LineSeries::new(thin(&pts, N), palette(l.airframe).stroke_width(1)))
            .map_err(|x| e(&x))?;
    }

    // Minimum separation.
    let sep = min_separation(logs);
    let (s0, s1) = sep
        .as_ref()
        .map_or((0.0, 10.0), |s| range(s.iter().map(|p| p.1).chain([0.0])));
    let mut c = ChartBuilder::on(&areas[3])
        .caption("minimum separation (m), 5 m dashed", ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(t0..t1, s0..s1.max(6.0))
        .map_err(|x| e(&x))?;
    c.configure_mesh().x_desc("t (s)").draw().map_err(|x| e(&x))?;
    match &sep {
        Some(s) => {
            c.draw_series(LineSeries::new(finite(thin(s, N)), BLACK.stroke_width(2)))
                .map_err(|x| e(&x))?;
            c.draw_series(DashedLineSeries::new([(t0, 5.0), (t1, 5.0)], 8, 6, RED.stroke_width(1)))
                .map_err(|x| e(&x))?;
        }
        None => {
            let msg = if logs.len() < 2 {
                "one airframe"
            } else {
                "logs on different time grids"
            };
            c.draw_series(std::iter::once(Text::new(msg, (t0, s1 * 0.5), ("sans-serif", 20))))
                .map_err(|x| e(&x))?;
        }
    }

    // Attitude and commands of the focus airframe.
    let att: Vec<(&str, Vec<(f64, f64)>)> = ["φ", "θ", "ψ"]
        .iter()
        .enumerate()
        .map(|(k, n)| (*n, f.t_s.iter().zip(&f.att_rad).map(|(t, a)| (*t, a[k])).collect()))
        .collect();
    labelled_panel(&areas[4], &format!("attitude (rad), airframe {focus}"), (t0, t1), &att).map_err(|x| e(&x))?;
    let cmd: Vec<(&str, Vec<(f64, f64)>)> = ["col", "lon", "lat", "ped"]
        .iter()
        .enumerate()
        .map(|(k, n)| (*n, f.t_s.iter().zip(&f.cmd_rad).map(|(t, a)| (*t, a[k])).collect()))
        .collect();
    labelled_panel(&areas[5], &format!("commands (rad), airframe {focus}"), (t0, t1), &cmd).map_err(|x| e(&x))?;
    root.present().map_err(|x| e(&x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::record::{FlightRecord, CSV_HEADER};

    fn rec(airframe: u32, t_s: f64, p: [f64; 3], r: [f64; 3]) -> FlightRecord {
        FlightRecord {
            t_s,
            airframe,
            p_ned_m: p,
            ref_p_ned_m: r,
            theta_rad: [0.1, -0.2, 0.3],
            u_cmd_rad: [0.01, 0.02, -0.03, 0.04],
            ..FlightRecord::default()
        }
    }

    /// Writes `recs` as the stack's and sim's CSV sinks do (header, one `write_csv` line each).
    fn write(path: &Path, recs: &[FlightRecord]) {
        let mut b = format!("{CSV_HEADER}\n").into_bytes();
        for r in recs {
            r.write_csv(&mut b).unwrap();
        }
        std::fs::write(path, b).unwrap();
    }

    #[test]
    fn run_folder_logs_in_the_flight_record_schema_are_read_by_column_name() {
        assert_eq!(airframe_of("ap3.csv"), Some(3));
        assert_eq!(airframe_of("ap12.csv"), Some(12));
        assert_eq!(airframe_of("plant.csv"), None);
        assert_eq!(airframe_of("ap3-summary.json"), None);
        assert_eq!(airframe_of("airframe-3.csv"), None, "the old sim schema is gone");
        let dir = std::env::temp_dir().join(format!("flight-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        // Airframe 0 is off its reference by 0.1 µm along north: below the positions' 6 decimals,
        // kept by err_m's 9. Airframe 1 has an unknown attitude in its second row.
        write(
            &dir.join("ap0.csv"),
            &[
                rec(0, 0.0, [1e-7, 0.0, 0.0], [0.0; 3]),
                rec(0, 0.1, [1.0, 0.0, 0.0], [0.0; 3]),
            ],
        );
        let mut unknown = rec(1, 0.1, [0.0, 10.0, -4.0], [0.0, 10.0, 0.0]);
        unknown.theta_rad = [f64::NAN; 3];
        write(
            &dir.join("ap1.csv"),
            &[rec(1, 0.0, [0.0, 13.0, 0.0], [0.0, 10.0, 0.0]), unknown],
        );
        std::fs::write(dir.join("plant.csv"), "not a log of one airframe").unwrap();
        let logs = read_dir(&dir).unwrap();
        assert_eq!(logs.len(), 2);
        assert_eq!((logs[0].airframe, logs[1].airframe), (0, 1));
        assert_eq!(logs[0].t_s, vec![0.0, 0.1]);
        assert_eq!(logs[0].p_ned[0], [0.0; 3], "6 decimals");
        assert_eq!(logs[0].err_m, vec![1e-7, 1.0]);
        assert_eq!(logs[1].err_m, vec![3.0, 4.0]);
        assert_eq!(logs[1].ref_ned[1], [0.0, 10.0, 0.0]);
        assert_eq!(logs[1].att_rad[0], [0.1, -0.2, 0.3]);
        assert!(
            logs[1].att_rad[1].iter().all(|v| v.is_nan()),
            "an empty field is unknown"
        );
        assert_eq!(logs[1].cmd_rad[0], [0.01, 0.02, -0.03, 0.04]);
        assert_eq!(
            min_separation(&logs).unwrap(),
            vec![(0.0, 13.0), (0.1, (1.0f64 + 100.0 + 16.0).sqrt())]
        );
        let png = dir.join("flight.png");
        draw(&logs, 1, &png).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 10_000);

        std::fs::write(dir.join("ap1.csv"), "t_s,n_m\n0,1\n").unwrap();
        let e = read_dir(&dir).unwrap_err().to_string();
        assert!(e.contains("ap1.csv") && e.contains("err_m"), "{e}");
        std::fs::write(dir.join("ap1.csv"), format!("{CSV_HEADER}\n0.0,1,2\n")).unwrap();
        let e = read_dir(&dir).unwrap_err().to_string();
        assert!(
            e.contains("ap1.csv") && e.contains("line 2") && e.contains("3 fields"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).ok();
        let e = read_dir(&dir).unwrap_err().to_string();
        assert!(e.contains("flight-plot-"), "{e}");
    }
}
