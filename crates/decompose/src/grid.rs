//! Dense 2D grids (depth, masks) and the morphology IP-Basic needs.

/// A row-major grid of `T`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid<T> {
    /// Width (columns).
    pub width: usize,
    /// Height (rows).
    pub height: usize,
    /// Values, row-major.
    pub data: Vec<T>,
}

impl<T: Copy + Default> Grid<T> {
    /// A grid filled with the default value.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![T::default(); width * height] }
    }

    /// Value at (col, row).
    #[inline]
    pub fn get(&self, col: usize, row: usize) -> T {
        self.data[row * self.width + col]
    }

    /// Set (col, row).
    #[inline]
    pub fn set(&mut self, col: usize, row: usize, v: T) {
        self.data[row * self.width + col] = v;
    }
}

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

/// Grey dilation (max over the kernel).
pub fn dilate(g: &Grid<f32>, kernel: &[(i32, i32)]) -> Grid<f32> {
    let (w, h) = (g.width as i32, g.height as i32);
    let mut out = Grid::new(g.width, g.height);
    for y in 0..h {
        for x in 0..w {
            let mut m = 0.0f32;
            for &(dx, dy) in kernel {
                let (xx, yy) = (x + dx, y + dy);
                if xx >= 0 && yy >= 0 && xx < w && yy < h {
                    m = m.max(g.data[(yy * w + xx) as usize]);
                }
            }
            out.data[(y * w + x) as usize] = m;
        }
    }
    out
}

/// Separable max filter over a (2r+1)² square: fast for large kernels.
pub fn dilate_square(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_square(g, r, 0.0, f32::max)
}

/// Separable min filter over a (2r+1)² square.
pub fn erode_square(g: &Grid<f32>, r: usize) -> Grid<f32> {
    morph_square(g, r, f32::INFINITY, f32::min)
}

/// A separable square filter folding `op` from `init`: a horizontal pass per row, then a
/// vertical pass row by row (cache-friendly, vectorisable).
fn morph_square(g: &Grid<f32>, r: usize, init: f32, op: fn(f32, f32) -> f32) -> Grid<f32> {
    let (w, h) = (g.width, g.height);
    let mut tmp = Grid::new(w, h);
    for y in 0..h {
        let row = &g.data[y * w..(y + 1) * w];
        let out = &mut tmp.data[y * w..(y + 1) * w];
        for (x, o) in out.iter_mut().enumerate() {
            let (a, b) = (x.saturating_sub(r), (x + r).min(w - 1));
            *o = row[a..=b].iter().copied().fold(init, op);
        }
    }
    let mut out = Grid { width: w, height: h, data: vec![init; w * h] };
    for y in 0..h {
        let (a, b) = (y.saturating_sub(r), (y + r).min(h - 1));
        let dst = &mut out.data[y * w..(y + 1) * w];
        for yy in a..=b {
            let src = &tmp.data[yy * w..(yy + 1) * w];
            for (d, s) in dst.iter_mut().zip(src) {
                *d = op(*d, *s);
            }
        }
    }
    out
}

/// Median of the valid (> 0) values in a (2r+1)² window (r ≤ 2), applied to valid pixels only.
pub fn masked_median(g: &Grid<f32>, r: i32) -> Grid<f32> {
    let r = r.clamp(0, 2);
    let (w, h) = (g.width as i32, g.height as i32);
    let mut out = g.clone();
    let mut buf = [0f32; 25];
    for y in 0..h {
        let (y0, y1) = ((y - r).max(0), (y + r).min(h - 1));
        for x in 0..w {
            if g.data[(y * w + x) as usize] <= 0.0 {
                continue;
            }
            // Interior 3×3 windows with every value valid take a branch-free sorting network.
            if r == 1 && x > 0 && y > 0 && x < w - 1 && y < h - 1 {
                let at = |dx: i32, dy: i32| g.data[((y + dy) * w + x + dx) as usize];
                let p = [
                    at(-1, -1),
                    at(0, -1),
                    at(1, -1),
                    at(-1, 0),
                    at(0, 0),
                    at(1, 0),
                    at(-1, 1),
                    at(0, 1),
                    at(1, 1),
                ];
                if p.iter().all(|v| *v > 0.0) {
                    out.data[(y * w + x) as usize] = median9(p);
                    continue;
                }
            }
            let (x0, x1) = ((x - r).max(0), (x + r).min(w - 1));
            let mut n = 0;
            for yy in y0..=y1 {
                for xx in x0..=x1 {
                    let v = g.data[(yy * w + xx) as usize];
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
            out.data[(y * w + x) as usize] = buf[n / 2];
        }
    }
    out
}

/// The median of nine values by the classic 19-exchange sorting network.
fn median9(mut p: [f32; 9]) -> f32 {
    let mut s = |a: usize, b: usize| {
        let (lo, hi) = (p[a].min(p[b]), p[a].max(p[b]));
        p[a] = lo;
        p[b] = hi;
    };
    for (a, b) in [
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 1),
        (3, 4),
        (6, 7),
        (1, 2),
        (4, 5),
        (7, 8),
        (0, 3),
        (5, 8),
        (4, 7),
        (3, 6),
        (1, 4),
        (2, 5),
        (4, 7),
        (4, 2),
        (6, 4),
        (4, 2),
    ] {
        s(a, b);
    }
    p[4]
}

/// Dilate binary mask by a (2r+1)² square.
pub fn dilate_mask(m: &Grid<u8>, r: usize) -> Grid<u8> {
    let f = Grid { width: m.width, height: m.height, data: m.data.iter().map(|v| f32::from(*v)).collect() };
    let d = dilate_square(&f, r);
    Grid { width: m.width, height: m.height, data: d.data.iter().map(|v| u8::from(*v > 0.0)).collect() }
}

#[cfg(test)]
mod tests {
    #[test]
    fn median9_is_the_median() {
        let mut x = 12345u64;
        for _ in 0..2000 {
            let mut p = [0f32; 9];
            for v in &mut p {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                *v = ((x >> 40) % 17) as f32;
            }
            let mut s = p;
            s.sort_by(f32::total_cmp);
            assert_eq!(super::median9(p), s[4], "{p:?}");
        }
    }
}
