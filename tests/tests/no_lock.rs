//! The real-time loops take no lock and allocate nothing (issue 15): each runtime runs its loop over
//! the real iceoryx2 ports and the real record, event and latency threads, on a thread whose every
//! `futex` call is counted (`ipc_types::lock_trap`, a seccomp filter) and whose every allocation is
//! counted (a counting global allocator, per thread), and both counts over the loop stay 0: no lock
//! waited on, no thread woken through one (the writer threads poll their lock-free rings), no heap
//! touched. The counter's own test shows it catches a wake-up through a channel and a mutex waited on;
//! `counting_allocator_counts_this_thread` shows the allocation count catches one.

use autopilot::runtime::{AutopilotLoop, IoxPlantPorts, RingTelemetry as ApTelemetry, PENDING};
use autopilot::{Autopilot, AutopilotConfig, Quintic};
use e2e_tests::*;
use ipc_types::clock::{monotonic_ns, MonotonicClock, Periodic};
use ipc_types::lock_trap::FutexCounter;
use ipc_types::mode::RunMode;
use ipc_types::outputs::{OutputSpec, Outputs};
use ipc_types::samples::{AirframeStateSample, STATE_FLAG_END};
use ipc_types::services::{self, StackServices};
use ipc_types::summary::{AutopilotEnd, EndReason};
use ipc_types::ulog::{params_of, LogEnd, ULogFile, ULogMeta, ULogSink};
use ipc_types::writer::{CsvSink, Drain, RecordSink};
use nalgebra::Vector3;
use plant::runtime::{AutopilotPorts, IoxAutopilotPorts, PlantEvent, PlantSide, PlantSideConfig, RingTelemetry};
use plant::{Fleet, HeliParams, PlantConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Counts the allocations and frees of the threads that have counting switched on, by size.
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
static FREES: AtomicU64 = AtomicU64::new(0);
/// Allocations by size in bytes (the last slot: this size or larger).
static BY_SIZE: [AtomicU64; 1025] = [const { AtomicU64::new(0) }; 1025];
thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.with(|c| c.get())
}

