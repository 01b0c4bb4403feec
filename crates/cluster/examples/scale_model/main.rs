//! Predicts the cluster job's time at 1, 2, 8, 16, ..., 1024 ranks from MEASURED per-item
//! render times and result sizes (the `--items-json` file of `mpi_bench`, one rank), for both
//! schedules and both compositing methods, over a network of given latency and bandwidth.
//!
//! Run: `cargo run --release -p przsweep-cluster --example scale_model -- items.json
//! [--latency-us 5] [--gbit 10] [--assignment dynamic|static] [--tiles LABEL] [--leaves LABEL]`
//!
//! # The model
//! Item `i` (plan order; for leaves that is front-to-back order) has measured render time
//! `t_i`, result rectangle `w_i x h_i` and framed result size `b_i` bytes; `o` is the framing of
//! an empty piece and `c` the measured seconds per pixel of one `over`. The network has latency
//! `L` and bandwidth `B` (bytes/s). `R` ranks all render (rank 0 too, as `master_renders`).
//!
//! 1. Assignment. Dynamic: greedy list scheduling (Graham 1969): item `i`, in plan order, goes to
//!    the rank `k` that is free first, `s_i = F_k`, `e_i = s_i + t_i`, `F_k = e_i`. Static: the
//!    implementation's deal (rank 0 takes the last `n / R` items, the rest round-robin over
//!    ranks 1..), each rank rendering its items back to back. The request/assign round trip is
//!    not charged (workers keep two requests outstanding, which hides it).
//! 2. Links. Every rank has one send link and one receive link, each a serial resource (FIFO).
//!    A message of `b` bytes, ready at `r`, leaves at `u = max(r, S_from)` (`S_from = u + b/B`),
//!    and is received at `v = max(u + L, V_to) + b/B` (`V_to = v`); receives are served in order
//!    of `u + L`. Uncontended, `v = r + L + b/B`. Messages to oneself are free.
//! 3. Gather. Item `i`'s result (`b_i`) goes from its rank to rank 0 when rendered. Rank 0
//!    composites serially: tiles in order of receipt, leaves strictly in plan order:
//!    `q_j = max(v_j, q_{j-1}) + c w_j h_j`. Time `T = max(q_last, max_i e_i)`.
//! 4. Direct send. Rank `k` owns rows `[k H / R, (k+1) H / R)`. Item `i` is cut into `R` pieces
//!    of `p_ik` pixels, sent (empty ones too, as the implementation does) as `o + 16 p_ik`
//!    bytes to each owner in rank order; owner `k` composites its pieces as in 3 (cost
//!    `c p_ik`), then sends its band (`o + 16 W h_k` bytes) to rank 0 when complete.
//!    `T = max(rank 0's last band receipt, rank 0's own band done)`.
//!
//! Compositing is assumed to overlap rendering on the same rank (it runs between items, so it
//! really delays that rank's next item a little). Memory, disk and start-up are not modelled.

mod items_file;

use items_file::ItemsFile;
use std::collections::BinaryHeap;

/// One measured work item.
struct Item {
    seconds: f64,
    y0: u32,
    width: u32,
    height: u32,
    result_bytes: f64,
}

/// One measured set of items (one schedule at one item granularity).
struct Set {
    label: String,
    leaves: bool,
    width: u32,
    height: u32,
    composite_per_pixel: f64,
    overhead: f64,
    items: Vec<Item>,
}

/// The network and the assignment being modelled.
struct Model {
    latency: f64,
    bandwidth: f64,
    dynamic: bool,
}

fn read_sets(path: &str) -> Result<Vec<Set>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{path}: {e}"))?;
    let file: ItemsFile = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    let sets = file
        .sets
        .into_iter()
        .map(|s| Set {
            label: s.label,
            leaves: s.schedule == "leaves",
            width: s.width,
            height: s.height,
            composite_per_pixel: s.composite_seconds_per_pixel,
            overhead: s.message_overhead_bytes as f64,
            items: s
                .items
                .iter()
                .map(|i| Item {
                    seconds: i.seconds,
                    y0: i.y0,
                    width: i.width,
                    height: i.height,
                    result_bytes: i.result_bytes as f64,
                })
                .collect(),
        })
        .collect();
    Ok(sets)
}

