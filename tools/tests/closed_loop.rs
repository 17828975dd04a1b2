//! Closed-loop lock-step flights: the bounds of the control-core issue, divergence of the printed
//! equations, determinism.

use autopilot::{AutopilotConfig, Gains, Law};
use ipc_types::record::FlightRecord;
use ipc_types::writer::RecordSink;
use nalgebra::Vector3;
use tools::lockstep::logs::{self, RecordFn, SYS_NAME};
use tools::lockstep::{cases, load_plan, report_json, run, run_with, LogSpec, References, SimReport, SimSpec};

fn fly(plant: plant::PlantConfig, law: Law, gains: Gains) -> SimReport {
    let ap = AutopilotConfig {
        gains,
        ..AutopilotConfig::for_law(law)
    };
    run(&cases::spec(plant, ap, 1, 40.0)).unwrap()
}

fn assert_case_a(r: &SimReport, what: &str) {
    assert!(!r.diverged, "{what}: diverged");
    // The bounds of the control-core issue hold after the 1.5 m initial offset's transient.
    let w = r.after_transient.expect("the run passes 10 s").tracking;
    assert!(w.max_pos_err_m <= 2e-4, "{what}: max_pos_err_m = {:e}", w.max_pos_err_m);
    assert!(
        w.max_att_err_rad[0] <= 0.04 && w.max_att_err_rad[1] <= 0.04,
        "{what}: {:?}",
        w.max_att_err_rad
    );
    assert!(w.max_att_err_rad[2] <= 0.11, "{what}: {:?}", w.max_att_err_rad);
    // The flight really happened (it tilts) and the transient from the 1.5 m offset is over within
    // the 10 s the window above skips: ‖e_P‖∞ stays within 1 cm from t = 10 s on.
    assert!(r.settle_time_s < 10.0 && r.max_tilt_deg > 5.0, "{what}: {r:?}");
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
    let w = r.after_transient.unwrap().tracking;
    assert!(w.max_pos_err_m <= 1e-2, "max_pos_err_m = {:e}", w.max_pos_err_m);
    assert!(w.max_att_err_rad.iter().all(|&e| e <= 0.1), "{:?}", w.max_att_err_rad);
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

/// Two runs: the same report to the last bit, the same records (every f64 of every step), and
/// byte-identical files (`ap<I>.ulg`, `ap<I>.csv`: what `sim --log` writes).
#[test]
fn two_runs_give_identical_logs() {
    let base = std::env::temp_dir().join(format!("sim-determinism-{}", std::process::id()));
    let mut runs = Vec::new();
    for k in 0..2 {
        let mut spec = cases::spec(cases::plant_b(), AutopilotConfig::default(), 2, 8.0);
        let log = LogSpec {
            dir: base.join(k.to_string()),
            csv_every: 1,
            sys_name: SYS_NAME.into(),
            ver_sw: "test".into(),
            scenario: "case-b-quintic".into(),
            gains_preset: "extended".into(),
        };
        spec.log = Some(log.clone());
        let mut records = [Vec::new(), Vec::new()];
        let r = {
            let mut sinks: Vec<Vec<Box<dyn RecordSink + '_>>> = logs::open(&spec, &log).unwrap();
            for (out, keep) in sinks.iter_mut().zip(records.iter_mut()) {
                out.push(Box::new(RecordFn(|r: &FlightRecord| keep.push(*r))));
            }
            run_with(&spec, &mut sinks, &|| false).unwrap()
        };
        assert!(r.min_separation_m.unwrap() > 9.0);
        let files: Vec<Vec<u8>> = (0..2)
            .flat_map(|i| [logs::ulog_path(&log.dir, i), logs::csv_path(&log.dir, i)])
            .map(|p| std::fs::read(p).unwrap())
            .collect();
        // Debug prints each f64 in its shortest round-trip form: equal strings, equal bits.
        let bits: Vec<String> = records.iter().flatten().map(|r| format!("{r:?}")).collect();
        runs.push((report_json(&r), bits, files));
    }
    std::fs::remove_dir_all(&base).ok();
    let (a, b) = (&runs[0], &runs[1]);
    assert_eq!(a.1.len(), 2 * 8000, "one record per airframe and step");
    assert!(a.2.iter().all(|f| f.len() > 100_000), "files of 8 s at 1 kHz");
    assert_eq!(a.0, b.0, "reports differ between two identical runs");
    assert!(a.1 == b.1, "records differ between two identical runs");
    for (k, name) in ["ap0.ulg", "ap0.csv", "ap1.ulg", "ap1.csv"].iter().enumerate() {
        assert!(a.2[k] == b.2[k], "{name} differs between two identical runs");
    }
}

/// paper10's flight plan (`planner solve --scenario planner/scenarios/paper10.toml --flight`, the plan
/// `tools/run.sh` flies, stored so the test does not depend on the planner's version).
fn paper10_flight(plant: plant::PlantConfig) -> SimReport {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/paper10-flight-plan.json");
    let plan = load_plan(&path).unwrap();
    let n = plan.trajectories.len();
    let duration_s = plan.tf_s + 5.0;
    run(&SimSpec {
        plant,
        autopilot: AutopilotConfig::default(),
        references: References::Plan(plan),
        initial_offsets_m: vec![Vector3::zeros(); n],
        duration_s,
        transient_s: 10.0,
        log: None,
    })
    .unwrap()
}

/// Issue 19's targets over the whole flight, per airframe: the tracking bound, attitude within
/// eq. 5's 25°, commands within their limits, the formation reached, and commands a servo can
/// follow (reversals larger than 1 % of the limit at most once per second per channel). Main's
/// autopilot lagged by 0.31-0.43 m (nominal) and 0.62-0.76 m (section IV) on this plan.
fn assert_flies_the_plan(r: &SimReport, bound_m: f64, what: &str) {
    assert!(!r.diverged, "{what}: diverged");
    assert_eq!(r.airframes.len(), 10);
    for a in &r.airframes {
        let i = a.airframe;
        assert!(
            a.max_pos_err_m <= bound_m,
            "{what}: airframe {i} max error {:.4} m at {:.2} s",
            a.max_pos_err_m,
            a.max_pos_err_t_s
        );
        assert!(
            a.final_pos_err_m <= 1e-4,
            "{what}: airframe {i} final {:e} m",
            a.final_pos_err_m
        );
        let lim = 25f64.to_radians();
        assert!(
            a.max_abs_attitude_rad[0] <= lim && a.max_abs_attitude_rad[1] <= lim,
            "{what}: airframe {i} attitude {:?}",
            a.max_abs_attitude_rad
        );
        for c in 0..4 {
            assert!(
                a.peak_cmd[c] <= r.cmd_limits[c],
                "{what}: airframe {i} channel {c} demand {} > {}",
                a.peak_cmd[c],
                r.cmd_limits[c]
            );
            assert!(
                a.cmd_reversals_1pct_per_s[c] <= 1.0,
                "{what}: airframe {i} channel {c}: {} reversals/s",
                a.cmd_reversals_1pct_per_s[c]
            );
        }
    }
    assert!(r.min_separation_m.unwrap() > 9.0, "{what}: {:?}", r.min_separation_m);
}

#[test]
fn paper10_flight_plan_is_flown_within_a_centimetre_over_the_whole_flight() {
    assert_flies_the_plan(&paper10_flight(cases::plant_a()), 1e-2, "nominal");
}

#[test]
fn paper10_flight_plan_under_section_iv_bias_and_disturbance_within_two_centimetres() {
    assert_flies_the_plan(&paper10_flight(cases::plant_b()), 2e-2, "section IV");
}
