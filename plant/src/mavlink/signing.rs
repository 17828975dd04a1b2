//! MAVLink 2 message signing (<https://mavlink.io/en/guide/message_signing.html>): a 32-byte secret key,
//! a 48-bit timestamp in 10 µs since 2015-01-01 UTC, and a SHA-256-based signature computed by
//! rust-mavlink (`MAVLinkV2MessageRaw::calculate_signature`).
//!
//! The timestamp bookkeeping is here rather than rust-mavlink's `SigningData`, which takes a mutex and
//! grows a `HashMap` per verified message: the links run in control loops that take no lock and do not
//! allocate. Replay protection keeps the last timestamp of up to [`STREAMS`] (link id, system,
//! component) streams; a stream not seen before is accepted only if its timestamp is within a minute
//! of the newest timestamp known (the specification's rule).
//!
//! The key is read from a file (32 raw bytes, or 64 hex digits with an optional newline) and never
//! printed: its `Debug` shows `SigningKey(<redacted>)`.

use super::frames::SIGNATURE_LEN;
use mavlink::MAVLinkV2MessageRaw;
use std::path::{Path, PathBuf};
use std::time::{SystemTime, UNIX_EPOCH};

/// Streams whose last timestamps are kept.
pub const STREAMS: usize = 8;
/// 2015-01-01 00:00:00 UTC in Unix seconds.
const EPOCH_2015_S: u64 = 1_420_070_400;
/// One minute in signature timestamp units (10 µs).
const ONE_MINUTE: u64 = 6_000_000;

/// A 32-byte MAVLink signing key.
#[derive(Clone, PartialEq, Eq)]
pub struct SigningKey([u8; 32]);

impl std::fmt::Debug for SigningKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SigningKey(<redacted>)")
    }
}

/// Why a key file could not be used (the message names the file, never the key).
#[derive(Debug)]
pub enum KeyError {
    Io { path: PathBuf, source: std::io::Error },
    Format { path: PathBuf, len: usize },
}

impl std::fmt::Display for KeyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Format { path, len } => write!(
                f,
                "{}: a signing key file holds 32 raw bytes or 64 hex digits; this one has {len} bytes",
                path.display()
            ),
        }
    }
}

impl std::error::Error for KeyError {}

impl SigningKey {
    /// A key from its 32 bytes.
    pub fn from_bytes(b: [u8; 32]) -> Self {
        Self(b)
    }

    /// Reads a key file: 32 raw bytes, or 64 hex digits (optionally followed by a newline).
    pub fn load(path: &Path) -> Result<Self, KeyError> {
        let data = std::fs::read(path).map_err(|source| KeyError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let format = || KeyError::Format {
            path: path.to_path_buf(),
            len: data.len(),
        };
        if data.len() == 32 {
            let mut k = [0u8; 32];
            k.copy_from_slice(&data);
            return Ok(Self(k));
        }
        let text = std::str::from_utf8(&data)
            .map_err(|_| format())?
            .trim_end_matches(['\n', '\r']);
        if text.len() != 64 || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format());
        }
        let mut k = [0u8; 32];
        for (i, byte) in k.iter_mut().enumerate() {
            *byte = u8::from_str_radix(&text[2 * i..2 * i + 2], 16).map_err(|_| format())?;
        }
        Ok(Self(k))
    }

    fn bytes(&self) -> &[u8; 32] {
        &self.0
    }
}

/// The current signature timestamp (10 µs since 2015-01-01 UTC).
pub fn now_timestamp() -> u64 {
    let us = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_micros() as u64)
        .unwrap_or(0);
    us.saturating_sub(EPOCH_2015_S * 1_000_000) / 10
}

/// What a signed link keeps: the key, its link id, the last timestamp sent, the streams seen.
#[derive(Debug, Clone)]
pub struct Signing {
    key: SigningKey,
    link_id: u8,
    last_sent: u64,
    newest_seen: u64,
    /// (link id, system, component, last timestamp); `None` = free.
    streams: [Option<(u8, u8, u8, u64)>; STREAMS],
    next_evict: usize,
}

/// Why a received frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    Unsigned,
    BadSignature,
    Replayed,
}

impl Signing {
    /// Signing with `key`; outgoing frames carry `link_id`.
    pub fn new(key: SigningKey, link_id: u8) -> Self {
        Self {
            key,
            link_id,
            last_sent: 0,
            newest_seen: 0,
            streams: [None; STREAMS],
            next_evict: 0,
        }
    }