/// Step 1: each item's rank and finish time `e_i`.
fn assign(set: &Set, ranks: usize, dynamic: bool) -> Vec<(usize, f64)> {
    let n = set.items.len();
    let mut out = vec![(0, 0.0); n];
    if dynamic || ranks == 1 {
        // Min-heap of (free time, rank) via reversed ordering on integer nanoseconds.
        let mut free: BinaryHeap<std::cmp::Reverse<(u64, usize)>> =
            (0..ranks).map(|k| std::cmp::Reverse((0, k))).collect();
        for (i, item) in set.items.iter().enumerate() {
            let std::cmp::Reverse((t, k)) = free.pop().unwrap_or(std::cmp::Reverse((0, 0)));
            let end = t + (item.seconds * 1e9) as u64;
            out[i] = (k, end as f64 * 1e-9);
            free.push(std::cmp::Reverse((end, k)));
        }
        return out;
    }
    let master = n / ranks;
    let dealt = n - master;
    let mut clock = vec![0.0; ranks];
    for (i, item) in set.items.iter().enumerate() {
        let k = if i >= dealt { 0 } else { 1 + i % (ranks - 1) };
        clock[k] += item.seconds;
        out[i] = (k, clock[k]);
    }
    out
}

/// A message for step 2: from, to, ready time, bytes, and what it carries (item or band).
struct Msg {
    from: usize,
    to: usize,
    ready: f64,
    bytes: f64,
    tag: usize,
}

/// Step 2: the receipt time of every message (self-messages arrive when ready).
fn deliver(model: &Model, ranks: usize, msgs: &[Msg]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..msgs.len()).collect();
    order.sort_by(|&a, &b| msgs[a].ready.total_cmp(&msgs[b].ready));
    let mut send_free = vec![0.0f64; ranks];
    let mut leave = vec![0.0; msgs.len()];
    for &m in &order {
        let msg = &msgs[m];
        if msg.from == msg.to {
            leave[m] = msg.ready;
            continue;
        }
        let u = msg.ready.max(send_free[msg.from]);
        send_free[msg.from] = u + msg.bytes / model.bandwidth;
        leave[m] = u;
    }
    order.sort_by(|&a, &b| leave[a].total_cmp(&leave[b]));
    let mut recv_free = vec![0.0f64; ranks];
    let mut got = vec![0.0; msgs.len()];
    for &m in &order {
        let msg = &msgs[m];
        if msg.from == msg.to {
            got[m] = msg.ready;
            continue;
        }
        let v = (leave[m] + model.latency).max(recv_free[msg.to]) + msg.bytes / model.bandwidth;
        recv_free[msg.to] = v;
        got[m] = v;
    }
    got
}

/// Step 3's compositing on one rank: pieces `(item, receipt, pixels)`; the finish time.
fn composite(set: &Set, mut pieces: Vec<(usize, f64, f64)>) -> f64 {
    if set.leaves {
        pieces.sort_by_key(|p| p.0);
    } else {
        pieces.sort_by(|a, b| a.1.total_cmp(&b.1));
    }
    pieces.iter().fold(0.0, |q, &(_, got, px)| {
        q.max(got) + set.composite_per_pixel * px
    })
}

