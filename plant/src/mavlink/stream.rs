//! One MAVLink 2 connection over a non-blocking TCP socket: framing, signing, the peer's system id,
//! decoding and field checks on the way in ([`super::codec::classify`]), a bounded send buffer on the
//! way out, and the [`LinkCounters`]. Both ends of the interface use it: the emulator's MAVLink mode
//! per accepted connection, the bridge per link.
//!
//! After [`MavStream::new`] nothing allocates: frames are parsed from a fixed receive buffer into
//! stack values, sent frames are serialised on the stack into a fixed send buffer. Reads are bounded
//! by a byte budget per call ([`RX_BUDGET_BYTES`]), so a flood cannot hold a control loop; what is
//! left waits in the socket. A peer that does not read fills the send buffer ([`TX_BUFFER`]), after
//! which messages are dropped and counted instead of blocking.

use super::codec::{classify, Inbound};
use super::counters::LinkCounters;
use super::frames::{self, FrameReader};
use super::signing::{Refused, Signing, SigningKey};
use mavlink::dialects::common::MavMessage;
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message};
use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::os::fd::{AsRawFd, RawFd};

/// Bytes read per [`MavStream::receive`] call at most (about 200 steps of the emulator's messages).
pub const RX_BUDGET_BYTES: usize = 64 * 1024;
/// Send buffer (bytes).
pub const TX_BUFFER: usize = 64 * 1024;

/// How one end presents itself and whom it listens to.
#[derive(Debug, Clone)]
pub struct StreamConfig {
    /// Own system id.
    pub system_id: u8,
    /// Own component id.
    pub component_id: u8,
    /// The peer's system id; `None`: the first system a message is accepted from on each connection.
    pub peer_system: Option<u8>,
    /// MAVLink 2 signing: outgoing frames signed, unsigned or badly signed incoming frames refused.
    pub signing: Option<SigningKey>,
    /// Link id in outgoing signatures.
    pub link_id: u8,
}

/// A MAVLink 2 connection (see the module doc).
pub struct MavStream {
    sock: Option<TcpStream>,
    reader: FrameReader,
    tx: Box<[u8; TX_BUFFER]>,
    tx_start: usize,
    tx_end: usize,
    seq: u8,
    system_id: u8,
    component_id: u8,
    peer: Option<u8>,
    /// The configured peer (`None`: lock on to the first heard, again on each new connection).
    cfg_peer: Option<u8>,
    signing: Option<Signing>,
    /// What this connection counted.
    pub counters: LinkCounters,
}

impl MavStream {
    /// A stream with no socket yet.
    pub fn new(cfg: &StreamConfig) -> Self {
        Self {
            sock: None,
            reader: FrameReader::new(),
            tx: Box::new([0; TX_BUFFER]),
            tx_start: 0,
            tx_end: 0,
            seq: 0,
            system_id: cfg.system_id,
            component_id: cfg.component_id,
            peer: cfg.peer_system,
            cfg_peer: cfg.peer_system,
            signing: cfg.signing.clone().map(|k| Signing::new(k, cfg.link_id)),
            counters: LinkCounters::default(),
        }
    }

    /// Takes a connected socket (made non-blocking, TCP_NODELAY); anything held from a previous one
    /// is dropped.
    pub fn attach(&mut self, s: TcpStream) -> std::io::Result<()> {
        s.set_nonblocking(true)?;
        s.set_nodelay(true)?;
        if self.sock.is_some() {
            self.detach();
        }
        self.reader.reset(&mut self.counters);
        self.tx_start = 0;
        self.tx_end = 0;
        self.peer = self.cfg_peer;
        self.sock = Some(s);
        self.counters.connects += 1;
        Ok(())
    }

    /// Closes the socket (counted as a disconnect).
    pub fn detach(&mut self) {
        if self.sock.take().is_some() {
            self.counters.disconnects += 1;
            self.reader.reset(&mut self.counters);
            self.tx_start = 0;
            self.tx_end = 0;
        }
    }

    /// True while a socket is attached.
    pub fn is_connected(&self) -> bool {
        self.sock.is_some()
    }

    /// The socket's descriptor, for a poll.
    pub fn fd(&self) -> Option<RawFd> {
        self.sock.as_ref().map(|s| s.as_raw_fd())
    }

    /// True while bytes wait to be sent.
    pub fn wants_write(&self) -> bool {
        self.tx_end > self.tx_start
    }

    /// The peer's system id, once known.
    pub fn peer_system(&self) -> Option<u8> {
        self.peer
    }

