//! The picture of one expression for people: symbol images in parser order, their position
//! and class underneath, and the gold dependency arcs drawn above with their labels.

use image::{GrayImage, Rgb, RgbImage};
use imageproc::drawing::{draw_filled_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

use crate::parsing::tree::DepTree;

const INK: Rgb<u8> = Rgb([20, 20, 20]);
const ARC: Rgb<u8> = Rgb([30, 80, 200]);
const LABEL: Rgb<u8> = Rgb([170, 30, 30]);
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// Writes `text` with the 8x8 public-domain bitmap font at `scale`; non-ASCII shows as `?`.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, scale: u32, colour: Rgb<u8>) {
    for (k, ch) in text.chars().enumerate() {
        let code = if ch.is_ascii() {
            ch as usize
        } else {
            '?' as usize
        };
        let glyph = font8x8::legacy::BASIC_LEGACY[code];
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            let px = x + ((k * 8 + col) as u32 * scale + dx) as i32;
                            let py = y + (row as u32 * scale + dy) as i32;
                            if px >= 0
                                && py >= 0
                                && (px as u32) < img.width()
                                && (py as u32) < img.height()
                            {
                                img.put_pixel(px as u32, py as u32, colour);
                            }
                        }
                    }
                }
            }
        }
    }
}

fn text_width(text: &str) -> i32 {
    text.chars().count() as i32 * 8
}

/// Nesting level of each arc (1 for an arc with no arc inside its span).
fn arc_levels(tree: &DepTree) -> Vec<usize> {
    let n = tree.len();
    let span = |d: usize| {
        let h = tree.head(d);
        (d.min(h), d.max(h))
    };
    let mut order: Vec<usize> = (1..=n).filter(|&d| tree.head(d) != 0).collect();
    order.sort_by_key(|&d| span(d).1 - span(d).0);
    let mut level = vec![0usize; n + 1];
    for &d in &order {
        let (a, b) = span(d);
        let inside = order
            .iter()
            .filter(|&&e| e != d && span(e).0 >= a && span(e).1 <= b && span(e) != (a, b))
            .map(|&e| level[e])
            .max()
            .unwrap_or(0);
        level[d] = inside + 1;
    }
    level
}

/// The picture: `images[p - 1]` is the symbol at position `p`, `classes` likewise.
pub fn expression_picture(
    title: &str,
    images: &[GrayImage],
    classes: &[String],
    tree: &DepTree,
) -> RgbImage {
    let n = images.len();
    let sym = 64i32;
    let longest = classes.iter().map(|c| text_width(c)).max().unwrap_or(0);
    let cell = (sym + 16).max(longest + 8);
    let levels = arc_levels(tree);
    let max_level = levels.iter().copied().max().unwrap_or(0) as i32;
    let step = 24;
    let top = 24 + (max_level + 1) * step + 8;
    let width = (cell * n as i32 + 16).max(text_width(title) + 16);
    let height = top + sym + 40;
    let mut img = RgbImage::from_pixel(width as u32, height as u32, WHITE);
    draw_text(&mut img, 8, 6, title, 1, INK);
    let cx = |p: usize| 8 + (p as i32 - 1) * cell + cell / 2;
    for (k, im) in images.iter().enumerate() {
        let x0 = cx(k + 1) - sym / 2;
        let f = sym as f32 / im.width().max(1) as f32;
        for y in 0..sym {
            for x in 0..sym {
                let v = im
                    .get_pixel(
                        ((x as f32 / f) as u32).min(im.width() - 1),
                        ((y as f32 / f) as u32).min(im.height() - 1),
                    )
                    .0[0];
                img.put_pixel((x0 + x) as u32, (top + y) as u32, Rgb([v, v, v]));
            }
        }
        // A light frame shows each symbol's cell.
        let frame = Rgb([215, 215, 215]);
        for (a, b) in [
            ((0, 0), (sym - 1, 0)),
            ((0, sym - 1), (sym - 1, sym - 1)),
            ((0, 0), (0, sym - 1)),
            ((sym - 1, 0), (sym - 1, sym - 1)),
        ] {
            draw_line_segment_mut(
                &mut img,
                ((x0 + a.0) as f32, (top + a.1) as f32),
                ((x0 + b.0) as f32, (top + b.1) as f32),
                frame,
            );
        }
        let num = (k + 1).to_string();
        draw_text(
            &mut img,
            cx(k + 1) - text_width(&num) / 2,
            top + sym + 6,
            &num,
            1,
            LABEL,
        );
        let c = &classes[k];
        draw_text(
            &mut img,
            cx(k + 1) - text_width(c) / 2,
            top + sym + 20,
            c,
            1,
            INK,
        );
    }
    let mut labels = Vec::new();
    for (d, &level) in levels.iter().enumerate().skip(1) {
        let h = tree.head(d);
        let label = tree.label(d).unwrap_or("").to_string();
        let xd = cx(d);
        if h == 0 {
            let y_top = 24;
            draw_thick(&mut img, (xd, y_top), (xd, top - 2));
            arrow(&mut img, xd, top - 2);
            labels.push((xd, y_top - 4, label));
            continue;
        }
        // Left-going arcs leave the head's left half, right-going its right half.
        let xh = cx(h) + if d < h { -8 } else { 8 };
        let xe = xd + if d < h { 6 } else { -6 };
        let y = top - 4 - level as i32 * step;
        draw_thick(&mut img, (xh, top - 2), (xh, y));
        draw_thick(&mut img, (xh, y), (xe, y));
        draw_thick(&mut img, (xe, y), (xe, top - 2));
        arrow(&mut img, xe, top - 2);
        labels.push(((xh + xe) / 2, y, label));
    }
    for (x, y, l) in labels {
        let w = text_width(&l);
        draw_filled_rect_mut(
            &mut img,
            Rect::at(x - w / 2 - 2, y - 5).of_size((w + 4) as u32, 10),
            WHITE,
        );
        draw_text(&mut img, x - w / 2, y - 4, &l, 1, LABEL);
    }
    img
}

fn draw_thick(img: &mut RgbImage, a: (i32, i32), b: (i32, i32)) {
    for o in [-0.5f32, 0.5] {
        let (dx, dy) = if a.0 == b.0 { (o, 0.0) } else { (0.0, o) };
        draw_line_segment_mut(
            img,
            (a.0 as f32 + dx, a.1 as f32 + dy),
            (b.0 as f32 + dx, b.1 as f32 + dy),
            ARC,
        );
    }
}

fn arrow(img: &mut RgbImage, x: i32, y: i32) {
    for k in 0..5 {
        draw_line_segment_mut(
            img,
            ((x - k) as f32, (y - 6 + k) as f32),
            ((x + k) as f32, (y - 6 + k) as f32),
            ARC,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_nest() {
        // x^5=x+1: arcs 1<-3, 2<-1, 4<-5, 5<-3, 6<-5.
        let t = DepTree::new(vec![3, 1, 0, 5, 3, 5], None).unwrap();
        let l = arc_levels(&t);
        assert_eq!((l[2], l[4], l[6]), (1, 1, 1));
        assert_eq!(l[1], 2);
        assert_eq!(l[5], 2);
        let imgs = vec![GrayImage::from_pixel(32, 32, image::Luma([255])); 6];
        let classes: Vec<String> = ["x", "5", "=", "x", "+", "1"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let p = expression_picture("t", &imgs, &classes, &t);
        assert!(
            p.width() >= 6 * 80
                && p.pixels().any(|px| *px == ARC)
                && p.pixels().any(|px| *px == LABEL)
        );
    }
}
