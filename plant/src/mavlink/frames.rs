//! MAVLink 2 frame boundaries in a byte stream, with every rejected candidate counted.
//!
//! Written here rather than taken from rust-mavlink's `MavlinkReader` because that reader skips
//! checksum failures and unknown message ids silently and keeps its frame decoder private, while the
//! bridge must count each kind. The checksum and the dialect's `CRC_EXTRA` still come from the crate.
//!
//! A candidate starts at a `0xFD` byte; it is refused (and the search resumes one byte later, so a
//! start byte inside a refused candidate is not lost) for unsupported incompatibility flags, an unknown
//! message id or a bad checksum. A candidate still incomplete while a complete valid frame starts later
//! in the buffer was cut short (`truncated`): without this rule a truncated frame announcing a long
//! payload would hold back the lock-step step marker behind it until more bytes came, and in lock-step
//! none come before the answer.

use super::counters::LinkCounters;
use mavlink::dialects::common::MavMessage;
use mavlink::{calculate_crc, Message};

/// MAVLink 2 start byte.
pub const STX_V2: u8 = 0xFD;
/// `incompat_flags` bit of a signed frame.
pub const IFLAG_SIGNED: u8 = 0x01;
/// Header bytes after the start byte.
const HEADER: usize = 9;
/// Signature bytes of a signed frame.
pub const SIGNATURE_LEN: usize = 13;
/// Largest frame (signed, 255-byte payload).
pub const MAX_FRAME: usize = 1 + HEADER + 255 + 2 + SIGNATURE_LEN;
/// Receive buffer (bytes): several frames, so a burst of one step (≈ 300 bytes) fits many times.
pub const RX_BUFFER: usize = 8192;

/// Outcome of checking one candidate at the head of a slice.
enum Candidate {
    /// A valid frame of this length.
    Frame(usize),
    /// Not enough bytes yet.
    Incomplete,
    BadHeader,
    UnknownId,
    BadCrc,
}

fn check(b: &[u8]) -> Candidate {
    if b.len() < 1 + HEADER {
        return Candidate::Incomplete;
    }
    let flags = b[2];
    if flags & !IFLAG_SIGNED != 0 {
        return Candidate::BadHeader;
    }
    let len = b[1] as usize;
    let total = 1 + HEADER + len + 2 + if flags & IFLAG_SIGNED != 0 { SIGNATURE_LEN } else { 0 };
    let id = u32::from_le_bytes([b[7], b[8], b[9], 0]);
    if MavMessage::default_message_from_id(id).is_none() {
        return Candidate::UnknownId;
    }
    if b.len() < total {
        return Candidate::Incomplete;
    }
    let crc_at = 1 + HEADER + len;
    let crc = u16::from_le_bytes([b[crc_at], b[crc_at + 1]]);
    if calculate_crc(&b[1..crc_at], MavMessage::extra_crc(id)) != crc {
        return Candidate::BadCrc;
    }
    Candidate::Frame(total)
}

/// A fixed receive buffer that yields complete, checksum-valid frames of known messages.
pub struct FrameReader {
    buf: Box<[u8; RX_BUFFER]>,
    start: usize,
    end: usize,
}

impl Default for FrameReader {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameReader {
    /// An empty reader (allocates its buffer once).
    pub fn new() -> Self {
        Self {
            buf: Box::new([0; RX_BUFFER]),
            start: 0,
            end: 0,
        }
    }

