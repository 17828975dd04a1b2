//! Reading a ULog file back, on PX4's `px4-ulog` crate (which keeps the valid prefix of a cut log
//! and says how the data ended): every topic as columns of f64, info, parameters, dropouts and
//! logged strings, and how the file ends (closed by our sink, cut mid-message, or ending on a
//! message boundary without the close message).

use super::encode;
use super::params::ParamValue;
use super::sink::CLOSE_MESSAGE;
use px4_ulog::stream_parser::model::{Completeness, FlattenedFieldType};
use px4_ulog::stream_parser::{Message, ParameterMessage, SimpleCallbackResult};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One topic's samples: timestamps and each field (arrays as `name[i]`) as f64.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TopicSeries {
    pub timestamp_us: Vec<u64>,
    pub fields: BTreeMap<String, Vec<f64>>,
}

impl TopicSeries {
    /// Field `name`, if the topic has it.
    pub fn field(&self, name: &str) -> Option<&[f64]> {
        self.fields.get(name).map(|v| v.as_slice())
    }
    pub fn len(&self) -> usize {
        self.timestamp_us.len()
    }
    pub fn is_empty(&self) -> bool {
        self.timestamp_us.is_empty()
    }
}

/// An info value.
#[derive(Debug, Clone, PartialEq)]
pub enum InfoValue {
    Str(String),
    U32(u32),
    I32(i32),
    /// Any other type, as its bytes.
    Raw(Vec<u8>),
}

impl InfoValue {
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Self::Str(s) => Some(s),
            _ => None,
        }
    }
}

/// A logged string ('L' or 'C').
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedString {
    /// `'0'` (emergency) .. `'7'` (debug).
    pub level: u8,
    pub timestamp_us: u64,
    pub text: String,
}

/// How a log ends.
#[derive(Debug, Clone, PartialEq)]
pub enum LogEnd {
    /// On a message boundary after our sink's close message: complete.
    Closed,
    /// On a message boundary without the close message: the writer stopped (or the file was cut)
    /// before closing, or another program wrote it.
    Unclosed,
    /// In the middle of a message (cut): the messages before it were read.
    Truncated,
    /// A message in the data section could not be parsed; what came before it was read.
    Malformed(String),
}

/// A ULog file as read.
#[derive(Debug, Clone, PartialEq)]
pub struct ULogFile {
    pub path: PathBuf,
    pub bytes: u64,
    pub info: BTreeMap<String, InfoValue>,
    pub params: BTreeMap<String, ParamValue>,
    /// Topics by name; an instance other than 0 of a topic is `name.<instance>`.
    pub topics: BTreeMap<String, TopicSeries>,
    /// Durations of the dropout messages (ms), in file order.
    pub dropouts_ms: Vec<u16>,
    pub messages: Vec<LoggedString>,
    pub end: LogEnd,
}

/// Why a file could not be read as a ULog log.
#[derive(Debug)]
pub enum ULogReadError {
    /// It cannot be opened or read.
    Io { path: PathBuf, source: std::io::Error },
    /// It is not a ULog file (no magic, too short for the header).
    Foreign { path: PathBuf, what: String },
    /// It starts like one, but its header or definitions are broken or cut (no data can follow).
    Broken { path: PathBuf, what: String },
}

impl std::fmt::Display for ULogReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Foreign { path, what } => write!(f, "{}: not a ULog file: {what}", path.display()),
            Self::Broken { path, what } => write!(f, "{}: broken ULog file: {what}", path.display()),
        }
    }
}

impl std::error::Error for ULogReadError {}

impl std::fmt::Display for LogEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Closed => write!(f, "complete (closed by the writer)"),
            Self::Unclosed => write!(
                f,
                "ends without the writer's close message (the writer stopped before closing it, or the file was cut between messages)"
            ),
            Self::Truncated => write!(f, "truncated: the file ends inside a message"),
            Self::Malformed(m) => write!(f, "malformed message in the data section: {m}"),
        }
    }
}

/// Reads field `ty` at the start of `b` as f64.
fn value(ty: &FlattenedFieldType, b: &[u8]) -> f64 {
    let a = |n: usize| -> [u8; 8] {
        let mut x = [0u8; 8];
        x[..n].copy_from_slice(&b[..n]);
        x
    };
    match ty {
        FlattenedFieldType::Int8 => b[0] as i8 as f64,
        FlattenedFieldType::UInt8 | FlattenedFieldType::Char => b[0] as f64,
        FlattenedFieldType::Bool => (b[0] != 0) as u8 as f64,
        FlattenedFieldType::Int16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        FlattenedFieldType::UInt16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        FlattenedFieldType::Int32 => i32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        FlattenedFieldType::UInt32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        FlattenedFieldType::Float => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        FlattenedFieldType::Int64 => i64::from_le_bytes(a(8)) as f64,
        FlattenedFieldType::UInt64 => u64::from_le_bytes(a(8)) as f64,
        FlattenedFieldType::Double => f64::from_le_bytes(a(8)),
    }
}

