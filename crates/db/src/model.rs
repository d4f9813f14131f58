//! Object point models as the object database holds them, and the mesh a reader rebuilds from
//! a model's source pixels: two triangles per 2×2 quad of kept pixels of one camera, the
//! diagonal chosen so that more survive; a triangle whose vertices' depths differ by more than
//! `max_depth_step` relative to the nearest is a depth discontinuity and is dropped. Coarser
//! levels of detail ([`ObjectModel::decimated_by`]) are meshed the same way.

/// A fused, textured object model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObjectModel {
    /// Points in the box frame (m).
    pub points: Vec<[f32; 3]>,
    /// sRGB colour per point.
    pub colours: Vec<[u8; 3]>,
    /// Side of each point's source pixel at its depth (m): source depth / focal length.
    pub footprints_m: Vec<f32>,
    /// Source pixel of each point: [camera index in Waymo's order, column, row] at the
    /// working resolution (or, in a decimated level, on its coarser grid).
    pub pixels: Vec<[u16; 3]>,
    /// Triangles of the source-pixel grid, as indices into `points` (a triangle never joins
    /// pixels of two cameras). Derived from `pixels` and `footprints_m` by [`mesh_from_pixels`].
    pub triangles: Vec<[u32; 3]>,
    /// The points on the mesh's rim, ascending: those on an edge of only one triangle or in no
    /// triangle, and their neighbours. Derived from `triangles` by [`rim_vertices`] where a model
    /// is read to be drawn (and in [`ObjectModel::decimated_by`]); empty when not derived (a renderer
    /// then treats every point as on the rim).
    pub rim: Vec<u32>,
    /// Pixels rectified by eq. 1–2.
    pub rectified_pixels: usize,
}

/// How a model's source pixels become points and triangles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelParams {
    /// Largest depth difference inside one triangle, relative to its nearest vertex.
    pub max_depth_step: f32,
    /// Mask pixels within this many pixels of the mask's edge take the depth of the nearest
    /// interior pixel (completed depth bleeds across silhouettes; 0 = off).
    pub edge_clean_px: usize,
    /// Mask pixels within this many pixels of the mask's edge take the colour of the nearest
    /// interior pixel (silhouette pixels mix in the source's background; 0 = off).
    pub edge_colour_px: usize,
}

impl Default for ModelParams {
    fn default() -> Self {
        Self { max_depth_step: 0.05, edge_clean_px: 0, edge_colour_px: 1 }
    }
}

/// Whether three source depths lie on one surface.
fn continuous(z: [f32; 3], max_step: f32) -> bool {
    let lo = z[0].min(z[1]).min(z[2]);
    let hi = z[0].max(z[1]).max(z[2]);
    hi - lo <= max_step * lo
}

/// The triangles of one camera's kept pixels: `index` holds, over the object's rectangle
/// (`width` columns), the point index of each kept pixel or `u32::MAX`, and `depth` its depth.
pub fn grid_triangles(index: &[u32], depth: &[f32], width: usize, params: &ModelParams) -> Vec<[u32; 3]> {
    grid_mesh(depth, width, |i| index[i] != u32::MAX, |i| index[i], |z| continuous(z, params.max_depth_step))
}