    /// Queues `m` and sends what the socket takes. False if it was dropped (not connected, or the
    /// send buffer is full).
    pub fn send(&mut self, m: &MavMessage) -> bool {
        if self.sock.is_none() {
            return false;
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        let h = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.seq,
        };
        match self.signing.as_mut() {
            Some(s) => {
                raw.serialize_message_for_signing(h, m);
                s.sign(&mut raw);
            }
            None => raw.serialize_message(h, m),
        }
        let bytes = raw.raw_bytes();
        if self.tx_start > 0 && self.tx_end + bytes.len() > TX_BUFFER {
            self.tx.copy_within(self.tx_start..self.tx_end, 0);
            self.tx_end -= self.tx_start;
            self.tx_start = 0;
        }
        if self.tx_end + bytes.len() > TX_BUFFER {
            self.counters.tx_dropped += 1;
            return false;
        }
        self.tx[self.tx_end..self.tx_end + bytes.len()].copy_from_slice(bytes);
        self.tx_end += bytes.len();
        self.seq = self.seq.wrapping_add(1);
        self.counters.tx_messages += 1;
        self.flush();
        true
    }

    /// Sends what the socket takes now; a send error closes the connection.
    pub fn flush(&mut self) {
        while self.tx_end > self.tx_start {
            let Some(s) = self.sock.as_mut() else { return };
            match s.write(&self.tx[self.tx_start..self.tx_end]) {
                Ok(0) => {
                    self.detach();
                    return;
                }
                Ok(n) => self.tx_start += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => {
                    self.detach();
                    return;
                }
            }
        }
        self.tx_start = 0;
        self.tx_end = 0;
    }

    /// Reads what arrived (up to [`RX_BUDGET_BYTES`], until a read comes back short) and hands each
    /// accepted message to `f` with its sender's component id. A closed or failed connection is
    /// detached. Returns the messages handed.
    pub fn receive(&mut self, mut f: impl FnMut(Inbound, u8)) -> usize {
        let mut handed = 0;
        let mut budget = RX_BUDGET_BYTES;
        loop {
            let Some(sock) = self.sock.as_mut() else { return handed };
            if budget == 0 {
                self.counters.rx_budget_exhausted += 1;
                return handed;
            }
            let spare = self.reader.spare();
            let want = spare.len().min(budget);
            let n = match sock.read(&mut spare[..want]) {
                Ok(0) => {
                    self.detach();
                    return handed;
                }
                Ok(n) => n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => return handed,
                Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                Err(_) => {
                    self.detach();
                    return handed;
                }
            };
            budget -= n;
            self.reader.commit(n);
            self.counters.rx_bytes += n as u64;
            handed += self.drain(&mut f);
            // A short read emptied the socket: what comes later wakes the next poll (one read per
            // burst instead of a second that would only say "would block").
            if n < want {
                return handed;
            }
        }
    }

    fn drain(&mut self, f: &mut impl FnMut(Inbound, u8)) -> usize {
        let mut handed = 0;
        let Self {
            reader,
            signing,
            peer,
            counters: c,
            ..
        } = self;
        while let Some(frame) = reader.next_frame(c) {
            if let Some(s) = signing.as_mut() {
                match s.verify(frame) {
                    Ok(()) => {}
                    Err(Refused::Unsigned) => {
                        c.unsigned_rejected += 1;
                        continue;
                    }
                    Err(Refused::BadSignature) => {
                        c.bad_signature += 1;
                        continue;
                    }
                    Err(Refused::Replayed) => {
                        c.replayed += 1;
                        continue;
                    }
                }
            }
            let sys = frames::system_id(frame);
            if matches!(peer, Some(p) if *p != sys) {
                c.wrong_system += 1;
                continue;
            }
            let m = match MavMessage::parse(MavlinkVersion::V2, frames::message_id(frame), frames::payload(frame)) {
                Ok(m) => m,
                Err(_) => {
                    c.parse_errors += 1;
                    continue;
                }
            };
            if let Some(inbound) = classify(&m, c) {
                if peer.is_none() {
                    *peer = Some(sys);
                }
                c.rx_messages += 1;
                handed += 1;
                f(inbound, frames::component_id(frame));
            }
        }
        handed
    }
}

/// Waits until one of `fds` is readable (or writable, for those asked `POLLOUT`) or `timeout_ns`
/// passed; returns at once for an empty set after the timeout. `ppoll` has ns resolution.
pub fn wait_any(fds: &mut [libc::pollfd], timeout_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `fds` is a valid slice of pollfd for the duration of the call; no signal mask is passed.
    unsafe {
        libc::ppoll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, &ts, std::ptr::null());
    }
}
