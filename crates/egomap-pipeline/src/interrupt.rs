//! SIGINT (Ctrl-C) and SIGTERM (`timeout`, `docker stop`, Slurm, systemd) as one request
//! to stop at the next safe point (a visit boundary, a finished iteration, the next
//! frame), so that long commands save what they have; a second signal exits at once. A
//! command that stopped this way exits with 130 (SIGINT) or 143 (SIGTERM), as a shell
//! reports a process killed by the signal.

use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Once;

/// The first signal received (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static INSTALL: Once = Once::new();

/// Write a fixed message to stderr from a signal handler (`write` is async-signal-safe).
#[cfg(unix)]
fn say(msg: &[u8]) {
    // SAFETY: fd 2 and a valid buffer; a failed write is of no consequence.
    unsafe {
        libc::write(2, msg.as_ptr().cast(), msg.len());
    }
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    if SIGNAL
        .compare_exchange(0, sig, Ordering::SeqCst, Ordering::SeqCst)
        .is_err()
    {
        say(b"\negomap: second signal, exiting now (unsaved work is lost)\n");
        // SAFETY: `_exit` is async-signal-safe; nothing else is touched.
        unsafe { libc::_exit(128 + sig) };
    }
    say(b"\negomap: stopping at the next safe point to save what is done (signal again to quit at once)\n");
}

/// Install the handler for SIGINT and SIGTERM (idempotent). Only commands that look at
/// [`requested`] install it; the others keep the default (the signal ends them at once,
/// and their outputs stay as they were: nothing is renamed into place unfinished).
pub fn install() {
    INSTALL.call_once(|| {
        #[cfg(unix)]
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed sigaction is valid; the handler only touches an atomic and
            // calls async-signal-safe functions; SA_RESTART keeps system calls going.
            let ok = unsafe {
                let mut sa: libc::sigaction = std::mem::zeroed();
                sa.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
                sa.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut sa.sa_mask);
                libc::sigaction(sig, &sa, std::ptr::null_mut()) == 0
            };
            if !ok {
                eprintln!(
                    "egomap: warning: cannot catch signal {sig} ({}); it will lose unsaved work",
                    std::io::Error::last_os_error()
                );
            }
        }
    });
}

/// True once a stop was asked for.
pub fn requested() -> bool {
    SIGNAL.load(Ordering::SeqCst) != 0
}

/// The exit status of a command that a signal stopped: 128 + the signal (130 for SIGINT,
/// 143 for SIGTERM); None when no signal came.
pub fn exit_status() -> Option<u8> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        s => u8::try_from(128 + s).ok(),
    }
}