/// The grid mesh of a full grid (a camera image as a mesh) as one code per quad, into `out`
/// (cleared first: a caller's reused buffer): every one of the `depth.len()` pixels is a vertex,
/// numbered row-major, and a triangle is kept when `same_surface` holds for its three `depth`
/// values (the quad rule of [`grid_triangles`]). `out[k]` is the code of the quad whose top-left
/// vertex is `k` ([`quad_keeps`], [`quad_triangle`]); the last column and the last row start no
/// quad (code 0: nothing kept).
///
/// The same triangles as the general mesher, in the same order (quads row-major, a quad's kept
/// triangles in the order of [`quad_triangle`]'s `j`), without a list of them: each code is
/// computed without a branch, so that `same_surface` and the choice vectorise when they can.
pub fn full_grid_quad_codes_into(
    out: &mut Vec<u8>,
    depth: &[f32],
    width: usize,
    same_surface: impl Fn([f32; 3]) -> bool,
) {
    out.clear();
    out.resize(depth.len(), 0);
    if width < 2 {
        return;
    }
    let height = depth.len() / width;
    for r in 0..height.saturating_sub(1) {
        let (top, bottom) = (&depth[r * width..(r + 1) * width], &depth[(r + 1) * width..(r + 2) * width]);
        for (c, code) in out[r * width..(r + 1) * width - 1].iter_mut().enumerate() {
            let z = [top[c], top[c + 1], bottom[c], bottom[c + 1]];
            let ok = |t: [usize; 3]| u8::from(same_surface([z[t[0]], z[t[1]], z[t[2]]]));
            let (m, a) = ([ok(MAIN[0]), ok(MAIN[1])], [ok(ANTI[0]), ok(ANTI[1])]);
            let (nm, na) = (m[0] + m[1], a[0] + a[1]);
            let main = (nm > na) | ((nm == na) & ((z[0] - z[3]).abs() <= (z[1] - z[2]).abs()));
            *code = if main { m[0] | m[1] << 1 } else { a[0] | a[1] << 1 | ANTI_CHOSEN };
        }
    }
}

/// Whether a quad of code `code` ([`full_grid_quad_codes_into`]) keeps its triangle `j` (0 or 1).
#[inline]
pub fn quad_keeps(code: u8, j: usize) -> bool {
    code & (1 << j) != 0
}

/// Triangle `j` (0 or 1) of the chosen diagonal of a quad of code `code` whose top-left vertex is
/// `k0` in a `width`-wide grid, as vertex indices.
#[inline]
pub fn quad_triangle(code: u8, j: usize, k0: u32, width: u32) -> [u32; 3] {
    let q = [k0, k0 + 1, k0 + width, k0 + width + 1];
    let t = if code & ANTI_CHOSEN == 0 { MAIN[j] } else { ANTI[j] };
    [q[t[0]], q[t[1]], q[t[2]]]
}

/// The two triangles of a quad on its main diagonal (corners 0 1 / 2 3, rows down; the main
/// diagonal joins 0 and 3) and on the other.
const MAIN: [[usize; 3]; 2] = [[0, 2, 3], [0, 3, 1]];
const ANTI: [[usize; 3]; 2] = [[0, 2, 1], [1, 2, 3]];
/// A quad code's bit for "the other diagonal" ([`full_grid_quad_codes_into`]).
const ANTI_CHOSEN: u8 = 4;

/// The grid mesh over `depth` (`width` columns): which pixels are vertices (`kept`), their ids.
/// Per quad, the diagonal that keeps more triangles is chosen, ties to the one with the smaller
/// `depth` step.
fn grid_mesh(
    depth: &[f32],
    width: usize,
    kept: impl Fn(usize) -> bool,
    id: impl Fn(usize) -> u32,
    same_surface: impl Fn([f32; 3]) -> bool,
) -> Vec<[u32; 3]> {
    let mut out = Vec::with_capacity(2 * depth.len());
    grid_mesh_into(&mut out, depth, width, kept, id, same_surface);
    out
}

