//! [`Telemetry`]: where the plant runtime's records, events and timing go. In the process: lock-free
//! rings to non-real-time threads ([`RingTelemetry`]); in tests: vectors.

use ipc_types::latency::{MetricId, Recorder};
use ipc_types::record::FlightRecord;
use ipc_types::summary::{DeadAutopilot, SourceChange};
use ipc_types::writer::RecordTx;

/// Something the plant side noticed, for the people watching the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantEvent {
    /// An autopilot was declared dead.
    Dead(DeadAutopilot),
    /// What the plant applies to an airframe changed (fresh, held, trim).
    Source(SourceChange),
}

/// The runtime's outputs. Implementations called from the real-time loop must not allocate, lock or
/// block.
pub trait Telemetry {
    /// One airframe's flight record (every `record_every` steps).
    fn record(&mut self, r: &FlightRecord);
    /// An event (also kept in the summary).
    fn event(&mut self, e: &PlantEvent);
    /// A latency measurement (`count` occurrences of `value_ns`).
    fn metric(&mut self, m: MetricId, value_ns: u64, count: u32);
}

/// The process's telemetry: every output optional, each a wait-free push into a preallocated ring.
#[derive(Default)]
pub struct RingTelemetry {
    pub records: Option<RecordTx>,
    pub events: Option<rtrb::Producer<PlantEvent>>,
    pub latency: Option<Recorder>,
    /// Events dropped because their ring was full.
    pub events_dropped: u64,
}

impl Telemetry for RingTelemetry {
    fn record(&mut self, r: &FlightRecord) {
        if let Some(t) = &mut self.records {
            t.push(*r);
        }
    }

    fn event(&mut self, e: &PlantEvent) {
        if let Some(t) = &mut self.events {
            if t.push(*e).is_err() {
                self.events_dropped += 1;
            }
        }
    }

    fn metric(&mut self, m: MetricId, value_ns: u64, count: u32) {
        if let Some(r) = &mut self.latency {
            r.record_n(m, value_ns, count);
        }
    }
}
