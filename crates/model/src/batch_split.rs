//! Batch-split parallelism of the inference encoder on Flex (issue 11).
//!
//! Flex parallelises inside every op: each gemm splits its output over rayon's threads, each
//! element-wise op its buffer. A window's ops are small (a cached step's projections are
//! `184 x 512 x 512`), so on 2 threads much of a window went to handing work out and waiting:
//! the process used 1.5 of its 2 cores, and the kernel's wake-ups and futex waits were about
//! 10 % of its CPU time. The samples of a batch are independent through the whole encoder,
//! though (A and B, conditional and unconditional, attend only within their own sequence), so
//! [`split_batch`] cuts the batch into one contiguous chunk per thread and runs each chunk's
//! whole layer stack inside its own single-thread rayon pool: every op of a chunk then runs
//! serially on one core, with no hand-off, and the chunks run side by side.
//!
//! The result is the same function of the inputs: only which rows share a gemm call changes,
//! which can move the last bit of a sum (tests compare with the unsplit computation at float
//! tolerance). Off Flex (NdArray, GPU backends), with one thread, or with a batch of one, the
//! closure runs once on the whole batch, as before.

use std::sync::Mutex;

use burn::tensor::{Device, Tensor};
use rayon::{ThreadPool, ThreadPoolBuilder};

/// Single-thread pools, one per chunk, created on first use and kept for the process.
static POOLS: Mutex<Vec<&'static ThreadPool>> = Mutex::new(Vec::new());

/// The first `n` single-thread pools (created when missing).
fn pools(n: usize) -> Vec<&'static ThreadPool> {
    let mut pools = POOLS
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    while pools.len() < n {
        let index = pools.len();
        let pool = ThreadPoolBuilder::new()
            .num_threads(1)
            .thread_name(move |_| format!("dyad-batch-{index}"))
            .build()
            .expect("spawning a single-thread rayon pool");
        pools.push(Box::leak(Box::new(pool)));
    }
    pools[..n].to_vec()
}

/// `(start, len)` of `chunks` contiguous, near-equal parts of `batch` rows.
fn chunk_ranges(batch: usize, chunks: usize) -> Vec<(usize, usize)> {
    let (base, extra) = (batch / chunks, batch % chunks);
    let mut start = 0;
    (0..chunks)
        .map(|i| {
            let len = base + usize::from(i < extra);
            let range = (start, len);
            start += len;
            range
        })
        .collect()
}

/// How many chunks [`split_batch`] cuts a batch of `batch` samples on `device` into: one per
/// rayon thread of the caller's pool, at most one per sample; 1 off Flex, on an autodiff
/// device (training keeps Burn's own parallelism), and inside a chunk (its pool has one thread,
/// so nested calls never split again).
pub(crate) fn chunk_count(device: &Device, batch: usize) -> usize {
    if device.is_autodiff() || *device != Device::flex() {
        return 1;
    }
    rayon::current_num_threads().min(batch).max(1)
}

/// Runs `f(start, len)` on contiguous chunks of a batch of `batch` samples, each chunk in its
/// own single-thread rayon pool, concurrently, and returns the results in batch order (one
/// element per chunk; a single element when the batch is not split, see [`chunk_count`]).
/// A panic in any chunk is re-raised here.
pub(crate) fn split_batch<T: Send>(
    device: &Device,
    batch: usize,
    f: impl Fn(usize, usize) -> T + Sync,
) -> Vec<T> {
    let chunks = chunk_count(device, batch);
    if chunks < 2 {
        return vec![f(0, batch)];
    }
    let ranges = chunk_ranges(batch, chunks);
    let pools = pools(chunks);
    let f = &f;
    std::thread::scope(|scope| {
        let others: Vec<_> = ranges[1..]
            .iter()
            .zip(&pools[1..])
            .map(|(&(start, len), pool)| scope.spawn(move || pool.install(|| f(start, len))))
            .collect();
        let (start, len) = ranges[0];
        let mut results = vec![pools[0].install(|| f(start, len))];
        for other in others {
            match other.join() {
                Ok(result) => results.push(result),
                Err(panic) => std::panic::resume_unwind(panic),
            }
        }
        results
    })
}

/// [`split_batch`] of a fallible per-chunk computation, the results joined along the batch
/// (the first error if any chunk failed).
pub(crate) fn try_split_batch<E: Send>(
    device: &Device,
    batch: usize,
    f: impl Fn(usize, usize) -> Result<Tensor<3>, E> + Sync,
) -> Result<Tensor<3>, E> {
    let parts = split_batch(device, batch, f);
    Ok(cat_batch(parts.into_iter().collect::<Result<_, _>>()?))
}

/// The chunks' results joined along the batch (no copy when the batch was not split).
pub(crate) fn cat_batch<const D: usize>(mut parts: Vec<Tensor<D>>) -> Tensor<D> {
    if parts.len() == 1 {
        return parts.remove(0);
    }
    Tensor::cat(parts, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_batch_in_order_and_near_equal() {
        assert_eq!(chunk_ranges(4, 2), [(0, 2), (2, 2)]);
        assert_eq!(chunk_ranges(5, 2), [(0, 3), (3, 2)]);
        assert_eq!(chunk_ranges(3, 3), [(0, 1), (1, 1), (2, 1)]);
        assert_eq!(chunk_ranges(7, 1), [(0, 7)]);
    }

    #[test]
    fn every_chunk_runs_on_one_thread_of_its_own_and_results_keep_batch_order() {
        let pool = ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        // The device of a computed tensor, as the encoder sees it.
        let device = Tensor::<1>::zeros([2], &Device::flex()).exp().device();
        let results = pool.install(|| {
            split_batch(&device, 5, |start, len| {
                let name = std::thread::current().name().map(str::to_owned);
                (start, len, rayon::current_num_threads(), name)
            })
        });
        let ranges: Vec<_> = results.iter().map(|r| (r.0, r.1)).collect();
        assert_eq!(ranges, [(0, 3), (3, 2)]);
        assert!(results.iter().all(|r| r.2 == 1), "{results:?}");
        let names: Vec<_> = results.iter().map(|r| r.3.clone().unwrap()).collect();
        assert_eq!(names, ["dyad-batch-0", "dyad-batch-1"]);
        // One thread, or a batch of one: no split, the caller's pool.
        let one = pool.install(|| split_batch(&device, 1, |s, l| (s, l)));
        assert_eq!(one, [(0, 1)]);
        let single = ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        assert_eq!(single.install(|| chunk_count(&device, 4)), 1);
    }

    #[test]
    fn a_panic_in_a_chunk_reaches_the_caller() {
        let pool = ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let device = Device::flex();
        let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            pool.install(|| {
                split_batch(&device, 2, |start, _| {
                    assert!(start == 0, "chunk at {start} fails");
                })
            })
        }));
        assert!(caught.is_err());
    }
}
