//! The `Transport` trait: point-to-point byte messages between numbered ranks, with timeouts.

use crate::error::TransportError;
use std::cell::Cell;
use std::time::{Duration, Instant};

/// One message as it arrived: who sent it, its tag, its bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Envelope {
    /// Rank of the sender.
    pub from: usize,
    /// Tag given by the sender.
    pub tag: u32,
    /// The message bytes.
    pub bytes: Vec<u8>,
}

/// What a receive can yield.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Received {
    /// A message.
    Message(Envelope),
    /// The given rank has gone away; it will send nothing more (after its earlier messages).
    Gone(usize),
}

/// Point-to-point messaging between `size()` ranks; no collective operations, no barriers.
pub trait Transport {
    /// This rank's number, `0..size()`.
    fn rank(&self) -> usize;
    /// Number of ranks.
    fn size(&self) -> usize;
    /// Sends `bytes` with `tag` to rank `to`; does not wait for the receiver to receive it.
    /// Messages from one rank to another arrive in the order they were sent.
    fn send(&self, to: usize, tag: u32, bytes: Vec<u8>) -> Result<(), TransportError>;
    /// Waits until every message sent so far has been taken by its receiver (or its send
    /// failed); transports that hand messages over at once have nothing to wait for.
    fn flush(&self) -> Result<(), TransportError> {
        Ok(())
    }
    /// Waits up to `timeout` for the next message from any rank; `Ok(None)` on timeout.
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, TransportError>;
    /// Ends every rank of the job at once with exit code `code` (MPI_Abort); a no-op where
    /// ranks are threads of one process.
    fn abort(&self, code: i32) {
        let _ = code;
    }
}

/// Wraps a transport and counts the bytes and messages it sends.
pub(crate) struct CountingTransport<'a> {
    inner: &'a dyn Transport,
    bytes: Cell<u64>,
    messages: Cell<u64>,
    last_to_master: Cell<Instant>,
}

impl<'a> CountingTransport<'a> {
    /// Wraps `inner` with zeroed counts.
    pub(crate) fn new(inner: &'a dyn Transport) -> Self {
        CountingTransport {
            inner,
            bytes: Cell::new(0),
            messages: Cell::new(0),
            last_to_master: Cell::new(Instant::now()),
        }
    }

    /// Bytes sent so far.
    pub(crate) fn bytes_sent(&self) -> u64 {
        self.bytes.get()
    }

    /// Messages sent so far.
    pub(crate) fn messages_sent(&self) -> u64 {
        self.messages.get()
    }

    /// Time since this rank last sent rank 0 a message (or since it was wrapped).
    pub(crate) fn since_sent_to_master(&self) -> Duration {
        self.last_to_master.get().elapsed()
    }
}

impl Transport for CountingTransport<'_> {
    fn rank(&self) -> usize {
        self.inner.rank()
    }
    fn size(&self) -> usize {
        self.inner.size()
    }
    fn send(&self, to: usize, tag: u32, bytes: Vec<u8>) -> Result<(), TransportError> {
        self.bytes.set(self.bytes.get() + bytes.len() as u64);
        self.messages.set(self.messages.get() + 1);
        if to == 0 {
            self.last_to_master.set(Instant::now());
        }
        self.inner.send(to, tag, bytes)
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        self.inner.recv_timeout(timeout)
    }
    fn flush(&self) -> Result<(), TransportError> {
        self.inner.flush()
    }
    fn abort(&self, code: i32) {
        self.inner.abort(code)
    }
}
