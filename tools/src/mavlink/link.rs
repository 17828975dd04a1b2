//! The flight-controller end of one link of PX4's simulator interface, as the bridge needs it (the role
//! of PX4's `simulator_mavlink`, made robust where PX4 is not).
//!
//! * **Connection.** TCP to `host:port` (loopback by default) with TCP_NODELAY, connected without
//!   blocking (a non-blocking `connect` checked on later calls) and retried every
//!   [`LinkConfig::retry_every`] (100 ms) until the simulator accepts, also after a disconnect (PX4
//!   must be restarted instead). On each connection: HEARTBEAT, then MAV_CMD_SET_MESSAGE_INTERVAL for
//!   HIL_STATE_QUATERNION at the loop period (and, with [`LinkConfig::ask_odometry`], for ODOMETRY).
//! * **Heartbeat** at 1 Hz (`MAV_TYPE_HELICOPTER`, armed, own system id).
//! * **State** from HIL_STATE_QUATERNION (quaternion, body rates, lat/lon/alt through
//!   [`plant::mavlink::geo`] around the home, velocity) or, once the simulator sent an ODOMETRY on this
//!   connection, from ODOMETRY only (float precision, `MAV_FRAME_LOCAL_NED`: its local frame is taken as the
//!   scenario's). A state message older than the newest is ignored.
//! * **Time** from HIL_SENSOR with `id` 0 (the step marker); a marker not newer than the last is counted
//!   (`time_not_increasing`) and ignored. The link's epoch is its first marker; a state's time is
//!   measured from it. After a reconnect the old marker and state are dropped; if the simulator's
//!   clock started again (its first marker is not newer than the last before), the epoch moves so the
//!   step count continues where it was (counted `clock_rebases`).
//! * **Rate**: the simulator's step must be the loop period: consecutive markers more than one period
//!   apart are counted (`marker_gaps`: steps the simulator skipped) and the smallest interval of the
//!   connection is kept ([`FcLink::marker_interval_us`]); one that is not the period means the
//!   simulator runs at another rate than the bridge (and its autopilots) were told.
//! * **Step delivered**: the newest marker, with a state of the same time, or with the newest state once
//!   [`STATE_GRACE`] passed without one (counted `steps_with_old_state`).
//! * **Answer**: [`FcLink::answer`] sends HIL_ACTUATOR_CONTROLS (the command normalised by
//!   [`plant::mavlink::actuators`], mode armed); in lock-step it answers each marker exactly once,
//!   `time_usec` echoed and `flags` bit 0 set; in real time it sends with the newest marker's time and
//!   `flags` 0. [`FcLink::forward`] (real time) sends a command as it arrives, with the simulator time
//!   of the step it was computed from.
//! * **Freshness**: a link without a state for longer than [`LinkConfig::state_timeout`] (default
//!   [`DEFAULT_STATE_TIMEOUT`], 300 ms), or not connected, is stale (counted once per episode). In
//!   lock-step the silence is counted from the later of the newest state and the last answer, since
//!   the simulator sends nothing before it is answered.
//!
//! After [`FcLink::new`], nothing allocates, locks or blocks: sockets are non-blocking and the
//! buffers fixed ([`plant::mavlink::stream`]).

use plant::mavlink::actuators::{to_controls, FLAG_LOCKSTEP, MODE_ARMED};
use plant::mavlink::codec::{self, Inbound, ID_HIL_STATE_QUATERNION, ID_ODOMETRY};
use plant::mavlink::counters::LinkCounters;
use plant::mavlink::geo::{Home, HomeError, LocalProjection};
use plant::mavlink::quantise::{decode_hsq, decode_odometry};
use plant::mavlink::signing::SigningKey;
use plant::mavlink::stream::{MavStream, StreamConfig};
use plant::{ActuatorLimits, Command, State};
use socket2::{Domain, Socket, Type};
use std::net::{IpAddr, Ipv4Addr, SocketAddr, TcpStream};
use std::os::fd::{AsRawFd, RawFd};
use std::time::{Duration, Instant};

/// Default silence after which a link is stale (s): 300 loop periods at 1 kHz, beyond any host stall
/// seen on the shared VM (tens of ms) and well inside the autopilot's own hold.
pub const DEFAULT_STATE_TIMEOUT: Duration = Duration::from_millis(300);
/// How long a step marker waits for its state message before the step completes with an older state.
pub const STATE_GRACE: Duration = Duration::from_millis(2);