/// [`grid_mesh`] appended to `out`.
fn grid_mesh_into(
    out: &mut Vec<[u32; 3]>,
    depth: &[f32],
    width: usize,
    kept: impl Fn(usize) -> bool,
    id: impl Fn(usize) -> u32,
    same_surface: impl Fn([f32; 3]) -> bool,
) {
    out.reserve(2 * depth.len());
    if width < 2 {
        return;
    }
    let height = depth.len() / width;
    for r in 0..height.saturating_sub(1) {
        for c in 0..width - 1 {
            let q = [r * width + c, r * width + c + 1, (r + 1) * width + c, (r + 1) * width + c + 1];
            // Spelled out rather than `q.map(..)`, which does not inline into this hot loop.
            let k = [kept(q[0]), kept(q[1]), kept(q[2]), kept(q[3])];
            let z = [depth[q[0]], depth[q[1]], depth[q[2]], depth[q[3]]];
            // Each of the four candidate triangles tested once.
            let ok =
                |t: [usize; 3]| k[t[0]] && k[t[1]] && k[t[2]] && same_surface([z[t[0]], z[t[1]], z[t[2]]]);
            let (km, ka) = ([ok(MAIN[0]), ok(MAIN[1])], [ok(ANTI[0]), ok(ANTI[1])]);
            let count = |k: [bool; 2]| usize::from(k[0]) + usize::from(k[1]);
            let (nm, na) = (count(km), count(ka));
            let (chosen, keep) = if nm > na || (nm == na && (z[0] - z[3]).abs() <= (z[1] - z[2]).abs()) {
                (MAIN, km)
            } else {
                (ANTI, ka)
            };
            for (t, k) in chosen.into_iter().zip(keep) {
                if k {
                    out.push([id(q[t[0]]), id(q[t[1]]), id(q[t[2]])]);
                }
            }
        }
    }
}

/// The triangles of a model from its points' source pixels: per camera, the grid of its pixels
/// meshed by [`grid_triangles`], with the footprints as depths (one camera has one focal length,
/// so footprint ratios are depth ratios).
pub fn mesh_from_pixels(pixels: &[[u16; 3]], footprints_m: &[f32], params: &ModelParams) -> Vec<[u32; 3]> {
    pixel_grids(pixels)
        .iter()
        .flat_map(|g| {
            let depth: Vec<f32> =
                g.index
                    .iter()
                    .map(|&i| {
                        if i == u32::MAX { 0.0 } else { footprints_m.get(i as usize).copied().unwrap_or(0.0) }
                    })
                    .collect();
            grid_triangles(&g.index, &depth, g.width, params)
        })
        .collect()
}

/// One camera's pixels of a model as a grid over their bounding rectangle.
struct PixelGrid {
    camera: u16,
    /// Left column and top row of the rectangle.
    c0: i32,
    r0: i32,
    width: usize,
    height: usize,
    /// Row-major over the rectangle: the point index of each pixel, `u32::MAX` where none.
    index: Vec<u32>,
}

/// Which point of a model sits at a source pixel: its pixels as a grid per camera.
pub struct PixelIndex {
    grids: Vec<PixelGrid>,
}

impl PixelIndex {
    /// The index of `pixels` ([camera, column, row] per point); where two points share a pixel,
    /// the later one.
    pub fn new(pixels: &[[u16; 3]]) -> Self {
        Self { grids: pixel_grids(pixels) }
    }

    /// The point at column `c`, row `r` of `camera`, if there is one.
    pub fn at(&self, camera: u16, c: i32, r: i32) -> Option<usize> {
        let g = self.grids.iter().find(|g| g.camera == camera)?;
        let (x, y) = (c - g.c0, r - g.r0);
        if x < 0 || y < 0 || x as usize >= g.width || y as usize >= g.height {
            return None;
        }
        let i = g.index[y as usize * g.width + x as usize];
        (i != u32::MAX).then_some(i as usize)
    }
}

