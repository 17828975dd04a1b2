//! The emulator's MAVLink mode against an independent flight controller: pymavlink (PyPI) plays PX4's
//! side (`tools/pymavlink/mavpeer.py fc`), and the fields it received are checked against the model,
//! the plan's start positions (through an independent small-offset geodesy) and the protocol.

use nalgebra::Vector3;
use plant::mavlink::codec::FIELDS_FULL;
use plant::mavlink::geo::{Home, EARTH_RADIUS_M};
use plant::mavlink::sensors::{isa, DEFAULT_MAG_NED_GAUSS};
use plant::mavlink::sim::{MavlinkSim, SimConfig};
use plant::{Fleet, PlantConfig};
use serde_json::Value;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn peer_script() -> String {
    format!("{}/../tools/pymavlink/mavpeer.py", env!("CARGO_MANIFEST_DIR"))
}

/// pymavlink must be there (tools/test.sh installs it); a missing peer fails the test, never skips it.
fn require_pymavlink() {
    let ok = Command::new("python3")
        .args(["-c", "import pymavlink"])
        .status()
        .map(|s| s.success())
        .unwrap_or(false);
    assert!(
        ok,
        "pymavlink is not installed: run tools/test.sh (pip install pymavlink) first"
    );
}

fn spawn_fc(port: u16, steps: usize, extra: &[&str]) -> Child {
    Command::new("python3")
        .arg(peer_script())
        .args(["fc", "--port", &port.to_string(), "--steps", &steps.to_string()])
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .expect("python3")
}