/// How one link connects and what it expects.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// Simulator host (loopback unless told otherwise).
    pub host: IpAddr,
    /// Simulator port (4560 + airframe index for PX4's convention).
    pub port: u16,
    /// Own system id (PX4's instance i uses 1 + i).
    pub system_id: u8,
    /// The simulator's system id (`None`: the first one heard, kept from then on).
    pub sim_system: Option<u8>,
    pub signing: Option<SigningKey>,
    /// Origin of the local NED frame.
    pub home: Home,
    /// Limits the controls are normalised by (the plant's).
    pub limits: ActuatorLimits,
    /// Loop period (µs): HIL_STATE_QUATERNION is asked at this interval and step times are counted in it.
    pub period_us: u64,
    pub state_timeout: Duration,
    pub retry_every: Duration,
    /// Also ask for ODOMETRY at the loop period (it is taken in place of HIL_STATE_QUATERNION once it
    /// comes, asked or not).
    pub ask_odometry: bool,
}

impl LinkConfig {
    /// Airframe `i`'s link to a simulator on loopback at `base_port + i`, period `period_us`.
    pub fn loopback(i: usize, base_port: u16, period_us: u64) -> Self {
        Self {
            host: IpAddr::V4(Ipv4Addr::LOCALHOST),
            port: base_port + i as u16,
            system_id: (1 + i).min(255) as u8,
            sim_system: None,
            signing: None,
            home: Home::default(),
            limits: ActuatorLimits::default(),
            period_us,
            state_timeout: DEFAULT_STATE_TIMEOUT,
            retry_every: Duration::from_millis(100),
            ask_odometry: false,
        }
    }
}

/// Why a link could not be made.
#[derive(Debug)]
pub enum LinkError {
    Home(HomeError),
    /// The loop period is zero.
    Period,
}

impl std::fmt::Display for LinkError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Home(e) => write!(f, "{e}"),
            Self::Period => write!(f, "link period: must be > 0 µs"),
        }
    }
}

impl std::error::Error for LinkError {}

/// Where the newest state came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateMsg {
    HilStateQuaternion,
    Odometry,
}

/// The newest state of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkState {
    pub state: State,
    /// Simulator time of the state (µs, on the simulator's clock).
    pub time_usec: u64,
    pub from: StateMsg,
}

enum Conn {
    Idle { next_try: Instant },
    Connecting { sock: Socket, since: Instant },
    Up,
}

/// One flight-controller link (see the module doc).
pub struct FcLink {
    cfg: LinkConfig,
    addr: SocketAddr,
    proj: LocalProjection,
    stream: MavStream,
    conn: Conn,
    /// Simulator time of this link's step 0 (µs; signed, as a rebase can put it before 0).
    epoch_us: Option<i64>,
    marker_us: Option<u64>,
    /// Step index of the newest marker.
    marker_step: u64,
    /// After a reconnect: the last marker and its step, to continue the count if the clock restarted.
    rebase_from: Option<(u64, u64)>,
    marker_rx: Option<Instant>,
    answered_us: Option<u64>,
    state: Option<LinkState>,
    state_rx: Option<Instant>,
    /// Lock-step: when the last answer went out (the simulator owes a state only from then on).
    answered_at: Option<Instant>,
    odometry_seen: bool,
    stale: bool,
    next_heartbeat: Instant,
    applied: Command,
    /// The command last sent.
    sent: Option<Command>,
    /// Real time: a command went out since the last tick (forwarded as it arrived).
    sent_since_tick: bool,
    old_state_counted_for: Option<u64>,
    /// Smallest interval between consecutive markers on this connection (µs).
    marker_interval_us: Option<u64>,
    /// Markers whose interval from the previous one was measured on this connection.
    intervals_seen: u64,
}

