//! Seeded small affine distortions of a symbol raster, for training the convolutional
//! recognizer on more writing than the training writers wrote.

use rand::rngs::StdRng;
use rand::RngExt;

/// At `strength` 1: rotation up to 0.15 rad, scale by up to 12%, shear up to 0.15, shift up
/// to 1.5 pixels, each drawn uniformly; the ranges scale with `strength`.
const ROTATION: f32 = 0.15;
const SCALE: f32 = 0.12;
const SHEAR: f32 = 0.15;
const SHIFT: f32 = 1.5;

/// A distorted copy of the `size x size` raster `px` (row-major, ink > 0 on 0), resampled
/// bilinearly about its centre; outside the source reads as blank.
pub fn distort(px: &[f32], size: usize, strength: f32, rng: &mut StdRng) -> Vec<f32> {
    debug_assert_eq!(px.len(), size * size);
    let mut u = |r: f32| {
        if r > 0.0 {
            rng.random_range(-r..r)
        } else {
            0.0
        }
    };
    let (angle, scale) = (u(ROTATION * strength), 1.0 + u(SCALE * strength));
    let (shear, dx, dy) = (
        u(SHEAR * strength),
        u(SHIFT * strength),
        u(SHIFT * strength),
    );
    // Output -> source map: the inverse of scale, then rotation and shear, about the centre.
    let (c, s) = (angle.cos(), angle.sin());
    let m = [
        [c / scale, (-s + shear * c) / scale],
        [s / scale, (c + shear * s) / scale],
    ];
    let mid = (size as f32 - 1.0) / 2.0;
    let at = |y: isize, x: isize| -> f32 {
        if y < 0 || x < 0 || y >= size as isize || x >= size as isize {
            0.0
        } else {
            px[y as usize * size + x as usize]
        }
    };
    let mut out = vec![0.0; size * size];
    for i in 0..size {
        for j in 0..size {
            let (y, x) = (i as f32 - mid - dy, j as f32 - mid - dx);
            let sy = m[0][0] * y + m[0][1] * x + mid;
            let sx = m[1][0] * y + m[1][1] * x + mid;
            let (y0, x0) = (sy.floor(), sx.floor());
            let (fy, fx) = (sy - y0, sx - x0);
            let (y0, x0) = (y0 as isize, x0 as isize);
            out[i * size + j] = (1.0 - fy) * ((1.0 - fx) * at(y0, x0) + fx * at(y0, x0 + 1))
                + fy * ((1.0 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn bar() -> Vec<f32> {
        let mut px = vec![0.0; 16 * 16];
        for i in 4..12 {
            for j in 6..10 {
                px[i * 16 + j] = 1.0;
            }
        }
        px
    }

    #[test]
    fn strength_zero_is_the_identity_and_a_seed_fixes_the_distortion() {
        let px = bar();
        let mut rng = StdRng::seed_from_u64(1);
        assert_eq!(distort(&px, 16, 0.0, &mut rng), px);
        let a = distort(&px, 16, 1.0, &mut StdRng::seed_from_u64(2));
        let b = distort(&px, 16, 1.0, &mut StdRng::seed_from_u64(2));
        let c = distort(&px, 16, 1.0, &mut StdRng::seed_from_u64(3));
        assert_eq!(a, b);
        assert_ne!(a, c);
        // A small distortion keeps most of the ink and moves it little.
        let ink = |p: &[f32]| p.iter().sum::<f32>();
        assert!((ink(&a) / ink(&px) - 1.0).abs() < 0.3, "{}", ink(&a));
        let overlap: f32 = a.iter().zip(&px).map(|(x, y)| x * y).sum();
        assert!(overlap > 0.3 * ink(&px), "{overlap}");
    }
}
