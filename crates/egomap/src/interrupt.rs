//! Ctrl-C as a request to stop at the next safe point (a visit boundary, a finished
//! iteration), so that long runs save what they have. A second Ctrl-C exits at once.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;

static REQUESTED: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// Install the handler (idempotent). Failure to install only loses graceful stopping.
pub fn install() {
    INSTALL.call_once(|| {
        let res = ctrlc::set_handler(|| {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                eprintln!("\negomap: second interrupt, exiting now");
                std::process::exit(130);
            }
            eprintln!(
                "\negomap: interrupt: stopping at the next safe point (Ctrl-C again to abort)"
            );
        });
        if let Err(e) = res {
            eprintln!(
                "egomap: warning: cannot catch Ctrl-C ({e}); an interrupt will lose unsaved work"
            );
        }
    });
}

/// True once the user asked to stop.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}
