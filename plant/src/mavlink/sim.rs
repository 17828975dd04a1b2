//! The emulator's MAVLink mode: the simulator side of PX4's simulator interface for N airframes.
//!
//! Airframe `i` is served on TCP `bind:base_port + i` (loopback by default); one flight controller
//! (the bridge's link `i`, PX4, or any FC that speaks the interface) connects to each. Every physics
//! step the simulator sends to each connected FC, in one burst and in this order:
//!
//! 1. HIL_GPS every `rate / gps_rate_hz` steps (10 Hz by default);
//! 2. HIL_STATE_QUATERNION, every step by default or at the interval the FC asks with
//!    MAV_CMD_SET_MESSAGE_INTERVAL (answered with COMMAND_ACK);
//! 3. ODOMETRY (`MAV_FRAME_LOCAL_NED`, float precision) every step when enabled, or at the interval asked;
//! 4. HIL_SENSOR with `id` 0 and `time_usec` the simulation time: the step marker, last so that a
//!    step's state precedes it.
//!
//! and HEARTBEAT at 1 Hz of wall-clock time. It applies HIL_ACTUATOR_CONTROLS through
//! [`super::actuators::from_controls`] (de-normalised, clamped, saturated by the plant's limits) under
//! the plant's hold policy (`ipc_types::supervision`: a command older than 5 ms is held, older than
//! 100 ms replaced by trim; in lock-step the clock of that policy is simulation time).
//!
//! **Lock-step** ([`SimConfig::lockstep`]): step k is taken once every connected FC answered step k's
//! HIL_SENSOR with HIL_ACTUATOR_CONTROLS whose `time_usec` echoes it (all airframes step together, as
//! [`Fleet`] does). An answer with another time is counted (`stale_answers`) and not applied. An FC
//! gets [`SimConfig::startup_timeout`] (30 s) for its first answer and [`SimConfig::lockstep_timeout`]
//! (1 s, Gazebo classic's) for each later one; one that misses it is stepped on its held command
//! (counted `lockstep_timeouts`) and not waited for again until it answers a step in time, so a hung FC
//! cannot slow the others to one step per timeout. A disconnected FC is not waited for; its airframe
//! flies on the held-then-trim command and a reconnecting FC gets the current step.
//!
//! **Real time** (`lockstep = false`): the caller steps on its own clock; the newest command of each FC
//! is applied (zero-order hold) whatever its `time_usec`. With a latency recorder
//! ([`MavlinkSim::set_latency`]) the first command of an FC whose `time_usec` is that of one of the
//! last [`SENT_RING`] steps records `sense_to_actuate`: the wall time from sending that step to
//! receiving the answer, so the whole loop behind the link (the bridge, the autopilot) is measured
//! where the airframe is.
//!
//! Simulation time on the wire is `time_usec = time_base_us + k · dt_us` (the base keeps it nonzero:
//! PX4 reads a zero timestamp as "never").

use super::actuators::{self, FLAG_LOCKSTEP};
use super::codec::{self, Inbound, ID_HIL_STATE_QUATERNION, ID_ODOMETRY};
use super::counters::LinkCounters;
use super::geo::{Home, HomeError, LocalProjection};
use super::quantise::{encode_hsq, encode_odometry};
use super::sensors::SensorModel;
use super::signing::SigningKey;
use super::stream::{wait_any, MavStream, StreamConfig};
use crate::{Command, Fleet};
use ipc_types::latency::{MetricId, Recorder};
use ipc_types::supervision::{Applied, CommandHold, HoldPolicy};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpListener};
use std::time::{Duration, Instant};

/// PX4's simulator port of instance 0.
pub const DEFAULT_BASE_PORT: u16 = 4560;
/// The simulator's own system id (a flight controller of airframe i is typically 1 + i).
pub const DEFAULT_SIM_SYSTEM_ID: u8 = 200;
/// Real time: the steps whose send times are kept to time the answers (64 ms at 1 kHz).
pub const SENT_RING: usize = 64;
/// A flight controller replacing a live connection (it restarted) is accepted within this. A link
/// without a connection asks its listener on every round; a connected one only this often, because
/// accept(2) allocates a socket, file and dentry even when no connection is pending.
pub const ACCEPT_EVERY: Duration = Duration::from_millis(20);

