//! Flight logs in PX4's ULog format, which pyulog, PlotJuggler and PX4 Flight Review open.
//!
//! * [`sink`]: [`ULogSink`], the [`crate::writer::RecordSink`] that writes one airframe's records
//!   (`ULogSink::create(path, &ULogMeta { .. })`).
//! * [`topics`]: the topics (PX4 names where PX4 has them), their fields and rates.
//! * [`params`]: parameters, and [`params_of`], a configuration's numbers as parameters.
//! * [`encode`]: the bytes of each message.
//! * [`read`]: reading a log back ([`ULogFile::read`], on the `px4-ulog` crate), with truncated,
//!   unclosed and foreign files told apart.
//!
//! The writer is our own, written against the format specification (PX4's
//! `docs/en/dev_log/ulog_file_format.md`): of the Rust ULog crates only `uf_ulog` (0.1) writes, and
//! it has no info ('I'), dropout ('O') or sync ('S') messages.

pub mod encode;
pub mod params;
pub mod read;
pub mod sink;
pub mod topics;

pub use params::{params_of, ParamValue, ULogParam};
pub use read::{LogEnd, TopicSeries, ULogFile, ULogReadError};
pub use sink::{ULogError, ULogMeta, ULogSink};
pub use topics::{Rate, Topic};
