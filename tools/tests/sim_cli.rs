//! The `sim` binary: JSON summary fields, and clear errors for bad options.

use std::process::Command;

fn sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sim")).args(args).output().unwrap()
}

#[test]
fn json_summary_has_the_documented_fields() {
    let out = sim(&["--case", "a", "--duration", "12", "--airframes", "2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for f in [
        "max_pos_err_m",
        "max_pos_err_t_s",
        "rms_pos_err_m",
        "final_pos_err_m",
        "after_transient",
        "settle_time_s",
        "max_att_err_rad",
        "max_tilt_deg",
        "peak_cmd",
        "cmd_reversals_per_s",
        "diverged",
        "min_separation_m",
    ] {
        assert!(v.get(f).is_some(), "missing {f} in {v}");
    }
    assert_eq!(v["peak_cmd"].as_array().unwrap().len(), 4);
    assert_eq!(v["max_att_err_rad"].as_array().unwrap().len(), 3);
    // The whole flight includes the 1.5 m initial offset; the t ≥ 10 s window does not.
    assert!(v["max_pos_err_m"].as_f64().unwrap() > 1.0, "{v}");
    let w = &v["after_transient"];
    assert!(w["max_pos_err_m"].as_f64().unwrap() < 1e-3, "{w}");
    assert_eq!(w["from_s"].as_f64(), Some(10.0));
    assert!(v["airframes"][1]["max_pos_err_t_s"].as_f64().unwrap() < 1.0);
}

#[test]
fn bad_options_are_named_and_exit_2() {
    let cases: &[(&[&str], &str)] = &[
        (&["--rates", "1000,300"], "rates.outer_hz"),
        (&["--rates", "fast"], "--rates"),
        (&["--law", "magic"], "magic"),
        (&["--gains", "/nonexistent/gains.toml"], "--gains"),
        (&["--bias", "nan"], "mass_bias"),
        (&["--disturbance-scale", "-1"], "disturbance.scale"),
        (&["--duration", "-3"], "--duration"),
        (&["--transient", "-1"], "--transient"),
        (&["--plan", "/nonexistent/plan.json"], "plan.json"),
        (&["--log-every", "0"], "--log-every"),
    ];
    for (args, needle) in cases {
        let out = sim(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: the README promises status 2 for bad input"
        );
        assert!(err.contains(needle), "{args:?}: `{err}` does not name `{needle}`");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("sim-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `sim ARGS --log DIR`.
fn sim_logged(args: &[&str], dir: &std::path::Path) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .arg("--log")
        .arg(dir)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    out
}

/// `bin DIR`, which must succeed.
fn on_folder(bin: &str, dir: &std::path::Path) {
    let out = Command::new(bin).arg(dir).output().unwrap();
    assert!(out.status.success(), "{bin}: {}", String::from_utf8_lossy(&out.stderr));
}

/// `sim --log DIR` leaves a stack run folder: `ap<I>.ulg` with the run's info and parameters,
/// `ap<I>.csv` in the flight-record schema; `plot-flight` and `flight-report` read it.
#[test]
fn a_sim_log_folder_is_a_run_folder_that_plot_flight_and_flight_report_read() {
    use ipc_types::record::CSV_HEADER;
    use ipc_types::ulog::{LogEnd, ULogFile};
    let dir = tmp("folder");
    let args = [
        "--case",
        "b",
        "--airframes",
        "2",
        "--duration",
        "3",
        "--log-every",
        "10",
        "--json",
    ];
    let out = sim_logged(&args, &dir);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("interrupted_at_s").is_none(), "a whole run is not marked: {v}");
    for i in 0..2 {
        let log = ULogFile::read(&dir.join(format!("ap{i}.ulg"))).unwrap();
        assert_eq!(log.end, LogEnd::Closed);
        assert_eq!(log.info_str("sys_name"), Some("heli-formation"));
        assert_eq!(log.info_str("ver_sw"), Some(env!("CARGO_PKG_VERSION")));
        assert_eq!(log.info_str("scenario"), Some("case-b-quintic"));
        assert_eq!(log.info_str("gains_preset"), Some("extended"));
        assert!(log.params.contains_key("GAINS_OUTER_K1V") && log.params.contains_key("PLANT_SUBSTEPS"));
        assert_eq!(log.topic("vehicle_attitude").unwrap().len(), 3000);
        let csv = std::fs::read_to_string(dir.join(format!("ap{i}.csv"))).unwrap();
        assert_eq!(csv.lines().next(), Some(CSV_HEADER));
        assert_eq!(csv.lines().count(), 1 + 300, "every 10th of 3000 steps");
    }
    on_folder(env!("CARGO_BIN_EXE_plot-flight"), &dir);
    assert!(std::fs::metadata(dir.join("flight.png")).unwrap().len() > 10_000);
    on_folder(env!("CARGO_BIN_EXE_flight-report"), &dir);
    let md = std::fs::read_to_string(dir.join("report/report.md")).unwrap();
    assert!(md.contains("## Position accuracy") && md.contains("ap1.ulg"), "{md}");
    std::fs::remove_dir_all(&dir).ok();

    // A plan: its file name is the scenario; --gains names the preset.
    let dir = tmp("plan");
    let plan = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/paper10-flight-plan.json");
    let args = [
        "--plan",
        plan,
        "--duration",
        "0.5",
        "--gains",
        "tuned",
        "--ver-sw",
        "abc1234",
    ];
    sim_logged(&args, &dir);
    for i in 0..10 {
        let log = ULogFile::read(&dir.join(format!("ap{i}.ulg"))).unwrap();
        assert_eq!(log.info_str("scenario"), Some("paper10-flight-plan.json"));
        assert_eq!(log.info_str("gains_preset"), Some("tuned"));
        assert_eq!(log.info_str("ver_sw"), Some("abc1234"));
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// SIGTERM in the middle of a long run: `sim` stops after the current step, exits 0 with the summary
/// of the flight so far (`interrupted_at_s`), and every log is closed and whole up to the stop.
#[test]
fn sigterm_mid_flight_leaves_closed_logs_and_a_summary_marked_interrupted() {
    use ipc_types::ulog::{LogEnd, ULogFile};
    let dir = tmp("sigterm");
    // 600 s of flight: minutes of work, stopped within the first seconds.
    let child = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "--case",
            "b",
            "--airframes",
            "2",
            "--duration",
            "600",
            "--json",
            "--log",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // The logs exist once the handlers are installed; wait for data in them (bounded: a stalled sim
    // fails here instead of hanging the suite).
    let ulg = dir.join("ap1.ulg");
    let mut polls = 0;
    while std::fs::metadata(&ulg).map_or(0, |m| m.len()) < 256 * 1024 {
        polls += 1;
        assert!(polls < 12_000, "sim wrote no flight log");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) }, 0);
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t_stop = v["interrupted_at_s"]
        .as_f64()
        .expect("the summary says when it stopped");
    assert!(t_stop > 0.0 && t_stop < 600.0, "{v}");
    assert!(
        v["max_pos_err_m"].as_f64().unwrap() > 1.0,
        "the figures of the flight so far: {v}"
    );
    for i in 0..2 {
        let log = ULogFile::read(&dir.join(format!("ap{i}.ulg"))).unwrap();
        assert_eq!(log.end, LogEnd::Closed, "ap{i}.ulg");
        let att = log.topic("vehicle_attitude").unwrap();
        // Every step up to the one before the stop.
        assert_eq!(att.len() as f64, (t_stop * 1000.0).round(), "ap{i}.ulg");
        assert_eq!(*att.timestamp_us.last().unwrap(), (t_stop * 1e6).round() as u64 - 1000);
        let csv = std::fs::read_to_string(dir.join(format!("ap{i}.csv"))).unwrap();
        assert!(csv.ends_with('\n'));
        assert_eq!(csv.lines().count() - 1, att.len(), "ap{i}.csv: a row per step");
    }
    std::fs::remove_dir_all(&dir).ok();
}
