//! ULog messages as bytes (PX4's `docs/en/dev_log/ulog_file_format.md`): the file header and each
//! message the sink writes, appended to a caller's buffer. Little-endian throughout; every message is
//! `{uint16 size (without these 3 bytes), uint8 type}` and its payload.

/// File magic `"ULog"` and `01 12 35`.
pub const MAGIC: [u8; 7] = [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35];
/// Format version written in the header.
pub const VERSION: u8 = 1;
/// Payload of a sync message ('S').
pub const SYNC_MAGIC: [u8; 8] = [0x2f, 0x73, 0x13, 0x20, 0x25, 0x0c, 0xbb, 0x12];
/// Size of the file header.
pub const HEADER_LEN: usize = 16;

/// Log levels of logged strings ('L'), as the Linux kernel's (ASCII digits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    Warning,
    Notice,
    Info,
}

impl Level {
    fn byte(self) -> u8 {
        match self {
            Self::Warning => b'4',
            Self::Notice => b'5',
            Self::Info => b'6',
        }
    }
}

/// The 16-byte file header: magic, version, logging start time (µs).
pub fn header(start_us: u64) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    h[..7].copy_from_slice(&MAGIC);
    h[7] = VERSION;
    h[8..].copy_from_slice(&start_us.to_le_bytes());
    h
}

/// Starts a message of type `ty`; returns where it starts, for [`end`].
fn begin(buf: &mut Vec<u8>, ty: u8) -> usize {
    let at = buf.len();
    buf.extend_from_slice(&[0, 0, ty]);
    at
}

/// Ends the message begun at `at` by writing its size.
///
/// # Panics
/// If the payload exceeds 65535 bytes (the sink's messages are at most a few hundred: names and
/// values are checked when the sink is created).
fn end(buf: &mut [u8], at: usize) {
    let size = u16::try_from(buf.len() - at - 3).expect("a ULog message payload fits in 65535 bytes");
    buf[at..at + 2].copy_from_slice(&size.to_le_bytes());
}

/// 'B' flag bits: no compatible or incompatible feature, no appended data (40 bytes).
pub fn flag_bits(buf: &mut Vec<u8>) {
    let at = begin(buf, b'B');
    buf.extend_from_slice(&[0u8; 40]);
    end(buf, at);
}

/// 'F' format: `name:type field;type[n] field;...`.
pub fn format(buf: &mut Vec<u8>, definition: &str) {
    let at = begin(buf, b'F');
    buf.extend_from_slice(definition.as_bytes());
    end(buf, at);
}

/// 'I' information (`key` is `"type name"`, `value` its bytes) or 'P' parameter (same layout).
fn key_value(buf: &mut Vec<u8>, ty: u8, key: &str, value: &[u8]) {
    let at = begin(buf, ty);
    buf.push(u8::try_from(key.len()).expect("key length checked by the caller"));
    buf.extend_from_slice(key.as_bytes());
    buf.extend_from_slice(value);
    end(buf, at);
}

/// 'I' with a string value: key `char[len] name`.
pub fn info_str(buf: &mut Vec<u8>, name: &str, value: &str) {
    key_value(buf, b'I', &format!("char[{}] {name}", value.len()), value.as_bytes());
}

/// 'I' with a `uint32_t` value.
pub fn info_u32(buf: &mut Vec<u8>, name: &str, value: u32) {
    key_value(buf, b'I', &format!("uint32_t {name}"), &value.to_le_bytes());
}

/// 'P' parameter of type `int32_t`.
pub fn param_i32(buf: &mut Vec<u8>, name: &str, value: i32) {
    key_value(buf, b'P', &format!("int32_t {name}"), &value.to_le_bytes());
}

/// 'P' parameter of type `float`.
pub fn param_f32(buf: &mut Vec<u8>, name: &str, value: f32) {
    key_value(buf, b'P', &format!("float {name}"), &value.to_le_bytes());
}

/// 'A' subscription of format `name` as `msg_id` (instance 0).
pub fn subscription(buf: &mut Vec<u8>, msg_id: u16, name: &str) {
    let at = begin(buf, b'A');
    buf.push(0);
    buf.extend_from_slice(&msg_id.to_le_bytes());
    buf.extend_from_slice(name.as_bytes());
    end(buf, at);
}

