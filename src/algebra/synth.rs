//! Synthetic handwritten algebra equations: a grammar of equations in the style of the
//! AggreVaTeD paper's data, laid out as symbol layout trees (Right/Sup/Sub only), written by
//! procedural writers, and converted with the same rules as CROHME.
//!
//! Every symbol class has several allographs (stroke models in a unit box, y down). A writer
//! has a slant, a size, a pen width (drawn as a doubled stroke, so it survives the rasteriser's
//! fixed pixel width), jitter, elastic distortion, spacing, baseline drift and preferred
//! allographs; each symbol adds its own noise (aspect, scale, rotation, offset). Confusable
//! pairs share allographs on purpose: `1`/`l` (a plain bar), `0`/`o` (an ellipse; only the
//! aspect ratio differs, and noise overlaps it), `x`/`\times` (a cross; size and height differ),
//! `5`/`s`, `2`/`z` (each has an allograph drawn like the other). `-` and a fraction bar are one
//! class in CROHME and there are no fractions here, so that pair is not modelled.
//!
//! Coordinates are in x-height units times the writer's size, with a random origin, so the
//! featuriser's scale independence is exercised too. Everything is drawn from one seeded
//! xoshiro256++ stream: the same options give the same ink, bit for bit.

use std::f64::consts::PI;

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::convert::{convert, xmin_order, BBox};
use super::dataset::{featurize, split_by_writer, Dataset};
use super::features::Featurizer;
use super::lg::{LayoutTree, Relation};
use super::{InkExpression, InkSymbol};
use crate::{Error, Result};

type Rng = Xoshiro256PlusPlus;
type Stroke = Vec<[f64; 2]>;
type Glyph = Vec<Stroke>;

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SynthOptions {
    pub equations: usize,
    pub seed: u64,
    /// Equations per writer (writers = ceil(equations / this)).
    pub per_writer: usize,
    pub min_symbols: usize,
    pub max_symbols: usize,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            equations: 400,
            seed: 2017,
            per_writer: 10,
            min_symbols: 4,
            max_symbols: 22,
        }
    }
}

/// The classes the generator can write.
pub const CLASSES: [&str; 37] = [
    "0", "1", "2", "3", "4", "5", "6", "7", "8", "9", "a", "b", "c", "k", "l", "m", "n", "o", "s",
    "t", "x", "y", "z", "+", "-", "=", "\\times", "\\div", "\\neq", "\\lt", "\\gt", "\\leq",
    "\\geq", "(", ")", "[", "]",
];

// ---------------------------------------------------------------- randomness

fn normal(rng: &mut Rng) -> f64 {
    // Box-Muller; 1 - u keeps the log finite.
    let u: f64 = rng.random();
    let v: f64 = rng.random();
    (-2.0 * (1.0 - u).ln()).sqrt() * (2.0 * PI * v).cos()
}

fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    lo + (hi - lo) * rng.random::<f64>()
}

fn pick<T: Copy>(rng: &mut Rng, items: &[(T, f64)]) -> T {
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

// ---------------------------------------------------------------- grammar

/// A symbol on a baseline, with nested superscript and subscript baselines (empty = none).
#[derive(Clone, Debug)]
struct Atom {
    class: &'static str,
    sup: Vec<Atom>,
    sub: Vec<Atom>,
}

fn atom(class: &'static str) -> Atom {
    Atom {
        class,
        sup: Vec::new(),
        sub: Vec::new(),
    }
}

const DIGITS: [&str; 10] = ["0", "1", "2", "3", "4", "5", "6", "7", "8", "9"];

/// A number without leading zeros; a lone `0` only where `zero` allows it (not as a coefficient).
fn number_z(rng: &mut Rng, max_digits: usize, zero: bool) -> Vec<Atom> {
    let n = pick(rng, &[(1usize, 0.55), (2, 0.3), (3, 0.15)]);
    let n = n.min(max_digits);
    if zero && n == 1 && rng.random_bool(0.08) {
        return vec![atom("0")];
    }
    (0..n)
        .map(|k| {
            atom(
                DIGITS[if k == 0 {
                    rng.random_range(1..10)
                } else {
                    rng.random_range(0..10)
                }],
            )
        })
        .collect()
}

fn number(rng: &mut Rng, max_digits: usize) -> Vec<Atom> {
    number_z(rng, max_digits, true)
}

/// A numeric exponent: mostly one digit 2..9, sometimes two digits.
fn exponent(rng: &mut Rng) -> Vec<Atom> {
    if rng.random_bool(0.1) {
        return number_z(rng, 2, false);
    }
    vec![atom(DIGITS[rng.random_range(2..10)])]
}

fn coefficient(rng: &mut Rng) -> Vec<Atom> {
    number_z(rng, 2, false)
}

fn variable(rng: &mut Rng) -> &'static str {
    pick(
        rng,
        &[
            ("x", 0.3),
            ("y", 0.14),
            ("a", 0.09),
            ("b", 0.07),
            ("n", 0.07),
            ("z", 0.06),
            ("c", 0.05),
            ("t", 0.05),
            ("k", 0.04),
            ("m", 0.04),
            ("s", 0.04),
            ("l", 0.025),
            ("o", 0.025),
        ],
    )
}