/// How the simulator serves its flight controllers.
#[derive(Debug, Clone)]
pub struct SimConfig {
    /// Address to listen on (loopback unless told otherwise).
    pub bind: IpAddr,
    /// Airframe i listens on `base_port + i`; 0: each on a port the system picks ([`MavlinkSim::port`]).
    pub base_port: u16,
    /// Wait for each step's answers (see the module doc).
    pub lockstep: bool,
    /// Lock-step: longest wait for an FC's answer once it answered before.
    pub lockstep_timeout: Duration,
    /// Lock-step: longest wait for an FC's first answer.
    pub startup_timeout: Duration,
    /// HIL_GPS rate (Hz).
    pub gps_rate_hz: f64,
    /// Send ODOMETRY every step (until an FC asks otherwise).
    pub odometry: bool,
    /// Origin of the local NED frame on the globe.
    pub home: Home,
    /// Own system id.
    pub system_id: u8,
    /// The FCs' system ids (`None`: the first each connection hears from).
    pub fc_system: Option<u8>,
    /// MAVLink 2 signing.
    pub signing: Option<SigningKey>,
    pub sensors: SensorModel,
    pub hold: HoldPolicy,
    /// Added to every `time_usec` (µs).
    pub time_base_us: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            bind: IpAddr::V4(Ipv4Addr::LOCALHOST),
            base_port: DEFAULT_BASE_PORT,
            lockstep: true,
            lockstep_timeout: Duration::from_secs(1),
            startup_timeout: Duration::from_secs(30),
            gps_rate_hz: 10.0,
            odometry: false,
            home: Home::default(),
            system_id: DEFAULT_SIM_SYSTEM_ID,
            fc_system: None,
            signing: None,
            sensors: SensorModel::default(),
            hold: HoldPolicy::default(),
            time_base_us: 1_000_000,
        }
    }
}

/// Why the simulator could not start.
#[derive(Debug)]
pub enum SimError {
    Home(HomeError),
    /// The step is not a whole number of microseconds.
    Step {
        dt_s: f64,
    },
    /// `gps_rate_hz` not finite and positive.
    GpsRate(f64),
    /// The port range runs past 65535.
    Ports {
        base: u16,
        airframes: usize,
    },
    Bind {
        addr: SocketAddr,
        source: std::io::Error,
    },
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Home(e) => write!(f, "{e}"),
            Self::Step { dt_s } => write!(f, "step {dt_s} s: must be a whole number of microseconds"),
            Self::GpsRate(r) => write!(f, "GPS rate {r} Hz: must be finite and > 0"),
            Self::Ports { base, airframes } => {
                write!(f, "base port {base} + {airframes} airframes runs past 65535")
            }
            Self::Bind { addr, source } => write!(f, "listen on {addr}: {source}"),
        }
    }
}

impl std::error::Error for SimError {}

/// One airframe's flight-controller connection.
struct SimLink {
    listener: TcpListener,
    stream: MavStream,
    /// Steps between HIL_STATE_QUATERNION / ODOMETRY (0: off).
    hsq_every: u64,
    odometry_every: u64,
    hold: CommandHold,
    /// Lock-step: answered the current step.
    answered: bool,
    /// Lock-step: missed a step's deadline and not answered in time since.
    lagging: bool,
    applied: Applied,
    /// Real time: the newest step time an answer was timed for.
    timed_us: u64,
    /// A fault: nothing is sent on this link (and, in lock-step, it is not waited for).
    silent: bool,
    /// A fault: a flight controller connecting is not accepted (it waits in the listen backlog).
    refusing: bool,
}

/// How a lock-step wait ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WaitOutcome {
    /// Every connected, non-lagging FC answered.
    Answered,
    /// Some FCs did not answer within their time (they are stepped on held commands).
    TimedOut,
}

/// The simulator (see the module doc).
pub struct MavlinkSim {
    fleet: Fleet,
    cfg: SimConfig,
    proj: LocalProjection,
    links: Vec<SimLink>,
    commands: Vec<Command>,
    dt_us: u64,
    gps_every: u64,
    next_heartbeat: Instant,
    /// When a connected link's listener is next asked for a new connection ([`ACCEPT_EVERY`]).
    next_accept: Instant,
    pollfds: Vec<libc::pollfd>,
    step_sent_at: Instant,
    /// A step was sent and not yet taken.
    step_in_flight: bool,
    /// Real time: `(time_usec, CLOCK_MONOTONIC ns)` of the last steps sent, by step index modulo the size.
    sent: [(u64, u64); SENT_RING],
    latency: Option<Recorder>,
}