/// The grids of a model's pixels, one per camera, in ascending camera order.
fn pixel_grids(pixels: &[[u16; 3]]) -> Vec<PixelGrid> {
    // Per camera (a model spans one or two): its points and their bounding rectangle, in one pass.
    let mut cameras: Vec<(u16, Vec<u32>, [u16; 4])> = Vec::new();
    for (i, &[k, c, r]) in pixels.iter().enumerate() {
        let slot = match cameras.iter().position(|g| g.0 == k) {
            Some(slot) => slot,
            None => {
                cameras.push((k, Vec::new(), [u16::MAX, u16::MAX, 0, 0]));
                cameras.len() - 1
            }
        };
        let (_, ids, b) = &mut cameras[slot];
        ids.push(i as u32);
        *b = [b[0].min(c), b[1].min(r), b[2].max(c), b[3].max(r)];
    }
    cameras.sort_unstable_by_key(|g| g.0);
    cameras
        .into_iter()
        .map(|(camera, ids, [c0, r0, c1, r1])| {
            let (width, height) = (usize::from(c1 - c0) + 1, usize::from(r1 - r0) + 1);
            let mut index = vec![u32::MAX; width * height];
            for i in ids {
                let [_, c, r] = pixels[i as usize];
                index[usize::from(r - r0) * width + usize::from(c - c0)] = i;
            }
            PixelGrid { camera, c0: i32::from(c0), r0: i32::from(r0), width, height, index }
        })
        .collect()
}

/// The points of a mesh of `points` points on its rim, ascending: every point on an edge that
/// only one triangle has, every point in no triangle, and every point that shares a triangle
/// with one of those. Away from the rim, the triangles around a point cover everything near it.
pub fn rim_vertices(points: usize, triangles: &[[u32; 3]]) -> Vec<u32> {
    // Per point, the XOR of a hash (a bijection of u32) of the other end of every triangle edge
    // at it: an edge that two triangles share cancels, so the sum is 0 when every edge at the
    // point is shared, and otherwise but for a 2⁻³²-rare coincidence (which would only skip the
    // point's splat).
    let mix = |v: u32| {
        let x = v.wrapping_add(0x9e37_79b9).wrapping_mul(0x85eb_ca6b);
        (x ^ (x >> 13)).wrapping_mul(0xc2b2_ae35)
    };
    let mut acc = vec![0u32; points];
    let mut used = vec![false; points];
    for t in triangles.iter().filter(|t| t.iter().all(|&v| (v as usize) < points)) {
        let [a, b, c] = t.map(|v| v as usize);
        let [ha, hb, hc] = t.map(mix);
        acc[a] ^= hb ^ hc;
        acc[b] ^= ha ^ hc;
        acc[c] ^= ha ^ hb;
        (used[a], used[b], used[c]) = (true, true, true);
    }
    let mut on_rim: Vec<bool> = acc.iter().zip(&used).map(|(x, u)| *x != 0 || !u).collect();
    // Where the surface is seen obliquely, the footprint of a point one ring in still reaches
    // past the mesh's edge: the rim is two rings wide.
    let first = on_rim.clone();
    for t in triangles {
        if t.iter().any(|&v| first.get(v as usize).copied().unwrap_or(false)) {
            for &v in t {
                if let Some(r) = on_rim.get_mut(v as usize) {
                    *r = true;
                }
            }
        }
    }
    (0..points as u32).filter(|v| on_rim[*v as usize]).collect()
}

impl ObjectModel {
    /// The model on a grid `num / den` times as coarse (`num ≥ den ≥ 1`): grid pixel j of the
    /// coarse grid is source pixel ⌊j · num / den⌋ in both directions (for 3 / 2, columns and
    /// rows 0, 1, 3, 4, 6, …), the footprints `num / den` times as large, meshed anew. What a
    /// renderer draws when a source pixel covers much less than a target pixel. Each kept
    /// point keeps its position; its colour is low-pass filtered over its neighbours
    /// ([`prefiltered_colours`]), so that the coarse grid does not alias the texture.
    pub fn decimated_by(&self, num: u16, den: u16, params: &ModelParams) -> ObjectModel {
        let (num, den) = stride(num, den);
        let coarse = coarse_index(num, den);
        let kept: Vec<(usize, [u16; 3])> = (0..self.points.len())
            .filter_map(|i| {
                let [k, c, r] = self.pixels[i];
                Some((i, [k, coarse(c)?, coarse(r)?]))
            })
            .collect();
        let keep: Vec<usize> = kept.iter().map(|(i, _)| *i).collect();
        let pixels: Vec<[u16; 3]> = kept.iter().map(|(_, p)| *p).collect();
        let ratio = num as f32 / den as f32;
        let footprints_m: Vec<f32> = keep.iter().map(|i| self.footprints_m[*i] * ratio).collect();
        let triangles = mesh_from_pixels(&pixels, &footprints_m, params);
        ObjectModel {
            rim: rim_vertices(keep.len(), &triangles),
            points: keep.iter().map(|i| self.points[*i]).collect(),
            colours: prefiltered_colours(self, &keep, ratio, params.max_depth_step),
            footprints_m,
            pixels,
            triangles,
            rectified_pixels: self.rectified_pixels,
        }
    }

