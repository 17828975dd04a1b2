//! The report's PNG figures (plotters, as `plot-flight` and `latency-report` draw theirs).
//!
//! | file | figure |
//! |---|---|
//! | `fig04_desired_x.png` .. `fig06_desired_z.png` | desired x, y, z (the references) against time, all airframes (paper figures 4-6) |
//! | `fig07_trajectories_3d.png` | flown trajectories in 3-D, north / east / altitude (figure 7) |
//! | `fig08_error_x.png` .. `fig10_error_z.png` | position error ē_P = P_d − P per axis: whole flight, and after the transient (figures 8-10) |
//! | `fig11_error_phi.png` .. `fig13_error_psi.png` | attitude error Θ_d − Θ per axis, the same two panels (figures 11-13) |
//! | `commands.png` | the four commands demanded (before saturation) against their limits |
//! | `separation.png` | minimum distance between any two airframes against time |
//!
//! Series are drawn through a min/max envelope of at most 2000 buckets, so peaks survive the
//! thinning of 1 kHz series.

use super::error::ReportError;
use super::flight::Flight;
use super::separation::Separation;
use crate::plot_style::{palette, range};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// File names of the figures, in the order [`draw_all`] writes them.
pub const FILES: [&str; 12] = [
    "fig04_desired_x.png",
    "fig05_desired_y.png",
    "fig06_desired_z.png",
    "fig07_trajectories_3d.png",
    "fig08_error_x.png",
    "fig09_error_y.png",
    "fig10_error_z.png",
    "fig11_error_phi.png",
    "fig12_error_theta.png",
    "fig13_error_psi.png",
    "commands.png",
    "separation.png",
];

const BUCKETS: usize = 2000;

/// The min and max of each of at most `buckets` time buckets, in time order (keeps the peaks).
pub fn envelope(pts: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    let per = pts.len().div_ceil(buckets.max(1)).max(1);
    if per <= 2 {
        return pts.to_vec();
    }
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in pts.chunks(per) {
        let lo = chunk
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let hi = chunk
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let (Some(lo), Some(hi)) = (lo, hi) {
            if lo.0 <= hi.0 {
                out.extend([lo, hi]);
            } else {
                out.extend([hi, lo]);
            }
        }
    }
    out
}

/// An axis label: `0` for a rounding residue, plain decimals for spans of 0.1 and more, else
/// scientific.
fn tick(v: f64, span: f64) -> String {
    if v.abs() < span * 1e-6 {
        "0".into()
    } else if span >= 0.1 && v.abs() >= 1e-3 && v.abs() < 1e5 {
        let digits = (2.0 - span.log10().floor()).clamp(0.0, 4.0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.2e}")
    }
}

/// One named series of points.
struct Line {
    label: String,
    color: RGBColor,
    pts: Vec<(f64, f64)>,
}

