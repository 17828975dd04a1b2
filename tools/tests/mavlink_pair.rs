//! The bridge's own link against the emulator's own MAVLink mode, lock-step, in one thread (both ends
//! are non-blocking): a few seconds of hover of two biased, disturbed airframes flown by the extended
//! autopilot on the states the link decodes.
//!
//! * Every decoded state equals the truth quantised as HIL_STATE_QUATERNION carries it
//!   (`plant::mavlink::quantise`), and is within half a field step of the truth; with ODOMETRY, the
//!   truth to `f32` round-off.
//! * A direct run (`Fleet` and the same autopilots, no sockets) that injects exactly that quantisation
//!   and the `f32` rounding of the controls gives the same flight to the last bit: the MAVLink path
//!   differs from the direct path by what the fields carry and nothing else, so injecting
//!   `quantise::hil_state_quaternion` and `actuators::through_the_wire` into the direct path predicts
//!   the MAVLink path exactly.

use autopilot::{Autopilot, AutopilotConfig, Law, Quintic};
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::mavlink::actuators::through_the_wire;
use plant::mavlink::geo::{Home, LocalProjection, EARTH_RADIUS_M};
use plant::mavlink::quantise::{hil_state_quaternion, odometry, ALT_STEP_M, LAT_LON_STEP_DEG, VEL_STEP_M_S};
use plant::mavlink::sim::{MavlinkSim, SimConfig};
use plant::{Command, Disturbance, Fleet, HeliParams, PlantConfig, Readiness, State, StateSource, Uncertainty};
use std::time::{Duration, Instant};
use tools::mavlink::link::LinkConfig;
use tools::mavlink::source::MavlinkSource;

const STEPS: u64 = 3000;

fn plant_config() -> PlantConfig {
    PlantConfig {
        uncertainty: Uncertainty::uniform(0.3),
        disturbance: Disturbance::paper(0.05),
        ..PlantConfig::default()
    }
}

fn starts() -> Vec<Vector3<f64>> {
    vec![Vector3::new(3.0, -4.0, -20.0), Vector3::new(-6.0, 8.0, -22.0)]
}

fn hover(p: Vector3<f64>) -> Quintic {
    Quintic {
        p0_ned: p,
        p1_ned: p + Vector3::new(1.0, -0.5, -0.3),
        t0_s: 0.0,
        duration_s: 2.0,
        yaw_rad: 0.0,
    }
}

fn autopilots(n: usize) -> Vec<Autopilot> {
    (0..n)
        .map(|_| Autopilot::new(&AutopilotConfig::for_law(Law::Extended), HeliParams::table1()))
        .collect()
}

fn commands(aps: &mut [Autopilot], xs: &[State], t_s: f64) -> Vec<Command> {
    let refs: Vec<Quintic> = starts().into_iter().map(hover).collect();
    (0..xs.len())
        .map(|i| {
            let nb: Vec<Vector3<f64>> = (0..xs.len()).filter(|j| *j != i).map(|j| xs[j].p_ned).collect();
            aps[i].step(&xs[i], &refs[i].sample(t_s), &nb)
        })
        .collect()
}

/// What one MAVLink run saw: final truth, largest decoded-vs-truth errors per quantity.
struct PairRun {
    final_truth: Vec<State>,
    max_err_p: Vector3<f64>,
    max_err_v: f64,
    max_err_theta: f64,
    decoded_is_quantised_truth: bool,
}

