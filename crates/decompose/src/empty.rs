//! Empty scenes: the objects removed from each camera's image and depth.
//!
//! * Image: each masked pixel is the inverse-distance weighted mean of the nearest known pixels
//!   in the four directions, horizontal ones weighted twice (street scenes are horizontal bands),
//!   or taken from an imported inpainted image.
//! * Depth (paper eq. 3–4): D_bg copies, down every masked column, the depth just above the
//!   column's top masked pixel; D_ground is the ground plane's depth; inside the mask
//!   D_es = min(D_bg, D_ground).

use crate::grid::Grid;
use image::RgbImage;

/// Fill the pixels where `mask != 0` from their surroundings: each takes the inverse-distance
/// weighted mean of the nearest known pixels to its left, right, above and below, horizontal
/// neighbours counting twice (street scenes are made of horizontal bands: road, kerb, facade).
pub fn inpaint(image: &RgbImage, mask: &Grid<u8>) -> RgbImage {
    let (w, h) = (image.width() as usize, image.height() as usize);
    let mut out = image.clone();
    if w == 0 || h == 0 || mask.width != w || mask.height != h {
        return out;
    }
    let m = &mask.data;
    // Nearest known pixel in each direction: below from one bottom-up pass, above carried row
    // by row, left and right scanned per row (all row-major).
    let none = u32::MAX;
    let mut down = vec![none; w * h];
    let mut last = vec![none; w];
    for r in (0..h).rev() {
        for c in 0..w {
            if m[r * w + c] == 0 {
                last[c] = r as u32;
            } else {
                down[r * w + c] = last[c];
            }
        }
    }
    let mut up = vec![none; w];
    let (mut left, mut right) = (vec![none; w], vec![none; w]);
    let src = image.as_raw();
    let dst: &mut [u8] = &mut out;
    for r in 0..h {
        let row = &m[r * w..(r + 1) * w];
        if r > 0 {
            for (c, u) in up.iter_mut().enumerate() {
                if m[(r - 1) * w + c] == 0 {
                    *u = (r - 1) as u32;
                }
            }
        }
        if row.iter().all(|v| *v == 0) {
            continue;
        }
        let mut seen = none;
        for c in 0..w {
            left[c] = seen;
            if row[c] == 0 {
                seen = c as u32;
            }
        }
        seen = none;
        for c in (0..w).rev() {
            right[c] = seen;
            if row[c] == 0 {
                seen = c as u32;
            }
        }
        for c in (0..w).filter(|&c| row[c] != 0) {
            let mut sum = [0f64; 3];
            let mut wsum = 0.0;
            let candidates = [
                (left[c], 2.0, true),
                (right[c], 2.0, true),
                (up[c], 1.0, false),
                (down[r * w + c], 1.0, false),
            ];
            for (k, weight, horizontal) in candidates {
                if k == none {
                    continue;
                }
                let k = k as usize;
                let (j, d) = if horizontal { (r * w + k, c.abs_diff(k)) } else { (k * w + c, r.abs_diff(k)) };
                let wgt = weight / d as f64;
                for ch in 0..3 {
                    sum[ch] += wgt * f64::from(src[3 * j + ch]);
                }
                wsum += wgt;
            }
            if wsum > 0.0 {
                for ch in 0..3 {
                    dst[3 * (r * w + c) + ch] = (sum[ch] / wsum + 0.5).clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    out
}

/// Empty-scene depth: outside the mask the raw depth, inside min(D_bg, D_ground) (eq. 3–4).
pub fn empty_depth(depth: &Grid<f32>, mask: &Grid<u8>, ground: &Grid<f32>) -> Grid<f32> {
    let (w, h) = (depth.width, depth.height);
    let mut out = depth.clone();
    for c in 0..w {
        let mut r = 0;
        while r < h {
            if mask.get(c, r) == 0 {
                r += 1;
                continue;
            }
            // A run of masked pixels in this column: its background is the pixel above it.
            let above = if r > 0 { depth.get(c, r - 1) } else { 0.0 };
            while r < h && mask.get(c, r) != 0 {
                let bg = if above > 0.0 { above } else { f32::INFINITY };
                let g = ground.get(c, r);
                let gd = if g > 0.0 { g } else { f32::INFINITY };
                let v = bg.min(gd);
                out.set(c, r, if v.is_finite() { v } else { 0.0 });
                r += 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{lcg, random_image};

    /// The direct definition of [`inpaint`] (column passes, per-pixel look-ups).
    fn naive_inpaint(image: &RgbImage, mask: &Grid<u8>) -> RgbImage {
        let (w, h) = (image.width() as usize, image.height() as usize);
        let mut out = image.clone();
        // Nearest known pixel in each direction, found in one pass per row and per column.
        let none = usize::MAX;
        let (mut left, mut right, mut up, mut down) =
            (vec![none; w * h], vec![none; w * h], vec![none; w * h], vec![none; w * h]);
        for r in 0..h {
            let mut last = none;
            for c in 0..w {
                if mask.get(c, r) == 0 {
                    last = c;
                } else {
                    left[r * w + c] = last;
                }
            }
            let mut last = none;
            for c in (0..w).rev() {
                if mask.get(c, r) == 0 {
                    last = c;
                } else {
                    right[r * w + c] = last;
                }
            }
        }
        for c in 0..w {
            let mut last = none;
            for r in 0..h {
                if mask.get(c, r) == 0 {
                    last = r;
                } else {
                    up[r * w + c] = last;
                }
            }
            let mut last = none;
            for r in (0..h).rev() {
                if mask.get(c, r) == 0 {
                    last = r;
                } else {
                    down[r * w + c] = last;
                }
            }
        }
        for r in 0..h {
            for c in 0..w {
                if mask.get(c, r) == 0 {
                    continue;
                }
                let i = r * w + c;
                let mut sum = [0f64; 3];
                let mut wsum = 0.0;
                let candidates = [
                    (left[i], r, 2.0, true),
                    (right[i], r, 2.0, true),
                    (up[i], c, 1.0, false),
                    (down[i], c, 1.0, false),
                ];
                for (k, fixed, weight, horizontal) in candidates {
                    if k == none {
                        continue;
                    }
                    let (cc, rr) = if horizontal { (k, fixed) } else { (fixed, k) };
                    let d = if horizontal { c.abs_diff(k) } else { r.abs_diff(k) };
                    let p = image.get_pixel(cc as u32, rr as u32).0;
                    let wgt = weight / d as f64;
                    for ch in 0..3 {
                        sum[ch] += wgt * f64::from(p[ch]);
                    }
                    wsum += wgt;
                }
                if wsum > 0.0 {
                    out.put_pixel(
                        c as u32,
                        r as u32,
                        image::Rgb(sum.map(|v| (v / wsum + 0.5).clamp(0.0, 255.0) as u8)),
                    );
                }
            }
        }
        out
    }

    #[test]
    fn inpaint_equals_its_definition() {
        let mut next = lcg(17);
        for (w, h) in [(45, 33), (1, 8), (8, 1), (6, 6)] {
            let image = random_image(w, h, &mut next);
            let data = (0..w * h).map(|_| u8::from(!next().is_multiple_of(3))).collect();
            let mask = Grid { width: w, height: h, data };
            assert_eq!(inpaint(&image, &mask), naive_inpaint(&image, &mask), "{w}×{h}");
        }
    }
}