impl MavlinkSim {
    /// Listens for the fleet's flight controllers (non-blocking listeners on `base_port + i`).
    pub fn bind(fleet: Fleet, cfg: SimConfig) -> Result<Self, SimError> {
        let proj = LocalProjection::new(cfg.home).map_err(SimError::Home)?;
        let dt_us_f = fleet.dt_s * 1e6;
        if !(dt_us_f.is_finite() && dt_us_f >= 1.0 && (dt_us_f - dt_us_f.round()).abs() < 1e-6) {
            return Err(SimError::Step { dt_s: fleet.dt_s });
        }
        let dt_us = dt_us_f.round() as u64;
        if !(cfg.gps_rate_hz.is_finite() && cfg.gps_rate_hz > 0.0) {
            return Err(SimError::GpsRate(cfg.gps_rate_hz));
        }
        let n = fleet.airframes.len();
        if usize::from(cfg.base_port) + n > 65_536 {
            return Err(SimError::Ports {
                base: cfg.base_port,
                airframes: n,
            });
        }
        let stream_cfg = StreamConfig {
            system_id: cfg.system_id,
            component_id: 1,
            peer_system: cfg.fc_system,
            signing: cfg.signing.clone(),
            link_id: 0,
        };
        let mut links = Vec::with_capacity(n);
        for i in 0..n {
            let port = if cfg.base_port == 0 {
                0
            } else {
                cfg.base_port + i as u16
            };
            let addr = SocketAddr::new(cfg.bind, port);
            let bind_err = |source| SimError::Bind { addr, source };
            let listener = TcpListener::bind(addr).map_err(bind_err)?;
            listener.set_nonblocking(true).map_err(bind_err)?;
            links.push(SimLink {
                listener,
                stream: MavStream::new(&stream_cfg),
                hsq_every: 1,
                odometry_every: u64::from(cfg.odometry),
                hold: CommandHold::default(),
                answered: false,
                lagging: false,
                applied: Applied::None,
                timed_us: 0,
                silent: false,
                refusing: false,
            });
        }
        let gps_every = ((1.0 / fleet.dt_s) / cfg.gps_rate_hz).round().max(1.0) as u64;
        Ok(Self {
            commands: vec![Command::default(); n],
            pollfds: Vec::with_capacity(2 * n),
            fleet,
            cfg,
            proj,
            links,
            dt_us,
            gps_every,
            next_heartbeat: Instant::now(),
            next_accept: Instant::now(),
            step_sent_at: Instant::now(),
            step_in_flight: false,
            sent: [(u64::MAX, 0); SENT_RING],
            latency: None,
        })
    }

    /// The port airframe `i` listens on.
    pub fn port(&self, i: usize) -> u16 {
        self.links[i].listener.local_addr().map(|a| a.port()).unwrap_or(0)
    }

    /// The fleet being simulated.
    pub fn fleet(&self) -> &Fleet {
        &self.fleet
    }

    /// The projection of the local frame.
    pub fn projection(&self) -> &LocalProjection {
        &self.proj
    }

    /// Airframe `i`'s connection counters.
    pub fn counters(&self, i: usize) -> LinkCounters {
        self.links[i].stream.counters
    }

    /// Connected flight controllers.
    pub fn connected(&self) -> usize {
        self.links.iter().filter(|l| l.stream.is_connected()).count()
    }

    /// How airframe `i`'s last step command was chosen.
    pub fn applied(&self, i: usize) -> Applied {
        self.links[i].applied
    }

    /// Real time: records `sense_to_actuate` (see the module doc) and the loop's wake-up lateness
    /// ([`Self::record_wake`]) into `rec`.
    pub fn set_latency(&mut self, rec: Recorder) {
        self.latency = Some(rec);
    }

    /// Gives the latency recorder back (to close its log).
    pub fn take_latency(&mut self) -> Option<Recorder> {
        self.latency.take()
    }

    /// Real time: the caller's loop woke `lateness_ns` after its deadline, having missed `missed`.
    pub fn record_wake(&mut self, lateness_ns: u64, missed: u64) {
        if let Some(r) = &mut self.latency {
            r.record(MetricId::PlantWakeLateness, lateness_ns);
            if missed > 0 {
                r.record_n(
                    MetricId::DeadlineMiss,
                    lateness_ns,
                    missed.min(u64::from(u32::MAX)) as u32,
                );
            }
        }
    }

    /// A fault for the robustness tests: while `silent`, airframe `i`'s link gets nothing (no state,
    /// no step marker, no heartbeat) and is not waited for; its airframe flies on the hold policy.
    pub fn set_silent(&mut self, i: usize, silent: bool) {
        self.links[i].silent = silent;
    }

    /// A fault for the robustness tests: closes airframe `i`'s connection and, while `refusing`, does
    /// not accept a new one (the flight controller's connect waits in the listen backlog).
    pub fn disconnect(&mut self, i: usize, refusing: bool) {
        let l = &mut self.links[i];
        if refusing && l.stream.is_connected() {
            l.stream.detach();
        }
        l.refusing = refusing;
    }

