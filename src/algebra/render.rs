//! Rasterising one symbol's strokes into a fixed-size grey image.
//!
//! The symbol's bounding box is scaled uniformly (aspect ratio kept) to fit the square minus a
//! margin, and centred. Strokes are drawn as capsules of a fixed width in *output* pixels, so
//! the line weight does not depend on the collection's coordinate scale (which differs by more
//! than 1000x between CROHME collections). Coverage is the exact-distance anti-aliasing ramp
//! `clamp(w/2 + 0.5 - d, 0, 1)`. Ink is black (0) on white (255).

use image::{GrayImage, Luma};

use crate::{Error, Result};

/// Rasteriser settings, in output pixels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Side of the square image.
    pub size: u32,
    /// Blank border on each side.
    pub margin: f32,
    /// Stroke width.
    pub stroke_width: f32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            size: 32,
            margin: 2.0,
            stroke_width: 2.0,
        }
    }
}

impl RenderOptions {
    pub fn validate(&self) -> Result<()> {
        let room = self.size as f32 - 2.0 * self.margin - self.stroke_width;
        if !(self.size >= 8 && self.size <= 1024) {
            return Err(Error::invalid(format!(
                "image size {} outside 8..=1024",
                self.size
            )));
        }
        if !(self.margin >= 0.0 && self.stroke_width > 0.0 && room >= 2.0) {
            return Err(Error::invalid(format!(
                "margin {} and stroke width {} leave no room in a {}-pixel image",
                self.margin, self.stroke_width, self.size
            )));
        }
        Ok(())
    }
}

/// Renders strokes (points in any coordinate scale, Y down) into a `size` x `size` image.
/// A symbol whose strokes are a single point is drawn as a dot in the centre.
pub fn render_symbol(strokes: &[Vec<[f64; 2]>], opts: &RenderOptions) -> GrayImage {
    let size = opts.size as usize;
    let mut cover = vec![0f32; size * size];
    let pts = strokes.iter().flatten();
    let (mut x0, mut y0, mut x1, mut y1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for p in pts {
        x0 = x0.min(p[0]);
        y0 = y0.min(p[1]);
        x1 = x1.max(p[0]);
        y1 = y1.max(p[1]);
    }
    if x0 <= x1 {
        let extent = (x1 - x0).max(y1 - y0);
        let room = (opts.size as f32 - 2.0 * opts.margin - opts.stroke_width) as f64;
        let scale = if extent > 0.0 { room / extent } else { 0.0 };
        let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        let half = opts.size as f64 / 2.0;
        let map = |p: &[f64; 2]| {
            [
                ((p[0] - cx) * scale + half) as f32,
                ((p[1] - cy) * scale + half) as f32,
            ]
        };
        let r = opts.stroke_width / 2.0;
        for s in strokes {
            let q: Vec<[f32; 2]> = s.iter().map(map).collect();
            if q.len() == 1 {
                capsule(&mut cover, size, q[0], q[0], r);
            }
            for w in q.windows(2) {
                capsule(&mut cover, size, w[0], w[1], r);
            }
        }
    }
    let mut img = GrayImage::new(opts.size, opts.size);
    for (i, c) in cover.iter().enumerate() {
        let v = 255.0 - (c * 255.0).round();
        img.put_pixel((i % size) as u32, (i / size) as u32, Luma([v as u8]));
    }
    img
}

fn capsule(cover: &mut [f32], size: usize, a: [f32; 2], b: [f32; 2], r: f32) {
    let reach = r + 1.0;
    let lo_x = (a[0].min(b[0]) - reach).floor().max(0.0) as usize;
    let hi_x = ((a[0].max(b[0]) + reach).ceil().max(0.0) as usize).min(size);
    let lo_y = (a[1].min(b[1]) - reach).floor().max(0.0) as usize;
    let hi_y = ((a[1].max(b[1]) + reach).ceil().max(0.0) as usize).min(size);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    for y in lo_y..hi_y {
        for x in lo_x..hi_x {
            let (px, py) = (x as f32 + 0.5 - a[0], y as f32 + 0.5 - a[1]);
            let t = if len2 > 0.0 {
                ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (ex, ey) = (px - t * dx, py - t * dy);
            let d = (ex * ex + ey * ey).sqrt();
            let c = (r + 0.5 - d).clamp(0.0, 1.0);
            let k = y * size + x;
            if c > cover[k] {
                cover[k] = c;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ink(img: &GrayImage) -> f32 {
        img.pixels().map(|p| (255 - p.0[0]) as f32 / 255.0).sum()
    }

    #[test]
    fn scale_invariant_and_centred() {
        let o = RenderOptions::default();
        let s = vec![vec![[0.0, 0.0], [10.0, 5.0], [3.0, 20.0]]];
        let big: Vec<Vec<[f64; 2]>> = vec![s[0]
            .iter()
            .map(|p| [p[0] * 1000.0 + 7.0, p[1] * 1000.0 - 3.0])
            .collect()];
        let (a, b) = (render_symbol(&s, &o), render_symbol(&big, &o));
        assert_eq!(a, b);
        // Height fills the room: rows 2..30 have ink, the first and last two do not.
        let row_ink = |y: u32| (0..32).any(|x| a.get_pixel(x, y).0[0] < 128);
        assert!(!row_ink(0) && !row_ink(31) && row_ink(3) && row_ink(28));
        // Anti-aliased: some pixels are neither blank nor full.
        assert!(a.pixels().any(|p| p.0[0] > 20 && p.0[0] < 235));
    }

    #[test]
    fn stroke_width_in_pixels() {
        let line = vec![vec![[0.0, 0.0], [100.0, 0.0]]];
        let thin = render_symbol(
            &line,
            &RenderOptions {
                stroke_width: 1.0,
                ..Default::default()
            },
        );
        let thick = render_symbol(
            &line,
            &RenderOptions {
                stroke_width: 3.0,
                ..Default::default()
            },
        );
        let ratio = ink(&thick) / ink(&thin);
        assert!((2.5..3.5).contains(&ratio), "{ratio}");
        let dot = render_symbol(&[vec![[5.0, 5.0]]], &RenderOptions::default());
        assert!(dot.get_pixel(16, 16).0[0] < 128 && dot.get_pixel(3, 3).0[0] == 255);
        assert!(RenderOptions {
            size: 8,
            margin: 3.0,
            ..Default::default()
        }
        .validate()
        .is_err());
    }
}
