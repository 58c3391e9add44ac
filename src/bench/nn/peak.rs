//! The practical and theoretical f32 peak of one core, for reading the other figures.

use ndarray::{linalg::general_mat_mul, Array2};

use super::harness::time_ms;
use crate::Result;

/// Measured f32 peak of one core, the same product split over the current threads, and the
/// theoretical peak of one core.
pub(super) fn peak(repeats: usize) -> Result<(f64, f64, Option<f64>, String)> {
    let n = 1024;
    let a = Array2::<f32>::from_elem((n, n), 0.5);
    let b = Array2::<f32>::from_elem((n, n), 0.25);
    let mut c = Array2::<f32>::zeros((n, n));
    let ms = time_ms(repeats.max(3), || {
        general_mat_mul(1.0, &a, &b, 0.0, &mut c);
        Ok(c[[0, 0]])
    })?;
    let measured = 2.0 * (n as f64).powi(3) / (ms * 1e6);
    let ms_threads = time_ms(repeats.max(3), || {
        crate::nn::gemm::gemm(1.0, &a, &b, 0.0, &mut c);
        Ok(c[[0, 0]])
    })?;
    let measured_threads = 2.0 * (n as f64).powi(3) / (ms_threads * 1e6);
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mhz = info
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .and_then(|v| v.trim().parse::<f64>().ok());
    let flags = info.lines().find(|l| l.starts_with("flags")).unwrap_or("");
    let lanes = if flags.split_whitespace().any(|f| f == "avx512f") {
        16.0
    } else if flags.split_whitespace().any(|f| f == "fma") {
        8.0
    } else {
        4.0
    };
    let theoretical = mhz.map(|m| m / 1e3 * lanes * 2.0 * 2.0);
    let note = format!(
        "measured: one thread (and split over the threads by nn::gemm), 1024^3 sgemm through ndarray/matrixmultiply; theoretical: one core at the \
         /proc/cpuinfo clock ({} MHz) x {lanes} f32 lanes x 2 (FMA) x 2 FMA units (assumed); the machine has {} logical CPUs",
        mhz.map_or("?".to_string(), |m| format!("{m:.0}")),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    Ok((measured, measured_threads, theoretical, note))
}