/// The predicted job time for `ranks` ranks, gather (false) or direct send (true).
fn predict(model: &Model, set: &Set, ranks: usize, direct: bool) -> f64 {
    let placed = assign(set, ranks, model.dynamic);
    let render_end = placed.iter().map(|p| p.1).fold(0.0, f64::max);
    if !direct || ranks == 1 {
        let msgs: Vec<Msg> = set
            .items
            .iter()
            .zip(&placed)
            .enumerate()
            .map(|(i, (item, &(k, e)))| Msg {
                from: k,
                to: 0,
                ready: e,
                bytes: item.result_bytes,
                tag: i,
            })
            .collect();
        let got = deliver(model, ranks, &msgs);
        let pieces = msgs
            .iter()
            .zip(&got)
            .map(|(m, &g)| {
                let it = &set.items[m.tag];
                (m.tag, g, f64::from(it.width) * f64::from(it.height))
            })
            .collect();
        return composite(set, pieces).max(render_end);
    }
    let h = u64::from(set.height);
    let band = |k: usize| {
        (
            (k as u64 * h / ranks as u64) as u32,
            ((k as u64 + 1) * h / ranks as u64) as u32,
        )
    };
    let mut msgs = Vec::with_capacity(set.items.len() * ranks);
    for (i, (item, &(k, e))) in set.items.iter().zip(&placed).enumerate() {
        for owner in 0..ranks {
            let (y0, y1) = band(owner);
            let rows = (item.y0 + item.height)
                .min(y1)
                .saturating_sub(item.y0.max(y0));
            let px = f64::from(rows) * f64::from(item.width);
            msgs.push(Msg {
                from: k,
                to: owner,
                ready: e,
                bytes: set.overhead + 16.0 * px,
                tag: i * ranks + owner,
            });
        }
    }
    let got = deliver(model, ranks, &msgs);
    let mut per_owner: Vec<Vec<(usize, f64, f64)>> = vec![Vec::new(); ranks];
    for (m, &g) in msgs.iter().zip(&got) {
        per_owner[m.to].push((m.tag / ranks, g, (m.bytes - set.overhead) / 16.0));
    }
    let done: Vec<f64> = per_owner.into_iter().map(|p| composite(set, p)).collect();
    let bands: Vec<Msg> = (1..ranks)
        .map(|k| {
            let (y0, y1) = band(k);
            Msg {
                from: k,
                to: 0,
                ready: done[k],
                bytes: set.overhead + 16.0 * f64::from(set.width) * f64::from(y1 - y0),
                tag: k,
            }
        })
        .collect();
    let got = deliver(model, ranks, &bands);
    got.into_iter().fold(done[0], f64::max).max(render_end)
}

/// The rank counts predicted.
fn rank_counts() -> Vec<usize> {
    let mut v = vec![1, 2];
    let mut r = 8;
    while r <= 1024 {
        v.push(r);
        r *= 2;
    }
    v
}

/// The markdown table for one tiles set and one leaves set.
fn table(model: &Model, tiles: &Set, leaves: &Set) -> String {
    let mut out = format!(
        "Tiles: {} ({} items); leaves: {} ({} items).\n\n\
         | ranks | tiles gather (s) | speed-up | tiles direct-send (s) | speed-up | leaves gather (s) | speed-up | leaves direct-send (s) | speed-up |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        tiles.label,
        tiles.items.len(),
        leaves.label,
        leaves.items.len()
    );
    let one: Vec<f64> = [
        (tiles, false),
        (tiles, true),
        (leaves, false),
        (leaves, true),
    ]
    .iter()
    .map(|&(s, d)| predict(model, s, 1, d))
    .collect();
    for r in rank_counts() {
        out += &format!("| {r} |");
        for (j, &(s, d)) in [
            (tiles, false),
            (tiles, true),
            (leaves, false),
            (leaves, true),
        ]
        .iter()
        .enumerate()
        {
            let t = predict(model, s, r, d);
            out += &format!(" {t:.4} | {:.1} |", one[j] / t);
        }
        out.push('\n');
    }
    for s in [tiles, leaves] {
        let total: f64 = s.items.iter().map(|i| i.seconds).sum();
        let longest = s.items.iter().map(|i| i.seconds).fold(0.0, f64::max);
        let bytes: f64 = s.items.iter().map(|i| i.result_bytes).sum();
        out += &format!(
            "\n{}: total render {total:.3} s, longest item {longest:.4} s (no rank count beats \
             it; the sum reaches it at {:.0} ranks), results {:.1} MB (gather link bound \
             {:.4} s).",
            s.label,
            total / longest.max(1e-12),
            bytes / 1e6,
            bytes / model.bandwidth
        );
    }
    out + "\n"
}

