//! How much memory an operation may take: the machine's available memory and the process's
//! address-space limit, checked before a large buffer is allocated, so that a volume or image
//! too large for the machine is one `error:` line naming the bytes needed, never an abort.
//!
//! Linux over-commits: a huge `calloc` can succeed and the process is killed later, when the
//! pages are touched. So a large buffer is first checked against what is available now
//! (`MemAvailable + SwapFree` from `/proc/meminfo`, and the headroom under `RLIMIT_AS`), then
//! allocated with `try_reserve_exact`, whose refusal is an error too.

use crate::{Error, Result};
use std::path::Path;

/// Bytes of memory this process can still take: the smaller of the machine's available
/// memory (with free swap) and the room left under the address-space limit (`ulimit -v`).
/// `None` when neither is known (not Linux).
pub fn available_bytes() -> Option<u64> {
    let machine = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| parse_meminfo_available(&t));
    let limit = address_space_headroom();
    match (machine, limit) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// `MemAvailable + SwapFree` of a `/proc/meminfo` text, in bytes.
fn parse_meminfo_available(text: &str) -> Option<u64> {
    let field = |name: &str| -> Option<u64> {
        let line = text.lines().find(|l| l.starts_with(name))?;
        let mut words = line[name.len()..].split_whitespace();
        let kib: u64 = words.next()?.parse().ok()?;
        (words.next() == Some("kB")).then_some(kib.saturating_mul(1024))
    };
    let avail = field("MemAvailable:")?;
    Some(avail.saturating_add(field("SwapFree:").unwrap_or(0)))
}

/// Room left under `RLIMIT_AS`: the limit minus the current virtual size (`VmSize`).
fn address_space_headroom() -> Option<u64> {
    let mut lim = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes one rlimit struct through a valid pointer.
    if unsafe { libc::getrlimit(libc::RLIMIT_AS, &mut lim) } != 0
        || lim.rlim_cur == libc::RLIM_INFINITY
    {
        return None;
    }
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmSize:"))?;
    let kib: u64 = line["VmSize:".len()..]
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    Some(lim.rlim_cur.saturating_sub(kib.saturating_mul(1024)))
}

/// A byte count for messages: `N bytes (X.Y GiB)`.
pub fn describe_bytes(n: u64) -> String {
    const GIB: f64 = (1u64 << 30) as f64;
    if n >= 1 << 30 {
        format!("{n} bytes ({:.1} GiB)", n as f64 / GIB)
    } else if n >= 1 << 20 {
        format!("{n} bytes ({:.1} MiB)", n as f64 / (1u64 << 20) as f64)
    } else {
        format!("{n} bytes")
    }
}

/// Refuses an operation on `path` that needs `need` bytes of memory for `what` when less
/// than that is available (see [`available_bytes`]).
pub fn check_fits(path: &Path, what: &str, need: u64) -> Result<()> {
    match available_bytes() {
        Some(avail) if need > avail => Err(Error::too_large(
            path,
            need,
            format!(
                "{what} needs {} of memory, but only {} are available",
                describe_bytes(need),
                describe_bytes(avail)
            ),
        )),
        _ => Ok(()),
    }
}

/// A zeroed buffer of `n` bytes for `what`, or an error naming `path` and the bytes needed
/// (checked against [`available_bytes`] first, then allocated fallibly).
pub fn zeroed(path: &Path, what: &str, n: usize) -> Result<Vec<u8>> {
    check_fits(path, what, n as u64)?;
    let mut v = Vec::new();
    v.try_reserve_exact(n).map_err(|_| {
        Error::too_large(
            path,
            n as u64,
            format!(
                "{what} needs {} of memory, which cannot be allocated",
                describe_bytes(n as u64)
            ),
        )
    })?;
    v.resize(n, 0);
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_is_read_in_bytes() {
        let text = "MemTotal: 100 kB\nMemFree: 10 kB\nMemAvailable:  40 kB\nSwapFree: 2 kB\n";
        assert_eq!(parse_meminfo_available(text), Some(42 * 1024));
        assert_eq!(
            parse_meminfo_available("MemAvailable: 3 kB\n"),
            Some(3 * 1024)
        );
        assert_eq!(parse_meminfo_available("MemTotal: 3 kB\n"), None);
    }

    #[test]
    fn an_impossible_buffer_is_an_error_naming_the_bytes() {
        let err = zeroed(Path::new("v.raw"), "the slab", usize::MAX / 2).unwrap_err();
        assert!(
            err.to_string().starts_with("v.raw: the slab needs "),
            "{err}"
        );
        assert!(
            err.message().contains(&(usize::MAX / 2).to_string()),
            "{err}"
        );
        assert_eq!(zeroed(Path::new("v.raw"), "x", 10).unwrap(), vec![0u8; 10]);
    }

    #[test]
    fn byte_counts_read_well() {
        assert_eq!(describe_bytes(12), "12 bytes");
        assert_eq!(describe_bytes(3 << 30), "3221225472 bytes (3.0 GiB)");
    }
}
