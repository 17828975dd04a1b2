//! The stack's safe states, each proven end to end with the real processes (issue 15): an interrupted
//! run (Ctrl-C to the process group, SIGTERM to run.sh), a killed plant, a stalled plant, and bad input
//! that must start nothing. Assertions are on behaviour (what the processes recorded and published),
//! never on wall-clock bounds; the waits are guards against a hung test.

use e2e_tests::*;
use ipc_types::record::CSV_HEADER;
use ipc_types::summary::{AutopilotEnd, EndReason, RunSummary};
use ipc_types::ulog::{LogEnd, ULogFile};
use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const LIMIT: Duration = Duration::from_secs(600);

/// Every flight file of `dir` is complete: each ULog closed by its writer and readable, each CSV row
/// with as many fields as the header.
fn assert_logs_complete(dir: &Path, n: usize) {
    for i in 0..n {
        let p = dir.join(format!("ap{i}.ulg"));
        let f = ULogFile::read(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.end, LogEnd::Closed, "{}: {:?}", p.display(), f.end);
    }
    let cols = CSV_HEADER.split(',').count();
    for name in std::iter::once("plant.csv".to_string()).chain((0..n).map(|i| format!("ap{i}.csv"))) {
        let text = std::fs::read_to_string(dir.join(&name)).unwrap();
        assert!(text.ends_with('\n'), "{name} ends in the middle of a line");
        for (k, l) in text.lines().enumerate() {
            assert_eq!(l.split(',').count(), cols, "{name} line {}", k + 1);
        }
    }
}

/// Nothing of run `prefix` is left: no process run.sh started, no iceoryx2 service or node.
fn assert_nothing_left(dir: &Path, prefix: &str) {
    let pids = std::fs::read_to_string(dir.join("pids.tsv")).unwrap();
    for l in pids.lines() {
        let (name, pid) = l.split_once('\t').unwrap();
        assert!(!alive(pid.parse().unwrap()), "{name} ({pid}) still runs");
    }
    let (svcs, nodes) = registered(prefix);
    assert!(svcs.is_empty() && nodes.is_empty(), "left behind: {svcs:?} {nodes:?}");
}

fn paper10_args<'a>(plan: &'a Path, out: &'a Path, prefix: &'a str, extra: &'a [&'a str]) -> Vec<&'a OsStr> {
    let mut a: Vec<&OsStr> = vec![
        OsStr::new("--plan"),
        plan.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ];
    a.extend(["--prefix", prefix, "--no-baselines"].map(OsStr::new));
    a.extend(extra.iter().map(OsStr::new));
    a
}

/// Ctrl-C (SIGINT to run.sh's whole process group, as a terminal sends it) and SIGTERM to run.sh alone,
/// mid-flight: every process stops, nothing of the run is left, every log is complete and readable,
/// and summary.json is still written, marked interrupted, with the flight up to the stop.
#[test]
fn an_interrupted_run_stops_everything_and_keeps_its_records() {
    for (tag, sig, group) in [("int", libc::SIGINT, true), ("term", libc::SIGTERM, false)] {
        let dir = out_dir(&format!("interrupt-{tag}"));
        let out = dir.join("run");
        let pfx = prefix(tag);
        let plan = paper10_plan();
        let mut run = spawn_run_sh(
            &paper10_args(&plan, &out, &pfx, &["--lockstep"]),
            &dir.join("run.sh.log"),
        );
        // Mid-flight: 2 s of plant time recorded (50 Hz × 10 airframes per s in plant.csv).
        wait_until("2 s of flight", LIMIT, || lines(&out.join("plant.csv")) > 1000);
        let target = if group { -(run.id() as i32) } else { run.id() as i32 };
        // SAFETY: kill(2) on our child (or its process group).
        unsafe { libc::kill(target, sig) };
        let status = run.wait().unwrap();
        let log = std::fs::read_to_string(dir.join("run.sh.log")).unwrap();
        assert_eq!(status.code(), Some(130), "{tag}: {log}");
        assert!(log.contains("interrupted"), "{log}");
        assert_nothing_left(&out, &pfx);
        assert_logs_complete(&out, 10);
        let s: RunSummary = read_summary(&out.join("summary.json"));
        assert!(s.interrupted, "{tag}");
        assert_eq!(s.end_reason, Some(EndReason::Terminated));
        let t = s.plant_time_s.unwrap();
        assert!(t >= 2.0 && t < s.planned_tf_s.unwrap(), "{tag}: stopped at {t} s");
        for a in &s.airframes {
            let tr = a.tracking.expect("tracking up to the stop");
            assert!(tr.samples as f64 >= 1000.0 * (t - 0.01), "{tag}: {tr:?}");
            // Each autopilot stopped cleanly: on its own signal, or on the plant's last state first.
            assert!(
                matches!(a.autopilot_end, Some(AutopilotEnd::Terminated | AutopilotEnd::EndOfRun)),
                "{tag}: {:?}",
                a.autopilot_end
            );
        }
        assert!(
            out.join("report").join("report.md").exists(),
            "the report of the flight up to the stop"
        );
        eprintln!("{tag}: stopped at plant time {t:.3} s, exit 130, logs closed, nothing left");
    }
}