    /// `time_usec` of the current step.
    pub fn time_usec(&self) -> u64 {
        self.cfg.time_base_us + self.fleet.step_index * self.dt_us
    }

    /// Accepts connections, reads what arrived (commands, interval requests), sends heartbeats and
    /// pending bytes. Does not wait.
    pub fn service(&mut self) {
        let now = Instant::now();
        let beat = now >= self.next_heartbeat;
        if beat {
            self.next_heartbeat = now + Duration::from_secs(1);
        }
        let accept_live = now >= self.next_accept;
        if accept_live {
            self.next_accept = now + ACCEPT_EVERY;
        }
        let t_us = self.time_usec();
        let sim_ns = self.fleet.step_index * self.dt_us * 1000;
        let lockstep = self.cfg.lockstep;
        let dt_us = self.dt_us;
        let in_flight = self.step_in_flight;
        let base_us = self.cfg.time_base_us;
        let sent = &self.sent;
        let mut latency = self.latency.as_mut();
        for (i, link) in self.links.iter_mut().enumerate() {
            let limits = self.fleet.airframes[i].limits;
            if link.refusing {
                continue;
            }
            let accepted = if link.stream.is_connected() && !accept_live {
                None
            } else {
                link.listener.accept().ok()
            };
            if let Some((s, _)) = accepted {
                // A new FC on this port replaces the old connection (the FC restarted).
                if link.stream.attach(s).is_ok() {
                    // Mid-step it did not get this step's messages: not waited for until the next.
                    link.answered = false;
                    link.lagging = in_flight;
                    link.stream.send(&codec::heartbeat(false));
                }
            }
            if !link.stream.is_connected() {
                continue;
            }
            let mut ack: Option<(bool, u8)> = None;
            let link_silent = link.silent;
            let SimLink {
                stream,
                hold,
                answered,
                lagging,
                hsq_every,
                odometry_every,
                timed_us,
                ..
            } = link;
            let mut stale = 0u64;
            let mut untagged = 0u64;
            stream.receive(|m, comp| match m {
                Inbound::HilActuatorControls {
                    time_usec,
                    controls,
                    flags,
                    ..
                } => {
                    if flags & FLAG_LOCKSTEP == 0 {
                        untagged += 1;
                    }
                    if lockstep && time_usec != t_us {
                        stale += 1;
                        return;
                    }
                    if let Some(r) = latency.as_mut() {
                        let k = time_usec.wrapping_sub(base_us) / dt_us;
                        let (t, at_ns) = sent[(k % SENT_RING as u64) as usize];
                        if t == time_usec && time_usec > *timed_us {
                            *timed_us = time_usec;
                            r.record(MetricId::SenseToActuate, mono_ns().saturating_sub(at_ns));
                        }
                    }
                    let u = actuators::from_controls(&controls, &limits);
                    hold.latch(
                        u.as_array(),
                        time_usec,
                        time_usec,
                        if lockstep { sim_ns } else { mono_ns() },
                    );
                    *answered = true;
                    *lagging = false;
                }
                Inbound::SetMessageInterval {
                    message_id,
                    interval_us,
                } => {
                    let every = if interval_us < 0.0 {
                        0
                    } else if interval_us == 0.0 {
                        1
                    } else {
                        ((f64::from(interval_us) / dt_us as f64).round() as u64).max(1)
                    };
                    match message_id {
                        ID_HIL_STATE_QUATERNION => {
                            *hsq_every = every;
                            ack = Some((true, comp));
                        }
                        ID_ODOMETRY => {
                            *odometry_every = every;
                            ack = Some((true, comp));
                        }
                        _ => ack = Some((false, comp)),
                    }
                }
                _ => {}
            });
            stream.counters.stale_answers += stale;
            stream.counters.answers_without_lockstep_flag += untagged;
            if let Some((ok, comp)) = ack.filter(|_| !link_silent) {
                let peer = stream.peer_system().unwrap_or(0);
                stream.send(&codec::ack_message_interval(ok, peer, comp));
            }
            if beat && !link_silent {
                stream.send(&codec::heartbeat(false));
            }
            stream.flush();
        }
    }

