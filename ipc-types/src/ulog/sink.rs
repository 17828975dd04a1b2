//! [`ULogSink`]: a [`RecordSink`] writing one airframe's flight records as a ULog file.
//!
//! The file: header, flag bits, the formats of [`Topic::ALL`], info messages (`sys_name`, `ver_sw`,
//! `airframe`, `scenario`, `gains_preset`, `time_source`), parameters (`MAV_TYPE` = 4 and the
//! autopilot's), the subscriptions, then per record its topics' data messages, a sync message every
//! second of plant time, a dropout ('O') and a warning string where the writer lost records, and on
//! close a logged string [`CLOSE_MESSAGE`]. The record writer flushes after every poll, so a crash
//! leaves the file readable up to that flush (a reader drops a message cut at the end).
//!
//! Timestamps are plant time (µs), the same in lock-step and real time, so lock-step logs are
//! byte-identical run to run. A record whose plant time is not after the last one written (a stale
//! state acted on again) or is not finite is skipped, since ULog timestamps must increase per
//! subscription; the skips are counted in the close message and the first one logged.

use super::encode;
use super::params::{self, ParamValue, ULogParam};
use super::topics::{Rate, Topic};
use crate::record::FlightRecord;
use crate::writer::RecordSink;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Start of the logged string a sink writes when it closes the file (a reader tells a complete log
/// from one cut at a message boundary by it).
pub const CLOSE_MESSAGE: &str = "log closed:";
/// Info value of `time_source`.
pub const TIME_SOURCE: &str = "plant time";
/// Plant time between sync messages (µs).
const SYNC_EVERY_US: u64 = 1_000_000;

/// What a flight log says about itself.
#[derive(Debug, Clone, PartialEq)]
pub struct ULogMeta {
    /// `sys_name` (e.g. `heli-formation`).
    pub sys_name: String,
    /// `ver_sw`: the git revision the binary was built from.
    pub ver_sw: String,
    /// Airframe index (info `airframe`).
    pub airframe: u32,
    /// The scenario or plan flown (info `scenario`).
    pub scenario: String,
    /// The gains preset (info `gains_preset`).
    pub gains_preset: String,
    /// Parameters: gains, rates, limits. Must hold [`params::INNER_HZ`], [`params::OUTER_HZ`] and
    /// [`params::LIMITS_RAD`] (which [`params::params_of`] of an `AutopilotConfig` gives); must not
    /// hold `MAV_TYPE` (the sink writes it).
    pub params: Vec<ULogParam>,
}

/// Why a ULog file could not be created or written.
#[derive(Debug)]
pub enum ULogError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A parameter the sink needs is missing or has the wrong type or value.
    Param {
        path: PathBuf,
        name: String,
        reason: String,
    },
    /// A parameter or info name or value that ULog cannot hold.
    Name {
        path: PathBuf,
        name: String,
    },
}

impl std::fmt::Display for ULogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Param { path, name, reason } => write!(f, "{}: parameter {name}: {reason}", path.display()),
            Self::Name { path, name } => write!(
                f,
                "{}: `{name}` is not a ULog name (a-zA-Z0-9_-/, 1-200 characters) or its value is too long",
                path.display()
            ),
        }
    }
}

impl std::error::Error for ULogError {}

/// One airframe's ULog file.
pub struct ULogSink {
    out: std::io::BufWriter<std::fs::File>,
    path: PathBuf,
    buf: Vec<u8>,
    limits_rad: [f64; 4],
    inner_period_us: u64,
    outer_period_us: u64,
    last_t_us: Option<u64>,
    last_outer_slot: Option<u64>,
    next_sync_us: u64,
    written: u64,
    lost: u64,
    dropouts: u64,
    skipped: u64,
    closed: bool,
}