/// The plant SIGKILLed mid-flight (real time): every autopilot holds level attitude on its stale state,
/// then exits "plant gone"; run.sh names the process that died and how, and still writes summary.json.
#[test]
fn a_killed_plant_leaves_the_autopilots_holding_level_until_they_exit() {
    let dir = out_dir("plant-kill");
    let out = dir.join("run");
    let pfx = prefix("pkill");
    let plan = paper10_plan();
    let mut run = spawn_run_sh(&paper10_args(&plan, &out, &pfx, &[]), &dir.join("run.sh.log"));
    wait_until("2 s of flight", LIMIT, || lines(&out.join("plant.csv")) > 1000);
    let plant = run_pid(&out, "plant").expect("the plant's pid");
    // SAFETY: kill(2) on the plant run.sh started.
    unsafe { libc::kill(plant, libc::SIGKILL) };
    let status = run.wait().unwrap();
    let log = std::fs::read_to_string(dir.join("run.sh.log")).unwrap();
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(
        log.contains(&format!("plant (pid {plant}) died: killed by signal 9 (SIGKILL)")),
        "{log}"
    );
    let s: RunSummary = read_summary(&out.join("summary.json"));
    assert!(s.plant_summary_missing.is_some(), "{s:?}");
    assert!(s.died.iter().any(|d| d.starts_with("plant")), "{:?}", s.died);
    for i in 0..10 {
        let a = autopilot_summary(&out, i);
        assert_eq!(a.end_reason, AutopilotEnd::PlantGone, "autopilot {i}");
        assert!(a.degraded_steps > 0 && a.degraded_episodes >= 1, "autopilot {i}: {a:?}");
        // Level hold from its last state until it found the plant gone: hold steps at 1 kHz.
        eprintln!(
            "autopilot {i}: last state at plant time {:.3} s, held level {} steps (≈ ms) before exiting",
            a.first_degraded_t_s.unwrap(),
            a.degraded_steps
        );
    }
    assert_nothing_left(&out, &pfx);
}

/// A plant stalled for about 60 ms (SIGSTOP, SIGCONT) in real time: the autopilots flag their commands
/// hold-level while the state is stale, track again when it returns, and the formation is reached.
#[test]
fn a_stalled_plant_makes_the_autopilots_hold_level_and_recover() {
    let dir = out_dir("plant-stall");
    let out = dir.join("run");
    let pfx = prefix("pstall");
    let plan = paper10_plan();
    let mut run = spawn_run_sh(
        &paper10_args(&plan, &out, &pfx, &["--hover", "1"]),
        &dir.join("run.sh.log"),
    );
    wait_until("3 s of flight", LIMIT, || lines(&out.join("plant.csv")) > 1500);
    let plant = run_pid(&out, "plant").expect("the plant's pid");
    // SAFETY: kill(2) on the plant run.sh started.
    unsafe { libc::kill(plant, libc::SIGSTOP) };
    std::thread::sleep(Duration::from_millis(60));
    // SAFETY: as above.
    unsafe { libc::kill(plant, libc::SIGCONT) };
    let status = run.wait().unwrap();
    let log = std::fs::read_to_string(dir.join("run.sh.log")).unwrap();
    assert_eq!(status.code(), Some(0), "{log}");
    let s: RunSummary = read_summary(&out.join("summary.json"));
    assert_eq!(s.end_reason, Some(EndReason::FormationReached));
    assert!(s.all_reached, "{s:?}");
    for i in 0..10 {
        let a = autopilot_summary(&out, i);
        assert_eq!(a.end_reason, AutopilotEnd::EndOfRun);
        assert!(a.degraded_episodes >= 1 && a.degraded_steps > 0, "autopilot {i}: {a:?}");
        eprintln!(
            "autopilot {i}: {} level-hold episode(s), {} steps, first at plant time {:.3} s",
            a.degraded_episodes,
            a.degraded_steps,
            a.first_degraded_t_s.unwrap()
        );
    }
    // The monitor saw them degrade and come back.
    let h = read_json(&out.join("health.json"));
    assert!(h["degraded"].as_array().is_some_and(|d| d.len() >= 10), "{h}");
    assert_nothing_left(&out, &pfx);
}

