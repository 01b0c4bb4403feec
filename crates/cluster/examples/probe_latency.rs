//! How soon the MPI transport sees a large message: rank 1 sends rank 0 a 2 MB message
//! every few milliseconds, rank 0 looks at its transport once every poll interval (as a rank
//! whose render thread is busy does), and prints how long after each send it was received.
//! A thread on each rank keeps a core busy, as a render thread does.
//!
//! Run: `mpirun -n 2 target/release/examples/probe_latency [--poll-us 1000] [--rounds 20]`

use przsweep_cluster::{MpiTransport, Received, Transport};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Seconds since the epoch: both ranks run on one machine, so their clocks agree.
fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The value after `flag` in the arguments, if any.
fn flag(name: &str) -> Option<u64> {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
}

fn main() {
    let transport = MpiTransport::initialize().expect("MPI starts");
    let poll = Duration::from_micros(flag("--poll-us").unwrap_or(1000));
    let rounds = flag("--rounds").unwrap_or(20) as usize;
    std::thread::spawn(|| {
        let mut x = 0u64;
        loop {
            x = std::hint::black_box(x.wrapping_mul(31).wrapping_add(7));
        }
    });
    if transport.rank() == 1 {
        for _ in 0..rounds {
            std::thread::sleep(Duration::from_millis(5));
            // The send time travels in the message's first bytes.
            let mut bytes = vec![0u8; 2 << 20];
            bytes[..8].copy_from_slice(&now().to_le_bytes());
            transport.send(0, 1, bytes).expect("send");
            // A worker's main thread goes back to its own work after a send.
            std::thread::sleep(Duration::from_millis(5));
            transport.recv_timeout(Duration::ZERO).expect("progress");
        }
        transport.flush().expect("flush");
        return;
    }
    let mut late = Vec::new();
    while late.len() < rounds {
        match transport.recv_timeout(Duration::ZERO).expect("receive") {
            Some(Received::Message(m)) => {
                let sent = f64::from_le_bytes(m.bytes[..8].try_into().expect("8 bytes"));
                late.push((now() - sent) * 1e3);
            }
            Some(Received::Gone(_)) => break,
            None => std::thread::sleep(poll),
        }
    }
    late.sort_by(f64::total_cmp);
    let at = |q: f64| late[((late.len() - 1) as f64 * q) as usize];
    println!(
        "2 MB messages received {:.2} / {:.2} / {:.2} ms (min / median / max) after their send, \
         polling every {} us, {} messages",
        late[0],
        at(0.5),
        late[late.len() - 1],
        poll.as_micros(),
        late.len()
    );
}
