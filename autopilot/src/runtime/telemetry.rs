//! [`LoopTelemetry`]: where an autopilot loop's flight records and timing go. In the process:
//! lock-free rings to non-real-time threads ([`RingTelemetry`]); in tests: vectors.

use ipc_types::latency::{MetricId, Recorder};
use ipc_types::record::FlightRecord;
use ipc_types::writer::RecordTx;

/// The loop's outputs; implementations the loop calls must not allocate, lock or block.
pub trait LoopTelemetry {
    /// The record of one control step.
    fn record(&mut self, r: &FlightRecord);
    /// A latency measurement (`count` occurrences of `value_ns`).
    fn metric(&mut self, m: MetricId, value_ns: u64, count: u32);
}

/// The process's telemetry: each output optional, each a wait-free push into a preallocated ring.
#[derive(Default)]
pub struct RingTelemetry {
    pub records: Option<RecordTx>,
    pub latency: Option<Recorder>,
}

impl LoopTelemetry for RingTelemetry {
    fn record(&mut self, r: &FlightRecord) {
        if let Some(t) = &mut self.records {
            t.push(*r);
        }
    }

    fn metric(&mut self, m: MetricId, value_ns: u64, count: u32) {
        if let Some(r) = &mut self.latency {
            r.record_n(m, value_ns, count);
        }
    }
}
