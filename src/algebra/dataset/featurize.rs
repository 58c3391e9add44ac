//! Featurising ink: each symbol rendered, its HoG, geometry and online features computed at
//! their stored precision, and the expressions collected into an in-memory [`Dataset`].

use std::collections::{BTreeSet, HashMap};

use image::GrayImage;

use super::format::{dequantize, quantize, FORMAT_VERSION};
use super::{Dataset, DatasetMeta, Expression, Split, Symbol};
use crate::algebra::convert::{BBox, DEP_LABELS};
use crate::algebra::features::{geometry, Featurizer, GEOMETRY_DIM, GEOMETRY_NAMES};
use crate::algebra::ink::{self, ink_features, INK_DIM};
use crate::algebra::InkExpression;
use crate::Result;

/// One symbol's features as a prepared dataset stores them.
pub struct SymbolFeatures {
    /// HoG (at the stored 8-bit precision) followed by the geometry.
    pub features: Vec<f32>,
    pub geometry: [f32; GEOMETRY_DIM],
    /// Online features, at their stored 8-bit precision.
    pub ink: Vec<f32>,
    pub image: GrayImage,
}

/// The features of one expression's symbols, from their strokes and boxes.
pub fn symbol_features(
    fz: &Featurizer,
    strokes: &[&[Vec<[f64; 2]>]],
    boxes: &[BBox],
) -> Result<Vec<SymbolFeatures>> {
    let geo = geometry(boxes);
    strokes
        .iter()
        .zip(geo)
        .map(|(s, g)| {
            let img = fz.render(s);
            let mut features: Vec<f32> = fz
                .hog(&img)?
                .into_iter()
                .map(|v| dequantize(quantize(v)))
                .collect();
            features.extend_from_slice(&g);
            let ink = ink_features(s)
                .into_iter()
                .map(|v| ink::dequantize(ink::quantize(v)))
                .collect();
            Ok(SymbolFeatures {
                features,
                geometry: g,
                ink,
                image: img,
            })
        })
        .collect()
}

/// Featurises ink expressions (in the given order) into a dataset; `splits[i]` is the split of
/// `expressions[i]`.
pub fn featurize(
    name: &str,
    source: &str,
    seed: u64,
    expressions: &[InkExpression],
    splits: &[Split],
    fz: &Featurizer,
    progress: bool,
) -> Result<Dataset> {
    assert_eq!(expressions.len(), splits.len(), "one split per expression");
    let classes: Vec<String> = expressions
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| s.class.clone()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let class_index: HashMap<&str, usize> = classes
        .iter()
        .enumerate()
        .map(|(i, c)| (c.as_str(), i))
        .collect();
    let bar = crate::algebra::progress_bar(expressions.len() as u64, "rendering + HoG", progress);
    let mut out = Vec::with_capacity(expressions.len());
    let mut images = Vec::with_capacity(expressions.len());
    for (e, &split) in expressions.iter().zip(splits) {
        let strokes: Vec<&[Vec<[f64; 2]>]> =
            e.symbols.iter().map(|s| s.strokes.as_slice()).collect();
        let boxes: Vec<_> = e.symbols.iter().map(|s| s.bbox).collect();
        let featured = symbol_features(fz, &strokes, &boxes)?;
        let mut symbols = Vec::with_capacity(e.symbols.len());
        let mut imgs = Vec::with_capacity(e.symbols.len());
        for (s, f) in e.symbols.iter().zip(featured) {
            symbols.push(Symbol {
                class: s.class.clone(),
                class_id: class_index[s.class.as_str()],
                source_id: s.source_id.clone(),
                geometry: f.geometry,
                features: f.features,
                ink: f.ink,
            });
            imgs.push(f.image);
        }
        out.push(Expression {
            id: e.id.clone(),
            writer: e.writer.clone(),
            split,
            latex: e.latex.clone(),
            symbols,
            tree: e.tree.clone(),
        });
        images.push(imgs);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut feature_names: Vec<String> = (0..fz.hog_dim()).map(|i| format!("hog{i}")).collect();
    feature_names.extend(GEOMETRY_NAMES.iter().map(|s| s.to_string()));
    let meta = DatasetMeta {
        format_version: FORMAT_VERSION,
        name: name.to_string(),
        source: source.to_string(),
        seed,
        split_scheme: Default::default(),
        image_size: fz.render.size,
        margin: fz.render.margin,
        stroke_width: fz.render.stroke_width,
        hog: fz.hog,
        hog_dim: fz.hog_dim(),
        feature_dim: fz.dim(),
        feature_names,
        ink_dim: INK_DIM,
        classes,
        labels: DEP_LABELS.iter().map(|s| s.to_string()).collect(),
        expressions: out.len(),
        symbols: out.iter().map(|e| e.symbols.len()).sum(),
    };
    Ok(Dataset {
        meta,
        expressions: out,
        images: Some(images),
        dir: None,
    })
}
