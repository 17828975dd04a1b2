//! The iceoryx2 services of the flight stack: names, limits and creation, in this one place.
//!
//! # Service-name scheme
//!
//! Every name starts with `heli/<prefix>/`, where `<prefix>` is the run id (`[A-Za-z0-9_-]`, at most 48
//! characters; default `main`, set with `--prefix` or `HELI_PREFIX`). Two runs with different prefixes share
//! nothing, so parallel tests each take a unique prefix.
//!
//! | service                       | pattern | payload                  | publishers / notifiers      | subscribers / listeners          |
//! |-------------------------------|---------|--------------------------|-----------------------------|----------------------------------|
//! | `heli/<p>/af<I>/state`        | pub-sub | [`AirframeStateSample`]  | plant (or a bridge)          | autopilot I, the N−1 other autopilots (neighbour positions, eq. 20-21) |
//! | `heli/<p>/af<I>/state_ready`  | event   | —                        | plant                        | autopilot I (lock-step and `--wake event`) |
//! | `heli/<p>/af<I>/cmd`          | pub-sub | [`ActuatorCommandSample`]| autopilot I                  | plant                            |
//! | `heli/<p>/cmd_ready`          | event   | —                        | every autopilot (N)          | plant (lock-step)                |
//! | `heli/<p>/plan`               | pub-sub | `[PlanRow]` + [`PlanHeader`], history 1 | planner       | every autopilot and the plant (N+1) |
//! | `heli/<p>/status`             | pub-sub | [`StatusSample`]         | plant and autopilots (N+1)   | `status-monitor` (run.sh starts one) |
//!
//! The per-airframe state and command services together are the whole interface between the plant and
//! the autopilots: a MAVLink bridge that publishes `af<I>/state` (and `state_ready`) and subscribes
//! `af<I>/cmd` takes the plant's place without the autopilot changing.
//!
//! Node names: `<prefix>.plant`, `<prefix>.ap<I>`, `<prefix>.planner`; the plant finds a dead autopilot by
//! its node name ([`autopilot_node_name`]).
//!
//! # Limits
//!
//! iceoryx2's defaults stop at 2 publishers, 8 subscribers and 20 nodes per pub-sub service, and the
//! creator of a service fixes its limits while an opener's are minimum requirements. So every process
//! passes the same airframe count N to [`StackServices::new`], and the services whose participants grow
//! with N (`af<I>/state` subscribers, `cmd_ready` notifiers, `plan` subscribers, `status` publishers) are
//! sized from N here, with [`SPARE_PORTS`] spare ports for monitors and a bridge. Worst-case memory is
//! preallocated per service, so larger limits cost shared memory, not time.

use crate::samples::{plan_from_rows, plan_row_count, plan_to_rows, PlanSampleError};
use crate::samples::{ActuatorCommandSample, AirframeStateSample, PlanHeader, PlanRow, StatusSample};
pub use crate::supervision::NodeLiveness;
use crate::Plan;
use iceoryx2::node::NodeView;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::time::{Duration, Instant};

/// Largest formation the stack supports (the plant's dead-peer bitmask is a `u64`).
pub const MAX_AIRFRAMES: usize = 64;
/// Extra ports on every service beyond what N airframes need: monitors, loggers, a bridge.
pub const SPARE_PORTS: usize = 4;
/// Samples a state or command subscriber keeps (at 1 kHz: 64 ms). A reader that stalls for up to that
/// long (a host stall on these VMs is 4-10 ms, rarely 30-100 ms) loses nothing: the autopilot steps
/// through the states it missed, the plant latches the newest command and counts every one.
pub const SAMPLE_BUFFER: usize = 64;
/// Longest accepted run prefix.
pub const MAX_PREFIX_LEN: usize = 48;

/// Pub-sub port factory of a stack service.
pub type PubSub<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
/// Port factory of the plan service.
pub type PlanService = publish_subscribe::PortFactory<ipc::Service, [PlanRow], PlanHeader>;
/// Event port factory of a stack service.
pub type Event = event::PortFactory<ipc::Service>;

