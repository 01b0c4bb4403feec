//! The process's peak memory: the resident set's high-water mark the kernel keeps
//! (`VmHWM` in `/proc/self/status`), which a render job reports on rank 0.

/// The process's peak resident set size so far (`VmHWM` in `/proc/self/status`), in bytes;
/// `None` where that file does not exist (not Linux) or has no such line.
pub fn peak_rss_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    parse_vm_hwm(&status)
}

/// The `VmHWM:  <n> kB` line of a `/proc/PID/status` text, in bytes.
fn parse_vm_hwm(status: &str) -> Option<u64> {
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let mut words = line["VmHWM:".len()..].split_whitespace();
    let kib: u64 = words.next()?.parse().ok()?;
    match words.next() {
        Some("kB") => kib.checked_mul(1024),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vm_hwm_is_read_in_bytes_from_a_status_text() {
        let status =
            "Name:\tprzsweep\nVmPeak:\t  20000 kB\nVmHWM:\t    1234 kB\nVmRSS:\t 1000 kB\n";
        assert_eq!(parse_vm_hwm(status), Some(1234 * 1024));
        assert_eq!(parse_vm_hwm("VmRSS:\t 1000 kB\n"), None);
        assert_eq!(parse_vm_hwm("VmHWM:\t lots kB\n"), None);
        assert_eq!(parse_vm_hwm("VmHWM:\t 12 pages\n"), None);
    }

    #[test]
    fn this_process_has_a_peak_rss_on_linux() {
        let peak = peak_rss_bytes();
        if cfg!(target_os = "linux") {
            // A running test binary holds at least its code and stacks: more than 1 MiB.
            assert!(peak.is_some_and(|b| b > 1 << 20), "{peak:?}");
        }
    }
}
