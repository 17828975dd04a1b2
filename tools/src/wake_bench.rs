//! The `wake-bench` experiment (the binary wires its options): how should an autopilot wake? Measures, on this machine, an iceoryx2 plant →
//! autopilot → plant round trip at 1 kHz with the autopilot woken either by an iceoryx2 event
//! (notified by the plant right after it publishes the state) or by its own absolute-deadline
//! timer `--phase-us` after the plant's deadline, with plant and autopilot on the same core or on
//! two cores.
//!
//! The plant thread samples on its 1 kHz deadlines, publishes the state (pub-sub), notifies, then
//! waits on the command event until shortly before its next deadline and records
//! `sense_to_actuate = command received − sample time`, exactly as `baseline-udp` does, so the two
//! are comparable. The autopilot records `state_age` (state publish → read) and, in timer mode,
//! `wake_lateness`. Plant and autopilot are threads of one process: the wake-up paths (a Unix
//! datagram socket per event, futexes, the scheduler) are the same as between processes.
//!
//! One interval log per case, `wake-<mode>-<placement>.hlog`, in `--out-dir`.

use crate::latency_report::rt_args::RtArgs;
use crate::latency_report::summary::{us, Summary};
use clap::ValueEnum;
use iceoryx2::prelude::*;
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId, Recorder};
use ipc_types::rt;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("wake_bench::Stamp")]
pub struct Stamp {
    pub seq: u64,
    pub sample_ns: u64,
    pub publish_ns: u64,
    /// Padding to 64 B, the size of a state sample.
    pub pad: [u64; 5],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Autopilot blocks on an iceoryx2 event the plant notifies after publishing.
    Event,
    /// Autopilot wakes on its own absolute deadline, `--phase-us` after the plant's.
    Timer,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Placement {
    /// Plant and autopilot pinned to the same core.
    Same,
    /// Plant and autopilot on different cores.
    Cross,
}

/// The plant's period (ns): 1 kHz.
pub const PERIOD_NS: u64 = 1_000_000;

/// One run's settings (`wake-bench`'s options).
#[derive(Debug, Clone)]
pub struct Bench {
    /// Seconds per case.
    pub duration_s: f64,
    /// Core of the plant (and of the autopilot for `same`).
    pub plant_core: usize,
    /// Core of the autopilot for `cross`.
    pub autopilot_core: usize,
    /// Timer mode: autopilot deadline after the plant's (µs).
    pub phase_us: u64,
    /// Busy compute time of the autopilot per state (µs).
    pub compute_us: u64,
    /// Folder for the interval logs.
    pub out_dir: PathBuf,
    pub rt: RtArgs,
}

impl Bench {
    /// The settings' first bad value, named as the option that gives it.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.duration_s > 0.0 && self.duration_s.is_finite()) {
            return Err(format!("--duration must be > 0 s, got {}", self.duration_s));
        }
        if self.phase_us * 1000 >= PERIOD_NS {
            return Err(format!(
                "--phase-us must be below the 1000 µs period, got {}",
                self.phase_us
            ));
        }
        Ok(())
    }
}

/// The header of the lines [`run_case`] returns.
pub fn table_header() -> String {
    format!(
        "{:<14} {:>28} {:>28} {:>28}",
        "case", "state_age p50/p99/p99.9", "sense_to_actuate p50/p99/p99.9", "ap wake_lateness p50/p99"
    )
}

pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// The case's name in file names and the table: `event-same`, `timer-cross`, ...
pub fn name(mode: Mode, placement: Placement) -> String {
    let m = match mode {
        Mode::Event => "event",
        Mode::Timer => "timer",
    };
    let p = match placement {
        Placement::Same => "same",
        Placement::Cross => "cross",
    };
    format!("{m}-{p}")
}