/// Publisher of an airframe's state (the plant, or a bridge in its place).
pub type StatePub = iceoryx2::port::publisher::Publisher<ipc::Service, AirframeStateSample, ()>;
/// Subscriber of an airframe's state (its autopilot, the neighbours, monitors).
pub type StateSub = iceoryx2::port::subscriber::Subscriber<ipc::Service, AirframeStateSample, ()>;
/// Publisher of an airframe's commands (its autopilot).
pub type CmdPub = iceoryx2::port::publisher::Publisher<ipc::Service, ActuatorCommandSample, ()>;
/// Subscriber of an airframe's commands (the plant side).
pub type CmdSub = iceoryx2::port::subscriber::Subscriber<ipc::Service, ActuatorCommandSample, ()>;
/// Publisher of heartbeats.
pub type StatusPub = iceoryx2::port::publisher::Publisher<ipc::Service, StatusSample, ()>;
/// Notifier of an event service.
pub type Notifier = iceoryx2::port::notifier::Notifier<ipc::Service>;
/// Listener of an event service.
pub type Listener = iceoryx2::port::listener::Listener<ipc::Service>;

/// Why a process's set of ports could not be opened: a service or port, or the thread that watches
/// the peers' nodes.
#[derive(Debug)]
pub enum PortsError {
    Service(ServiceError),
    Watch(std::io::Error),
}

impl std::fmt::Display for PortsError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Service(e) => write!(f, "{e}"),
            Self::Watch(e) => write!(f, "peer watch thread: {e}"),
        }
    }
}

impl std::error::Error for PortsError {}

impl From<ServiceError> for PortsError {
    fn from(e: ServiceError) -> Self {
        Self::Service(e)
    }
}

/// Creates a port of `service` or names the service and the reason.
pub fn port<T, E: std::fmt::Debug>(service: String, r: Result<T, E>) -> Result<T, ServiceError> {
    r.map_err(|e| ServiceError::Port {
        service,
        reason: format!("{e:?}"),
    })
}

/// Why a stack service, node or port could not be set up.
#[derive(Debug, Clone, PartialEq)]
pub enum ServiceError {
    /// The prefix is empty, too long or has a character outside `[A-Za-z0-9_-]`.
    BadPrefix { prefix: String },
    /// The airframe count is 0 or above [`MAX_AIRFRAMES`].
    BadAirframeCount { n: usize },
    /// The airframe index is not below the airframe count.
    BadAirframe { airframe: usize, n: usize },
    /// iceoryx2 rejected a service or node name.
    Name { name: String, reason: String },
    /// The node could not be created.
    Node { name: String, reason: String },
    /// The service could not be opened or created (for example its existing limits are smaller, or its
    /// payload type differs).
    Open { service: String, reason: String },
    /// A port (publisher, subscriber, notifier, listener) could not be created.
    Port { service: String, reason: String },
}

impl std::fmt::Display for ServiceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::BadPrefix { prefix } => write!(
                f,
                "prefix `{prefix}`: must be 1..={MAX_PREFIX_LEN} characters of [A-Za-z0-9_-]"
            ),
            Self::BadAirframeCount { n } => write!(f, "airframe count {n}: must be in 1..={MAX_AIRFRAMES}"),
            Self::BadAirframe { airframe, n } => write!(f, "airframe {airframe}: must be below the airframe count {n}"),
            Self::Name { name, reason } => write!(f, "iceoryx2 name `{name}`: {reason}"),
            Self::Node { name, reason } => write!(f, "iceoryx2 node `{name}`: {reason}"),
            Self::Open { service, reason } => write!(f, "service `{service}`: {reason}"),
            Self::Port { service, reason } => write!(f, "service `{service}`: port: {reason}"),
        }
    }
}

impl std::error::Error for ServiceError {}

/// Checks a run prefix (see the module doc).
pub fn validate_prefix(prefix: &str) -> Result<(), ServiceError> {
    let ok = !prefix.is_empty()
        && prefix.len() <= MAX_PREFIX_LEN
        && prefix
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if ok {
        Ok(())
    } else {
        Err(ServiceError::BadPrefix {
            prefix: prefix.to_string(),
        })
    }
}