fn info_value(type_str: &str, v: &[u8]) -> InfoValue {
    match type_str {
        t if t.starts_with("char[") => InfoValue::Str(String::from_utf8_lossy(v).into_owned()),
        "uint32_t" if v.len() == 4 => InfoValue::U32(u32::from_le_bytes([v[0], v[1], v[2], v[3]])),
        "int32_t" if v.len() == 4 => InfoValue::I32(i32::from_le_bytes([v[0], v[1], v[2], v[3]])),
        _ => InfoValue::Raw(v.to_vec()),
    }
}

impl ULogFile {
    /// Reads `path`. A cut or unclosed log is read up to where it ends ([`ULogFile::end`] says how);
    /// only a file that is not ULog, or whose header or definitions are broken, is an error.
    pub fn read(path: &Path) -> Result<ULogFile, ULogReadError> {
        let p = path.to_path_buf();
        let head = {
            use std::io::Read;
            let mut f = std::fs::File::open(path).map_err(|source| ULogReadError::Io {
                path: p.clone(),
                source,
            })?;
            let mut h = Vec::with_capacity(encode::HEADER_LEN);
            f.by_ref()
                .take(encode::HEADER_LEN as u64)
                .read_to_end(&mut h)
                .map_err(|source| ULogReadError::Io {
                    path: p.clone(),
                    source,
                })?;
            h
        };
        let n = head.len().min(encode::MAGIC.len());
        if head[..n] != encode::MAGIC[..n] || head.is_empty() {
            let shown: Vec<String> = head.iter().take(8).map(|b| format!("{b:02x}")).collect();
            return Err(ULogReadError::Foreign {
                path: p,
                what: if head.is_empty() {
                    "the file is empty".into()
                } else {
                    format!(
                        "it starts with {} instead of the ULog magic 55 4c 6f 67 01 12 35",
                        shown.join(" ")
                    )
                },
            });
        }
        if head.len() < encode::HEADER_LEN {
            return Err(ULogReadError::Broken {
                path: p,
                what: format!("{} bytes, shorter than the 16-byte header", head.len()),
            });
        }
        let bytes = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
        let mut log = ULogFile {
            path: p.clone(),
            bytes,
            info: BTreeMap::new(),
            params: BTreeMap::new(),
            topics: BTreeMap::new(),
            dropouts_ms: Vec::new(),
            messages: Vec::new(),
            end: LogEnd::Unclosed,
        };
        let path_str = path.to_str().ok_or_else(|| ULogReadError::Io {
            path: p.clone(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, "path is not UTF-8"),
        })?;
        let completeness = px4_ulog::stream_parser::read_file_with_simple_callback(path_str, &mut |m: &Message| {
            match m {
                Message::Data(d) => {
                    let f = d.flattened_format;
                    let mut name = f.message_name.clone();
                    if d.multi_id.value() != 0 {
                        name = format!("{name}.{}", d.multi_id.value());
                    }
                    let s = log.topics.entry(name).or_default();
                    for field in &f.fields {
                        let off = field.offset as usize;
                        if off >= d.data.len() {
                            continue;
                        }
                        let v = &d.data[off..];
                        if field.flattened_field_name == "timestamp" {
                            let mut x = [0u8; 8];
                            x.copy_from_slice(&v[..8]);
                            s.timestamp_us.push(u64::from_le_bytes(x));
                        } else if !field.flattened_field_name.starts_with("_padding") {
                            s.fields
                                .entry(field.flattened_field_name.clone())
                                .or_default()
                                .push(value(&field.field_type, v));
                        }
                    }
                }
                Message::InfoMessage(i) => {
                    log.info.insert(i.key.to_string(), info_value(i.type_str, i.value));
                }
                Message::ParameterMessage(ParameterMessage::Float(k, v, _)) => {
                    log.params.insert(k.to_string(), ParamValue::Float(*v));
                }
                Message::ParameterMessage(ParameterMessage::Int32(k, v, _)) => {
                    log.params.insert(k.to_string(), ParamValue::Int32(*v));
                }
                Message::DropoutMessage(o) => log.dropouts_ms.push(o.duration_ms),
                Message::LoggedMessage(l) => log.messages.push(LoggedString {
                    level: l.log_level,
                    timestamp_us: l.timestamp,
                    text: l.logged_message.to_string(),
                }),
                Message::TaggedLoggedMessage(l) => log.messages.push(LoggedString {
                    level: l.log_level,
                    timestamp_us: l.timestamp,
                    text: l.logged_message.to_string(),
                }),
                _ => {}
            }
            SimpleCallbackResult::KeepReading
        })
        .map_err(|e| ULogReadError::Broken {
            path: p.clone(),
            what: e.to_string(),
        })?;
        log.end = match completeness {
            Completeness::Truncated => LogEnd::Truncated,
            Completeness::MalformedRecord(m) => LogEnd::Malformed(m),
            Completeness::Complete => {
                if log.messages.last().is_some_and(|m| m.text.starts_with(CLOSE_MESSAGE)) {
                    LogEnd::Closed
                } else {
                    LogEnd::Unclosed
                }
            }
        };
        Ok(log)
    }

    /// Topic `name`, if the log has it.
    pub fn topic(&self, name: &str) -> Option<&TopicSeries> {
        self.topics.get(name)
    }

    /// Info `name` as a string.
    pub fn info_str(&self, name: &str) -> Option<&str> {
        self.info.get(name).and_then(|v| v.as_str())
    }
}
