//! What happens to this process's files on a fatal signal: temp outputs registered by
//! [`AtomicOutput`](crate::store::AtomicOutput) are removed on SIGINT, SIGTERM and SIGHUP
//! (then the signal's default action ends the process), and a SIGBUS while a memory-mapped
//! store is read (the file was truncated under the mapping, or its disk failed) becomes one
//! `error:` line naming the store and exit status 1.
//!
//! The handlers only call async-signal-safe functions (`unlink`, `write`, `signal`, `raise`,
//! `_exit`) on data prepared in advance: NUL-terminated paths in a fixed table of atomic
//! pointers, never freed (a handler on another thread may still read one).

use std::ffi::{c_char, CString};
use std::os::unix::ffi::OsStrExt;
use std::path::Path;
use std::ptr::null_mut;
use std::sync::atomic::{AtomicPtr, Ordering};

/// How many temp files can be registered at once: a command has a few outputs, a
/// `render --orbit` one per frame until the frames are renamed.
const SLOTS: usize = 1024;

/// The registered temp paths (NUL-terminated), null where a slot is free.
static TEMPS: [AtomicPtr<c_char>; SLOTS] = [const { AtomicPtr::new(null_mut()) }; SLOTS];

/// The line a SIGBUS prints (NUL-terminated): names the store mapped last.
static SIGBUS_LINE: AtomicPtr<c_char> = AtomicPtr::new(null_mut());

/// Registers a temp file to remove on a fatal signal; returns its slot (`None` when the
/// table is full or the path holds a NUL byte: the file is then only removed by `Drop`).
pub fn register_temp(path: &Path) -> Option<usize> {
    let c = CString::new(path.as_os_str().as_bytes()).ok()?;
    let ptr = c.into_raw();
    for (slot, cell) in TEMPS.iter().enumerate() {
        if cell
            .compare_exchange(null_mut(), ptr, Ordering::AcqRel, Ordering::Relaxed)
            .is_ok()
        {
            return Some(slot);
        }
    }
    // SAFETY: `ptr` came from `into_raw` above and was never shared.
    drop(unsafe { CString::from_raw(ptr) });
    None
}

/// Forgets a registered temp file (its path string is leaked on purpose, see the module doc).
pub fn unregister_temp(slot: usize) {
    if let Some(cell) = TEMPS.get(slot) {
        cell.store(null_mut(), Ordering::Release);
    }
}

/// Removes every registered temp file now, for a process about to end without unwinding
/// (`MPI_Abort`, `process::exit`), which would skip the temp files' `Drop`.
pub fn remove_registered_temps() {
    remove_temps();
}

/// Removes every registered temp file (async-signal-safe).
fn remove_temps() {
    for cell in &TEMPS {
        let p = cell.load(Ordering::Acquire);
        if !p.is_null() {
            // SAFETY: `p` is a leaked, never-freed NUL-terminated string.
            unsafe { libc::unlink(p) };
        }
    }
}

/// Names the store whose mapping a SIGBUS would concern.
pub fn set_mapped_store(path: &Path) {
    let line = format!(
        "error: {}: bus error reading the memory-mapped store (the file was truncated or \
         changed while in use, or its disk failed)\n",
        path.display()
    );
    if let Ok(c) = CString::new(line) {
        // The previous line is leaked: a handler may be reading it.
        SIGBUS_LINE.store(c.into_raw(), Ordering::Release);
    }
}

extern "C" fn on_terminate(sig: libc::c_int) {
    remove_temps();
    // SAFETY: signal and raise are async-signal-safe; the default action ends the process.
    unsafe {
        libc::signal(sig, libc::SIG_DFL);
        libc::raise(sig);
    }
}

extern "C" fn on_sigbus(_sig: libc::c_int) {
    remove_temps();
    let line = SIGBUS_LINE.load(Ordering::Acquire);
    // SAFETY: `line` is null or a leaked NUL-terminated string; write and _exit are
    // async-signal-safe.
    unsafe {
        if !line.is_null() {
            let len = libc::strlen(line);
            libc::write(2, line.cast(), len);
        } else {
            let msg = b"error: bus error (a memory-mapped file changed while in use)\n";
            libc::write(2, msg.as_ptr().cast(), msg.len());
        }
        libc::_exit(1);
    }
}

/// Installs the handlers (call once, early in `main`).
pub fn install_signal_handlers() {
    let set = |sig: libc::c_int, handler: extern "C" fn(libc::c_int)| {
        // SAFETY: a zeroed sigaction with a handler address and an empty mask is valid;
        // the handlers only make async-signal-safe calls.
        unsafe {
            let mut act: libc::sigaction = std::mem::zeroed();
            act.sa_sigaction = handler as usize;
            libc::sigemptyset(&mut act.sa_mask);
            libc::sigaction(sig, &act, null_mut());
        }
    };
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
        set(sig, on_terminate);
    }
    set(libc::SIGBUS, on_sigbus);
}
