//! Termination requests (SIGINT, SIGTERM) as a flag every loop of a process can poll.
//!
//! Each process of the stack owns its signals (iceoryx2 nodes are created with
//! `SignalHandlingMode::Disabled`): the handler only stores the signal number in an atomic, which is
//! async-signal-safe, and the loops check [`requested`] once per cycle and then leave through their
//! normal exit path, so that every iceoryx2 port and node is dropped and its shared-memory files are
//! removed.

use std::sync::atomic::{AtomicI32, Ordering};

static SIGNAL: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    SIGNAL.store(sig, Ordering::SeqCst);
}

/// Why the handlers could not be installed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ShutdownError {
    /// `sigaction` failed for `signal` with `errno`.
    Sigaction { signal: i32, errno: i32 },
}

impl std::fmt::Display for ShutdownError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Sigaction { signal, errno } => write!(f, "sigaction({signal}) failed: errno {errno}"),
        }
    }
}

impl std::error::Error for ShutdownError {}

/// Installs the SIGINT and SIGTERM handlers. Call once at start-up, before any thread is spawned.
pub fn install() -> Result<(), ShutdownError> {
    for sig in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: a zeroed sigaction with a plain handler and an empty mask is valid; the handler only
        // does an atomic store.
        let rc = unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
            libc::sigemptyset(&mut sa.sa_mask);
            sa.sa_flags = libc::SA_RESTART;
            libc::sigaction(sig, &sa, std::ptr::null_mut())
        };
        if rc != 0 {
            return Err(ShutdownError::Sigaction {
                signal: sig,
                errno: std::io::Error::last_os_error().raw_os_error().unwrap_or(0),
            });
        }
    }
    Ok(())
}

/// True once SIGINT or SIGTERM arrived (or [`request`] was called). Real-time safe: one atomic load.
pub fn requested() -> bool {
    SIGNAL.load(Ordering::Relaxed) != 0
}

/// The signal that asked for termination (`-1` for [`request`]), or 0.
pub fn signal() -> i32 {
    SIGNAL.load(Ordering::Relaxed)
}

/// Asks this process to stop, as a signal would (end of run, fatal error in another thread).
pub fn request() {
    let _ = SIGNAL.compare_exchange(0, -1, Ordering::SeqCst, Ordering::SeqCst);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A real SIGTERM sent to this process sets the flag and does not kill it.
    #[test]
    fn sigterm_sets_the_flag() {
        install().unwrap();
        // SAFETY: raise only delivers a signal to this thread; the handler is installed above.
        unsafe { libc::raise(libc::SIGTERM) };
        assert!(requested());
        assert_eq!(signal(), libc::SIGTERM);
    }
}