fn finish(c: Child) -> Value {
    let out = c.wait_with_output().expect("peer");
    assert!(
        out.status.success(),
        "peer failed: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).expect("peer JSON")
}

/// Lock-step loop of the simulator library until `steps` steps or the FCs leave.
fn run_lockstep(sim: &mut MavlinkSim, n: usize, steps: u64) {
    let t = Instant::now();
    while sim.connected() < n {
        sim.idle_until_ns(ipc_types::clock::monotonic_ns() + 2_000_000);
        assert!(
            t.elapsed() < Duration::from_secs(20),
            "the flight controllers did not connect"
        );
    }
    while sim.fleet().step_index < steps {
        sim.send_step();
        while sim.wait_answers(Instant::now() + Duration::from_millis(50)).is_none() {}
        sim.step();
        if sim.connected() == 0 {
            break;
        }
    }
    // Let the FCs read the last step and leave.
    let end = Instant::now() + Duration::from_millis(300);
    while Instant::now() < end && sim.connected() > 0 {
        sim.idle_until_ns(ipc_types::clock::monotonic_ns() + 2_000_000);
    }
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

#[test]
fn a_pymavlink_flight_controller_gets_the_model_sensors_and_the_plan_start() {
    require_pymavlink();
    let starts = [Vector3::new(12.0, -30.0, -20.0), Vector3::new(-5.0, 40.0, -25.0)];
    let fleet = Fleet::new(&PlantConfig::default(), &starts, 1e-3);
    let cfg = SimConfig {
        base_port: 0,
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(fleet, cfg).unwrap();
    let steps = 400;
    let a = spawn_fc(sim.port(0), steps, &[]);
    let b = spawn_fc(sim.port(1), steps, &["--controls", "0.1,0,0,0", "--sysid", "2"]);
    run_lockstep(&mut sim, 2, steps as u64);
    let (ra, rb) = (finish(a), finish(b));
    let home = Home::default();
    for (i, r) in [&ra, &rb].into_iter().enumerate() {
        assert_eq!(r["steps"], steps, "airframe {i}");
        // Step markers every 1000 µs from the time base, no gap, no repeat.
        let times: Vec<u64> = r["sensor_times"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(times.len(), steps);
        assert!(times.iter().enumerate().all(|(k, t)| *t == 1_000_000 + 1000 * k as u64));
        assert_eq!(
            r["hsq_times"].as_array().unwrap().len(),
            steps,
            "HIL_STATE_QUATERNION every step"
        );
        // HIL_SENSOR at step 0 (hover, level): specific force −g on body z, zero rates, the field, ISA.
        let s = &r["hil_sensor"][0];
        assert_eq!(s["id"], 0);
        assert_eq!(s["fields_updated"].as_u64().unwrap(), u64::from(FIELDS_FULL));
        assert!(f(&s["xacc"]).abs() < 1e-6 && f(&s["yacc"]).abs() < 1e-6);
        assert!((f(&s["zacc"]) + 9.81).abs() < 1e-5, "zacc {}", s["zacc"]);
        assert!(f(&s["xgyro"]) == 0.0 && f(&s["ygyro"]) == 0.0 && f(&s["zgyro"]) == 0.0);
        for (k, m) in ["xmag", "ymag", "zmag"].iter().enumerate() {
            assert!((f(&s[m]) - DEFAULT_MAG_NED_GAUSS[k]).abs() < 1e-6);
        }
        let alt = home.alt_m - starts[i].z;
        let (p_hpa, t_c) = isa(alt);
        assert!((f(&s["pressure_alt"]) - alt).abs() < 1e-3 && (f(&s["abs_pressure"]) - p_hpa).abs() < 1e-3);
        assert!((f(&s["temperature"]) - t_c).abs() < 1e-4);
        // Position: lat/lon/alt against the start by small-offset geodesy (independent of the projection
        // code; its own error at 50 m is below 1e-9 deg), to one field step.
        let lat0 = home.lat_deg.to_radians();
        let lat_e7 = (home.lat_deg + (starts[i].x / EARTH_RADIUS_M).to_degrees()) * 1e7;
        let lon_e7 = (home.lon_deg + (starts[i].y / (EARTH_RADIUS_M * lat0.cos())).to_degrees()) * 1e7;
        for msg in [&r["hsq"][0], &r["gps"][0]] {
            assert!((f(&msg["lat"]) - lat_e7).abs() <= 1.0, "lat {} vs {lat_e7}", msg["lat"]);
            assert!((f(&msg["lon"]) - lon_e7).abs() <= 1.0, "lon {} vs {lon_e7}", msg["lon"]);
            assert!((f(&msg["alt"]) - alt * 1000.0).abs() <= 0.5, "alt {}", msg["alt"]);
        }
        let q = &r["hsq"][0]["attitude_quaternion"];
        assert_eq!((f(&q[0]), f(&q[1]), f(&q[2]), f(&q[3])), (1.0, 0.0, 0.0, 0.0));
        assert_eq!(r["gps"][0]["fix_type"], 3);
        // GPS at 10 Hz: steps 0 and 100 within 400 steps.
        assert_eq!(r["gps"].as_array().unwrap().len(), 2);
        assert_eq!(f(&r["gps"][1]["time_usec"]), 1_000_000.0 + 100_000.0);
        assert!(!r["heartbeats"].as_array().unwrap().is_empty());
        assert_eq!(
            r["heartbeats"][0]["type"], 0,
            "the simulator's heartbeat is MAV_TYPE_GENERIC"
        );
        assert_eq!(r["acks"][0]["command"], 511);
        assert_eq!(r["acks"][0]["result"], 0, "SET_MESSAGE_INTERVAL accepted");
        assert_eq!(r["sysids"], serde_json::json!([200]));
        let c = sim.counters(i);
        assert_eq!(c.steps_answered, steps as u64, "{c:?}");
        assert_eq!(
            (c.bad_crc, c.invalid_fields, c.stale_answers, c.lockstep_timeouts),
            (0, 0, 0, 0)
        );
    }
    // Airframe 0 hovered on trim (nominal plant, exact equilibrium); airframe 1 got collective
    // 0.1 · 0.15 rad (f32 on the wire) and climbed.
    let fl = sim.fleet();
    assert_eq!(fl.airframes[0].state.p_ned, starts[0]);
    assert_eq!(fl.airframes[1].applied.col_rad, f64::from(0.1f32) * 0.15);
    assert!(fl.airframes[1].state.p_ned.z < starts[1].z - 0.05);
    assert_eq!(fl.step_index, steps as u64);
}

#[test]
fn a_hung_flight_controller_times_out_once_and_its_airframe_goes_to_trim_while_the_other_flies_on() {
    require_pymavlink();
    let starts = [Vector3::new(0.0, 0.0, -20.0), Vector3::new(10.0, 0.0, -20.0)];
    let fleet = Fleet::new(&PlantConfig::default(), &starts, 1e-3);
    let cfg = SimConfig {
        base_port: 0,
        lockstep_timeout: Duration::from_millis(200),
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(fleet, cfg).unwrap();
    let a = spawn_fc(sim.port(0), 300, &[]);
    let b = spawn_fc(
        sim.port(1),
        300,
        &["--hang-after", "50", "--timeout", "4", "--controls", "0.2,0,0,0"],
    );
    run_lockstep(&mut sim, 2, 300);
    let (ca, cb) = (sim.counters(0), sim.counters(1));
    assert_eq!((ca.steps_answered, ca.lockstep_timeouts), (300, 0), "{ca:?}");
    // One timeout, then not waited for: 249 steps without it, not 249 timeouts.
    assert_eq!((cb.steps_answered, cb.lockstep_timeouts), (50, 1), "{cb:?}");
    // Held for 100 ms of simulation time, then trim.
    assert_eq!(sim.applied(1), ipc_types::supervision::Applied::Trim);
    assert_eq!(sim.fleet().airframes[1].applied, plant::Command::default());
    assert_eq!(finish(a)["steps"], 300);
    assert_eq!(finish(b)["steps"], 50);
}

#[test]
fn a_signing_emulator_flies_a_signing_flight_controller_and_ignores_an_unsigned_one() {
    require_pymavlink();
    let key_hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
    let key: Vec<u8> = (0..32)
        .map(|i| u8::from_str_radix(&key_hex[2 * i..2 * i + 2], 16).unwrap())
        .collect();
    let starts = [Vector3::new(0.0, 0.0, -20.0), Vector3::new(10.0, 0.0, -20.0)];
    let fleet = Fleet::new(&PlantConfig::default(), &starts, 1e-3);
    let cfg = SimConfig {
        base_port: 0,
        lockstep_timeout: Duration::from_millis(200),
        startup_timeout: Duration::from_millis(500),
        signing: Some(plant::mavlink::signing::SigningKey::from_bytes(key.try_into().unwrap())),
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(fleet, cfg).unwrap();
    let signed = spawn_fc(sim.port(0), 200, &["--key", key_hex]);
    let unsigned = spawn_fc(sim.port(1), 200, &["--timeout", "3"]);
    run_lockstep(&mut sim, 2, 200);
    let (cs, cu) = (sim.counters(0), sim.counters(1));
    assert_eq!(
        (cs.steps_answered, cs.unsigned_rejected, cs.bad_signature),
        (200, 0, 0),
        "{cs:?}"
    );
    assert_eq!(cu.steps_answered, 0, "{cu:?}");
    assert!(cu.unsigned_rejected >= 200, "{cu:?}");
    let rs = finish(signed);
    assert_eq!(rs["steps"], 200);
    assert!(
        rs["signed_ok"].as_u64().unwrap() >= 400,
        "pymavlink verified {} signatures",
        rs["signed_ok"]
    );
    // The unsigned FC heard the simulator (signed frames are readable) and answered; none counted.
    assert_eq!(finish(unsigned)["steps"], 200);
}

#[test]
fn odometry_comes_at_the_interval_asked_with_float_positions() {
    require_pymavlink();
    let starts = [Vector3::new(100.25, -7.5, -12.0)];
    let fleet = Fleet::new(&PlantConfig::default(), &starts, 1e-3);
    let cfg = SimConfig {
        base_port: 0,
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(fleet, cfg).unwrap();
    let fc = spawn_fc(
        sim.port(0),
        100,
        &["--odometry-interval-us", "5000", "--hsq-interval-us", "-1"],
    );
    run_lockstep(&mut sim, 1, 100);
    let r = finish(fc);
    assert_eq!(r["steps"], 100);
    // Every 5 steps, from the step after the request arrived; HIL_STATE_QUATERNION switched off.
    let t: Vec<u64> = r["odometry_times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert!(t.len() >= 19, "{t:?}");
    assert!(t.windows(2).all(|w| w[1] - w[0] == 5000));
    assert!(r["hsq_times"].as_array().unwrap().len() <= 1);
    let o = &r["odometry"][0];
    assert_eq!((f(&o["x"]), f(&o["y"]), f(&o["z"])), (100.25, -7.5, -12.0));
    assert_eq!(o["frame_id"], 1);
    assert_eq!(o["estimator_type"], 6);
}
