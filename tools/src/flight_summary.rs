//! The run summary of `tools/run.sh`: reads what the processes of one run wrote into its folder
//! (`plant-summary.json`, `ap<I>-summary.json`, `processes.tsv`, `left-behind.tsv`, `latency.json` or
//! `latency-verdict.txt`, the status monitor's `health.json`) into a typed
//! [`ipc_types::summary::RunSummary`] (`summary.json`) and the printed summary.
//!
//! Whatever is missing is said, not guessed: a run whose plant died has no `plant-summary.json`, and its
//! summary is made from the autopilots' summaries and `processes.tsv` (with `plant_summary_missing`
//! saying why); an interrupted run is marked so.
//!
//! `processes.tsv` (written by run.sh) has one line per process it started:
//! `name<TAB>pid<TAB>core<TAB>peak_rss_kib<TAB>last_rss_kib<TAB>exit_status<TAB>stopped_by_run_sh`.

use ipc_types::summary::{
    self, AirframeRow, AutopilotSummary, LeftBehind, PlantSummary, ProcessRow, RunSummary, SummaryFileError,
};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Why the summary could not be made.
#[derive(Debug)]
pub enum SummaryError {
    /// A file could not be read or written.
    Io { path: PathBuf, source: std::io::Error },
    /// A file is not what the processes write (the message names the field or line).
    Format { path: PathBuf, message: String },
}

impl std::fmt::Display for SummaryError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Format { path, message } => write!(f, "{}: {message}", path.display()),
        }
    }
}

impl std::error::Error for SummaryError {}

impl From<SummaryFileError> for SummaryError {
    fn from(e: SummaryFileError) -> Self {
        match e {
            SummaryFileError::Io { path, source } => Self::Io { path, source },
            SummaryFileError::Format { path, message } => Self::Format { path, message },
        }
    }
}

/// The name of a signal, for people (`SIGKILL`).
pub fn signal_name(sig: u32) -> &'static str {
    match sig {
        1 => "SIGHUP",
        2 => "SIGINT",
        3 => "SIGQUIT",
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        13 => "SIGPIPE",
        15 => "SIGTERM",
        _ => "signal",
    }
}

/// How a process with the shell's exit status `status` ended, in words.
pub fn how_it_ended(status: u32) -> String {
    if status > 128 && status < 128 + 65 {
        format!("killed by signal {} ({})", status - 128, signal_name(status - 128))
    } else {
        format!("exit {status}")
    }
}

/// Parses `processes.tsv`.
pub fn parse_processes(text: &str, path: &Path) -> Result<Vec<ProcessRow>, SummaryError> {
    let mut rows = Vec::new();
    for (ln, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split('\t').collect();
        let bad = |what: &str| SummaryError::Format {
            path: path.into(),
            message: format!("line {}: {what}: `{line}`", ln + 1),
        };
        if f.len() != 7 {
            return Err(bad("expected 7 tab-separated fields"));
        }
        let exit_status: u32 = f[5].parse().map_err(|_| bad("exit_status is not a number"))?;
        let stopped = match f[6] {
            "1" => true,
            "0" => false,
            _ => return Err(bad("stopped_by_run_sh is not 0 or 1")),
        };
        rows.push(ProcessRow {
            name: f[0].to_string(),
            pid: f[1].parse().map_err(|_| bad("pid is not a number"))?,
            core: f[2].to_string(),
            peak_rss_kib: f[3].parse().map_err(|_| bad("peak_rss_kib is not a number"))?,
            last_rss_kib: f[4].parse().map_err(|_| bad("last_rss_kib is not a number"))?,
            exit_status,
            how: how_it_ended(exit_status),
            // A process run.sh stopped may exit 0 (it handled the signal) or by the signal; one that
            // ended otherwise with a non-zero status died.
            died: exit_status != 0 && !stopped,
        });
    }
    Ok(rows)
}

fn read(path: &Path) -> Result<String, SummaryError> {
    std::fs::read_to_string(path).map_err(|source| SummaryError::Io {
        path: path.into(),
        source,
    })
}

