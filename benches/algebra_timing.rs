//! Times rasterisation and HoG per symbol, and loading the committed synthetic set.
//! `cargo bench --bench algebra_timing -- [DATASET_DIR...]` (default: data/synthetic)

use std::path::Path;
use std::time::Instant;

use aggrevated::algebra::dataset::Dataset;
use aggrevated::algebra::features::Featurizer;
use aggrevated::algebra::synth::{generate, SynthOptions};

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> aggrevated::Result<()> {
    let fz = Featurizer::default();
    let ink = generate(&SynthOptions::default(), false)?;
    let strokes: Vec<&Vec<Vec<[f64; 2]>>> = ink
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| &s.strokes))
        .collect();
    let (mut render, mut hog) = (Vec::new(), Vec::new());
    for _ in 0..5 {
        let t = Instant::now();
        let imgs: Vec<_> = strokes.iter().map(|s| fz.render(s)).collect();
        render.push(t.elapsed().as_secs_f64() / strokes.len() as f64 * 1e6);
        let t = Instant::now();
        let mut total = 0usize;
        for im in &imgs {
            total += fz.hog(im)?.len();
        }
        hog.push(t.elapsed().as_secs_f64() / strokes.len() as f64 * 1e6);
        assert_eq!(total, imgs.len() * fz.hog_dim());
    }
    println!(
        "{} symbols: render {:.1} us, HoG ({} values) {:.1} us per symbol (median of 5)",
        strokes.len(),
        median(render),
        fz.hog_dim(),
        median(hog)
    );
    let mut dirs: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--")) // `cargo bench` passes `--bench`
        .collect();
    if dirs.is_empty() {
        dirs.push(concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic").to_string());
    }
    for dir in dirs {
        let mut load = Vec::new();
        let mut n = 0;
        for _ in 0..5 {
            let t = Instant::now();
            let ds = Dataset::load(Path::new(&dir))?;
            load.push(t.elapsed().as_secs_f64() * 1e3);
            n = ds.meta.symbols;
        }
        println!(
            "load {dir} ({n} symbols): {:.1} ms (median of 5)",
            median(load)
        );
    }
    Ok(())
}
