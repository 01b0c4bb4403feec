//! Work on a list in parallel, results committed strictly in list order as they become ready:
//! the leaves schedule renders leaves front to back on every thread and composites each leaf's
//! partial image the moment all leaves in front of it are in, with no barrier between groups
//! of leaves and no thread waiting for a serial compositing step. At most `window` results
//! wait for an earlier one (a thread ahead of the window waits), so the memory held by finished
//! partials stays bounded however unequal the leaves' costs are.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Condvar, Mutex};

/// What the committing side holds: the results waiting for an earlier one, how many have been
/// committed, the first error, and the caller's commit state.
struct Shared<R, E, C> {
    pending: BTreeMap<usize, R>,
    committed: usize,
    error: Option<E>,
    commit: C,
}

/// Runs `work(&mut scratch, i, &items[i])` for every item on `threads` threads (each with its
/// own `scratch` from `init`), and `commit(&mut state, result)` for the results in index order,
/// one at a time. Returns the final commit state, or the first error (no further items are
/// started after one; items already running finish, and nothing after the failed index is
/// committed).
pub fn map_in_order<T, S, R, E, C>(
    items: &[T],
    threads: usize,
    window: usize,
    init: impl Fn() -> S + Sync,
    work: impl Fn(&mut S, usize, &T) -> Result<R, E> + Sync,
    state: C,
    commit: impl Fn(&mut C, R) + Sync,
) -> Result<C, E>
where
    T: Sync,
    R: Send,
    E: Send,
    C: Send,
{
    let window = window.max(1);
    let next = AtomicUsize::new(0);
    let shared = Mutex::new(Shared {
        pending: BTreeMap::new(),
        committed: 0,
        error: None,
        commit: state,
    });
    let advanced = Condvar::new();
    let worker = || {
        let mut scratch = init();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= items.len() {
                return;
            }
            {
                // Wait while `i` is a window or more ahead of the first uncommitted result.
                let mut g = shared.lock().unwrap_or_else(|e| e.into_inner());
                while g.error.is_none() && i >= g.committed + window {
                    g = advanced.wait(g).unwrap_or_else(|e| e.into_inner());
                }
                if g.error.is_some() {
                    return;
                }
            }
            let result = work(&mut scratch, i, &items[i]);
            let mut g = shared.lock().unwrap_or_else(|e| e.into_inner());
            match result {
                Ok(r) => {
                    g.pending.insert(i, r);
                    // Commit every result now in order.
                    loop {
                        let c = g.committed;
                        let Some(r) = g.pending.remove(&c) else { break };
                        commit(&mut g.commit, r);
                        g.committed += 1;
                    }
                }
                Err(e) => {
                    if g.error.is_none() {
                        g.error = Some(e);
                    }
                }
            }
            let stop = g.error.is_some();
            drop(g);
            advanced.notify_all();
            if stop {
                return;
            }
        }
    };
    let threads = threads.clamp(1, items.len().max(1));
    if threads == 1 {
        worker();
    } else {
        std::thread::scope(|s| {
            for _ in 1..threads {
                s.spawn(worker);
            }
            worker();
        });
    }
    let g = shared.into_inner().unwrap_or_else(|e| e.into_inner());
    match g.error {
        Some(e) => Err(e),
        None => Ok(g.commit),
    }
}

#[cfg(test)]
mod tests {
    use super::map_in_order;
    use std::sync::atomic::{AtomicUsize, Ordering};

    #[test]
    fn results_are_committed_in_order_and_the_window_bounds_the_waiting_ones() {
        let items: Vec<u64> = (0..500).collect();
        for threads in [1, 2, 4, 7] {
            let running = AtomicUsize::new(0);
            let done = AtomicUsize::new(0);
            let out = map_in_order(
                &items,
                threads,
                5,
                || (),
                |_, i, &x| {
                    running.fetch_add(1, Ordering::SeqCst);
                    // Unequal costs, so that results finish out of order.
                    let spin = (x * 7919 % 13) * 2000;
                    let mut acc = 0u64;
                    for k in 0..spin {
                        acc = acc.wrapping_add(k ^ x);
                    }
                    std::hint::black_box(acc);
                    // Nothing starts a window or more ahead of what is committed.
                    assert!(i < done.load(Ordering::SeqCst) + 5 + threads);
                    Ok::<_, ()>((i, x * x))
                },
                Vec::new(),
                |v: &mut Vec<u64>, (i, sq)| {
                    assert_eq!(i, v.len(), "committed out of order");
                    v.push(sq);
                    done.fetch_add(1, Ordering::SeqCst);
                },
            )
            .unwrap();
            assert_eq!(out, items.iter().map(|x| x * x).collect::<Vec<_>>());
            assert_eq!(running.load(Ordering::SeqCst), items.len());
        }
    }

    #[test]
    fn the_first_error_stops_the_work_and_nothing_after_it_is_committed() {
        let items: Vec<usize> = (0..200).collect();
        for threads in [1, 3] {
            let r = map_in_order(
                &items,
                threads,
                8,
                || (),
                |_, i, _| {
                    if i == 37 {
                        Err(format!("item {i}"))
                    } else {
                        Ok(i)
                    }
                },
                Vec::new(),
                |v: &mut Vec<usize>, i| v.push(i),
            );
            assert_eq!(r.unwrap_err(), "item 37");
        }
        let committed = std::sync::Mutex::new(Vec::new());
        let _ = map_in_order(
            &items,
            2,
            8,
            || (),
            |_, i, _| if i == 37 { Err(()) } else { Ok(i) },
            (),
            |_, i| committed.lock().unwrap().push(i),
        );
        let c = committed.into_inner().unwrap();
        assert_eq!(c, (0..37).collect::<Vec<_>>());
    }
}
