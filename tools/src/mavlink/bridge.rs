//! The MAVLink bridge as a process (`mavlink-bridge`): the plant side of the autopilot interface
//! (`plant::host`, exactly the plant's services, sequence numbers, timestamps, summary and files) over
//! N flight-controller links to a simulator that speaks PX4's simulator interface, so the autopilots
//! cannot tell it from the emulator.
//!
//! * **The contract with the autopilots: one state sample per simulator step.** A sample is published
//!   once, stamped with the simulator's time; a step the simulator did not deliver is not published
//!   (never a state repeated as new). The autopilots' filters and observer take one inner period per
//!   step (`autopilot::runtime::looper`), so their `rates.inner_hz` must be the simulator's step rate,
//!   which is the bridge's `--rate-hz`: a simulator whose step markers are not one period apart stops
//!   the bridge (exit 2, [`Abort::Rate`]).
//! * **Lock-step**: the runtime's barrier over [`MavlinkSource`] in lock-step (step k published when
//!   every fresh link delivered k, answered once per link).
//! * **Real time**: the runtime's real-time loop, paced by the simulator's steps (`super::pacer`), with
//!   commands forwarded to the simulator as they arrive (`super::shared`).
//! * **Silence**: a link without a state for `--link-timeout-ms` (300 ms) is stale: its airframe is
//!   not published (the runtime counts it in `states_not_fresh`) and its autopilot holds its safe state
//!   as with a dead plant; a reconnect resumes the flight. No link at all for `--sim-gone-s` after the
//!   start, or not every link up within `--connect-timeout`, ends the run (exit 1).
//!
//! Beside the plant's files: `bridge-summary.json` ([`BridgeSummary`]: each link's counters, which
//! message its states came from, the simulator's step interval).

use super::link::{LinkConfig, StateMsg, DEFAULT_STATE_TIMEOUT};
use super::pacer::SimPacer;
use super::shared::{ForwardingPorts, SharedSource};
use super::source::{MavlinkSource, TickStats};
use ipc_types::mode::RunMode;
use ipc_types::process::{BadArg, Classified, Exit};
use ipc_types::summary::EndReason;
use plant::host::{self, HostError, SideArgs, Wiring};
use plant::mavlink::counters::LinkCounters;
use plant::mavlink::geo::Home;
use plant::mavlink::serve::parse_home;
use plant::mavlink::signing::SigningKey;
use plant::PlantConfig;
use serde::Serialize;
use std::cell::{Cell, RefCell};
use std::net::IpAddr;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::{Duration, Instant};

/// Step markers measured before the simulator's step is compared with the period.
const INTERVALS_BEFORE_RATE_CHECK: u64 = 3;

/// The bridge's own options (beside the plant side's `SideArgs`).
#[derive(clap::Args, Debug, Clone)]
pub struct BridgeArgs {
    /// The simulator's host (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1")]
    pub sim_host: IpAddr,
    /// Airframe i's simulator port is sim-port-base + i (PX4's convention: 4560 + instance).
    #[arg(long, default_value_t = 4560)]
    pub sim_port_base: u16,
    /// Ask the simulator for ODOMETRY (float precision) at the loop rate; states come from ODOMETRY
    /// once it arrives (asked or not), else from HIL_STATE_QUATERNION.
    #[arg(long)]
    pub odometry: bool,
    /// MAVLink 2 signing key file (32 raw bytes or 64 hex digits); never printed.
    #[arg(long)]
    pub signing_key: Option<PathBuf>,
    /// Plant TOML whose `[limits]` normalise the controls (they must be the simulator's; default the
    /// plant's defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Home (origin of the local NED frame): latitude, longitude (deg), altitude AMSL (m); default PX4
    /// SITL's.
    #[arg(long, value_parser = parse_home)]
    pub home: Option<Home>,
    /// Own system id of airframe 0's link; airframe i uses this + i.
    #[arg(long, default_value_t = 1)]
    pub system_id_base: u8,
    /// The simulator's system id (default: the first one each link hears from).
    #[arg(long)]
    pub sim_system_id: Option<u8>,
    /// A link without a state for this long is stale (ms).
    #[arg(long, default_value_t = DEFAULT_STATE_TIMEOUT.as_millis() as u64)]
    pub link_timeout_ms: u64,
    /// How long to wait for every link's first state (s).
    #[arg(long, default_value_t = 120.0)]
    pub connect_timeout: f64,
    /// End the run when no link has been connected for this long after the start (s).
    #[arg(long, default_value_t = 10.0)]
    pub sim_gone_s: f64,
}