/// A time panel of `lines`, with optional dashed horizontal `levels`.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    y_desc: &str,
    t: (f64, f64),
    lines: &[Line],
    levels: &[f64],
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (y0, y1) = range(
        lines
            .iter()
            .flat_map(|l| l.pts.iter().map(|p| p.1))
            .chain(levels.iter().copied()),
    );
    let mut c = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(t.0..t.1, y0..y1)?;
    c.configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .y_label_formatter(&|v| tick(*v, y1 - y0))
        .draw()?;
    for &v in levels {
        c.draw_series(DashedLineSeries::new([(t.0, v), (t.1, v)], 8, 6, RED.stroke_width(1)))?;
    }
    for l in lines {
        let col = l.color;
        c.draw_series(LineSeries::new(envelope(&l.pts, BUCKETS), col.stroke_width(1)))?
            .label(l.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
    }
    if lines.len() > 1 {
        c.configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type Drawn = Result<(), Box<dyn std::error::Error>>;

/// Draws one PNG `dir/name` of `size` with `draw`.
fn figure(dir: &Path, name: &str, size: (u32, u32), draw: impl FnOnce(&Area) -> Drawn) -> Result<PathBuf, ReportError> {
    let p = dir.join(name);
    let done = {
        let root = BitMapBackend::new(&p, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| e.into())
            .and_then(|_| draw(&root))
            .and_then(|_| root.present().map_err(|e| e.into()))
    };
    done.map_err(|e| ReportError::Draw {
        path: p.clone(),
        message: e.to_string(),
    })?;
    Ok(p)
}

fn lines_of(flights: &[Flight], f: impl Fn(&Flight) -> Vec<(f64, f64)>) -> Vec<Line> {
    flights
        .iter()
        .map(|fl| Line {
            label: format!("airframe {}", fl.airframe),
            color: palette(fl.airframe),
            pts: f(fl),
        })
        .collect()
}

/// Draws every figure of [`FILES`] into `dir`.
pub fn draw_all(
    dir: &Path,
    flights: &[Flight],
    sep: Option<&Separation>,
    transient_s: f64,
) -> Result<Vec<PathBuf>, ReportError> {
    let mut out = Vec::new();
    let t_end = flights.iter().map(|f| f.duration_s()).fold(0.0, f64::max).max(1e-3);
    let t_all = (0.0, t_end);
    let t_after = (transient_s.min(t_end * 0.99), t_end);

    // Figures 4-6: desired position per axis.
    for (k, axis) in ["x (north)", "y (east)", "z (down)"].iter().enumerate() {
        out.push(figure(dir, FILES[k], (1400, 800), |root| {
            let lines = lines_of(flights, |f| {
                f.t_outer_s.iter().zip(&f.ref_ned_m).map(|(t, r)| (*t, r[k])).collect()
            });
            panel(
                root,
                &format!("desired position {axis} (figure {})", 4 + k),
                "m",
                t_all,
                &lines,
                &[],
            )?;
            Ok(())
        })?);
    }

    // Figure 7: trajectories in 3-D (plotters' axes: x north, y altitude up, z east).
    out.push(figure(dir, FILES[3], (1400, 1100), |root| {
        let all = || flights.iter().flat_map(|f| f.p_ned_m.iter());
        let (n0, n1) = range(all().map(|q| q[0]));
        let (e0, e1) = range(all().map(|q| q[1]));
        let (a0, a1) = range(all().map(|q| -q[2]));
        let mut c = ChartBuilder::on(root)
            .caption("trajectories (figure 7): north, altitude, east (m)", ("sans-serif", 24))
            .margin(20)
            .build_cartesian_3d(n0..n1, a0..a1, e0..e1)?;
        c.with_projection(|mut pb| {
            pb.yaw = 0.6;
            pb.pitch = 0.35;
            pb.scale = 0.85;
            pb.into_matrix()
        });
        c.configure_axes()
            .light_grid_style(BLACK.mix(0.12))
            .max_light_lines(4)
            .label_style(("sans-serif", 16))
            .draw()?;
        for f in flights {
            let col = palette(f.airframe);
            let step = f.p_ned_m.len().div_ceil(3000).max(1);
            c.draw_series(LineSeries::new(
                f.p_ned_m.iter().step_by(step).map(|q| (q[0], -q[2], q[1])),
                col.stroke_width(2),
            ))?
            .label(format!("airframe {}", f.airframe))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2)));
            if let (Some(s), Some(e)) = (f.p_ned_m.first(), f.p_ned_m.last()) {
                c.draw_series([Circle::new((s[0], -s[2], s[1]), 4, col.filled())])?;
                c.draw_series([TriangleMarker::new((e[0], -e[2], e[1]), 6, col.filled())])?;
            }
        }
        c.configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })?);

    // Figures 8-13: position and attitude errors, whole flight and after the transient.
    let errors: [(&str, &str, usize, bool); 6] = [
        ("position error x (figure 8)", "m", 0, true),
        ("position error y (figure 9)", "m", 1, true),
        ("position error z (figure 10)", "m", 2, true),
        ("attitude error φ (figure 11)", "rad", 0, false),
        ("attitude error θ (figure 12)", "rad", 1, false),
        ("attitude error ψ (figure 13)", "rad", 2, false),
    ];
    for (n, &(caption, unit, k, pos)) in errors.iter().enumerate() {
        out.push(figure(dir, FILES[4 + n], (1400, 1100), |root| {
            let halves = root.split_evenly((2, 1));
            let series = |after: f64| {
                lines_of(flights, |f| {
                    let pick = |t: &f64| *t >= after;
                    if pos {
                        f.t_outer_s
                            .iter()
                            .zip(&f.e_p_m)
                            .filter(|(t, _)| pick(t))
                            .map(|(t, e)| (*t, e[k]))
                            .collect()
                    } else {
                        f.t_inner_s
                            .iter()
                            .zip(&f.att_err_rad)
                            .filter(|(t, _)| pick(t))
                            .map(|(t, e)| (*t, e[k]))
                            .collect()
                    }
                })
            };
            let whole = format!("{caption}, whole flight");
            panel(&halves[0], &whole, unit, t_all, &series(f64::NEG_INFINITY), &[])?;
            let late = format!("{caption}, t ≥ {:.1} s", t_after.0);
            panel(&halves[1], &late, unit, t_after, &series(t_after.0), &[])?;
            Ok(())
        })?);
    }

    // Commands against their limits.
    out.push(figure(dir, FILES[10], (1600, 1100), |root| {
        let areas = root.split_evenly((2, 2));
        let names = [
            "collective δcol",
            "longitudinal cyclic δlon",
            "lateral cyclic δlat",
            "pedal δped",
        ];
        for (c, name) in names.iter().enumerate() {
            let lim = flights.first().map_or(f64::NAN, |f| f.limits_rad[c]);
            let lines = lines_of(flights, |f| {
                f.t_inner_s.iter().zip(&f.demand_rad).map(|(t, u)| (*t, u[c])).collect()
            });
            let caption = format!("{name} demanded, limits ±{lim:.3} rad dashed");
            panel(&areas[c], &caption, "rad", t_all, &lines, &[-lim, lim])?;
        }
        Ok(())
    })?);

    // Minimum separation.
    out.push(figure(dir, FILES[11], (1400, 800), |root| {
        match sep {
            Some(s) => {
                let line = [Line {
                    label: "min over pairs".into(),
                    color: RGBColor(0, 0, 0),
                    pts: s.min_over_time.clone(),
                }];
                panel(root, "minimum distance between airframes", "m", t_all, &line, &[])?;
            }
            None => {
                root.draw(&Text::new(
                    "one airframe: no separation",
                    (500, 380),
                    ("sans-serif", 30),
                ))?;
            }
        }
        Ok(())
    })?);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_envelope_keeps_each_buckets_extremes_in_time_order() {
        let pts: Vec<(f64, f64)> = (0..1000)
            .map(|k| (k as f64, if k == 537 { 9.0 } else { (k % 7) as f64 }))
            .collect();
        let e = envelope(&pts, 10);
        assert_eq!(e.len(), 20);
        assert!(e.contains(&(537.0, 9.0)));
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(envelope(&pts[..15], 10), pts[..15].to_vec());
    }
}
