//! End-to-end tests of the flight stack through its real processes (planner, plant, autopilots) over
//! iceoryx2. Every test uses its own service prefix and output folder, so they run in parallel.
//! Assertions are on behaviour (what the processes report and publish), never on wall-clock bounds.

use e2e_tests::*;
use ipc_types::services::{self, StackServices};
use ipc_types::summary::{AutopilotEnd, DeadHow, EndReason, PlantSummary, RunSummary};
use ipc_types::supervision::Applied;
use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

const PAPER10: &str = "planner/scenarios/paper10.toml";
/// Guard against a hung test only; a lock-step flight of paper10 takes well under a minute here.
const LIMIT: Duration = Duration::from_secs(600);

/// `tools/run.sh ARGS --bin-dir <the test binaries>` (tests cannot build from inside cargo).
fn run_sh(args: &[&OsStr]) -> std::process::Output {
    Command::new(root().join("tools/run.sh"))
        .args(args)
        .arg("--bin-dir")
        .arg(bin_dir())
        .output()
        .expect("run tools/run.sh")
}

fn paper10() -> std::path::PathBuf {
    root().join(PAPER10)
}

/// Lock-step paper10 end to end: the formation is reached (every airframe within 0.1 m of its goal),
/// separation stays ≥ 5 m, and neither side of the plant/autopilot link lost a sample.
#[test]
fn lockstep_paper10_reaches_formation_without_sequence_gaps() {
    let dir = out_dir("paper10-lockstep");
    let prefix = prefix("p10");
    let mut ps = Processes::new();
    let planner = start_planner(&mut ps, &paper10(), &prefix, &dir);
    let monitor = start_monitor(&mut ps, 10, &prefix, &dir);
    let plant = start_stack(&mut ps, 10, &prefix, "lockstep", &dir, &["--hover", "1"]);
    assert!(
        ps.wait(plant, LIMIT).success(),
        "plant failed: see {}",
        dir.join("plant.log").display()
    );
    for i in 0..10 {
        assert!(ps.wait(plant + 1 + i, LIMIT).success(), "autopilot {i} failed");
    }
    ps.signal(planner, libc::SIGTERM);
    assert!(
        ps.wait(planner, LIMIT).success(),
        "planner did not stop cleanly on SIGTERM"
    );
    ps.signal(monitor, libc::SIGTERM);
    assert!(ps.wait(monitor, LIMIT).success());
    // Heartbeats: every process ran, none degraded, none lost, all said they stop and none is silent
    // at the end. (A silence in lock-step means the host slowed the whole lock-step down: wall-clock
    // time, not a fault; it is not asserted.)
    let h = read_json(&dir.join("health.json"));
    assert_eq!(h["senders"].as_array().unwrap().len(), 11, "{h}");
    assert!(h["degraded"].as_array().unwrap().is_empty(), "{h}");
    for snd in h["senders"].as_array().unwrap() {
        assert_eq!(snd["seq_missing"], 0, "{snd}");
        assert_eq!(snd["mode"], "stopping", "{snd}");
        assert_eq!(snd["silent_at_end"], false, "{snd}");
    }

    let s = plant_summary(&dir);
    assert_eq!(s.end_reason, EndReason::FormationReached, "{s:?}");
    assert_eq!(s.final_pos_err_m.len(), 10);
    assert!(
        s.final_pos_err_m.iter().all(|e| *e <= 0.1),
        "final errors {:?}",
        s.final_pos_err_m
    );
    assert!(
        s.min_separation_m.unwrap() >= 5.0,
        "min separation {:?}",
        s.min_separation_m
    );
    assert!(s.dead_autopilots.is_empty() && s.source_changes.is_empty(), "{s:?}");
    assert_eq!(s.cmd_seq_missing, vec![0; 10], "command sequence gaps");
    assert_eq!(s.cmd_seq_out_of_order, vec![0; 10]);
    // One command per step and airframe: lock-step lost nothing.
    assert_eq!(s.cmds_received, vec![s.steps; 10]);
    for i in 0..10 {
        let a = autopilot_summary(&dir, i);
        assert_eq!(a.state_seq_missing, 0, "autopilot {i}: state sequence gaps");
        assert_eq!(a.steps, s.steps, "autopilot {i}: one step per plant step");
        assert_eq!(a.end_reason, AutopilotEnd::EndOfRun);
        // The whole flight tracked (issue 19: within 1 cm in lock-step on the flight plan).
        assert_eq!(a.tracking.samples, s.steps);
        assert!(a.tracking.max_pos_err_m <= 0.01, "autopilot {i}: {:?}", a.tracking);
    }
    // The flight logs, read by pyulog: PX4's topics at the loop rates over the whole flight, the
    // parameters and info a flight engineer looks for, and the same flight as the plant's summary.
    let files: Vec<_> = (0..10).map(|i| dir.join(format!("ap{i}.ulg"))).collect();
    let logs = pyulog(&files);
    for (i, f) in files.iter().enumerate() {
        let l = &logs[f.to_str().unwrap()];
        assert_eq!(l["corrupt"], false, "{}", f.display());
        assert_eq!(l["params"]["MAV_TYPE"], 4.0);
        assert_eq!(l["info"]["sys_name"], "heli-formation");
        assert!(l["info"]["ver_sw"].as_str().is_some_and(|v| !v.is_empty()));
        let t = &l["topics"];
        for topic in [
            "vehicle_local_position",
            "vehicle_local_position_setpoint",
            "vehicle_attitude",
            "vehicle_attitude_setpoint",
            "vehicle_angular_velocity",
            "actuator_servos",
        ] {
            assert!(
                t[topic]["increasing"] == true,
                "{}: {topic} missing or not increasing",
                f.display()
            );
        }
        // Every inner step (1 kHz), and every outer one (250 Hz).
        assert_eq!(
            t["vehicle_attitude"]["count"].as_u64(),
            Some(s.steps),
            "{}",
            f.display()
        );
        assert_eq!(t["vehicle_local_position"]["count"].as_u64(), Some(s.steps.div_ceil(4)));
        let last = &t["vehicle_local_position"]["last"];
        let fin = s.final_p_ned_m[i];
        for (k, axis) in ["x", "y", "z"].iter().enumerate() {
            let v = last[axis].as_f64().unwrap();
            assert!(
                (v - fin[k]).abs() < 0.01,
                "airframe {i} {axis}: log {v} vs plant {}",
                fin[k]
            );
        }
    }
}