/// Bad input starts nothing: a malformed plan, a plan for another airframe count, and out-of-range
/// command-line values and unreadable configurations of the plant and the autopilot each end with a
/// message naming the value and exit status 2, before any service exists.
#[test]
fn bad_input_is_named_and_starts_nothing() {
    let dir = out_dir("bad-input");
    let bad_plan = dir.join("bad-plan.json");
    std::fs::write(&bad_plan, "{\"tf_s\": 10.0, \"trajectories\": 3}").unwrap();
    for (tag, plan, extra, says) in [
        ("malformed", bad_plan.as_path(), vec![], "not a valid plan"),
        (
            "mismatched",
            paper10_plan().as_path(),
            vec!["--airframes", "3"],
            "but the run is for 3 airframes",
        ),
    ] {
        let out = dir.join(tag);
        let mut args: Vec<&OsStr> = vec![
            OsStr::new("--plan"),
            plan.as_os_str(),
            OsStr::new("--out"),
            out.as_os_str(),
        ];
        args.extend(extra.iter().map(OsStr::new));
        let r = Command::new(root().join("tools/run.sh"))
            .args(&args)
            .arg("--bin-dir")
            .arg(bin_dir())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{tag}: {err}");
        assert!(
            err.contains(says) && err.contains(&*plan.to_string_lossy()),
            "{tag}: {err}"
        );
        assert!(err.contains("nothing was started"), "{err}");
        assert!(!out.join("pids.tsv").exists(), "{tag}: a process was started");
    }
    let pfx = prefix("badarg");
    let missing = dir.join("nope.toml");
    let m = missing.to_string_lossy().to_string();
    let cases: Vec<(&str, Vec<&str>, String)> = vec![
        (
            "autopilot",
            vec!["--airframe", "10", "--airframes", "10"],
            "--airframe = 10: must be below --airframes = 10".into(),
        ),
        (
            "autopilot",
            vec!["--airframe", "0", "--airframes", "10", "--config", &m],
            m.clone(),
        ),
        (
            "autopilot",
            vec!["--airframe", "0", "--airframes", "0"],
            "--airframes = 0".into(),
        ),
        (
            "plant",
            vec!["--airframes", "10", "--rate-hz", "0"],
            "--rate-hz = 0: must be in 1..=10000".into(),
        ),
        ("plant", vec!["--airframes", "10", "--config", &m], m.clone()),
        ("plant", vec!["--airframes", "10", "--hover=-1"], "--hover = -1".into()),
        (
            "plant",
            vec!["--airframes", "10", "--no-such-flag"],
            "--no-such-flag".into(),
        ),
    ];
    for (bin_name, args, says) in cases {
        let r = Command::new(bin(bin_name))
            .args(&args)
            .args(["--prefix", &pfx])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{bin_name} {args:?}: {err}");
        assert!(err.contains(&says), "{bin_name} {args:?}: {err}");
        let (svcs, nodes) = registered(&pfx);
        assert!(
            svcs.is_empty() && nodes.is_empty(),
            "{bin_name} {args:?} started something"
        );
    }
}
