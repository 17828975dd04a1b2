//! Flight logs read by pyulog (PX4's Python reader, from PyPI): a real lock-step flight of three
//! airframes is logged through record writers into ULog files, and pyulog must find the topics,
//! fields, parameters and info, sample counts matching the rates and the duration, and the values the
//! loop had in process; a slow writer leaves dropout messages; a cut log is read up to the cut.

use autopilot::AutopilotConfig;
use ipc_types::record::FlightRecord;
use ipc_types::ulog::{LogEnd, Rate, Topic, ULogFile};
use ipc_types::writer::RecordSink;
use nalgebra::Vector3;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tools::lockstep::{cases, References};
use tools::ulog_flight::{fly, FlownAirframe, LoggedFlight};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("ulog-pyulog-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn git_rev() -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into())
}

/// `n` airframes flying case B's quintic side by side, 10 m apart, for `duration_s`.
fn flight(n: usize, duration_s: f64, ring_capacity: usize) -> LoggedFlight {
    let q = cases::quintic();
    let refs = (0..n)
        .map(|i| autopilot::Quintic {
            p0_ned: q.p0_ned + Vector3::new(0.0, 10.0 * i as f64, 0.0),
            p1_ned: q.p1_ned + Vector3::new(0.0, 10.0 * i as f64, 0.0),
            ..q
        })
        .collect();
    LoggedFlight {
        plant: cases::plant_b(),
        autopilot: AutopilotConfig::default(),
        references: References::Quintics(refs),
        initial_offsets_m: vec![cases::offset(); n],
        duration_s,
        sys_name: "heli-formation".into(),
        ver_sw: git_rev(),
        scenario: "case-b-quintic".into(),
        gains_preset: "extended".into(),
        ring_capacity,
        poll: Duration::from_millis(1),
    }
}

