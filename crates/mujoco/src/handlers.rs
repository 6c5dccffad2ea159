//! MuJoCo's global error and warning handlers, and the lock that serialises model loading.

use std::ffi::{c_char, CStr};
use std::io::Write;
use std::sync::{Mutex, MutexGuard, Once};

static INSTALL: Once = Once::new();
static LOAD_LOCK: Mutex<()> = Mutex::new(());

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

unsafe extern "C" fn on_warning(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { message(msg) };
    // A failed write to stderr is ignored: nothing better can be done inside a C callback.
    let _ = writeln!(std::io::stderr(), "MuJoCo warning: {text}");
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