fn read_json(path: &Path) -> Result<Value, SummaryError> {
    serde_json::from_str(&read(path)?).map_err(|e| SummaryError::Format {
        path: path.into(),
        message: e.to_string(),
    })
}

/// The latency verdict: latency-report's `latency.json` when there is one, else run.sh's one-line note.
fn latency_verdict(dir: &Path) -> Result<(String, Value), SummaryError> {
    let lat_path = dir.join("latency.json");
    let verdict_path = dir.join("latency-verdict.txt");
    if lat_path.exists() {
        let l = read_json(&lat_path)?;
        let v = &l["verdict"];
        let name = |c: &Value, k: &str| c[k].as_str().unwrap_or("?").to_string();
        let checks: Vec<String> = v["checks"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|c| match c["value"].as_f64() {
                        Some(x) => format!("{} {} ({x:.4} {})", name(c, "name"), name(c, "status"), name(c, "unit")),
                        None => format!("{} {}", name(c, "name"), name(c, "status")),
                    })
                    .collect()
            })
            .unwrap_or_default();
        let overall = v["overall"].as_str().unwrap_or("?").to_uppercase();
        Ok((format!("{overall}: {}", checks.join("; ")), v["checks"].clone()))
    } else if verdict_path.exists() {
        Ok((read(&verdict_path)?.trim().to_string(), Value::Null))
    } else {
        Ok(("not measured".to_string(), Value::Null))
    }
}

/// `left-behind.tsv` (run.sh): processes still running and iceoryx2 services still registered.
fn left_behind(dir: &Path) -> Result<LeftBehind, SummaryError> {
    let path = dir.join("left-behind.tsv");
    let mut left = LeftBehind::default();
    if !path.exists() {
        return Ok(left);
    }
    for line in read(&path)?.lines() {
        let Some((k, v)) = line.split_once('\t') else { continue };
        let n: u64 = v.trim().parse().map_err(|_| SummaryError::Format {
            path: path.clone(),
            message: format!("`{line}`: count is not a number"),
        })?;
        match k {
            "processes" => left.processes = n,
            "services" => left.services = n,
            _ => {}
        }
    }
    Ok(left)
}

