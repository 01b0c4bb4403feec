//! The MPI transport (rsmpi's environment over `MPI_COMM_WORLD`, point-to-point calls through
//! checked `mpi-sys` FFI).
//!
//! Sends are non-blocking (`MPI_Isend`): a send returns at once and its buffer is kept until
//! the receiver has taken it, which every later call (send, receive, [`Transport::flush`])
//! checks. A rank's main thread therefore goes on handing items to its render thread and
//! asking for work while a large result travels (a blocking send of a 2 MB run piece held a
//! worker's main thread for 2-8 ms on a 2-rank job on 2 cores, until rank 0 next looked).
//! Incoming messages are received into a local inbox meanwhile: two ranks that send large
//! messages to each other at the same time never deadlock, whatever the MPI library's eager
//! limit.
//!
//! Errors are returned, not fatal: [`MpiTransport::initialize`] sets `MPI_ERRORS_RETURN` on the
//! world communicator (rsmpi 0.8 has no call for it), and every probe, receive, send and test
//! checks its return code, so a failed peer surfaces as an `Err` naming it where the MPI
//! library reports the failure instead of ending the process. rsmpi's own point-to-point calls
//! ignore return codes, which is why this module calls `mpi-sys` directly. A send that has not
//! completed within the send limit ([`MpiTransport::set_send_limit`]) is an `Err` too: a peer
//! that is gone without the library noticing never receives it.

use crate::error::TransportError;
use crate::transport::{Envelope, Received, Transport};
use mpi::environment::Universe;
use mpi::ffi;
use mpi::raw::AsRaw;
use mpi::topology::{Communicator, SimpleCommunicator};
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::os::raw::{c_char, c_int, c_void};
use std::time::{Duration, Instant};

/// One rank's endpoint of an MPI job; owns the MPI environment (finalized on drop).
pub struct MpiTransport {
    world: SimpleCommunicator,
    inbox: RefCell<VecDeque<Envelope>>,
    /// Sends not yet completed, oldest first.
    pending: RefCell<Vec<PendingSend>>,
    send_limit: Cell<Option<Duration>>,
    _universe: Universe,
}

/// One `MPI_Isend` in flight: its request and the bytes the library reads until it completes.
struct PendingSend {
    request: ffi::MPI_Request,
    bytes: Vec<u8>,
    to: usize,
    since: Instant,
}

/// The text of an MPI error code (`MPI_Error_string`).
fn error_text(code: c_int) -> String {
    let mut buf = vec![0 as c_char; ffi::MPI_MAX_ERROR_STRING as usize + 1];
    let mut len: c_int = 0;
    // SAFETY: `buf` holds MPI_MAX_ERROR_STRING characters plus a terminator, as the call needs;
    // `len` is a valid out-pointer.
    let rc = unsafe { ffi::MPI_Error_string(code, buf.as_mut_ptr(), &mut len) };
    if rc != ffi::MPI_SUCCESS as c_int {
        return format!("MPI error code {code}");
    }
    let len = (len.max(0) as usize).min(buf.len());
    let bytes: Vec<u8> = buf[..len].iter().map(|&c| c as u8).collect();
    String::from_utf8_lossy(&bytes).trim().to_string()
}

/// `Ok` for `MPI_SUCCESS`, else the error of the call that `what()` names.
fn check(code: c_int, what: impl FnOnce() -> String) -> Result<(), TransportError> {
    if code == ffi::MPI_SUCCESS as c_int {
        Ok(())
    } else {
        Err(TransportError::Mpi {
            call: what(),
            message: error_text(code),
        })
    }
}

/// A zeroed status for the library to fill in.
fn empty_status() -> ffi::MPI_Status {
    // SAFETY: MPI_Status is a plain C struct of integers; all zeros is a valid value.
    unsafe { std::mem::zeroed() }
}

