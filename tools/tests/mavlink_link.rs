//! The bridge's flight-controller link and `MavlinkSource` against an independent simulator: pymavlink
//! (PyPI) plays the simulator (`tools/pymavlink/mavpeer.py sim`), one robustness case per test, each
//! asserting what the link counted and that no state or answer came from a bad message.

use autopilot::{Autopilot, AutopilotConfig, Law, Quintic};
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::mavlink::counters::LinkCounters;
use plant::mavlink::signing::SigningKey;
use plant::{Command, HeliParams, Readiness, StateSource};
use serde_json::Value;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, ChildStdout, Command as Process, Stdio};
use std::time::{Duration, Instant};
use tools::mavlink::link::LinkConfig;
use tools::mavlink::source::MavlinkSource;

const KEY_HEX: &str = "0f1e2d3c4b5a69788796a5b4c3d2e1f00112233445566778899aabbccddeeff0";

fn require_pymavlink() {
    let ok = Process::new("python3")
        .args(["-c", "import pymavlink"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "pymavlink is not installed: run tools/test.sh (pip install pymavlink) first"
    );
}

struct Peer {
    child: Child,
    /// Reads the peer's report while it runs (a report larger than the pipe would block it).
    out: std::thread::JoinHandle<String>,
    port: u16,
}

fn spawn_sim(scenario: &str, steps: usize, extra: &[&str]) -> Peer {
    require_pymavlink();
    let script = format!("{}/pymavlink/mavpeer.py", env!("CARGO_MANIFEST_DIR"));
    let mut child = Process::new("python3")
        .arg(script)
        .args([
            "sim",
            "--port",
            "0",
            "--steps",
            &steps.to_string(),
            "--scenario",
            scenario,
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let port = line.trim().strip_prefix("PORT ").expect("PORT line").parse().unwrap();
    let out = std::thread::spawn(move || read_rest(out));
    Peer { child, out, port }
}

fn read_rest(mut r: BufReader<ChildStdout>) -> String {
    let mut text = String::new();
    r.read_to_string(&mut text).unwrap();
    text
}

/// What a run saw on the Rust side.
struct Run {
    peer: Value,
    counters: LinkCounters,
    /// The counters at the last step (before the peer left).
    counters_in_flight: LinkCounters,
    /// (t_s, position) of every Ready step.
    states: Vec<(f64, Vector3<f64>)>,
    /// Commands sent.
    commands: Vec<Command>,
    /// A `Waiting` poll saw the airframe not fresh after it had been fresh.
    stale_seen: bool,
    /// Steps done when the airframe was first seen stale.
    first_stale_after: Option<usize>,
    fresh_again_after_stale: bool,
}

/// Drives a one-link lock-step source against the peer, flying the extended autopilot on a hover at
/// `hover_ned` (so commands follow the decoded state), until the peer exits.
fn drive(peer: Peer, key: Option<&str>, hover_ned: Vector3<f64>) -> Run {
    drive_pausing(peer, key, hover_ned, None)
}

/// [`drive`], with the runtime taking `pause` before it answers step `at`.
fn drive_pausing(mut peer: Peer, key: Option<&str>, hover_ned: Vector3<f64>, pause: Option<(usize, Duration)>) -> Run {
    let mut cfg = LinkConfig::loopback(0, peer.port, 1000);
    cfg.signing = key.map(|k| {
        let b: Vec<u8> = (0..32)
            .map(|i| u8::from_str_radix(&k[2 * i..2 * i + 2], 16).unwrap())
            .collect();
        SigningKey::from_bytes(b.try_into().unwrap())
    });
    let mut src = MavlinkSource::new(vec![cfg], true).unwrap();
    let mut ap = Autopilot::new(&AutopilotConfig::for_law(Law::Extended), HeliParams::table1());
    let r = Quintic {
        p0_ned: hover_ned,
        p1_ned: hover_ned,
        t0_s: 0.0,
        duration_s: 1.0,
        yaw_rad: 0.0,
    };
    let mut run = Run {
        peer: Value::Null,
        counters: LinkCounters::default(),
        counters_in_flight: LinkCounters::default(),
        states: Vec::new(),
        commands: Vec::new(),
        stale_seen: false,
        first_stale_after: None,
        fresh_again_after_stale: false,
    };
    let t_end = Instant::now() + Duration::from_secs(60);
    let mut was_fresh = false;
    loop {
        match src.poll(5_000_000) {
            Readiness::Ready => {
                let s = src.state(0);
                assert!(s.state.is_finite(), "a non-finite state reached the runtime: {s:?}");
                if s.fresh {
                    if run.stale_seen {
                        run.fresh_again_after_stale = true;
                    }
                    was_fresh = true;
                }
                run.states.push((s.t_s, s.state.p_ned));
                let u = ap.step(&s.state, &r.sample(s.t_s), &[]);
                if let Some((at, d)) = pause {
                    if run.states.len() == at + 1 {
                        std::thread::sleep(d);
                    }
                }
                run.commands.push(u);
                src.advance(&[u], 1);
                run.counters_in_flight = src.counters(0);
            }
            Readiness::Waiting { .. } => {
                if was_fresh && !src.state(0).fresh {
                    run.stale_seen = true;
                    run.first_stale_after.get_or_insert(run.states.len());
                }
                if let Ok(Some(_)) = peer.child.try_wait() {
                    break;
                }
            }
        }
        assert!(
            Instant::now() < t_end,
            "the run did not end: {} steps, {:?}",
            run.states.len(),
            src.counters(0)
        );
    }
    let text = peer.out.join().unwrap();
    run.peer = serde_json::from_str(&text).unwrap_or_else(|e| panic!("peer JSON {e}: {text}"));
    run.counters = src.counters(0);
    run
}

fn answers(run: &Run) -> Vec<u64> {
    run.peer["answers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["time_usec"].as_u64().unwrap())
        .collect()
}

/// Every step the peer sent with a good marker was answered exactly once, in order, time echoed.
fn assert_each_step_answered_once(run: &Run, skip: &[u64]) {
    let steps = run.peer["steps_sent"].as_u64().unwrap();
    let want: Vec<u64> = (0..steps)
        .map(|k| 1_000_000 + 1000 * k)
        .filter(|t| !skip.contains(t))
        .collect();
    assert_eq!(answers(run), want, "answers: {:?}", run.peer);
}

const HOME_HOVER: Vector3<f64> = Vector3::new(0.0, 0.0, -20.0);

#[test]
fn pymavlink_simulator_gets_heartbeats_and_one_lockstep_answer_per_step_near_trim_at_hover() {
    let run = drive(spawn_sim("normal", 1500, &["--linger-s", "1.1"]), None, HOME_HOVER);
    let p = &run.peer;
    assert_each_step_answered_once(&run, &[]);
    for a in p["answers"].as_array().unwrap() {
        assert_eq!(a["flags"], 1, "lock-step flag");
        assert_eq!(a["mode"], 129, "armed | custom mode");
        for c in a["controls"].as_array().unwrap() {
            assert!(
                c.as_f64().unwrap().abs() < 0.01,
                "hover must give near-trim commands: {a}"
            );
        }
    }
    // HEARTBEAT at 1 Hz from the start: about one per second of the run (plus the one at connect).
    let hb = p["heartbeats"].as_u64().unwrap() as f64;
    let wall = p["wall_s"].as_f64().unwrap();
    assert!(
        hb >= wall.floor() && hb <= wall.ceil() + 1.0,
        "{hb} heartbeats in {wall} s"
    );
    for t in p["heartbeat_types"].as_array().unwrap() {
        assert_eq!(t[0], 4, "MAV_TYPE_HELICOPTER");
        assert_eq!(t[1], 129);
    }
    assert_eq!(
        p["intervals"][0],
        serde_json::json!([115.0, 1000.0]),
        "HIL_STATE_QUATERNION at the loop rate"
    );
    assert_eq!(p["fc_sysids"], serde_json::json!([1]));
    // The decoded state is the peer's: home at 508 m AMSL, i.e. 20 m above the 488 m home.
    assert!(run.states.iter().all(|(_, x)| (x - HOME_HOVER).norm() < 1e-9));
    assert_eq!(run.states[1].0, 1e-3);
    let c = run.counters;
    assert_eq!(c.steps_answered, 1500);
    assert_eq!(
        (c.bad_crc, c.garbage_bytes, c.invalid_fields, c.wrong_system),
        (0, 0, 0, 0),
        "{c:?}"
    );
}

#[test]
fn bad_crc_is_counted_and_the_state_is_not_taken() {
    let run = drive(spawn_sim("bad_crc", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters.bad_crc, 1, "{:?}", run.counters);
    // The bad step completed with the previous state (its own state message was the bad frame).
    assert_eq!(run.counters.steps_with_old_state, 1);
}

#[test]
fn a_truncated_frame_does_not_hold_back_the_step_marker() {
    let run = drive(spawn_sim("truncated", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    // Cut to half, the frame is caught by its checksum once the bytes after it fill its length.
    let c = run.counters;
    assert_eq!(c.truncated + c.bad_crc, 1, "{c:?}");
    assert_eq!(c.steps_with_old_state, 1);
}

#[test]
fn garbage_between_frames_is_skipped_and_counted() {
    let run = drive(spawn_sim("garbage", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert!(run.counters.garbage_bytes >= 300, "{:?}", run.counters);
}

#[test]
fn unknown_message_ids_are_counted() {
    let run = drive(spawn_sim("unknown_id", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters.unknown_message_id, 1, "{:?}", run.counters);
}

#[test]
fn messages_from_another_system_are_refused() {
    let run = drive(spawn_sim("wrong_system", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters.wrong_system, 2, "{:?}", run.counters);
    // The rogue's state 1.1 km north never reached the runtime.
    assert!(run.states.iter().all(|(_, x)| (x - HOME_HOVER).norm() < 1e-9));
}

#[test]
fn nan_fields_are_refused_and_that_step_is_not_answered() {
    let run = drive(spawn_sim("nan", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[1_000_000 + 50_000]);
    assert_eq!(run.counters.invalid_fields, 3, "{:?}", run.counters);
}

#[test]
fn out_of_range_fields_are_refused() {
    let run = drive(spawn_sim("out_of_range", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters.invalid_fields, 3, "{:?}", run.counters);
    assert!(run.states.iter().all(|(_, x)| (x - HOME_HOVER).norm() < 1e-9));
}

#[test]
fn undefined_bitmask_bits_are_refused() {
    let run = drive(spawn_sim("undefined_flags", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[1_000_000 + 50_000]);
    assert_eq!(run.counters.undefined_flag_bits, 1, "{:?}", run.counters);
}

#[test]
fn a_flood_is_read_within_the_budget_and_the_steps_go_on() {
    let run = drive(spawn_sim("flood", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    let c = run.counters;
    assert!(c.rx_budget_exhausted >= 1 && c.rx_messages >= 20_000, "{c:?}");
}

#[test]
fn a_silent_simulator_makes_the_link_stale_and_it_resumes() {
    let run = drive(spawn_sim("silent", 100, &["--silence-s", "0.6"]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters_in_flight.stale_episodes, 1, "{:?}", run.counters_in_flight);
    assert!(run.stale_seen && run.fresh_again_after_stale);
}

#[test]
fn a_slow_runtime_does_not_make_a_lockstep_simulator_look_silent() {
    // The runtime takes 0.6 s (twice the state timeout) to answer step 30; the simulator waits for it.
    let run = drive_pausing(
        spawn_sim("normal", 60, &[]),
        None,
        HOME_HOVER,
        Some((30, Duration::from_millis(600))),
    );
    assert_each_step_answered_once(&run, &[]);
    assert_eq!(run.counters_in_flight.stale_episodes, 0, "{:?}", run.counters_in_flight);
    // Stale only once the simulator left at the end.
    assert!(
        run.first_stale_after.is_none_or(|k| k == 60),
        "{:?}",
        run.first_stale_after
    );
}

#[test]
fn a_simulator_that_disconnects_and_comes_back_is_reconnected() {
    let run = drive(spawn_sim("reconnect", 100, &[]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    let c = run.counters;
    assert_eq!((c.connects, c.disconnects), (2, 2), "{c:?}");
    assert_eq!(run.peer["connections"], 2);
    assert!(run.fresh_again_after_stale || !run.stale_seen);
}

#[test]
fn a_simulator_restarted_with_a_new_clock_is_followed_on_the_same_step_count() {
    let run = drive(spawn_sim("restart", 100, &[]), None, HOME_HOVER);
    // Steps 0..49 at 1 s + k ms, then the clock starts again at 1 s for steps 50..99.
    let want: Vec<u64> = (0..100u64)
        .map(|k| 1_000_000 + 1000 * if k < 50 { k } else { k - 50 })
        .collect();
    assert_eq!(answers(&run), want);
    let c = run.counters_in_flight;
    assert_eq!((c.clock_rebases, c.time_not_increasing, c.connects), (1, 0, 2), "{c:?}");
    // The runtime's time goes on: t_s = k · 1 ms throughout.
    assert!(run
        .states
        .iter()
        .enumerate()
        .all(|(k, (t, _))| (*t - k as f64 * 1e-3).abs() < 1e-12));
}

#[test]
fn odometry_is_preferred_once_it_comes() {
    // ODOMETRY says z = −20 m; HIL_STATE_QUATERNION says 30 m higher: the state must be ODOMETRY's.
    let run = drive(spawn_sim("odometry", 50, &["--alt-mm", "538000"]), None, HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    assert!(
        run.states.iter().all(|(_, x)| *x == HOME_HOVER),
        "{:?}",
        &run.states[..3]
    );
}

#[test]
fn signed_links_verify_both_ways() {
    let run = drive(spawn_sim("signed", 100, &["--key", KEY_HEX]), Some(KEY_HEX), HOME_HOVER);
    assert_each_step_answered_once(&run, &[]);
    let c = run.counters;
    assert_eq!((c.unsigned_rejected, c.bad_signature, c.replayed), (0, 0, 0), "{c:?}");
    let good = run.peer["good_signatures_seen"].as_u64().unwrap();
    assert!(good >= 100, "pymavlink verified {good} of our signatures");
    assert_eq!(run.peer["bad_signatures_seen"], 0);
}

#[test]
fn a_signed_link_refuses_an_unsigned_simulator() {
    let run = drive(
        spawn_sim("unsigned_to_signed", 5, &["--key", KEY_HEX, "--answer-timeout", "0.3"]),
        Some(KEY_HEX),
        HOME_HOVER,
    );
    assert!(
        answers(&run).is_empty(),
        "no step of an unsigned simulator may be answered"
    );
    assert!(run.states.is_empty());
    assert!(run.counters.unsigned_rejected >= 10, "{:?}", run.counters);
}