fn factor(rng: &mut Rng, depth: usize) -> Atom {
    let mut a = atom(variable(rng));
    if rng.random_bool(if depth == 0 { 0.3 } else { 0.1 }) {
        a.sup = if depth == 0 && rng.random_bool(0.12) {
            side(rng, depth + 1)
        } else if rng.random_bool(0.2) {
            vec![atom(pick(rng, &[("n", 1.0), ("k", 0.5), ("m", 0.3)]))]
        } else {
            exponent(rng)
        };
    } else if rng.random_bool(0.15) {
        a.sub = if rng.random_bool(0.7) {
            number(rng, 1)
        } else {
            vec![atom(pick(rng, &[("n", 1.0), ("k", 0.6), ("t", 0.3)]))]
        };
    }
    a
}

fn term(rng: &mut Rng, depth: usize) -> Vec<Atom> {
    let r: f64 = rng.random();
    let mut out = Vec::new();
    if r < 0.25 {
        return number(rng, 3);
    }
    if r < 0.78 || depth >= 2 {
        if rng.random_bool(0.55) {
            out.extend(coefficient(rng));
        }
        out.push(factor(rng, depth));
        if rng.random_bool(0.22) {
            out.push(factor(rng, depth));
        }
        return out;
    }
    if rng.random_bool(0.4) {
        out.extend(coefficient(rng));
    }
    let (open, close) = if rng.random_bool(0.8) {
        ("(", ")")
    } else {
        ("[", "]")
    };
    out.push(atom(open));
    out.extend(side(rng, depth + 1));
    let mut c = atom(close);
    if rng.random_bool(0.25) {
        c.sup = exponent(rng);
    }
    out.push(c);
    out
}

fn side(rng: &mut Rng, depth: usize) -> Vec<Atom> {
    let n = if depth == 0 {
        pick(rng, &[(1usize, 0.42), (2, 0.42), (3, 0.16)])
    } else {
        pick(rng, &[(2usize, 0.75), (3, 0.25)])
    };
    let mut out = Vec::new();
    if rng.random_bool(0.1) {
        out.push(atom("-"));
    }
    for k in 0..n {
        if k > 0 {
            out.push(atom(pick(
                rng,
                &[("+", 0.45), ("-", 0.35), ("\\times", 0.12), ("\\div", 0.08)],
            )));
        }
        out.extend(term(rng, depth));
    }
    out
}

fn equation(rng: &mut Rng) -> Vec<Atom> {
    let mut eq = side(rng, 0);
    let rel = pick(
        rng,
        &[
            ("=", 0.7),
            ("\\neq", 0.05),
            ("\\lt", 0.06),
            ("\\gt", 0.06),
            ("\\leq", 0.065),
            ("\\geq", 0.065),
        ],
    );
    eq.push(atom(rel));
    if rng.random_bool(0.3) {
        eq.extend(number(rng, 2));
    } else {
        eq.extend(side(rng, 0));
    }
    eq
}

fn count(b: &[Atom]) -> usize {
    b.iter().map(|a| 1 + count(&a.sup) + count(&a.sub)).sum()
}

