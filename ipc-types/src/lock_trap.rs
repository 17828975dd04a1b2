//! [`FutexCounter`]: proof that a real-time loop takes no lock, as the runtimes' tests use it.
//!
//! Every lock that makes a thread wait, and every wake-up of a thread that waits on one (a mutex, a
//! condition variable, a channel whose receiver is blocked, `thread::unpark`), goes through the
//! `futex` system call. [`FutexCounter::arm`] installs a seccomp filter on the calling thread only
//! (inherited by threads it spawns later) that hands each of that thread's `futex` and `futex_waitv`
//! calls to a supervisor thread, which counts it and lets the kernel carry it out unchanged
//! (`SECCOMP_RET_USER_NOTIF` answered with `SECCOMP_USER_NOTIF_FLAG_CONTINUE`, Linux ≥ 5.5). So the
//! thread behaves exactly as without the filter (its shutdown, which joins threads, works), and the
//! count over a stretch of its life says whether that stretch waited on a lock or woke a thread
//! through one. (An uncontended mutex needs no system call; the runtimes take none at all, which a
//! count of 0 over a loop with its reader threads running shows.)
//!
//! Linux x86-64 only (the filter checks the architecture). A diagnostic for the tests: the flight
//! processes do not use it.

use std::sync::atomic::{AtomicI32, AtomicU64, Ordering};
use std::sync::Arc;

/// Why the counter could not be armed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrapError {
    /// Not Linux on x86-64.
    Unsupported,
    /// A system call failed with this errno.
    Os { call: &'static str, errno: i32 },
}

impl std::fmt::Display for TrapError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Unsupported => write!(f, "the futex counter needs Linux on x86-64"),
            Self::Os { call, errno } => write!(f, "{call} failed: errno {errno}"),
        }
    }
}

impl std::error::Error for TrapError {}

/// Counts the `futex` calls of the thread that armed it (see the module doc).
#[derive(Debug, Clone)]
pub struct FutexCounter {
    calls: Arc<AtomicU64>,
}

impl FutexCounter {
    /// `futex` calls so far by the armed thread (and threads it spawned after arming).
    pub fn calls(&self) -> u64 {
        self.calls.load(Ordering::SeqCst)
    }
}

#[cfg(all(target_os = "linux", target_arch = "x86_64"))]
mod imp {
    use super::*;

    const AUDIT_ARCH_X86_64: u32 = 0xC000_003E;
    const NR_FUTEX_WAITV: u32 = 449;
    const SECCOMP_SET_MODE_FILTER: libc::c_uint = 1;
    const SECCOMP_FILTER_FLAG_NEW_LISTENER: libc::c_uint = 1 << 3;
    const SECCOMP_RET_USER_NOTIF: u32 = 0x7fc0_0000;
    const SECCOMP_USER_NOTIF_FLAG_CONTINUE: u32 = 1;
    /// `_IOWR('!', 0, struct seccomp_notif)` and `_IOWR('!', 1, struct seccomp_notif_resp)`.
    const SECCOMP_IOCTL_NOTIF_RECV: libc::c_ulong = 0xc050_2100;
    const SECCOMP_IOCTL_NOTIF_SEND: libc::c_ulong = 0xc018_2101;

    /// `struct seccomp_notif` (80 bytes).
    #[repr(C)]
    #[derive(Default)]
    struct Notif {
        id: u64,
        pid: u32,
        flags: u32,
        nr: i32,
        arch: u32,
        ip: u64,
        args: [u64; 6],
    }

    /// `struct seccomp_notif_resp` (24 bytes).
    #[repr(C)]
    struct Resp {
        id: u64,
        val: i64,
        error: i32,
        flags: u32,
    }

    fn os(call: &'static str) -> TrapError {
        TrapError::Os {
            call,
            errno: std::io::Error::last_os_error().raw_os_error().unwrap_or(0),
        }
    }

