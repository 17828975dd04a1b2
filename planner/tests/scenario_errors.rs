//! Bad scenarios: an error that names the field and value, a non-zero exit, no panic, no plan.

use planner::{Scenario, ScenarioError};
use std::path::{Path, PathBuf};
use std::process::Command;

fn paper10_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper10.toml")).unwrap()
}

fn parse(text: &str) -> Result<Scenario, ScenarioError> {
    Scenario::parse(text, Path::new("bad.toml"))
}

#[test]
fn paper10_parses_with_the_papers_values() {
    let s = parse(&paper10_text()).unwrap();
    assert_eq!(s.airframes.len(), 10);
    assert_eq!(s.airframes[7].start, [0.0, 0.0, 0.0]);
    assert_eq!(s.airframes[7].goal, [240.0, 240.0, 0.0]);
    assert_eq!(s.separation_m, 5.0);
    assert_eq!(s.k, 20);
    assert_eq!(s.bounds.angle_deg, 25.0);
}

#[test]
fn missing_goal_names_the_airframe_field() {
    let t = paper10_text().replacen("goal = [270.0, 250.0, 0.0]\n", "", 1);
    let e = parse(&t).unwrap_err().to_string();
    assert!(
        e.contains("bad.toml") && e.contains("airframes[3].goal") && e.contains("missing"),
        "{e}"
    );
}

#[test]
fn missing_bounds_field_is_named() {
    let t = paper10_text().replace("speed_m_s = 10.0\nangle_deg", "angle_deg");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("bounds.speed_m_s"), "{e}");
}

#[test]
fn nan_is_rejected_with_field_and_value() {
    let t = paper10_text().replace("start = [10.0, 0.0, 0.0]", "start = [nan, 0.0, 0.0]");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("airframes[8].start[0]") && e.contains("NaN"), "{e}");
}

#[test]
fn starts_closer_than_separation_are_named() {
    let t = paper10_text().replace("start = [10.0, 250.0, 0.0]", "start = [3.0, 250.0, 0.0]");
    let e = parse(&t).unwrap_err().to_string();
    assert!(
        e.contains("airframes[1].start") && e.contains("airframes[2].start") && e.contains("3.000 m"),
        "{e}"
    );
}

#[test]
fn goals_closer_than_separation_are_named() {
    let t = paper10_text().replace("goal = [240.0, 240.0, 0.0]", "goal = [240.0, 248.0, 0.0]");
    let e = parse(&t).unwrap_err().to_string();
    assert!(
        e.contains("airframes[7].goal") && e.contains("airframes[8].goal"),
        "{e}"
    );
}

#[test]
fn outside_bounds_is_named() {
    let t = paper10_text().replace("goal = [230.0, 250.0, 0.0]", "goal = [230.0, 350.0, 0.0]");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("airframes[9].goal[1]") && e.contains("350"), "{e}");
    // Positive z is below ground in NED (E15).
    let t = paper10_text().replace("goal = [230.0, 250.0, 0.0]", "goal = [230.0, 250.0, 4.0]");
    let e = parse(&t).unwrap_err().to_string();
    assert!(e.contains("airframes[9].goal[2]") && e.contains("= 4"), "{e}");
}

#[test]
fn bad_values_are_named() {
    let e = parse(&paper10_text().replace("k = 20", "k = 1"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("`k` = 1"), "{e}");
    let e = parse(&paper10_text().replace("guess = \"rrt\"", "guess = \"magic\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("solver.guess") && e.contains("magic"), "{e}");
    let e = parse(&paper10_text().replace("separation_m = 5.0", "separation_m = -5.0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("separation_m") && e.contains("-5"), "{e}");
    let e = parse("separation_m = 5.0\nk = 10\n[bounds]\nxy_m = 1.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("bounds.alt_max_m"), "{e}");
    let e = parse("this is not toml").unwrap_err().to_string();
    assert!(e.contains("bad.toml"), "{e}");
}

/// The `planner` binary run with `args`.
fn planner(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_planner")).args(args).output().unwrap()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("planner-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn cli_rejects_a_bad_scenario_without_panic_or_plan() {
    let d = tmp("bad");
    let scn = d.join("bad.toml");
    std::fs::write(
        &scn,
        paper10_text().replace("start = [10.0, 0.0, 0.0]", "start = [nan, 0.0, 0.0]"),
    )
    .unwrap();
    let plan = d.join("plan.json");
    let out = planner(&[
        "solve",
        "--scenario",
        scn.to_str().unwrap(),
        "--out",
        plan.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    // Bad input exits 2 (the project's table: 1 is a solve without a plan or a run-time failure).
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("airframes[8].start[0]") && !err.contains("panicked"),
        "{err}"
    );
    assert!(!plan.exists());
    let out = planner(&["solve", "--scenario", d.join("none.toml").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    // A bad option: clap's usage error, and an out-of-range value the adapter rejects.
    let out = planner(&["solve", "--scenario", scn.to_str().unwrap(), "--guess", "ipopt"]);
    assert_eq!(out.status.code(), Some(2));
    let out = planner(&["solve", "--scenario", scn.to_str().unwrap(), "--rounds", "together"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("together") && err.contains("separable") && err.contains("coupled"),
        "{err}"
    );
    let out = planner(&["gen", "--airframes", "0"]);
    assert_eq!(out.status.code(), Some(2));
    // The paper's start exists for the Euler-angle method only: named, exit 2, no plan.
    let good = d.join("paper10.toml");
    std::fs::write(&good, paper10_text()).unwrap();
    let out = planner(&[
        "solve",
        "--scenario",
        good.to_str().unwrap(),
        "--start",
        "paper",
        "--method",
        "convex",
        "--out",
        plan.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("start `paper`") && err.contains("method `nlp`"), "{err}");
    assert!(!plan.exists());
}

#[test]
fn generated_scenarios_validate_and_round_trip() {
    for (n, seed) in [(1, 1), (20, 3), (40, 7)] {
        let s = Scenario::generated(n, seed, 20);
        s.validate(Path::new("<generated>")).unwrap();
        let back = Scenario::parse(&s.to_toml(), Path::new("gen.toml")).unwrap();
        assert_eq!(back, s);
    }
    // Different seeds assign the goals differently.
    assert_ne!(
        Scenario::generated(20, 1, 20).airframes,
        Scenario::generated(20, 2, 20).airframes
    );
}