fn latex(b: &[Atom]) -> String {
    let mut s = String::new();
    for a in b {
        if !s.is_empty() && (a.class.starts_with('\\') || matches!(a.class, "+" | "-" | "=")) {
            s.push(' ');
        }
        s.push_str(a.class);
        if a.class.starts_with('\\') || matches!(a.class, "+" | "-" | "=") {
            s.push(' ');
        }
        if !a.sub.is_empty() {
            s.push_str(&format!("_{{{}}}", latex(&a.sub)));
        }
        if !a.sup.is_empty() {
            s.push_str(&format!("^{{{}}}", latex(&a.sup)));
        }
    }
    s.trim().replace("  ", " ")
}

// ---------------------------------------------------------------- stroke models

fn seg(a: [f64; 2], b: [f64; 2]) -> Stroke {
    let n = 8;
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect()
}

/// Elliptic arc from `d0` to `d1` degrees (y down, so increasing angles run clockwise).
fn arc(c: [f64; 2], r: [f64; 2], d0: f64, d1: f64) -> Stroke {
    let n = ((d1 - d0).abs() / 12.0).ceil().max(2.0) as usize;
    (0..=n)
        .map(|k| {
            let t = (d0 + (d1 - d0) * k as f64 / n as f64).to_radians();
            [c[0] + r[0] * t.cos(), c[1] + r[1] * t.sin()]
        })
        .collect()
}

/// Catmull-Rom curve through the points.
fn spline(p: &[[f64; 2]]) -> Stroke {
    let mut out = vec![p[0]];
    for i in 0..p.len() - 1 {
        let p0 = if i == 0 { p[0] } else { p[i - 1] };
        let (p1, p2) = (p[i], p[i + 1]);
        let p3 = if i + 2 < p.len() { p[i + 2] } else { p[i + 1] };
        for k in 1..=6 {
            let t = k as f64 / 6.0;
            let (t2, t3) = (t * t, t * t * t);
            let f = |a: f64, b: f64, c: f64, d: f64| {
                0.5 * (2.0 * b
                    + (c - a) * t
                    + (2.0 * a - 5.0 * b + 4.0 * c - d) * t2
                    + (3.0 * b - a - 3.0 * c + d) * t3)
            };
            out.push([f(p0[0], p1[0], p2[0], p3[0]), f(p0[1], p1[1], p2[1], p3[1])]);
        }
    }
    out
}

fn cat(parts: &[Stroke]) -> Stroke {
    let mut out: Stroke = Vec::new();
    for p in parts {
        let skip = usize::from(out.last().is_some_and(|l| p.first() == Some(l)));
        out.extend_from_slice(&p[skip..]);
    }
    out
}

fn dot(c: [f64; 2]) -> Stroke {
    arc(c, [0.04, 0.04], 0.0, 360.0)
}

fn mirror(g: &Glyph) -> Glyph {
    g.iter()
        .map(|s| s.iter().map(|p| [1.0 - p[0], p[1]]).collect())
        .collect()
}