/// The node name of airframe `i`'s autopilot.
pub fn autopilot_node_name(prefix: &str, i: usize) -> String {
    format!("{prefix}.ap{i}")
}

/// The plant's node name.
pub fn plant_node_name(prefix: &str) -> String {
    format!("{prefix}.plant")
}

/// The planner's node name.
pub fn planner_node_name(prefix: &str) -> String {
    format!("{prefix}.planner")
}

/// Creates a node named `name` that leaves signals to the application, after silencing iceoryx2's
/// "no config file" warning, and removes the resources of dead nodes (a previous SIGKILLed run) so they
/// neither count against the service limits nor leave files behind.
pub fn create_node(name: &str) -> Result<Node<ipc::Service>, ServiceError> {
    set_log_level(LogLevel::Error);
    let node_name: NodeName = name.try_into().map_err(|e: SemanticStringError| ServiceError::Name {
        name: name.into(),
        reason: format!("{e:?}"),
    })?;
    let node = NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| ServiceError::Node {
            name: name.into(),
            reason: format!("{e:?}"),
        })?;
    node.try_cleanup_dead_nodes();
    Ok(node)
}

/// Liveness of every node whose name is in `names` (same order). Not real-time safe (it lists the node
/// directory): call it from a supervisor thread.
pub fn node_liveness(names: &[String]) -> Vec<NodeLiveness> {
    let mut out = vec![NodeLiveness::Absent; names.len()];
    let _ = Node::<ipc::Service>::list(Config::global_config(), |s| {
        let (view_name, live) = match &s {
            NodeState::Alive(v) => (v.details().as_ref().map(|d| d.name().to_string()), NodeLiveness::Alive),
            NodeState::Dead(v) => (v.details().as_ref().map(|d| d.name().to_string()), NodeLiveness::Dead),
            _ => (None, NodeLiveness::Absent),
        };
        if let Some(n) = view_name {
            if let Some(i) = names.iter().position(|x| *x == n) {
                // A live node of a name wins over a dead one of the same name (a restarted process).
                if out[i] != NodeLiveness::Alive {
                    out[i] = live;
                }
            }
        }
        CallbackProgression::Continue
    });
    out
}

/// The services of run `prefix` registered with iceoryx2 (names `heli/<prefix>/...`), and the nodes of
/// the run still registered (alive or dead: names `<prefix>.<role>`), found through iceoryx2's own
/// configuration (its service and node directories are wherever that configuration puts them). A clean
/// stop leaves none of either.
pub fn registered(prefix: &str) -> (Vec<String>, Vec<String>) {
    let want = format!("heli/{prefix}/");
    let mut svcs = Vec::new();
    let _ = ipc::Service::list(Config::global_config(), |s| {
        let name = s.static_details.name().to_string();
        if name.starts_with(&want) {
            svcs.push(name);
        }
        CallbackProgression::Continue
    });
    let node_prefix = format!("{prefix}.");
    let mut nodes = Vec::new();
    let _ = Node::<ipc::Service>::list(Config::global_config(), |s| {
        let details = match &s {
            NodeState::Alive(v) => v.details().as_ref().map(|d| d.name().to_string()),
            NodeState::Dead(v) => v.details().as_ref().map(|d| d.name().to_string()),
            _ => None,
        };
        if let Some(n) = details.filter(|n| n.starts_with(&node_prefix)) {
            nodes.push(n);
        }
        CallbackProgression::Continue
    });
    svcs.sort();
    nodes.sort();
    (svcs, nodes)
}

/// The services of one run: names from the prefix, limits from the airframe count.
#[derive(Debug, Clone)]
pub struct StackServices {
    prefix: String,
    n: usize,
}

impl StackServices {
    /// The services of run `prefix` with `n_airframes` airframes.
    pub fn new(prefix: &str, n_airframes: usize) -> Result<Self, ServiceError> {
        validate_prefix(prefix)?;
        if n_airframes == 0 || n_airframes > MAX_AIRFRAMES {
            return Err(ServiceError::BadAirframeCount { n: n_airframes });
        }
        Ok(Self {
            prefix: prefix.to_string(),
            n: n_airframes,
        })
    }

