//! Stroke primitives the allographs are drawn with: segments, elliptic arcs, Catmull-Rom
//! splines, dots, concatenation and mirroring, in a unit box with y down.

pub(super) type Stroke = Vec<[f64; 2]>;
pub(super) type Glyph = Vec<Stroke>;

pub(super) fn seg(a: [f64; 2], b: [f64; 2]) -> Stroke {
    let n = 8;
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
        })
        .collect()
}

/// Elliptic arc from `d0` to `d1` degrees (y down, so increasing angles run clockwise).
pub(super) fn arc(c: [f64; 2], r: [f64; 2], d0: f64, d1: f64) -> Stroke {
    let n = ((d1 - d0).abs() / 12.0).ceil().max(2.0) as usize;
    (0..=n)
        .map(|k| {
            let t = (d0 + (d1 - d0) * k as f64 / n as f64).to_radians();
            [c[0] + r[0] * t.cos(), c[1] + r[1] * t.sin()]
        })
        .collect()
}

/// Catmull-Rom curve through the points.
pub(super) fn spline(p: &[[f64; 2]]) -> Stroke {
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

pub(super) fn cat(parts: &[Stroke]) -> Stroke {
    let mut out: Stroke = Vec::new();
    for p in parts {
        let skip = usize::from(out.last().is_some_and(|l| p.first() == Some(l)));
        out.extend_from_slice(&p[skip..]);
    }
    out
}

pub(super) fn dot(c: [f64; 2]) -> Stroke {
    arc(c, [0.04, 0.04], 0.0, 360.0)
}

pub(super) fn mirror(g: &Glyph) -> Glyph {
    g.iter()
        .map(|s| s.iter().map(|p| [1.0 - p[0], p[1]]).collect())
        .collect()
}