/// The allographs of a class, each a list of strokes in the unit box.
fn allographs(class: &str) -> Vec<Glyph> {
    let ellipse = vec![arc([0.5, 0.5], [0.5, 0.5], -90.0, 270.0)];
    let bar = vec![seg([0.5, 0.0], [0.5, 1.0])];
    let cross = vec![
        seg([0.05, 0.05], [0.95, 0.95]),
        seg([0.95, 0.05], [0.05, 0.95]),
    ];
    let two_z = vec![cat(&[
        spline(&[
            [0.1, 0.15],
            [0.45, 0.0],
            [0.88, 0.1],
            [0.45, 0.6],
            [0.05, 1.0],
        ]),
        seg([0.05, 1.0], [0.95, 1.0]),
    ])];
    let two_round = vec![cat(&[
        spline(&[
            [0.1, 0.3],
            [0.3, 0.02],
            [0.7, 0.02],
            [0.85, 0.3],
            [0.6, 0.6],
            [0.05, 1.0],
        ]),
        seg([0.05, 1.0], [0.95, 1.0]),
    ])];
    let two_loop = vec![spline(&[
        [0.1, 0.3],
        [0.35, 0.0],
        [0.75, 0.05],
        [0.8, 0.35],
        [0.3, 0.85],
        [0.15, 0.95],
        [0.25, 0.8],
        [0.5, 0.9],
        [0.95, 1.0],
    ])];
    let z_sharp = vec![cat(&[
        seg([0.05, 0.05], [0.95, 0.05]),
        seg([0.95, 0.05], [0.05, 1.0]),
        seg([0.05, 1.0], [0.95, 1.0]),
    ])];
    let five_s = vec![cat(&[
        seg([0.85, 0.02], [0.2, 0.02]),
        seg([0.2, 0.02], [0.15, 0.42]),
        spline(&[
            [0.15, 0.42],
            [0.62, 0.38],
            [0.9, 0.68],
            [0.55, 1.0],
            [0.1, 0.9],
        ]),
    ])];
    let lt = vec![cat(&[
        seg([0.95, 0.0], [0.05, 0.5]),
        seg([0.05, 0.5], [0.95, 1.0]),
    ])];
    let lt_curved = vec![spline(&[
        [0.95, 0.05],
        [0.35, 0.35],
        [0.05, 0.5],
        [0.35, 0.65],
        [0.95, 0.95],
    ])];
    let leq = vec![
        cat(&[
            seg([0.95, 0.0], [0.05, 0.38]),
            seg([0.05, 0.38], [0.95, 0.76]),
        ]),
        seg([0.05, 1.0], [0.95, 1.0]),
    ];
    let leq_slanted = vec![
        cat(&[
            seg([0.95, 0.0], [0.05, 0.35]),
            seg([0.05, 0.35], [0.95, 0.7]),
        ]),
        seg([0.05, 0.82], [0.95, 1.0]),
    ];
    let paren = vec![spline(&[[0.9, 0.0], [0.2, 0.3], [0.2, 0.7], [0.9, 1.0]])];
    let paren_b = vec![arc([1.3, 0.5], [1.1, 0.55], 245.0, 115.0)];
    let bracket = vec![cat(&[
        seg([0.9, 0.0], [0.15, 0.0]),
        seg([0.15, 0.0], [0.15, 1.0]),
        seg([0.15, 1.0], [0.9, 1.0]),
    ])];
    let bracket_b = vec![
        seg([0.9, 0.0], [0.2, 0.0]),
        seg([0.2, 0.0], [0.2, 1.0]),
        seg([0.2, 1.0], [0.9, 1.0]),
    ];
    match class {
        "0" => vec![
            ellipse.clone(),
            vec![
                arc([0.5, 0.5], [0.5, 0.5], -100.0, 260.0),
                seg([0.85, 0.1], [0.15, 0.9]),
            ],
            vec![arc([0.5, 0.5], [0.45, 0.5], -60.0, 300.0)],
        ],
        "o" => vec![ellipse, vec![arc([0.5, 0.5], [0.5, 0.5], -45.0, 330.0)]],
        "1" => vec![
            bar.clone(),
            vec![cat(&[
                seg([0.2, 0.25], [0.55, 0.0]),
                seg([0.55, 0.0], [0.55, 1.0]),
            ])],
            vec![
                cat(&[seg([0.2, 0.25], [0.55, 0.0]), seg([0.55, 0.0], [0.55, 1.0])]),
                seg([0.2, 1.0], [0.85, 1.0]),
            ],
        ],
        "l" => vec![
            bar,
            vec![spline(&[
                [0.15, 0.9],
                [0.55, 0.45],
                [0.7, 0.15],
                [0.55, 0.0],
                [0.4, 0.15],
                [0.4, 0.6],
                [0.5, 0.95],
                [0.8, 0.9],
            ])],
            vec![cat(&[
                seg([0.45, 0.0], [0.45, 0.8]),
                spline(&[[0.45, 0.8], [0.55, 1.0], [0.8, 0.95]]),
            ])],
        ],
        "2" => vec![two_round.clone(), two_z.clone(), two_loop, z_sharp.clone()],
        "z" => vec![
            z_sharp.clone(),
            two_z,
            vec![z_sharp[0].clone(), seg([0.25, 0.5], [0.75, 0.5])],
            two_round,
        ],
        "3" => vec![
            vec![cat(&[
                spline(&[[0.1, 0.15], [0.5, 0.0], [0.85, 0.2], [0.5, 0.48]]),
                spline(&[[0.5, 0.48], [0.9, 0.7], [0.55, 1.0], [0.1, 0.88]]),
            ])],
            vec![cat(&[
                seg([0.1, 0.0], [0.85, 0.0]),
                seg([0.85, 0.0], [0.4, 0.4]),
                spline(&[[0.4, 0.4], [0.9, 0.65], [0.6, 1.0], [0.1, 0.9]]),
            ])],
        ],
        "4" => vec![
            vec![
                cat(&[seg([0.6, 0.0], [0.05, 0.7]), seg([0.05, 0.7], [0.95, 0.7])]),
                seg([0.7, 0.3], [0.7, 1.0]),
            ],
            vec![
                cat(&[seg([0.1, 0.0], [0.1, 0.6]), seg([0.1, 0.6], [0.9, 0.6])]),
                seg([0.7, 0.0], [0.7, 1.0]),
            ],
        ],
        "5" => vec![
            vec![
                cat(&[
                    seg([0.2, 0.0], [0.15, 0.45]),
                    spline(&[
                        [0.15, 0.45],
                        [0.6, 0.35],
                        [0.9, 0.65],
                        [0.6, 1.0],
                        [0.1, 0.9],
                    ]),
                ]),
                seg([0.2, 0.0], [0.85, 0.0]),
            ],
            five_s.clone(),
        ],
        "s" => vec![
            vec![spline(&[
                [0.85, 0.12],
                [0.5, 0.0],
                [0.15, 0.2],
                [0.5, 0.5],
                [0.85, 0.75],
                [0.5, 1.0],
                [0.1, 0.88],
            ])],
            five_s,
        ],
        "6" => vec![
            vec![spline(&[
                [0.8, 0.05],
                [0.4, 0.1],
                [0.1, 0.55],
                [0.3, 0.95],
                [0.75, 0.9],
                [0.8, 0.6],
                [0.4, 0.5],
                [0.15, 0.7],
            ])],
            vec![spline(&[
                [0.7, 0.0],
                [0.25, 0.45],
                [0.2, 0.85],
                [0.55, 1.0],
                [0.85, 0.75],
                [0.6, 0.5],
                [0.25, 0.65],
            ])],
        ],
        "7" => vec![
            vec![cat(&[
                seg([0.05, 0.0], [0.95, 0.0]),
                seg([0.95, 0.0], [0.35, 1.0]),
            ])],
            vec![
                cat(&[seg([0.05, 0.0], [0.95, 0.0]), seg([0.95, 0.0], [0.35, 1.0])]),
                seg([0.3, 0.5], [0.85, 0.5]),
            ],
        ],
        "8" => vec![
            vec![spline(&[
                [0.55, 0.45],
                [0.2, 0.25],
                [0.5, 0.0],
                [0.8, 0.25],
                [0.5, 0.5],
                [0.15, 0.75],
                [0.5, 1.0],
                [0.85, 0.75],
                [0.5, 0.5],
            ])],
            vec![
                arc([0.5, 0.25], [0.3, 0.25], 90.0, 450.0),
                arc([0.5, 0.72], [0.4, 0.28], -90.0, 270.0),
            ],
        ],
        "9" => vec![
            vec![cat(&[
                arc([0.45, 0.3], [0.4, 0.3], 0.0, -360.0),
                seg([0.85, 0.3], [0.8, 1.0]),
            ])],
            vec![cat(&[
                arc([0.45, 0.3], [0.4, 0.3], 0.0, -360.0),
                spline(&[[0.85, 0.3], [0.8, 0.8], [0.5, 1.0], [0.2, 0.9]]),
            ])],
        ],
        "a" => vec![
            vec![cat(&[
                arc([0.45, 0.55], [0.4, 0.42], -30.0, -390.0),
                seg([0.8, 0.34], [0.9, 1.0]),
            ])],
            vec![spline(&[
                [0.95, 0.2],
                [0.6, 0.95],
                [0.2, 0.95],
                [0.1, 0.5],
                [0.4, 0.1],
                [0.7, 0.5],
                [1.0, 1.0],
            ])],
        ],
        "b" => vec![
            vec![cat(&[
                seg([0.15, 0.0], [0.15, 1.0]),
                spline(&[
                    [0.15, 1.0],
                    [0.15, 0.7],
                    [0.5, 0.45],
                    [0.85, 0.7],
                    [0.55, 1.0],
                    [0.15, 0.9],
                ]),
            ])],
            vec![spline(&[
                [0.1, 0.55],
                [0.45, 0.2],
                [0.4, 0.0],
                [0.2, 0.2],
                [0.15, 0.95],
                [0.7, 0.95],
                [0.85, 0.65],
                [0.45, 0.5],
                [0.2, 0.7],
            ])],
        ],
        "c" => vec![
            vec![arc([0.55, 0.5], [0.45, 0.5], -40.0, -320.0)],
            vec![spline(&[
                [0.9, 0.2],
                [0.5, 0.0],
                [0.1, 0.5],
                [0.5, 1.0],
                [0.9, 0.8],
            ])],
        ],
        "k" => vec![
            vec![
                seg([0.15, 0.0], [0.15, 1.0]),
                cat(&[seg([0.85, 0.3], [0.15, 0.7]), seg([0.15, 0.7], [0.9, 1.0])]),
            ],
            vec![
                seg([0.15, 0.0], [0.15, 1.0]),
                cat(&[
                    seg([0.8, 0.35], [0.2, 0.65]),
                    seg([0.2, 0.65], [0.35, 0.6]),
                    seg([0.35, 0.6], [0.85, 1.0]),
                ]),
            ],
        ],
        "m" => vec![vec![cat(&[
            seg([0.05, 0.0], [0.05, 1.0]),
            spline(&[
                [0.05, 1.0],
                [0.1, 0.25],
                [0.3, 0.0],
                [0.5, 0.25],
                [0.5, 1.0],
            ]),
            spline(&[
                [0.5, 1.0],
                [0.55, 0.25],
                [0.75, 0.0],
                [0.95, 0.25],
                [0.95, 1.0],
            ]),
        ])]],
        "n" => vec![
            vec![cat(&[
                seg([0.1, 0.0], [0.1, 1.0]),
                spline(&[[0.1, 1.0], [0.15, 0.3], [0.5, 0.0], [0.85, 0.3], [0.9, 1.0]]),
            ])],
            vec![spline(&[
                [0.0, 0.1],
                [0.12, 0.0],
                [0.15, 1.0],
                [0.2, 0.3],
                [0.55, 0.0],
                [0.85, 0.25],
                [0.9, 1.0],
            ])],
        ],
        "t" => vec![
            vec![
                seg([0.45, 0.0], [0.45, 1.0]),
                seg([0.05, 0.35], [0.9, 0.35]),
            ],
            vec![
                spline(&[[0.45, 0.0], [0.42, 0.8], [0.55, 1.0], [0.85, 0.9]]),
                seg([0.1, 0.35], [0.85, 0.32]),
            ],
        ],
        "x" => vec![
            cross.clone(),
            vec![
                spline(&[[0.05, 0.0], [0.45, 0.3], [0.45, 0.7], [0.05, 1.0]]),
                spline(&[[0.95, 0.0], [0.55, 0.3], [0.55, 0.7], [0.95, 1.0]]),
            ],
            vec![
                spline(&[[0.0, 0.2], [0.2, 0.0], [0.5, 0.5], [0.8, 1.0], [1.0, 0.85]]),
                seg([0.9, 0.0], [0.1, 1.0]),
            ],
        ],
        "\\times" => vec![
            cross,
            vec![seg([0.1, 0.0], [0.9, 1.0]), seg([0.9, 0.1], [0.1, 0.9])],
        ],
        "y" => vec![
            vec![seg([0.05, 0.0], [0.5, 0.55]), seg([0.95, 0.0], [0.2, 1.0])],
            vec![cat(&[
                spline(&[[0.05, 0.05], [0.2, 0.55], [0.5, 0.55], [0.8, 0.1]]),
                spline(&[[0.8, 0.1], [0.75, 0.85], [0.4, 1.0], [0.2, 0.85]]),
            ])],
        ],
        "+" => vec![
            vec![seg([0.5, 0.0], [0.5, 1.0]), seg([0.0, 0.5], [1.0, 0.5])],
            vec![seg([0.0, 0.5], [1.0, 0.5]), seg([0.5, 0.0], [0.5, 1.0])],
        ],
        "-" => vec![
            vec![spline(&[[0.0, 0.55], [0.5, 0.45], [1.0, 0.5]])],
            vec![seg([0.0, 0.5], [1.0, 0.45])],
        ],
        "=" => vec![
            vec![seg([0.0, 0.0], [1.0, 0.0]), seg([0.0, 1.0], [1.0, 1.0])],
            vec![seg([0.0, 0.0], [1.0, 0.05]), seg([0.1, 1.0], [0.95, 1.0])],
        ],
        "\\div" => vec![
            vec![
                seg([0.0, 0.5], [1.0, 0.5]),
                dot([0.5, 0.08]),
                dot([0.5, 0.92]),
            ],
            vec![
                dot([0.5, 0.08]),
                seg([0.0, 0.5], [1.0, 0.5]),
                dot([0.5, 0.92]),
            ],
        ],
        "\\neq" => vec![
            vec![
                seg([0.0, 0.3], [1.0, 0.3]),
                seg([0.0, 0.7], [1.0, 0.7]),
                seg([0.75, 0.0], [0.25, 1.0]),
            ],
            vec![
                seg([0.0, 0.3], [1.0, 0.3]),
                seg([0.0, 0.7], [1.0, 0.7]),
                seg([0.6, 0.0], [0.4, 1.0]),
            ],
        ],
        "\\lt" => vec![lt.clone(), lt_curved.clone()],
        "\\gt" => vec![mirror(&lt), mirror(&lt_curved)],
        "\\leq" => vec![leq.clone(), leq_slanted.clone()],
        "\\geq" => vec![mirror(&leq), mirror(&leq_slanted)],
        "(" => vec![paren.clone(), paren_b.clone()],
        ")" => vec![mirror(&paren), mirror(&paren_b)],
        "[" => vec![bracket.clone(), bracket_b.clone()],
        "]" => vec![mirror(&bracket), mirror(&bracket_b)],
        other => unreachable!("no stroke model for {other}"),
    }
}