    /// The run prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The airframe count.
    pub fn n_airframes(&self) -> usize {
        self.n
    }

    /// Full service name of `suffix`.
    pub fn name(&self, suffix: &str) -> String {
        format!("heli/{}/{suffix}", self.prefix)
    }

    fn service_name(&self, suffix: &str) -> Result<(String, ServiceName), ServiceError> {
        let full = self.name(suffix);
        let sn: ServiceName = full.as_str().try_into().map_err(|e| ServiceError::Name {
            name: full.clone(),
            reason: format!("{e:?}"),
        })?;
        Ok((full, sn))
    }

    fn check_airframe(&self, i: usize) -> Result<(), ServiceError> {
        if i < self.n {
            Ok(())
        } else {
            Err(ServiceError::BadAirframe { airframe: i, n: self.n })
        }
    }

    fn nodes(&self) -> usize {
        self.n + 2 * SPARE_PORTS
    }

    /// `af<I>/state`: one publisher (plant) plus a spare, subscribed by every autopilot (its own state and
    /// the neighbours' positions). Subscribers keep at most [`SAMPLE_BUFFER`] samples (an autopilot
    /// catches up on up to 64 ms of states at 1 kHz after a stall) and overwrite the oldest, so a reader
    /// never blocks the plant. A history of 1 gives an autopilot that connects after the plant
    /// published (lock-step step 0) the state it must answer.
    pub fn state(&self, node: &Node<ipc::Service>, i: usize) -> Result<PubSub<AirframeStateSample>, ServiceError> {
        self.check_airframe(i)?;
        let (full, sn) = self.service_name(&format!("af{i}/state"))?;
        node.service_builder(&sn)
            .publish_subscribe::<AirframeStateSample>()
            .max_publishers(2)
            .max_subscribers(self.n + SPARE_PORTS)
            .max_nodes(self.nodes())
            .subscriber_max_buffer_size(SAMPLE_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }

    /// `af<I>/cmd`: published by autopilot I, read by the plant (and monitors).
    pub fn command(&self, node: &Node<ipc::Service>, i: usize) -> Result<PubSub<ActuatorCommandSample>, ServiceError> {
        self.check_airframe(i)?;
        let (full, sn) = self.service_name(&format!("af{i}/cmd"))?;
        node.service_builder(&sn)
            .publish_subscribe::<ActuatorCommandSample>()
            .max_publishers(2)
            .max_subscribers(SPARE_PORTS)
            .max_nodes(2 * SPARE_PORTS)
            .subscriber_max_buffer_size(SAMPLE_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }

    /// `af<I>/state_ready`: the plant wakes autopilot I after publishing its state.
    pub fn state_ready(&self, node: &Node<ipc::Service>, i: usize) -> Result<Event, ServiceError> {
        self.check_airframe(i)?;
        let (full, sn) = self.service_name(&format!("af{i}/state_ready"))?;
        node.service_builder(&sn)
            .event()
            .max_notifiers(2)
            .max_listeners(SPARE_PORTS)
            .max_nodes(2 * SPARE_PORTS)
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }

    /// `cmd_ready`: every autopilot wakes the plant after publishing a command (N notifiers).
    pub fn command_ready(&self, node: &Node<ipc::Service>) -> Result<Event, ServiceError> {
        let (full, sn) = self.service_name("cmd_ready")?;
        node.service_builder(&sn)
            .event()
            .max_notifiers(self.n + SPARE_PORTS)
            .max_listeners(SPARE_PORTS)
            .max_nodes(self.nodes())
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }

    /// `plan`: the planner's plan with a history of 1, so a subscriber that connects later still gets it.
    pub fn plan(&self, node: &Node<ipc::Service>) -> Result<PlanService, ServiceError> {
        let (full, sn) = self.service_name("plan")?;
        node.service_builder(&sn)
            .publish_subscribe::<[PlanRow]>()
            .user_header::<PlanHeader>()
            .max_publishers(2)
            .max_subscribers(self.n + SPARE_PORTS)
            .max_nodes(self.nodes())
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .subscriber_max_borrowed_samples(1)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }

    /// `status`: every process's heartbeat (N autopilots, plant, planner, spares).
    pub fn status(&self, node: &Node<ipc::Service>) -> Result<PubSub<StatusSample>, ServiceError> {
        let (full, sn) = self.service_name("status")?;
        node.service_builder(&sn)
            .publish_subscribe::<StatusSample>()
            .max_publishers(self.n + SPARE_PORTS)
            .max_subscribers(SPARE_PORTS)
            .max_nodes(self.nodes())
            .subscriber_max_buffer_size(2 * self.n + SPARE_PORTS)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| ServiceError::Open {
                service: full,
                reason: format!("{e:?}"),
            })
    }
}

/// Why a plan could not be published or received.
#[derive(Debug)]
pub enum PlanServiceError {
    /// Setting up the service or a port failed.
    Service(ServiceError),
    /// Loaning or sending the sample failed.
    Send { reason: String },
    /// Receiving failed.
    Receive { reason: String },
    /// The received rows are not a valid plan.
    Sample(PlanSampleError),
    /// No plan arrived within the timeout.
    Timeout { service: String, waited: Duration },
    /// The plan has a different airframe count than the run.
    AirframeCount { plan: usize, run: usize },
    /// The wait was interrupted by a termination request.
    Interrupted,
}

impl std::fmt::Display for PlanServiceError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Service(e) => write!(f, "{e}"),
            Self::Send { reason } => write!(f, "plan: send failed: {reason}"),
            Self::Receive { reason } => write!(f, "plan: receive failed: {reason}"),
            Self::Sample(e) => write!(f, "{e}"),
            Self::Timeout { service, waited } => {
                write!(
                    f,
                    "no plan on `{service}` after {:.1} s (is the planner publishing with this prefix?)",
                    waited.as_secs_f64()
                )
            }
            Self::AirframeCount { plan, run } => {
                write!(f, "the plan has {plan} airframes but the run was started for {run}")
            }
            Self::Interrupted => write!(f, "interrupted while waiting for the plan"),
        }
    }
}

