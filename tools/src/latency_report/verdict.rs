//! The latency verdict: pure functions of the summaries, so that every threshold is unit-tested.
//!
//! The headline figures are ratios to baselines measured in the same run on the same cores,
//! because absolute times on a shared VM say more about the host than about the stack.

use super::summary::{us, Summary};
use serde::Serialize;

/// Attitude-loop wake-up lateness p99 may be at most this many times the plain loop's p99.
pub const WAKE_P99_RATIO_MAX: f64 = 1.25;
/// Default largest acceptable fraction of missed attitude deadlines.
pub const MISS_FRACTION_MAX: f64 = 1e-3;

/// What the verdict is computed from. `None` means "not in the run folder".
#[derive(Debug, Clone, Default)]
pub struct VerdictInput {
    /// Attitude-loop period (ns), 1 ms for the 1 kHz inner loop.
    pub period_ns: u64,
    /// Attitude-loop wake-up lateness, all autopilots merged.
    pub wake: Option<Summary>,
    /// Plain periodic loop at the same rate, priority and core.
    pub baseline_wake: Option<Summary>,
    /// cyclictest on the same core and priority (reported beside; used if the plain loop is missing).
    pub cyclictest_wake: Option<Summary>,
    /// The plain loop run beside the stack during the flight (same core and priority).
    pub in_flight_wake: Option<Summary>,
    /// Sense-to-actuate through the stack, all airframes merged.
    pub sense_to_actuate: Option<Summary>,
    /// The same round trip over UDP loopback.
    pub udp_sense_to_actuate: Option<Summary>,
    /// Missed attitude deadlines (count of `deadline_miss` events).
    pub deadline_misses: Option<u64>,
    /// Deadlines the plain periodic loop skipped (shown beside the stack's: the machine's own floor).
    pub baseline_deadline_misses: Option<u64>,
    /// Deadlines the in-flight plain loop skipped.
    pub in_flight_deadline_misses: Option<u64>,
    /// Inner step compute time, all autopilots merged.
    pub inner_compute: Option<Summary>,
    /// Largest acceptable fraction of missed deadlines.
    pub max_miss_fraction: f64,
}

/// Outcome of one check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Pass,
    Fail,
    /// Data missing or undefined (e.g. a baseline of 0): the message says which.
    Unknown,
}

/// One line of the verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    /// Stable identifier, e.g. `wake_p99_ratio`.
    pub name: &'static str,
    pub status: Status,
    /// The figure checked (a ratio, a fraction or µs, as `unit` says).
    pub value: Option<f64>,
    pub unit: &'static str,
    /// The target, in words.
    pub target: String,
    /// The figures behind the value, or why it is unknown.
    pub detail: String,
}

/// All checks and the overall status: fail if any fails, else unknown if any is unknown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    pub overall: Status,
    pub checks: Vec<Check>,
}

/// Computes the verdict. Never panics: missing data makes a check `Unknown` with a message.
pub fn verdict(input: &VerdictInput) -> Verdict {
    let checks = vec![
        wake_ratio(input),
        wake_ratio_in_flight(input),
        s2a(input, "sense_to_actuate_p50", "p50", |s| s.p50_ns),
        s2a(input, "sense_to_actuate_p99", "p99", |s| s.p99_ns),
        misses(input),
        fits_period(input),
    ];
    let overall = if checks.iter().any(|c| c.status == Status::Fail) {
        Status::Fail
    } else if checks.iter().any(|c| c.status == Status::Unknown) {
        Status::Unknown
    } else {
        Status::Pass
    };
    Verdict { overall, checks }
}

fn unknown(name: &'static str, unit: &'static str, target: String, detail: String) -> Check {
    Check {
        name,
        status: Status::Unknown,
        value: None,
        unit,
        target,
        detail,
    }
}

fn pass_if(ok: bool) -> Status {
    if ok {
        Status::Pass
    } else {
        Status::Fail
    }
}

fn wake_ratio(input: &VerdictInput) -> Check {
    let base = match (
        input.baseline_wake.filter(|s| s.count > 0),
        input.cyclictest_wake.filter(|s| s.count > 0),
    ) {
        (Some(b), _) => Ok((b, "baseline-periodic")),
        (None, Some(c)) => Ok((c, "cyclictest (no baseline-periodic log)")),
        (None, None) => {
            Err("no wake-up baseline: neither baseline-periodic.hlog nor cyclictest.hlog in the run folder".into())
        }
    };
    p99_ratio("wake_p99_ratio", "baseline p99", input.wake, base, |wake| {
        match (
            input.cyclictest_wake.filter(|s| s.count > 0 && s.p99_ns > 0),
            input.baseline_wake.is_some(),
        ) {
            (Some(c), true) => format!(
                "; cyclictest p99 {:.1} µs (stack/cyclictest {:.2})",
                us(c.p99_ns),
                wake.p99_ns as f64 / c.p99_ns as f64
            ),
            _ => String::new(),
        }
    })
}

