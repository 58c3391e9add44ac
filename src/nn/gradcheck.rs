//! Central finite differences, for checking hand-written gradients.

/// Central-difference gradient of `f` at `x` with step `h` for the coordinates `idx`.
pub fn numeric_grad(
    f: &mut dyn FnMut(&[f64]) -> f64,
    x: &[f64],
    h: f64,
    idx: &[usize],
) -> Vec<f64> {
    let mut xp = x.to_vec();
    idx.iter()
        .map(|&i| {
            let xi = x[i];
            xp[i] = xi + h;
            let fp = f(&xp);
            xp[i] = xi - h;
            let fm = f(&xp);
            xp[i] = xi;
            (fp - fm) / (2.0 * h)
        })
        .collect()
}

/// Largest `|a - n| / max(|a|, |n|, floor)` over the pairs: the relative error of an analytic
/// gradient `a` against a numeric one `n`, with `floor` guarding entries that are ~0.
pub fn max_rel_error(analytic: &[f64], numeric: &[f64], floor: f64) -> f64 {
    analytic
        .iter()
        .zip(numeric)
        .map(|(a, n)| (a - n).abs() / a.abs().max(n.abs()).max(floor))
        .fold(0.0, f64::max)
}
