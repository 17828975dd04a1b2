//! Flight logs read by pyulog (PX4's Python reader, from PyPI): a real lock-step flight of three
//! airframes (`tools::lockstep`, the loop of `sim --log`) is logged into ULog files, and pyulog must
//! find the topics, fields, parameters and info, sample counts matching the rates and the duration,
//! and the values the loop had in process; a slow writer behind a record writer's ring leaves dropout
//! messages while the loop runs on; a cut log is read up to the cut.

use autopilot::AutopilotConfig;
use ipc_types::record::{FlightRecord, CSV_HEADER};
use ipc_types::ulog::{LogEnd, Rate, Topic, ULogFile};
use ipc_types::writer::{RecordSink, RecordWriter};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tools::lockstep::logs::{self, RecordFn, SYS_NAME};
use tools::lockstep::{cases, run, run_with, LogSpec, SimSpec};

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

/// Every n-th inner step in the CSV logs.
const CSV_EVERY: u32 = 20;

/// `n` airframes flying case B's quintic side by side, 10 m apart, for `duration_s`, logged into `dir`.
fn flight(n: usize, duration_s: f64, dir: &Path) -> SimSpec {
    let mut spec = cases::spec(cases::plant_b(), AutopilotConfig::default(), n, duration_s);
    spec.log = Some(LogSpec {
        dir: dir.to_path_buf(),
        csv_every: CSV_EVERY,
        sys_name: SYS_NAME.into(),
        ver_sw: git_rev(),
        scenario: "case-b-quintic".into(),
        gains_preset: "extended".into(),
    });
    spec
}

/// What the loop handed one airframe's sinks, as it made it (f64): the figures the logs must hold.
#[derive(Debug)]
struct Seen {
    records: u64,
    last: FlightRecord,
    /// The last record of an outer period's first step (what the outer-rate topics keep last).
    last_outer: FlightRecord,
    /// Largest ‖e_P‖ over the outer-rate records, and over all.
    max_err_outer_m: f64,
    max_err_all_m: f64,
}

