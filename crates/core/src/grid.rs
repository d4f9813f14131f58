//! Dense row-major grids (depth, masks, ids) and the square morphology every stage shares.

/// A row-major grid of `T`; as a slice, its values row by row.
#[derive(Clone, Debug, Default, PartialEq)]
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

impl<T> std::ops::Deref for Grid<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.data
    }
}

impl<T> std::ops::DerefMut for Grid<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.data
    }
}

impl<'a, T> IntoIterator for &'a Grid<T> {
    type Item = &'a T;
    type IntoIter = std::slice::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.data.iter()
    }
}

impl<'a, T> IntoIterator for &'a mut Grid<T> {
    type Item = &'a mut T;
    type IntoIter = std::slice::IterMut<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.data.iter_mut()
    }
}

/// `dst[i] = op(dst[i], src[i])` over the common length (a vectorisable inner loop).
#[inline]
pub fn fold_into<T: Copy>(dst: &mut [T], src: &[T], op: impl Fn(T, T) -> T) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = op(*d, *s);
    }
}

/// A separable square filter folding `op` (an associative, idempotent operation such as max,
/// min or OR) over the (2r+1)² window clipped to the grid: shifted-row folds for the horizontal
/// pass, whole-row folds for the vertical pass, so both inner loops vectorise.
pub fn morph_square<T: Copy>(g: &Grid<T>, r: usize, op: impl Fn(T, T) -> T + Copy) -> Grid<T> {
    let (w, h) = (g.width, g.height);
    if w == 0 || h == 0 || r == 0 {
        return g.clone();
    }
    let mut tmp = g.data.clone();
    for (row, out) in g.data.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
        for d in 1..=r.min(w - 1) {
            fold_into(&mut out[d..], &row[..w - d], op);
            fold_into(&mut out[..w - d], &row[d..], op);
        }
    }
    let mut out = tmp.clone();
    for (y, dst) in out.chunks_exact_mut(w).enumerate() {
        for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
            if yy != y {
                fold_into(dst, &tmp[yy * w..(yy + 1) * w], op);
            }
        }
    }
    Grid { width: w, height: h, data: out }
}

/// Dilate a binary mask (0 / non-zero) by a (2r+1)² square; the result is 0 / 1.
pub fn dilate_mask(m: &Grid<u8>, r: usize) -> Grid<u8> {
    let mut d = morph_square(m, r, |a: u8, b: u8| a | b);
    for v in &mut d.data {
        *v = u8::from(*v != 0);
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mask_grows_by_the_square() {
        let mut m = Grid::<u8>::new(7, 5);
        m.set(3, 2, 9);
        let d = dilate_mask(&m, 1);
        let on: Vec<(usize, usize)> =
            (0..5).flat_map(|r| (0..7).map(move |c| (c, r))).filter(|&(c, r)| d.get(c, r) != 0).collect();
        assert_eq!(on, [(2, 1), (3, 1), (4, 1), (2, 2), (3, 2), (4, 2), (2, 3), (3, 3), (4, 3)]);
        assert!(d.data.iter().all(|v| *v <= 1));
        // At the border the window is clipped.
        let mut e = Grid::<u8>::new(3, 3);
        e.set(0, 0, 1);
        assert_eq!(dilate_mask(&e, 2).data, vec![1; 9]);
    }
}
