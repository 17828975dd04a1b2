//! The timer-wake phase of an autopilot: when, after the plant's tick, its attitude loop wakes.
//!
//! The plant samples and publishes every state at its tick; an autopilot woken by its own timer reads
//! the newest state `φ` later. The airframes that share a core wake one after another, `step` apart, so
//! that none queues behind another's cycle (docs/latency.md has the measurements behind the 80 µs
//! default), and all of them wake within 0.1-0.9 of the period.

/// Phase (ns after the plant's tick) of `airframe` out of `airframes` spread over `cores` cores in
/// run.sh's alternating placement: `0.1·period + slot·min(step, 0.8·period / per_core)`, where `slot`
/// is the airframe's rank among those on its core.
pub fn timer_phase_ns(airframe: usize, airframes: usize, cores: usize, period_ns: u64, step_ns: u64) -> u64 {
    let cores = cores.max(1);
    let per_core = airframes.div_ceil(cores).max(1) as u64;
    let slot = (airframe / cores) as u64;
    period_ns / 10 + slot * step_ns.min(period_ns * 8 / 10 / per_core)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    #[test]
    fn paper10_on_two_cores_wakes_80_us_apart() {
        let ph: Vec<u64> = (0..10).map(|i| timer_phase_ns(i, 10, 2, MS, 80_000) / 1_000).collect();
        assert_eq!(ph, [100, 100, 180, 180, 260, 260, 340, 340, 420, 420]);
    }

    #[test]
    fn many_airframes_stay_inside_the_period() {
        for n in [1, 2, 10, 20, 40, 200] {
            for cores in [1, 2] {
                for i in 0..n {
                    let p = timer_phase_ns(i, n, cores, MS, 80_000);
                    assert!(
                        (MS / 10..=9 * MS / 10).contains(&p),
                        "n {n} cores {cores} airframe {i}: {p} ns"
                    );
                }
            }
        }
        // 40 airframes on two cores: 20 per core, 40 µs apart (0.8 ms / 20).
        assert_eq!(timer_phase_ns(39, 40, 2, MS, 80_000), 100_000 + 19 * 40_000);
    }
}
