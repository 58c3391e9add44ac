//! Symbol-recognition baselines on a prepared dataset: how hard is each dataset's recognition
//! part, independent of any parser. Centroids and 1-NN live in [`super::dataset`]; this is a
//! multinomial logistic regression on HoG (the calibration point the issue quotes: about 0.80
//! symbol-class accuracy on CROHME).

use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::SeedableRng;

use super::dataset::{Dataset, Split};

/// Settings of [`logistic_regression_accuracy`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogRegOptions {
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f32,
    /// L2 penalty on the weights.
    pub l2: f32,
    pub seed: u64,
}

impl Default for LogRegOptions {
    fn default() -> Self {
        LogRegOptions {
            epochs: 40,
            batch: 32,
            learning_rate: 0.05,
            l2: 1e-4,
            seed: 1,
        }
    }
}

/// Trains softmax regression on the HoG columns of the train split (features standardised with
/// train statistics, minibatch SGD, seeded shuffles) and returns (accuracy, symbols) on `eval`.
pub fn logistic_regression_accuracy(ds: &Dataset, eval: Split, o: &LogRegOptions) -> (f64, usize) {
    let d = ds.meta.hog_dim;
    let k = ds.meta.classes.len();
    let train: Vec<(&[f32], usize)> = ds
        .split(Split::Train)
        .flat_map(|e| e.symbols.iter().map(|s| (&s.features[..d], s.class_id)))
        .collect();
    if train.is_empty() {
        return (0.0, 0);
    }
    let n = train.len() as f32;
    let mut mean = vec![0f32; d];
    let mut sd = vec![0f32; d];
    for (x, _) in &train {
        for j in 0..d {
            mean[j] += x[j] / n;
        }
    }
    for (x, _) in &train {
        for j in 0..d {
            sd[j] += (x[j] - mean[j]).powi(2) / n;
        }
    }
    sd.iter_mut().for_each(|s| *s = s.sqrt().max(1e-3));
    let standard = |x: &[f32]| -> Vec<f32> { (0..d).map(|j| (x[j] - mean[j]) / sd[j]).collect() };
    let xs: Vec<Vec<f32>> = train.iter().map(|(x, _)| standard(x)).collect();
    let ys: Vec<usize> = train.iter().map(|t| t.1).collect();
    // Weights k x (d + 1), the last column the bias.
    let w_len = d + 1;
    let mut w = vec![0f32; k * w_len];
    let mut order: Vec<usize> = (0..xs.len()).collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(o.seed);
    let mut p = vec![0f32; k];
    let mut grad = vec![0f32; k * w_len];
    let scores = |w: &[f32], x: &[f32], out: &mut [f32]| {
        for (c, s) in out.iter_mut().enumerate() {
            let row = &w[c * w_len..(c + 1) * w_len];
            *s = row[d] + row[..d].iter().zip(x).map(|(a, b)| a * b).sum::<f32>();
        }
    };
    for epoch in 0..o.epochs {
        order.shuffle(&mut rng);
        let lr = o.learning_rate / (1.0 + epoch as f32 * 0.1);
        for chunk in order.chunks(o.batch) {
            grad.iter_mut().for_each(|g| *g = 0.0);
            for &i in chunk {
                scores(&w, &xs[i], &mut p);
                let m = p.iter().copied().fold(f32::MIN, f32::max);
                let z: f32 = p
                    .iter_mut()
                    .map(|s| {
                        *s = (*s - m).exp();
                        *s
                    })
                    .sum();
                for c in 0..k {
                    let g = p[c] / z - if c == ys[i] { 1.0 } else { 0.0 };
                    let row = &mut grad[c * w_len..(c + 1) * w_len];
                    for j in 0..d {
                        row[j] += g * xs[i][j];
                    }
                    row[d] += g;
                }
            }
            let b = chunk.len() as f32;
            for (wi, gi) in w.iter_mut().zip(&grad) {
                *wi -= lr * (gi / b + o.l2 * *wi);
            }
        }
    }
    let (mut right, mut total) = (0usize, 0usize);
    for s in ds.split(eval).flat_map(|e| &e.symbols) {
        scores(&w, &standard(&s.features[..d]), &mut p);
        let best = p
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(c, _)| c);
        total += 1;
        right += usize::from(best == Some(s.class_id));
    }
    (
        if total == 0 {
            0.0
        } else {
            right as f64 / total as f64
        },
        total,
    )
}
