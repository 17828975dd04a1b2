//! The datagrams of the UDP loopback baseline (`baseline-udp`): the path a MAVLink SITL link takes.
//!
//! The "plant" sends a state datagram stamped with its sequence number and CLOCK_MONOTONIC sample
//! time; the "autopilot" answers with a command datagram that echoes both. Both are padded to a
//! chosen size (default 64 B, about a MAVLink HIL state message). Little-endian.

use std::fmt;

/// Bytes of the header: sequence number and sample time.
pub const HEADER_LEN: usize = 16;

/// The stamp both datagrams carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    pub seq: u64,
    pub sample_ns: u64,
}

/// A datagram that is not a baseline datagram.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadDatagram {
    pub len: usize,
}

impl fmt::Display for BadDatagram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "datagram of {} bytes, expected at least {HEADER_LEN}", self.len)
    }
}

impl std::error::Error for BadDatagram {}

/// Writes the stamp into the first 16 bytes of `buf` (the rest is padding); returns the length.
pub fn encode(stamp: Stamp, buf: &mut [u8]) -> usize {
    buf[..8].copy_from_slice(&stamp.seq.to_le_bytes());
    buf[8..16].copy_from_slice(&stamp.sample_ns.to_le_bytes());
    buf.len()
}

/// Reads the stamp of a received datagram.
pub fn decode(datagram: &[u8]) -> Result<Stamp, BadDatagram> {
    if datagram.len() < HEADER_LEN {
        return Err(BadDatagram { len: datagram.len() });
    }
    let word = |i: usize| u64::from_le_bytes(datagram[i..i + 8].try_into().expect("8 bytes"));
    Ok(Stamp {
        seq: word(0),
        sample_ns: word(8),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_short_datagrams() {
        let mut buf = [0u8; 64];
        let s = Stamp {
            seq: 42,
            sample_ns: 123_456_789_012,
        };
        assert_eq!(encode(s, &mut buf), 64);
        assert_eq!(decode(&buf).unwrap(), s);
        assert_eq!(decode(&buf[..16]).unwrap(), s);
        assert_eq!(decode(&buf[..15]).unwrap_err(), BadDatagram { len: 15 });
    }
}
