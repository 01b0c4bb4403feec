//! The MPI transport (rsmpi over `MPI_COMM_WORLD`).
//!
//! Sends are non-blocking (`MPI_Isend`) and, while one waits to complete, incoming messages are
//! received into a local inbox: two ranks that send large messages to each other at the same
//! time therefore never deadlock, whatever the MPI library's eager limit.

use crate::transport::{Envelope, Received, Transport};
use mpi::environment::Universe;
use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::cell::RefCell;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// One rank's endpoint of an MPI job; owns the MPI environment (finalized on drop).
pub struct MpiTransport {
    world: SimpleCommunicator,
    inbox: RefCell<VecDeque<Envelope>>,
    _universe: Universe,
}

impl MpiTransport {
    /// Initializes MPI (once per process) and returns this rank's endpoint.
    pub fn initialize() -> Result<MpiTransport, String> {
        let universe = mpi::initialize().ok_or("MPI is already initialized in this process")?;
        let world = universe.world();
        Ok(MpiTransport {
            world,
            inbox: RefCell::new(VecDeque::new()),
            _universe: universe,
        })
    }

    /// Receives every message that has already arrived into the inbox.
    fn pull_arrived(&self) {
        while let Some(matched) = self.world.any_process().immediate_matched_probe() {
            let (bytes, status) = matched.matched_receive_vec::<u8>();
            let envelope = Envelope {
                from: status.source_rank() as usize,
                tag: status.tag() as u32,
                bytes,
            };
            self.inbox.borrow_mut().push_back(envelope);
        }
    }
}

impl Transport for MpiTransport {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }
    fn size(&self) -> usize {
        self.world.size() as usize
    }
    fn send(&self, to: usize, tag: u32, bytes: Vec<u8>) -> Result<(), String> {
        if to >= self.size() {
            return Err(format!("no rank {to} among {} ranks", self.size()));
        }
        let tag = i32::try_from(tag).map_err(|_| format!("tag {tag} is too large for MPI"))?;
        let destination = self.world.process_at_rank(to as i32);
        mpi::request::scope(|scope| {
            let mut request = destination.immediate_send_with_tag(scope, &bytes[..], tag);
            let mut spins = 0u32;
            loop {
                match request.test() {
                    Ok(_) => break,
                    Err(pending) => request = pending,
                }
                self.pull_arrived();
                spins += 1;
                if spins > 100 {
                    std::thread::sleep(Duration::from_micros(50));
                } else {
                    std::thread::yield_now();
                }
            }
        });
        Ok(())
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, String> {
        let deadline = Instant::now() + timeout;
        let mut pause = Duration::from_micros(20);
        loop {
            self.pull_arrived();
            if let Some(envelope) = self.inbox.borrow_mut().pop_front() {
                return Ok(Some(Received::Message(envelope)));
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            std::thread::sleep(pause.min(deadline - now));
            pause = (pause * 2).min(Duration::from_millis(2));
        }
    }
    fn abort(&self, code: i32) {
        self.world.abort(code)
    }
}
