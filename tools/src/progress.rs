//! [`Progress`]: the one updating line `tools/run.sh` shows during a flight, made from the processes'
//! heartbeats (`heli/<prefix>/status`): plant time against the planned t_f, airframes arrived, the
//! worst tracking error so far and where, missed deadlines, and how many autopilots hold level.

use ipc_types::samples::{StatusMode, StatusSample, StatusSource};

/// The latest heartbeat values of a run.
#[derive(Debug, Clone)]
pub struct Progress {
    tf_s: f64,
    plant: Option<StatusSample>,
    autopilots: Vec<Option<StatusSample>>,
}

impl Progress {
    /// A run of `airframes` flying a plan of final time `tf_s`.
    pub fn new(airframes: usize, tf_s: f64) -> Self {
        Self {
            tf_s,
            plant: None,
            autopilots: vec![None; airframes],
        }
    }

    /// Takes a heartbeat.
    pub fn observe(&mut self, s: &StatusSample) {
        if s.source == StatusSource::Plant as u32 {
            self.plant = Some(*s);
        } else if s.source == StatusSource::Autopilot as u32 {
            if let Some(slot) = self.autopilots.get_mut(s.airframe as usize) {
                *slot = Some(*s);
            }
        }
    }

    /// The line: `t 12.3 / 33.3 s | arrived 4/10 | worst error 4.2 mm (airframe 8) | missed deadlines
    /// plant 0, autopilots 12 | level hold 0`.
    pub fn line(&self) -> String {
        let n = self.autopilots.len();
        let mut parts = Vec::new();
        match &self.plant {
            Some(p) => {
                parts.push(format!("t {:.1} / {:.1} s", p.sim_time_s, self.tf_s));
                parts.push(format!("arrived {}/{n}", p.count));
            }
            None => parts.push(format!("waiting for the plant (t_f {:.1} s)", self.tf_s)),
        }
        let worst = self
            .autopilots
            .iter()
            .enumerate()
            .filter_map(|(i, a)| a.map(|a| (a.metric_m, i)))
            .max_by(|x, y| x.0.total_cmp(&y.0));
        if let Some((e, i)) = worst {
            parts.push(format!(
                "worst error {} (airframe {i})",
                crate::flight_summary::length(e)
            ));
        }
        let ap_misses: u64 = self.autopilots.iter().flatten().map(|a| a.deadline_misses).sum();
        parts.push(format!(
            "missed deadlines plant {}, autopilots {ap_misses}",
            self.plant.map_or(0, |p| p.deadline_misses)
        ));
        let holding = self
            .autopilots
            .iter()
            .flatten()
            .filter(|a| a.mode == StatusMode::Degraded as u32)
            .count();
        parts.push(format!("level hold {holding}"));
        parts.join(" | ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_says_time_arrivals_worst_error_misses_and_holds() {
        let mut p = Progress::new(3, 33.3);
        assert!(p.line().starts_with("waiting for the plant"));
        p.observe(&StatusSample {
            source: StatusSource::Plant as u32,
            sim_time_s: 12.34,
            count: 1,
            deadline_misses: 2,
            ..StatusSample::default()
        });
        for (i, e, mode) in [(0, 0.001, StatusMode::Running), (2, 0.42, StatusMode::Degraded)] {
            p.observe(&StatusSample {
                source: StatusSource::Autopilot as u32,
                airframe: i,
                metric_m: e,
                deadline_misses: 5,
                mode: mode as u32,
                ..StatusSample::default()
            });
        }
        assert_eq!(
            p.line(),
            "t 12.3 / 33.3 s | arrived 1/3 | worst error 420.00 mm (airframe 2) | missed deadlines plant 2, autopilots 10 | level hold 1"
        );
    }
}
