//! The run summary of `tools/run.sh`: reads what the processes of one run wrote into its output folder
//! (`plant-summary.json`, `ap<I>-summary.json`, `processes.tsv`, `latency-verdict.txt`, and the status
//! monitor's `health.json` when there is one) and composes
//! `summary.json` and the printed summary.
//!
//! `processes.tsv` (written by run.sh) has one line per process it started:
//! `name<TAB>pid<TAB>core<TAB>peak_rss_kib<TAB>last_rss_kib<TAB>exit_status`.

use serde_json::{json, Value};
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

/// One process of the run, as run.sh measured it.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessRow {
    pub name: String,
    pub pid: u32,
    pub core: String,
    pub peak_rss_kib: u64,
    pub last_rss_kib: u64,
    pub exit_status: String,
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
        if f.len() != 6 {
            return Err(bad("expected 6 tab-separated fields"));
        }
        rows.push(ProcessRow {
            name: f[0].to_string(),
            pid: f[1].parse().map_err(|_| bad("pid is not a number"))?,
            core: f[2].to_string(),
            peak_rss_kib: f[3].parse().map_err(|_| bad("peak_rss_kib is not a number"))?,
            last_rss_kib: f[4].parse().map_err(|_| bad("last_rss_kib is not a number"))?,
            exit_status: f[5].to_string(),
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

/// Builds `summary.json`'s content from the run folder `dir`.
pub fn summarize(dir: &Path, reach_tol_m: f64) -> Result<Value, SummaryError> {
    let plant_path = dir.join("plant-summary.json");
    let plant = read_json(&plant_path)?;
    // The status monitor's report, when the run had one (`null` otherwise).
    let health_path = dir.join("health.json");
    let health = if health_path.exists() {
        read_json(&health_path)?
    } else {
        Value::Null
    };
    let field = |k: &str| {
        plant.get(k).cloned().ok_or_else(|| SummaryError::Format {
            path: plant_path.clone(),
            message: format!("missing field `{k}`"),
        })
    };
    let final_err = field("final_pos_err_m")?;
    let errs: Vec<f64> = final_err
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_f64()).collect())
        .unwrap_or_default();
    let n = errs.len();
    let mut autopilots = Vec::new();
    for i in 0..n {
        let p = dir.join(format!("ap{i}-summary.json"));
        if p.exists() {
            autopilots.push(read_json(&p)?);
        } else {
            autopilots.push(json!({ "airframe": i, "missing": p.display().to_string() }));
        }
    }
    let procs_path = dir.join("processes.tsv");
    let procs = if procs_path.exists() {
        parse_processes(&read(&procs_path)?, &procs_path)?
    } else {
        Vec::new()
    };
    // The verdict: latency-report's latency.json when there is one, else run.sh's one-line note.
    let lat_path = dir.join("latency.json");
    let verdict_path = dir.join("latency-verdict.txt");
    let (verdict, verdict_checks) = if lat_path.exists() {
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
        (format!("{overall}: {}", checks.join("; ")), v["checks"].clone())
    } else if verdict_path.exists() {
        (read(&verdict_path)?.trim().to_string(), Value::Null)
    } else {
        ("not measured".to_string(), Value::Null)
    };
    // `left-behind.tsv` (run.sh): processes still running and iceoryx2 services still registered after
    // the stop.
    let left_path = dir.join("left-behind.tsv");
    let mut left = json!({});
    if left_path.exists() {
        for line in read(&left_path)?.lines() {
            if let Some((k, v)) = line.split_once('\t') {
                let n: u64 = v.trim().parse().map_err(|_| SummaryError::Format {
                    path: left_path.clone(),
                    message: format!("`{line}`: count is not a number"),
                })?;
                left[k] = json!(n);
            }
        }
    }
    let min_sep = field("min_separation_m")?.as_f64().unwrap_or(f64::NAN);
    let dead = field("dead_autopilots")?;
    let dead_count = dead.as_array().map(|a| a.len()).unwrap_or(0);
    let max_err = errs.iter().cloned().fold(0.0, f64::max);
    let state_gaps: u64 = autopilots
        .iter()
        .filter_map(|a| a.get("state_seq_missing").and_then(|v| v.as_u64()))
        .sum();
    let cmd_gaps: u64 = plant["cmd_seq_missing"]
        .as_array()
        .map(|a| a.iter().filter_map(|v| v.as_u64()).sum())
        .unwrap_or(0);
    // The stack's memory: a baseline that ran beside the flight is listed, not counted.
    let total_peak: u64 = procs
        .iter()
        .filter(|p| !p.name.starts_with("baseline"))
        .map(|p| p.peak_rss_kib)
        .sum();
    let mut reports = vec![
        dir.join("plant-summary.json"),
        dir.join("plant.csv"),
        dir.join("plant.hlog"),
    ];
    for i in 0..n {
        reports.push(dir.join(format!("ap{i}.csv")));
        reports.push(dir.join(format!("autopilot-{i}.hlog")));
    }
    reports.push(dir.join("latency-report.txt"));
    reports.push(dir.join("latency.json"));
    reports.push(dir.join("latency.png"));
    reports.push(dir.join("health.json"));
    let reports: Vec<String> = reports
        .into_iter()
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    Ok(json!({
        "mode": plant["mode"],
        "rt_plant": plant["rt"],
        "planned_tf_s": field("planned_tf_s")?,
        "final_pos_err_m": final_err,
        "max_final_pos_err_m": max_err,
        "all_reached": dead_count == 0 && max_err <= reach_tol_m,
        "reach_tol_m": reach_tol_m,
        "formation_reached_at_s": plant["formation_reached_at_s"],
        "end_reason": plant["end_reason"],
        "plant_time_s": plant["plant_time_s"],
        "wall_time_s": plant["wall_time_s"],
        "min_separation_m": min_sep,
        "min_separation_pair": plant["min_separation_pair"],
        "plant_deadline_misses": plant["deadline_misses"],
        "autopilot_deadline_misses": autopilots.iter().map(|a| a.get("deadline_misses").cloned().unwrap_or(Value::Null)).collect::<Vec<_>>(),
        "state_seq_missing_total": state_gaps,
        "cmd_seq_missing_total": cmd_gaps,
        "dead_autopilots": dead,
        "processes": procs.iter().map(|p| json!({
            "name": p.name, "pid": p.pid, "core": p.core, "peak_rss_kib": p.peak_rss_kib,
            "last_rss_kib": p.last_rss_kib, "exit_status": p.exit_status,
        })).collect::<Vec<_>>(),
        "total_peak_rss_kib": total_peak,
        "left_behind": left,
        "latency_verdict": verdict,
        "latency_checks": verdict_checks,
        "reports": reports,
        "final_state_bits": plant["final_state_bits"],
        "health": health,
    }))
}

