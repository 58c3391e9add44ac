//! Threads and seeds of a batch of episodes: each episode's generator from (seed, index), and
//! contiguous chunks on threads, so that a result never depends on the number of threads.

use crate::error::{Error, Result};
use rand::rngs::StdRng;
use rand::SeedableRng;

/// Episode seeds: one generator per (seed, index), independent of batching and threads.
pub(crate) fn episode_rng(seed: u64, index: usize) -> StdRng {
    StdRng::seed_from_u64(
        seed ^ (index as u64)
            .wrapping_mul(0x9E37_79B9_7F4A_7C15)
            .rotate_left(17),
    )
}

/// `f(first, chunk)` on up to `threads` contiguous chunks of `items` (`first`: the chunk's
/// offset), each on its own thread (inline for one chunk); the results concatenated in order.
/// `who` names the thread in the error a panic becomes.
pub(crate) fn in_chunks<I: Sync, R: Send>(
    items: &[I],
    threads: usize,
    who: &str,
    f: impl Fn(usize, &[I]) -> Result<Vec<R>> + Sync,
) -> Result<Vec<R>> {
    let threads = threads.max(1).min(items.len().max(1));
    let chunk = items.len().div_ceil(threads).max(1);
    let parts: Vec<(usize, &[I])> = items
        .chunks(chunk)
        .enumerate()
        .map(|(i, c)| (i * chunk, c))
        .collect();
    let results: Vec<Result<Vec<R>>> = if parts.len() <= 1 {
        parts.iter().map(|&(first, part)| f(first, part)).collect()
    } else {
        let f = &f;
        std::thread::scope(|scope| {
            let handles: Vec<_> = parts
                .iter()
                .map(|&(first, part)| scope.spawn(move || f(first, part)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join()
                        .unwrap_or_else(|_| Err(Error::invalid(format!("{who} panicked"))))
                })
                .collect()
        })
    };
    let mut out = Vec::with_capacity(items.len());
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}
