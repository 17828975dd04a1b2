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