/// Runs one case for `b.duration_s`, writes `wake-<case>.hlog` into `b.out_dir` and returns its table line.
pub fn run_case(args: &Bench, mode: Mode, placement: Placement) -> Result<String, BoxError> {
    let case = name(mode, placement);
    let path = args.out_dir.join(format!("wake-{case}.hlog"));
    let config = LoggerConfig {
        comment: format!("wake-bench {case}"),
        ..Default::default()
    };
    let (logger, mut recorders) = LatencyLogger::start_many(&path, config, 2)?;
    let (mut recorder, mut ap_rec) = (recorders.remove(0), recorders.remove(0));
    let prefix = format!("wake_bench_{}_{case}", std::process::id());

    // The services are created here, once, and opened by the two threads.
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let _state = node
        .service_builder(&format!("{prefix}/state").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .create()?;
    let _cmd = node
        .service_builder(&format!("{prefix}/cmd").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .create()?;
    let _state_ev = node
        .service_builder(&format!("{prefix}/state_ev").as_str().try_into()?)
        .event()
        .create()?;
    let _cmd_ev = node
        .service_builder(&format!("{prefix}/cmd_ev").as_str().try_into()?)
        .event()
        .create()?;

    let start_ns = (monotonic_ns() / PERIOD_NS + 200) * PERIOD_NS; // 200 ms to set up, on a ms edge
    let end_ns = start_ns + (args.duration_s * 1e9) as u64;
    let stop = Arc::new(AtomicBool::new(false));
    let ap_core = match placement {
        Placement::Same => args.plant_core,
        Placement::Cross => args.autopilot_core,
    };
    let (ap_opts, plant_opts) = (args.rt.options(Some(ap_core)), args.rt.options(Some(args.plant_core)));
    let (ap_prefix, ap_stop) = (prefix.clone(), stop.clone());
    let (phase_ns, compute_ns) = (args.phase_us * 1000, args.compute_us * 1000);
    let autopilot = std::thread::spawn(move || -> Result<(), BoxError> {
        let report = rt::apply(&ap_opts);
        if !report.all_applied() {
            eprintln!("wake-bench autopilot: {report}");
        }
        autopilot(&ap_prefix, mode, &mut ap_rec, &ap_stop, start_ns + phase_ns, compute_ns)
    });
    let plant_prefix = prefix.clone();
    let plant = std::thread::spawn(move || -> Result<(), BoxError> {
        let report = rt::apply(&plant_opts);
        if !report.all_applied() {
            eprintln!("wake-bench plant: {report}");
        }
        plant(&plant_prefix, &mut recorder, start_ns, end_ns)
    });
    let plant_result = plant.join().map_err(|_| "plant thread panicked")?;
    stop.store(true, Ordering::Release);
    let ap_result = autopilot.join().map_err(|_| "autopilot thread panicked")?;
    plant_result?;
    ap_result?;
    logger.stop()?;

    let read = ipc_types::latency::read_interval_log(&path)?;
    let get = |m: MetricId| read.iter().find(|(t, _)| t == m.name()).map(|(_, h)| Summary::of(h));
    let three = |s: Option<Summary>| match s {
        Some(s) => format!("{:.1}/{:.1}/{:.1}", us(s.p50_ns), us(s.p99_ns), us(s.p999_ns)),
        None => "-".into(),
    };
    let two = |s: Option<Summary>| match s {
        Some(s) => format!("{:.1}/{:.1}", us(s.p50_ns), us(s.p99_ns)),
        None => "-".into(),
    };
    Ok(format!(
        "{case:<14} {:>28} {:>28} {:>28}",
        three(get(MetricId::StateAge)),
        three(get(MetricId::SenseToActuate)),
        two(get(MetricId::WakeLateness))
    ))
}

/// A loop's node and the bench's services under `prefix`: the state and command topics, then
/// their events (created by the bench before the loops start).
type Services = (
    Node<ipc::Service>,
    [iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Stamp, ()>; 2],
    [iceoryx2::service::port_factory::event::PortFactory<ipc::Service>; 2],
);

fn open_services(prefix: &str) -> Result<Services, BoxError> {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let topic = |name: &str| -> Result<_, BoxError> {
        Ok(node
            .service_builder(&format!("{prefix}/{name}").as_str().try_into()?)
            .publish_subscribe::<Stamp>()
            .open()?)
    };
    let event = |name: &str| -> Result<_, BoxError> {
        Ok(node
            .service_builder(&format!("{prefix}/{name}").as_str().try_into()?)
            .event()
            .open()?)
    };
    let topics = [topic("state")?, topic("cmd")?];
    let events = [event("state_ev")?, event("cmd_ev")?];
    Ok((node, topics, events))
}

fn plant(prefix: &str, rec: &mut Recorder, start_ns: u64, end_ns: u64) -> Result<(), BoxError> {
    let (_node, [state, cmd], [state_ev, cmd_ev]) = open_services(prefix)?;
    let publisher = state.publisher_builder().create()?;
    let notifier = state_ev.notifier_builder().create()?;
    let subscriber = cmd.subscriber_builder().create()?;
    let listener = cmd_ev.listener_builder().create()?;
    let mut timer = Periodic::new(PERIOD_NS, start_ns)?;
    loop {
        let tick = timer.wait();
        if tick.deadline_ns >= end_ns {
            return Ok(());
        }
        rec.record(MetricId::PlantWakeLateness, tick.lateness_ns);
        let sample_ns = monotonic_ns();
        publisher.send_copy(Stamp {
            seq: tick.index,
            sample_ns,
            publish_ns: monotonic_ns(),
            pad: [0; 5],
        })?;
        notifier.notify()?;
        // Wait for the command until shortly before the next deadline (ppoll on the listener's fd:
        // Listener::timed_wait rounds its timeout up to a scheduler tick).
        // SAFETY: the fd stays open as long as `listener` lives, which outlives this loop.
        let fd = unsafe { listener.file_descriptor().native_handle() };
        'wait: while wait_readable_until_ns(fd, tick.deadline_ns + PERIOD_NS * 9 / 10)? {
            listener.try_wait(|_| {})?;
            while let Some(c) = subscriber.receive()? {
                rec.record(MetricId::SenseToActuate, monotonic_ns().saturating_sub(c.sample_ns));
                if c.seq == tick.index {
                    break 'wait;
                }
            }
        }
    }
}

fn autopilot(
    prefix: &str,
    mode: Mode,
    rec: &mut Recorder,
    stop: &AtomicBool,
    first_deadline_ns: u64,
    compute_ns: u64,
) -> Result<(), BoxError> {
    let (_node, [state, cmd], [state_ev, cmd_ev]) = open_services(prefix)?;
    let subscriber = state.subscriber_builder().create()?;
    let publisher = cmd.publisher_builder().create()?;
    let notifier = cmd_ev.notifier_builder().create()?;
    // In timer mode nobody listens to the state event: the plant's notify then wakes no one.
    let listener = match mode {
        Mode::Event => Some(state_ev.listener_builder().create()?),
        Mode::Timer => None,
    };
    let mut timer = Periodic::new(PERIOD_NS, first_deadline_ns)?;
    let mut last_seq = None;
    while !stop.load(Ordering::Acquire) {
        match &listener {
            Some(l) => {
                l.timed_wait(|_| {}, Duration::from_millis(50))?;
            }
            None => {
                let tick = timer.wait();
                rec.record(MetricId::WakeLateness, tick.lateness_ns);
            }
        }
        let mut latest = None;
        while let Some(s) = subscriber.receive()? {
            latest = Some(*s);
        }
        let Some(s) = latest.filter(|s| Some(s.seq) != last_seq) else {
            continue;
        };
        last_seq = Some(s.seq);
        rec.record(MetricId::StateAge, monotonic_ns().saturating_sub(s.publish_ns));
        let until = monotonic_ns() + compute_ns;
        while monotonic_ns() < until {
            std::hint::spin_loop();
        }
        publisher.send_copy(Stamp {
            publish_ns: monotonic_ns(),
            ..s
        })?;
        notifier.notify()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        rt: RtArgs,
    }

    fn bench(duration_s: f64, phase_us: u64) -> Bench {
        Bench {
            duration_s,
            plant_core: 1,
            autopilot_core: 0,
            phase_us,
            compute_us: 10,
            out_dir: PathBuf::from("."),
            rt: Cli::parse_from(["t"]).rt,
        }
    }

    #[test]
    fn settings_are_checked_and_cases_named() {
        assert!(bench(1.0, 100).validate().is_ok());
        assert!(bench(0.0, 100).validate().unwrap_err().starts_with("--duration"));
        assert!(bench(f64::NAN, 100).validate().unwrap_err().starts_with("--duration"));
        assert!(bench(1.0, 1000).validate().unwrap_err().starts_with("--phase-us"));
        assert_eq!(name(Mode::Timer, Placement::Cross), "timer-cross");
        assert_eq!(name(Mode::Event, Placement::Same), "event-same");
    }
}
