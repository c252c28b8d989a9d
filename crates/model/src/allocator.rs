//! Keeping freed memory in the process: an allocator setting for inference and training loops.
//!
//! Every tensor op on Flex allocates its output; at the paper size most outputs are 0.4-3 MB,
//! above glibc's threshold for serving an allocation with its own `mmap`. Each such buffer is
//! returned to the kernel when dropped and faulted in page by page when the next one is
//! allocated: about a million page faults per 8-step window, measured here, and 10-20 % of a
//! window's CPU time (one thread: 1370 -> 1120 ms CPU per paper-size window; indicative, on a
//! busy machine). Training is hit harder: at the paper size and batch 64 the step's
//! activations are 10-40 MB each, and a step went from 8.46 s to 6.92 s with the setting (2
//! threads, `benches/train_step.rs` of dyad-train, the same hour; 7 % at batch 8), which is
//! why a window cost more at batch 64 than at batch 8 before. [`keep_freed_memory`] raises
//! glibc's mmap and trim thresholds so that freed buffers stay in the heap and are reused by
//! the next step. The cost: the process keeps its peak heap instead of returning it (tens of
//! MB for inference; for large training batches the peak of a step). Setting it is the
//! binary's decision, once at start-up (`dyad` does, for every command); the same effect
//! without code: `MALLOC_MMAP_THRESHOLD_=268435456 MALLOC_TRIM_THRESHOLD_=1073741824
//! MALLOC_TOP_PAD_=67108864`.

/// Largest allocation served from the heap instead of its own mapping (256 MiB).
const MMAP_THRESHOLD: i32 = 256 << 20;
/// Free heap top kept before returning memory to the kernel (1 GiB).
const TRIM_THRESHOLD: i32 = 1 << 30;
/// Extra heap requested with each growth (64 MiB), so growth is rare.
const TOP_PAD: i32 = 64 << 20;

/// Raises glibc's mmap and trim thresholds (see the module docs); returns whether the
/// allocator took the settings (false on other C libraries and platforms, where it does
/// nothing).
pub fn keep_freed_memory() -> bool {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes glibc malloc's tuning parameters; it is safe to call
        // at any time, from any thread, and rejects invalid values by returning 0.
        #[allow(unsafe_code)]
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                && libc::mallopt(libc::M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1
                && libc::mallopt(libc::M_TOP_PAD, TOP_PAD) == 1
        }
    }
    #[cfg(not(all(target_os = "linux", target_env = "gnu")))]
    {
        let _ = (MMAP_THRESHOLD, TRIM_THRESHOLD, TOP_PAD);
        false
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn glibc_takes_the_settings() {
        let applied = super::keep_freed_memory();
        assert_eq!(applied, cfg!(all(target_os = "linux", target_env = "gnu")));
    }
}
