//! `baseline-udp`: the sense-to-actuate round trip over UDP on loopback, as a MAVLink SITL link
//! would carry it, measured on the stack's cores for comparison with the iceoryx2 path.
//!
//! A "plant" thread samples at 1 kHz on absolute deadlines and sends a state datagram stamped with
//! the sample time; an "autopilot" thread blocks on its socket, optionally computes for
//! `--compute-us` (to mirror an inner step), and answers with a command datagram echoing the
//! stamp. Both threads use the same RT settings. What "actuate" means is chosen with `--apply-at`,
//! so that the baseline measures what the stack's plant measures:
//!
//! * `receive` (default; what the real-time `plant` process does: it latches commands as they
//!   arrive, woken by `cmd_ready`, until shortly before its next deadline): the plant waits for the
//!   answer until 0.9 period after its deadline and records `command received − sample time`
//!   (answers arriving after that are recorded, late, at the next tick);
//! * `tick`: the plant takes the commands that arrived at its next tick only (a pure zero-order
//!   hold) and records `tick time − sample time`, about one period plus the tail of late commands.

use clap::{Parser, ValueEnum};
use ipc_types::clock::{monotonic_ns, wait_readable_until_ns, Periodic};
use ipc_types::latency::{LatencyLogger, LoggerConfig, MetricId, Recorder};
use ipc_types::rt;
use std::net::UdpSocket;
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tools::latency_report::rt_args::RtArgs;
use tools::latency_report::run_dir::BASELINE_UDP;
use tools::latency_report::udp::{self, Stamp, HEADER_LEN};

/// When the plant counts a command as applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ApplyAt {
    /// At the plant's next tick (pure zero-order hold).
    Tick,
    /// When the command datagram is received, as the real-time plant process latches commands.
    Receive,
}

#[derive(Parser, Debug)]
#[command(
    name = "baseline-udp",
    about = "Sense-to-actuate round trip over UDP loopback (baseline)"
)]
struct Args {
    /// Seconds to run.
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// Interval log to write.
    #[arg(long, default_value = BASELINE_UDP)]
    out: PathBuf,
    /// Core of the plant thread (the stack's plant core).
    #[arg(long)]
    plant_core: Option<usize>,
    /// Core of the autopilot thread (the stack's autopilot core). `--core N` sets both.
    #[arg(long)]
    autopilot_core: Option<usize>,
    /// Pin both threads to this core (same-core placement).
    #[arg(long)]
    core: Option<usize>,
    /// State datagram size (bytes, >= 16).
    #[arg(long, default_value_t = 64)]
    state_bytes: usize,
    /// Command datagram size (bytes, >= 16).
    #[arg(long, default_value_t = 32)]
    command_bytes: usize,
    /// Busy compute time of the autopilot per state (µs).
    #[arg(long, default_value_t = 0)]
    compute_us: u64,
    /// When a command counts as applied: `tick` (next plant tick) or `receive`.
    #[arg(long, value_enum, default_value = "receive")]
    apply_at: ApplyAt,
    /// Sample period (µs).
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    #[command(flatten)]
    rt: RtArgs,
}