impl ULogSink {
    /// Creates `path` and writes the definitions and subscriptions (flushed, so even a log with no
    /// data is readable).
    pub fn create(path: &Path, meta: &ULogMeta) -> Result<Self, ULogError> {
        let p = path.to_path_buf();
        let param = |name: &str, reason: String| ULogError::Param {
            path: p.clone(),
            name: name.into(),
            reason,
        };
        let find = |name: &str| meta.params.iter().find(|x| x.name == name).map(|x| x.value);
        let hz = |name: &str| match find(name) {
            Some(ParamValue::Int32(v)) if v > 0 => Ok(v as u64),
            Some(v) => Err(param(name, format!("{v:?} is not a positive int32"))),
            None => Err(param(name, "missing (the sink needs the loop rates)".into())),
        };
        let (inner_hz, outer_hz) = (hz(params::INNER_HZ)?, hz(params::OUTER_HZ)?);
        if outer_hz > inner_hz || 1_000_000 % inner_hz != 0 || 1_000_000 % outer_hz != 0 {
            return Err(param(
                params::OUTER_HZ,
                format!("rates {inner_hz}/{outer_hz} Hz: need outer <= inner, both dividing 1 MHz"),
            ));
        }
        let mut limits_rad = [0.0; 4];
        for (k, name) in params::LIMITS_RAD.iter().enumerate() {
            limits_rad[k] = match find(name) {
                Some(ParamValue::Float(v)) if v > 0.0 && v.is_finite() => v as f64,
                Some(v) => return Err(param(name, format!("{v:?} is not a positive float"))),
                None => return Err(param(name, "missing (the sink needs the actuator limits)".into())),
            };
        }
        let mut seen = std::collections::BTreeSet::new();
        for q in &meta.params {
            if !params::valid_name(&q.name) {
                return Err(ULogError::Name {
                    path: p.clone(),
                    name: q.name.clone(),
                });
            }
            if q.name == params::MAV_TYPE || !seen.insert(q.name.as_str()) {
                return Err(param(&q.name, "given twice (MAV_TYPE is the sink's own)".into()));
            }
        }
        let strings = [
            ("sys_name", meta.sys_name.as_str()),
            ("ver_sw", meta.ver_sw.as_str()),
            ("scenario", meta.scenario.as_str()),
            ("gains_preset", meta.gains_preset.as_str()),
            ("time_source", TIME_SOURCE),
        ];
        for (name, value) in strings {
            if value.len() > 1000 {
                return Err(ULogError::Name {
                    path: p.clone(),
                    name: name.into(),
                });
            }
        }

        let io = |source| ULogError::Io {
            path: p.clone(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut out = std::io::BufWriter::with_capacity(64 * 1024, file);
        let mut b = Vec::with_capacity(8 * 1024);
        b.extend_from_slice(&encode::header(0));
        encode::flag_bits(&mut b);
        for t in Topic::ALL {
            encode::format(&mut b, &t.format());
        }
        for (name, value) in strings {
            encode::info_str(&mut b, name, value);
        }
        encode::info_u32(&mut b, "airframe", meta.airframe);
        encode::param_i32(&mut b, params::MAV_TYPE, params::MAV_TYPE_HELICOPTER);
        for q in &meta.params {
            match q.value {
                ParamValue::Int32(v) => encode::param_i32(&mut b, &q.name, v),
                ParamValue::Float(v) => encode::param_f32(&mut b, &q.name, v),
            }
        }
        for (id, t) in Topic::ALL.iter().enumerate() {
            encode::subscription(&mut b, id as u16, t.name());
        }
        encode::logged(
            &mut b,
            encode::Level::Info,
            0,
            &format!(
                "log started: airframe {}, {} Hz inner / {} Hz outer topics",
                meta.airframe, inner_hz, outer_hz
            ),
        );
        out.write_all(&b).and_then(|_| out.flush()).map_err(io)?;
        b.clear();
        Ok(Self {
            out,
            path: p,
            buf: b,
            limits_rad,
            inner_period_us: 1_000_000 / inner_hz,
            outer_period_us: 1_000_000 / outer_hz,
            last_t_us: None,
            last_outer_slot: None,
            next_sync_us: 0,
            written: 0,
            lost: 0,
            dropouts: 0,
            skipped: 0,
            closed: false,
        })
    }

    /// Writes the close message and flushes. [`Drop`] does the same (ignoring errors) for a sink
    /// dropped by its writer thread.
    pub fn close(mut self) -> std::io::Result<()> {
        self.finish()
    }

    fn finish(&mut self) -> std::io::Result<()> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        self.buf.clear();
        let text = format!(
            "{CLOSE_MESSAGE} {} records, {} lost in {} dropouts, {} skipped (time not increasing)",
            self.written, self.lost, self.dropouts, self.skipped
        );
        encode::logged(&mut self.buf, encode::Level::Info, self.last_t_us.unwrap_or(0), &text);
        self.out.write_all(&self.buf)?;
        self.out.flush()
    }
}

/// Plant time `t_s` as µs, or `None` if not finite or negative.
fn micros(t_s: f64) -> Option<u64> {
    (t_s.is_finite() && t_s >= 0.0).then(|| (t_s * 1e6).round() as u64)
}

impl RecordSink for ULogSink {
    fn record(&mut self, r: &FlightRecord) -> std::io::Result<()> {
        let t_us = match micros(r.t_s) {
            Some(t) if self.last_t_us.is_none_or(|last| t > last) => t,
            _ => {
                self.skipped += 1;
                if self.skipped == 1 {
                    self.buf.clear();
                    let text = format!(
                        "record skipped: plant time {} s is not after the last logged (further skips counted at close)",
                        r.t_s
                    );
                    encode::logged(&mut self.buf, encode::Level::Notice, self.last_t_us.unwrap_or(0), &text);
                    self.out.write_all(&self.buf)?;
                }
                return Ok(());
            }
        };
        self.buf.clear();
        if t_us >= self.next_sync_us {
            encode::sync(&mut self.buf);
            self.next_sync_us = t_us + SYNC_EVERY_US;
        }
        // The outer period a record falls in (half an inner period of slack for rounding).
        let slot = (t_us + self.inner_period_us / 2) / self.outer_period_us;
        let outer = self.last_outer_slot != Some(slot);
        for (id, t) in Topic::ALL.iter().enumerate() {
            if t.rate() == Rate::Outer && !outer {
                continue;
            }
            let at = encode::begin_data(&mut self.buf, id as u16);
            t.encode(r, t_us, &self.limits_rad, &mut self.buf);
            encode::end_data(&mut self.buf, at);
        }
        if outer {
            self.last_outer_slot = Some(slot);
        }
        self.last_t_us = Some(t_us);
        self.written += 1;
        self.out.write_all(&self.buf)
    }

