//! Stopping cleanly on a signal: SIGINT, SIGTERM and SIGHUP set one stop flag that run loops
//! poll, so that a walk or a sweep finishes its files; the command then exits with 128 + the
//! signal number (130, 143, 129), as shells report it.
//!
//! Commands whose work is computed in memory and written at the end (`sim figures`, `sim
//! pattern`, `sim config`) run it through [`run_interruptible`]: a signal ends the command
//! within [`POLL`] whatever the work is doing (a long offline run, a walk, a write to a stdout
//! nobody reads), with [`SimError::Interrupted`], and nothing is written unless the writing had
//! already begun, in which case it is finished first.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::{Arc, Mutex, OnceLock, PoisonError};
use std::time::Duration;

use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

use crate::SimError;

/// How often [`run_interruptible`] looks for a signal.
pub const POLL: Duration = Duration::from_millis(10);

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

/// The name of the signal of an exit status 128 + N: `SIGINT`, `SIGTERM`, `SIGHUP`, or
/// `signal N`.
pub fn signal_name(status: u8) -> String {
    match status.saturating_sub(128) {
        1 => "SIGHUP".into(),
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// What the work of [`run_interruptible`] is given: the stop flag for loops that poll it, and
/// the gate its outputs go through.
#[derive(Debug)]
pub struct Work {
    signals: &'static Signals,
    /// Held while the outputs are written: a signal then waits for the writing to end.
    gate: Mutex<()>,
}

impl Work {
    /// Set once a signal arrived.
    pub fn stop_flag(&self) -> &AtomicBool {
        self.signals.stop_flag()
    }

    /// Runs `write` (the writing of the outputs, all of it) unless a signal arrived, which is
    /// [`SimError::Interrupted`]; a signal that arrives while `write` runs lets it finish.
    pub fn commit<T>(&self, write: impl FnOnce() -> Result<T, SimError>) -> Result<T, SimError> {
        let _gate = self.gate.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(status) = self.signals.exit_status() {
            return Err(SimError::Interrupted { status });
        }
        write()
    }
}

/// Runs `work` on a thread of its own and returns its result, or [`SimError::Interrupted`]
/// within [`POLL`] of a signal (once an ongoing [`Work::commit`] has finished); the thread is
/// then left to end with the process. `work` must write its outputs through
/// [`Work::commit`] only. A panic of `work` is resumed here.
pub fn run_interruptible<T: Send + 'static>(
    work: impl FnOnce(&Work) -> Result<T, SimError> + Send + 'static,
) -> Result<T, SimError> {
    let shared = Arc::new(Work {
        signals: install(),
        gate: Mutex::new(()),
    });
    let (done, result) = mpsc::channel();
    let worker = {
        let shared = Arc::clone(&shared);
        std::thread::Builder::new()
            .name("work".into())
            .spawn(move || {
                let _ = done.send(work(&shared));
            })
            .map_err(|e| SimError::Threads(e.to_string()))?
    };
    loop {
        if let Some(status) = shared.signals.exit_status() {
            let _gate = shared.gate.lock().unwrap_or_else(PoisonError::into_inner);
            return Err(SimError::Interrupted { status });
        }
        match result.recv_timeout(POLL) {
            Ok(result) => return result,
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => {
                return match worker.join() {
                    Err(panic) => std::panic::resume_unwind(panic),
                    Ok(()) => Err(SimError::Threads("the work ended without a result".into())),
                };
            }
        }
    }
}