fn run() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let mut path = None;
    let (mut latency_us, mut gbit, mut dynamic) = (5.0, 10.0, true);
    let (mut tiles, mut leaves) = (None, None);
    while let Some(a) = args.next() {
        let mut value = || args.next().ok_or(format!("{a} needs a value"));
        match a.as_str() {
            "--latency-us" => latency_us = value()?.parse().map_err(|_| "bad --latency-us")?,
            "--gbit" => gbit = value()?.parse().map_err(|_| "bad --gbit")?,
            "--assignment" => dynamic = value()? != "static",
            "--tiles" => tiles = Some(value()?),
            "--leaves" => leaves = Some(value()?),
            _ if path.is_none() && !a.starts_with("--") => path = Some(a.clone()),
            other => return Err(format!("unknown argument {other}")),
        }
    }
    let path = path.ok_or("usage: scale_model ITEMS.json [--latency-us 5] [--gbit 10]")?;
    let sets = read_sets(&path)?;
    let model = Model {
        latency: latency_us * 1e-6,
        bandwidth: gbit * 1e9 / 8.0,
        dynamic,
    };
    println!(
        "Model: latency {latency_us} us, bandwidth {gbit} Gbit/s, {} assignment, every rank \
         renders.\n",
        if dynamic { "dynamic" } else { "static" }
    );
    let pick = |leaf: bool, want: &Option<String>| -> Vec<&Set> {
        sets.iter()
            .filter(|s| s.leaves == leaf && want.as_ref().is_none_or(|w| *w == s.label))
            .collect()
    };
    let (t, l) = (pick(false, &tiles), pick(true, &leaves));
    if t.is_empty() || l.is_empty() {
        return Err(format!("{path}: needs a tiles set and a leaves set"));
    }
    for (ts, ls) in t.iter().zip(&l) {
        println!("{}", table(&model, ts, ls));
    }
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(times: &[f64], leaves: bool) -> Set {
        Set {
            label: "t".into(),
            leaves,
            width: 4,
            height: 4,
            composite_per_pixel: 0.0,
            overhead: 0.0,
            items: times
                .iter()
                .map(|&seconds| Item {
                    seconds,
                    y0: 0,
                    width: 4,
                    height: 4,
                    result_bytes: 1000.0,
                })
                .collect(),
        }
    }

    #[test]
    fn greedy_list_scheduling_by_hand() {
        // 3, 2, 2, 1 on 2 ranks: rank 0 gets 3 then 1 (free at 3 < 4), rank 1 gets 2 and 2.
        let placed = assign(&set(&[3.0, 2.0, 2.0, 1.0], true), 2, true);
        let ends: Vec<f64> = placed.iter().map(|p| p.1).collect();
        assert_eq!(ends, vec![3.0, 2.0, 4.0, 4.0]);
        assert_eq!(placed[3].0, 0);
    }

    #[test]
    fn an_uncontended_message_takes_latency_plus_size_over_bandwidth() {
        let model = Model {
            latency: 0.5,
            bandwidth: 100.0,
            dynamic: true,
        };
        let msg = |from, ready| Msg {
            from,
            to: 0,
            ready,
            bytes: 100.0,
            tag: 0,
        };
        assert_eq!(deliver(&model, 2, &[msg(1, 2.0)]), vec![3.5]);
        // Two at once from two ranks share rank 0's receive link: the second waits 1 s.
        let got = deliver(&model, 3, &[msg(1, 2.0), msg(2, 2.0)]);
        assert_eq!((got[0].min(got[1]), got[0].max(got[1])), (3.5, 4.5));
    }

    #[test]
    fn a_free_network_gives_the_makespan_and_a_slow_link_dominates() {
        let s = set(&[1.0; 8], false);
        let free = Model {
            latency: 0.0,
            bandwidth: f64::INFINITY,
            dynamic: true,
        };
        for r in [1, 2, 4, 8, 16] {
            let want = (8.0f64 / r as f64).ceil();
            assert!((predict(&free, &s, r, false) - want).abs() < 1e-9, "{r}");
            assert!((predict(&free, &s, r, true) - want).abs() < 1e-9, "{r}");
        }
        // 8 results of 1000 bytes at 100 bytes/s through rank 0's link: at least 70 s
        // (rank 0's own item does not cross the network).
        let slow = Model {
            latency: 0.0,
            bandwidth: 100.0,
            dynamic: true,
        };
        assert!(predict(&slow, &s, 8, false) >= 70.0);
    }
}