impl MpiTransport {
    /// Initializes MPI (once per process), makes errors on `MPI_COMM_WORLD` returned rather than
    /// fatal, and returns this rank's endpoint (no send limit).
    pub fn initialize() -> Result<MpiTransport, TransportError> {
        let universe = mpi::initialize().ok_or_else(|| TransportError::Mpi {
            call: "MPI_Init".into(),
            message: "MPI is already initialized in this process".into(),
        })?;
        let world = universe.world();
        // SAFETY: the world communicator is valid while `universe` lives (it is kept below) and
        // RSMPI_ERRORS_RETURN is the library's predefined handler.
        let rc = unsafe { ffi::MPI_Comm_set_errhandler(world.as_raw(), ffi::RSMPI_ERRORS_RETURN) };
        check(rc, || "MPI_Comm_set_errhandler".to_string())?;
        Ok(MpiTransport {
            world,
            inbox: RefCell::new(VecDeque::new()),
            pending: RefCell::new(Vec::new()),
            send_limit: Cell::new(None),
            _universe: universe,
        })
    }

    /// How long one send may wait for its receiver before it fails (`None`: forever). A
    /// receiver that is alive receives within a poll interval, unless its main thread is stuck.
    pub fn set_send_limit(&self, limit: Option<Duration>) {
        self.send_limit.set(limit);
    }

    /// Completes the sends whose receivers have taken them (`MPI_Test` on each, which also
    /// moves the library's transfers on). A send still waiting after the send limit is to a
    /// lost rank: `Err`. After an error the buffers of the sends in flight are leaked, not
    /// freed: the library may still read them (the job is ending anyway).
    fn progress_sends(&self) -> Result<(), TransportError> {
        let mut pending = self.pending.borrow_mut();
        let mut i = 0;
        let mut failure = None;
        while i < pending.len() {
            let send = &mut pending[i];
            let mut done: c_int = 0;
            let mut status = empty_status();
            // SAFETY: `send.request` is the live request of an Isend whose buffer is
            // `send.bytes`, untouched until it completes.
            let rc = unsafe { ffi::MPI_Test(&mut send.request, &mut done, &mut status) };
            let to = send.to;
            if let Err(e) = check(rc, || format!("MPI_Test of a send to rank {to}")) {
                failure = Some(e);
                break;
            }
            if done != 0 {
                pending.swap_remove(i);
                continue;
            }
            if let Some(limit) = self.send_limit.get().filter(|&l| send.since.elapsed() > l) {
                failure = Some(TransportError::PeerLost {
                    rank: to,
                    message: format!(
                        "has not received a message for {:.1} s (the send limit): lost",
                        limit.as_secs_f64()
                    ),
                });
                break;
            }
            i += 1;
        }
        match failure {
            None => Ok(()),
            Some(e) => {
                for send in pending.drain(..) {
                    std::mem::forget(send.bytes);
                }
                Err(e)
            }
        }
    }

    /// Receives every message that has already arrived into the inbox.
    ///
    /// A probe that finds nothing moves the library on (MPICH's ch4 `MPID_Improbe` probes
    /// first, then makes progress), so a message brought in by that progress is seen only by
    /// the next probe: after a miss the probe is made once more, not a poll interval later.
    /// With one probe per look, 2 MB messages to a rank looking every millisecond were
    /// received 2.1-2.4 ms (medians) after their send, with two 1.05-1.33 ms (four runs of
    /// `examples/probe_latency`, a busy thread on each rank).
    fn pull_arrived(&self) -> Result<(), TransportError> {
        let mut misses = 0;
        loop {
            let mut flag: c_int = 0;
            // SAFETY: RSMPI_MESSAGE_NULL is a plain handle value.
            let mut message = unsafe { ffi::RSMPI_MESSAGE_NULL };
            let mut status = empty_status();
            // SAFETY: valid communicator and out-pointers that live across the call.
            let rc = unsafe {
                ffi::MPI_Improbe(
                    ffi::RSMPI_ANY_SOURCE,
                    ffi::RSMPI_ANY_TAG,
                    self.world.as_raw(),
                    &mut flag,
                    &mut message,
                    &mut status,
                )
            };
            check(rc, || "MPI_Improbe (a peer may be lost)".to_string())?;
            if flag == 0 {
                misses += 1;
                if misses == 2 {
                    return Ok(());
                }
                continue;
            }
            let from = status.MPI_SOURCE;
            let mut count: c_int = 0;
            // SAFETY: `status` was filled in by the matched probe above.
            let rc = unsafe { ffi::MPI_Get_count(&status, ffi::RSMPI_UINT8_T, &mut count) };
            check(rc, || {
                format!("MPI_Get_count of a message from rank {from}")
            })?;
            let mut bytes = vec![0u8; count.max(0) as usize];
            let mut recv_status = empty_status();
            // SAFETY: `bytes` has room for `count` bytes; `message` is the matched message.
            let rc = unsafe {
                ffi::MPI_Mrecv(
                    bytes.as_mut_ptr() as *mut c_void,
                    count,
                    ffi::RSMPI_UINT8_T,
                    &mut message,
                    &mut recv_status,
                )
            };
            check(rc, || format!("MPI_Mrecv from rank {from}"))?;
            self.inbox.borrow_mut().push_back(Envelope {
                from: from as usize,
                tag: status.MPI_TAG as u32,
                bytes,
            });
        }
    }
}

