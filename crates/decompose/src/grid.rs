//! The morphology IP-Basic needs, over the shared [`Grid`].

pub use ringaug_core::grid::{Grid, dilate_mask};
pub(crate) use ringaug_core::grid::{fold_into, morph_square};

/// Kernel offsets (dx, dy) of a diamond (|dx| + |dy| ≤ r).
pub fn diamond(r: i32) -> Vec<(i32, i32)> {
    let mut k = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if dx.abs() + dy.abs() <= r {
                k.push((dx, dy));
            }
        }
    }
    k
}

/// Kernel offsets of a full square of side 2r + 1.
pub fn square(r: i32) -> Vec<(i32, i32)> {
    (-r..=r).flat_map(|dy| (-r..=r).map(move |dx| (dx, dy))).collect()
}

/// The colour of pixel `i` (row-major) of a packed RGB buffer.
#[inline]
pub(crate) fn rgb_at(raw: &[u8], i: usize) -> [u8; 3] {
    // One bounds check for the three bytes, not one each.
    let px = &raw[3 * i..3 * i + 3];
    [px[0], px[1], px[2]]
}

/// Squared RGB distance of two colours.
#[inline]
pub(crate) fn rgb_dist2(a: [u8; 3], b: [u8; 3]) -> i32 {
    (0..3).map(|k| (i32::from(a[k]) - i32::from(b[k])).pow(2)).sum()
}

/// `max` without the NaN handling of `f32::max` (depths are never NaN), so it vectorises.
#[inline]
fn max_f32(a: f32, b: f32) -> f32 {
    if a > b { a } else { b }
}

/// `min` counterpart of [`max_f32`].
#[inline]
pub(crate) fn min_f32(a: f32, b: f32) -> f32 {
    if a < b { a } else { b }
}

/// Separable max filter over a (2r+1)² square (clipped at the borders).
pub fn dilate_square(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_square(g, r, max_f32)
}

/// Separable min filter over a (2r+1)² square (clipped at the borders).
pub fn erode_square(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_square(g, r, min_f32)
}

/// A filter folding `op` over the 5-pixel cross (the pixel and its 4-neighbours).
fn morph_cross(g: &Grid<f32>, op: impl Fn(f32, f32) -> f32 + Copy) -> Grid<f32> {
    let (w, h) = (g.width, g.height);
    let mut out = g.clone();
    if w == 0 || h == 0 {
        return out;
    }
    for (y, dst) in out.data.chunks_exact_mut(w).enumerate() {
        let row = &g.data[y * w..(y + 1) * w];
        fold_into(&mut dst[1..], &row[..w - 1], op);
        fold_into(&mut dst[..w - 1], &row[1..], op);
        if y > 0 {
            fold_into(dst, &g.data[(y - 1) * w..y * w], op);
        }
        if y + 1 < h {
            fold_into(dst, &g.data[(y + 1) * w..(y + 2) * w], op);
        }
    }
    out
}

/// A filter folding `op` (associative, idempotent) over a diamond (|dx| + |dy| ≤ r, clipped at
/// the borders): r cross filters, since the diamond is the r-fold Minkowski sum of the cross
/// (and a rectangle holds every monotone path between two of its pixels, so clipping commutes
/// with the composition).
fn morph_diamond(g: &Grid<f32>, r: usize, op: impl Fn(f32, f32) -> f32 + Copy) -> Grid<f32> {
    let mut d = g.clone();
    for _ in 0..r {
        d = morph_cross(&d, op);
    }
    d
}

/// Max filter over a diamond (|dx| + |dy| ≤ r, clipped at the borders).
pub fn dilate_diamond(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_diamond(g, r, max_f32)
}

/// Min filter over a diamond (|dx| + |dy| ≤ r, clipped at the borders).
pub fn erode_diamond(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_diamond(g, r, min_f32)
}

/// Median of the valid (> 0) values in a (2r+1)² window (r ≤ 2), applied to valid pixels only.
pub fn masked_median(g: &Grid<f32>, r: i32) -> Grid<f32> {
    let r = r.clamp(0, 2);
    let (w, h) = (g.width, g.height);
    let mut out = g.clone();
    // Pixels left to the general (sorting) path: all of them, except interior 3×3 windows
    // whose nine values are all valid, which take the branch-free network below.
    let mut general = vec![true; w * h];
    if r == 1 && w >= 3 && h >= 3 {
        // The median of a 3×3 window from its columns sorted once each (lo ≤ mid ≤ hi): the
        // median of {max of the lows, median of the mids, min of the highs}. All nine values
        // are valid exactly when the smallest low is.
        let (mut lo, mut md, mut hi) = (vec![0f32; w], vec![0f32; w], vec![0f32; w]);
        for y in 1..h - 1 {
            let (up, mid, dn) =
                (&g.data[(y - 1) * w..y * w], &g.data[y * w..(y + 1) * w], &g.data[(y + 1) * w..(y + 2) * w]);
            for x in 0..w {
                let (a, b, c) = sort3(up[x], mid[x], dn[x]);
                (lo[x], md[x], hi[x]) = (a, b, c);
            }
            let dst = &mut out.data[y * w..(y + 1) * w];
            let flags = &mut general[y * w..(y + 1) * w];
            for x in 1..w - 1 {
                let low = max_f32(max_f32(lo[x - 1], lo[x]), lo[x + 1]);
                let high = min_f32(min_f32(hi[x - 1], hi[x]), hi[x + 1]);
                let (_, mid3, _) = sort3(md[x - 1], md[x], md[x + 1]);
                let (_, m, _) = sort3(low, mid3, high);
                let all = min_f32(min_f32(lo[x - 1], lo[x]), lo[x + 1]) > 0.0;
                dst[x] = if all { m } else { mid[x] };
                flags[x] = !all;
            }
        }
    }
    let mut buf = [0f32; 25];
    let r = r as usize;
    for y in 0..h {
        let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
        for x in 0..w {
            if !general[y * w + x] || g.data[y * w + x] <= 0.0 {
                continue;
            }
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            let mut n = 0;
            for yy in y0..=y1 {
                for &v in &g.data[yy * w + x0..=yy * w + x1] {
                    if v > 0.0 {
                        // Insertion into the sorted prefix.
                        let mut j = n;
                        while j > 0 && buf[j - 1] > v {
                            buf[j] = buf[j - 1];
                            j -= 1;
                        }
                        buf[j] = v;
                        n += 1;
                    }
                }
            }
            out.data[y * w + x] = buf[n / 2];
        }
    }
    out
}

