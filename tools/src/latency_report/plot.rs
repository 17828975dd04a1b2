//! The PNG percentile plot: the standard HdrHistogram "percentile spectrum" (value against
//! 1/(1-q) on log axes), so that the tail up to p99.99 is as readable as the median, with the
//! stack's curves beside the same-run baselines.

use super::run_dir::{RunData, Source};
use hdrhistogram::Histogram;
use ipc_types::latency::MetricId;
use plotters::prelude::*;
use std::fmt;
use std::path::{Path, PathBuf};

/// Why the plot was not drawn.
#[derive(Debug)]
pub struct PlotError {
    pub path: PathBuf,
    pub message: String,
}

impl fmt::Display for PlotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: plot not drawn: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for PlotError {}

/// One curve: a label and its histogram.
struct Curve {
    label: String,
    hist: Histogram<u64>,
}

/// The points of a percentile spectrum: `(1/(1-q), value µs)` from the median up to the
/// largest quantile the count supports, then the maximum.
fn spectrum(h: &Histogram<u64>) -> Vec<(f64, f64)> {
    let top = (h.len() as f64).clamp(1.0, 1e5);
    let mut pts: Vec<(f64, f64)> = (0..=100)
        .map(|i| 10f64.powf(i as f64 * 5.0 / 100.0))
        .take_while(|x| *x <= top)
        .map(|x| (x, h.value_at_quantile(1.0 - 1.0 / x).max(100) as f64 / 1e3))
        .collect();
    pts.push((top, h.max().max(100) as f64 / 1e3));
    pts
}

fn pct_label(x: f64) -> String {
    let p = 100.0 - 100.0 / x;
    if p < 99.0 {
        format!("{p:.0}%")
    } else {
        // 99%, 99.9%, 99.99%: as many decimals as nines.
        let decimals = ((1.0 / (1.0 - p / 100.0)).log10().round() as usize).saturating_sub(2);
        format!("{p:.decimals$}%")
    }
}

fn panels(data: &RunData) -> Vec<(&'static str, Vec<Curve>)> {
    let ap = |s: &Source| matches!(s, Source::Autopilot(_));
    let curve = |label: &str, metric: MetricId, pick: &dyn Fn(&Source) -> bool| {
        data.merged(metric.name(), pick)
            .filter(|h| !h.is_empty())
            .map(|hist| Curve {
                label: label.into(),
                hist,
            })
    };
    let wake = [
        curve("autopilots: attitude wake", MetricId::WakeLateness, &ap),
        curve("plant wake", MetricId::PlantWakeLateness, &|s| *s == Source::Plant),
        curve("baseline-periodic", MetricId::WakeLateness, &|s| {
            *s == Source::BaselinePeriodic
        }),
        curve("baseline-periodic during the flight", MetricId::WakeLateness, &|s| {
            *s == Source::BaselineInFlight
        }),
        curve("cyclictest", MetricId::WakeLateness, &|s| *s == Source::Cyclictest),
    ];
    let s2a = [
        curve("stack (iceoryx2)", MetricId::SenseToActuate, &|s| s.is_stack()),
        curve("UDP loopback baseline", MetricId::SenseToActuate, &|s| {
            *s == Source::BaselineUdp
        }),
    ];
    let compute = [
        curve("inner step", MetricId::InnerCompute, &ap),
        curve("outer step", MetricId::OuterCompute, &ap),
        curve("plant step", MetricId::PlantStep, &|s| *s == Source::Plant),
    ];
    let age = [curve("state age at read", MetricId::StateAge, &ap)];
    vec![
        ("wake-up lateness", wake.into_iter().flatten().collect()),
        ("sense to actuate", s2a.into_iter().flatten().collect()),
        ("compute time", compute.into_iter().flatten().collect()),
        ("state age (publish to read)", age.into_iter().flatten().collect()),
    ]
}

/// Draws the 2×2 percentile plot of a run into `path` (PNG).
pub fn draw(data: &RunData, path: &Path) -> Result<(), PlotError> {
    let err = |e: &dyn fmt::Display| PlotError {
        path: path.to_path_buf(),
        message: e.to_string(),
    };
    let root = BitMapBackend::new(path, (1600, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let colors = [RED, BLUE, RGBColor(0, 150, 0), MAGENTA, BLACK];
    for (area, (title, curves)) in root.split_evenly((2, 2)).iter().zip(panels(data)) {
        let y_max = curves.iter().map(|c| c.hist.max() as f64 / 1e3).fold(1.0, f64::max) * 2.0;
        let mut chart = ChartBuilder::on(area)
            .caption(title, ("sans-serif", 24))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(70)
            .build_cartesian_2d((1f64..1.2e5).log_scale(), (0.1f64..y_max).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("percentile")
            .y_desc("µs")
            .x_label_formatter(&|x| pct_label(*x))
            .y_label_formatter(&|y| format!("{y}"))
            .draw()
            .map_err(|e| err(&e))?;
        if curves.is_empty() {
            chart
                .draw_series(std::iter::once(Text::new(
                    "no data in this run",
                    (10.0, 1.0),
                    ("sans-serif", 20),
                )))
                .map_err(|e| err(&e))?;
            continue;
        }
        for (i, c) in curves.iter().enumerate() {
            let color = colors[i % colors.len()];
            let label = format!("{} (n={})", c.label, c.hist.len());
            chart
                .draw_series(LineSeries::new(spectrum(&c.hist), color.stroke_width(2)))
                .map_err(|e| err(&e))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_labels() {
        assert_eq!(pct_label(2.0), "50%");
        assert_eq!(pct_label(10.0), "90%");
        assert_eq!(pct_label(100.0), "99%");
        assert_eq!(pct_label(1000.0), "99.9%");
        assert_eq!(pct_label(10000.0), "99.99%");
    }

    #[test]
    fn spectrum_is_monotonic_and_ends_at_the_max() {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for v in 1..=5000u64 {
            h.record(v * 997).unwrap();
        }
        let pts = spectrum(&h);
        assert!(pts.windows(2).all(|w| w[0].0 <= w[1].0 && w[0].1 <= w[1].1));
        assert_eq!(pts.last().unwrap().0, 5000.0);
        assert_eq!(pts.last().unwrap().1, h.max() as f64 / 1e3);
    }
}
