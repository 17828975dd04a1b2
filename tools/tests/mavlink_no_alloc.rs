//! After start-up the MAVLink links allocate nothing: `MavlinkSource::poll`, `advance` and `state`
//! (and, in the same thread, the emulator's MAVLink mode serving them), counted by a global allocator.

use nalgebra::Vector3;
use plant::mavlink::sim::{MavlinkSim, SimConfig};
use plant::{Command, Fleet, PlantConfig, Readiness, StateSource};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};
use tools::mavlink::link::LinkConfig;
use tools::mavlink::source::MavlinkSource;

/// Counts the allocations of the thread that switched counting on.
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn pair(lockstep: bool, odometry: bool) -> (MavlinkSim, MavlinkSource) {
    let starts = [Vector3::new(0.0, 0.0, -20.0), Vector3::new(5.0, 0.0, -20.0)];
    let cfg = SimConfig {
        base_port: 0,
        lockstep,
        odometry,
        ..SimConfig::default()
    };
    let mut sim = MavlinkSim::bind(Fleet::new(&PlantConfig::default(), &starts, 1e-3), cfg).unwrap();
    let links = (0..2)
        .map(|i| LinkConfig {
            port: sim.port(i),
            ..LinkConfig::loopback(i, 0, 1000)
        })
        .collect();
    let mut src = MavlinkSource::new(links, lockstep).unwrap();
    let t = Instant::now();
    while sim.connected() < 2 {
        sim.service();
        let _ = src.poll(1_000_000);
        assert!(t.elapsed() < Duration::from_secs(10));
    }
    (sim, src)
}

fn lockstep_step(sim: &mut MavlinkSim, src: &mut MavlinkSource, u: &[Command]) {
    sim.send_step();
    while src.poll(2_000_000) != Readiness::Ready {
        sim.service();
    }
    let _ = (src.state(0), src.state(1));
    src.advance(u, 1);
    while sim.wait_answers(Instant::now() + Duration::from_millis(50)).is_none() {}
    sim.step();
}

fn counted(f: impl FnOnce()) -> u64 {
    let before = ALLOCS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.load(Ordering::Relaxed) - before
}

#[test]
fn links_and_the_mavlink_emulator_allocate_nothing_after_start_up() {
    let u = [Command {
        col_rad: 0.001,
        ..Command::default()
    }; 2];
    assert!(
        counted(|| drop(std::hint::black_box(vec![1u8; 10]))) >= 1,
        "the counter counts"
    );
    for odometry in [false, true] {
        let (mut sim, mut src) = pair(true, odometry);
        for _ in 0..200 {
            lockstep_step(&mut sim, &mut src, &u);
        }
        let n = counted(|| {
            for _ in 0..2000 {
                lockstep_step(&mut sim, &mut src, &u);
            }
        });
        assert_eq!(n, 0, "lock-step (odometry {odometry}): {n} allocations in 2000 steps");
        assert_eq!(src.counters(0).steps_answered, 2200);
    }
    // Real time: the simulator steps on its own, the source reports each new state once; commands go
    // out as they arrive (forward) and at a tick only when changed (advance).
    let (mut sim, mut src) = pair(false, false);
    let mut fresh = 0u64;
    let mut step_rt = |sim: &mut MavlinkSim, src: &mut MavlinkSource, k: u64| {
        sim.send_step();
        sim.service();
        let _ = src.arrivals();
        let _ = src.poll(200_000);
        if src.state(0).fresh {
            fresh += 1;
        }
        let v = [Command {
            col_rad: 0.001 * (k % 2) as f64,
            ..Command::default()
        }; 2];
        src.forward(1, &v[1], src.step_index());
        src.advance(&v, 1);
        sim.service();
        sim.step();
    };
    for k in 0..200 {
        step_rt(&mut sim, &mut src, k);
    }
    let n = counted(|| {
        for k in 0..2000 {
            step_rt(&mut sim, &mut src, k);
        }
    });
    assert_eq!(n, 0, "real time: {n} allocations in 2000 steps");
    assert!(fresh > 1000 && src.counters(0).tx_messages > 2000, "{fresh} fresh");
}