/// Box of a class relative to its baseline, in x-height units: (width, top, bottom), y down.
fn metrics(class: &str) -> (f64, f64, f64) {
    match class {
        "1" => (0.35, -1.45, 0.0),
        // A 0 is an o at digit height: same aspect, so only size and position tell them apart.
        "0" => (1.0, -1.45, 0.0),
        "2" | "3" | "4" | "5" | "6" | "7" | "8" | "9" => (0.75, -1.45, 0.0),
        "m" => (1.2, -1.0, 0.0),
        "s" => (0.65, -1.0, 0.0),
        "o" => (0.7, -1.0, 0.0),
        "a" | "c" | "n" | "x" | "z" => (0.8, -1.0, 0.0),
        "l" => (0.3, -1.5, 0.0),
        "t" => (0.6, -1.4, 0.0),
        "b" | "k" => (0.75, -1.5, 0.0),
        "y" => (0.8, -1.0, 0.5),
        "+" | "\\div" | "\\neq" => (0.8, -1.0, -0.2),
        "-" => (0.8, -0.63, -0.57),
        "=" => (0.8, -0.82, -0.42),
        "\\times" => (0.6, -0.92, -0.32),
        "\\lt" | "\\gt" => (0.7, -1.05, -0.15),
        "\\leq" | "\\geq" => (0.7, -1.15, 0.05),
        "(" | ")" | "[" | "]" => (0.4, -1.65, 0.35),
        other => unreachable!("no metrics for {other}"),
    }
}

