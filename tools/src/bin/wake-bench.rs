//! `wake-bench`: how should an autopilot wake? Measures, on this machine, an iceoryx2 plant →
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

use clap::{Parser, ValueEnum};
use iceoryx2::prelude::*;
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId, Recorder};
use ipc_types::rt;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tools::latency_report::rt_args::RtArgs;
use tools::latency_report::summary::{us, Summary};

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("wake_bench::Stamp")]
struct Stamp {
    seq: u64,
    sample_ns: u64,
    publish_ns: u64,
    /// Padding to 64 B, the size of a state sample.
    pad: [u64; 5],
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Mode {
    /// Autopilot blocks on an iceoryx2 event the plant notifies after publishing.
    Event,
    /// Autopilot wakes on its own absolute deadline, `--phase-us` after the plant's.
    Timer,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Placement {
    /// Plant and autopilot pinned to the same core.
    Same,
    /// Plant and autopilot on different cores.
    Cross,
}

#[derive(Parser, Debug)]
#[command(
    name = "wake-bench",
    about = "iceoryx2 event wake-up vs own timer, same vs cross core"
)]
struct Args {
    /// Seconds per case.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Modes to run (default: both).
    #[arg(long, value_enum)]
    mode: Vec<Mode>,
    /// Placements to run (default: both).
    #[arg(long, value_enum)]
    placement: Vec<Placement>,
    /// Core of the plant (and of the autopilot for `same`).
    #[arg(long, default_value_t = 1)]
    plant_core: usize,
    /// Core of the autopilot for `cross`.
    #[arg(long, default_value_t = 0)]
    autopilot_core: usize,
    /// Timer mode: autopilot deadline after the plant's (µs).
    #[arg(long, default_value_t = 100)]
    phase_us: u64,
    /// Busy compute time of the autopilot per state (µs).
    #[arg(long, default_value_t = 10)]
    compute_us: u64,
    /// Folder for the interval logs.
    #[arg(long, default_value = ".")]
    out_dir: PathBuf,
    #[command(flatten)]
    rt: RtArgs,
}

const PERIOD_NS: u64 = 1_000_000;

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.duration > 0.0 && args.duration.is_finite()) {
        eprintln!("wake-bench: --duration must be > 0 s, got {}", args.duration);
        return ExitCode::from(2);
    }
    if args.phase_us * 1000 >= PERIOD_NS {
        eprintln!(
            "wake-bench: --phase-us must be below the 1000 µs period, got {}",
            args.phase_us
        );
        return ExitCode::from(2);
    }
    set_log_level(LogLevel::Error);
    let modes = if args.mode.is_empty() {
        vec![Mode::Event, Mode::Timer]
    } else {
        args.mode.clone()
    };
    let placements = if args.placement.is_empty() {
        vec![Placement::Same, Placement::Cross]
    } else {
        args.placement.clone()
    };
    println!(
        "{:<14} {:>28} {:>28} {:>28}",
        "case", "state_age p50/p99/p99.9", "sense_to_actuate p50/p99/p99.9", "ap wake_lateness p50/p99"
    );
    for &mode in &modes {
        for &placement in &placements {
            match run_case(&args, mode, placement) {
                Ok(line) => println!("{line}"),
                Err(e) => {
                    eprintln!("wake-bench: {mode:?}/{placement:?}: {e}");
                    return ExitCode::from(2);
                }
            }
        }
    }
    ExitCode::SUCCESS
}

type BoxError = Box<dyn std::error::Error + Send + Sync>;

fn name(mode: Mode, placement: Placement) -> String {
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

fn run_case(args: &Args, mode: Mode, placement: Placement) -> Result<String, BoxError> {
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
    let end_ns = start_ns + (args.duration * 1e9) as u64;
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

fn plant(prefix: &str, rec: &mut Recorder, start_ns: u64, end_ns: u64) -> Result<(), BoxError> {
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let state = node
        .service_builder(&format!("{prefix}/state").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .open()?;
    let cmd = node
        .service_builder(&format!("{prefix}/cmd").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .open()?;
    let state_ev = node
        .service_builder(&format!("{prefix}/state_ev").as_str().try_into()?)
        .event()
        .open()?;
    let cmd_ev = node
        .service_builder(&format!("{prefix}/cmd_ev").as_str().try_into()?)
        .event()
        .open()?;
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
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    let state = node
        .service_builder(&format!("{prefix}/state").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .open()?;
    let cmd = node
        .service_builder(&format!("{prefix}/cmd").as_str().try_into()?)
        .publish_subscribe::<Stamp>()
        .open()?;
    let state_ev = node
        .service_builder(&format!("{prefix}/state_ev").as_str().try_into()?)
        .event()
        .open()?;
    let cmd_ev = node
        .service_builder(&format!("{prefix}/cmd_ev").as_str().try_into()?)
        .event()
        .open()?;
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
