//! The control loops are real-time safe: after construction, a step allocates nothing.

use autopilot::{Autopilot, AutopilotConfig, Law, Quintic};
use ipc_types::Reference;
use nalgebra::Vector3;
use plant::{Fleet, HeliParams, PlantConfig};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

/// Counts the allocations made by a thread while it has counting switched on (the test harness's
/// own threads allocate at times of their own).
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

#[test]
fn steps_and_tracking_statistics_allocate_nothing_for_every_law() {
    for law in [Law::Extended, Law::Paper, Law::Printed] {
        let cfg = AutopilotConfig::for_law(law);
        let mut ap = Autopilot::new(&cfg, HeliParams::table1());
        let q = Quintic {
            p0_ned: Vector3::zeros(),
            p1_ned: Vector3::new(50.0, 20.0, -10.0),
            t0_s: 0.0,
            duration_s: 10.0,
            yaw_rad: 0.1,
        };
        let mut fleet = Fleet::new(&PlantConfig::default(), &[Vector3::new(1.0, 0.0, 0.0)], 1e-3);
        let neighbors = [Vector3::new(4.0, 0.0, 0.0), Vector3::new(0.0, 6.0, 0.0)];
        let mut stats = autopilot::tracking::TrackingStats::new(1.0);
        let before = ALLOCS.load(Ordering::Relaxed);
        COUNTING.with(|c| c.set(true));
        for k in 0..2000u32 {
            let x = fleet.airframes[0].state;
            let r = q.sample(f64::from(k) * 1e-3);
            let u = if k % 500 == 499 {
                ap.hold_level(&x)
            } else {
                ap.step(&x, &r, &neighbors)
            };
            // Also the split API a runtime uses to time the loops separately.
            if ap.outer_due() {
                let _ = ap.outer_output();
            }
            let e = Vector3::from(r.p_ned) - x.p_ned;
            stats.add(
                f64::from(k) * 1e-3,
                &e.into(),
                &(ap.outer_output().theta_d_rad - x.theta_rad).into(),
            );
            fleet.step(&[u]);
        }
        COUNTING.with(|c| c.set(false));
        assert_eq!(stats.whole().samples, 2000);
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(
            after - before,
            0,
            "{law:?}: {} allocations in 2000 steps",
            after - before
        );
    }
}