// ---------------------------------------------------------------- writers

#[derive(Clone, Debug)]
struct Writer {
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

fn new_writer(rng: &mut Rng, k: usize) -> Writer {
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

fn draw(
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
fn write_equation(rng: &mut Rng, w: &Writer, eq: &[Atom], id: String) -> Option<InkExpression> {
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

/// `count` drawings of one class, each by a fresh writer of the given seed stream, standing
/// alone on a baseline at scale 1: for studying how confusable the stroke models are.
pub fn sample_symbols(class: &str, count: usize, seed: u64) -> Result<Vec<Vec<Vec<[f64; 2]>>>> {
    let class: &'static str = CLASSES
        .iter()
        .find(|c| **c == class)
        .ok_or_else(|| Error::invalid(format!("the generator has no class {class:?}")))?;
    let mut rng = Rng::seed_from_u64(seed);
    Ok((0..count)
        .map(|k| {
            let w = new_writer(&mut rng, k);
            draw(&mut rng, &w, class, 0.0, 0.0, 1.0).0
        })
        .collect())
}

/// Generates `opts.equations` projective equations (`synthetic/eq0001`, ...), writer `k` writing
/// equations `k, k + W, ...`.
pub fn generate(opts: &SynthOptions, progress: bool) -> Result<Vec<InkExpression>> {
    if opts.equations == 0
        || opts.per_writer == 0
        || opts.min_symbols == 0
        || opts.min_symbols > opts.max_symbols
    {
        return Err(Error::invalid(format!(
            "invalid synthetic options {opts:?}"
        )));
    }
    let mut rng = Rng::seed_from_u64(opts.seed);
    let n_writers = opts.equations.div_ceil(opts.per_writer);
    let writers: Vec<Writer> = (0..n_writers)
        .map(|k| new_writer(&mut rng, k + 1))
        .collect();
    let bar = super::progress_bar(opts.equations as u64, "generating", progress);
    let mut out = Vec::with_capacity(opts.equations);
    for i in 0..opts.equations {
        let w = &writers[i % n_writers];
        let id = format!("synthetic/eq{:04}", i + 1);
        let e = loop {
            let eq = equation(&mut rng);
            let n = count(&eq);
            if n < opts.min_symbols || n > opts.max_symbols {
                continue;
            }
            if let Some(e) = write_equation(&mut rng, w, &eq, id.clone()) {
                break e;
            }
        };
        out.push(e);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// Generates and featurises a synthetic dataset, split by writer with the same seed.
pub fn synthetic_dataset(opts: &SynthOptions, fz: &Featurizer, progress: bool) -> Result<Dataset> {
    let ink = generate(opts, progress)?;
    let writers: Vec<&str> = ink.iter().map(|e| e.writer.as_str()).collect();
    let splits = split_by_writer(&writers, opts.seed);
    featurize(
        "synthetic",
        "synthetic",
        opts.seed,
        &ink,
        &splits,
        fz,
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_class_has_models_and_metrics() {
        for c in CLASSES {
            let g = allographs(c);
            assert!(
                !g.is_empty() && g.iter().all(|gl| gl.iter().all(|s| s.len() >= 2)),
                "{c}"
            );
            let (w, t, b) = metrics(c);
            assert!(w > 0.0 && t < b, "{c}");
        }
    }

    #[test]
    fn equations_are_projective_algebra() {
        let opts = SynthOptions {
            equations: 60,
            seed: 7,
            ..Default::default()
        };
        let a = generate(&opts, false).unwrap();
        assert_eq!(a.len(), 60);
        for e in &a {
            assert!(
                e.is_algebra_equation() || !e.symbols.iter().any(|s| s.class == "="),
                "{}",
                e.id
            );
            assert!(e.tree.is_projective());
            assert!((4..=22).contains(&e.symbols.len()));
        }
        let b = generate(&opts, false).unwrap();
        assert_eq!(a, b);
        let c = generate(&SynthOptions { seed: 8, ..opts }, false).unwrap();
        assert_ne!(a, c);
        // Sup, Sub and brackets all occur.
        let labels: std::collections::BTreeSet<&str> = a
            .iter()
            .flat_map(|e| e.tree.labels().unwrap().iter().map(String::as_str))
            .collect();
        for l in ["Sup", "Sub", "open", "close", "arg", "juxt", "ROOT"] {
            assert!(labels.contains(l), "{l} missing from {labels:?}");
        }
    }
}