    /// Sends the current step's messages to every connected FC and starts its answer wait.
    pub fn send_step(&mut self) {
        let t_us = self.time_usec();
        let k = self.fleet.step_index;
        let gps_due = k.is_multiple_of(self.gps_every);
        if self.latency.is_some() {
            self.sent[(k % SENT_RING as u64) as usize] = (t_us, mono_ns());
        }
        for (i, link) in self.links.iter_mut().enumerate() {
            link.answered = false;
            if !link.stream.is_connected() || link.silent {
                continue;
            }
            let a = &self.fleet.airframes[i];
            let hsq = encode_hsq(&a.state, &self.proj);
            if gps_due {
                link.stream.send(&codec::hil_gps(t_us, &hsq));
            }
            if link.hsq_every > 0 && k.is_multiple_of(link.hsq_every) {
                link.stream.send(&codec::hil_state_quaternion(t_us, &hsq));
            }
            if link.odometry_every > 0 && k.is_multiple_of(link.odometry_every) {
                link.stream.send(&codec::odometry(t_us, &encode_odometry(&a.state)));
            }
            let alt_m = self.proj.home().alt_m - a.state.p_ned.z;
            let r = self.cfg.sensors.read(a, &self.fleet.disturbance, self.fleet.t_s, alt_m);
            link.stream.send(&codec::hil_sensor(t_us, &r));
        }
        self.step_sent_at = Instant::now();
        self.step_in_flight = true;
    }

    /// Lock-step: true once every connected FC that is not lagging answered the current step.
    pub fn answered_all(&self) -> bool {
        self.links
            .iter()
            .all(|l| !l.stream.is_connected() || l.silent || l.lagging || l.answered)
    }

    /// Lock-step: services the connections until every FC answered the current step, an FC ran out of
    /// its time, or `until` passed (then `None`, to let the caller check for termination and call again).
    pub fn wait_answers(&mut self, until: Instant) -> Option<WaitOutcome> {
        loop {
            self.service();
            if self.answered_all() {
                return Some(WaitOutcome::Answered);
            }
            let waited = self.step_sent_at.elapsed();
            let mut timed_out = false;
            for link in &mut self.links {
                if !link.stream.is_connected() || link.silent || link.lagging || link.answered {
                    continue;
                }
                let limit = if link.hold.rx_ns().is_some() {
                    self.cfg.lockstep_timeout
                } else {
                    self.cfg.startup_timeout
                };
                if waited >= limit {
                    link.lagging = true;
                    link.stream.counters.lockstep_timeouts += 1;
                    timed_out = true;
                }
            }
            if timed_out && self.answered_all() {
                return Some(WaitOutcome::TimedOut);
            }
            let now = Instant::now();
            if now >= until {
                return None;
            }
            self.fill_pollfds();
            let left = (until - now).min(Duration::from_millis(2));
            wait_any(&mut self.pollfds, left.as_nanos() as u64);
        }
    }

    /// Services the connections until CLOCK_MONOTONIC reaches `deadline_ns` (real time: between steps,
    /// so commands are latched as they arrive).
    pub fn idle_until_ns(&mut self, deadline_ns: u64) {
        loop {
            self.service();
            let now = mono_ns();
            if now >= deadline_ns {
                return;
            }
            self.fill_pollfds();
            wait_any(&mut self.pollfds, (deadline_ns - now).min(2_000_000));
        }
    }

    /// True once every connected FC has answered at least once.
    pub fn all_answered_once(&self) -> bool {
        self.links.iter().all(|l| l.hold.rx_ns().is_some())
    }

    fn fill_pollfds(&mut self) {
        self.pollfds.clear();
        for l in &self.links {
            let fd = l.stream.fd().unwrap_or_else(|| l.listener_fd());
            let events = if l.stream.wants_write() {
                libc::POLLIN | libc::POLLOUT
            } else {
                libc::POLLIN
            };
            self.pollfds.push(libc::pollfd { fd, events, revents: 0 });
        }
    }

    /// Takes one step with each airframe's command under the hold policy (clock: simulation time in
    /// lock-step, CLOCK_MONOTONIC in real time).
    pub fn step(&mut self) {
        let now_ns = if self.cfg.lockstep {
            self.fleet.step_index * self.dt_us * 1000
        } else {
            mono_ns()
        };
        for (i, link) in self.links.iter_mut().enumerate() {
            let (u, how, _) = link.hold.select(now_ns, &self.cfg.hold);
            link.applied = how;
            self.commands[i] = Command::from_array(u);
            if how == Applied::Fresh && link.answered {
                link.stream.counters.steps_answered += 1;
            }
        }
        self.fleet.step(&self.commands);
        self.step_in_flight = false;
    }
}

impl SimLink {
    fn listener_fd(&self) -> std::os::fd::RawFd {
        use std::os::fd::AsRawFd;
        self.listener.as_raw_fd()
    }
}

fn mono_ns() -> u64 {
    ipc_types::clock::monotonic_ns()
}