    /// The model with its mesh built anew from its source pixels by `params` (what
    /// [`ObjectModel::decimated_by`] does at each coarser level).
    pub fn meshed(&self, params: &ModelParams) -> ObjectModel {
        let triangles = mesh_from_pixels(&self.pixels, &self.footprints_m, params);
        ObjectModel { rim: rim_vertices(self.points.len(), &triangles), triangles, ..self.clone() }
    }

    /// Whether [`ObjectModel::decimated_by`]`(num, den, ..)` keeps any point, without building it.
    pub fn decimation_keeps_any(&self, num: u16, den: u16) -> bool {
        let (num, den) = stride(num, den);
        let coarse = coarse_index(num, den);
        self.pixels.iter().any(|&[_, c, r]| coarse(c).is_some() && coarse(r).is_some())
    }
}

/// A decimation's stride `num / den` as [`ObjectModel::decimated_by`] takes it: `num ≥ den ≥ 1`.
fn stride(num: u16, den: u16) -> (u32, u32) {
    (u32::from(num.max(1)), u32::from(den.clamp(1, num.max(1))))
}

/// The coarse index of a source column or row on the grid `num / den` ([`stride`]) times as
/// coarse, when one of the coarse grid's pixels is there.
fn coarse_index(num: u32, den: u32) -> impl Fn(u16) -> Option<u16> {
    move |x: u16| {
        let j = (u32::from(x) * den).div_ceil(num);
        (j * num / den == u32::from(x)).then_some(j as u16)
    }
}