    /// Free space to read into (compacts first).
    pub fn spare(&mut self) -> &mut [u8] {
        if self.start > 0 {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        &mut self.buf[self.end..]
    }

    /// Marks `n` bytes of [`Self::spare`] as received.
    pub fn commit(&mut self, n: usize) {
        self.end = (self.end + n).min(RX_BUFFER);
    }

    /// Bytes held that are not yet a frame.
    pub fn pending(&self) -> usize {
        self.end - self.start
    }

    /// Drops what is held (a connection closed); a partial frame counts as truncated.
    pub fn reset(&mut self, c: &mut LinkCounters) {
        let p = &self.buf[self.start..self.end];
        match p.iter().position(|&b| b == STX_V2) {
            Some(i) => {
                c.garbage_bytes += i as u64;
                c.truncated += 1;
            }
            None => c.garbage_bytes += p.len() as u64,
        }
        self.start = 0;
        self.end = 0;
    }

    /// The next valid frame held, as a slice, counting what it skipped on the way; `None` until
    /// more bytes arrive.
    pub fn next_frame(&mut self, c: &mut LinkCounters) -> Option<&[u8]> {
        loop {
            let held = &self.buf[self.start..self.end];
            let Some(s) = held.iter().position(|&b| b == STX_V2) else {
                c.garbage_bytes += held.len() as u64;
                self.start = 0;
                self.end = 0;
                return None;
            };
            c.garbage_bytes += s as u64;
            self.start += s;
            let held = &self.buf[self.start..self.end];
            match check(held) {
                Candidate::Frame(n) => {
                    let f = self.start..self.start + n;
                    self.start += n;
                    return Some(&self.buf[f]);
                }
                Candidate::Incomplete => {
                    // Cut short if a complete valid frame starts later in what is held.
                    let later = held
                        .iter()
                        .enumerate()
                        .skip(1)
                        .filter(|(_, &b)| b == STX_V2)
                        .find(|(j, _)| matches!(check(&held[*j..]), Candidate::Frame(_)))
                        .map(|(j, _)| j);
                    match later {
                        Some(j) => {
                            c.truncated += 1;
                            c.garbage_bytes += j as u64;
                            self.start += j;
                        }
                        None => return None,
                    }
                }
                Candidate::BadHeader => {
                    c.bad_header += 1;
                    self.start += 1;
                }
                Candidate::UnknownId => {
                    c.unknown_message_id += 1;
                    self.start += 1;
                }
                Candidate::BadCrc => {
                    c.bad_crc += 1;
                    self.start += 1;
                }
            }
        }
    }
}

/// Sender system id of a frame.
pub fn system_id(frame: &[u8]) -> u8 {
    frame[5]
}

/// Sender component id of a frame.
pub fn component_id(frame: &[u8]) -> u8 {
    frame[6]
}

/// Message id of a frame.
pub fn message_id(frame: &[u8]) -> u32 {
    u32::from_le_bytes([frame[7], frame[8], frame[9], 0])
}

/// Payload of a frame.
pub fn payload(frame: &[u8]) -> &[u8] {
    &frame[1 + HEADER..1 + HEADER + frame[1] as usize]
}

/// True if the frame carries a signature.
pub fn is_signed(frame: &[u8]) -> bool {
    frame[2] & IFLAG_SIGNED != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;
    use mavlink::{MAVLinkV2MessageRaw, MavHeader};

    fn frame(seq: u8) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        let h = MavHeader {
            system_id: 7,
            component_id: 1,
            sequence: seq,
        };
        raw.serialize_message(h, &MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()));
        raw.raw_bytes().to_vec()
    }

    fn feed(r: &mut FrameReader, bytes: &[u8], c: &mut LinkCounters) -> Vec<u8> {
        let mut seqs = Vec::new();
        for chunk in bytes.chunks(7) {
            r.spare()[..chunk.len()].copy_from_slice(chunk);
            r.commit(chunk.len());
            while let Some(f) = r.next_frame(c) {
                seqs.push(f[4]);
            }
        }
        seqs
    }

    /// Random bytes (seeded, 2 MB in random chunks) with valid frames between them: no panic, every
    /// valid frame comes out in order, and decoding any frame the reader passes never panics.
    #[test]
    fn random_bytes_never_panic_and_never_hide_a_valid_frame() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut rnd = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut c = LinkCounters::default();
        let mut r = FrameReader::new();
        let mut want = Vec::new();
        let mut got = Vec::new();
        let mut stream = Vec::new();
        for k in 0..4000u32 {
            let n = (rnd() % 600) as usize;
            // Garbage rich in start bytes, as the worst case for resynchronisation.
            stream.extend((0..n).map(|_| if rnd() % 8 == 0 { STX_V2 } else { rnd() as u8 }));
            let seq = (k % 251) as u8;
            stream.extend(frame(seq));
            want.push(seq);
        }
        let mut at = 0;
        while at < stream.len() {
            let n = ((rnd() % 300) as usize + 1).min(stream.len() - at);
            let spare = r.spare();
            let n = n.min(spare.len());
            spare[..n].copy_from_slice(&stream[at..at + n]);
            r.commit(n);
            at += n;
            while let Some(f) = r.next_frame(&mut c) {
                let _ = MavMessage::parse(mavlink::MavlinkVersion::V2, message_id(f), payload(f));
                if system_id(f) == 7 && message_id(f) == 0 {
                    got.push(f[4]);
                }
            }
        }
        // A random candidate could pass the checksum with odds 2^-16 per candidate; none did with this seed.
        assert_eq!(got, want, "{c:?}");
        assert!(
            c.bad_crc + c.unknown_message_id + c.bad_header + c.truncated > 1000,
            "{c:?}"
        );
    }

    #[test]
    fn frames_survive_garbage_bad_crc_unknown_ids_and_truncation() {
        let mut bytes = vec![1, 2, 3, 0xFE, 9];
        bytes.extend(frame(1));
        let mut bad = frame(2);
        let n = bad.len();
        bad[n - 1] ^= 0xFF;
        bytes.extend(bad);
        let mut unknown = frame(3);
        unknown[7] = 0x50;
        unknown[8] = 0xC3; // id 50000
        bytes.extend(unknown);
        let mut cut = frame(4);
        cut[1] = 200; // announces a long payload, then stops
        bytes.extend(&cut[..14]);
        bytes.extend(frame(5));
        let mut c = LinkCounters::default();
        let mut r = FrameReader::new();
        assert_eq!(feed(&mut r, &bytes, &mut c), vec![1, 5]);
        assert_eq!((c.bad_crc, c.unknown_message_id, c.truncated), (1, 1, 1));
        assert!(c.garbage_bytes >= 5, "{c:?}");
        assert_eq!(r.pending(), 0);
    }
}