impl FcLink {
    /// A link, not yet connected (the first [`Self::service`] starts connecting).
    pub fn new(cfg: LinkConfig) -> Result<Self, LinkError> {
        if cfg.period_us == 0 {
            return Err(LinkError::Period);
        }
        let proj = LocalProjection::new(cfg.home).map_err(LinkError::Home)?;
        let stream = MavStream::new(&StreamConfig {
            system_id: cfg.system_id,
            component_id: 1,
            peer_system: cfg.sim_system,
            signing: cfg.signing.clone(),
            link_id: cfg.system_id,
        });
        let now = Instant::now();
        Ok(Self {
            addr: SocketAddr::new(cfg.host, cfg.port),
            cfg,
            proj,
            stream,
            conn: Conn::Idle { next_try: now },
            epoch_us: None,
            marker_us: None,
            marker_step: 0,
            rebase_from: None,
            marker_rx: None,
            answered_us: None,
            state: None,
            state_rx: None,
            answered_at: None,
            odometry_seen: false,
            stale: true,
            next_heartbeat: now,
            applied: Command::default(),
            sent: None,
            sent_since_tick: false,
            old_state_counted_for: None,
            marker_interval_us: None,
            intervals_seen: 0,
        })
    }

    /// What this link counted.
    pub fn counters(&self) -> LinkCounters {
        self.stream.counters
    }

    /// True while connected to the simulator.
    pub fn is_connected(&self) -> bool {
        matches!(self.conn, Conn::Up) && self.stream.is_connected()
    }

    /// True while the link has a state newer than the timeout.
    pub fn is_fresh(&self) -> bool {
        !self.stale
    }

    /// The newest state, if any came.
    pub fn state(&self) -> Option<LinkState> {
        self.state
    }

    /// Time of the newest step marker (µs, simulator clock).
    pub fn marker_us(&self) -> Option<u64> {
        self.marker_us
    }

    /// The link's epoch: the simulator time of its step 0 (µs): its first step marker, moved when a
    /// reconnected simulator's clock started again (see [`Self::service`]).
    pub fn epoch_us(&self) -> Option<i64> {
        self.epoch_us
    }

    /// The command last sent (within the limits).
    pub fn applied(&self) -> Command {
        self.applied
    }

    /// The loop period (µs).
    pub fn period_us(&self) -> u64 {
        self.cfg.period_us
    }

    /// The link's host and port.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The smallest interval between two consecutive step markers of this connection (µs), once at
    /// least `min_seen` were measured.
    pub fn marker_interval_us(&self, min_seen: u64) -> Option<u64> {
        self.marker_interval_us.filter(|_| self.intervals_seen >= min_seen)
    }

    /// Index (in loop periods from the epoch) of the step this link delivered: its newest marker once
    /// that step's state is there (or the grace passed).
    pub fn delivered_step(&mut self, now: Instant) -> Option<u64> {
        let m = self.marker_us?;
        let st = self.state?;
        if st.time_usec < m {
            let waited = self
                .marker_rx
                .map(|t| now.saturating_duration_since(t))
                .unwrap_or_default();
            if waited < STATE_GRACE {
                return None;
            }
            if self.old_state_counted_for != Some(m) {
                self.old_state_counted_for = Some(m);
                self.stream.counters.steps_with_old_state += 1;
            }
        }
        Some(self.marker_step)
    }

    /// The descriptor to wait on and its events, if any.
    pub fn pollfd(&self) -> Option<libc::pollfd> {
        let (fd, events): (RawFd, i16) = match &self.conn {
            Conn::Connecting { sock, .. } => (sock.as_raw_fd(), libc::POLLOUT),
            Conn::Up => {
                let fd = self.stream.fd()?;
                let ev = if self.stream.wants_write() {
                    libc::POLLIN | libc::POLLOUT
                } else {
                    libc::POLLIN
                };
                (fd, ev)
            }
            Conn::Idle { .. } => return None,
        };
        Some(libc::pollfd { fd, events, revents: 0 })
    }

    /// Connects or retries, reads what arrived, sends the heartbeat and pending bytes, updates
    /// freshness. Does not wait.
    pub fn service(&mut self, now: Instant) {
        self.connect_step(now);
        if self.is_connected() {
            self.receive(now);
            if !self.stream.is_connected() {
                self.conn = Conn::Idle {
                    next_try: now + self.cfg.retry_every,
                };
            }
        } else if matches!(self.conn, Conn::Up) {
            self.conn = Conn::Idle {
                next_try: now + self.cfg.retry_every,
            };
        }
        if self.is_connected() && now >= self.next_heartbeat {
            self.next_heartbeat = now + Duration::from_secs(1);
            self.stream.send(&codec::heartbeat(true));
        }
        self.stream.flush();
        // Silence counts from the newest state or, in lock-step, from the last answer: a runtime that
        // takes long to answer does not make the simulator (which waits for it) look silent.
        let quiet_since = match (self.state_rx, self.answered_at) {
            (Some(s), Some(a)) => Some(s.max(a)),
            (s, _) => s,
        };
        let fresh = self.is_connected()
            && matches!(quiet_since, Some(t) if now.saturating_duration_since(t) <= self.cfg.state_timeout);
        if !fresh && !self.stale && self.state.is_some() {
            self.stream.counters.stale_episodes += 1;
        }
        self.stale = !fresh;
    }