/// The same ratio against the plain loop that ran beside the stack, on an autopilot core at the
/// autopilots' priority, during the flight: both see the same window of host noise, which the
/// sequential baseline does not (its 10 s and the flight's differ by up to 10× at p99 on these VMs).
/// What remains is what being an autopilot among autopilots costs over an empty loop.
fn wake_ratio_in_flight(input: &VerdictInput) -> Check {
    let base = input
        .in_flight_wake
        .filter(|s| s.count > 0)
        .map(|b| (b, "in-flight loop"))
        .ok_or_else(|| {
            "no baseline-periodic-in-flight.hlog in the run folder (tools/run.sh runs it beside real-time flights)"
                .into()
        });
    p99_ratio(
        "wake_p99_ratio_in_flight",
        "in-flight plain loop p99",
        input.wake,
        base,
        |_| match (input.in_flight_deadline_misses, input.in_flight_wake) {
            (Some(m), Some(b)) => {
                let (m, total, pct) = missed_of(b.count, Some(m));
                format!("; the in-flight loop missed {m} of {total} deadlines ({pct:.4} %)")
            }
            _ => String::new(),
        },
    )
}

/// `wake p99 / base p99 <= WAKE_P99_RATIO_MAX`, or `Unknown` saying what is missing; `extra` adds
/// to the detail from the stack's summary.
fn p99_ratio(
    name: &'static str,
    base_words: &str,
    wake: Option<Summary>,
    base: Result<(Summary, &str), String>,
    extra: impl FnOnce(&Summary) -> String,
) -> Check {
    let target = format!("attitude wake-up lateness p99 / {base_words} <= {WAKE_P99_RATIO_MAX}");
    let Some(wake) = wake.filter(|s| s.count > 0) else {
        return unknown(
            name,
            "ratio",
            target,
            "no attitude-loop wake_lateness in the autopilot logs".into(),
        );
    };
    let (base, which) = match base {
        Ok(b) => b,
        Err(why) => return unknown(name, "ratio", target, why),
    };
    if base.p99_ns == 0 {
        return unknown(
            name,
            "ratio",
            target,
            format!("{which} p99 is 0 ns: the ratio is undefined"),
        );
    }
    let ratio = wake.p99_ns as f64 / base.p99_ns as f64;
    let detail = format!(
        "stack p99 {:.1} µs / {which} p99 {:.1} µs{}",
        us(wake.p99_ns),
        us(base.p99_ns),
        extra(&wake)
    );
    Check {
        name,
        status: pass_if(ratio <= WAKE_P99_RATIO_MAX),
        value: Some(ratio),
        unit: "ratio",
        target,
        detail,
    }
}

fn s2a(input: &VerdictInput, name: &'static str, q: &str, pick: fn(&Summary) -> u64) -> Check {
    let target = format!("sense-to-actuate {q} below the UDP loopback baseline's {q}");
    let Some(stack) = input.sense_to_actuate.filter(|s| s.count > 0) else {
        return unknown(name, "µs", target, "no sense_to_actuate in the plant log".into());
    };
    let Some(udp) = input.udp_sense_to_actuate.filter(|s| s.count > 0) else {
        return unknown(
            name,
            "µs",
            target,
            "no UDP baseline: baseline-udp.hlog missing or empty".into(),
        );
    };
    let (a, b) = (pick(&stack), pick(&udp));
    let ratio = if b > 0 {
        format!(" (ratio {:.2})", a as f64 / b as f64)
    } else {
        String::new()
    };
    Check {
        name,
        status: pass_if(a < b),
        value: Some(us(a)),
        unit: "µs",
        target,
        detail: format!("stack {q} {:.1} µs vs UDP {q} {:.1} µs{ratio}", us(a), us(b)),
    }
}

