//! The in-process transport: N ranks as N threads connected by `std::sync::mpsc` channels.

use crate::error::TransportError;
use crate::transport::{Envelope, Received, Transport};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::mpsc::{channel, Receiver, RecvTimeoutError, Sender};
use std::time::Duration;

/// One rank's end of the in-process network.
///
/// When it is dropped (its thread returned or panicked) every other rank receives
/// `Received::Gone(rank)` after this rank's earlier messages.
pub struct ThreadTransport {
    rank: usize,
    peers: Vec<Sender<Received>>,
    inbox: Receiver<Received>,
}

impl ThreadTransport {
    /// Creates the connected endpoints of `n_ranks` ranks, in rank order.
    pub fn network(n_ranks: usize) -> Vec<ThreadTransport> {
        let (senders, receivers): (Vec<_>, Vec<_>) = (0..n_ranks).map(|_| channel()).unzip();
        receivers
            .into_iter()
            .enumerate()
            .map(|(rank, inbox)| ThreadTransport {
                rank,
                peers: senders.clone(),
                inbox,
            })
            .collect()
    }
}

impl Transport for ThreadTransport {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.peers.len()
    }
    fn send(&self, to: usize, tag: u32, bytes: Vec<u8>) -> Result<(), TransportError> {
        let peer = self.peers.get(to).ok_or(TransportError::NoSuchRank {
            rank: to,
            size: self.peers.len(),
        })?;
        peer.send(Received::Message(Envelope {
            from: self.rank,
            tag,
            bytes,
        }))
        .map_err(|_| TransportError::PeerLost {
            rank: to,
            message: "has exited".into(),
        })
    }
    fn recv_timeout(&self, timeout: Duration) -> Result<Option<Received>, TransportError> {
        match self.inbox.recv_timeout(timeout) {
            Ok(event) => Ok(Some(event)),
            Err(RecvTimeoutError::Timeout) => Ok(None),
            Err(RecvTimeoutError::Disconnected) => Err(TransportError::Alone),
        }
    }
}

impl Drop for ThreadTransport {
    fn drop(&mut self) {
        for (rank, peer) in self.peers.iter().enumerate() {
            if rank != self.rank {
                let _ = peer.send(Received::Gone(self.rank));
            }
        }
    }
}

/// Runs `body` once per rank, each on its own thread with its own transport, and returns the
/// ranks' results in rank order; a rank that panicked yields `Err("rank R panicked: ...")`.
pub fn run_in_process<T, F>(n_ranks: usize, body: F) -> Vec<Result<T, String>>
where
    T: Send,
    F: Fn(&ThreadTransport) -> T + Sync,
{
    let body = &body;
    std::thread::scope(|scope| {
        let handles: Vec<_> = ThreadTransport::network(n_ranks)
            .into_iter()
            .map(|transport| {
                scope.spawn(move || {
                    let rank = transport.rank;
                    // The transport is dropped while unwinding too, which tells the peers.
                    catch_unwind(AssertUnwindSafe(|| body(&transport)))
                        .map_err(|panic| format!("rank {rank} panicked: {}", panic_text(&*panic)))
                })
            })
            .collect();
        handles
            .into_iter()
            .enumerate()
            .map(|(rank, h)| {
                h.join()
                    .unwrap_or_else(|_| Err(format!("rank {rank} panicked")))
            })
            .collect()
    })
}

/// The text of a panic payload, if it is a string.
pub(crate) fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "non-text panic payload".to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_reach_the_named_rank_with_sender_and_tag() {
        let results = run_in_process(3, |t| {
            let next = (t.rank() + 1) % t.size();
            t.send(next, 7 + t.rank() as u32, vec![t.rank() as u8; 3])
                .unwrap();
            // Other ranks may finish (and be reported gone) before the message arrives.
            loop {
                match t.recv_timeout(Duration::from_secs(10)).unwrap() {
                    Some(Received::Message(env)) => return (env.from, env.tag, env.bytes),
                    Some(Received::Gone(_)) => continue,
                    None => panic!("no message within 10 s"),
                }
            }
        });
        for (rank, r) in results.into_iter().enumerate() {
            let prev = (rank + 2) % 3;
            assert_eq!(r.unwrap(), (prev, 7 + prev as u32, vec![prev as u8; 3]));
        }
    }

    #[test]
    fn an_exiting_rank_is_reported_gone_after_its_messages() {
        let results = run_in_process(2, |t| {
            if t.rank() == 1 {
                t.send(0, 1, vec![42]).unwrap();
                return Vec::new();
            }
            let mut seen = Vec::new();
            while let Some(ev) = t.recv_timeout(Duration::from_secs(10)).unwrap() {
                let gone = matches!(ev, Received::Gone(_));
                seen.push(ev);
                if gone {
                    break;
                }
            }
            seen
        });
        let seen = results[0].as_ref().unwrap();
        assert_eq!(seen.len(), 2);
        assert_eq!(
            seen[0],
            Received::Message(Envelope {
                from: 1,
                tag: 1,
                bytes: vec![42]
            })
        );
        assert_eq!(seen[1], Received::Gone(1));
    }

    #[test]
    fn a_panicking_rank_is_an_err_not_a_crash() {
        let results = run_in_process(2, |t| {
            if t.rank() == 1 {
                panic!("boom");
            }
            t.recv_timeout(Duration::from_secs(10)).unwrap()
        });
        assert_eq!(results[0].as_ref().unwrap(), &Some(Received::Gone(1)));
        assert!(results[1]
            .as_ref()
            .unwrap_err()
            .contains("rank 1 panicked: boom"));
    }

    #[test]
    fn timeout_returns_none() {
        let results = run_in_process(1, |t| t.recv_timeout(Duration::from_millis(5)).unwrap());
        assert_eq!(results[0], Ok(None));
    }
}
