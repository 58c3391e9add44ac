//! Process-wide settings the binary makes first, before any thread starts.
//!
//! The C allocator, for training's allocation pattern: every gradient pass allocates and frees buffers of hundreds of KB to a few MB (LSTM
//! activations, minibatch matrices). glibc's defaults give the larger ones their own `mmap` and
//! return freed memory at the heap's top to the kernel, so each pass faults the same pages in
//! again, zeroed by the kernel, a large share of a run's time (docs/results.md, "Speed"). The
//! settings below keep that memory in the process; results do not depend on them.

/// Serves allocations up to 32 MiB (glibc's largest threshold) from the heap and keeps freed
/// memory in the process. A no-op where the C library is not glibc.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        // SAFETY: mallopt only changes allocator parameters; called before any thread starts.
        unsafe {
            libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
            libc::mallopt(libc::M_TRIM_THRESHOLD, i32::MAX);
        }
    }
}

/// Writing to a closed pipe ends the process quietly, as it does for other command-line tools
/// (`aggrevated eval ... | head`). Rust ignores SIGPIPE, so each `println!` after the reader
/// has gone would panic instead. Files are written whole or not at all (a temporary file
/// renamed into place), so ending mid-output loses none.
pub fn end_quietly_on_closed_pipe() {
    #[cfg(unix)]
    {
        // SAFETY: restores the default action of one signal; called before any thread starts.
        unsafe {
            libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        }
    }
}
