//! End-to-end tests of the MAVLink bridge (issue 16) through the real processes: `mavlink-bridge` in the
//! plant's place (the same iceoryx2 services) and, as the simulator, the emulator's MAVLink mode
//! (`plant mavlink-sim`) or pymavlink. Assertions are on behaviour (what the processes report), never
//! on wall-clock bounds; the comparisons with the direct path are of the final states' bits.

use e2e_tests::*;
use serde_json::Value;
use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

/// Guard against a hung test only.
const LIMIT: Duration = Duration::from_secs(600);

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_u64().expect("integer"))
        .collect()
}

/// `tools/run.sh` with `args` (and a fresh prefix, no baselines); panics with its output on failure.
fn run_sh_ok(tag: &str, args: &[&str]) -> std::path::PathBuf {
    let out = out_dir(tag).join("run");
    let plan = paper10_plan();
    let pfx = prefix(tag);
    let mut a: Vec<&OsStr> = vec![
        OsStr::new("--plan"),
        plan.as_os_str(),
        OsStr::new("--out"),
        out.as_os_str(),
    ];
    a.extend(["--prefix", &pfx, "--no-baselines"].map(OsStr::new));
    a.extend(args.iter().map(OsStr::new));
    let r = run_sh(&a);
    assert!(
        r.status.success(),
        "run.sh {args:?} failed:\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
    out
}

/// The direct path: plan-serve, `plant` with `extra`, ten autopilots, lock-step; its plant summary.
fn direct_lockstep(tag: &str, extra: &[&str]) -> Value {
    let dir = out_dir(tag);
    let pfx = prefix(tag);
    let mut ps = Processes::new();
    let planner = start_plan_serve(&mut ps, &paper10_plan(), &pfx, &dir);
    let plant = start_stack(&mut ps, 10, &pfx, "lockstep", &dir, extra);
    assert!(
        ps.wait(plant, LIMIT).success(),
        "plant failed: see {}",
        dir.join("plant.log").display()
    );
    ps.signal(planner, libc::SIGTERM);
    ps.wait_all(LIMIT);
    read_json(&dir.join("plant-summary.json"))
}

/// Every refusal counter of a link is 0 (nothing bad came over it).
fn assert_clean(what: &str, c: &Value) {
    for k in [
        "garbage_bytes",
        "bad_crc",
        "unknown_message_id",
        "bad_header",
        "truncated",
        "parse_errors",
        "wrong_system",
        "invalid_fields",
        "undefined_flag_bits",
        "unsigned_rejected",
        "bad_signature",
        "replayed",
        "tx_dropped",
        "stale_answers",
        "lockstep_timeouts",
        "steps_with_old_state",
    ] {
        assert_eq!(c[k], 0, "{what}: {k} in {c}");
    }
}

/// Lock-step paper10 through `run.sh --plant mavlink` (bridge + the emulator's MAVLink mode, states
/// from ODOMETRY): the formation is reached with every airframe within 0.1 m, separation ≥ 5 m, no
/// sequence gap, one command per step and airframe, every link clean and every step answered once.
/// (That this flight is the direct path's with ODOMETRY's rounding to the last bit is shown on a
/// shorter flight below, to keep to one full flight.)
#[test]
fn lockstep_paper10_through_the_bridge_reaches_the_formation() {
    let run = run_sh_ok("bridge-p10", &["--plant", "mavlink", "--lockstep", "--hover", "1"]);
    let s = read_json(&run.join("plant-summary.json"));
    assert_eq!(s["end_reason"], "formation reached", "{s}");
    let err = f64s(&s["final_pos_err_m"]);
    assert_eq!(err.len(), 10);
    assert!(err.iter().all(|e| *e <= 0.1), "final errors {err:?}");
    assert!(
        s["min_separation_m"].as_f64().unwrap() >= 5.0,
        "{}",
        s["min_separation_m"]
    );
    assert!(s["dead_autopilots"].as_array().unwrap().is_empty());
    let steps = s["steps"].as_u64().unwrap();
    assert_eq!(u64s(&s["cmd_seq_missing"]), vec![0; 10]);
    assert_eq!(u64s(&s["cmds_received"]), vec![steps; 10]);
    assert_eq!(u64s(&s["states_not_fresh"]), vec![0; 10]);
    for i in 0..10 {
        let a = read_json(&run.join(format!("ap{i}-summary.json")));
        assert_eq!(a["state_seq_missing"], 0, "autopilot {i}");
        assert_eq!(a["steps"].as_u64().unwrap(), steps, "autopilot {i}: one step per step");
        assert_eq!(a["end_reason"], "end of run");
    }
    let b = read_json(&run.join("bridge-summary.json"));
    assert_eq!(
        (b["odometry_asked"].as_bool(), b["abort"].is_null()),
        (Some(true), true),
        "{b}"
    );
    for l in b["links"].as_array().unwrap() {
        assert_eq!(l["state_from"], "odometry", "{l}");
        assert_eq!(l["marker_interval_us"], 1000, "{l}");
        let c = &l["counters"];
        assert_clean("bridge link", c);
        assert_eq!(c["steps_answered"].as_u64(), Some(steps), "{l}");
        assert_eq!(
            (c["connects"].as_u64(), c["stale_episodes"].as_u64()),
            (Some(1), Some(0)),
            "{l}"
        );
    }
    let m = read_json(&run.join("mavlink-sim-summary.json"));
    for c in m["links"].as_array().unwrap() {
        assert_clean("simulator link", c);
        assert_eq!(c["steps_answered"].as_u64(), Some(steps), "{c}");
        assert_eq!(c["answers_without_lockstep_flag"], 0, "{c}");
    }
}

/// 6 s of paper10 in lock-step through `run.sh --plant mavlink`, once on ODOMETRY and once on
/// HIL_STATE_QUATERNION: each flight is the direct path's with that message's quantisation
/// (`plant --quantise odometry|hil-state-quaternion`, the prediction of its effect) to the last bit
/// of every final state, and HIL_STATE_QUATERNION's is not the plain direct path's.
#[test]
fn lockstep_flights_through_the_bridge_are_the_direct_flight_with_each_messages_quantisation() {
    let plain = direct_lockstep("bridge-plain", &["--duration", "6"]);
    for (state, from) in [
        ("odometry", "odometry"),
        ("hil-state-quaternion", "hil_state_quaternion"),
    ] {
        let run = run_sh_ok(
            &format!("bridge-{state}"),
            &[
                "--plant",
                "mavlink",
                "--mavlink-state",
                state,
                "--lockstep",
                "--duration",
                "6",
            ],
        );
        let s = read_json(&run.join("plant-summary.json"));
        assert_eq!(
            (s["end_reason"].as_str(), s["steps"].as_u64()),
            (Some("duration"), Some(6000)),
            "{state}"
        );
        assert_eq!(u64s(&s["cmds_received"]), vec![6000; 10], "{state}");
        let b = read_json(&run.join("bridge-summary.json"));
        assert_eq!(b["odometry_asked"], state == "odometry");
        for l in b["links"].as_array().unwrap() {
            assert_eq!(l["state_from"], from, "{l}");
            assert_clean("bridge link", &l["counters"]);
        }
        let q = direct_lockstep(&format!("bridge-{state}-q"), &["--duration", "6", "--quantise", state]);
        assert_eq!(q["steps"], s["steps"]);
        assert_eq!(
            q["final_state_bits"], s["final_state_bits"],
            "{state}: the MAVLink flight is the direct flight with the message's quantisation"
        );
        if state == "hil-state-quaternion" {
            assert_ne!(
                plain["final_state_bits"], s["final_state_bits"],
                "the quantisation shows"
            );
        }
    }
}

/// The flight records of `dir/ap<i>.csv` as (t_s, cmd_flags, err_m).
fn records(dir: &Path, i: usize) -> Vec<(f64, u64, f64)> {
    let text = std::fs::read_to_string(dir.join(format!("ap{i}.csv"))).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("column {n}"))
    };
    let (t, f, e) = (col("t_s"), col("cmd_flags"), col("err_m"));
    lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[t].parse().unwrap(), v[f].parse().unwrap(), v[e].parse().unwrap())
        })
        .collect()
}

