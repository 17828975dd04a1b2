//! The `sim` binary: JSON summary fields, and clear errors for bad options.

use std::process::Command;

fn sim(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sim")).args(args).output().unwrap()
}

#[test]
fn json_summary_has_the_documented_fields() {
    let out = sim(&["--case", "a", "--duration", "12", "--airframes", "2", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for f in [
        "max_pos_err_m",
        "max_pos_err_t_s",
        "rms_pos_err_m",
        "final_pos_err_m",
        "after_transient",
        "settle_time_s",
        "max_att_err_rad",
        "max_tilt_deg",
        "peak_cmd",
        "cmd_reversals_per_s",
        "diverged",
        "min_separation_m",
    ] {
        assert!(v.get(f).is_some(), "missing {f} in {v}");
    }
    assert_eq!(v["peak_cmd"].as_array().unwrap().len(), 4);
    assert_eq!(v["max_att_err_rad"].as_array().unwrap().len(), 3);
    // The whole flight includes the 1.5 m initial offset; the t ≥ 10 s window does not.
    assert!(v["max_pos_err_m"].as_f64().unwrap() > 1.0, "{v}");
    let w = &v["after_transient"];
    assert!(w["max_pos_err_m"].as_f64().unwrap() < 1e-3, "{w}");
    assert_eq!(w["from_s"].as_f64(), Some(10.0));
    assert!(v["airframes"][1]["max_pos_err_t_s"].as_f64().unwrap() < 1.0);
}

#[test]
fn bad_options_are_named_and_exit_2() {
    let cases: &[(&[&str], &str)] = &[
        (&["--rates", "1000,300"], "rates.outer_hz"),
        (&["--rates", "fast"], "--rates"),
        (&["--law", "magic"], "magic"),
        (&["--gains", "/nonexistent/gains.toml"], "--gains"),
        (&["--bias", "nan"], "mass_bias"),
        (&["--disturbance-scale", "-1"], "disturbance.scale"),
        (&["--duration", "-3"], "--duration"),
        (&["--transient", "-1"], "--transient"),
        (&["--plan", "/nonexistent/plan.json"], "plan.json"),
    ];
    for (args, needle) in cases {
        let out = sim(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(2),
            "{args:?}: the README promises status 2 for bad input"
        );
        assert!(err.contains(needle), "{args:?}: `{err}` does not name `{needle}`");
        assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    }
}
