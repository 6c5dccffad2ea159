//! MuJoCo's global error and warning handlers, and the lock that serialises model loading.

use std::ffi::{c_char, CStr};
use std::io::Write;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, Once};

static INSTALL: Once = Once::new();
static LOAD_LOCK: Mutex<()> = Mutex::new(());

/// Most MuJoCo warnings a process prints to stderr; the last one printed says that the rest
/// are not. A simulation that blows up makes MuJoCo warn at every step (it resets the state and
/// carries on), which would otherwise flood stderr; the warnings stay counted in each `Data`
/// ([`crate::Data::warning_count`]).
pub const MAX_PRINTED_WARNINGS: usize = 20;

/// Warnings of the process so far.
static WARNINGS: AtomicUsize = AtomicUsize::new(0);

/// Text of a C message, lossily decoded.
///
/// # Safety
/// `msg` must be null or point to a NUL-terminated string.
unsafe fn message(msg: *const c_char) -> String {
    if msg.is_null() {
        return String::from("(no message)");
    }
    // SAFETY: non-null and NUL-terminated by the caller's contract.
    unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned()
}

/// The line printed for warning number `n` (0-based) of the process: the first
/// [`MAX_PRINTED_WARNINGS`] are printed, the last of them with a notice; then none.
fn warning_line(n: usize, text: &str) -> Option<String> {
    match n.cmp(&(MAX_PRINTED_WARNINGS - 1)) {
        std::cmp::Ordering::Less => Some(format!("MuJoCo warning: {text}")),
        std::cmp::Ordering::Equal => Some(format!(
            "MuJoCo warning: {text} (further MuJoCo warnings are not printed)"
        )),
        std::cmp::Ordering::Greater => None,
    }
}

unsafe extern "C" fn on_warning(msg: *const c_char) {
    let n = WARNINGS.fetch_add(1, Ordering::Relaxed);
    if n >= MAX_PRINTED_WARNINGS {
        return;
    }
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { message(msg) };
    if let Some(line) = warning_line(n, &text) {
        // A failed write to stderr is ignored: nothing better can be done inside a C callback.
        let _ = writeln!(std::io::stderr(), "{line}");
    }
}

unsafe extern "C" fn on_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { message(msg) };
    let _ = writeln!(std::io::stderr(), "MuJoCo fatal error: {text}");
    // MuJoCo's callers do not expect mju_error to return; unwinding into C is not allowed.
    std::process::abort();
}

/// Installs the handlers (once) and returns the guard that serialises loading.
pub(crate) fn load_guard() -> MutexGuard<'static, ()> {
    // A poisoned lock only means another load panicked in Rust code; the () inside is fine.
    let guard = LOAD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    INSTALL.call_once(|| {
        // SAFETY: the handlers are plain globals read by MuJoCo; they are written here once,
        // under LOAD_LOCK, before this crate lets MuJoCo run any code (every Model starts with
        // a load that takes this guard first).
        unsafe {
            mujoco_sys::mju_user_warning = Some(on_warning);
            mujoco_sys::mju_user_error = Some(on_error);
        }
    });
    guard
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_first_warnings_are_printed_and_the_last_says_so() {
        assert_eq!(
            warning_line(0, "bad qacc").as_deref(),
            Some("MuJoCo warning: bad qacc")
        );
        let last = warning_line(MAX_PRINTED_WARNINGS - 1, "bad qacc").unwrap();
        assert!(
            last.ends_with("(further MuJoCo warnings are not printed)"),
            "{last}"
        );
        for n in [MAX_PRINTED_WARNINGS, MAX_PRINTED_WARNINGS + 1, usize::MAX] {
            assert_eq!(warning_line(n, "bad qacc"), None);
        }
    }
}