fn misses(input: &VerdictInput) -> Check {
    let name = "deadline_miss_fraction";
    let target = format!(
        "missed attitude deadlines <= {} of all deadlines",
        input.max_miss_fraction
    );
    let Some(wake) = input.wake.filter(|s| s.count > 0) else {
        return unknown(
            name,
            "fraction",
            target,
            "no attitude-loop ticks (wake_lateness) recorded".into(),
        );
    };
    let (missed, total, pct) = missed_of(wake.count, input.deadline_misses);
    let fraction = pct / 100.0;
    let mut detail = format!("{missed} missed of {total} deadlines ({pct:.4} %)");
    for (who, base, base_missed) in [
        ("baseline-periodic", input.baseline_wake, input.baseline_deadline_misses),
        ("in-flight loop", input.in_flight_wake, input.in_flight_deadline_misses),
    ] {
        if let Some(base) = base.filter(|s| s.count > 0) {
            let (m, t, pct) = missed_of(base.count, base_missed);
            detail += &format!("; {who} {m} of {t} ({pct:.4} %)");
        }
    }
    Check {
        name,
        status: pass_if(fraction <= input.max_miss_fraction),
        value: Some(fraction),
        unit: "fraction",
        target,
        detail,
    }
}

/// A loop's missed deadlines out of all its deadlines (`kept` ticks plus the missed ones) and the
/// percentage; a log without deadline_miss lines means no miss was ever recorded.
fn missed_of(kept: u64, missed: Option<u64>) -> (u64, u64, f64) {
    let m = missed.unwrap_or(0);
    let total = kept + m;
    (m, total, m as f64 / total as f64 * 100.0)
}