/// How long a receive keeps its sleeps short: the replies a rank waits for at a job's start
/// (its first items) and end (the last results) come within a few milliseconds.
const QUICK_WAIT: Duration = Duration::from_millis(20);

/// The longest sleep between two looks during [`QUICK_WAIT`]: such a reply is seen within
/// 0.2 ms (with 2 ms the first items of a 0.2 s render at 2 ranks came 2-5 ms late).
const QUICK_PAUSE: Duration = Duration::from_micros(200);

/// The longest sleep between two looks after [`QUICK_WAIT`]: an idle rank wakes about 500
/// times a second.
const IDLE_PAUSE: Duration = Duration::from_millis(2);

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    fn size(&self) -> usize {
        self.world.size() as usize
    }
    fn send(&self, to: usize, tag: u32, bytes: Vec<u8>) -> Result<(), TransportError> {
        if to >= self.size() {
            return Err(TransportError::NoSuchRank {
                rank: to,
                size: self.size(),
            });
        }
        let too_large = |what: String| TransportError::Mpi {
            call: format!("MPI_Isend to rank {to}"),
            message: format!("{what} is too large for MPI"),
        };
        let tag = i32::try_from(tag).map_err(|_| too_large(format!("tag {tag}")))?;
        let count = c_int::try_from(bytes.len())
            .map_err(|_| too_large(format!("a message of {} bytes", bytes.len())))?;
        // SAFETY: RSMPI_REQUEST_NULL is a plain handle value.
        let mut request = unsafe { ffi::RSMPI_REQUEST_NULL };
        // SAFETY: `bytes` is not touched (nor freed: see below) until the request completes.
        let rc = unsafe {
            ffi::MPI_Isend(
                bytes.as_ptr() as *const c_void,
                count,
                ffi::RSMPI_UINT8_T,
                to as c_int,
                tag,
                self.world.as_raw(),
                &mut request,
            )
        };
        check(rc, || format!("MPI_Isend to rank {to}"))?;
        self.pending.borrow_mut().push(PendingSend {
            request,
            bytes,
            to,
            since: Instant::now(),
        });
        self.progress_sends()
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        let start = Instant::now();
        let deadline = start + timeout;
        let mut pause = Duration::from_micros(20);
        loop {
            self.progress_sends()?;
            self.pull_arrived()?;
            if let Some(envelope) = self.inbox.borrow_mut().pop_front() {
                return Ok(Some(Received::Message(envelope)));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            std::thread::sleep(pause.min(deadline - now));
            let cap = if now - start < QUICK_WAIT {
                QUICK_PAUSE
            } else {
                IDLE_PAUSE
            };
            pause = (pause * 2).min(cap);
        }
    }
    fn flush(&self) -> Result<(), TransportError> {
        let mut spins = 0u32;
        loop {
            self.progress_sends()?;
            if self.pending.borrow().is_empty() {
                return Ok(());
            }
            // Messages sent to this rank meanwhile are received, so that two ranks flushing
            // large sends to each other both complete.
            self.pull_arrived()?;
            spins += 1;
            if spins > 100 {
                std::thread::sleep(Duration::from_micros(50));
            } else {
                std::thread::yield_now();
            }
        }
    }
    fn abort(&self, code: i32) {
        self.world.abort(code)
    }
}

impl Drop for MpiTransport {
    /// Completes the sends still in flight (within the send limit) before MPI is finalized.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}
