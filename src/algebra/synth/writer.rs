//! Procedural writers: each one's style, how it draws one symbol (allograph choice, noise,
//! pen), how it lays out an equation's baselines, and the ink expression it writes.

use std::f64::consts::PI;

use rand::RngExt;

use super::allographs::{allographs, metrics, CLASSES};
use super::grammar::{latex, Atom};
use super::random::{normal, uniform, Rng};
use super::strokes::Stroke;
use crate::algebra::convert::{convert, xmin_order, BBox};
use crate::algebra::lg::{LayoutTree, Relation};
use crate::algebra::{InkExpression, InkSymbol};

#[derive(Clone, Debug)]
pub(super) struct Writer {
    id: String,
    slant: f64,
    /// Narrow or wide writing: multiplies every symbol's width.
    aspect: f64,
    size: f64,
    origin: [f64; 2],
    pen: f64,
    jitter: f64,
    elastic: f64,
    gap: f64,
    drift: f64,
    wave: f64,
    wave_phase: f64,
    /// Preferred allograph per class (index into `allographs`), taken with probability 0.8.
    prefs: Vec<usize>,
}

pub(super) fn new_writer(rng: &mut Rng, k: usize) -> Writer {
    let prefs = CLASSES
        .iter()
        .map(|c| rng.random_range(0..allographs(c).len()))
        .collect();
    Writer {
        id: format!("synth-w{k:03}"),
        slant: normal(rng) * 0.12,
        aspect: (1.0 + 0.1 * normal(rng)).clamp(0.75, 1.25),
        size: uniform(rng, 20.0, 200.0),
        origin: [uniform(rng, 0.0, 5000.0), uniform(rng, 0.0, 5000.0)],
        pen: if rng.random_bool(0.4) {
            0.0
        } else {
            uniform(rng, 0.02, 0.07)
        },
        jitter: uniform(rng, 0.004, 0.02),
        elastic: uniform(rng, 0.01, 0.06),
        gap: uniform(rng, 0.15, 0.45),
        drift: normal(rng) * 0.03,
        wave: uniform(rng, 0.0, 0.12),
        wave_phase: uniform(rng, 0.0, 2.0 * PI),
        prefs,
    }
}

/// One placed symbol: strokes in final coordinates and its layout parent.
struct Placed {
    class: &'static str,
    strokes: Vec<Stroke>,
    parent: Option<(usize, Relation)>,
}

pub(super) fn draw(
    rng: &mut Rng,
    w: &Writer,
    class: &'static str,
    x0: f64,
    base: f64,
    scale: f64,
) -> (Vec<Stroke>, f64) {
    let (width, top, bottom) = metrics(class);
    let ci = CLASSES
        .iter()
        .position(|c| *c == class)
        .expect("known class");
    let glyphs = allographs(class);
    let g = if rng.random_bool(0.8) {
        w.prefs[ci]
    } else {
        rng.random_range(0..glyphs.len())
    };
    let glyph = &glyphs[g];
    let s = scale * (1.0 + 0.07 * normal(rng)).clamp(0.75, 1.25);
    let aspect = w.aspect * (1.0 + 0.1 * normal(rng)).clamp(0.7, 1.3);
    let (bw, bh) = (width * s * aspect, (bottom - top).max(0.02) * s);
    let (bx, by) = (
        x0 + 0.04 * scale * normal(rng),
        base + top * s + 0.05 * scale * normal(rng),
    );
    let rot = 0.05 * normal(rng);
    let (cr, sr) = (rot.cos(), rot.sin());
    let amp = w.elastic * (1.0 + 0.3 * normal(rng)).max(0.0);
    let (f1, f2) = (uniform(rng, 0.5, 1.5), uniform(rng, 0.5, 1.5));
    let (p1, p2) = (uniform(rng, 0.0, 1.0), uniform(rng, 0.0, 1.0));
    let mut strokes = Vec::new();
    for st in glyph {
        let mut out: Stroke = Vec::with_capacity(st.len());
        for p in st {
            // Elastic field, rotation about the centre and jitter in the unit box.
            let u = p[0] + amp * (2.0 * PI * (f1 * p[1] + p1)).sin();
            let v = p[1] + amp * (2.0 * PI * (f2 * p[0] + p2)).sin();
            let (du, dv) = (u - 0.5, v - 0.5);
            let u = 0.5 + cr * du - sr * dv * (bh / bw.max(1e-9)).min(4.0) + w.jitter * normal(rng);
            let v = 0.5 + sr * du * (bw / bh.max(1e-9)).min(4.0) + cr * dv + w.jitter * normal(rng);
            let y = by + v * bh;
            let x = bx + u * bw - w.slant * (y - base);
            let y = y + w.drift * x + w.wave * (x / 6.0 + w.wave_phase).sin();
            out.push([x, y]);
        }
        strokes.push(out);
    }
    if w.pen > 0.0 {
        let d = w.pen * scale;
        let doubled: Vec<Stroke> = strokes
            .iter()
            .map(|s| s.iter().map(|p| [p[0] + d * 0.7, p[1] + d * 0.7]).collect())
            .collect();
        strokes.extend(doubled);
    }
    let scaled = strokes
        .into_iter()
        .map(|s| {
            s.into_iter()
                .map(|p| [w.origin[0] + p[0] * w.size, w.origin[1] + p[1] * w.size])
                .collect()
        })
        .collect();
    (scaled, bw)
}

