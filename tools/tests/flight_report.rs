//! `flight-report` on run folders: a good one (a real lock-step flight of three airframes logged as
//! `sim --log` logs it, with a latency.json) gives every figure and tables whose figures match the
//! run's in-process ones (tools::lockstep's report, computed from the loop's own f64 values at every
//! step, not from the logs); a missing, truncated or foreign log gives exit code 2 and a message
//! naming the file and what is wrong.

use autopilot::AutopilotConfig;
use hdrhistogram::Histogram;
use ipc_types::latency::MetricId;
use std::path::{Path, PathBuf};
use std::process::Command;
use tools::flight_report::metrics::{Accuracy, Settling};
use tools::flight_report::plots::FILES;
use tools::latency_report::report;
use tools::latency_report::run_dir::{RunData, Series, Source};
use tools::lockstep::logs::SYS_NAME;
use tools::lockstep::{self, cases, LogSpec, SimReport};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flight-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const DURATION_S: f64 = 14.0;

/// Flies case B with three airframes into `dir` (`ap<I>.ulg`, `ap<I>.csv`), as `sim --log` does;
/// the run's own report.
fn fly_into(dir: &Path) -> SimReport {
    let mut spec = cases::spec(cases::plant_b(), AutopilotConfig::default(), 3, DURATION_S);
    spec.log = Some(LogSpec {
        dir: dir.to_path_buf(),
        csv_every: 20,
        sys_name: SYS_NAME.into(),
        ver_sw: "test".into(),
        scenario: "case-b-quintic".into(),
        gains_preset: "extended".into(),
    });
    lockstep::run(&spec).unwrap()
}

