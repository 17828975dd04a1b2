//! Closed-loop lock-step flights: the bounds of the control-core issue, divergence of the printed
//! equations, determinism.

use autopilot::{AutopilotConfig, Gains, Law};
use tools::lockstep::{cases, run, SimReport};

fn fly(plant: plant::PlantConfig, law: Law, gains: Gains) -> SimReport {
    let ap = AutopilotConfig {
        gains,
        ..AutopilotConfig::for_law(law)
    };
    run(&cases::spec(plant, ap, 1, 40.0)).unwrap()
}

fn assert_case_a(r: &SimReport, what: &str) {
    assert!(!r.diverged, "{what}: diverged");
    assert!(r.max_pos_err_m <= 2e-4, "{what}: max_pos_err_m = {:e}", r.max_pos_err_m);
    assert!(
        r.max_att_err_rad[0] <= 0.04 && r.max_att_err_rad[1] <= 0.04,
        "{what}: {:?}",
        r.max_att_err_rad
    );
    assert!(r.max_att_err_rad[2] <= 0.11, "{what}: {:?}", r.max_att_err_rad);
    // The flight really happened: the transient from the 1.5 m offset is over within 10 s.
    assert!(r.settle_time_s < 10.0 + 25.0 && r.max_tilt_deg > 5.0, "{what}: {r:?}");
}

#[test]
fn case_a_extended_law_tracks_within_2e_4_m() {
    assert_case_a(&fly(cases::plant_a(), Law::Extended, Gains::extended()), "extended");
}

#[test]
fn case_a_paper_law_on_tuned_gains_tracks_within_2e_4_m() {
    assert_case_a(&fly(cases::plant_a(), Law::Paper, Gains::tuned()), "paper/tuned");
}

#[test]
fn case_b_extended_law_rejects_bias_and_disturbance() {
    let r = fly(cases::plant_b(), Law::Extended, Gains::extended());
    assert!(!r.diverged);
    assert!(r.max_pos_err_m <= 1e-2, "max_pos_err_m = {:e}", r.max_pos_err_m);
    assert!(r.max_att_err_rad.iter().all(|&e| e <= 0.1), "{:?}", r.max_att_err_rad);
    for c in 0..4 {
        assert!(
            r.peak_cmd[c] <= r.cmd_limits[c],
            "channel {c}: demand {} > limit {}",
            r.peak_cmd[c],
            r.cmd_limits[c]
        );
    }
}

#[test]
fn case_b_paper_law_cannot_hold_the_bias() {
    // Without disturbance estimation the 2.26 m/s² sink of the mass bias (E13) is not rejected.
    let r = fly(cases::plant_b(), Law::Paper, Gains::tuned());
    assert!(r.diverged || r.max_pos_err_m > 1.0, "{r:?}");
}

#[test]
fn printed_equations_23_24_26_diverge_on_case_a() {
    let r = fly(cases::plant_a(), Law::Printed, Gains::tuned());
    assert!(r.diverged, "printed law should diverge (E6): {r:?}");
}

#[test]
fn two_runs_give_identical_logs() {
    let base = std::env::temp_dir().join(format!("sim-determinism-{}", std::process::id()));
    let mut logs = Vec::new();
    for k in 0..2 {
        let dir = base.join(k.to_string());
        let ap = AutopilotConfig::default();
        let mut spec = cases::spec(cases::plant_b(), ap, 2, 8.0);
        spec.log_dir = Some(dir.clone());
        let r = run(&spec).unwrap();
        assert!(r.min_separation_m.unwrap() > 9.0);
        logs.push((
            std::fs::read(dir.join("airframe-0.csv")).unwrap(),
            std::fs::read(dir.join("airframe-1.csv")).unwrap(),
        ));
    }
    std::fs::remove_dir_all(&base).ok();
    assert!(logs[0].0.len() > 100_000);
    assert!(logs[0] == logs[1], "logs differ between two identical runs");
}
