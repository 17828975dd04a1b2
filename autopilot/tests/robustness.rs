//! Bad input does not break the controller: a non-finite sample is rejected without poisoning any
//! state, and an invalid configuration is refused with the field named.

use autopilot::{Autopilot, AutopilotConfig, Law, Quintic, Rates};
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::{Command, Fleet, HeliParams, PlantConfig};

#[test]
fn a_nan_sample_is_rejected_and_the_flight_goes_on() {
    for law in [Law::Extended, Law::Paper] {
        let mut ap = Autopilot::new(&AutopilotConfig::for_law(law), HeliParams::table1());
        let q = Quintic {
            p0_ned: Vector3::zeros(),
            p1_ned: Vector3::new(20.0, -10.0, -5.0),
            t0_s: 0.0,
            duration_s: 10.0,
            yaw_rad: 0.0,
        };
        let mut fleet = Fleet::new(&PlantConfig::default(), &[Vector3::zeros()], 1e-3);
        for k in 0..15_000u32 {
            let mut x = fleet.airframes[0].state;
            if k == 1000 || k == 1001 {
                x.v_ned[0] = f64::NAN;
            }
            let u = ap.step(&x, &q.sample(f64::from(k) * 1e-3), &[]);
            if k == 1000 {
                assert_eq!(u, Command::default(), "{law:?}: a NaN sample gives trim");
            }
            assert!(u.as_array().iter().all(|v| v.is_finite()), "{law:?}: step {k}");
            fleet.step(&[u]);
        }
        let err = (fleet.airframes[0].state.p_ned - Vector3::new(20.0, -10.0, -5.0)).norm();
        assert!(err < 1e-3, "{law:?}: final error {err} m");
    }
}

#[test]
fn invalid_configurations_are_refused_with_the_field() {
    let bad = AutopilotConfig {
        rates: Rates {
            inner_hz: 1000,
            outer_hz: 300,
        },
        ..AutopilotConfig::default()
    };
    let e = Autopilot::try_new(&bad, HeliParams::table1()).unwrap_err();
    assert_eq!(e.field, "rates.outer_hz");
    let bad = AutopilotConfig {
        integral_limit: f64::NAN,
        ..AutopilotConfig::default()
    };
    assert_eq!(
        Autopilot::try_new(&bad, HeliParams::table1()).unwrap_err().field,
        "integral_limit"
    );
    let mut model = HeliParams::table1();
    model.z_col = 1.0;
    let e = Autopilot::try_new(&AutopilotConfig::default(), model).unwrap_err();
    assert_eq!(e.field, "model.z_col");
}

/// A 20 m move in 4 s (accelerations up to 7 m/s²) on the nominal plant, which every `gap_every`-th
/// step integrates two periods at once and so delivers a state two periods after the previous one (a
/// real-time plant catching up a missed deadline). With `tell` the autopilot is told the gap
/// ([`Autopilot::measurement_after`]). Returns the largest |Δ̂| and the largest tracking error (m).
fn fly_with_plant_gaps(gap_every: Option<u32>, tell: bool) -> (f64, f64) {
    let mut ap = Autopilot::new(&AutopilotConfig::default(), HeliParams::table1());
    let q = Quintic {
        p0_ned: Vector3::zeros(),
        p1_ned: Vector3::new(16.0, -12.0, 0.0),
        t0_s: 0.0,
        duration_s: 4.0,
        yaw_rad: 0.0,
    };
    let mut fleet = Fleet::new(&PlantConfig::default(), &[Vector3::zeros()], 1e-3);
    let (mut d_max, mut e_max) = (0.0_f64, 0.0_f64);
    let mut periods = 1;
    for k in 1..=6000u32 {
        let x = fleet.airframes[0].state;
        let r = q.sample(fleet.t_s);
        e_max = e_max.max((Vector3::from(r.p_ned) - x.p_ned).norm());
        if tell {
            ap.measurement_after(periods);
        }
        let u = ap.step(&x, &r, &[]);
        d_max = d_max.max(ap.disturbance_estimate().norm());
        periods = if gap_every.is_some_and(|g| k.is_multiple_of(g)) {
            2
        } else {
            1
        };
        for _ in 0..periods {
            fleet.step(&[u]);
        }
    }
    (d_max, e_max)
}

#[test]
fn a_plant_step_over_a_missed_deadline_is_not_read_as_a_disturbance() {
    let (d_none, e_none) = fly_with_plant_gaps(None, true);
    let (d_told, e_told) = fly_with_plant_gaps(Some(17), true);
    let (d_blind, e_blind) = fly_with_plant_gaps(Some(17), false);
    eprintln!(
        "max |Δ̂| / tracking: no gaps {d_none:.3e} m/s² / {e_none:.3e} m; gaps told {d_told:.3e} / {e_told:.3e}; \
         gaps not told {d_blind:.3e} / {e_blind:.3e}"
    );
    // Told, a gap every 17 steps leaves the estimate and the tracking near the gap-free flight's;
    // read as one period, each gap kicks Δ̂ (the effect the call exists for must be there).
    assert!(
        d_told < d_none + 0.02,
        "Δ̂ with the gaps told: {d_told} m/s² (no gaps {d_none})"
    );
    assert!(
        e_told < 2.0 * e_none + 1e-4,
        "tracking with the gaps told: {e_told} m (no gaps {e_none})"
    );
    assert!(
        d_blind > 5.0 * d_told,
        "gaps not told: Δ̂ {d_blind} m/s² against {d_told}"
    );
}
