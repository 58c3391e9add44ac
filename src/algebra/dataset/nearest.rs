//! Nearest-centroid and nearest-neighbour symbol classification on a dataset's features:
//! diagnostics of how hard its symbol recognition is, independent of any parser.

use super::{Dataset, Split, Symbol};

/// Nearest-centroid symbol classification: centroids of each class over the train split,
/// accuracy on `eval`. `hog_only` leaves the geometry columns out. Returns (accuracy, symbols
/// evaluated); a diagnostic of how hard recognition is on a dataset.
pub fn nearest_centroid_accuracy(ds: &Dataset, eval: Split, hog_only: bool) -> (f64, usize) {
    let dim = if hog_only {
        ds.meta.hog_dim
    } else {
        ds.meta.feature_dim
    };
    let k = ds.meta.classes.len();
    let mut sum = vec![0f64; k * dim];
    let mut count = vec![0usize; k];
    for s in ds.split(Split::Train).flat_map(|e| &e.symbols) {
        count[s.class_id] += 1;
        for (a, &v) in sum[s.class_id * dim..(s.class_id + 1) * dim]
            .iter_mut()
            .zip(&s.features[..dim])
        {
            *a += v as f64;
        }
    }
    for c in 0..k {
        if count[c] > 0 {
            sum[c * dim..(c + 1) * dim]
                .iter_mut()
                .for_each(|a| *a /= count[c] as f64);
        }
    }
    let (mut right, mut n) = (0usize, 0usize);
    for s in ds.split(eval).flat_map(|e| &e.symbols) {
        let best = (0..k)
            .filter(|&c| count[c] > 0)
            .map(|c| {
                let d: f64 = sum[c * dim..(c + 1) * dim]
                    .iter()
                    .zip(&s.features[..dim])
                    .map(|(m, &v)| (m - v as f64).powi(2))
                    .sum();
                (d, c)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        n += 1;
        right += usize::from(best.map(|b| b.1) == Some(s.class_id));
    }
    (if n == 0 { 0.0 } else { right as f64 / n as f64 }, n)
}

/// 1-nearest-neighbour symbol classification (squared Euclidean on HoG, train split as the
/// memory), accuracy on `eval`; a stronger companion of [`nearest_centroid_accuracy`].
pub fn nearest_neighbour_accuracy(ds: &Dataset, eval: Split) -> (f64, usize) {
    let dim = ds.meta.hog_dim;
    let train: Vec<&Symbol> = ds.split(Split::Train).flat_map(|e| &e.symbols).collect();
    let (mut right, mut n) = (0usize, 0usize);
    for s in ds.split(eval).flat_map(|e| &e.symbols) {
        let best = train
            .iter()
            .map(|t| {
                let d: f32 = t.features[..dim]
                    .iter()
                    .zip(&s.features[..dim])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                (d, t.class_id)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        n += 1;
        right += usize::from(best.map(|b| b.1) == Some(s.class_id));
    }
    (if n == 0 { 0.0 } else { right as f64 / n as f64 }, n)
}