    /// Fills in the signature of `raw`, which was serialised with the signed flag
    /// (`serialize_message_for_signing`).
    pub fn sign(&mut self, raw: &mut MAVLinkV2MessageRaw) {
        let ts = now_timestamp().max(self.last_sent + 1);
        self.last_sent = ts;
        *raw.signature_link_id_mut() = self.link_id;
        raw.signature_timestamp_bytes_mut()
            .copy_from_slice(&ts.to_le_bytes()[..6]);
        let mut sig = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut sig);
        raw.signature_value_mut().copy_from_slice(&sig);
    }

    /// Checks a received frame (its bytes as framed); on success remembers its timestamp.
    pub fn verify(&mut self, frame: &[u8]) -> Result<(), Refused> {
        if frame[2] & super::frames::IFLAG_SIGNED == 0 || frame.len() < SIGNATURE_LEN {
            return Err(Refused::Unsigned);
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..frame.len()].copy_from_slice(frame);
        let mut sig = [0u8; 6];
        raw.calculate_signature(self.key.bytes(), &mut sig);
        if sig != raw.signature_value() {
            return Err(Refused::BadSignature);
        }
        let ts = raw.signature_timestamp();
        let key = (raw.signature_link_id(), frame[5], frame[6]);
        let slot = self
            .streams
            .iter()
            .position(|s| matches!(s, Some((l, sy, co, _)) if (*l, *sy, *co) == key));
        match slot {
            Some(i) => {
                let last = self.streams[i].map(|s| s.3).unwrap_or(0);
                if ts <= last {
                    return Err(Refused::Replayed);
                }
                self.streams[i] = Some((key.0, key.1, key.2, ts));
            }
            None => {
                let reference = self.newest_seen.max(now_timestamp());
                if ts + ONE_MINUTE < reference {
                    return Err(Refused::Replayed);
                }
                let i = self.streams.iter().position(|s| s.is_none()).unwrap_or_else(|| {
                    let i = self.next_evict;
                    self.next_evict = (self.next_evict + 1) % STREAMS;
                    i
                });
                self.streams[i] = Some((key.0, key.1, key.2, ts));
            }
        }
        self.newest_seen = self.newest_seen.max(ts);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::{MavMessage, HEARTBEAT_DATA};
    use mavlink::MavHeader;

    fn signed(s: &mut Signing) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        let h = MavHeader {
            system_id: 3,
            component_id: 1,
            sequence: 0,
        };
        raw.serialize_message_for_signing(h, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        s.sign(&mut raw);
        raw.raw_bytes().to_vec()
    }

    #[test]
    fn signatures_verify_replays_and_other_keys_do_not() {
        let key = SigningKey::from_bytes([7; 32]);
        let mut tx = Signing::new(key.clone(), 2);
        let mut rx = Signing::new(key, 0);
        let a = signed(&mut tx);
        let b = signed(&mut tx);
        assert_eq!(rx.verify(&a), Ok(()));
        assert_eq!(rx.verify(&b), Ok(()));
        assert_eq!(rx.verify(&a), Err(Refused::Replayed));
        let mut other = Signing::new(SigningKey::from_bytes([8; 32]), 0);
        assert_eq!(other.verify(&signed(&mut tx)), Err(Refused::BadSignature));
        let mut tampered = signed(&mut tx);
        tampered[12] ^= 1;
        assert_eq!(rx.verify(&tampered), Err(Refused::BadSignature));
        assert_eq!(
            format!("{:?}", SigningKey::from_bytes([9; 32])),
            "SigningKey(<redacted>)"
        );
    }

    #[test]
    fn key_files_are_raw_or_hex_and_errors_name_the_file_not_the_key() {
        let dir = std::env::temp_dir().join(format!("mav-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let hex = dir.join("hex");
        std::fs::write(&hex, format!("{}\n", "ab".repeat(32))).unwrap();
        assert_eq!(SigningKey::load(&hex).unwrap(), SigningKey::from_bytes([0xab; 32]));
        let raw = dir.join("raw");
        std::fs::write(&raw, [5u8; 32]).unwrap();
        assert_eq!(SigningKey::load(&raw).unwrap(), SigningKey::from_bytes([5; 32]));
        let bad = dir.join("bad");
        std::fs::write(&bad, "secretsecret").unwrap();
        let e = SigningKey::load(&bad).unwrap_err().to_string();
        assert!(
            e.contains("bad") && e.contains("12 bytes") && !e.contains("secret"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