/// The printed summary.
pub fn text(s: &Value) -> String {
    let mut o = String::new();
    let f = |v: &Value| v.as_f64().map(|x| format!("{x:.3}")).unwrap_or_else(|| v.to_string());
    o += &format!("mode:                 {}\n", s["mode"].as_str().unwrap_or("?"));
    if let Some(rt) = s["rt_plant"].as_str() {
        o += &format!("plant real time:      {rt}\n");
    }
    o += &format!("planned t_f:          {} s\n", f(&s["planned_tf_s"]));
    o += &format!(
        "end:                  {} at plant time {} s (formation reached at {} s), {} s wall\n",
        s["end_reason"].as_str().unwrap_or("?"),
        f(&s["plant_time_s"]),
        f(&s["formation_reached_at_s"]),
        f(&s["wall_time_s"])
    );
    o += "final position error: ";
    if let Some(a) = s["final_pos_err_m"].as_array() {
        o += &a
            .iter()
            .enumerate()
            .map(|(i, v)| format!("{i}: {:.4}", v.as_f64().unwrap_or(f64::NAN)))
            .collect::<Vec<_>>()
            .join(", ");
    }
    o += &format!(
        " m (max {:.4} m, all within {} m: {})\n",
        s["max_final_pos_err_m"].as_f64().unwrap_or(f64::NAN),
        s["reach_tol_m"],
        s["all_reached"]
    );
    o += &format!(
        "minimum separation:   {} m (pair {})\n",
        f(&s["min_separation_m"]),
        s["min_separation_pair"]
    );
    o += &format!(
        "sequence gaps:        states {}, commands {}; dead autopilots: {}\n",
        s["state_seq_missing_total"],
        s["cmd_seq_missing_total"],
        s["dead_autopilots"].as_array().map(|a| a.len()).unwrap_or(0)
    );
    o += &format!(
        "latency verdict:      {}\n",
        s["latency_verdict"].as_str().unwrap_or("?")
    );
    if s["health"].is_object() {
        let h = &s["health"];
        let list = |v: &Value| {
            v.as_array()
                .filter(|a| !a.is_empty())
                .map(|a| {
                    a.iter()
                        .map(|x| x.to_string().trim_matches('"').to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_else(|| "none".to_string())
        };
        o += &format!(
            "health (heartbeats):  {} senders; degraded: {}; silences: {}; plant reported dead: {}\n",
            h["senders"].as_array().map(|a| a.len()).unwrap_or(0),
            list(&h["degraded"]),
            h["silences"],
            list(&h["dead_reported"])
        );
    }
    o += "processes (name pid core peak-RSS exit):\n";
    if let Some(a) = s["processes"].as_array() {
        for p in a {
            o += &format!(
                "  {:<12} {:>8} {:>4} {:>8} KiB  {}\n",
                p["name"].as_str().unwrap_or("?"),
                p["pid"],
                p["core"].as_str().unwrap_or("-"),
                p["peak_rss_kib"],
                p["exit_status"].as_str().unwrap_or("?")
            );
        }
    }
    o += &format!("  total peak RSS {} KiB\n", s["total_peak_rss_kib"]);
    o += &format!("left behind:          {}\n", s["left_behind"]);
    o += "reports:\n";
    if let Some(a) = s["reports"].as_array() {
        for r in a {
            o += &format!("  {}\n", r.as_str().unwrap_or("?"));
        }
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn processes_tsv_parses_and_names_bad_lines() {
        let p = Path::new("processes.tsv");
        let rows = parse_processes("plant\t42\t0\t5000\t4800\t0\nap0\t43\t1\t4000\t3900\t143\n", p).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1].name, "ap0");
        assert_eq!(rows[1].exit_status, "143");
        let e = parse_processes("plant\tx\t0\t1\t1\t0\n", p).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("pid"), "{e}");
    }

    #[test]
    fn summary_combines_the_run_folder() {
        let dir = std::env::temp_dir().join(format!("flight-summary-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("plant-summary.json"),
            r#"{"mode":"lockstep","planned_tf_s":26.1,"final_pos_err_m":[0.01,0.2],"min_separation_m":5.5,
               "min_separation_pair":[0,1],"dead_autopilots":[],"cmd_seq_missing":[0,0],"end_reason":"duration"}"#,
        )
        .unwrap();
        std::fs::write(dir.join("ap0-summary.json"), r#"{"state_seq_missing":0}"#).unwrap();
        std::fs::write(dir.join("ap1-summary.json"), r#"{"state_seq_missing":3}"#).unwrap();
        std::fs::write(
            dir.join("processes.tsv"),
            "plant\t1\t0\t100\t90\t0\nap0\t2\t1\t50\t40\t0\nbaseline-flight\t3\t1\t1000\t900\t0\n",
        )
        .unwrap();
        let s = summarize(&dir, 0.1).unwrap();
        assert_eq!(s["all_reached"], false, "0.2 m > 0.1 m");
        assert_eq!(s["state_seq_missing_total"], 3);
        assert_eq!(s["total_peak_rss_kib"], 150);
        assert_eq!(s["latency_verdict"], "not measured");
        assert!(text(&s).contains("minimum separation:   5.500 m"));
        // With latency-report's latency.json the verdict names every check.
        std::fs::write(
            dir.join("latency.json"),
            r#"{"verdict":{"overall":"fail","checks":[{"name":"wake_p99_ratio","status":"pass","value":0.5,"unit":"ratio"},
               {"name":"sense_to_actuate_p50","status":"unknown","value":null,"unit":"µs"}]}}"#,
        )
        .unwrap();
        let s = summarize(&dir, 0.1).unwrap();
        assert_eq!(
            s["latency_verdict"],
            "FAIL: wake_p99_ratio pass (0.5000 ratio); sense_to_actuate_p50 unknown"
        );
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(summarize(&dir, 0.1)
            .unwrap_err()
            .to_string()
            .contains("plant-summary.json"));
    }
}
