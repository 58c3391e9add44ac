//! The generator's seeded draws: one xoshiro256++ stream, normal and uniform variates, and a
//! weighted pick.

use std::f64::consts::PI;

use rand::rngs::Xoshiro256PlusPlus;
use rand::RngExt;

pub(super) type Rng = Xoshiro256PlusPlus;

pub(super) fn normal(rng: &mut Rng) -> f64 {
    // Box-Muller; 1 - u keeps the log finite.
    let u: f64 = rng.random();
    let v: f64 = rng.random();
    (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * PI * v).cos()
}

pub(super) fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

pub(super) fn pick<T: Copy>(rng: &mut Rng, items: &[(T, f64)]) -> T {
    let total: f64 = items.iter().map(|x| x.1).sum();
    let mut r = uniform(rng, 0.0, total);
    for (x, w) in items {
        if r < *w {
            return *x;
        }
        r -= w;
    }
    items[items.len() - 1].0
}
