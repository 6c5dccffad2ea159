//! Stopping cleanly on a signal: SIGINT, SIGTERM and SIGHUP set one stop flag that run loops
//! poll, so that a walk or a sweep finishes its files; the command then exits with 128 + the
//! signal number (130, 143, 129), as shells report it.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// The stop flag and the signal that set it.
#[derive(Debug)]
pub struct Signals {
    stop: Arc<AtomicBool>,
    which: Arc<AtomicUsize>,
}

impl Signals {
    /// Set once a signal arrived.
    pub fn stop_flag(&self) -> &AtomicBool {
        &self.stop
    }

    /// The exit status for the signal received (128 + its number), `None` before any.
    pub fn exit_status(&self) -> Option<u8> {
        match self.which.load(Ordering::SeqCst) {
            0 => None,
            n => Some(u8::try_from(128 + n).unwrap_or(u8::MAX)),
        }
    }
}

/// Installs the handlers on the first call and returns the process's [`Signals`]. A handler
/// that cannot be installed is reported on stderr; that signal then keeps its default action.
pub fn install() -> &'static Signals {
    static SIGNALS: OnceLock<Signals> = OnceLock::new();
    SIGNALS.get_or_init(|| {
        let stop = Arc::new(AtomicBool::new(false));
        let which = Arc::new(AtomicUsize::new(0));
        for signal in [SIGINT, SIGTERM, SIGHUP] {
            // The number is recorded before the flag is set, so a loop that sees the flag
            // finds the number.
            let number = usize::try_from(signal).unwrap_or(0);
            let installed = signal_hook::flag::register_usize(signal, Arc::clone(&which), number)
                .and_then(|_| signal_hook::flag::register(signal, Arc::clone(&stop)));
            if let Err(e) = installed {
                eprintln!("warning: cannot install the handler of signal {signal}: {e}");
            }
        }
        Signals { stop, which }
    })
}