#[allow(clippy::too_many_arguments)] // the recursion's state, kept explicit
fn place(
    rng: &mut Rng,
    w: &Writer,
    line: &[Atom],
    x: &mut f64,
    base: f64,
    scale: f64,
    mut parent: Option<(usize, Relation)>,
    out: &mut Vec<Placed>,
) {
    for a in line {
        let (strokes, width) = draw(rng, w, a.class, *x, base, scale);
        let me = out.len();
        out.push(Placed {
            class: a.class,
            strokes,
            parent,
        });
        *x += width;
        let (_, top, _) = metrics(a.class);
        let after = *x;
        let mut end = after;
        for (nested, rel, b) in [
            (&a.sub, Relation::Sub, base + 0.35 * scale),
            (&a.sup, Relation::Sup, base + top * scale * 0.55),
        ] {
            if nested.is_empty() {
                continue;
            }
            let mut nx = after + 0.05 * scale;
            place(
                rng,
                w,
                nested,
                &mut nx,
                b,
                scale * 0.6,
                Some((me, rel)),
                out,
            );
            end = end.max(nx);
        }
        *x = end + w.gap * scale * (1.0 + 0.25 * normal(rng)).max(0.1);
        parent = Some((me, Relation::Right));
    }
}

/// Writes one equation; `None` when the ink happens to make the tree non-projective.
pub(super) fn write_equation(
    rng: &mut Rng,
    w: &Writer,
    eq: &[Atom],
    id: String,
) -> Option<InkExpression> {
    let mut placed = Vec::new();
    place(rng, w, eq, &mut 0.0, 0.0, 1.0, None, &mut placed);
    let edges: Vec<(usize, usize, Relation)> = placed
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.parent.map(|(q, r)| (q, i, r)))
        .collect();
    let layout = LayoutTree::from_edges(placed.len(), &edges).expect("generated layouts are trees");
    let mut first = 0;
    let symbols: Vec<InkSymbol> = placed
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            let n = p.strokes.len();
            let s = InkSymbol {
                class: p.class.to_string(),
                source_id: format!("s{i}"),
                trace_ids: (first..first + n).map(|t| t.to_string()).collect(),
                first_stroke: first,
                bbox: BBox::of_points(p.strokes.iter().flatten()).expect("glyphs have points"),
                strokes: p.strokes,
            };
            first += n;
            s
        })
        .collect();
    let x_min: Vec<f64> = symbols.iter().map(|s| s.bbox.x_min).collect();
    let fs: Vec<usize> = symbols.iter().map(|s| s.first_stroke).collect();
    let order = xmin_order(&x_min, &fs);
    let classes: Vec<String> = symbols.iter().map(|s| s.class.clone()).collect();
    let conv = convert(&classes, &layout, &order);
    if !conv.tree.is_projective() {
        return None;
    }
    let mut relations: Vec<Relation> = layout.parent.iter().flatten().map(|&(_, r)| r).collect();
    relations.sort();
    relations.dedup();
    let mut by_obj: Vec<Option<InkSymbol>> = symbols.into_iter().map(Some).collect();
    Some(InkExpression {
        id,
        writer: w.id.clone(),
        latex: latex(eq),
        symbols: order.iter().map(|&i| by_obj[i].take().unwrap()).collect(),
        tree: conv.tree,
        layout_heads: conv.layout_heads,
        layout_labels: conv.layout_labels,
        relations,
    })
}