fn run_pair(odometry_on: bool) -> PairRun {
    let n = starts().len();
    let cfg = plant_config();
    let sim_cfg = SimConfig {
        base_port: 0,
        odometry: odometry_on,
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(Fleet::new(&cfg, &starts(), 1e-3), sim_cfg).unwrap();
    let links = (0..n)
        .map(|i| LinkConfig {
            port: sim.port(i),
            ..LinkConfig::loopback(i, 0, 1000)
        })
        .collect();
    let mut src = MavlinkSource::new(links, true).unwrap();
    let t = Instant::now();
    while sim.connected() < n {
        sim.service();
        let _ = src.poll(1_000_000);
        assert!(t.elapsed() < Duration::from_secs(10), "links did not connect");
    }
    let proj = LocalProjection::new(Home::default()).unwrap();
    let mut aps = autopilots(n);
    let mut run = PairRun {
        final_truth: Vec::new(),
        max_err_p: Vector3::zeros(),
        max_err_v: 0.0,
        max_err_theta: 0.0,
        decoded_is_quantised_truth: true,
    };
    for k in 0..STEPS {
        sim.send_step();
        loop {
            match src.poll(2_000_000) {
                Readiness::Ready => break,
                Readiness::Waiting { .. } => sim.service(),
            }
        }
        assert_eq!(src.step_index(), k);
        let xs: Vec<State> = (0..n).map(|i| src.state(i).state).collect();
        for i in 0..n {
            let s = src.state(i);
            assert!(s.fresh);
            assert_eq!(
                s.t_s,
                sim.fleet().t_s,
                "lock-step time is the emulator's k·dt to the bit"
            );
            let truth = sim.fleet().airframes[i].state;
            let expect = if odometry_on {
                odometry(&truth)
            } else {
                hil_state_quaternion(&truth, &proj)
            };
            run.decoded_is_quantised_truth &= s.state == expect;
            let d = s.state.p_ned - truth.p_ned;
            run.max_err_p = run.max_err_p.sup(&d.abs());
            run.max_err_v = run.max_err_v.max((s.state.v_ned - truth.v_ned).abs().max());
            run.max_err_theta = run.max_err_theta.max((s.state.theta_rad - truth.theta_rad).abs().max());
        }
        let u = commands(&mut aps, &xs, src.state(0).t_s);
        src.advance(&u, 1);
        while sim.wait_answers(Instant::now() + Duration::from_millis(50)).is_none() {}
        sim.step();
        for i in 0..n {
            assert_eq!(sim.fleet().airframes[i].applied, through_the_wire(&u[i], &cfg.limits));
        }
    }
    run.final_truth = sim.fleet().airframes.iter().map(|a| a.state).collect();
    for i in 0..n {
        let c = sim.counters(i);
        assert_eq!(
            (c.steps_answered, c.stale_answers, c.lockstep_timeouts),
            (STEPS, 0, 0),
            "{c:?}"
        );
        let l = src.counters(i);
        assert_eq!(
            (l.steps_answered, l.bad_crc, l.steps_with_old_state),
            (STEPS, 0, 0),
            "{l:?}"
        );
    }
    run
}

/// The direct path (Fleet, no sockets) with the autopilot seeing `sense(truth)` and the plant applying
/// the command through the wire's `f32` rounding.
fn run_direct(sense: impl Fn(&State) -> State, wire: bool) -> Vec<State> {
    let cfg = plant_config();
    let n = starts().len();
    let mut fleet = Fleet::new(&cfg, &starts(), 1e-3);
    let mut aps = autopilots(n);
    for _ in 0..STEPS {
        let xs: Vec<State> = fleet.airframes.iter().map(|a| sense(&a.state)).collect();
        let u: Vec<Command> = commands(&mut aps, &xs, fleet.t_s)
            .iter()
            .map(|u| if wire { through_the_wire(u, &cfg.limits) } else { *u })
            .collect();
        fleet.step(&u);
    }
    fleet.airframes.iter().map(|a| a.state).collect()
}

#[test]
fn hil_state_quaternion_path_is_the_direct_path_with_the_field_quantisation() {
    let run = run_pair(false);
    assert!(
        run.decoded_is_quantised_truth,
        "a decoded state differs from the quantised truth"
    );
    let step_n = EARTH_RADIUS_M * LAT_LON_STEP_DEG.to_radians();
    let step_e = step_n * Home::default().lat_deg.to_radians().cos();
    let e = run.max_err_p;
    assert!(
        e.x <= 0.5 * step_n + 1e-6 && e.y <= 0.5 * step_e + 1e-6 && e.z <= 0.5 * ALT_STEP_M + 1e-9,
        "{e}"
    );
    assert!(run.max_err_v <= 0.5 * VEL_STEP_M_S + 1e-12 && run.max_err_theta < 1e-6);
    let proj = LocalProjection::new(Home::default()).unwrap();
    let direct_q = run_direct(|x| hil_state_quaternion(x, &proj), true);
    assert_eq!(
        run.final_truth, direct_q,
        "MAVLink path vs direct path with the same quantisation"
    );
    let direct = run_direct(|x| *x, false);
    let gap: f64 = (0..direct.len())
        .map(|i| (direct[i].p_ned - run.final_truth[i].p_ned).norm())
        .fold(0.0, f64::max);
    let goal: Vec<Vector3<f64>> = starts()
        .into_iter()
        .map(|p| Vector3::from(hover(p).sample(1e9).p_ned))
        .collect();
    let err = |xs: &[State]| -> Vec<f64> { (0..xs.len()).map(|i| (xs[i].p_ned - goal[i]).norm()).collect() };
    println!(
        "HIL_STATE_QUATERNION: max |decoded - truth| per axis {:?} m; final position vs unquantised direct {gap:.3e} m; tracking error at {} s: MAVLink {:?}, direct {:?}",
        e.as_slice(), STEPS as f64 * 1e-3, err(&run.final_truth), err(&direct)
    );
    // What the quantisation does to the flight is the quantised direct run's business (asserted equal
    // above); this hover shows it is not small for the extended law (docs/mavlink.md).
    assert!(gap > 0.0);
}

#[test]
fn odometry_path_is_the_direct_path_to_float_round_off() {
    let run = run_pair(true);
    assert!(
        run.decoded_is_quantised_truth,
        "a decoded state differs from the f32-rounded truth"
    );
    let direct_f = run_direct(odometry, true);
    assert_eq!(
        run.final_truth, direct_f,
        "MAVLink path vs direct path with the same f32 rounding"
    );
    let direct = run_direct(|x| *x, false);
    let gap: f64 = (0..direct.len())
        .map(|i| (direct[i].p_ned - run.final_truth[i].p_ned).norm())
        .fold(0.0, f64::max);
    println!(
        "ODOMETRY: max |decoded - truth| per axis {:?} m; final position vs direct {gap:.3e} m",
        run.max_err_p.as_slice()
    );
    assert!(run.max_err_p.max() < 1e-5 && gap < 1e-4, "{gap}");
}
