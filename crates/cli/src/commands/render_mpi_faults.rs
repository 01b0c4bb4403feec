//! The environment variables of an MPI render that tests and measurements use:
//! `PRZSWEEP_TRACE` (any value: each rank logs timed `trace:` lines to stderr, see [`trace`]),
//! `PRZSWEEP_STALL_SECONDS`
//! (the job's stall limit, normally 30 minutes) and the fault-injection hook `PRZSWEEP_FAULT`,
//! which makes one rank misbehave inside its first work item so that the failure paths can be
//! tested under a real launcher. The rank may be 0: rank 0 renders items of its own on a
//! second thread, and `stall:0` makes the first of them stick (its watchdog must end the job). The hook is compiled into every build and does nothing unless
//! the variable is set.

use przsweep_cluster::{JobHooks, WorkItem};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// The variable that sets the stall limit, in seconds.
pub const STALL_VAR: &str = "PRZSWEEP_STALL_SECONDS";

/// The fault-injection variable: `stall:RANK`, `freeze:RANK` or `kill:RANK`.
pub const FAULT_VAR: &str = "PRZSWEEP_FAULT";

/// The variable that turns on `trace:` lines.
pub const TRACE_VAR: &str = "PRZSWEEP_TRACE";

/// Whether `PRZSWEEP_TRACE` is set (read once).
fn tracing() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var_os(TRACE_VAR).is_some())
}

/// CPU seconds of the calling thread and of the whole process, from the kernel's clocks.
fn cpu_seconds() -> (f64, f64) {
    let read = |clock| {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: clock_gettime writes one timespec through a valid pointer.
        unsafe { libc::clock_gettime(clock, &mut t) };
        t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
    };
    (
        read(libc::CLOCK_THREAD_CPUTIME_ID),
        read(libc::CLOCK_PROCESS_CPUTIME_ID),
    )
}

/// With `PRZSWEEP_TRACE` set, prints `trace: rank R wall S thread_cpu S process_cpu S EVENT`
/// (wall: Unix time, shared by the ranks of one machine), so that where each rank's time
/// and CPU go can be read off; nothing otherwise.
pub fn trace(rank: usize, event: &str) {
    if tracing() {
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let (thread, process) = cpu_seconds();
        eprintln!(
            "trace: rank {rank} wall {wall:.6} thread_cpu {thread:.6} process_cpu {process:.6} {event}"
        );
    }
}

/// What the faulty rank does inside its first item.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// The item never returns; the rest of the process goes on (a hung read).
    Stall,
    /// The whole process stops (SIGSTOP: a frozen node); it sends nothing more.
    Freeze,
    /// The process is killed (SIGKILL: a lost node).
    Kill,
}

/// The stall limit the environment asks for, if any; `Err` names the variable.
pub fn stall_limit_from_env() -> Result<Option<Duration>, String> {
    let Ok(text) = std::env::var(STALL_VAR) else {
        return Ok(None);
    };
    match text.trim().parse::<f64>() {
        Ok(s) if s.is_finite() && s > 0.0 && s <= 1e9 => Ok(Some(Duration::from_secs_f64(s))),
        _ => Err(format!(
            "{STALL_VAR}={text:?} is not a number of seconds in (0, 1e9]"
        )),
    }
}

/// The fault the environment asks rank `rank` to inject, if any; `Err` names the variable.
pub fn fault_from_env(rank: usize) -> Result<Option<Fault>, String> {
    let Ok(text) = std::env::var(FAULT_VAR) else {
        return Ok(None);
    };
    let bad = || format!("{FAULT_VAR}={text:?} is not stall:RANK, freeze:RANK or kill:RANK");
    let (action, target) = text.trim().split_once(':').ok_or_else(bad)?;
    let target: usize = target.parse().map_err(|_| bad())?;
    let fault = match action {
        "stall" => Fault::Stall,
        "freeze" => Fault::Freeze,
        "kill" => Fault::Kill,
        _ => return Err(bad()),
    };
    Ok((target == rank).then_some(fault))
}

/// The render job's hooks of one rank: inject `fault` (if any) on the rank's first item of
/// each job, and trace each item's start and end and the job's phases.
pub struct FaultHooks {
    fault: Option<Fault>,
    fired: AtomicBool,
    /// This rank, for `trace:` lines.
    rank: usize,
}

impl FaultHooks {
    /// The hooks of rank `rank`; with `fault == None` they only trace.
    pub fn new(fault: Option<Fault>, rank: usize) -> Self {
        FaultHooks {
            fault,
            fired: AtomicBool::new(false),
            rank,
        }
    }
}

impl JobHooks for FaultHooks {
    fn event(&self, name: &str) {
        trace(self.rank, name);
    }
    fn item_start(&self, item: &WorkItem) {
        if let Some(fault) = self.fault {
            if !self.fired.swap(true, Ordering::SeqCst) {
                inject(fault);
            }
        }
        trace(self.rank, &format!("item_start {}", item.id()));
    }
    fn item_end(&self, item: &WorkItem) {
        trace(self.rank, &format!("item_end {}", item.id()));
    }
}

/// Does what `fault` says to this thread or process.
fn inject(fault: Fault) {
    let signal = match fault {
        Fault::Stall => loop {
            std::thread::sleep(Duration::from_secs(3600));
        },
        Fault::Freeze => libc::SIGSTOP,
        Fault::Kill => libc::SIGKILL,
    };
    // SAFETY: raise() with a valid signal number has no memory-safety preconditions.
    unsafe {
        libc::raise(signal);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_specs_parse_and_only_hit_their_rank() {
        // The variables are read by one test only, so setting them here races with nothing.
        std::env::set_var(FAULT_VAR, "stall:2");
        assert_eq!(fault_from_env(2), Ok(Some(Fault::Stall)));
        assert_eq!(fault_from_env(1), Ok(None));
        for bad in ["stall", "nap:1", "kill:x", ""] {
            std::env::set_var(FAULT_VAR, bad);
            assert!(fault_from_env(0).unwrap_err().contains(FAULT_VAR), "{bad}");
        }
        std::env::remove_var(FAULT_VAR);
        assert_eq!(fault_from_env(0), Ok(None));
        std::env::set_var(STALL_VAR, "1.5");
        assert_eq!(
            stall_limit_from_env(),
            Ok(Some(Duration::from_millis(1500)))
        );
        for bad in ["0", "-1", "inf", "soon"] {
            std::env::set_var(STALL_VAR, bad);
            assert!(stall_limit_from_env().is_err(), "{bad}");
        }
        std::env::remove_var(STALL_VAR);
        assert_eq!(stall_limit_from_env(), Ok(None));
    }
}
