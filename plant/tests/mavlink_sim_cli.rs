//! `plant mavlink-sim`'s usage errors: exit status 2 with a message naming the option, file or field.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_plant"))
        .arg("mavlink-sim")
        .args(args)
        .output()
        .expect("binary");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_input_exits_2_naming_what_was_wrong() {
    let (code, err) = run(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--plan"), "{err}");
    let (code, err) = run(&["--plan", "/nonexistent/plan.json"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/plan.json"), "{err}");
    let (code, err) = run(&["--plan", "p.json", "--home", "47.4,8.5"]);
    assert_eq!(code, 2);
    assert!(err.contains("LAT,LON,ALT"), "{err}");
    let dir = std::env::temp_dir().join(format!("mavsim-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let plan = dir.join("plan.json");
    std::fs::write(&plan, "{\"tf_s\": 1.0}").unwrap();
    let (code, err) = run(&["--plan", plan.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(
        err.contains("not a valid plan") && err.contains("trajectories"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