fn main() -> ExitCode {
    let args = Args::parse();
    if !(args.duration > 0.0 && args.duration.is_finite()) || args.period_us == 0 {
        eprintln!("baseline-udp: --duration must be > 0 s and --period-us > 0");
        return ExitCode::from(2);
    }
    if args.state_bytes < HEADER_LEN || args.command_bytes < HEADER_LEN {
        eprintln!("baseline-udp: --state-bytes and --command-bytes must be >= {HEADER_LEN}");
        return ExitCode::from(2);
    }
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("baseline-udp: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &Args) -> Result<(), Box<dyn std::error::Error>> {
    let plant_sock = UdpSocket::bind("127.0.0.1:0")?;
    let ap_sock = UdpSocket::bind("127.0.0.1:0")?;
    plant_sock.connect(ap_sock.local_addr()?)?;
    ap_sock.connect(plant_sock.local_addr()?)?;
    // The autopilot must notice the end; a timeout bounds how long it can block.
    ap_sock.set_read_timeout(Some(Duration::from_millis(100)))?;

    let config = LoggerConfig {
        comment: "baseline-udp: sense-to-actuate over UDP loopback".into(),
        ..Default::default()
    };
    let (logger, mut recorder) = LatencyLogger::start(&args.out, config)?;
    let stop = Arc::new(AtomicBool::new(false));

    let ap_opts = args.rt.options(args.core.or(args.autopilot_core));
    let (ap_stop, compute_ns, command_bytes) = (stop.clone(), args.compute_us * 1000, args.command_bytes);
    let autopilot = std::thread::Builder::new()
        .name("udp-autopilot".into())
        .spawn(move || {
            let report = rt::apply(&ap_opts);
            eprintln!("baseline-udp autopilot: {report}");
            autopilot_loop(&ap_sock, &ap_stop, compute_ns, command_bytes)
        })?;

    let plant_opts = args.rt.options(args.core.or(args.plant_core));
    let (period_ns, duration_ns, state_bytes) = (args.period_us * 1000, (args.duration * 1e9) as u64, args.state_bytes);
    let apply_at = args.apply_at;
    let plant = std::thread::Builder::new().name("udp-plant".into()).spawn(move || {
        let report = rt::apply(&plant_opts);
        eprintln!("baseline-udp plant: {report}");
        plant_loop(
            &plant_sock,
            &mut recorder,
            apply_at,
            period_ns,
            duration_ns,
            state_bytes,
        )
    })?;

    let plant_result = plant.join().map_err(|_| "plant thread panicked")?;
    stop.store(true, Ordering::Release);
    let ap_result = autopilot.join().map_err(|_| "autopilot thread panicked")?;
    let (sent, received) = plant_result?;
    let answered = ap_result?;
    let summary = logger.stop()?;
    println!(
        "baseline-udp: {sent} states sent, {answered} answered, {received} commands received, {} records dropped -> {}",
        summary.dropped,
        summary.path.display()
    );
    Ok(())
}

/// Takes the commands due, samples, sends, and (`receive`) waits for the answer until shortly
/// before the next deadline. Returns (sent, received).
fn plant_loop(
    sock: &UdpSocket,
    recorder: &mut Recorder,
    apply_at: ApplyAt,
    period_ns: u64,
    duration_ns: u64,
    state_bytes: usize,
) -> std::io::Result<(u64, u64)> {
    let mut state = vec![0u8; state_bytes];
    let mut reply = vec![0u8; 2048];
    let start = monotonic_ns() + period_ns;
    let end = start + duration_ns;
    let mut timer = Periodic::new(period_ns, start).expect("period > 0");
    let (mut sent, mut received) = (0u64, 0u64);
    // The plant never blocks on its socket: it waits with ppoll, then drains.
    sock.set_nonblocking(true)?;
    loop {
        let tick = timer.wait();
        if tick.deadline_ns >= end {
            break;
        }
        recorder.record(MetricId::PlantWakeLateness, tick.lateness_ns);
        // Commands that arrived since the last tick are applied now (in `receive` mode these are
        // only the late ones).
        loop {
            match sock.recv(&mut reply) {
                Ok(n) => {
                    if let Ok(stamp) = udp::decode(&reply[..n]) {
                        recorder.record(MetricId::SenseToActuate, tick.woke_ns.saturating_sub(stamp.sample_ns));
                        received += 1;
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                Err(e) => return Err(e),
            }
        }
        let sample_ns = monotonic_ns();
        udp::encode(
            Stamp {
                seq: tick.index,
                sample_ns,
            },
            &mut state,
        );
        sock.send(&state)?;
        sent += 1;
        if apply_at == ApplyAt::Tick {
            continue;
        }
        // Wait for the command until shortly before the next deadline (ppoll: a socket read
        // timeout would be rounded up to a scheduler tick).
        'wait: while wait_readable_until_ns(sock.as_raw_fd(), tick.deadline_ns + period_ns * 9 / 10)? {
            loop {
                match sock.recv(&mut reply) {
                    Ok(n) => {
                        let got_ns = monotonic_ns();
                        if let Ok(stamp) = udp::decode(&reply[..n]) {
                            recorder.record(MetricId::SenseToActuate, got_ns.saturating_sub(stamp.sample_ns));
                            received += 1;
                            if stamp.seq == tick.index {
                                break 'wait;
                            }
                        }
                    }
                    Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => break,
                    Err(e) => return Err(e),
                }
            }
        }
    }
    Ok((sent, received))
}

/// Answers every state with a command that echoes its stamp. Returns the number answered.
fn autopilot_loop(sock: &UdpSocket, stop: &AtomicBool, compute_ns: u64, command_bytes: usize) -> std::io::Result<u64> {
    let mut buf = vec![0u8; 2048];
    let mut command = vec![0u8; command_bytes];
    let mut answered = 0;
    while !stop.load(Ordering::Acquire) {
        match sock.recv(&mut buf) {
            Ok(n) => {
                let Ok(stamp) = udp::decode(&buf[..n]) else { continue };
                if compute_ns > 0 {
                    let until = monotonic_ns() + compute_ns;
                    while monotonic_ns() < until {
                        std::hint::spin_loop();
                    }
                }
                udp::encode(stamp, &mut command);
                sock.send(&command)?;
                answered += 1;
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            // The plant's socket may be gone at the very end.
            Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => {}
            Err(e) => return Err(e),
        }
    }
    Ok(answered)
}