impl Seen {
    /// The figures of `records`, `ratio` inner steps per outer step.
    fn of(records: &[FlightRecord], ratio: usize) -> Self {
        let max = |it: &mut dyn Iterator<Item = &FlightRecord>| it.map(|r| r.pos_err_m()).fold(0.0, f64::max);
        Self {
            records: records.len() as u64,
            last: *records.last().unwrap(),
            last_outer: records[(records.len() - 1) / ratio * ratio],
            max_err_outer_m: max(&mut records.iter().step_by(ratio)),
            max_err_all_m: max(&mut records.iter()),
        }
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
    let spec = flight(3, duration_s, &dir);
    let log = spec.log.clone().unwrap();
    let rates = spec.autopilot.rates;
    let ratio = rates.ratio() as u64;
    // sim's own sinks (ap<I>.ulg, ap<I>.csv), and the records in memory beside them.
    let mut records = vec![Vec::new(); 3];
    let report = {
        let mut sinks: Vec<Vec<Box<dyn RecordSink + '_>>> = logs::open(&spec, &log).unwrap();
        for (out, keep) in sinks.iter_mut().zip(records.iter_mut()) {
            out.push(Box::new(RecordFn(|r: &FlightRecord| keep.push(*r))));
        }
        run_with(&spec, &mut sinks, &|| false).unwrap()
    };
    let seen: Vec<Seen> = records.iter().map(|r| Seen::of(r, ratio as usize)).collect();
    let files: Vec<PathBuf> = (0..3).map(|i| logs::ulog_path(&dir, i)).collect();
    let py = pyulog(&files);
    // One record per inner step from t = 0 to the last step before `duration`; the outer topics keep
    // the first of every outer period.
    let inner_n = (rates.inner_hz as f64 * duration_s).round() as u64;
    let outer_n = inner_n.div_ceil(ratio);
    let inner_dt_us = 1_000_000 / rates.inner_hz as u64;
    for (i, f) in seen.iter().enumerate() {
        let path = &files[i];
        assert_eq!(f.records, inner_n, "airframe {i}");
        let s = &py[path.to_str().unwrap()];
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
            let (n, last_k) = match t.rate() {
                Rate::Inner => (inner_n, inner_n - 1),
                Rate::Outer => (outer_n, (outer_n - 1) * ratio),
            };
            assert_eq!(ts["count"], n, "{} of airframe {i}", t.name());
            assert_eq!(ts["t0_us"], 0);
            assert_eq!(ts["t1_us"], last_k * inner_dt_us, "{}", t.name());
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
        assert_eq!(info["ver_sw"], log.ver_sw.as_str());
        assert_eq!(info["airframe"], i as u64);
        assert_eq!(info["scenario"], "case-b-quintic");
        assert_eq!(info["gains_preset"], "extended");
        let p = &s["params"];
        assert_eq!(p["MAV_TYPE"], 4.0);
        assert_eq!(p["RATES_INNER_HZ"], 1000.0);
        assert_eq!(p["RATES_OUTER_HZ"], 250.0);
        assert_eq!(p["GAINS_OUTER_K1V"], f32v(spec.autopilot.gains.outer.k1v));
        assert_eq!(p["LIMITS_PED_RAD"], f32v(spec.autopilot.limits.ped_rad));
        assert_eq!(
            p["PLANT_UNCERTAINTY_MASS_BIAS"],
            f32v(0.3),
            "the plant flown is a parameter too"
        );
        // The values the loop had: the last position the outer-rate topic keeps, the last body rates,
        // and the largest position error over the logged samples.
        let (last, last_outer) = (f.last, f.last_outer);
        let pos = &topics["vehicle_local_position"]["last"];
        for (k, c) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(pos[c], f32v(last_outer.p_ned_m[k]), "final {c} of airframe {i}");
        }
        let w = &topics["vehicle_angular_velocity"]["last"];
        for k in 0..3 {
            assert_eq!(
                w[format!("xyz[{k}]")],
                f32v(last.omega_rad_s[k]),
                "last Ω of airframe {i}"
            );
        }
        let max_e = topics["tracking_error"]["max"]["e_p_norm_m"].as_f64().unwrap();
        assert_eq!(max_e, f32v(f.max_err_outer_m), "airframe {i}");
        assert!(
            f.max_err_outer_m > 0.1,
            "the initial offset is (1, -1, 0.5) m: {}",
            f.max_err_outer_m
        );
        // The records are the loop's own figures: its report says the same.
        let a = &report.airframes[i];
        assert!((a.max_pos_err_m - f.max_err_all_m).abs() <= 1e-12, "{a:?} vs {f:?}");
        assert!(
            (a.final_pos_err_m - last.pos_err_m()).abs() <= 1e-12,
            "{a:?} vs {last:?}"
        );
        assert_eq!(s["dropouts_ms"].as_array().unwrap().len(), 0);
        let msgs = s["messages"].as_array().unwrap();
        assert!(
            msgs.last().unwrap().as_str().unwrap().starts_with("log closed:"),
            "{msgs:?}"
        );
        // Our reader reads the same.
        let ours = ULogFile::read(path).unwrap();
        assert_eq!(ours.end, LogEnd::Closed);
        for t in Topic::ALL {
            assert_eq!(
                ours.topic(t.name()).unwrap().len() as u64,
                topics[t.name()]["count"].as_u64().unwrap()
            );
        }
        // The CSV file beside it: the flight-record schema, every CSV_EVERY-th step.
        let csv = std::fs::read_to_string(logs::csv_path(&dir, i)).unwrap();
        let mut lines = csv.lines();
        assert_eq!(lines.next(), Some(CSV_HEADER));
        let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(rows.len() as u64, inner_n.div_ceil(CSV_EVERY as u64));
        let col = |name: &str| CSV_HEADER.split(',').position(|c| c == name).unwrap();
        assert!(rows.iter().all(|r| r.len() == CSV_HEADER.split(',').count()));
        assert_eq!(rows[1][col("t_s")], "0.020000");
        assert_eq!(rows[1][col("step_index")], CSV_EVERY.to_string());
        assert_eq!(rows[1][col("airframe")], i.to_string());
        let last_row = rows.last().unwrap();
        let k_last = (rows.len() as u64 - 1) * CSV_EVERY as u64;
        assert_eq!(last_row[col("step_index")], k_last.to_string());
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
    let spec = flight(1, 3.0, &dir);
    let log = spec.log.clone().unwrap();
    let path = logs::ulog_path(&dir, 0);
    let slow = Slow {
        inner: Box::new(logs::open_ulog(&spec, &log, 0).unwrap()),
        delay: Duration::from_micros(300),
    };
    let (mut tx, writer) = RecordWriter::spawn("ulog-0", vec![Box::new(slow)], 64, Duration::from_millis(1)).unwrap();
    let mut made = 0u64;
    {
        // The loop's side of the writer, as an autopilot process has it: each record pushed into the
        // ring (wait-free; a full ring drops it, and the writer tells the ULog sink where).
        let ring = RecordFn(|r: &FlightRecord| {
            made += 1;
            tx.push(*r);
        });
        let mut sinks: Vec<Vec<Box<dyn RecordSink + '_>>> = vec![vec![Box::new(ring)]];
        run_with(&spec, &mut sinks, &|| false).unwrap();
    }
    let w = writer.finish().unwrap();
    // The loop made every record (it never waited for the writer) and the ring dropped some.
    assert_eq!(made, 3000);
    assert_eq!(tx.dropped(), w.dropped);
    assert!(w.dropped > 0 && w.dropouts > 0, "{w:?}");
    assert_eq!(w.written + w.dropped, made);
    let py = pyulog(std::slice::from_ref(&path));
    let s = &py[path.to_str().unwrap()];
    let dropouts: Vec<u64> = s["dropouts_ms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    // Reported gaps are those before a record that made it; each lost record is 1 ms of data.
    let last_written_t_us = s["topics"]["vehicle_attitude"]["t1_us"].as_u64().unwrap();
    let lost_at_end = (made - 1) - last_written_t_us / 1000;
    assert_eq!(dropouts.len() as u64, w.dropouts);
    assert_eq!(dropouts.iter().sum::<u64>(), w.dropped - lost_at_end);
    assert_eq!(s["topics"]["vehicle_attitude"]["count"].as_u64().unwrap(), w.written);
    let ours = ULogFile::read(&path).unwrap();
    assert_eq!(
        ours.dropouts_ms.iter().map(|d| *d as u64).sum::<u64>(),
        dropouts.iter().sum::<u64>()
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_log_cut_at_arbitrary_bytes_is_read_up_to_the_cut_by_pyulog_and_by_ours() {
    let dir = tmp("cut");
    run(&flight(1, 2.0, &dir)).unwrap();
    let path = logs::ulog_path(&dir, 0);
    let full = std::fs::read(&path).unwrap();
    let whole = ULogFile::read(&path).unwrap();
    assert_eq!(whole.end, LogEnd::Closed, "run closes its logs");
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