impl std::error::Error for PlanServiceError {}

impl From<ServiceError> for PlanServiceError {
    fn from(e: ServiceError) -> Self {
        Self::Service(e)
    }
}

/// The planner's side of the plan service: publishes a plan once and keeps it available.
///
/// iceoryx2 delivers a history sample to a subscriber that connects later only when the publisher
/// updates its connections, and the sample lives in the publisher's memory. So the publisher must stay
/// alive and call [`PlanPublisher::serve_once`] periodically for late subscribers to get the plan; the
/// planner process therefore stays up, serving the plan, until it is asked to stop (SIGINT/SIGTERM).
pub struct PlanPublisher {
    _service: PlanService,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, [PlanRow], PlanHeader>,
    seq: u64,
}

impl PlanPublisher {
    /// Opens (or creates) the plan service of `services` on `node`.
    pub fn new(node: &Node<ipc::Service>, services: &StackServices) -> Result<Self, PlanServiceError> {
        let service = services.plan(node)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(1)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .max_loaned_samples(1)
            .create()
            .map_err(|e| ServiceError::Port {
                service: services.name("plan"),
                reason: format!("{e:?}"),
            })?;
        Ok(Self {
            _service: service,
            publisher,
            seq: 0,
        })
    }

    /// Publishes `plan` (it becomes the history sample) and returns its sequence number.
    pub fn publish(&mut self, plan: &Plan) -> Result<u64, PlanServiceError> {
        let (mut header, rows) = plan_to_rows(plan);
        debug_assert_eq!(rows.len(), plan_row_count(plan));
        header.seq = self.seq;
        let mut sample = self
            .publisher
            .loan_slice_uninit(rows.len())
            .map_err(|e| PlanServiceError::Send {
                reason: format!("{e:?}"),
            })?;
        header.t_publish_ns = crate::clock::monotonic_ns();
        *sample.user_header_mut() = header;
        let sample = sample.write_from_slice(&rows);
        sample.send().map_err(|e| PlanServiceError::Send {
            reason: format!("{e:?}"),
        })?;
        self.seq += 1;
        Ok(header.seq)
    }