/// Starts a 'D' data message of `msg_id`; the caller appends the payload (see [`Payload`]) and
/// calls [`end_data`].
pub fn begin_data(buf: &mut Vec<u8>, msg_id: u16) -> usize {
    let at = begin(buf, b'D');
    buf.extend_from_slice(&msg_id.to_le_bytes());
    at
}

/// Ends a data message begun with [`begin_data`].
pub fn end_data(buf: &mut [u8], at: usize) {
    end(buf, at);
}

/// 'L' logged string at `timestamp_us`.
pub fn logged(buf: &mut Vec<u8>, level: Level, timestamp_us: u64, text: &str) {
    let at = begin(buf, b'L');
    buf.push(level.byte());
    buf.extend_from_slice(&timestamp_us.to_le_bytes());
    // A message is at most 65535 bytes; ours are one line.
    buf.extend_from_slice(&text.as_bytes()[..text.len().min(1000)]);
    end(buf, at);
}

/// 'S' sync marker.
pub fn sync(buf: &mut Vec<u8>) {
    let at = begin(buf, b'S');
    buf.extend_from_slice(&SYNC_MAGIC);
    end(buf, at);
}

/// 'O' dropout of `duration_ms`.
pub fn dropout(buf: &mut Vec<u8>, duration_ms: u16) {
    let at = begin(buf, b'O');
    buf.extend_from_slice(&duration_ms.to_le_bytes());
    end(buf, at);
}

/// Appends field values of a data payload, little-endian.
pub struct Payload<'a>(pub &'a mut Vec<u8>);

impl Payload<'_> {
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn f32(&mut self, v: f64) -> &mut Self {
        self.0.extend_from_slice(&(v as f32).to_le_bytes());
        self
    }
    pub fn f32s(&mut self, v: &[f64]) -> &mut Self {
        for x in v {
            self.f32(*x);
        }
        self
    }
    pub fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    pub fn bool(&mut self, v: bool) -> &mut Self {
        self.0.push(v as u8);
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_have_the_specified_layout() {
        assert_eq!(
            header(0x0102),
            [0x55, 0x4c, 0x6f, 0x67, 0x01, 0x12, 0x35, 1, 2, 1, 0, 0, 0, 0, 0, 0]
        );
        let mut b = Vec::new();
        flag_bits(&mut b);
        assert_eq!(&b[..3], &[40, 0, b'B']);
        assert_eq!(b.len(), 43);
        b.clear();
        param_i32(&mut b, "MAV_TYPE", 4);
        // size = 1 (key_len) + 16 ("int32_t MAV_TYPE") + 4
        assert_eq!(&b[..4], &[21, 0, b'P', 16]);
        assert_eq!(&b[4..20], b"int32_t MAV_TYPE");
        assert_eq!(&b[20..], &4i32.to_le_bytes());
        b.clear();
        info_str(&mut b, "sys_name", "heli");
        assert_eq!(&b[3..4], &[16]);
        assert_eq!(&b[4..20], b"char[4] sys_name");
        assert_eq!(&b[20..], b"heli");
        b.clear();
        subscription(&mut b, 258, "x");
        assert_eq!(b, [4, 0, b'A', 0, 2, 1, b'x']);
        b.clear();
        let at = begin_data(&mut b, 3);
        Payload(&mut b).u64(7).f32(1.5).bool(true);
        end_data(&mut b, at);
        assert_eq!(&b[..5], &[15, 0, b'D', 3, 0]);
        assert_eq!(&b[5..13], &7u64.to_le_bytes());
        assert_eq!(&b[13..17], &1.5f32.to_le_bytes());
        assert_eq!(b[17], 1);
        b.clear();
        logged(&mut b, Level::Warning, 9, "hi");
        assert_eq!(b, [11, 0, b'L', b'4', 9, 0, 0, 0, 0, 0, 0, 0, b'h', b'i']);
        b.clear();
        dropout(&mut b, 300);
        assert_eq!(b, [2, 0, b'O', 44, 1]);
        b.clear();
        sync(&mut b);
        assert_eq!(&b[..3], &[8, 0, b'S']);
        assert_eq!(&b[3..], &SYNC_MAGIC);
    }
}
