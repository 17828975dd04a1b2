//! Every binary keeps the one exit-status table (`ipc_types::process`, README): 0 done, 1 failure at
//! run time, 2 bad input or usage. Each is started with an unknown option and with a bad value of its
//! own (a missing file, an out-of-range number): status 2 and a message that names what is wrong,
//! never a panic.

use e2e_tests::*;
use std::process::Command;

/// (binary, arguments, what the message must name)
fn cases() -> Vec<(&'static str, Vec<&'static str>, &'static str)> {
    vec![
        ("plant", vec!["--airframes", "10", "--rate-hz", "0"], "--rate-hz"),
        ("autopilot", vec!["--airframe", "3", "--airframes", "2"], "--airframe"),
        ("sim", vec!["--duration", "-3"], "--duration"),
        ("plot-flight", vec!["/nonexistent/run"], "/nonexistent/run"),
        ("flight-report", vec!["/nonexistent/run"], "/nonexistent/run"),
        ("flight-summary", vec!["--run", "/nonexistent/run"], "/nonexistent/run"),
        ("latency-report", vec!["/nonexistent/run"], "/nonexistent/run"),
        ("baseline-periodic", vec!["--duration", "0"], "--duration"),
        ("baseline-udp", vec!["--duration", "0"], "--duration"),
        ("wake-bench", vec!["--duration", "0"], "--duration"),
        ("status-monitor", vec!["--airframes", "0"], "airframe count 0"),
        (
            "plan-serve",
            vec!["--plan", "/nonexistent/plan.json"],
            "/nonexistent/plan.json",
        ),
        ("stack-services", vec![], "--prefix"),
        (
            "control-report",
            vec!["--out", "/nonexistent/report.md"],
            "/nonexistent/report.md",
        ),
        ("bench-steps", vec!["--no-such-option"], "--no-such-option"),
        (
            "mavlink-bridge",
            vec!["--prefix", "x", "--airframes", "2", "--link-timeout-ms", "0"],
            "--link-timeout-ms = 0",
        ),
        (
            "plant",
            vec!["mavlink-sim", "--plan", "/nonexistent/plan.json"],
            "/nonexistent/plan.json",
        ),
        (
            "plant",
            vec!["--airframes", "1", "--config", "/nonexistent/plant.toml", "--check"],
            "/nonexistent/plant.toml",
        ),
        (
            "autopilot",
            vec![
                "--airframe",
                "0",
                "--airframes",
                "1",
                "--config",
                "/nonexistent/ap.toml",
                "--check",
            ],
            "/nonexistent/ap.toml",
        ),
        (
            "planner",
            vec!["solve", "--scenario", "/nonexistent/scenario.toml"],
            "/nonexistent/scenario.toml",
        ),
        ("bench-ulog", vec!["--records", "0"], "--records"),
    ]
}

#[test]
fn every_binary_exits_2_on_bad_input_and_names_it() {
    let mut failures = Vec::new();
    for (name, args, says) in cases() {
        for (args, says) in [(args, says), (vec!["--no-such-option"], "--no-such-option")] {
            let out = Command::new(bin(name)).args(&args).output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            if out.status.code() != Some(2) || !err.contains(says) || err.contains("panicked") {
                failures.push(format!(
                    "{name} {args:?}: status {:?}, stderr: {err}",
                    out.status.code()
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
