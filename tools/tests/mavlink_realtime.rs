//! Real time through the MAVLink pair: the emulator's MAVLink mode free-running at 1 kHz on absolute
//! deadlines in one thread, the bridge's `MavlinkSource` polled by a 1 kHz loop in another, the
//! extended autopilot hovering two airframes on ODOMETRY states. The answers carry no lock-step flag,
//! the simulator applies them as they come (zero-order hold), and the formation holds its hover. A
//! state is reported fresh once (the step it is of is new): the autopilot steps on it once, and a tick
//! without a new state keeps the last command.

use autopilot::{Autopilot, AutopilotConfig, Law};
use ipc_types::clock::{monotonic_ns, Periodic};
use ipc_types::RefPoint;
use nalgebra::Vector3;
use plant::mavlink::sim::{MavlinkSim, SimConfig};
use plant::{Command, Disturbance, Fleet, HeliParams, PlantConfig, StateSource, Uncertainty};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use tools::mavlink::link::LinkConfig;
use tools::mavlink::source::MavlinkSource;

#[test]
fn a_free_running_emulator_is_flown_through_the_links_in_real_time() {
    let starts = [Vector3::new(0.0, 0.0, -20.0), Vector3::new(6.0, 0.0, -20.0)];
    let cfg = SimConfig {
        base_port: 0,
        lockstep: false,
        odometry: true,
        ..SimConfig::default()
    };
    // The paper's 30 % parameter bias and section IV disturbance: off trim, so every step's command
    // differs from the last and is sent (a hover at exact trim gives exactly zero commands, unchanged).
    let plant = PlantConfig {
        uncertainty: Uncertainty::uniform(0.3),
        disturbance: Disturbance::paper(0.05),
        ..PlantConfig::default()
    };
    let mut sim = MavlinkSim::bind(Fleet::new(&plant, &starts, 1e-3), cfg).unwrap();
    let ports = [sim.port(0), sim.port(1)];
    let stop = Arc::new(AtomicBool::new(false));
    let stop_sim = stop.clone();
    let sim_thread = std::thread::spawn(move || {
        while sim.connected() < 2 && !stop_sim.load(Ordering::Relaxed) {
            sim.idle_until_ns(monotonic_ns() + 1_000_000);
        }
        let mut timer = Periodic::new(1_000_000, monotonic_ns() + 1_000_000).unwrap();
        while !stop_sim.load(Ordering::Relaxed) && sim.fleet().t_s < 4.0 {
            sim.idle_until_ns(timer.next_deadline_ns());
            timer.wait();
            sim.step();
            sim.send_step();
        }
        sim
    });
    let links = (0..2)
        .map(|i| LinkConfig {
            port: ports[i],
            ..LinkConfig::loopback(i, 0, 1000)
        })
        .collect();
    let mut src = MavlinkSource::new(links, false).unwrap();
    let mut aps: Vec<Autopilot> = (0..2)
        .map(|_| Autopilot::new(&AutopilotConfig::for_law(Law::Extended), HeliParams::table1()))
        .collect();
    let mut timer = Periodic::new(1_000_000, monotonic_ns() + 1_000_000).unwrap();
    // States reported fresh, per link.
    let mut fresh = [0u64; 2];
    let mut u = [Command::default(); 2];
    let mut last_t = [f64::NEG_INFINITY; 2];
    let mut repeats = 0u64;
    let t_end = Instant::now() + Duration::from_secs(20);
    while !sim_thread.is_finished() && Instant::now() < t_end {
        timer.wait();
        let _ = src.poll(0);
        for i in 0..2 {
            let s = src.state(i);
            if s.fresh {
                if s.t_s <= last_t[i] {
                    repeats += 1;
                }
                last_t[i] = s.t_s;
                fresh[i] += 1;
                let r = RefPoint {
                    p_ned: starts[i].into(),
                    v_ned: [0.0; 3],
                    a_ned: [0.0; 3],
                    yaw_rad: 0.0,
                    ..RefPoint::default()
                };
                u[i] = aps[i].step(&s.state, &r, &[src.state(1 - i).state.p_ned]);
            }
        }
        src.advance(&u, 1);
    }
    stop.store(true, Ordering::Relaxed);
    let sim = sim_thread.join().unwrap();
    assert!(sim.fleet().t_s >= 4.0, "the simulator ran {} s", sim.fleet().t_s);
    for i in 0..2 {
        let err = (sim.fleet().airframes[i].state.p_ned - starts[i]).norm();
        assert!(err < 0.1, "airframe {i} drifted {err} m from its hover");
        let c = sim.counters(i);
        assert!(c.answers_without_lockstep_flag > 1000, "{c:?}");
        assert_eq!((c.stale_answers, c.invalid_fields, c.bad_crc), (0, 0, 0));
        let l = src.counters(i);
        assert_eq!(l.steps_answered, 0, "no lock-step answers in real time");
        println!("airframe {i}: hover error {err:.2e} m; sim {c:?}; link {l:?}");
    }
    // Each link reported at most one fresh state per simulator step (none invented), and most steps'
    // (per link, not both on the same tick: the two threads' phases wander on a loaded host).
    let sim_steps = sim.fleet().step_index;
    for f in fresh {
        assert!(
            f <= sim_steps && f * 2 >= sim_steps,
            "fresh {fresh:?} of {sim_steps} steps"
        );
    }
    assert_eq!(repeats, 0, "a state was reported fresh twice");
}