fn fits_period(input: &VerdictInput) -> Check {
    let name = "inner_fits_period";
    let target = format!(
        "wake-up lateness p99 + inner compute p99 < attitude period {:.0} µs",
        us(input.period_ns)
    );
    let Some(inner) = input.inner_compute.filter(|s| s.count > 0) else {
        return unknown(name, "µs", target, "no inner_compute in the autopilot logs".into());
    };
    let Some(wake) = input.wake.filter(|s| s.count > 0) else {
        return unknown(
            name,
            "µs",
            target,
            "no attitude-loop wake_lateness in the autopilot logs".into(),
        );
    };
    if input.period_ns == 0 {
        return unknown(name, "µs", target, "attitude period is 0".into());
    }
    let used = wake.p99_ns + inner.p99_ns;
    Check {
        name,
        status: pass_if(used < input.period_ns),
        value: Some(us(used)),
        unit: "µs",
        target,
        detail: format!(
            "inner compute p50 {:.1} µs, p99 {:.1} µs; wake p99 {:.1} µs; {:.1} % of the period used at p99",
            us(inner.p50_ns),
            us(inner.p99_ns),
            us(wake.p99_ns),
            used as f64 / input.period_ns as f64 * 100.0
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(p50_us: u64, p99_us: u64, count: u64) -> Option<Summary> {
        Some(Summary {
            count,
            p50_ns: p50_us * 1000,
            p90_ns: p50_us * 1000,
            p99_ns: p99_us * 1000,
            p999_ns: p99_us * 1000,
            max_ns: p99_us * 1000,
        })
    }

    fn full() -> VerdictInput {
        VerdictInput {
            period_ns: 1_000_000,
            wake: s(30, 100, 10_000),
            baseline_wake: s(25, 90, 10_000),
            cyclictest_wake: s(20, 60, 10_000),
            in_flight_wake: s(28, 95, 40_000),
            sense_to_actuate: s(10, 40, 10_000),
            udp_sense_to_actuate: s(40, 700, 10_000),
            deadline_misses: Some(5),
            baseline_deadline_misses: Some(10),
            in_flight_deadline_misses: Some(40),
            inner_compute: s(8, 20, 10_000),
            max_miss_fraction: MISS_FRACTION_MAX,
        }
    }

    fn check<'a>(v: &'a Verdict, name: &str) -> &'a Check {
        v.checks.iter().find(|c| c.name == name).unwrap()
    }

    #[test]
    fn all_targets_met_passes() {
        let v = verdict(&full());
        assert_eq!(v.overall, Status::Pass, "{v:#?}");
        let ratio = check(&v, "wake_p99_ratio");
        assert!((ratio.value.unwrap() - 100.0 / 90.0).abs() < 1e-12);
        assert!(ratio.detail.contains("cyclictest p99 60.0 µs"), "{}", ratio.detail);
        let miss = check(&v, "deadline_miss_fraction");
        assert!((miss.value.unwrap() - 5.0 / 10_005.0).abs() < 1e-15);
        assert!(
            miss.detail
                .ends_with("baseline-periodic 10 of 10010 (0.0999 %); in-flight loop 40 of 40040 (0.0999 %)"),
            "{}",
            miss.detail
        );
        assert_eq!(check(&v, "inner_fits_period").value, Some(120.0));
    }

    #[test]
    fn in_flight_ratio_uses_the_loop_beside_the_stack() {
        let mut i = full();
        let c = verdict(&i)
            .checks
            .into_iter()
            .find(|c| c.name == "wake_p99_ratio_in_flight")
            .unwrap();
        assert_eq!(c.status, Status::Pass);
        assert!((c.value.unwrap() - 100.0 / 95.0).abs() < 1e-12);
        assert!(
            c.detail.ends_with("missed 40 of 40040 deadlines (0.0999 %)"),
            "{}",
            c.detail
        );
        // Judged on its own: a quiet sequential baseline does not change it.
        i.baseline_wake = s(25, 20, 10_000);
        i.in_flight_wake = s(28, 79, 40_000);
        let v = verdict(&i);
        assert_eq!(check(&v, "wake_p99_ratio").status, Status::Fail);
        assert_eq!(check(&v, "wake_p99_ratio_in_flight").status, Status::Fail);
        i.in_flight_wake = None;
        let v = verdict(&i);
        let c = check(&v, "wake_p99_ratio_in_flight");
        assert_eq!(c.status, Status::Unknown);
        assert!(c.detail.contains("baseline-periodic-in-flight.hlog"), "{}", c.detail);
    }

    #[test]
    fn ratio_threshold_is_inclusive() {
        let mut i = full();
        i.wake = s(30, 125, 10_000);
        i.baseline_wake = s(30, 100, 10_000);
        assert_eq!(check(&verdict(&i), "wake_p99_ratio").status, Status::Pass);
        i.wake = s(30, 126, 10_000);
        let v = verdict(&i);
        assert_eq!(check(&v, "wake_p99_ratio").status, Status::Fail);
        assert_eq!(v.overall, Status::Fail);
    }

    #[test]
    fn sense_to_actuate_must_be_strictly_below_udp() {
        let mut i = full();
        i.sense_to_actuate = s(40, 40, 100);
        let v = verdict(&i);
        assert_eq!(check(&v, "sense_to_actuate_p50").status, Status::Fail);
        assert_eq!(check(&v, "sense_to_actuate_p99").status, Status::Pass);
        assert!(check(&v, "sense_to_actuate_p50").detail.contains("ratio 1.00"));
    }

    #[test]
    fn miss_fraction_and_period_budget() {
        let mut i = full();
        i.deadline_misses = Some(100);
        i.inner_compute = s(8, 950, 10_000);
        let v = verdict(&i);
        assert_eq!(check(&v, "deadline_miss_fraction").status, Status::Fail);
        assert_eq!(check(&v, "inner_fits_period").status, Status::Fail);
        i.deadline_misses = None;
        assert_eq!(check(&verdict(&i), "deadline_miss_fraction").value, Some(0.0));
    }

    #[test]
    fn missing_baselines_give_clear_unknowns_not_panics() {
        let mut i = full();
        i.baseline_wake = None;
        let v = verdict(&i);
        let ratio = check(&v, "wake_p99_ratio");
        assert_eq!(ratio.status, Status::Fail, "100 µs against cyclictest's 60 µs");
        assert!((ratio.value.unwrap() - 100.0 / 60.0).abs() < 1e-12);
        assert!(
            ratio.detail.contains("cyclictest (no baseline-periodic log)"),
            "{}",
            ratio.detail
        );

        i.cyclictest_wake = None;
        i.udp_sense_to_actuate = None;
        let v = verdict(&i);
        assert_eq!(v.overall, Status::Unknown);
        assert!(check(&v, "wake_p99_ratio").detail.contains("no wake-up baseline"));
        assert!(check(&v, "sense_to_actuate_p99")
            .detail
            .contains("baseline-udp.hlog missing"));

        i.baseline_wake = s(0, 0, 10);
        assert!(check(&verdict(&i), "wake_p99_ratio")
            .detail
            .contains("ratio is undefined"));

        let empty = verdict(&VerdictInput::default());
        assert_eq!(empty.overall, Status::Unknown);
        assert!(empty
            .checks
            .iter()
            .all(|c| c.status == Status::Unknown && !c.detail.is_empty()));
    }

    #[test]
    fn a_failure_outranks_unknowns() {
        let mut i = full();
        i.udp_sense_to_actuate = None;
        i.deadline_misses = Some(1_000_000);
        assert_eq!(verdict(&i).overall, Status::Fail);
    }
}
