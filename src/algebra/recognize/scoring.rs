//! Scoring posteriors: the most probable classes and the fraction right.

use ndarray::ArrayView2;

/// The column of the highest value of each row (the first of equal ones).
pub fn most_probable(posteriors: ArrayView2<f32>) -> Vec<usize> {
    posteriors
        .rows()
        .into_iter()
        .map(|r| {
            r.iter()
                .enumerate()
                .fold((0, f32::MIN), |b, (i, &v)| if v > b.1 { (i, v) } else { b })
                .0
        })
        .collect()
}

/// Fraction of predictions equal to their label.
pub fn fraction_right(predicted: &[usize], y: &[usize]) -> f64 {
    let right = predicted.iter().zip(y).filter(|(p, y)| p == y).count();
    right as f64 / y.len().max(1) as f64
}