fn count_alloc(l: Layout) {
    if counting() {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        BY_SIZE[l.size().min(1024)].fetch_add(1, Ordering::Relaxed);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count_alloc(l);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        if counting() {
            FREES.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count_alloc(l);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// What a counted stretch of one thread did with the heap.
#[derive(Debug, Default, PartialEq)]
struct HeapUse {
    allocs: u64,
    frees: u64,
    /// `(size in bytes, allocations)` of every size allocated.
    sizes: Vec<(usize, u64)>,
}

/// Runs `f` on this thread with its heap use counted (one counted stretch at a time in a process:
/// the tests of this file run one thread each).
fn heap_use<T>(f: impl FnOnce() -> T) -> (T, HeapUse) {
    let snap = || -> (u64, u64, Vec<u64>) {
        let sizes = BY_SIZE.iter().map(|a| a.load(Ordering::Relaxed)).collect();
        (ALLOCS.load(Ordering::Relaxed), FREES.load(Ordering::Relaxed), sizes)
    };
    let (a0, f0, s0) = snap();
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    let (a1, f1, s1) = snap();
    let sizes = (0..s0.len())
        .filter(|&i| s1[i] > s0[i])
        .map(|i| (i, s1[i] - s0[i]))
        .collect();
    (
        r,
        HeapUse {
            allocs: a1 - a0,
            frees: f1 - f0,
            sizes,
        },
    )
}

/// iceoryx2 0.10's `Publisher::loan_uninit` boxes the loan's shared state (one `Rc` per sample,
/// freed when the sample is sent): the one allocation a loop may make, measured here on a real
/// publisher as its size. glibc serves it from the thread's cache (no lock: the futex count
/// stays 0), and it is freed within the step, so the heap does not grow.
fn loan_allocation() -> usize {
    let pfx = prefix("nolockcal");
    let svc = StackServices::new(&pfx, 1).unwrap();
    let node = services::create_node(&services::plant_node_name(&pfx)).unwrap();
    let mut plant = IoxAutopilotPorts::open(&node, &svc).unwrap();
    let (_, u) = heap_use(|| plant.publish_state(0, &state(0, 0, 0)));
    assert_eq!((u.allocs, u.frees, u.sizes.len()), (1, 1, 1), "{u:?}");
    u.sizes[0].0
}

/// A loop's heap use is only iceoryx2's loans: every allocation of their size, each freed.
fn assert_only_loans(who: &str, u: &HeapUse, loan_size: usize, samples_sent: u64) {
    assert_eq!(
        u.sizes.iter().map(|s| s.0).collect::<Vec<_>>(),
        vec![loan_size],
        "{who}: {u:?}"
    );
    assert_eq!(u.allocs, u.frees, "{who} kept memory: {u:?}");
    assert!(
        u.allocs <= samples_sent,
        "{who}: {} allocations for {samples_sent} samples sent",
        u.allocs
    );
}

#[test]
fn the_heap_count_catches_an_allocation() {
    let (v, u) = heap_use(|| std::hint::black_box(vec![1u8; 100]).len());
    assert_eq!((v, u.allocs, u.frees, u.sizes), (100, 1, 1, vec![(100, 1)]));
}

const HOVER: [f64; 3] = [0.0, 0.0, -10.0];

fn hover() -> Quintic {
    let p = Vector3::from(HOVER);
    Quintic {
        p0_ned: p,
        p1_ned: p,
        t0_s: 0.0,
        duration_s: 1.0,
        yaw_rad: 0.0,
    }
}

/// The autopilot's outputs as its process has them: CSV and ULog records, the latency log.
fn autopilot_outputs(dir: &Path, cfg: &AutopilotConfig) -> (Outputs, ApTelemetry) {
    let meta = ULogMeta {
        sys_name: "heli-formation".into(),
        ver_sw: "test".into(),
        airframe: 0,
        scenario: "hover".into(),
        gains_preset: "extended".into(),
        params: params_of(cfg).unwrap(),
    };
    let sinks: Vec<Box<dyn RecordSink>> = vec![
        Box::new(CsvSink::create(&dir.join("ap0.csv"), 20).unwrap()),
        Box::new(ULogSink::create(&dir.join("ap0.ulg"), &meta).unwrap()),
    ];
    let spec = OutputSpec {
        name: "ap-writer".into(),
        sinks,
        latency: Some((dir.join("autopilot-0.hlog"), "no-lock test".into())),
    };
    let (o, records, latency) = Outputs::start(spec).unwrap();
    (o, ApTelemetry { records, latency })
}

fn state(a: usize, k: u64, flags: u32) -> AirframeStateSample {
    AirframeStateSample {
        seq: k,
        step_index: k,
        t_sample_ns: monotonic_ns(),
        t_publish_ns: monotonic_ns(),
        sim_time_s: k as f64 * 1e-3,
        airframe: a as u32,
        flags,
        p_ned_m: [HOVER[0], HOVER[1] + 10.0 * a as f64, HOVER[2]],
        ..AirframeStateSample::default()
    }
}

/// The autopilot's loop (lock-step, event wake: the path where it waits for the plant's events, its
/// neighbours' states, and hands every step's record and timing to the writer threads) on a trapped
/// thread, driven by the plant's real ports from this thread for 2000 steps.
#[test]
fn the_autopilot_loop_takes_no_lock() {
    let loan_size = loan_allocation();
    let dir = out_dir("no-lock-ap");
    let pfx = prefix("nolockap");
    let svc = StackServices::new(&pfx, 2).unwrap();
    let plant_node = services::create_node(&services::plant_node_name(&pfx)).unwrap();
    let mut plant = IoxAutopilotPorts::open(&plant_node, &svc).unwrap();
    let (svc2, dir2, pfx2) = (svc.clone(), dir.clone(), pfx.clone());
    let ap = std::thread::spawn(move || {
        let cfg = AutopilotConfig::default();
        let node = services::create_node(&services::autopilot_node_name(&pfx2, 0)).unwrap();
        let mut ports = IoxPlantPorts::open(&node, &svc2, 0, PENDING).unwrap();
        let (outputs, mut tel) = autopilot_outputs(&dir2, &cfg);
        let ap = Autopilot::new(&cfg, HeliParams::table1());
        let mut lp = AutopilotLoop::new(0, 2, ap, hover(), Vector3::from(HOVER), true);
        let counter = FutexCounter::arm().unwrap();
        let before = counter.calls();
        let (end, heap) = heap_use(|| lp.run_event(&mut ports, &MonotonicClock, &mut tel, &|| false));
        let trapped = counter.calls() - before;
        // Start-up and shutdown are outside the promise: the loop is over.
        let steps = lp.summary(end, RunMode::Lockstep, "event", 0.0).steps;
        drop((ports, node));
        (end, steps, trapped, heap, outputs, tel)
    });
    const STEPS: u64 = 2000;
    let mut k = 0;
    let start = Instant::now();
    while k < STEPS {
        for a in 0..2 {
            plant.publish_state(a, &state(a, k, 0));
        }
        plant.notify(0);
        // Wait for the command of step k (bounded: a guard, not a timing check).
        loop {
            if let Some(c) = plant.receive_command(0) {
                if c.step_index == k {
                    break;
                }
            }
            assert!(start.elapsed() < Duration::from_secs(120), "no command for step {k}");
            plant.update_connections(0);
            plant.wait_commands_until(monotonic_ns() + 1_000_000);
            if k == 0 {
                for a in 0..2 {
                    plant.publish_state(a, &state(a, 0, 0));
                }
                plant.notify(0);
            }
        }
        k += 1;
    }
    for a in 0..2 {
        plant.publish_state(a, &state(a, k, STATE_FLAG_END));
    }
    plant.notify(0);
    let (end, steps, trapped, heap, outputs, tel) = ap.join().unwrap();
    drop(tel);
    let written = outputs.finish().unwrap();
    assert_eq!(end, AutopilotEnd::EndOfRun);
    // Every step answered (the resent first state is a repeat, skipped).
    assert_eq!(steps, STEPS);
    assert_eq!(trapped, 0, "the autopilot loop made {trapped} futex calls");
    // One command per step and a status heartbeat now and then: every sample's loan.
    assert_only_loans("the autopilot loop", &heap, loan_size, STEPS + STEPS / 50);
    // The records went through: every step's record, in the CSV (every 20th) and the closed ULog.
    assert_eq!(written.records.written, STEPS);
    assert_eq!(written.records.dropped, 0);
    assert_eq!(lines(&dir.join("ap0.csv")), 1 + STEPS as usize / 20);
    assert_eq!(ULogFile::read(&dir.join("ap0.ulg")).unwrap().end, LogEnd::Closed);
}

/// The plant side's real-time loop (start barrier, absolute deadlines, latching commands between ticks
/// with ppoll, records, events, latency) on a trapped thread, with one real autopilot loop answering
/// on its own timer, for 1.5 s.
#[test]
fn the_plant_real_time_loop_takes_no_lock() {
    let loan_size = loan_allocation();
    let dir = out_dir("no-lock-plant");
    let pfx = prefix("nolockpl");
    let svc = StackServices::new(&pfx, 1).unwrap();
    // The autopilot's ports first, so the plant connects to them before its loop: a subscriber that
    // joins later costs the publisher a connection set-up (shared-memory files, names), start-up work.
    let cfg = AutopilotConfig::default();
    let node = services::create_node(&services::autopilot_node_name(&pfx, 0)).unwrap();
    let mut ports = IoxPlantPorts::open(&node, &svc, 0, PENDING).unwrap();
    let (svc2, dir2, pfx2) = (svc.clone(), dir.clone(), pfx.clone());
    let plant = std::thread::spawn(move || {
        let node = services::create_node(&services::plant_node_name(&pfx2)).unwrap();
        let mut ports = IoxAutopilotPorts::open(&node, &svc2).unwrap();
        ports.update_connections(0);
        let spec = OutputSpec {
            name: "plant-writer".into(),
            sinks: vec![Box::new(CsvSink::create(&dir2.join("plant.csv"), 1).unwrap())],
            latency: Some((dir2.join("plant.hlog"), "no-lock test".into())),
        };
        let (outputs, records, latency) = Outputs::start(spec).unwrap();
        let (events, drain) = Drain::spawn("events", 64, Duration::from_millis(10), |_e: PlantEvent| {}).unwrap();
        let mut tel = RingTelemetry {
            records,
            events: Some(events),
            latency,
            events_dropped: 0,
        };
        let cfg = PlantSideConfig {
            mode: RunMode::Realtime,
            max_steps: 1500,
            goals_ned_m: vec![HOVER],
            tf_s: 100.0,
            hover_s: 1.0,
            reach_tol_m: 0.1,
            policy: Default::default(),
            record_every: 20,
            notify: false,
            timeouts: Default::default(),
        };
        let fleet = Fleet::new(&PlantConfig::default(), &[Vector3::from(HOVER)], 1e-3);
        let mut side = PlantSide::new(fleet, cfg);
        let counter = FutexCounter::arm().unwrap();
        let before = counter.calls();
        let (end, heap) = heap_use(|| {
            side.run_realtime(&mut ports, &MonotonicClock, &mut tel, &|| false, |now| {
                Periodic::new(1_000_000, (now / 1_000_000 + 2) * 1_000_000).unwrap()
            })
        });
        let trapped = counter.calls() - before;
        side.finish(&mut ports, &MonotonicClock);
        let s = side.summary(end, Default::default());
        drop((ports, node));
        (end, s, trapped, heap, outputs, drain, tel)
    });
    // The autopilot, untrapped, on its own timer.
    let mut lp = AutopilotLoop::new(
        0,
        1,
        Autopilot::new(&cfg, HeliParams::table1()),
        hover(),
        Vector3::from(HOVER),
        false,
    );
    let mut pacer = Periodic::new(1_000_000, (monotonic_ns() / 1_000_000 + 2) * 1_000_000 + 200_000).unwrap();
    let end_ap = lp.run_timer(
        &mut ports,
        &MonotonicClock,
        &mut pacer,
        &mut ApTelemetry::default(),
        &|| false,
    );
    let (end, s, trapped, heap, outputs, drain, tel) = plant.join().unwrap();
    drop(tel);
    outputs.finish().unwrap();
    drain.finish().unwrap();
    assert_eq!(end_ap, AutopilotEnd::EndOfRun);
    assert_eq!(end, EndReason::Duration);
    assert_eq!(trapped, 0, "the plant's loop made {trapped} futex calls");
    assert_only_loans("the plant's loop", &heap, loan_size, s.steps + s.steps / 50);
    assert!(s.cmds_received[0] > 1000, "{:?}", s.cmds_received);
    assert!(lines(&dir.join("plant.csv")) > 50);
}