/// The colours of the points `keep` of `model` filtered for a grid `stride` times as coarse:
/// per kept point, the mean of its camera's model pixels within `stride` source pixels of it
/// in column and row, weighted by a tent (1 − |dc| / stride)(1 − |dr| / stride), over the pixels
/// on the same surface (footprint within `max_step` of the kept point's, relatively).
fn prefiltered_colours(model: &ObjectModel, keep: &[usize], stride: f32, max_step: f32) -> Vec<[u8; 3]> {
    let radius = (stride.ceil() as i32 - 1).max(0);
    if radius == 0 {
        return keep.iter().map(|i| model.colours[*i]).collect();
    }
    let grids = pixel_grids(&model.pixels);
    // The tent's factor at each offset -radius..=radius.
    let tent: Vec<f32> = (-radius..=radius).map(|d| 1.0 - d.abs() as f32 / stride).collect();
    keep.iter()
        .map(|&i| {
            let [k, c, r] = model.pixels[i];
            let Some(grid) = grids.iter().find(|g| g.camera == k) else { return model.colours[i] };
            let f0 = model.footprints_m[i];
            let (mut sum, mut weight) = ([0f32; 3], 0f32);
            // The neighbours in the grid's rectangle, row by row, in the order of the offsets.
            let (x, y) = (i32::from(c) - grid.c0, i32::from(r) - grid.r0);
            let xs = (x - radius).max(0)..=(x + radius).min(grid.width as i32 - 1);
            for gy in (y - radius).max(0)..=(y + radius).min(grid.height as i32 - 1) {
                let row = &grid.index[gy as usize * grid.width..][..grid.width];
                let w_row = tent[(gy - y + radius) as usize];
                for gx in xs.clone() {
                    let j = row[gx as usize];
                    if j == u32::MAX {
                        continue;
                    }
                    let j = j as usize;
                    let fj = model.footprints_m[j];
                    if (fj - f0).abs() > max_step * fj.min(f0) {
                        continue;
                    }
                    let w = tent[(gx - x + radius) as usize] * w_row;
                    for (s, v) in sum.iter_mut().zip(model.colours[j]) {
                        *s += w * f32::from(v);
                    }
                    weight += w;
                }
            }
            // The point itself is always counted (weight ≥ 1).
            sum.map(|s| (s / weight + 0.5) as u8)
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_rim_of_a_grid_is_its_border_and_its_holes() {
        // 6×6 kept pixels on one plane: the 20 border points and the 12 next to them are on
        // the rim, the 4 inner ones not.
        let p = ModelParams::default();
        let index: Vec<u32> = (0..36).collect();
        let t = grid_triangles(&index, &[1.0; 36], 6, &p);
        let rim = rim_vertices(36, &t);
        assert_eq!(rim.len(), 32);
        assert!([14, 15, 20, 21].iter().all(|v| !rim.contains(v)));
        let index: Vec<u32> = (0..16).collect();
        // A missing pixel puts its neighbours on the rim; a point in no triangle is on it.
        let mut holed = index.clone();
        holed[5] = u32::MAX;
        let t = grid_triangles(&holed, &[1.0; 16], 4, &p);
        let rim = rim_vertices(17, &t);
        assert!(rim.contains(&5), "the hole's own point is in no triangle");
        assert!(rim.contains(&6) && rim.contains(&9) && rim.contains(&10) && rim.contains(&16));
    }

    /// A 6×6 grid of one camera on one plane (footprint 0.1 m), its colour a ramp along the
    /// columns (40 per column); column 2 optionally on another surface.
    fn ramp(step_at_column_2: bool) -> ObjectModel {
        let mut m = ObjectModel::default();
        for r in 0..6u16 {
            for c in 0..6u16 {
                m.points.push([f32::from(c), f32::from(r), 0.0]);
                m.colours.push([(c * 40) as u8; 3]);
                m.footprints_m.push(if step_at_column_2 && c == 2 { 0.2 } else { 0.1 });
                m.pixels.push([1, c, r]);
            }
        }
        m
    }

    #[test]
    fn a_grid_one_and_a_half_times_as_coarse_keeps_two_pixels_of_three_and_filters_colours() {
        let p = ModelParams::default();
        let d = ramp(false).decimated_by(3, 2, &p);
        // Columns and rows 0, 1, 3, 4 (grid pixels 0..4), positions kept, footprints × 1.5.
        assert_eq!(d.points.len(), 16);
        let cols: Vec<f32> = d.points.iter().filter(|q| q[1] == 0.0).map(|q| q[0]).collect();
        assert_eq!(cols, [0.0, 1.0, 3.0, 4.0]);
        assert!(d.pixels.iter().all(|q| q[0] == 1 && q[1] < 4 && q[2] < 4));
        assert!(d.footprints_m.iter().all(|f| (f - 0.15).abs() < 1e-6));
        // A full 4×4 grid meshes into 9 quads.
        assert_eq!(d.triangles.len(), 18);
        // The tent (1/3, 1, 1/3) keeps an inner pixel of a linear ramp; at the border only the
        // inner neighbour counts: (0 · 1 + 40 · 1/3) / (4/3) = 10.
        let colour_at = |m: &ObjectModel, c: f32, r: f32| {
            m.colours[m.points.iter().position(|q| *q == [c, r, 0.0]).unwrap()]
        };
        assert_eq!(colour_at(&d, 1.0, 1.0), [40; 3]);
        assert_eq!(colour_at(&d, 0.0, 1.0), [10; 3]);
        // A pixel on another surface (footprint twice as large) is left out of the filter:
        // (0 · 1/3 + 40 · 1) / (4/3) = 30.
        let stepped = ramp(true).decimated_by(3, 2, &p);
        assert_eq!(colour_at(&stepped, 1.0, 1.0), [30; 3]);
        // Twice as coarse: columns 0, 2, 4 and the tent (1/2, 1, 1/2).
        let half = ramp(false).decimated_by(2, 1, &p);
        assert_eq!(half.points.len(), 9);
        assert_eq!(colour_at(&half, 2.0, 2.0), [80; 3]);
    }

    #[test]
    fn the_full_grid_mesher_gives_the_general_meshers_triangles() {
        // Depths with steps, ties, plateaus and NaN (no source pixel), from a fixed LCG.
        let (w, h) = (53, 29);
        let mut x = 12345u64;
        let depth: Vec<f32> = (0..w * h)
            .map(|_| {
                x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                match (x >> 33) % 10 {
                    0 => f32::NAN,
                    1..=6 => 0.1,
                    7 => 0.1 + ((x >> 40) % 4) as f32 * 0.02,
                    _ => ((x >> 20) % 1000) as f32 / 1000.0,
                }
            })
            .collect();
        let same = |z: [f32; 3]| {
            let (lo, hi) = (z[0].min(z[1]).min(z[2]), z[0].max(z[1]).max(z[2]));
            !z.iter().any(|v| v.is_nan()) && (hi - lo <= 0.05 || hi - lo <= 0.3 * lo)
        };
        let mut codes = Vec::new();
        full_grid_quad_codes_into(&mut codes, &depth, w, same);
        assert_eq!(codes.len(), w * h);
        let fast: Vec<[u32; 3]> = (0..w * h)
            .flat_map(|k| (0..2).map(move |j| (k, j)))
            .filter(|&(k, j)| quad_keeps(codes[k], j))
            .map(|(k, j)| quad_triangle(codes[k], j, k as u32, w as u32))
            .collect();
        let edges = (0..w * h).filter(|k| k % w == w - 1 || k / w == h - 1);
        assert!(edges.into_iter().all(|k| codes[k] == 0), "the last column and row start no quad");
        let general = grid_mesh(&depth, w, |_| true, |i| i as u32, same);
        assert_eq!(fast, general);
        let quads = (w - 1) * (h - 1);
        assert!(general.len() > quads / 2 && general.len() < 2 * quads, "{}", general.len());
    }

    #[test]
    fn a_full_quad_gives_two_triangles_and_a_step_cuts_them() {
        let p = ModelParams { max_depth_step: 0.05, edge_clean_px: 0, edge_colour_px: 0 };
        // 3×2 kept pixels on one plane: 2 quads, 4 triangles covering every pixel.
        let index: Vec<u32> = (0..6).collect();
        let flat = vec![10.0f32; 6];
        let t = grid_triangles(&index, &flat, 3, &p);
        assert_eq!(t.len(), 4);
        let mut used: Vec<u32> = t.iter().flatten().copied().collect();
        used.sort_unstable();
        used.dedup();
        assert_eq!(used, index);
        // The right column 2 m behind: only the left quad survives.
        let step = vec![10.0, 10.0, 12.0, 10.0, 10.0, 12.0];
        assert_eq!(grid_triangles(&index, &step, 3, &p).len(), 2);
        // One missing pixel of a quad keeps the triangle of the other three.
        let mut holed = index.clone();
        holed[0] = u32::MAX;
        let t = grid_triangles(&holed, &flat, 3, &p);
        assert_eq!(t.len(), 3);
        assert!(t.iter().all(|tri| !tri.contains(&u32::MAX)));
    }
}