/// Why the bridge ended a run early.
#[derive(Debug, Clone, PartialEq)]
pub enum Abort {
    /// A link's simulator steps every `seen_us`, not every `period_us` (the `--rate-hz`).
    Rate {
        airframe: usize,
        seen_us: u64,
        period_us: u64,
    },
    /// Not every link delivered a first state in time.
    NoSimulator { waited_s: f64 },
    /// Every link was down for `--sim-gone-s`.
    SimGone { after_s: f64 },
}

impl std::fmt::Display for Abort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Rate {
                airframe,
                seen_us,
                period_us,
            } => write!(
                f,
                "airframe {airframe}'s simulator steps every {seen_us} µs but --rate-hz gives {period_us} µs: run the bridge (and the autopilots' rates.inner_hz) at {:.1} Hz",
                1e6 / *seen_us as f64
            ),
            Self::NoSimulator { waited_s } => {
                write!(f, "not every link delivered a state within --connect-timeout = {waited_s} s")
            }
            Self::SimGone { after_s } => write!(f, "every link was down for --sim-gone-s = {after_s} s"),
        }
    }
}

/// Why the bridge stopped with an error.
#[derive(Debug)]
pub enum BridgeError {
    Host(HostError),
    /// The run was ended early (the summaries are written).
    Aborted(Abort),
}

impl std::fmt::Display for BridgeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Host(e) => write!(f, "{e}"),
            Self::Aborted(a) => write!(f, "{a}"),
        }
    }
}

impl Classified for BridgeError {
    fn exit(&self) -> Exit {
        match self {
            Self::Host(e) => e.exit(),
            // The rate is a wrong option value, found once the simulator stepped.
            Self::Aborted(Abort::Rate { .. }) => Exit::BadInput,
            Self::Aborted(_) => Exit::Failure,
        }
    }
}

/// One link in `bridge-summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct LinkSummary {
    pub airframe: usize,
    pub port: u16,
    pub connected_at_end: bool,
    /// `odometry`, `hil_state_quaternion`, or none if no state came.
    pub state_from: Option<&'static str>,
    /// Smallest interval between the simulator's step markers (µs).
    pub marker_interval_us: Option<u64>,
    pub counters: LinkCounters,
}

/// `bridge-summary.json`: the links behind the run's `plant-summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct BridgeSummary {
    pub simulator: IpAddr,
    pub port_base: u16,
    pub mode: RunMode,
    pub rate_hz: u32,
    pub period_us: u64,
    pub odometry_asked: bool,
    pub signed: bool,
    pub link_timeout_ms: u64,
    pub end_reason: EndReason,
    /// Why the bridge ended the run early, if it did.
    pub abort: Option<String>,
    /// Real time: how the ticks came (on the simulator's steps).
    pub ticks: TickStats,
    pub links: Vec<LinkSummary>,
}

/// The links of `n` airframes as `a` says, at `period_us`.
pub fn link_configs(
    a: &BridgeArgs,
    n: usize,
    period_us: u64,
    cfg: &PlantConfig,
    signing: &Option<SigningKey>,
) -> Vec<LinkConfig> {
    (0..n)
        .map(|i| LinkConfig {
            host: a.sim_host,
            port: a.sim_port_base + i as u16,
            system_id: a.system_id_base.saturating_add(i as u8),
            sim_system: a.sim_system_id,
            signing: signing.clone(),
            home: a.home.unwrap_or_default(),
            limits: cfg.limits,
            period_us,
            state_timeout: Duration::from_millis(a.link_timeout_ms),
            retry_every: Duration::from_millis(100),
            ask_odometry: a.odometry,
        })
        .collect()
}