    /// An 'O' message with the gap's duration (ms; several if above 65535 ms) and a warning string.
    fn dropout(&mut self, lost: u64, since: Option<&FlightRecord>, next: &FlightRecord) -> std::io::Result<()> {
        let dt_s = self.inner_period_us as f64 * 1e-6;
        let gap_s = match since.map(|s| next.t_s - s.t_s - dt_s) {
            Some(g) if g.is_finite() && g >= 0.0 => g,
            _ => lost as f64 * dt_s,
        };
        let mut ms = ((gap_s * 1e3 - 1e-9).ceil() as u64).max(1);
        self.buf.clear();
        while ms > 0 {
            let d = ms.min(u16::MAX as u64);
            encode::dropout(&mut self.buf, d as u16);
            ms -= d;
        }
        let text = format!(
            "dropout: {lost} records lost before plant time {:.6} s ({:.3} s of data)",
            next.t_s, gap_s
        );
        let ts = micros(next.t_s).or(self.last_t_us).unwrap_or(0);
        encode::logged(&mut self.buf, encode::Level::Warning, ts, &text);
        self.lost += lost;
        self.dropouts += 1;
        self.out.write_all(&self.buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }

    fn path(&self) -> &Path {
        &self.path
    }

    /// Leaves the file without the close message: a reader sees it cut where the write failed.
    fn abandon(&mut self) {
        self.closed = true;
    }
}

impl Drop for ULogSink {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ulog::read::{LogEnd, ULogFile, ULogReadError};

    fn meta() -> ULogMeta {
        let mut params = vec![
            ULogParam::int(params::INNER_HZ, 1000),
            ULogParam::int(params::OUTER_HZ, 250),
            ULogParam::float("GAINS_OUTER_K1V", 0.3),
        ];
        for (k, n) in params::LIMITS_RAD.iter().enumerate() {
            params.push(ULogParam::float(n, [0.15, 0.15, 0.15, 0.3][k]));
        }
        ULogMeta {
            sys_name: "heli-formation".into(),
            ver_sw: "abc1234".into(),
            airframe: 2,
            scenario: "test".into(),
            gains_preset: "extended".into(),
            params,
        }
    }