/// pyulog's summary of `files` (tests/pyulog_summary.py), or a failure saying how to install it.
fn pyulog(files: &[PathBuf]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/pyulog_summary.py");
    let out = std::process::Command::new("python3")
        .arg(&script)
        .args(files)
        .output()
        .expect("python3 must be installed to run the pyulog tests");
    if out.status.code() == Some(3) {
        panic!(
            "pyulog is not installed: tools/test.sh installs it (pip install pyulog): {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    assert!(
        out.status.success(),
        "pyulog failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("the script prints JSON")
}

fn f32v(x: f64) -> f64 {
    x as f32 as f64
}

#[test]
fn pyulog_reads_a_lock_step_flight_with_its_rates_parameters_and_values() {
    let dir = tmp("flight");
    let duration_s = 12.0;
    let spec = flight(3, duration_s, 16_384);
    let flown: Vec<FlownAirframe> = fly(&spec, &dir, |s| s).unwrap();
    let files: Vec<PathBuf> = flown.iter().map(|f| f.path.clone()).collect();
    let py = pyulog(&files);
    let rates = spec.autopilot.rates;
    // One record per inner step from t = 0 to t = duration inclusive; the outer topics keep the first
    // of every outer period.
    let inner_n = (rates.inner_hz as f64 * duration_s).round() as u64 + 1;
    let outer_n = (rates.outer_hz as f64 * duration_s).round() as u64 + 1;
    for (i, f) in flown.iter().enumerate() {
        assert_eq!((f.records, f.writer.written, f.writer.dropped), (inner_n, inner_n, 0));
        let s = &py[f.path.to_str().unwrap()];
        assert_eq!(s["corrupt"], false);
        let topics = s["topics"].as_object().unwrap();
        let names: Vec<&str> = Topic::ALL.iter().map(|t| t.name()).collect();
        let mut got: Vec<&str> = topics.keys().map(|k| k.as_str()).collect();
        got.sort();
        let mut want = names.clone();
        want.sort();
        assert_eq!(got, want);
        for t in Topic::ALL {
            let ts = &topics[t.name()];
            let n = match t.rate() {
                Rate::Inner => inner_n,
                Rate::Outer => outer_n,
            };
            assert_eq!(ts["count"], n, "{} of airframe {i}", t.name());
            assert_eq!(ts["t0_us"], 0);
            assert_eq!(ts["t1_us"], (duration_s * 1e6) as u64);
            assert_eq!(ts["increasing"], true, "{}", t.name());
            assert_eq!(ts["fields"][0], "timestamp", "{}: timestamp first", t.name());
        }
        let fields = |t: &str| -> Vec<String> {
            topics[t]["fields"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_str().unwrap().to_string())
                .collect()
        };
        for (t, want) in [
            (
                "vehicle_local_position",
                vec!["x", "y", "z", "vx", "vy", "vz", "heading"],
            ),
            (
                "vehicle_local_position_setpoint",
                vec!["x", "y", "z", "vx", "vy", "vz", "yaw"],
            ),
            ("vehicle_attitude", vec!["q[0]", "q[1]", "q[2]", "q[3]"]),
            ("vehicle_attitude_setpoint", vec!["q_d[0]", "q_d[3]"]),
            ("vehicle_angular_velocity", vec!["xyz[0]", "xyz[1]", "xyz[2]"]),
            ("actuator_servos", vec!["control[0]", "control[7]"]),
            ("tracking_error", vec!["e_p_m[0]", "e_p_norm_m", "e_v_m_s[2]"]),
            (
                "attitude_control",
                vec!["s_theta[0]", "e_theta_rad[2]", "euler_d_rad[1]"],
            ),
        ] {
            let have = fields(t);
            for w in want {
                assert!(have.iter().any(|h| h == w), "{t} lacks {w}: {have:?}");
            }
        }
        let info = &s["info"];
        assert_eq!(info["sys_name"], "heli-formation");
        assert_eq!(info["ver_sw"], spec.ver_sw.as_str());
        assert_eq!(info["airframe"], i as u64);
        assert_eq!(info["scenario"], "case-b-quintic");
        assert_eq!(info["gains_preset"], "extended");
        let p = &s["params"];
        assert_eq!(p["MAV_TYPE"], 4.0);
        assert_eq!(p["RATES_INNER_HZ"], 1000.0);
        assert_eq!(p["RATES_OUTER_HZ"], 250.0);
        assert_eq!(p["GAINS_OUTER_K1V"], f32v(spec.autopilot.gains.outer.k1v));
        assert_eq!(p["LIMITS_PED_RAD"], f32v(spec.autopilot.limits.ped_rad));
        // The values the loop had: final position (the last record falls on an outer period) and the
        // largest position error over the logged samples.
        let pos = &topics["vehicle_local_position"]["last"];
        for (k, c) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(pos[c], f32v(f.final_p_ned_m[k]), "final {c} of airframe {i}");
        }
        let max_e = topics["tracking_error"]["max"]["e_p_norm_m"].as_f64().unwrap();
        assert_eq!(max_e, f32v(f.max_err_outer_m), "airframe {i}");
        assert!(
            f.max_err_outer_m > 0.1,
            "the initial offset is (1, -1, 0.5) m: {}",
            f.max_err_outer_m
        );
        assert_eq!(s["dropouts_ms"].as_array().unwrap().len(), 0);
        let msgs = s["messages"].as_array().unwrap();
        assert!(
            msgs.last().unwrap().as_str().unwrap().starts_with("log closed:"),
            "{msgs:?}"
        );
        // Our reader reads the same.
        let ours = ULogFile::read(&f.path).unwrap();
        assert_eq!(ours.end, LogEnd::Closed);
        for t in Topic::ALL {
            assert_eq!(
                ours.topic(t.name()).unwrap().len() as u64,
                topics[t.name()]["count"].as_u64().unwrap()
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A sink that takes `delay` per record: a writer slower than the loop.
struct Slow {
    inner: Box<dyn RecordSink>,
    delay: Duration,
}

impl RecordSink for Slow {
    fn record(&mut self, r: &FlightRecord) -> std::io::Result<()> {
        std::thread::sleep(self.delay);
        self.inner.record(r)
    }
    fn dropout(&mut self, lost: u64, since: Option<&FlightRecord>, next: &FlightRecord) -> std::io::Result<()> {
        self.inner.dropout(lost, since, next)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
    fn path(&self) -> &Path {
        self.inner.path()
    }
}

#[test]
fn a_slow_writer_leaves_dropout_messages_and_the_loop_runs_on() {
    let dir = tmp("slow");
    let spec = flight(1, 3.0, 64);
    let flown = fly(&spec, &dir, |s| {
        Box::new(Slow {
            inner: s,
            delay: Duration::from_micros(300),
        })
    })
    .unwrap();
    let f = &flown[0];
    // The loop made every record (it never waited for the writer) and the ring dropped some.
    assert_eq!(f.records, 3001);
    assert!(f.writer.dropped > 0 && f.writer.dropouts > 0, "{:?}", f.writer);
    assert_eq!(f.writer.written + f.writer.dropped, f.records);
    let py = pyulog(std::slice::from_ref(&f.path));
    let s = &py[f.path.to_str().unwrap()];
    let dropouts: Vec<u64> = s["dropouts_ms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    // Reported gaps are those before a record that made it; each lost record is 1 ms of data.
    let last_written_t_us = s["topics"]["vehicle_attitude"]["t1_us"].as_u64().unwrap();
    let lost_at_end = 3000 - last_written_t_us / 1000;
    assert_eq!(dropouts.len() as u64, f.writer.dropouts);
    assert_eq!(dropouts.iter().sum::<u64>(), f.writer.dropped - lost_at_end);
    assert_eq!(
        s["topics"]["vehicle_attitude"]["count"].as_u64().unwrap(),
        f.writer.written
    );
    let ours = ULogFile::read(&f.path).unwrap();
    assert_eq!(
        ours.dropouts_ms.iter().map(|d| *d as u64).sum::<u64>(),
        dropouts.iter().sum::<u64>()
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_log_cut_at_arbitrary_bytes_is_read_up_to_the_cut_by_pyulog_and_by_ours() {
    let dir = tmp("cut");
    let spec = flight(1, 2.0, 4096);
    let flown = fly(&spec, &dir, |s| s).unwrap();
    let full = std::fs::read(&flown[0].path).unwrap();
    let whole = ULogFile::read(&flown[0].path).unwrap();
    let att = whole.topic("vehicle_attitude").unwrap();
    // Definitions end where the first data message starts: well under 4 kB.
    let mut cuts = vec![];
    let mut x: u64 = 12345;
    for _ in 0..6 {
        x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        cuts.push(4096 + (x >> 33) as usize % (full.len() - 4096));
    }
    let files: Vec<PathBuf> = cuts
        .iter()
        .map(|&at| {
            let p = dir.join(format!("cut-{at}.ulg"));
            std::fs::write(&p, &full[..at]).unwrap();
            p
        })
        .collect();
    let py = pyulog(&files);
    for (p, &at) in files.iter().zip(&cuts) {
        let s = &py[p.to_str().unwrap()];
        let ours = ULogFile::read(p).unwrap();
        assert!(
            matches!(ours.end, LogEnd::Truncated | LogEnd::Unclosed),
            "{at}: {:?}",
            ours.end
        );
        for t in Topic::ALL {
            let n_py = s["topics"][t.name()]["count"].as_u64().unwrap();
            let o = ours.topic(t.name()).unwrap();
            assert_eq!(o.len() as u64, n_py, "cut at {at}: {}", t.name());
        }
        let n = ours.topic("vehicle_attitude").unwrap().len();
        assert!(n > 0 && n < att.len(), "cut at {at} of {}: {n} samples", full.len());
        assert_eq!(
            s["topics"]["vehicle_attitude"]["t1_us"].as_u64().unwrap(),
            att.timestamp_us[n - 1],
            "cut at {at}: the samples before the cut are the whole log's"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}