    fn connect_step(&mut self, now: Instant) {
        match &self.conn {
            Conn::Up => {}
            Conn::Idle { next_try } => {
                if now < *next_try {
                    return;
                }
                match self.start_connect() {
                    Ok(Some(sock)) => self.conn = Conn::Connecting { sock, since: now },
                    Ok(None) => {}
                    Err(_) => self.fail(now),
                }
            }
            Conn::Connecting { sock, since } => {
                let mut p = libc::pollfd {
                    fd: sock.as_raw_fd(),
                    events: libc::POLLOUT,
                    revents: 0,
                };
                // SAFETY: one valid pollfd, zero timeout.
                let r = unsafe { libc::poll(&mut p, 1, 0) };
                if r == 0 {
                    if now.saturating_duration_since(*since) > Duration::from_secs(2) {
                        self.fail(now);
                    }
                    return;
                }
                let ok = matches!(sock.take_error(), Ok(None)) && sock.peer_addr().is_ok();
                if !ok {
                    self.fail(now);
                    return;
                }
                let Conn::Connecting { sock, .. } = std::mem::replace(
                    &mut self.conn,
                    Conn::Idle {
                        next_try: now + self.cfg.retry_every,
                    },
                ) else {
                    return;
                };
                let tcp: TcpStream = sock.into();
                if self.stream.attach(tcp).is_ok() {
                    self.conn = Conn::Up;
                    self.on_connect(now);
                }
            }
        }
    }

    /// A non-blocking socket with a connect in progress (`Ok(None)` if it connected at once and was
    /// attached).
    fn start_connect(&mut self) -> std::io::Result<Option<Socket>> {
        let domain = if self.addr.is_ipv4() {
            Domain::IPV4
        } else {
            Domain::IPV6
        };
        let sock = Socket::new(domain, Type::STREAM, None)?;
        sock.set_nonblocking(true)?;
        sock.set_tcp_nodelay(true)?;
        match sock.connect(&self.addr.into()) {
            Ok(()) => {
                self.stream.attach(sock.into())?;
                self.conn = Conn::Up;
                self.on_connect(Instant::now());
                Ok(None)
            }
            Err(e) if e.raw_os_error() == Some(libc::EINPROGRESS) || e.kind() == std::io::ErrorKind::WouldBlock => {
                Ok(Some(sock))
            }
            Err(e) => Err(e),
        }
    }

    fn fail(&mut self, now: Instant) {
        self.stream.counters.connect_failures += 1;
        self.conn = Conn::Idle {
            next_try: now + self.cfg.retry_every,
        };
    }

    fn on_connect(&mut self, now: Instant) {
        // A simulator that comes back may have restarted its clock: forget the old step's marker and
        // state (kept only to continue the step count) so the new ones are taken.
        if let Some(m) = self.marker_us.take() {
            self.rebase_from = Some((m, self.marker_step));
        }
        self.state = None;
        self.state_rx = None;
        self.answered_us = None;
        self.odometry_seen = false;
        self.sent = None;
        self.sent_since_tick = false;
        self.marker_interval_us = None;
        self.intervals_seen = 0;
        self.next_heartbeat = now + Duration::from_secs(1);
        self.stream.send(&codec::heartbeat(true));
        let target = self.stream.peer_system().unwrap_or(0);
        self.stream.send(&codec::set_message_interval(
            target,
            ID_HIL_STATE_QUATERNION,
            self.cfg.period_us as f32,
        ));
        if self.cfg.ask_odometry {
            self.stream.send(&codec::set_message_interval(
                target,
                ID_ODOMETRY,
                self.cfg.period_us as f32,
            ));
        }
    }

