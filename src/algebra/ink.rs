//! Online (pen-trajectory) features of a symbol, beside the offline HoG of its image.
//!
//! Why: HoG sees the rendered image only, so symbols that look alike once drawn but are
//! written differently stay confused (`x` written as two crossing strokes against `\alpha` or
//! `n` in one; a slanted `x` against `+`). The writing order, direction and stroke count tell
//! them apart. With these features beside HoG (`recognizer.ink = true`) the recognizer is more
//! accurate on crohme-equations on average over seeds (docs/results.md, "The symbol
//! recognizer"), but the parser alone did not gain from it (see `RecognizerConfig::ink`), so the
//! recognizer reads them only when asked.
//!
//! Layout: the pen path (the symbol's strokes in writing order, joined by straight pen-up
//! moves) centred on its box and scaled by the box's longer side, resampled to
//! [`INK_POINTS`] points equally spaced along its length. Per point: x, y (in [-0.5, 0.5]),
//! whether it lies on a pen-up move (1) or on ink (0), and the unit direction of the path
//! there (dx, dy). Then the stroke count, one-hot, the last slot for [`MAX_STROKES`] or more.

use super::convert::BBox;

/// Points the pen path is resampled to (16 and 48 scored lower on validation).
pub const INK_POINTS: usize = 32;
/// Values per resampled point: x, y, pen up, dx, dy.
pub const POINT_DIM: usize = 5;
/// Stroke counts told apart; more share the last slot.
pub const MAX_STROKES: usize = 5;
/// Length of [`ink_features`].
pub const INK_DIM: usize = INK_POINTS * POINT_DIM + MAX_STROKES;