/// Builds the run summary from the run folder `dir`. `interrupted`: run.sh stopped the run on
/// SIGINT/SIGTERM.
pub fn summarize(dir: &Path, reach_tol_m: f64, interrupted: bool) -> Result<RunSummary, SummaryError> {
    let plant_path = dir.join("plant-summary.json");
    let (plant, plant_missing): (Option<PlantSummary>, Option<String>) = if plant_path.exists() {
        (Some(summary::read(&plant_path)?), None)
    } else {
        (
            None,
            Some(format!(
                "{}: not written (the plant did not end its run)",
                plant_path.display()
            )),
        )
    };
    let health_path = dir.join("health.json");
    let health = if health_path.exists() {
        read_json(&health_path)?
    } else {
        Value::Null
    };
    let procs_path = dir.join("processes.tsv");
    let procs = if procs_path.exists() {
        parse_processes(&read(&procs_path)?, &procs_path)?
    } else {
        Vec::new()
    };
    // The airframes: the plant's count, else the autopilot summaries there are.
    let n = match &plant {
        Some(p) => p.airframes,
        None => (0..)
            .take_while(|i| dir.join(format!("ap{i}-summary.json")).exists())
            .count(),
    };
    let mut aps: Vec<Option<AutopilotSummary>> = Vec::with_capacity(n);
    for i in 0..n {
        let p = dir.join(format!("ap{i}-summary.json"));
        aps.push(if p.exists() { Some(summary::read(&p)?) } else { None });
    }
    let airframes: Vec<AirframeRow> = (0..n)
        .map(|i| {
            let a = aps[i].as_ref();
            AirframeRow {
                airframe: i,
                final_pos_err_m: plant
                    .as_ref()
                    .and_then(|p| p.final_pos_err_m.get(i).copied().filter(|e| e.is_finite()))
                    .or_else(|| a.and_then(|a| a.final_pos_err_m)),
                tracking: a.map(|a| a.tracking),
                autopilot_end: a.map(|a| a.end_reason),
                degraded_steps: a.map(|a| a.degraded_steps),
                state_seq_missing: a.map(|a| a.state_seq_missing),
                cmds_received: plant.as_ref().and_then(|p| p.cmds_received.get(i).copied()),
            }
        })
        .collect();
    let finals: Vec<f64> = airframes.iter().filter_map(|a| a.final_pos_err_m).collect();
    let max_final = (finals.len() == n && n > 0).then(|| finals.iter().cloned().fold(0.0, f64::max));
    let worst = airframes
        .iter()
        .filter_map(|a| a.tracking.map(|t| (t.max_pos_err_m, a.airframe)))
        .max_by(|x, y| x.0.total_cmp(&y.0));
    let dead = plant.as_ref().map(|p| p.dead_autopilots.clone()).unwrap_or_default();
    let (verdict, checks) = latency_verdict(dir)?;
    let total_peak = procs
        .iter()
        .filter(|p| !p.name.starts_with("baseline"))
        .map(|p| p.peak_rss_kib)
        .sum();
    let mut files = vec![dir.join("summary.json"), dir.join("report").join("report.md")];
    files.extend(["latency-report.txt", "latency.png"].iter().map(|f| dir.join(f)));
    files.retain(|p| p.exists() || p.ends_with("summary.json"));
    if n > 0 && dir.join("ap0.ulg").exists() {
        files.push(dir.join("ap<I>.ulg"));
    }
    Ok(RunSummary {
        mode: plant
            .as_ref()
            .map(|p| p.mode)
            .or_else(|| aps.iter().flatten().map(|a| a.mode).next()),
        interrupted,
        plant_summary_missing: plant_missing,
        planned_tf_s: plant.as_ref().map(|p| p.planned_tf_s),
        end_reason: plant.as_ref().map(|p| p.end_reason),
        plant_time_s: plant.as_ref().map(|p| p.plant_time_s),
        wall_time_s: plant.as_ref().map(|p| p.wall_time_s),
        formation_reached_at_s: plant.as_ref().and_then(|p| p.formation_reached_at_s),
        all_reached: dead.is_empty() && matches!(max_final, Some(m) if m <= reach_tol_m),
        max_final_pos_err_m: max_final,
        max_tracking_err_m: worst.map(|w| w.0),
        max_tracking_airframe: worst.map(|w| w.1),
        airframes,
        reach_tol_m,
        min_separation_m: plant.as_ref().and_then(|p| p.min_separation_m),
        min_separation_pair: plant.as_ref().and_then(|p| p.min_separation_pair),
        plant_deadline_misses: plant.as_ref().map(|p| p.deadline_misses),
        autopilot_deadline_misses: aps.iter().map(|a| a.as_ref().map(|a| a.deadline_misses)).collect(),
        state_seq_missing_total: aps.iter().flatten().map(|a| a.state_seq_missing).sum(),
        cmd_seq_missing_total: plant.as_ref().map_or(0, |p| p.cmd_seq_missing.iter().sum()),
        dead_autopilots: dead,
        died: procs
            .iter()
            .filter(|p| p.died)
            .map(|p| format!("{} (pid {}): {}", p.name, p.pid, p.how))
            .collect(),
        processes: procs,
        total_peak_rss_kib: total_peak,
        left_behind: left_behind(dir)?,
        latency_verdict: verdict,
        latency_checks: checks,
        rt_plant: plant.as_ref().map(|p| p.rt.clone()),
        final_state_bits: plant.as_ref().map(|p| p.final_state_bits.clone()).unwrap_or_default(),
        health,
        files,
    })
}

/// A length in a unit that shows it: m, mm or µm.
pub fn length(m: f64) -> String {
    let a = m.abs();
    if !m.is_finite() {
        format!("{m}")
    } else if a >= 1.0 {
        format!("{m:.3} m")
    } else if a >= 1e-3 {
        format!("{:.2} mm", m * 1e3)
    } else {
        format!("{:.1} µm", m * 1e6)
    }
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "-".into())
}