/// Real time, paper10 for 6 s through the bridge and the emulator's MAVLink mode, with airframe 3's
/// link silent from 2.0 s for 0.6 s and airframe 6's connection closed from 3.5 s for 0.5 s: each
/// goes stale (not published, counted in the runtime's `states_not_fresh`), its autopilot holds level
/// (degraded from the fault on), and once the link is back it is published again and its autopilot
/// tracks again and closes the gap it lost (after 0.6 s without control in the climb-away airframe 3
/// is ≈ 0.9 m behind and falls to ≈ 4.9 m behind before the extended law's velocity loop catches up,
/// so the run goes on to 10 s); the closed link reconnects.
#[test]
fn a_silent_or_closed_link_degrades_its_autopilot_and_the_flight_resumes() {
    let dir = out_dir("bridge-silence");
    let pfx = prefix("silence");
    let plan = paper10_plan();
    let mut ps = Processes::new();
    let planner = start_plan_serve(&mut ps, &plan, &pfx, &dir);
    let faults = [
        "--odometry",
        "--duration",
        "12",
        "--fault",
        "silence:3:2.0:0.6",
        "--fault",
        "disconnect:6:3.5:0.5",
    ];
    let (sim, port) = start_mavlink_sim(&mut ps, &plan, "realtime", &dir, &faults);
    let bridge = start_bridge(
        &mut ps,
        10,
        &pfx,
        "realtime",
        port,
        &dir,
        &["--odometry", "--duration", "10"],
    );
    start_autopilots(&mut ps, 10, &pfx, "realtime", &dir, &[]);
    assert!(
        ps.wait(bridge, LIMIT).success(),
        "bridge failed: see {}",
        dir.join("bridge.log").display()
    );
    assert!(
        ps.wait(sim, LIMIT).success(),
        "simulator failed: see {}",
        dir.join("mavlink-sim.log").display()
    );
    ps.signal(planner, libc::SIGTERM);
    ps.wait_all(LIMIT);

    let s = read_json(&dir.join("plant-summary.json"));
    let nf = u64s(&s["states_not_fresh"]);
    let b = read_json(&dir.join("bridge-summary.json"));
    let link = |i: usize| &b["links"][i]["counters"];
    // 0.6 s and 0.5 s without states at 1 kHz; the other links far fewer (host stalls only).
    assert!(nf[3] >= 500 && nf[6] >= 400, "states not fresh {nf:?}");
    for i in (0..10).filter(|i| *i != 3 && *i != 6) {
        assert!(nf[i] * 2 < nf[6], "airframe {i}: {nf:?}");
    }
    assert!(link(3)["stale_episodes"].as_u64().unwrap() >= 1, "{}", link(3));
    assert_eq!(link(3)["connects"], 1, "the silent link stayed connected");
    assert_eq!(link(6)["connects"], 2, "the closed link reconnected: {}", link(6));
    assert!(link(6)["disconnects"].as_u64().unwrap() >= 1);
    assert!(link(6)["stale_episodes"].as_u64().unwrap() >= 1, "{}", link(6));
    // Level hold (every period the loop runs while its state is stale, 20 ms after the last one) for
    // most of the fault, counting the periods a host stall made it miss; the others only through
    // host stalls, if any.
    let ap = |i: usize, k: &str| read_json(&dir.join(format!("ap{i}-summary.json")))[k].as_u64().unwrap();
    let degraded: Vec<u64> = (0..10).map(|i| ap(i, "degraded_steps")).collect();
    let missed: Vec<u64> = (0..10).map(|i| ap(i, "deadline_misses")).collect();
    assert!(
        degraded[3] + missed[3] >= 400 && degraded[6] + missed[6] >= 300,
        "degraded steps {degraded:?}, deadline misses {missed:?}"
    );
    assert!(ap(3, "degraded_episodes") >= 1 && ap(6, "degraded_episodes") >= 1);
    for i in (0..10).filter(|i| *i != 3 && *i != 6) {
        assert!(degraded[i] * 2 < degraded[6], "airframe {i}: {degraded:?}");
    }
    for (i, from, to) in [(3usize, 2.0, 2.6), (6, 3.5, 4.0)] {
        let r = records(&dir, i);
        assert!(
            r.iter().any(|x| x.1 & 1 == 1 && x.0 >= from - 0.1 && x.0 <= to),
            "autopilot {i}: no level hold during the fault"
        );
        // Tracking again after it, to the end of the run.
        let after: Vec<_> = r.iter().filter(|x| x.0 > to + 0.3).collect();
        assert!(
            after.last().is_some_and(|x| x.0 > 9.8 && x.1 == 0),
            "autopilot {i} was not flown to the end"
        );
        let held = after.iter().filter(|x| x.1 != 0).count();
        assert!(
            held * 10 < after.len(),
            "autopilot {i} still holds level after the fault"
        );
        // The gap is closing: at the end less than half the worst error after the fault.
        let worst = after.iter().map(|x| x.2).fold(0.0, f64::max);
        let end = after.last().unwrap().2;
        eprintln!("autopilot {i}: worst tracking error after the fault {worst:.3} m, at the end {end:.3} m");
        assert!(
            end * 2.0 < worst,
            "autopilot {i}: tracking error {end} m at the end, {worst} m worst after the fault"
        );
    }
}