fn lockstep_run(tag: &str, duration_s: &str) -> PlantSummary {
    let dir = out_dir(tag);
    let prefix = prefix(tag);
    let mut ps = Processes::new();
    let planner = start_plan_serve(&mut ps, &paper10_plan(), &prefix, &dir);
    let plant = start_stack(&mut ps, 10, &prefix, "lockstep", &dir, &["--duration", duration_s]);
    assert!(ps.wait(plant, LIMIT).success());
    ps.signal(planner, libc::SIGTERM);
    ps.wait_all(LIMIT);
    plant_summary(&dir)
}

/// Two lock-step runs give bit-identical final states (the plant reports every state component's bits).
/// (The plan comes from one planner solve, served by `plan-serve`, so only the flight is compared.)
#[test]
fn lockstep_runs_are_identical() {
    let a = lockstep_run("det-a", "6");
    let b = lockstep_run("det-b", "6");
    assert_eq!(a.steps, 6000);
    assert_eq!(a.final_state_bits, b.final_state_bits);
    assert_eq!(
        a.min_separation_m.map(f64::to_bits),
        b.min_separation_m.map(f64::to_bits)
    );
}

/// SIGKILL one autopilot mid-flight: the plant finds it dead from its iceoryx2 node state (not by the
/// 2 s lock-step fallback), keeps stepping without it, and the other nine reach their goals.
#[test]
fn killed_autopilot_is_detected_and_the_others_fly_on() {
    let dir = out_dir("kill");
    let prefix = prefix("kill");
    let victim = 3;
    let mut ps = Processes::new();
    let planner = start_plan_serve(&mut ps, &paper10_plan(), &prefix, &dir);
    let monitor = start_monitor(&mut ps, 10, &prefix, &dir);
    let plant = start_stack(&mut ps, 10, &prefix, "lockstep", &dir, &["--hover", "1"]);

    // Watch the victim's own state topic until the flight is 5 s (plant time) in.
    let svc = StackServices::new(&prefix, 10).unwrap();
    let node = services::create_node(&format!("{prefix}.observer")).unwrap();
    let state = svc.state(&node, victim).unwrap();
    let sub = state.subscriber_builder().create().unwrap();
    let kill_step = 5_000;
    let mut seen = 0;
    while seen < kill_step {
        while let Some(s) = sub.receive().unwrap() {
            seen = seen.max(s.payload().step_index);
        }
        assert!(ps.try_status(plant).is_none(), "plant ended before the kill");
        std::thread::sleep(Duration::from_millis(2));
    }
    ps.signal(plant + 1 + victim, libc::SIGKILL);
    assert!(!ps.wait(plant + 1 + victim, LIMIT).success());
    // The victim's airframe is still simulated and published, flagged as having a dead autopilot.
    let mut flagged = false;
    while !flagged {
        while let Some(s) = sub.receive().unwrap() {
            flagged |= s.payload().flags & ipc_types::samples::STATE_FLAG_AUTOPILOT_DEAD != 0;
        }
        if ps.try_status(plant).is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    assert!(
        flagged,
        "the plant never flagged airframe {victim} as having a dead autopilot"
    );
    drop(sub);
    drop(state);
    drop(node);

    assert!(ps.wait(plant, LIMIT).success());
    for i in (0..10).filter(|i| *i != victim) {
        assert!(ps.wait(plant + 1 + i, LIMIT).success(), "autopilot {i} failed");
    }
    ps.signal(planner, libc::SIGTERM);
    ps.wait(planner, LIMIT);
    ps.signal(monitor, libc::SIGTERM);
    assert!(ps.wait(monitor, LIMIT).success());
    // The heartbeats tell the same story: the victim went silent, the plant reported it dead, the
    // others stopped on purpose.
    let h = read_json(&dir.join("health.json"));
    assert_eq!(h["dead_reported"], serde_json::json!([victim]), "{h}");
    let senders = h["senders"].as_array().unwrap();
    assert_eq!(senders.len(), 11, "plant and 10 autopilots: {h}");
    for s in senders {
        let silent = s["silent_at_end"].as_bool().unwrap();
        assert_eq!(silent, s["name"] == format!("ap{victim}").as_str(), "{s}");
    }

    let s = plant_summary(&dir);
    assert_eq!(s.dead_autopilots.len(), 1, "{s:?}");
    let dead = s.dead_autopilots[0];
    assert_eq!(dead.airframe, victim);
    assert_eq!(
        dead.how,
        DeadHow::NodeState,
        "detected by node state, not the lock-step timeout"
    );
    assert!(dead.step > kill_step);
    assert_eq!(s.end_reason, EndReason::FormationReached);
    for (i, e) in s.final_pos_err_m.iter().enumerate().filter(|(i, _)| *i != victim) {
        assert!(*e <= 0.1, "airframe {i} final error {e} m");
    }
    assert_eq!(s.cmd_seq_missing, vec![0; 10]);
    // From the plant's records: the victim's last command was held from the first step more than
    // 5 ms (plant time, lock-step) after it arrived, and replaced by trim from the first step more
    // than 100 ms after it; the other airframes were never held.
    let changes: Vec<_> = s.source_changes.iter().filter(|c| c.airframe == victim).collect();
    assert_eq!(changes.len(), 2, "{changes:?}");
    assert_eq!((changes[0].from, changes[0].to), (Applied::Fresh, Applied::Held));
    assert!(
        changes[0].cmd_age_ms > 5.0 && changes[0].cmd_age_ms <= 6.0,
        "{changes:?}"
    );
    assert_eq!((changes[1].from, changes[1].to), (Applied::Held, Applied::Trim));
    assert!(
        changes[1].cmd_age_ms > 100.0 && changes[1].cmd_age_ms <= 101.0,
        "{changes:?}"
    );
    assert!(
        (changes[1].t_s - changes[0].t_s - 0.095).abs() < 1.5e-3,
        "held for 95 ms: {changes:?}"
    );
    assert_eq!(
        s.source_changes.len(),
        2,
        "only the victim changed: {:?}",
        s.source_changes
    );
    // The victim's flight log, cut by the kill, is still read up to then (by pyulog and by ours).
    let cut = dir.join(format!("ap{victim}.ulg"));
    let l = &pyulog(std::slice::from_ref(&cut))[cut.to_str().unwrap()];
    let t1 = l["topics"]["vehicle_attitude"]["t1_us"].as_f64().unwrap() * 1e-6;
    assert!(t1 >= kill_step as f64 * 1e-3 - 0.1, "{} ends at {t1} s", cut.display());
    let ours = ipc_types::ulog::ULogFile::read(&cut).unwrap();
    assert_ne!(
        ours.end,
        ipc_types::ulog::LogEnd::Closed,
        "a killed process cannot close its log"
    );
    eprintln!(
        "dead autopilot {victim}: detected after {:.1} ms (wall clock), held at plant time {:.3} s, trim at {:.3} s",
        dead.detected_after_ms, changes[0].t_s, changes[1].t_s
    );
}

/// A malformed scenario: run.sh exits non-zero with the planner's message and starts nothing else.
#[test]
fn malformed_scenario_makes_run_sh_fail_and_start_nothing() {
    let dir = out_dir("malformed");
    let scenario = dir.join("bad.toml");
    let text = std::fs::read_to_string(paper10())
        .unwrap()
        .replace("separation_m = 5.0", "separation_m = -5.0");
    assert!(text.contains("separation_m = -5.0"));
    std::fs::write(&scenario, text).unwrap();
    let out = dir.join("run");
    let r = run_sh(&[
        OsStr::new("--scenario"),
        scenario.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert!(!r.status.success(), "run.sh succeeded on a malformed scenario");
    assert!(
        stderr.contains("separation_m") && stderr.contains("bad.toml"),
        "planner's message missing:\n{stderr}"
    );
    assert!(stderr.contains("nothing else was started"), "{stderr}");
    for f in ["plant.log", "ap0.log", "plant-summary.json", "summary.json"] {
        assert!(
            !Path::new(&out).join(f).exists(),
            "{f} exists: something else was started"
        );
    }
}

/// A short real-time flight through run.sh: every process asks for the real-time set-up (the plant's
/// `rt:` line reaches summary.json with the idle-policy request, held or refused with its reason),
/// every process exits 0 and nothing is left behind; `--no-cpu-dma-latency` drops the request.
/// Timing is not judged here (shared VM); docs/latency.md has the figures.
#[test]
fn realtime_run_reports_its_rt_setup_and_stops_cleanly() {
    for (tag, extra) in [("rt-dma", None), ("rt-nodma", Some("--no-cpu-dma-latency"))] {
        let dir = out_dir(tag);
        let out = dir.join("run");
        let (plan, pfx) = (paper10_plan(), prefix(tag));
        let mut args: Vec<&OsStr> = vec![
            OsStr::new("--plan"),
            plan.as_os_str(),
            OsStr::new("--out"),
            out.as_os_str(),
        ];
        args.extend(["--duration", "2", "--no-baselines", "--prefix", &pfx].map(OsStr::new));
        args.extend(extra.map(OsStr::new));
        let r = run_sh(&args);
        assert!(
            r.status.success(),
            "run.sh failed:\n{}",
            String::from_utf8_lossy(&r.stderr)
        );
        let s: RunSummary = read_summary(&out.join("summary.json"));
        assert_eq!(s.mode, Some(ipc_types::mode::RunMode::Realtime));
        let rt = s.rt_plant.as_deref().expect("rt_plant in summary.json");
        assert!(rt.starts_with("rt: "), "{rt}");
        assert_eq!(rt.contains("cpu_dma_latency"), extra.is_none(), "{rt}");
        assert_eq!((s.left_behind.processes, s.left_behind.services), (0, 0), "{s:?}");
        for p in &s.processes {
            assert_eq!(p.exit_status, 0, "{p:?}");
        }
        assert!(s.died.is_empty(), "{:?}", s.died);
        // The flight itself: every airframe flew its plan, no sample lost on either side, and the
        // plant received every autopilot's commands (real time: about one per period the plant
        // kept; over a stall of the whole host, all ten once answered 1779 of 2000, the plant
        // stepping over the deadlines it missed with one state for all of them).
        let p = plant_summary(&out);
        assert_eq!(p.end_reason, EndReason::Duration);
        assert_eq!(s.state_seq_missing_total, 0, "{s:?}");
        assert_eq!(p.cmd_seq_missing, vec![0; 10]);
        let kept = p.steps.saturating_sub(p.deadline_misses);
        assert!(
            p.cmds_received.iter().all(|c| *c >= kept * 9 / 10),
            "{:?} of {} steps, {} deadlines missed",
            p.cmds_received,
            p.steps,
            p.deadline_misses
        );
        for (i, a) in s.airframes.iter().enumerate() {
            let t = a.tracking.expect("tracking");
            assert!(
                t.samples >= p.steps * 9 / 10 && t.max_pos_err_m <= 0.1,
                "airframe {i}: {t:?}"
            );
        }
    }
}

/// A run folder that already holds a run is refused before anything starts, and what it holds stays.
#[test]
fn run_sh_refuses_a_used_run_folder() {
    let out = out_dir("used-folder");
    let earlier = out.join("summary.json");
    std::fs::write(&earlier, "{\"earlier\":true}").unwrap();
    let r = run_sh(&[OsStr::new("--lockstep"), OsStr::new("--out"), out.as_os_str()]);
    let stderr = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("is not empty") && stderr.contains(&*out.to_string_lossy()),
        "{stderr}"
    );
    assert_eq!(std::fs::read_to_string(&earlier).unwrap(), "{\"earlier\":true}");
    assert!(
        !out.join("plan.json").exists() && !out.join("planner.log").exists(),
        "something was started"
    );
}
