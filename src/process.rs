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

/// The memory the kernel says can be allocated without swapping (`MemAvailable` in
/// /proc/meminfo), in bytes; None where that is not known.
pub fn available_memory() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// Error unless `needed` bytes fit in `available` (unknown: no check), naming `what`.
pub fn check_fits(what: &str, needed: u128, available: Option<u64>) -> crate::Result<()> {
    match available {
        Some(a) if needed > u128::from(a) => {
            let gib = |b: u128| b as f64 / (1u128 << 30) as f64;
            Err(crate::Error::invalid(format!(
                "{what} needs about {:.1} GiB, and this machine has {:.1} GiB available",
                gib(needed),
                gib(u128::from(a))
            )))
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_need_beyond_the_available_memory_is_an_error_naming_both() {
        assert!(check_fits("x", 10, Some(10)).is_ok());
        assert!(check_fits("x", 1 << 40, None).is_ok());
        let e = check_fits("training", 3 << 30, Some(1 << 30))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("training needs about 3.0 GiB") && e.contains("1.0 GiB available"),
            "{e}"
        );
        assert!(available_memory().is_none_or(|b| b > 0));
    }
}