/// The online features of one symbol's strokes (points Y down, in writing order). Every value
/// lies in [-1, 1]. A symbol without points gets zeros.
pub fn ink_features(strokes: &[Vec<[f64; 2]>]) -> Vec<f32> {
    let mut out = vec![0f32; INK_DIM];
    let Some(bbox) = BBox::of_points(strokes.iter().flatten()) else {
        return out;
    };
    let (cx, cy) = (
        (bbox.x_min + bbox.x_max) / 2.0,
        (bbox.y_min + bbox.y_max) / 2.0,
    );
    let scale = (bbox.x_max - bbox.x_min)
        .max(bbox.y_max - bbox.y_min)
        .max(1e-9);
    // Each path point, and whether the move that reaches it is a pen-up move.
    let mut path: Vec<([f64; 2], bool)> = Vec::new();
    for stroke in strokes {
        for (k, p) in stroke.iter().enumerate() {
            let up = k == 0 && !path.is_empty();
            path.push(([(p[0] - cx) / scale, (p[1] - cy) / scale], up));
        }
    }
    let mut along = Vec::with_capacity(path.len());
    let mut total = 0.0;
    along.push(0.0);
    for w in path.windows(2) {
        total += dist(w[0].0, w[1].0);
        along.push(total);
    }
    let mut samples = Vec::with_capacity(INK_POINTS);
    let mut j = 0;
    for k in 0..INK_POINTS {
        let t = total * k as f64 / (INK_POINTS - 1) as f64;
        while j + 2 < path.len() && along[j + 1] < t {
            j += 1;
        }
        if j + 1 >= path.len() {
            samples.push((path[j].0, false));
            continue;
        }
        let seg = along[j + 1] - along[j];
        let a = if seg > 0.0 {
            ((t - along[j]) / seg).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (p, q) = (path[j].0, path[j + 1].0);
        samples.push((
            [p[0] + a * (q[0] - p[0]), p[1] + a * (q[1] - p[1])],
            path[j + 1].1,
        ));
    }
    for k in 0..INK_POINTS {
        let (p, up) = samples[k];
        let before = samples[k.saturating_sub(1)].0;
        let after = samples[(k + 1).min(INK_POINTS - 1)].0;
        let len = dist(before, after);
        let (dx, dy) = if len > 0.0 {
            ((after[0] - before[0]) / len, (after[1] - before[1]) / len)
        } else {
            (0.0, 0.0)
        };
        let row = &mut out[k * POINT_DIM..(k + 1) * POINT_DIM];
        row.copy_from_slice(&[
            p[0] as f32,
            p[1] as f32,
            up as u8 as f32,
            dx as f32,
            dy as f32,
        ]);
    }
    let strokes_seen = strokes.iter().filter(|s| !s.is_empty()).count();
    out[INK_POINTS * POINT_DIM + strokes_seen.clamp(1, MAX_STROKES) - 1] = 1.0;
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// 8-bit storage of a value in [-1, 1]; -1, 0 and 1 round-trip exactly.
pub fn quantize(v: f32) -> u8 {
    ((v.clamp(-1.0, 1.0) * 127.0).round() + 128.0) as u8
}

pub fn dequantize(q: u8) -> f32 {
    (q as f32 - 128.0) / 127.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(f: &[f32], k: usize) -> &[f32] {
        &f[k * POINT_DIM..(k + 1) * POINT_DIM]
    }

    #[test]
    fn a_horizontal_stroke_runs_left_to_right_on_the_midline() {
        let f = ink_features(&[vec![[10.0, 5.0], [30.0, 5.0]]]);
        assert_eq!(f.len(), INK_DIM);
        let first = point(&f, 0);
        let last = point(&f, INK_POINTS - 1);
        assert_eq!(first, &[-0.5, 0.0, 0.0, 1.0, 0.0]);
        assert_eq!(last, &[0.5, 0.0, 0.0, 1.0, 0.0]);
        let mid = point(&f, INK_POINTS / 2);
        assert!((mid[0] - (INK_POINTS / 2) as f32 / (INK_POINTS - 1) as f32 + 0.5).abs() < 1e-6);
        assert_eq!(&f[INK_POINTS * POINT_DIM..], &[1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn the_pen_up_move_between_strokes_is_flagged_and_strokes_counted() {
        // `=`: two horizontal strokes, the second below the first, both left to right.
        let f = ink_features(&[vec![[0.0, 0.0], [10.0, 0.0]], vec![[0.0, 4.0], [10.0, 4.0]]]);
        let ups: Vec<usize> = (0..INK_POINTS)
            .filter(|&k| point(&f, k)[2] == 1.0)
            .collect();
        assert!(!ups.is_empty(), "some samples lie on the pen-up move");
        // The pen-up move is the middle of the path (lengths 10, ~10.8, 10).
        assert!(ups.iter().all(|&k| k > 8 && k < 23), "{ups:?}");
        for k in ups {
            assert!(
                point(&f, k)[3] < 0.0,
                "the pen goes back left between strokes"
            );
        }
        assert_eq!(&f[INK_POINTS * POINT_DIM..], &[0.0, 1.0, 0.0, 0.0, 0.0]);
        let many = vec![vec![[0.0, 0.0], [1.0, 1.0]]; 7];
        let f = ink_features(&many);
        assert_eq!(&f[INK_POINTS * POINT_DIM..], &[0.0, 0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn invariant_to_position_and_size_but_not_to_writing_order() {
        let strokes = vec![
            vec![[0.0, 0.0], [3.0, 7.0], [5.0, 9.0]],
            vec![[5.0, 0.0], [0.0, 9.0]],
        ];
        let moved: Vec<Vec<[f64; 2]>> = strokes
            .iter()
            .map(|s| {
                s.iter()
                    .map(|p| [100.0 + 3.0 * p[0], -20.0 + 3.0 * p[1]])
                    .collect()
            })
            .collect();
        let (a, b) = (ink_features(&strokes), ink_features(&moved));
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5);
        }
        let reversed: Vec<Vec<[f64; 2]>> = strokes.iter().rev().cloned().collect();
        assert_ne!(ink_features(&reversed), a);
        assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
    }

    #[test]
    fn dots_and_empty_symbols_are_finite() {
        let dot = ink_features(&[vec![[4.0, 4.0]]]);
        assert!(dot.iter().all(|v| v.is_finite()));
        assert_eq!(point(&dot, 3), &[0.0, 0.0, 0.0, 0.0, 0.0]);
        let twice = ink_features(&[vec![[4.0, 4.0], [4.0, 4.0]], vec![[4.0, 4.0]]]);
        assert!(twice.iter().all(|v| v.is_finite()));
        assert_eq!(ink_features(&[]), vec![0.0; INK_DIM]);
    }

    #[test]
    fn quantization_keeps_the_unit_interval_ends_and_zero() {
        for v in [-1.0, 0.0, 1.0] {
            assert_eq!(dequantize(quantize(v)), v);
        }
        for k in 0..=200 {
            let v = -1.0 + k as f32 / 100.0;
            assert!((dequantize(quantize(v)) - v).abs() <= 0.5 / 127.0 + 1e-6);
        }
    }
}