fn report(dir: &Path, extra: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_flight-report"))
        .arg(dir)
        .args(extra)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn latency_json(dir: &Path) {
    let h = |v: &[u64]| {
        let mut h = Histogram::<u64>::new(3).unwrap();
        for x in v {
            h.record(x * 1000).unwrap();
        }
        h
    };
    let s = |source: Source, airframe: Option<u32>, m: MetricId, v: &[u64]| Series {
        source,
        airframe,
        metric: m.name().into(),
        hist: h(v),
    };
    let data = RunData {
        dir: dir.to_path_buf(),
        series: vec![
            s(Source::Autopilot(0), Some(0), MetricId::WakeLateness, &[10, 20, 30]),
            s(Source::Autopilot(1), Some(1), MetricId::WakeLateness, &[15, 25]),
            s(Source::Plant, None, MetricId::SenseToActuate, &[200, 270]),
            s(Source::BaselinePeriodic, None, MetricId::WakeLateness, &[35]),
        ],
    };
    let r = report::build(&data, 1_000_000, 0.001);
    std::fs::write(dir.join("latency.json"), serde_json::to_string_pretty(&r).unwrap()).unwrap();
}

#[test]
fn a_good_run_folder_gives_every_figure_and_tables_matching_the_in_process_figures() {
    let dir = tmp("good");
    let sim = fly_into(&dir);
    latency_json(&dir);
    let (code, stdout, stderr) = report(&dir, &["--airframes", "3"]);
    assert_eq!(code, 0, "{stderr}");
    let rep = dir.join("report");
    assert_eq!(stdout.trim(), rep.join("report.md").display().to_string());
    for f in FILES {
        let png = std::fs::read(rep.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{f}");
        assert!(png.len() > 20_000, "{f}: {} bytes, nothing drawn?", png.len());
    }
    let md = std::fs::read_to_string(rep.join("report.md")).unwrap();
    for want in [
        "## Position accuracy",
        "## Attitude accuracy",
        "## Commands",
        "| all autopilots | wake_lateness | 5 |",
        "Verdict: **",
        "![fig07_trajectories_3d.png](fig07_trajectories_3d.png)",
    ] {
        assert!(md.contains(want), "report.md lacks {want:?}:\n{md}");
    }
    assert!(
        !md.contains("| autopilot-0 |"),
        "single autopilots' rows stay in latency.json"
    );

    // The same flight in process (the loop's own metrics on every f64 step).
    let acc: Vec<Accuracy> = serde_json::from_str(&std::fs::read_to_string(rep.join("report.json")).unwrap()).unwrap();
    assert_eq!(acc.len(), 3);
    let close = |a: f64, b: f64, rel: f64, what: &str| {
        assert!(
            (a - b).abs() <= rel * b.abs().max(1e-12),
            "{what}: report {a} vs sim {b}"
        );
    };
    for (a, s) in acc.iter().zip(&sim.airframes) {
        let after = s
            .after_transient
            .as_ref()
            .expect("the flight outlasts the transient")
            .tracking;
        // Position errors: the logs hold them at 250 Hz (sim looks at every 1 kHz step), as floats.
        close(a.pos_all.max, s.max_pos_err_m, 0.01, "max ‖e_P‖");
        close(
            a.pos_after.max,
            after.max_pos_err_m,
            0.05,
            "max ‖e_P‖ after the transient",
        );
        close(
            a.pos_after.rms,
            after.rms_pos_err_m,
            0.02,
            "RMS ‖e_P‖ after the transient",
        );
        match a.settling {
            Settling::At(t) => assert!(
                (t - s.settle_time_s).abs() <= 0.004 + 1e-9,
                "{t} vs {}",
                s.settle_time_s
            ),
            other => panic!("settling {other:?}, sim {}", s.settle_time_s),
        }
        for k in 0..3 {
            // Attitude errors at every inner step, from float Euler angles.
            assert!(
                (a.att_all_rad[k] - s.max_att_err_rad[k]).abs() < 2e-6,
                "att {k}: {a:?} vs {s:?}"
            );
            assert!(
                (a.att_after_rad[k] - after.max_att_err_rad[k]).abs() < 2e-6,
                "att after {k}"
            );
        }
        for c in 0..4 {
            close(a.peak_demand_rad[c], s.peak_cmd[c], 1e-6, "peak demand");
            assert!((a.saturated_fraction[c] - s.saturated_fraction[c]).abs() < 1e-3);
        }
    }
    let min_sep = acc
        .iter()
        .filter_map(|a| a.min_separation_m)
        .fold(f64::INFINITY, f64::min);
    close(min_sep, sim.min_separation_m.unwrap(), 1e-4, "min separation");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_missing_truncated_or_foreign_log_is_named_and_exits_2() {
    let dir = tmp("bad");
    fly_into(&dir);
    // Missing: airframe 1 of 3.
    let ap1 = std::fs::read(dir.join("ap1.ulg")).unwrap();
    std::fs::remove_file(dir.join("ap1.ulg")).unwrap();
    let (code, _, err) = report(&dir, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ap1.ulg") && err.contains("missing"), "{err}");
    let (code, _, err) = report(&dir.join("nowhere"), &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nowhere"), "{err}");
    let empty = tmp("empty");
    let (code, _, err) = report(&empty, &[]);
    assert!(code == 2 && err.contains("no ULog flight logs"), "{err}");
    std::fs::write(dir.join("ap1.ulg"), &ap1).unwrap();
    let (code, _, err) = report(&dir, &["--airframes", "4"]);
    assert!(code == 2 && err.contains("ap3.ulg"), "{err}");

    // Truncated in the middle of a message, and cut on a message boundary (no close message).
    std::fs::write(dir.join("ap1.ulg"), &ap1[..ap1.len() / 2 + 3]).unwrap();
    let (code, _, err) = report(&dir, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("ap1.ulg") && err.contains("truncated"), "{err}");
    let (code, _, err) = report(&dir, &["--allow-incomplete"]);
    assert_eq!(code, 0, "a cut log is reported on request: {err}");
    let whole = ipc_types::ulog::ULogFile::read(&dir.join("ap0.ulg")).unwrap();
    let close_len = whole.messages.last().unwrap().text.len() + 12; // 'L' header + level + timestamp
    std::fs::write(dir.join("ap1.ulg"), &ap1[..ap1.len() - close_len]).unwrap();
    let (code, _, err) = report(&dir, &[]);
    assert!(
        code == 2 && err.contains("ap1.ulg") && err.contains("close message"),
        "{err}"
    );

    // Foreign: not ULog, and ULog without our topics.
    std::fs::write(dir.join("ap1.ulg"), "t_s,n_m\n0,1\n").unwrap();
    let (code, _, err) = report(&dir, &[]);
    assert!(
        code == 2 && err.contains("ap1.ulg") && err.contains("not a ULog file"),
        "{err}"
    );
    let mut foreign = ipc_types::ulog::encode::header(0).to_vec();
    ipc_types::ulog::encode::flag_bits(&mut foreign);
    ipc_types::ulog::encode::info_str(&mut foreign, "sys_name", "PX4");
    ipc_types::ulog::encode::format(&mut foreign, "sensor_baro:uint64_t timestamp;float pressure;");
    ipc_types::ulog::encode::subscription(&mut foreign, 0, "sensor_baro");
    ipc_types::ulog::encode::logged(
        &mut foreign,
        ipc_types::ulog::encode::Level::Info,
        0,
        "log closed: by hand",
    );
    std::fs::write(dir.join("ap1.ulg"), &foreign).unwrap();
    let (code, _, err) = report(&dir, &[]);
    assert!(
        code == 2 && err.contains("ap1.ulg") && err.contains("not a heli-formation flight log") && err.contains("PX4"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).ok();
    std::fs::remove_dir_all(&empty).ok();
}