    fn rec(k: u64) -> FlightRecord {
        let t = k as f64 * 1e-3;
        FlightRecord {
            t_s: t,
            step_index: k,
            p_ned_m: [t, 2.0 * t, -t],
            ref_p_ned_m: [t + 1e-4, 2.0 * t, -t],
            theta_rad: [0.01, -0.02, 0.5],
            theta_d_rad: [0.0, 0.0, 0.5],
            u_cmd_rad: [0.075, -0.15, 0.0, 0.3],
            ..FlightRecord::default()
        }
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("ulog-sink-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_abandoned_log_is_left_unclosed() {
        let d = dir("abandon");
        let p = d.join("ap2.ulg");
        let mut s = ULogSink::create(&p, &meta()).unwrap();
        for k in 0..10 {
            s.record(&rec(k)).unwrap();
        }
        s.flush().unwrap();
        s.abandon();
        drop(s);
        let log = ULogFile::read(&p).unwrap();
        assert_eq!(log.end, LogEnd::Unclosed, "a failed log must not read as complete");
        assert_eq!(log.topic("vehicle_attitude").unwrap().len(), 10);
    }

    #[test]
    fn records_read_back_at_their_rates_with_info_and_parameters() {
        let d = dir("rates");
        let p = d.join("ap2.ulg");
        let mut s = ULogSink::create(&p, &meta()).unwrap();
        for k in 0..1001 {
            s.record(&rec(k)).unwrap();
        }
        s.record(&rec(1000)).unwrap(); // a repeated time is skipped
        s.close().unwrap();
        let log = ULogFile::read(&p).unwrap();
        assert_eq!(log.end, LogEnd::Closed);
        assert_eq!(log.info_str("sys_name"), Some("heli-formation"));
        assert_eq!(log.info_str("ver_sw"), Some("abc1234"));
        assert_eq!(log.info.get("airframe"), Some(&crate::ulog::read::InfoValue::U32(2)));
        assert_eq!(log.params.get("MAV_TYPE"), Some(&ParamValue::Int32(4)));
        assert_eq!(log.params.get("GAINS_OUTER_K1V"), Some(&ParamValue::Float(0.3)));
        for t in Topic::ALL {
            let want = match t.rate() {
                Rate::Inner => 1001,
                Rate::Outer => 251, // t = 0, 4, ..., 1000 ms
            };
            assert_eq!(log.topic(t.name()).unwrap().len(), want, "{}", t.name());
        }
        let att = log.topic("vehicle_attitude").unwrap();
        assert_eq!(att.timestamp_us[1], 1000);
        let q = super::super::topics::quaternion(&[0.01, -0.02, 0.5]);
        assert_eq!(att.field("q[0]").unwrap()[5], q[0] as f32 as f64);
        assert_eq!(att.field("q[3]").unwrap()[5], q[3] as f32 as f64);
        let pos = log.topic("vehicle_local_position").unwrap();
        assert_eq!(pos.timestamp_us[..3], [0, 4000, 8000]);
        assert_eq!(pos.field("y").unwrap()[2], 0.016f32 as f64);
        assert_eq!(pos.field("xy_valid").unwrap()[2], 1.0);
        let e = log.topic("tracking_error").unwrap();
        assert!((e.field("e_p_norm_m").unwrap()[100] - 1e-4).abs() < 1e-9);
        let servos = log.topic("actuator_servos").unwrap();
        // Normalised by the limits as the parameters hold them (float).
        assert_eq!(
            servos.field("control[0]").unwrap()[0],
            (0.075 / 0.15f32 as f64) as f32 as f64
        );
        assert_eq!(
            servos.field("control[1]").unwrap()[0],
            (-0.15 / 0.15f32 as f64) as f32 as f64
        );
        assert!((servos.field("control[3]").unwrap()[0] - 1.0).abs() < 1e-6);
        assert!(servos.field("control[7]").unwrap()[0].is_nan());
        let last = log.messages.last().unwrap();
        assert!(
            last.text.contains("1001 records") && last.text.contains("1 skipped"),
            "{}",
            last.text
        );
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn a_dropout_is_an_o_message_with_the_gap_and_a_warning() {
        let d = dir("dropout");
        let p = d.join("ap0.ulg");
        let mut s = ULogSink::create(&p, &meta()).unwrap();
        for k in 0..10 {
            s.record(&rec(k)).unwrap();
        }
        // Records 10..=19 lost: 10 ms of data between t = 9 ms and t = 20 ms.
        s.dropout(10, Some(&rec(9)), &rec(20)).unwrap();
        s.record(&rec(20)).unwrap();
        s.dropout(70_000, None, &rec(100_000)).unwrap();
        s.record(&rec(100_000)).unwrap();
        drop(s);
        let log = ULogFile::read(&p).unwrap();
        assert_eq!(log.end, LogEnd::Closed, "dropping the sink closes it");
        assert_eq!(log.dropouts_ms, [10, 65535, (70_000u32 - 65535) as u16]);
        assert!(log
            .messages
            .iter()
            .any(|m| m.level == b'4' && m.text.contains("10 records lost")));
        std::fs::remove_dir_all(&d).ok();
    }

    /// A log cut anywhere is read up to the cut (nothing when cut inside the definitions); a file
    /// too short for the header or not ULog at all is an error naming the file.
    #[test]
    fn a_cut_log_is_read_up_to_the_cut() {
        let d = dir("cut");
        let p = d.join("ap0.ulg");
        let mut s = ULogSink::create(&p, &meta()).unwrap();
        let defs = std::fs::metadata(&p).unwrap().len() as usize;
        for k in 0..200 {
            s.record(&rec(k)).unwrap();
        }
        s.close().unwrap();
        let full = std::fs::read(&p).unwrap();
        let whole = ULogFile::read(&p).unwrap();
        let cut = d.join("cut.ulg");
        let mut prev = 0;
        for at in [
            defs,
            defs + 1,
            defs + 40,
            full.len() / 3,
            full.len() / 2 + 7,
            full.len() - 1,
        ] {
            std::fs::write(&cut, &full[..at]).unwrap();
            let log = ULogFile::read(&cut).unwrap();
            assert!(
                matches!(log.end, LogEnd::Truncated | LogEnd::Unclosed),
                "cut at {at}: {:?}",
                log.end
            );
            let n = log.topic("vehicle_attitude").map_or(0, |t| t.len());
            assert!(n >= prev && n <= 200, "cut at {at}: {n} samples");
            prev = n;
            if let Some(t) = log.topic("vehicle_attitude") {
                let w = whole.topic("vehicle_attitude").unwrap();
                assert_eq!(t.timestamp_us[..], w.timestamp_us[..n], "the prefix is the whole log's");
            }
        }
        assert!(prev >= 199);
        std::fs::write(&cut, &full[..defs / 2]).unwrap();
        let log = ULogFile::read(&cut).unwrap();
        assert_eq!((log.end, log.topics.len()), (LogEnd::Truncated, 0));
        std::fs::write(&cut, &full[..10]).unwrap();
        let e = ULogFile::read(&cut).unwrap_err();
        assert!(
            matches!(e, ULogReadError::Broken { .. }) && e.to_string().contains("header"),
            "{e}"
        );
        std::fs::write(&cut, b"t_s,n_m\n0,1\n").unwrap();
        let e = ULogFile::read(&cut).unwrap_err().to_string();
        assert!(e.contains("cut.ulg") && e.contains("not a ULog file"), "{e}");
        let e = ULogFile::read(&d.join("missing.ulg")).unwrap_err().to_string();
        assert!(e.contains("missing.ulg"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }

    #[test]
    fn missing_or_bad_parameters_are_refused_by_name() {
        let d = dir("params");
        let p = d.join("x.ulg");
        let mut m = meta();
        m.params.retain(|q| q.name != params::OUTER_HZ);
        let e = ULogSink::create(&p, &m).err().unwrap().to_string();
        assert!(e.contains("RATES_OUTER_HZ") && e.contains("missing"), "{e}");
        let mut m = meta();
        m.params.push(ULogParam::int("MAV_TYPE", 2));
        assert!(ULogSink::create(&p, &m).is_err());
        let mut m = meta();
        m.params.push(ULogParam::float("gains.k1", 1.0));
        let e = ULogSink::create(&p, &m).err().unwrap().to_string();
        assert!(e.contains("gains.k1"), "{e}");
        let e = ULogSink::create(Path::new("/nonexistent-dir/a.ulg"), &meta())
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("/nonexistent-dir/a.ulg"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}