/// Checks what the command line says before anything starts.
fn validate(side: &SideArgs, a: &BridgeArgs) -> Result<u64, BadArg> {
    side.validate()?;
    if !1_000_000u32.is_multiple_of(side.rate_hz) {
        return Err(BadArg::new(
            "rate-hz",
            side.rate_hz,
            "the step must be a whole number of µs",
        ));
    }
    if usize::from(a.sim_port_base) + side.airframes > 65_536 {
        return Err(BadArg::new(
            "sim-port-base",
            a.sim_port_base,
            "the airframes' ports run past 65535",
        ));
    }
    if usize::from(a.system_id_base) + side.airframes > 256 {
        return Err(BadArg::new(
            "system-id-base",
            a.system_id_base,
            "the airframes' ids run past 255",
        ));
    }
    if a.link_timeout_ms == 0 {
        return Err(BadArg::new("link-timeout-ms", 0, "must be > 0"));
    }
    for (name, v) in [("connect-timeout", a.connect_timeout), ("sim-gone-s", a.sim_gone_s)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(BadArg::new(name, v, "must be finite and > 0"));
        }
    }
    Ok(u64::from(1_000_000 / side.rate_hz))
}

/// Watches the links for the reasons to end a run early ([`Abort`]).
struct Watch {
    src: Rc<RefCell<MavlinkSource>>,
    period_us: u64,
    begun: Instant,
    connect_timeout: Duration,
    gone_after: Duration,
    last_up: Cell<Instant>,
    abort: Rc<RefCell<Option<Abort>>>,
}

impl Watch {
    fn check(&self) -> bool {
        if self.abort.borrow().is_some() {
            return true;
        }
        let src = self.src.borrow();
        let now = Instant::now();
        let n = plant::StateSource::airframes(&*src);
        let found = (0..n)
            .find_map(|i| {
                let l = src.link(i);
                match l.marker_interval_us(INTERVALS_BEFORE_RATE_CHECK) {
                    Some(seen) if seen != self.period_us => Some(Abort::Rate {
                        airframe: i,
                        seen_us: seen,
                        period_us: self.period_us,
                    }),
                    _ => None,
                }
            })
            .or_else(|| {
                if (0..n).any(|i| src.link(i).is_connected()) {
                    self.last_up.set(now);
                }
                if !src.started() {
                    (now.duration_since(self.begun) >= self.connect_timeout).then_some(Abort::NoSimulator {
                        waited_s: self.connect_timeout.as_secs_f64(),
                    })
                } else {
                    (now.duration_since(self.last_up.get()) >= self.gone_after).then_some(Abort::SimGone {
                        after_s: self.gone_after.as_secs_f64(),
                    })
                }
            });
        let stop = found.is_some();
        *self.abort.borrow_mut() = found;
        stop
    }
}