/// The printed summary.
pub fn text(s: &RunSummary) -> String {
    let mut o = String::new();
    let secs = |v: Option<f64>| opt(v, |x| format!("{x:.3} s"));
    let mode = s.mode.map(|m| m.name()).unwrap_or("?");
    o += &format!(
        "mode:                 {mode}{}\n",
        if s.interrupted {
            " (INTERRUPTED: figures up to the stop)"
        } else {
            ""
        }
    );
    if let Some(why) = &s.plant_summary_missing {
        o += &format!("plant:                {why}\n");
    }
    for d in &s.died {
        o += &format!("died:                 {d}\n");
    }
    o += &format!("planned t_f:          {}\n", secs(s.planned_tf_s));
    if let Some(end) = s.end_reason {
        o += &format!(
            "end:                  {} at plant time {} (formation reached at {}), {} wall\n",
            serde_json::to_value(end)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default(),
            secs(s.plant_time_s),
            secs(s.formation_reached_at_s),
            secs(s.wall_time_s)
        );
    }
    o += "final position error: ";
    o += &s
        .airframes
        .iter()
        .map(|a| format!("{}: {}", a.airframe, opt(a.final_pos_err_m, length)))
        .collect::<Vec<_>>()
        .join(", ");
    o += &format!(
        " (max {}, all within {}: {})\n",
        opt(s.max_final_pos_err_m, length),
        length(s.reach_tol_m),
        s.all_reached
    );
    o += "tracking (whole flight, max / rms, at):\n";
    for a in &s.airframes {
        if let Some(t) = a.tracking {
            o += &format!(
                "  {:>2}: {} / {} at {:.2} s\n",
                a.airframe,
                length(t.max_pos_err_m),
                length(t.rms_pos_err_m),
                t.max_pos_err_t_s
            );
        }
    }
    o += &format!(
        "minimum separation:   {} (pair {})\n",
        opt(s.min_separation_m, length),
        s.min_separation_pair
            .map(|p| format!("{}-{}", p[0], p[1]))
            .unwrap_or_else(|| "-".into())
    );
    o += &format!(
        "sequence gaps:        states {}, commands {}; dead autopilots: {}\n",
        s.state_seq_missing_total,
        s.cmd_seq_missing_total,
        s.dead_autopilots.len()
    );
    o += &format!("latency verdict:      {}\n", s.latency_verdict);
    if s.health.is_object() {
        let h = &s.health;
        o += &format!(
            "health (heartbeats):  {} senders; degraded: {}; silences: {}\n",
            h["senders"].as_array().map(|a| a.len()).unwrap_or(0),
            h["degraded"].as_array().map(|a| a.len()).unwrap_or(0),
            h["silences"]
        );
    }
    o += &format!(
        "processes:            {} (total peak RSS {:.1} MiB); left behind: {} processes, {} services\n",
        s.processes.len(),
        s.total_peak_rss_kib as f64 / 1024.0,
        s.left_behind.processes,
        s.left_behind.services
    );
    o += "open first:\n";
    for f in &s.files {
        o += &format!("  {}\n", f.display());
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn processes_tsv_parses_says_how_they_ended_and_names_bad_lines() {
        let p = Path::new("processes.tsv");
        let rows = parse_processes(
            "plant\t42\t0\t5000\t4800\t137\t0\nap0\t43\t1\t4000\t3900\t0\t0\nplanner\t44\t0\t10\t9\t143\t1\n",
            p,
        )
        .unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].how, "killed by signal 9 (SIGKILL)");
        assert!(
            rows[0].died && !rows[1].died && !rows[2].died,
            "run.sh's own SIGTERM is not a death"
        );
        let e = parse_processes("plant\tx\t0\t1\t1\t0\t0\n", p).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("pid"), "{e}");
    }

    #[test]
    fn lengths_are_shown_in_a_unit_that_shows_them() {
        assert_eq!(length(1.2e-5), "12.0 µm");
        assert_eq!(length(0.0042), "4.20 mm");
        assert_eq!(length(9.4244), "9.424 m");
    }
}