    impl FutexCounter {
        /// Arms the counter on the calling thread, for good (a seccomp filter cannot be removed).
        pub fn arm() -> Result<Self, TrapError> {
            let calls = Arc::new(AtomicU64::new(0));
            let fd = Arc::new(AtomicI32::new(-1));
            // The supervisor starts before the filter exists, so it is not filtered itself.
            let (c, f) = (calls.clone(), fd.clone());
            std::thread::Builder::new()
                .name("futex-counter".into())
                .spawn(move || serve(&c, &f))
                .map_err(|_| os("spawn"))?;
            let stmt = |code: u32, k: u32| libc::sock_filter {
                code: code as u16,
                jt: 0,
                jf: 0,
                k,
            };
            let jeq = |k: u32, jt: u8, jf: u8| libc::sock_filter {
                code: (libc::BPF_JMP | libc::BPF_JEQ | libc::BPF_K) as u16,
                jt,
                jf,
                k,
            };
            let ld = libc::BPF_LD | libc::BPF_W | libc::BPF_ABS;
            let ret = libc::BPF_RET | libc::BPF_K;
            // seccomp_data: nr at offset 0, arch at 4.
            let mut prog = [
                stmt(ld, 4),
                jeq(AUDIT_ARCH_X86_64, 1, 0),
                stmt(ret, libc::SECCOMP_RET_ALLOW),
                stmt(ld, 0),
                jeq(libc::SYS_futex as u32, 2, 0),
                jeq(NR_FUTEX_WAITV, 1, 0),
                stmt(ret, libc::SECCOMP_RET_ALLOW),
                stmt(ret, SECCOMP_RET_USER_NOTIF),
            ];
            let fprog = libc::sock_fprog {
                len: prog.len() as u16,
                filter: prog.as_mut_ptr(),
            };
            // SAFETY: prctl and seccomp with valid arguments; the kernel copies the program.
            let listener = unsafe {
                if libc::prctl(libc::PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0 {
                    return Err(os("prctl(PR_SET_NO_NEW_PRIVS)"));
                }
                libc::syscall(
                    libc::SYS_seccomp,
                    SECCOMP_SET_MODE_FILTER,
                    SECCOMP_FILTER_FLAG_NEW_LISTENER,
                    &fprog as *const libc::sock_fprog,
                ) as i32
            };
            if listener < 0 {
                return Err(os("seccomp(SECCOMP_SET_MODE_FILTER)"));
            }
            fd.store(listener, Ordering::SeqCst);
            Ok(Self { calls })
        }
    }

    /// The supervisor: counts every notification and lets the call go on. Ends when the filtered
    /// threads are gone (the listener reports an error).
    fn serve(calls: &AtomicU64, fd: &AtomicI32) {
        let fd = loop {
            let f = fd.load(Ordering::SeqCst);
            if f >= 0 {
                break f;
            }
            std::thread::sleep(std::time::Duration::from_millis(1));
        };
        loop {
            let mut n = Notif::default();
            // SAFETY: a valid, zeroed seccomp_notif buffer for the listener fd.
            if unsafe { libc::ioctl(fd, SECCOMP_IOCTL_NOTIF_RECV, &mut n as *mut Notif) } != 0 {
                if std::io::Error::last_os_error().raw_os_error() == Some(libc::EINTR) {
                    continue;
                }
                // SAFETY: our own descriptor.
                unsafe { libc::close(fd) };
                return;
            }
            calls.fetch_add(1, Ordering::SeqCst);
            let r = Resp {
                id: n.id,
                val: 0,
                error: 0,
                flags: SECCOMP_USER_NOTIF_FLAG_CONTINUE,
            };
            // SAFETY: a valid seccomp_notif_resp for the notification just received.
            unsafe { libc::ioctl(fd, SECCOMP_IOCTL_NOTIF_SEND, &r as *const Resp) };
        }
    }
}

#[cfg(not(all(target_os = "linux", target_arch = "x86_64")))]
impl FutexCounter {
    /// Arms the counter on the calling thread (unsupported on this platform).
    pub fn arm() -> Result<Self, TrapError> {
        Err(TrapError::Unsupported)
    }
}

#[cfg(all(test, target_os = "linux", target_arch = "x86_64"))]
mod tests {
    use super::*;
    use std::time::Duration;

    /// The counter sees a thread woken through a channel (std's mpsc unparks a blocked receiver with
    /// a futex wake) and a mutex waited on, and nothing from a thread that only computes and reads the
    /// clock; the calls it counts still do their work (the receiver gets the value).
    #[test]
    fn the_counter_sees_locks_and_nothing_else_and_changes_nothing() {
        let (tx, rx) = std::sync::mpsc::channel::<u32>();
        let receiver = std::thread::spawn(move || rx.recv().unwrap());
        std::thread::sleep(Duration::from_millis(100));
        let lock = Arc::new(std::sync::Mutex::new(0u32));
        let held = lock.lock().unwrap();
        let l2 = lock.clone();
        let worker = std::thread::spawn(move || {
            let c = FutexCounter::arm().unwrap();
            let mut x = 0u64;
            for k in 0..100_000u64 {
                x = x.wrapping_add(k ^ crate::clock::monotonic_ns());
            }
            std::hint::black_box(x);
            let quiet = c.calls();
            tx.send(7).unwrap();
            let woke = c.calls();
            *l2.lock().unwrap() += 1;
            (quiet, woke, c.calls())
        });
        std::thread::sleep(Duration::from_millis(100));
        drop(held);
        let (quiet, woke, locked) = worker.join().unwrap();
        assert_eq!(quiet, 0, "computing and reading the clock made a futex call");
        assert!(woke >= 1, "waking the blocked receiver was not counted");
        assert!(locked > woke, "waiting on the held mutex was not counted");
        assert_eq!(receiver.join().unwrap(), 7, "the counted wake-up still happened");
        assert_eq!(*lock.lock().unwrap(), 1);
    }
}