    /// Delivers the history sample to subscribers that connected since the last call.
    pub fn serve_once(&self) {
        let _ = self.publisher.update_connections();
    }
}

/// Publishes `plan` on the run's plan service with history and serves it to late subscribers until
/// `stop` says so (SIGINT/SIGTERM in the processes). iceoryx2 hands the history sample to a subscriber
/// that connects later only while the publisher lives and updates its connections, so whoever
/// publishes a plan stays up: `planner solve --publish` after a solve, `plan-serve` for a plan file.
/// `who` names the process in its one message.
pub fn serve_plan(prefix: &str, plan: &Plan, who: &str, stop: &dyn Fn() -> bool) -> Result<(), PlanServiceError> {
    let svc = StackServices::new(prefix, plan.trajectories.len())?;
    let node = create_node(&planner_node_name(prefix))?;
    let mut publisher = PlanPublisher::new(&node, &svc)?;
    publisher.publish(plan)?;
    eprintln!(
        "{who}: plan published on {}; serving it until SIGINT/SIGTERM",
        svc.name("plan")
    );
    while !stop() {
        publisher.serve_once();
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// Waits up to `timeout` for the plan of `services` (checking `stop` between polls every 5 ms) and
/// validates it against the run's airframe count.
pub fn receive_plan(
    node: &Node<ipc::Service>,
    services: &StackServices,
    timeout: Duration,
    stop: &dyn Fn() -> bool,
) -> Result<(PlanHeader, Plan), PlanServiceError> {
    let service = services.plan(node)?;
    let subscriber = service.subscriber_builder().create().map_err(|e| ServiceError::Port {
        service: services.name("plan"),
        reason: format!("{e:?}"),
    })?;
    let start = Instant::now();
    loop {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                let header = *sample.user_header();
                let plan = plan_from_rows(&header, sample.payload()).map_err(PlanServiceError::Sample)?;
                if plan.trajectories.len() != services.n_airframes() {
                    return Err(PlanServiceError::AirframeCount {
                        plan: plan.trajectories.len(),
                        run: services.n_airframes(),
                    });
                }
                return Ok((header, plan));
            }
            Ok(None) => {}
            Err(e) => {
                return Err(PlanServiceError::Receive {
                    reason: format!("{e:?}"),
                })
            }
        }
        if stop() {
            return Err(PlanServiceError::Interrupted);
        }
        if start.elapsed() >= timeout {
            return Err(PlanServiceError::Timeout {
                service: services.name("plan"),
                waited: start.elapsed(),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::samples::tests_support::test_plan;

    fn unique_prefix(tag: &str) -> String {
        format!("t{}-{tag}", std::process::id())
    }

    #[test]
    fn a_live_service_and_node_are_listed_and_gone_after_the_drop() {
        let p = unique_prefix("reg");
        assert_eq!(registered(&p), (vec![], vec![]));
        let svc = StackServices::new(&p, 2).unwrap();
        let node = create_node(&plant_node_name(&p)).unwrap();
        let st = svc.status(&node).unwrap();
        let (s, n) = registered(&p);
        assert_eq!(s, vec![format!("heli/{p}/status")]);
        assert_eq!(n, vec![plant_node_name(&p)]);
        drop(st);
        drop(node);
        assert_eq!(registered(&p), (vec![], vec![]));
    }

    #[test]
    fn prefixes_and_counts_are_validated() {
        assert!(validate_prefix("run-20261212_1").is_ok());
        assert_eq!(
            validate_prefix("a/b"),
            Err(ServiceError::BadPrefix { prefix: "a/b".into() })
        );
        assert!(validate_prefix("").is_err());
        assert!(validate_prefix(&"x".repeat(MAX_PREFIX_LEN + 1)).is_err());
        assert_eq!(
            StackServices::new("p", 0).unwrap_err(),
            ServiceError::BadAirframeCount { n: 0 }
        );
        assert!(StackServices::new("p", MAX_AIRFRAMES + 1).is_err());
        let s = StackServices::new("p", 3).unwrap();
        assert_eq!(s.name("af2/state"), "heli/p/af2/state");
    }

    /// With N = 12 airframes the state service takes 12 autopilot subscribers (the default limit is 8),
    /// and the 13th port beyond N + SPARE_PORTS is refused.
    #[test]
    fn limits_grow_with_the_airframe_count() {
        let n = 12;
        let s = StackServices::new(&unique_prefix("limits"), n).unwrap();
        let node = create_node(&format!("{}.test", s.prefix())).unwrap();
        let svc = s.state(&node, 0).unwrap();
        let subs: Vec<_> = (0..n + SPARE_PORTS)
            .map(|_| svc.subscriber_builder().create().unwrap())
            .collect();
        assert!(
            svc.subscriber_builder().create().is_err(),
            "limit must be N + SPARE_PORTS"
        );
        drop(subs);
        let ev = s.command_ready(&node).unwrap();
        let notifiers: Vec<_> = (0..n).map(|_| ev.notifier_builder().create().unwrap()).collect();
        assert_eq!(notifiers.len(), n);
        let st = s.status(&node).unwrap();
        let pubs: Vec<_> = (0..n + 2).map(|_| st.publisher_builder().create().unwrap()).collect();
        assert_eq!(pubs.len(), n + 2);
        assert!(matches!(s.state(&node, n), Err(ServiceError::BadAirframe { .. })));
    }

    /// A subscriber that connects after the plan was sent still receives it, unchanged.
    #[test]
    fn late_subscriber_gets_the_plan() {
        let plan = test_plan(4, 10);
        let s = StackServices::new(&unique_prefix("plan"), 4).unwrap();
        let pnode = create_node(&format!("{}.planner", s.prefix())).unwrap();
        let mut publisher = PlanPublisher::new(&pnode, &s).unwrap();
        assert_eq!(publisher.publish(&plan).unwrap(), 0);
        let s2 = s.clone();
        let handle = std::thread::spawn(move || {
            let node = create_node(&format!("{}.reader", s2.prefix())).unwrap();
            receive_plan(&node, &s2, Duration::from_secs(10), &|| false).map(|(h, p)| (h.seq, p))
        });
        while !handle.is_finished() {
            publisher.serve_once();
            std::thread::sleep(Duration::from_millis(2));
        }
        let (seq, got) = handle.join().unwrap().unwrap();
        assert_eq!(seq, 0);
        assert_eq!(got, plan);

        // A run started for another airframe count refuses the plan.
        let s3 = StackServices::new(s.prefix(), 4).unwrap();
        let wrong = StackServices { n: 3, ..s3 };
        let h = std::thread::spawn(move || {
            let node = create_node(&format!("{}.reader3", wrong.prefix())).unwrap();
            receive_plan(&node, &wrong, Duration::from_secs(10), &|| false)
        });
        while !h.is_finished() {
            publisher.serve_once();
            std::thread::sleep(Duration::from_millis(2));
        }
        assert!(matches!(
            h.join().unwrap(),
            Err(PlanServiceError::AirframeCount { plan: 4, run: 3 })
        ));
    }

    #[test]
    fn missing_plan_times_out_with_the_service_name() {
        let s = StackServices::new(&unique_prefix("noplan"), 2).unwrap();
        let node = create_node(&format!("{}.reader", s.prefix())).unwrap();
        let e = receive_plan(&node, &s, Duration::from_millis(30), &|| false).unwrap_err();
        assert!(
            e.to_string().contains("heli/") && e.to_string().contains("/plan"),
            "{e}"
        );
        let e = receive_plan(&node, &s, Duration::from_secs(30), &|| true).unwrap_err();
        assert!(matches!(e, PlanServiceError::Interrupted));
    }

    #[test]
    fn node_liveness_sees_own_node_and_absent_ones() {
        let p = unique_prefix("live");
        let _node = create_node(&autopilot_node_name(&p, 0)).unwrap();
        let l = node_liveness(&[autopilot_node_name(&p, 0), autopilot_node_name(&p, 1)]);
        assert_eq!(l, vec![NodeLiveness::Alive, NodeLiveness::Absent]);
    }
}