    fn receive(&mut self, now: Instant) {
        let Self {
            stream,
            proj,
            epoch_us,
            marker_us,
            marker_step,
            rebase_from,
            marker_rx,
            state,
            state_rx,
            odometry_seen,
            marker_interval_us,
            intervals_seen,
            ..
        } = self;
        let period = self.cfg.period_us as i64;
        let mut regressions = 0u64;
        let mut rebases = 0u64;
        let mut gaps = 0u64;
        stream.receive(|m, _| match m {
            Inbound::HilSensor { time_usec, id: 0, .. } => {
                if let Some((old, old_step)) = rebase_from.take() {
                    if time_usec <= old {
                        // The clock started again: continue the step count from the old step.
                        *epoch_us = Some(time_usec as i64 - (old_step as i64 + 1) * period);
                        rebases += 1;
                    }
                } else if let Some(t) = *marker_us {
                    if time_usec <= t {
                        regressions += 1;
                        return;
                    }
                    let d = time_usec - t;
                    *marker_interval_us = Some(marker_interval_us.map_or(d, |m| m.min(d)));
                    *intervals_seen += 1;
                    if d > period as u64 {
                        gaps += 1;
                    }
                }
                let epoch = *epoch_us.get_or_insert(time_usec as i64);
                *marker_us = Some(time_usec);
                *marker_step = ((time_usec as i64 - epoch).max(0) / period) as u64;
                *marker_rx = Some(now);
            }
            Inbound::HilStateQuaternion { time_usec, fields } if !*odometry_seen => {
                if matches!(*state, Some(s) if time_usec < s.time_usec) {
                    return;
                }
                *state = Some(LinkState {
                    state: decode_hsq(&fields, proj),
                    time_usec,
                    from: StateMsg::HilStateQuaternion,
                });
                *state_rx = Some(now);
            }
            Inbound::Odometry { time_usec, fields } => {
                if *odometry_seen && matches!(*state, Some(s) if time_usec < s.time_usec) {
                    return;
                }
                *odometry_seen = true;
                *state = Some(LinkState {
                    state: decode_odometry(&fields),
                    time_usec,
                    from: StateMsg::Odometry,
                });
                *state_rx = Some(now);
            }
            _ => {}
        });
        stream.counters.time_not_increasing += regressions;
        stream.counters.clock_rebases += rebases;
        stream.counters.marker_gaps += gaps;
    }

    /// Sends the command (see the module doc). Lock-step: only if the newest marker is unanswered;
    /// returns whether a message was sent.
    pub fn answer(&mut self, u: &Command, lockstep: bool) -> bool {
        if !self.is_connected() {
            return false;
        }
        let t = self.marker_us.unwrap_or(0);
        if lockstep {
            if self.marker_us.is_none() || self.answered_us == self.marker_us {
                return false;
            }
            self.answered_us = self.marker_us;
        }
        let flags = if lockstep { FLAG_LOCKSTEP } else { 0 };
        let sent = self.send_controls(u, t, flags);
        if sent && lockstep {
            self.stream.counters.steps_answered += 1;
            self.answered_at = Some(Instant::now());
        }
        sent
    }

    /// Real time, at each tick: sends `u` unless a command went out since the previous tick (forwarded
    /// as it arrived), so the simulator gets HIL_ACTUATOR_CONTROLS every period as PX4 sends them,
    /// also when the command does not change (a held or trim command, an exact hover); returns
    /// whether a message was sent.
    pub fn answer_each_period(&mut self, u: &Command) -> bool {
        let sent = !self.sent_since_tick && self.answer(u, false);
        self.sent_since_tick = false;
        sent
    }

    /// Real time: sends `u` at once with `time_usec`, the simulator time of the state it was computed
    /// from (so the simulator can tell which of its steps it answers); returns whether a message was
    /// sent.
    pub fn forward(&mut self, u: &Command, time_usec: u64) -> bool {
        if !self.is_connected() {
            return false;
        }
        self.send_controls(u, time_usec, 0)
    }

    fn send_controls(&mut self, u: &Command, time_usec: u64, flags: u64) -> bool {
        let sat = u.saturated(&self.cfg.limits);
        let sent = self.stream.send(&codec::actuator_controls(
            time_usec,
            &to_controls(&sat, &self.cfg.limits),
            MODE_ARMED,
            flags,
        ));
        if sent {
            self.applied = sat;
            self.sent = Some(sat);
            self.sent_since_tick = true;
        }
        sent
    }
}