/// Bad input to the bridge: a simulator stepping at 250 Hz against the bridge's `--rate-hz` 1000 (found
/// once the simulator stepped: exit 2, the message and `bridge-summary.json` name the airframe, both
/// step lengths and the rate to use), and a signing key file of the wrong length (exit 2 before
/// anything starts, the message names the file and its length, never the key).
#[test]
fn a_bridge_with_bad_input_exits_2_naming_it() {
    let dir = out_dir("bridge-rate");
    let pfx = prefix("rate");
    let plan = paper10_plan();
    let mut ps = Processes::new();
    let planner = start_plan_serve(&mut ps, &plan, &pfx, &dir);
    let (sim, port) = start_mavlink_sim(&mut ps, &plan, "lockstep", &dir, &["--rate-hz", "250"]);
    let bridge = start_bridge(&mut ps, 10, &pfx, "lockstep", port, &dir, &[]);
    let first_ap = start_autopilots(&mut ps, 10, &pfx, "lockstep", &dir, &[]);
    let status = ps.wait(bridge, LIMIT);
    for p in [sim, planner].into_iter().chain(first_ap..first_ap + 10) {
        ps.signal(p, libc::SIGTERM);
    }
    ps.wait_all(LIMIT);
    let log = std::fs::read_to_string(dir.join("bridge.log")).unwrap();
    assert_eq!(status.code(), Some(2), "bridge: {status}\n{log}");
    let why = "simulator steps every 4000 µs but --rate-hz gives 1000 µs: run the bridge (and the autopilots' rates.inner_hz) at 250.0 Hz";
    assert!(
        log.contains("mavlink-bridge: error: airframe ") && log.contains(why),
        "{log}"
    );
    let b = read_json(&dir.join("bridge-summary.json"));
    assert!(b["abort"].as_str().is_some_and(|a| a.contains(why)), "{b}");

    let dir = out_dir("bridge-key");
    let key = dir.join("short.key");
    std::fs::write(&key, b"0123456789").unwrap();
    let out = Command::new(bin("mavlink-bridge"))
        .args(["--prefix", &prefix("key"), "--airframes", "2", "--signing-key"])
        .arg(&key)
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("run mavlink-bridge");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{}: a signing key file holds 32 raw bytes or 64 hex digits; this one has 10 bytes",
            key.display()
        )),
        "{err}"
    );
    assert!(!err.contains("0123456789"), "the key is never printed: {err}");
    assert!(!dir.join("plant-summary.json").exists(), "nothing started");
}