/// Runs the bridge (see the module doc): the plant side over the links, then `bridge-summary.json`.
pub fn run(side: &SideArgs, a: &BridgeArgs) -> Result<BridgeSummary, BridgeError> {
    let period_us = validate(side, a).map_err(|e| BridgeError::Host(HostError::Arg(e)))?;
    let cfg = match &a.config {
        Some(p) => PlantConfig::load(p).map_err(|e| BridgeError::Host(HostError::Input(e.to_string())))?,
        None => PlantConfig::default(),
    };
    let signing = match &a.signing_key {
        Some(p) => Some(SigningKey::load(p).map_err(|e| BridgeError::Host(HostError::Input(e.to_string())))?),
        None => None,
    };
    let lockstep = side.mode == RunMode::Lockstep;
    let abort = Rc::new(RefCell::new(None));
    let abort_w = abort.clone();
    let finished = host::run("mavlink-bridge", side, |f, ports| {
        let configs = link_configs(a, f.starts.len(), period_us, &cfg, &signing);
        let src = MavlinkSource::new(configs, lockstep).map_err(|e| HostError::Input(e.to_string()))?;
        let src = Rc::new(RefCell::new(src));
        eprintln!(
            "mavlink-bridge: {} links to {}:{}..{} ({}, {} µs steps{}{})",
            f.starts.len(),
            a.sim_host,
            a.sim_port_base,
            usize::from(a.sim_port_base) + f.starts.len() - 1,
            side.mode,
            period_us,
            if a.odometry { ", ODOMETRY asked" } else { "" },
            if signing.is_some() { ", signed" } else { "" }
        );
        let now = Instant::now();
        let watch = Watch {
            src: src.clone(),
            period_us,
            begun: now,
            connect_timeout: Duration::from_secs_f64(a.connect_timeout),
            gone_after: Duration::from_secs_f64(a.sim_gone_s),
            last_up: Cell::new(now),
            abort: abort_w,
        };
        let period_ns = period_us * 1000;
        let pacer_src = src.clone();
        // Real time: commands go to the simulator as they arrive once the runtime ticks (its pacer is
        // made when the start barrier ends).
        let forward = Rc::new(Cell::new(false));
        let forward_on = forward.clone();
        Ok(Wiring {
            source: SharedSource(src.clone()),
            ports: ForwardingPorts::new(ports, src, !lockstep, forward),
            make_pacer: move |now_ns| {
                forward_on.set(true);
                SimPacer::new(pacer_src, period_ns, now_ns + period_ns)
            },
            stop: Box::new(move || watch.check()),
        })
    })
    .map_err(BridgeError::Host)?;
    let src = finished.side.source().0.borrow();
    let n = plant::StateSource::airframes(&*src);
    let links: Vec<LinkSummary> = (0..n)
        .map(|i| {
            let l = src.link(i);
            LinkSummary {
                airframe: i,
                port: l.addr().port(),
                connected_at_end: l.is_connected(),
                state_from: l.state().map(|s| match s.from {
                    StateMsg::Odometry => "odometry",
                    StateMsg::HilStateQuaternion => "hil_state_quaternion",
                }),
                marker_interval_us: l.marker_interval_us(1),
                counters: l.counters(),
            }
        })
        .collect();
    let abort = abort.borrow().clone();
    let s = BridgeSummary {
        simulator: a.sim_host,
        port_base: a.sim_port_base,
        mode: side.mode,
        rate_hz: side.rate_hz,
        period_us,
        odometry_asked: a.odometry,
        signed: signing.is_some(),
        link_timeout_ms: a.link_timeout_ms,
        end_reason: finished.end,
        abort: abort.as_ref().map(|a| a.to_string()),
        ticks: src.ticks,
        links,
    };
    if let Some(d) = &side.out {
        let p = d.join("bridge-summary.json");
        let text = serde_json::to_string_pretty(&s).unwrap_or_default();
        std::fs::write(&p, text).map_err(|e| BridgeError::Host(HostError::Output(format!("{}: {e}", p.display()))))?;
    }
    for l in &s.links {
        let c = &l.counters;
        eprintln!(
            "mavlink-bridge: link {} (port {}): states from {}, {} steps answered, {} stale episodes, {} connects; refused: crc {}, truncated {}, garbage {} B, unknown {}, wrong system {}, invalid {}, flag bits {}, unsigned {}",
            l.airframe, l.port, l.state_from.unwrap_or("nothing"), c.steps_answered, c.stale_episodes, c.connects,
            c.bad_crc, c.truncated, c.garbage_bytes, c.unknown_message_id, c.wrong_system, c.invalid_fields,
            c.undefined_flag_bits, c.unsigned_rejected
        );
    }
    match abort {
        Some(a) => Err(BridgeError::Aborted(a)),
        None => Ok(s),
    }
}