/// Three values in ascending order.
#[inline]
fn sort3(a: f32, b: f32, c: f32) -> (f32, f32, f32) {
    let (a, b) = (min_f32(a, b), max_f32(a, b));
    let (b, c) = (min_f32(b, c), max_f32(b, c));
    let (a, b) = (min_f32(a, b), max_f32(a, b));
    (a, b, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random grid with about a third of the values 0 (unknown).
    fn random_grid(w: usize, h: usize, seed: u64) -> Grid<f32> {
        let mut next = crate::testing::lcg(seed);
        let data = (0..w * h)
            .map(|_| {
                let v = next() % 30;
                if v < 10 { 0.0 } else { v as f32 }
            })
            .collect();
        Grid { width: w, height: h, data }
    }

    /// The direct definition: fold over the kernel's in-grid offsets.
    fn naive(g: &Grid<f32>, kernel: &[(i32, i32)], init: f32, op: fn(f32, f32) -> f32) -> Grid<f32> {
        let (w, h) = (g.width as i32, g.height as i32);
        let mut out = g.clone();
        for y in 0..h {
            for x in 0..w {
                let mut m = init;
                for &(dx, dy) in kernel {
                    let (xx, yy) = (x + dx, y + dy);
                    if xx >= 0 && yy >= 0 && xx < w && yy < h {
                        m = op(m, g.data[(yy * w + xx) as usize]);
                    }
                }
                out.data[(y * w + x) as usize] = m;
            }
        }
        out
    }

    #[test]
    fn separable_filters_equal_their_definition() {
        for (w, h, seed) in [(37, 23, 1), (5, 40, 2), (1, 9, 3), (64, 2, 4)] {
            let g = random_grid(w, h, seed);
            for r in 0..5 {
                assert_eq!(
                    dilate_square(&g, r),
                    naive(&g, &square(r as i32), 0.0, f32::max),
                    "{w}×{h} r={r}"
                );
                assert_eq!(
                    erode_square(&g, r),
                    naive(&g, &square(r as i32), f32::INFINITY, f32::min),
                    "{w}×{h} r={r}"
                );
                assert_eq!(
                    dilate_diamond(&g, r),
                    naive(&g, &diamond(r as i32), 0.0, f32::max),
                    "{w}×{h} r={r}"
                );
                let m =
                    Grid { width: w, height: h, data: g.data.iter().map(|v| u8::from(*v > 25.0)).collect() };
                let want = naive(&g.clone(), &square(r as i32), 0.0, f32::max);
                let want: Vec<u8> = want.data.iter().map(|v| u8::from(*v > 25.0)).collect();
                assert_eq!(dilate_mask(&m, r).data, want, "{w}×{h} r={r}");
            }
        }
    }

    #[test]
    fn masked_median_equals_its_definition() {
        for (w, h, seed) in [(41, 29, 7), (3, 3, 8), (2, 17, 9)] {
            let mut g = random_grid(w, h, seed);
            // Some fully valid patches, so the network path is taken too.
            for v in g.data.iter_mut().take(w * h / 2) {
                if *v == 0.0 {
                    *v = 3.0;
                }
            }
            for r in 0..3 {
                let got = masked_median(&g, r);
                let ri = r as usize;
                for y in 0..h {
                    for x in 0..w {
                        let i = y * w + x;
                        if g.data[i] <= 0.0 {
                            assert_eq!(got.data[i], g.data[i]);
                            continue;
                        }
                        let mut vals: Vec<f32> = (y.saturating_sub(ri)..=(y + ri).min(h - 1))
                            .flat_map(|yy| {
                                (x.saturating_sub(ri)..=(x + ri).min(w - 1)).map(move |xx| (xx, yy))
                            })
                            .map(|(xx, yy)| g.data[yy * w + xx])
                            .filter(|v| *v > 0.0)
                            .collect();
                        vals.sort_by(f32::total_cmp);
                        assert_eq!(got.data[i], vals[vals.len() / 2], "{w}×{h} r={r} at ({x}, {y})");
                    }
                }
            }
        }
    }
}
