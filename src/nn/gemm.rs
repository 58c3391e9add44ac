//! The large matrix products on both cores: C's columns in two halves, computed by
//! `rayon::join`. Each element of C is the same sum in the same order as in one
//! `general_mat_mul` (the split moves columns between threads; the packing and the k-blocking
//! are the product's own), so results are bit-identical to it at any thread count.

use ndarray::linalg::general_mat_mul;
use ndarray::{s, ArrayBase, Data, DataMut, Ix2};

use super::real::Real;

/// Below this many multiply-adds a product stays on one thread (a join costs microseconds).
const SPLIT_WORK: usize = 1 << 21;

/// `c = alpha a b + beta c`, split by columns when large.
pub fn gemm<F, S1, S2, S3>(
    alpha: F,
    a: &ArrayBase<S1, Ix2>,
    b: &ArrayBase<S2, Ix2>,
    beta: F,
    c: &mut ArrayBase<S3, Ix2>,
) where
    F: Real,
    S1: Data<Elem = F>,
    S2: Data<Elem = F>,
    S3: DataMut<Elem = F>,
{
    let (m, k) = a.dim();
    let n = b.ncols();
    if m * n * k < SPLIT_WORK || n < 32 {
        general_mat_mul(alpha, a, b, beta, c);
        return;
    }
    // A multiple of 16 keeps the left half's panels whole for the 8- and 16-wide kernels.
    let mid = (n / 2) & !15;
    let a = a.view();
    let (b0, b1) = (b.slice(s![.., ..mid]), b.slice(s![.., mid..]));
    let (mut c0, mut c1) = c.view_mut().split_at(ndarray::Axis(1), mid);
    rayon::join(
        || general_mat_mul(alpha, &a, &b0, beta, &mut c0),
        || general_mat_mul(alpha, &a, &b1, beta, &mut c1),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_split_product_is_bit_identical_to_one_product() {
        let mut rng = StdRng::seed_from_u64(3);
        for &(m, k, n) in &[
            (1010, 972, 512),
            (50, 972, 1000),
            (37, 129, 1003),
            (972, 1010, 4),
            (300, 70, 333),
        ] {
            let a = Array2::from_shape_fn((m, k), |_| rng.random_range(-1.0..1.0f32));
            let b = Array2::from_shape_fn((k, n), |_| rng.random_range(-1.0..1.0f32));
            let c0 = Array2::from_shape_fn((m, n), |_| rng.random_range(-1.0..1.0f32));
            let mut want = c0.clone();
            general_mat_mul(0.7, &a, &b, 1.0, &mut want);
            let mut got = c0.clone();
            gemm(0.7, &a, &b, 1.0, &mut got);
            assert!(
                want.iter()
                    .zip(&got)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{m}x{k}x{n}"
            );
            // A transposed operand, as the weight gradients take it: a^T d into (k, n).
            let d = Array2::from_shape_fn((m, n), |_| rng.random_range(-1.0..1.0f32));
            let mut want_t = Array2::zeros((k, n));
            general_mat_mul(1.0, &a.t(), &d, 0.0, &mut want_t);
            let mut got_t = Array2::from_elem((k, n), f32::NAN);
            gemm(1.0, &a.t(), &d, 0.0, &mut got_t);
            assert!(
                want_t
                    .iter()
                    .zip(&got_t)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "{k}x{m}x{n} transposed"
            );
        }
    }
}
