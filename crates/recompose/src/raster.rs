//! The object rasterizer: a textured point model with its source-pixel mesh, rendered into a
//! pinhole camera with a z-buffer (docs/design.md#one-rasterizer, docs/rig.md#method-study).
//!
//! Two passes, both z-buffered on 1/z:
//! 1. **Mesh**: the model's triangles (two per 2×2 quad of neighbouring source pixels, cut at
//!    depth discontinuities when the database was built) rasterised with edge functions at pixel
//!    centres, colour interpolated within each (about one-pixel) triangle.
//! 2. **Footprints**: every point splats the square its source pixel covers at the new depth
//!    (`f · footprint_m / z`, at least 1 px, at most `max_footprint_px`), half-open so abutting
//!    squares tile, but only into pixels the mesh left empty. A mesh through pixel *centres*
//!    stops half a source pixel inside the true silhouette and leaves cracks where it was cut;
//!    this pass restores both without the paper's 3×3 dilation halo.
//!
//! The paper's recipe (1-px splat without a z-test, then a 3×3 dilation that copies the nearest
//! splatted pixel) is kept as [`render_object_reference`] so tests can measure against it.

use crate::scratch;
use ringaug_db::ObjectModel;
use ringaug_db::model::{ModelParams, quad_keeps, quad_triangle};
use ringaug_geometry::{Box3, BoxFrame, Frame, OpenCvCamera, PinholeCamera, Rigid3};
use std::ops::Range;
use std::sync::OnceLock;

/// Rasterizer settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RasterParams {
    /// Triangles whose screen bounding box is wider or taller than this are skipped (px): a
    /// guard against sliver triangles stretched across the image.
    pub max_triangle_px: f32,
    /// Largest side of a footprint splat (px).
    pub max_footprint_px: f32,
    /// Points nearer than this to the camera plane are not drawn (m).
    pub near_m: f32,
}

impl Default for RasterParams {
    fn default() -> Self {
        Self { max_triangle_px: 64.0, max_footprint_px: 6.0, near_m: 0.1 }
    }
}

/// An object rendered into one camera, in a buffer over its bounding rectangle.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectImage {
    /// Left column of the rectangle in the camera image.
    pub x0: usize,
    /// Top row.
    pub y0: usize,
    /// Rectangle width (px).
    pub width: usize,
    /// Rectangle height (px).
    pub height: usize,
    /// 1 / depth (1/m) per pixel, 0 where the object is not drawn.
    pub inv_depth: Vec<f32>,
    /// sRGB colour per pixel (meaningful where `inv_depth > 0`).
    pub rgb: Vec<[u8; 3]>,
}

impl ObjectImage {
    /// Pixels the object covers.
    pub fn pixels(&self) -> usize {
        self.inv_depth.iter().filter(|v| **v > 0.0).count()
    }

    /// Every covered pixel as (camera-image index, depth m, colour), row-major.
    pub fn covered(&self, image_width: usize) -> impl Iterator<Item = (usize, f32, [u8; 3])> + '_ {
        self.covered_at().map(move |(x, y, z, rgb)| (y * image_width + x, z, rgb))
    }

    /// Every covered pixel as (camera-image column, row, depth m, colour), row-major.
    pub fn covered_at(&self) -> impl Iterator<Item = (usize, usize, f32, [u8; 3])> + '_ {
        self.inv_depth
            .chunks_exact(self.width.max(1))
            .zip(self.rgb.chunks_exact(self.width.max(1)))
            .enumerate()
            .flat_map(move |(r, (zs, cs))| {
                zs.iter()
                    .zip(cs)
                    .enumerate()
                    .filter(|(_, (iz, _))| **iz > 0.0)
                    .map(move |(c, (iz, rgb))| (self.x0 + c, self.y0 + r, 1.0 / iz, *rgb))
            })
    }
}

/// A model vertex projected into the target camera: (u, v) in px, 1/z; `iz = 0` when behind
/// the near plane.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Vertex {
    pub(crate) u: f32,
    pub(crate) v: f32,
    pub(crate) iz: f32,
}

scratch::pooled!(Vertex => VERTICES);

/// Points are projected in chunks of this many; a chunk whose bounding box cannot reach the image
/// is not projected at all (a vehicle that only grazes a camera costs that camera little).
const CHUNK: usize = 256;

/// The pixel rectangle (u0, v0, u1, v1) spanned by the part of the convex hull of `points`
/// (camera frame, m) in front of the plane z = `near`: the projections of the points in front
/// and of the crossings of every segment from a point in front to one behind (which include the
/// hull's edges). `None` when the whole hull is behind the plane.
pub(crate) fn hull_pixel_rect(points: &[[f64; 3]; 8], near: f64, cam: &PinholeCamera) -> Option<[f64; 4]> {
    let i = &cam.intrinsics;
    let mut r = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    let mut add = |p: [f64; 3]| {
        let (u, v) = (i.f_x_px * p[0] / p[2] + i.c_x_px, i.f_y_px * p[1] / p[2] + i.c_y_px);
        r = [r[0].min(u), r[1].min(v), r[2].max(u), r[3].max(v)];
    };
    for p in points.iter().filter(|p| p[2] > near) {
        add(*p);
        for q in points.iter().filter(|q| q[2] <= near) {
            let t = (p[2] - near) / (p[2] - q[2]);
            add(std::array::from_fn(|k| if k == 2 { near } else { p[k] + t * (q[k] - p[k]) }));
        }
    }
    (r[0] <= r[2]).then_some(r)
}

/// The pixels [x0, x1) × [y0, y1) of `cam`'s image that the part of box `b` (vehicle frame) in
/// front of the plane z = `near` can cover, as [x0, y0, x1, y1]; `None` when none.
pub(crate) fn box_pixel_range(b: &Box3, cam: &PinholeCamera, near: f64) -> Option<[usize; 4]> {
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let camera_from_vehicle = cam.camera_from_vehicle();
    let corners = b.corners().map(|p| (camera_from_vehicle * p).coords.to_array());
    let [u0, v0, u1, v1] = hull_pixel_rect(&corners, near, cam)?;
    let clamp = |v: f64, n: usize| v.floor().clamp(0.0, n as f64) as usize;
    let r = [clamp(u0, w), clamp(v0, h), clamp(u1 + 1.0, w), clamp(v1 + 1.0, h)];
    (r[0] < r[2] && r[1] < r[3]).then_some(r)
}

/// Whether a pixel rectangle overlaps `cam`'s image grown by `grow` px.
pub(crate) fn overlaps_image(r: [f64; 4], cam: &PinholeCamera, grow: f64) -> bool {
    r[2] >= -grow
        && r[3] >= -grow
        && r[0] < f64::from(cam.width_px) + grow
        && r[1] < f64::from(cam.height_px) + grow
}

/// Whether the box-frame axis-aligned box [lo, hi] may project into `cam`'s image (grown by
/// `grow` px).
fn may_reach(
    lo: [f32; 3],
    hi: [f32; 3],
    m: &[[f32; 3]; 3],
    t: [f32; 3],
    cam: &PinholeCamera,
    near: f32,
    grow: f32,
) -> bool {
    let corners: [[f64; 3]; 8] = std::array::from_fn(|k| {
        let p = [
            if k & 1 == 0 { lo[0] } else { hi[0] },
            if k & 2 == 0 { lo[1] } else { hi[1] },
            if k & 4 == 0 { lo[2] } else { hi[2] },
        ];
        std::array::from_fn(|r| f64::from(m[r][0] * p[0] + m[r][1] * p[1] + m[r][2] * p[2] + t[r]))
    });
    hull_pixel_rect(&corners, f64::from(near), cam).is_some_and(|r| overlaps_image(r, cam, f64::from(grow)))
}

/// A point set given [`CHUNK`] points at a time (the last chunk shorter), for [`chunk_bounds`]
/// and [`project_into`]: a slice of points, or a camera's pixels at their depths
/// ([`GridPoints`]) made on the fly.
pub(crate) trait Points {
    /// How many points.
    fn len(&self) -> usize;
    /// Chunk `i`'s points, in `buf` if they have to be made.
    fn chunk<'b>(&'b self, i: usize, buf: &'b mut [[f32; 3]; CHUNK]) -> &'b [[f32; 3]];
    /// How many points chunk `i` holds.
    fn chunk_len(&self, i: usize) -> usize {
        (self.len() - i * CHUNK).min(CHUNK)
    }
}

impl Points for [[f32; 3]] {
    fn len(&self) -> usize {
        <[[f32; 3]]>::len(self)
    }

    fn chunk<'b>(&'b self, i: usize, _: &'b mut [[f32; 3]; CHUNK]) -> &'b [[f32; 3]] {
        &self[i * CHUNK..(i * CHUNK + CHUNK).min(<[[f32; 3]]>::len(self))]
    }
}

/// The pixels of a `xs.len()`-wide camera image as points of its camera frame, row-major:
/// pixel (c, r) at `[xs[c] · z, ys[r] · z, z]` with `z = zs[r · width + c]`. The same values
/// a stored point list would hold, without its 12 bytes a pixel.
pub(crate) struct GridPoints<'a> {
    pub(crate) xs: &'a [f32],
    pub(crate) ys: &'a [f32],
    pub(crate) zs: &'a [f32],
}

impl Points for GridPoints<'_> {
    fn len(&self) -> usize {
        self.zs.len()
    }

    fn chunk<'b>(&'b self, i: usize, buf: &'b mut [[f32; 3]; CHUNK]) -> &'b [[f32; 3]] {
        let (start, n) = (i * CHUNK, self.chunk_len(i));
        let w = self.xs.len();
        // Row by row: a run of one row's pixels shares its y ray.
        let mut done = 0;
        while done < n {
            let k = start + done;
            let (r, c) = (k / w, k % w);
            let run = (w - c).min(n - done);
            let y = self.ys[r];
            let zs = self.zs[k..k + run].iter().zip(&self.xs[c..c + run]);
            for (p, (&z, &x)) in buf[done..done + run].iter_mut().zip(zs) {
                *p = [x * z, y * z, z];
            }
            done += run;
        }
        &buf[..n]
    }
}

/// The bounds of each [`CHUNK`] of a point set, for [`project_into`]: per chunk, of its points
/// nearer than `far_from` and of the others, (lowest corner, highest corner, any point).
pub(crate) type ChunkBounds = Vec<[([f32; 3], [f32; 3], bool); 2]>;

/// [`ChunkBounds`] of `points`. Points with `z ≥ far_from` (a scene's pixels without depth, all
/// at one far distance) are bounded apart from the others, so a chunk's sky does not make its
/// bounding box reach everywhere; NaN coordinates bound nothing.
pub(crate) fn chunk_bounds<P: Points + ?Sized>(points: &P, far_from: f32) -> ChunkBounds {
    let mut buf = [[0f32; 3]; CHUNK];
    (0..points.len().div_ceil(CHUNK))
        .map(|i| {
            let chunk = points.chunk(i, &mut buf);
            let mut b = [([f32::MAX; 3], [f32::MIN; 3], false); 2];
            for p in chunk {
                let (lo, hi, any) = &mut b[usize::from(p[2] >= far_from)];
                for k in 0..3 {
                    (lo[k], hi[k]) = (lo[k].min(p[k]), hi[k].max(p[k]));
                }
                *any = true;
            }
            b
        })
        .collect()
}

/// `points` (in frame `F`, their [`chunk_bounds`] `bounds`) projected into `cam` placed by
/// `camera_from_src`, into `out` (cleared first; a buffer of [`crate::scratch`]'s, say); chunks
/// that cannot reach the image (grown by `grow` px) are not projected and come out hidden.
#[allow(clippy::too_many_arguments)]
pub(crate) fn project_into<F: Frame, P: Points + ?Sized>(
    out: &mut Vec<Vertex>,
    points: &P,
    bounds: &ChunkBounds,
    cam: &PinholeCamera,
    camera_from_src: &Rigid3<OpenCvCamera, F>,
    near: f32,
    grow: f32,
) {
    out.clear();
    out.reserve(points.len());
    let r = camera_from_src.rotation();
    let t = camera_from_src.translation();
    let m = [
        [r.x_axis.x as f32, r.y_axis.x as f32, r.z_axis.x as f32],
        [r.x_axis.y as f32, r.y_axis.y as f32, r.z_axis.y as f32],
        [r.x_axis.z as f32, r.y_axis.z as f32, r.z_axis.z as f32],
    ];
    let (tx, ty, tz) = (t.x as f32, t.y as f32, t.z as f32);
    let i = &cam.intrinsics;
    let (fx, fy, cx, cy) = (i.f_x_px as f32, i.f_y_px as f32, i.c_x_px as f32, i.c_y_px as f32);
    let hidden = Vertex { u: 0.0, v: 0.0, iz: 0.0 };
    debug_assert_eq!(bounds.len(), points.len().div_ceil(CHUNK), "the bounds of other points");
    let mut buf = [[0f32; 3]; CHUNK];
    for (i, b) in bounds.iter().enumerate().take(points.len().div_ceil(CHUNK)) {
        let reaches =
            b.iter().any(|(lo, hi, any)| *any && may_reach(*lo, *hi, &m, [tx, ty, tz], cam, near, grow));
        if !reaches {
            out.extend(std::iter::repeat_n(hidden, points.chunk_len(i)));
            continue;
        }
        let chunk = points.chunk(i, &mut buf);
        let start = out.len();
        out.resize(start + chunk.len(), hidden);
        // Branch-free so that the loop vectorises: hidden points select (0, 0, 0).
        for (o, p) in out[start..].iter_mut().zip(chunk) {
            let x = m[0][0] * p[0] + m[0][1] * p[1] + m[0][2] * p[2] + tx;
            let y = m[1][0] * p[0] + m[1][1] * p[1] + m[1][2] * p[2] + ty;
            let z = m[2][0] * p[0] + m[2][1] * p[1] + m[2][2] * p[2] + tz;
            let seen = z > near;
            let iz = 1.0 / z;
            *o = Vertex {
                u: if seen { fx * x * iz + cx } else { 0.0 },
                v: if seen { fy * y * iz + cy } else { 0.0 },
                iz: if seen { iz } else { 0.0 },
            };
        }
    }
}

/// The pixel rectangle [x0, x1) × [y0, y1) that the projected vertices (grown by `grow` px) can
/// touch, clipped to the image; `None` when empty.
fn bounds(verts: &[Vertex], grow: f32, w: u32, h: u32) -> Option<(usize, usize, usize, usize)> {
    let (mut u0, mut v0, mut u1, mut v1) = (f32::MAX, f32::MAX, f32::MIN, f32::MIN);
    for p in verts.iter().filter(|p| p.iz > 0.0) {
        (u0, v0, u1, v1) = (u0.min(p.u), v0.min(p.v), u1.max(p.u), v1.max(p.v));
    }
    if u0 > u1 {
        return None;
    }
    let x0 = (u0 - grow).floor().max(0.0);
    let y0 = (v0 - grow).floor().max(0.0);
    let x1 = (u1 + grow).ceil().min(w as f32);
    let y1 = (v1 + grow).ceil().min(h as f32);
    (x1 > x0 && y1 > y0).then_some((x0 as usize, y0 as usize, x1 as usize, y1 as usize))
}

fn blank(rect: (usize, usize, usize, usize)) -> ObjectImage {
    let (x0, y0, x1, y1) = rect;
    let (width, height) = (x1 - x0, y1 - y0);
    ObjectImage {
        x0,
        y0,
        width,
        height,
        inv_depth: vec![0.0; width * height],
        rgb: vec![[0; 3]; width * height],
    }
}

/// x rounded half away from zero, for |x| < 2³¹, without a libm call.
#[inline]
pub(crate) fn round_i(x: f32) -> i32 {
    (x + 0.5f32.copysign(x)) as i32
}

/// Sub-pixel steps of the mesh pass's fixed-point vertex positions.
const SUBPIXEL: f32 = 16.0;
const SUBPIXEL_SHIFT: i32 = 4;

/// A vertex in fixed point (1/16 px, rectangle pixel-centre coordinates), or [`HIDDEN`] when it
/// is behind the camera or absurdly far outside the image.
#[inline]
pub(crate) fn fixed(p: &Vertex) -> [i32; 2] {
    const LIMIT: f32 = 1.0e6;
    // `&`, not `&&`, and both roundings always made: branch-free, so that a loop over the
    // vertices vectorises (`as` saturates whatever the value).
    let drawn = (p.iz > 0.0) & (p.u.abs() < LIMIT) & (p.v.abs() < LIMIT);
    let (u, v) = (round_i(p.u * SUBPIXEL), round_i(p.v * SUBPIXEL));
    if drawn { [u, v] } else { HIDDEN }
}

/// The fixed-point position of a vertex that is not drawn (no real vertex is this far out).
pub(crate) const HIDDEN: [i32; 2] = [i32::MIN, i32::MIN];

/// The winner of a pixel in a z-buffered triangle pass: the triangle's tag and the barycentric
/// weights of its first two vertices at the pixel centre; [`NO_TRIANGLE`] where none.
pub(crate) type Winner = (u32, [f32; 2]);
/// No triangle covers the pixel centre.
pub(crate) const NO_TRIANGLE: u32 = u32::MAX;

/// A z-buffer over a `width`-wide image (1/z, 0 = empty) and the winning triangle per pixel.
pub(crate) struct ZBuffer {
    pub(crate) width: usize,
    pub(crate) height: usize,
    pub(crate) inv_depth: Vec<f32>,
    pub(crate) winner: Vec<Winner>,
}

impl ZBuffer {
    /// An empty z-buffer, its buffers from this thread's pool ([`crate::scratch`]).
    pub(crate) fn new(width: usize, height: usize) -> Self {
        let n = width * height;
        let (inv_depth, winner) = (scratch::take(n, 0.0), scratch::take(n, (NO_TRIANGLE, [0.0; 2])));
        Self { width, height, inv_depth, winner }
    }
}

impl Drop for ZBuffer {
    fn drop(&mut self) {
        scratch::give(std::mem::take(&mut self.inv_depth));
        scratch::give(std::mem::take(&mut self.winner));
    }
}

/// Which pixels of an image a pass is for, as a summed-area table of them over a rectangle: a
/// triangle that holds no such pixel's centre is not drawn (the others' winners do not depend on
/// it: the z-test is per pixel).
pub(crate) struct PixelMask {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
    /// (x1 − x0 + 1) × (y1 − y0 + 1): the wanted pixels above and left of each corner.
    sat: Vec<u32>,
}

impl PixelMask {
    /// The pixels of the `width`-wide image's rectangle [x0, x1) × [y0, y1) for which `wanted`
    /// holds (given their index in the image).
    pub(crate) fn new(width: usize, [x0, y0, x1, y1]: [usize; 4], wanted: impl Fn(usize) -> bool) -> Self {
        let sw = x1 - x0 + 1;
        let mut sat = vec![0u32; sw * (y1 - y0 + 1)];
        for r in y0..y1 {
            let (above, here) = sat[(r - y0) * sw..(r - y0 + 2) * sw].split_at_mut(sw);
            let mut run = 0;
            for c in x0..x1 {
                run += u32::from(wanted(r * width + c));
                here[c - x0 + 1] = above[c - x0 + 1] + run;
            }
        }
        let i = |v: usize| v as i32;
        Self { x0: i(x0), y0: i(y0), x1: i(x1), y1: i(y1), sat }
    }

    /// Whether any wanted pixel lies in [cx0, cx1) × [cy0, cy1).
    #[inline]
    pub(crate) fn any(&self, cx0: i32, cy0: i32, cx1: i32, cy1: i32) -> bool {
        let (a0, a1) = (cx0.clamp(self.x0, self.x1) - self.x0, cx1.clamp(self.x0, self.x1) - self.x0);
        let (b0, b1) = (cy0.clamp(self.y0, self.y1) - self.y0, cy1.clamp(self.y0, self.y1) - self.y0);
        if a0 >= a1 || b0 >= b1 {
            return false;
        }
        let sw = (self.x1 - self.x0 + 1) as usize;
        let at = |x: i32, y: i32| self.sat[y as usize * sw + x as usize];
        at(a1, b1) + at(a0, b0) > at(a0, b1) + at(a1, b0)
    }
}

/// Every triangle z-buffered into `zb`, tagged `tag_base + its index`: see
/// [`raster_triangles_with`]. With `only`, the triangles that hold none of its pixels are
/// skipped.
#[cfg(test)]
pub(crate) fn raster_triangles(
    zb: &mut ZBuffer,
    verts: &[Vertex],
    fx: &[[i32; 2]],
    triangles: &[[u32; 3]],
    tag_base: u32,
    max_px: f32,
    only: Option<&PixelMask>,
) {
    let ZBuffer { width, height, inv_depth, winner } = zb;
    raster_triangles_with(
        inv_depth,
        *width,
        *height,
        verts,
        fx,
        triangles,
        max_px,
        only,
        |k, ti, _, w, _| {
            winner[k] = (tag_base + ti, w);
        },
    );
}

/// The pixel centres (columns or rows) whose fixed-point coordinate lies in [lo, hi]: the centres
/// a triangle whose box spans [lo, hi] may hold.
#[inline]
pub(crate) fn centres_in(lo: i32, hi: i32) -> Range<i32> {
    (lo + (1 << SUBPIXEL_SHIFT) - 1) >> SUBPIXEL_SHIFT..(hi >> SUBPIXEL_SHIFT) + 1
}

/// Twice the signed area of (p, q, (x, y)), in fixed point.
#[inline]
fn edge(p: [i32; 2], q: [i32; 2], x: i32, y: i32) -> i32 {
    (q[0] - p[0]) * (y - p[1]) - (q[1] - p[1]) * (x - p[0])
}

/// Every triangle z-buffered into `inv_depth` (1/z, 0 = empty, `width` × `height`), calling
/// `plot(pixel, triangle index, triangle, barycentric weights of its first two vertices, 1/z)` each time
/// a triangle wins a pixel (the last call for a pixel is its final winner). `verts` are in the
/// buffer's pixel-centre coordinates (pixel (c, r) has its centre at (c, r)). Coverage is
/// decided exactly on 1/16-px fixed-point positions (a pixel centre on an edge belongs to both
/// triangles; the z-test picks one). Triangles whose bounding box exceeds `max_px` (at most
/// [`MAX_TRIANGLE_PX`]) are skipped, and so are, with `only`, those that hold none of its
/// pixels' centres. `fx[i] = fixed(&verts[i])`, computed once by the caller
/// (which may draw one vertex set's triangles in several slices).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn raster_triangles_with(
    inv_depth: &mut [f32],
    width: usize,
    height: usize,
    verts: &[Vertex],
    fx: &[[i32; 2]],
    triangles: &[[u32; 3]],
    max_px: f32,
    only: Option<&PixelMask>,
    mut plot: impl FnMut(usize, u32, [u32; 3], [f32; 2], f32),
) {
    let pass = TrianglePass::new(width, height, verts, fx, max_px, only);
    for (ti, t) in triangles.iter().enumerate() {
        pass.draw(inv_depth, ti as u32, *t, &mut plot);
    }
}

/// The triangles of quads `quads` of a full grid mesh `grid_width` vertices wide (`codes`: one
/// per vertex, [`ringaug_db::model::full_grid_quad_codes_into`]), z-buffered into `zb` in
/// order, as [`raster_triangles`] draws a list of them; triangle `j` of the quad whose top-left
/// vertex is `k` wins with tag `tag_base + 2·k + j`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn raster_quads(
    zb: &mut ZBuffer,
    verts: &[Vertex],
    fx: &[[i32; 2]],
    codes: &[u8],
    quads: Range<usize>,
    grid_width: usize,
    tag_base: u32,
    max_px: f32,
    only: Option<&PixelMask>,
) {
    let ZBuffer { width, height, inv_depth, winner } = zb;
    let pass = TrianglePass::new(*width, *height, verts, fx, max_px, only);
    let mut plot = |k: usize, ti: u32, _: [u32; 3], w: [f32; 2], _: f32| winner[k] = (tag_base + ti, w);
    // Per code, each triangle's vertices as offsets from the quad's top-left vertex.
    let offsets: [[[u32; 3]; 2]; 8] = std::array::from_fn(|code| {
        std::array::from_fn(|j| quad_triangle(code as u8, j, 0, grid_width as u32))
    });
    for k in quads {
        let code = codes[k];
        if code & 3 == 0 {
            continue;
        }
        let at = |j: usize| offsets[usize::from(code & 7)][j].map(|o| o + k as u32);
        if quad_keeps(code, 0) {
            pass.draw(inv_depth, 2 * k as u32, at(0), &mut plot);
        }
        if quad_keeps(code, 1) {
            pass.draw(inv_depth, 2 * k as u32 + 1, at(1), &mut plot);
        }
    }
}

/// One z-buffered triangle pass's fixed state ([`raster_triangles_with`]), copied into each
/// draw so that it stays in registers.
#[derive(Clone, Copy)]
struct TrianglePass<'a> {
    width: usize,
    size: (i32, i32),
    verts: &'a [Vertex],
    fx: &'a [[i32; 2]],
    max_fx: i32,
    only: Option<&'a PixelMask>,
}

impl<'a> TrianglePass<'a> {
    fn new(
        width: usize,
        height: usize,
        verts: &'a [Vertex],
        fx: &'a [[i32; 2]],
        max_px: f32,
        only: Option<&'a PixelMask>,
    ) -> Self {
        // Boxes of at most 2¹⁴ fixed-point steps keep every edge function within i32.
        let max_fx = (max_px.min(MAX_TRIANGLE_PX) * SUBPIXEL) as i32;
        Self { width, size: (width as i32, height as i32), verts, fx, max_fx, only }
    }

    /// Triangle `t` (index `ti`) z-buffered into `inv_depth`, `plot` called each time it wins a
    /// pixel.
    #[inline(always)]
    fn draw(
        self,
        inv_depth: &mut [f32],
        ti: u32,
        t: [u32; 3],
        plot: &mut impl FnMut(usize, u32, [u32; 3], [f32; 2], f32),
    ) {
        let (fx, verts, width, (w, h)) = (self.fx, self.verts, self.width, self.size);
        let (max_fx, only) = (self.max_fx, self.only);
        let (a, b, c) = (fx[t[0] as usize], fx[t[1] as usize], fx[t[2] as usize]);
        // A hidden vertex is HIDDEN in both coordinates: its first tells.
        if a[0] == HIDDEN[0] || b[0] == HIDDEN[0] || c[0] == HIDDEN[0] {
            return;
        }
        let (u0, u1) = (a[0].min(b[0]).min(c[0]), a[0].max(b[0]).max(c[0]));
        let (v0, v1) = (a[1].min(b[1]).min(c[1]), a[1].max(b[1]).max(c[1]));
        if u1 - u0 > max_fx || v1 - v0 > max_fx {
            return;
        }
        // Pixel centres inside the box; most triangles of a model near its source scale hold
        // none or one.
        let (xs, ys) = (centres_in(u0, u1), centres_in(v0, v1));
        let (cx0, cx1) = (xs.start.max(0), xs.end.min(w));
        let (cy0, cy1) = (ys.start.max(0), ys.end.min(h));
        if cx0 >= cx1 || cy0 >= cy1 || only.is_some_and(|m| !m.any(cx0, cy0, cx1, cy1)) {
            return;
        }
        let area = edge(a, b, c[0], c[1]);
        if area == 0 {
            return;
        }
        // Edge functions signed so that inside is "all three ≥ 0" whatever the winding; the
        // barycentric weights e/area do not change.
        let sign = area.signum();
        // Computed before the first pixel needs it, off the z-test's dependency chain.
        let area2 = (sign * area) as f32;
        let inv_area = 1.0 / area2;
        let (za, zb, zc) = (verts[t[0] as usize].iz, verts[t[1] as usize].iz, verts[t[2] as usize].iz);
        // The same test for the one pixel centre most boxes hold, without the loops' set-up.
        if cx1 - cx0 == 1 && cy1 - cy0 == 1 {
            let (x, y) = (cx0 << SUBPIXEL_SHIFT, cy0 << SUBPIXEL_SHIFT);
            let (e0, e1, e2) = (sign * edge(b, c, x, y), sign * edge(c, a, x, y), sign * edge(a, b, x, y));
            let k = cy0 as usize * width + cx0 as usize;
            let scaled = e0 as f32 * za + e1 as f32 * zb + e2 as f32 * zc;
            if (e0 | e1 | e2) >= 0 && scaled > inv_depth[k] * area2 {
                let iz = scaled * inv_area;
                inv_depth[k] = iz;
                plot(k, ti, t, [e0 as f32 * inv_area, e1 as f32 * inv_area], iz);
            }
            return;
        }
        for r in cy0..cy1 {
            let y = r << SUBPIXEL_SHIFT;
            for cc in cx0..cx1 {
                let x = cc << SUBPIXEL_SHIFT;
                let (e0, e1, e2) =
                    (sign * edge(b, c, x, y), sign * edge(c, a, x, y), sign * edge(a, b, x, y));
                if (e0 | e1 | e2) < 0 {
                    continue;
                }
                // 1/z times twice the area (the three edge functions sum to it), so that the
                // z-test waits on no division.
                let k = r as usize * width + cc as usize;
                let scaled = e0 as f32 * za + e1 as f32 * zb + e2 as f32 * zc;
                if scaled > inv_depth[k] * area2 {
                    let iz = scaled * inv_area;
                    inv_depth[k] = iz;
                    plot(k, ti, t, [e0 as f32 * inv_area, e1 as f32 * inv_area], iz);
                }
            }
        }
    }
}

/// Triangles whose screen box is larger than this are always skipped (px).
pub const MAX_TRIANGLE_PX: f32 = 1024.0;

/// The perspective-correct weights of a winner's three vertices at a pixel of depth 1/`iz`.
#[inline]
pub(crate) fn perspective_weights(w: [f32; 2], vertex_iz: [f32; 3], iz: f32) -> [f32; 3] {
    let (l, z) = ([w[0], w[1], 1.0 - w[0] - w[1]], 1.0 / iz);
    std::array::from_fn(|j| l[j] * vertex_iz[j] * z)
}

/// Colours mixed by `weights`, rounded to sRGB8.
#[inline]
pub(crate) fn mix_colours(weights: [f32; 3], cols: [[u8; 3]; 3]) -> [u8; 3] {
    std::array::from_fn(|ch| {
        let v = weights[0] * f32::from(cols[0][ch])
            + weights[1] * f32::from(cols[1][ch])
            + weights[2] * f32::from(cols[2][ch]);
        // `as` saturates: a weight a hair outside [0, 1] cannot wrap.
        (v + 0.5) as u8
    })
}

/// The mesh pass of an object: its triangles z-buffered into the image's rectangle, each
/// pixel taking the colour of the triangle that wins it, interpolated in screen space. A
/// model's triangles span about one target pixel (the level of detail sees to it, and the
/// distance rule bounds the magnification) and never a depth step (cut when the database was
/// built), so perspective correction would move a colour by far less than one level.
fn raster_mesh(img: &mut ObjectImage, model: &ObjectModel, verts: &[Vertex], fx: &[[i32; 2]], max_px: f32) {
    let ObjectImage { width, height, inv_depth, rgb, .. } = img;
    // Colours as four lanes of f32, so that a pixel's mix is three vector products.
    let colours: Vec<[f32; 4]> =
        model.colours.iter().map(|c| [f32::from(c[0]), f32::from(c[1]), f32::from(c[2]), 0.0]).collect();
    raster_triangles_with(
        inv_depth,
        *width,
        *height,
        verts,
        fx,
        &model.triangles,
        max_px,
        None,
        |k, _, t, w, _| {
            let (a, b, c) = (colours[t[0] as usize], colours[t[1] as usize], colours[t[2] as usize]);
            let w2 = 1.0 - w[0] - w[1];
            let v: [f32; 4] = std::array::from_fn(|ch| w[0] * a[ch] + w[1] * b[ch] + w2 * c[ch] + 0.5);
            rgb[k] = [v[0] as u8, v[1] as u8, v[2] as u8];
        },
    );
}

/// The median source-pixel footprint of the model in the target image (px), at the depth of the
/// box centre.
fn median_footprint_px(
    model: &ObjectModel,
    cam: &PinholeCamera,
    camera_from_box: &Rigid3<OpenCvCamera, BoxFrame>,
) -> f32 {
    let z = camera_from_box.translation().z as f32;
    if z <= 0.0 || model.footprints_m.is_empty() {
        return f32::INFINITY;
    }
    // A strided sample is enough for the median.
    let step = (model.footprints_m.len() / 64).max(1);
    let mut f: Vec<f32> = model.footprints_m.iter().step_by(step).copied().collect();
    let mid = f.len() / 2;
    let (_, m, _) = f.select_nth_unstable_by(mid, f32::total_cmp);
    cam.intrinsics.f_x_px as f32 * *m / z
}

/// The footprint (target px at the box centre) up to which [`render_object_lod`] coarsens the
/// model: 1.4 keeps the mesh's magnification within what the distance rule already allows.
pub const LOD_MAX_FOOTPRINT_PX: f32 = 1.4;

/// How coarse each level of detail kept per object is, as (numerator, denominator): level k
/// keeps source pixels ⌊j · n / d⌋ in both directions (level 0 is the model as stored). Steps of
/// at most 1.5 between levels, not 2, so that the level drawn is never much finer than the
/// target needs: a mesh's cost grows with the square of its fineness, and with steps of 2 most
/// of a sample's triangles belonged to near objects drawn at 0.7–0.95 target px per source
/// pixel.
pub const LOD_STRIDES: [(u16, u16); 7] = [(1, 1), (3, 2), (2, 1), (3, 1), (4, 1), (6, 1), (8, 1)];

/// An object's point model and its levels of detail ([`LOD_STRIDES`]): level 0 is the model
/// meshed, level k the model decimated [`LOD_STRIDES`]`[k]` times and meshed anew. Each level is
/// built the first time a render asks for it: a sample draws one or two levels of an object (the
/// occlusion preview's, the render's), so most are never built, and the database stores no mesh.
/// The levels end before the first that would hold no point.
pub struct ObjectLevels {
    source: ObjectModel,
    mesh: ModelParams,
    levels: Vec<OnceLock<ObjectModel>>,
}

impl ObjectLevels {
    /// The levels of `source` (its points, colours, footprints and source pixels; a mesh it
    /// carries is level 0's), meshed by `mesh` when built.
    pub fn new(source: ObjectModel, mesh: ModelParams) -> Self {
        let coarser =
            LOD_STRIDES[1..].iter().take_while(|&&(n, d)| source.decimation_keeps_any(n, d)).count();
        Self { source, mesh, levels: (0..=coarser).map(|_| OnceLock::new()).collect() }
    }

    /// How many levels there are (level 0 included).
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Never: level 0 is always there.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The model's points, colours, footprints and source pixels, as given (its mesh may be
    /// empty: [`ObjectLevels::level`] builds it).
    pub fn source(&self) -> &ObjectModel {
        &self.source
    }

    /// The bytes of the model's arrays and of the levels built so far.
    pub fn heap_bytes(&self) -> usize {
        let bytes = |m: &ObjectModel| {
            use std::mem::size_of_val;
            size_of_val(m.points.as_slice())
                + size_of_val(m.colours.as_slice())
                + size_of_val(m.footprints_m.as_slice())
                + size_of_val(m.pixels.as_slice())
                + size_of_val(m.triangles.as_slice())
                + size_of_val(m.rim.as_slice())
        };
        bytes(&self.source) + self.levels.iter().filter_map(OnceLock::get).map(bytes).sum::<usize>()
    }

    /// Level `k`, built now if no render has asked for it yet; `None` from `len()` on. Level 0
    /// built from a source without a mesh is a copy of the source's arrays with its mesh: a
    /// model drawn at full detail holds them twice (counted in [`ObjectLevels::heap_bytes`]).
    pub fn level(&self, k: usize) -> Option<&ObjectModel> {
        if k == 0 && !self.source.triangles.is_empty() {
            return Some(&self.source);
        }
        let level = self.levels.get(k)?;
        Some(level.get_or_init(|| match k {
            0 => self.source.meshed(&self.mesh),
            _ => self.source.decimated_by(LOD_STRIDES[k].0, LOD_STRIDES[k].1, &self.mesh),
        }))
    }
}

/// Render an object from its levels of detail (level k is [`LOD_STRIDES`]`[k]` times as coarse
/// as the model, [`ObjectLevels`]): the coarsest level whose source pixel still covers at most
/// `max_footprint_px` target pixels at the box centre, then [`render_object`].
pub fn render_object_lod(
    levels: &ObjectLevels,
    cam: &PinholeCamera,
    camera_from_box: &Rigid3<OpenCvCamera, BoxFrame>,
    params: &RasterParams,
    max_footprint_px: f32,
) -> Option<ObjectImage> {
    let s = median_footprint_px(levels.source(), cam, camera_from_box);
    let mut k = 0;
    let stride = |k: usize| f32::from(LOD_STRIDES[k].0) / f32::from(LOD_STRIDES[k].1);
    while k + 1 < levels.len().min(LOD_STRIDES.len()) && s * stride(k + 1) <= max_footprint_px {
        k += 1;
    }
    render_object(levels.level(k)?, cam, camera_from_box, params)
}

/// Render `model` (points in its box frame) into `cam`, the box placed by `camera_from_box`.
/// `None` when nothing of it lands in the image.
pub fn render_object(
    model: &ObjectModel,
    cam: &PinholeCamera,
    camera_from_box: &Rigid3<OpenCvCamera, BoxFrame>,
    params: &RasterParams,
) -> Option<ObjectImage> {
    let grow = params.max_footprint_px / 2.0 + 1.0;
    let mut verts = Vec::new();
    let chunks = chunk_bounds(model.points.as_slice(), f32::INFINITY);
    project_into(&mut verts, model.points.as_slice(), &chunks, cam, camera_from_box, params.near_m, grow);
    let rect = bounds(&verts, grow, cam.width_px, cam.height_px)?;
    let mut img = blank(rect);
    // To the rectangle's pixel-centre coordinates: pixel (c, r) has its centre at (c, r).
    let (ox, oy) = (img.x0 as f32 + 0.5, img.y0 as f32 + 0.5);
    let fx: Vec<[i32; 2]> = verts
        .iter_mut()
        .map(|p| {
            (p.u, p.v) = (p.u - ox, p.v - oy);
            fixed(p)
        })
        .collect();
    // Far smaller than at its source (a source pixel under half a target pixel at the box
    // centre), the 1-px footprints alone tile the silhouette: the mesh pass is skipped.
    let meshed_pass = median_footprint_px(model, cam, camera_from_box) >= 0.5;
    if meshed_pass {
        raster_mesh(&mut img, model, &verts, &fx, params.max_triangle_px);
    }
    // Away from the mesh's rim the triangles around a point already cover its footprint: only
    // the rim's points splat after a mesh pass.
    let every: Vec<u32>;
    let splatting: &[u32] = if meshed_pass && !model.rim.is_empty() {
        &model.rim
    } else {
        every = (0..verts.len() as u32).collect();
        &every
    };
    // Splats write −1/z, so that a pixel the mesh covered (> 0) is told from one a splat
    // covered (< 0) without a copy; `fill_cracks` turns them positive.
    let f = cam.intrinsics.f_x_px as f32 * SUBPIXEL / 2.0;
    let (w, h) = (img.width as i32, img.height as i32);
    let (max_half, one) = ((params.max_footprint_px * SUBPIXEL / 2.0) as i32, 1i32 << SUBPIXEL_SHIFT);
    for &i in splatting {
        let i = i as usize;
        let (Some(p), Some(&[u, v])) = (verts.get(i), fx.get(i)) else { continue };
        if u == HIDDEN[0] {
            continue;
        }
        // Half the footprint's side in fixed point, at least half a pixel.
        let half =
            ((f * model.footprints_m.get(i).copied().unwrap_or(0.0) * p.iz) as i32).clamp(one / 2, max_half);
        // Pixel centres in [u − s/2, u + s/2) × [v − s/2, v + s/2).
        let (c0, c1) = (
            ((u - half + one - 1) >> SUBPIXEL_SHIFT).max(0),
            ((u + half + one - 1) >> SUBPIXEL_SHIFT).min(w),
        );
        let (r0, r1) = (
            ((v - half + one - 1) >> SUBPIXEL_SHIFT).max(0),
            ((v + half + one - 1) >> SUBPIXEL_SHIFT).min(h),
        );
        for r in r0..r1 {
            for c in c0..c1 {
                let k = r as usize * img.width + c as usize;
                let cur = img.inv_depth[k];
                if cur <= 0.0 && p.iz > -cur {
                    img.inv_depth[k] = -p.iz;
                    img.rgb[k] = model.colours[i];
                }
            }
        }
    }
    fill_cracks(&mut img);
    img.inv_depth.iter().any(|v| *v > 0.0).then_some(img)
}

/// Fill the cracks a model leaves where its source had gaps (mask holes, dropped outliers): an
/// empty pixel between covered pixels at most 2 rows above and below, or 1 column left and
/// right, takes the nearer of the pair's depths and their mean colour. One pass over a copy, so
/// nothing grows beyond the pairs; the outline of a convex silhouette never moves. Pixels may
/// come in as −1/z (the footprint pass's): every one leaves as +1/z.
fn fill_cracks(img: &mut ObjectImage) {
    let (w, h) = (img.width, img.height);
    // Only uncovered pixels are written, and a pair is always of covered ones: the pairs read
    // the image as it was.
    let src: Vec<bool> = img
        .inv_depth
        .iter_mut()
        .map(|z| {
            *z = z.abs();
            *z > 0.0
        })
        .collect();
    for r in 0..h {
        for c in 0..w {
            let k = r * w + c;
            if src[k] {
                continue;
            }
            // The nearest covered pixel within 2 rows above, and below.
            let up = if r >= 1 && src[k - w] {
                Some(k - w)
            } else if r >= 2 && src[k - 2 * w] {
                Some(k - 2 * w)
            } else {
                None
            };
            let down = if r + 1 < h && src[k + w] {
                Some(k + w)
            } else if r + 2 < h && src[k + 2 * w] {
                Some(k + 2 * w)
            } else {
                None
            };
            let pair = match (up, down) {
                (Some(a), Some(b)) => Some((a, b)),
                _ if c >= 1 && c + 1 < w && src[k - 1] && src[k + 1] => Some((k - 1, k + 1)),
                _ => None,
            };
            if let Some((a, b)) = pair {
                img.inv_depth[k] = img.inv_depth[a].max(img.inv_depth[b]);
                let (ca, cb) = (img.rgb[a], img.rgb[b]);
                img.rgb[k] =
                    std::array::from_fn(|ch| (u16::from(ca[ch]) + u16::from(cb[ch])).div_ceil(2) as u8);
            }
        }
    }
}

/// The paper's object render (docs/design.md#paper-reference-renderers), for comparison only: every
/// point to its nearest pixel with no z-test (the last point written wins), then one 3×3
/// dilation whose new pixels copy the nearest splatted pixel (city-block distance; ties to the
/// first in scan order).
pub fn render_object_reference(
    model: &ObjectModel,
    cam: &PinholeCamera,
    camera_from_box: &Rigid3<OpenCvCamera, BoxFrame>,
    params: &RasterParams,
) -> Option<ObjectImage> {
    let mut verts = Vec::new();
    let chunks = chunk_bounds(model.points.as_slice(), f32::INFINITY);
    project_into(&mut verts, model.points.as_slice(), &chunks, cam, camera_from_box, params.near_m, 2.0);
    let rect = bounds(&verts, 2.0, cam.width_px, cam.height_px)?;
    let mut img = blank(rect);
    let (ox, oy) = (img.x0 as f32, img.y0 as f32);
    for (i, p) in verts.iter().enumerate() {
        if p.iz <= 0.0 {
            continue;
        }
        let (c, r) = ((p.u - ox).floor(), (p.v - oy).floor());
        if c >= 0.0 && r >= 0.0 && (c as usize) < img.width && (r as usize) < img.height {
            let k = r as usize * img.width + c as usize;
            img.inv_depth[k] = p.iz;
            img.rgb[k] = model.colours[i];
        }
    }
    let splat = img.clone();
    let (w, h) = (img.width as i64, img.height as i64);
    const NEIGHBOURS: [(i64, i64); 8] =
        [(0, -1), (-1, 0), (1, 0), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)];
    for r in 0..h {
        for c in 0..w {
            let k = (r * w + c) as usize;
            if splat.inv_depth[k] > 0.0 {
                continue;
            }
            let near = NEIGHBOURS.iter().map(|(dc, dr)| (c + dc, r + dr)).find(|&(x, y)| {
                x >= 0 && y >= 0 && x < w && y < h && splat.inv_depth[(y * w + x) as usize] > 0.0
            });
            if let Some((x, y)) = near {
                let j = (y * w + x) as usize;
                img.inv_depth[k] = splat.inv_depth[j];
                img.rgb[k] = splat.rgb[j];
            }
        }
    }
    (img.pixels() > 0).then_some(img)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::{DMat3, DVec3, PinholeIntrinsics, Vehicle};

    fn camera(w: u32, h: u32) -> PinholeCamera {
        PinholeCamera {
            intrinsics: PinholeIntrinsics {
                f_x_px: 100.0,
                f_y_px: 100.0,
                c_x_px: w as f64 / 2.0,
                c_y_px: h as f64 / 2.0,
            },
            width_px: w,
            height_px: h,
            vehicle_from_camera: Rigid3::<Vehicle, OpenCvCamera>::identity(),
        }
    }

    /// A fronto-parallel square of n×n source pixels of `pitch` metres at depth `z`, meshed.
    fn square(n: usize, pitch: f32) -> ObjectModel {
        let mut m = ObjectModel::default();
        for r in 0..n {
            for c in 0..n {
                m.points.push([
                    (c as f32 - (n as f32 - 1.0) / 2.0) * pitch,
                    (r as f32 - (n as f32 - 1.0) / 2.0) * pitch,
                    0.0,
                ]);
                m.colours.push([200, (r * 10) as u8, (c * 10) as u8]);
                m.footprints_m.push(pitch);
            }
        }
        let index: Vec<u32> = (0..(n * n) as u32).collect();
        m.triangles = ringaug_db::model::grid_triangles(&index, &vec![10.0; n * n], n, &Default::default());
        m
    }

    fn at_depth(z: f64) -> Rigid3<OpenCvCamera, BoxFrame> {
        Rigid3::from_parts(DMat3::IDENTITY, DVec3::new(0.0, 0.0, z))
    }

    #[test]
    fn a_square_covers_exactly_its_pixels_at_any_scale() {
        // 20×20 source pixels of 0.1 m at 10 m = 1 px each through f = 100: the square spans
        // 20 px; at 5 m, 40 px; at 20 m, 10 px.
        let m = square(20, 0.1);
        let cam = camera(200, 200);
        for (z, side) in [(10.0, 20usize), (5.0, 40), (20.0, 10)] {
            let img = render_object(&m, &cam, &at_depth(z), &RasterParams::default()).unwrap();
            assert_eq!(img.pixels(), side * side, "depth {z}");
            for (_, d, _) in img.covered(200) {
                assert!((d - z as f32).abs() < 1e-3);
            }
        }
        // The paper's dilation grows the silhouette by a pixel all round.
        let r = render_object_reference(&m, &cam, &at_depth(10.0), &RasterParams::default()).unwrap();
        assert_eq!(r.pixels(), 22 * 22);
    }

    #[test]
    fn a_box_through_the_camera_plane_reaches_the_image_only_if_its_front_part_does() {
        let cam = camera(100, 100);
        let corners = |x: [f64; 2]| -> [[f64; 3]; 8] {
            std::array::from_fn(|k| {
                [x[k & 1], if k & 2 == 0 { -1.0 } else { 1.0 }, if k & 4 == 0 { -2.0 } else { 2.0 }]
            })
        };
        // Beside the camera: its front part (z in (0.1, 2]) projects right of u = 300.
        let beside = hull_pixel_rect(&corners([5.0, 7.0]), 0.1, &cam).unwrap();
        assert!(beside[0] >= 299.9 && !overlaps_image(beside, &cam, 1.0), "{beside:?}");
        // Straight ahead: it does reach it, and the crossings of the plane bound it.
        let ahead = hull_pixel_rect(&corners([-1.0, 1.0]), 0.1, &cam).unwrap();
        assert!(overlaps_image(ahead, &cam, 0.0));
        assert!((ahead[0] + 950.0).abs() < 1e-6 && (ahead[2] - 1050.0).abs() < 1e-6, "{ahead:?}");
        // Wholly behind.
        let behind: [[f64; 3]; 8] = corners([-1.0, 1.0]).map(|p| [p[0], p[1], p[2] - 5.0]);
        assert!(hull_pixel_rect(&behind, 0.1, &cam).is_none());
    }

    #[test]
    fn integer_rounding_matches_libm() {
        for x in [-3.5f32, -3.0, -0.25, 0.0, 0.25, 0.999, 1.0, 7.5, 1234.001, -2.5] {
            assert_eq!(round_i(x), x.round() as i32, "{x}");
        }
    }

    /// Random triangles from one pixel to tens of pixels across, some degenerate, some twice,
    /// some off the image or with a hidden vertex, in a `w` × `h` image.
    fn random_triangles(w: f32, h: f32, n: usize, seed: u64) -> (Vec<Vertex>, Vec<[u32; 3]>) {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let (mut verts, mut tris) = (Vec::new(), Vec::new());
        for k in 0..n {
            let size = [0.4f32, 0.9, 1.1, 1.6, 3.0, 12.0][k % 6];
            let (cu, cv) = (rng.random_range(-4.0..w + 4.0), rng.random_range(-4.0..h + 4.0));
            let base = verts.len() as u32;
            for _ in 0..3 {
                let iz = if rng.random_range(0..40) == 0 { 0.0 } else { rng.random_range(0.05f32..1.0) };
                let (du, dv) = (rng.random_range(-size..size), rng.random_range(-size..size));
                verts.push(Vertex { u: cu + du, v: cv + dv, iz });
            }
            tris.push(if k % 17 == 0 { [base, base, base + 1] } else { [base, base + 1, base + 2] });
            // A triangle drawn twice ties the z-test with itself: the first keeps its pixels.
            if k % 23 == 0 {
                tris.push([base, base + 1, base + 2]);
            }
        }
        (verts, tris)
    }

    #[test]
    fn the_rasterizer_draws_what_testing_every_pixel_of_every_triangle_draws() {
        let (w, h) = (37, 23);
        let (verts, tris) = random_triangles(w as f32, h as f32, 6000, 7);
        let fx: Vec<[i32; 2]> = verts.iter().map(fixed).collect();
        let mut zb = ZBuffer::new(w, h);
        raster_triangles(&mut zb, &verts, &fx, &tris, 100, 64.0, None);
        // Every pixel centre against every triangle, in order, on the same fixed-point edges.
        let (mut inv_depth, mut winner) = (vec![0.0f32; w * h], vec![(NO_TRIANGLE, [0.0; 2]); w * h]);
        for (ti, t) in tris.iter().enumerate() {
            let [a, b, c] = t.map(|i| fx[i as usize]);
            let (us, vs) = ([a[0], b[0], c[0]], [a[1], b[1], c[1]]);
            let span = |x: [i32; 3]| x.iter().max().unwrap() - x.iter().min().unwrap();
            if a == HIDDEN || b == HIDDEN || c == HIDDEN || span(us) > 64 * 16 || span(vs) > 64 * 16 {
                continue;
            }
            let area = edge(a, b, c[0], c[1]);
            let (sign, area2) = (area.signum(), area.abs() as f32);
            let z = t.map(|i| verts[i as usize].iz);
            for k in (0..w * h).filter(|_| area != 0) {
                let (x, y) = (((k % w) as i32) << 4, ((k / w) as i32) << 4);
                let e = [sign * edge(b, c, x, y), sign * edge(c, a, x, y), sign * edge(a, b, x, y)];
                let scaled = e[0] as f32 * z[0] + e[1] as f32 * z[1] + e[2] as f32 * z[2];
                if e.iter().all(|v| *v >= 0) && scaled > inv_depth[k] * area2 {
                    inv_depth[k] = scaled * (1.0 / area2);
                    winner[k] = (100 + ti as u32, [e[0] as f32 / area2, e[1] as f32 / area2]);
                }
            }
        }
        let drawn = winner.iter().filter(|(t, _)| *t != NO_TRIANGLE).count();
        assert!(drawn > w * h / 2, "{drawn}");
        for k in 0..w * h {
            assert_eq!((zb.inv_depth[k], zb.winner[k].0), (inv_depth[k], winner[k].0), "pixel {k}");
            for j in 0..2 {
                assert!((zb.winner[k].1[j] - winner[k].1[j]).abs() < 1e-6, "pixel {k}");
            }
        }
    }

    #[test]
    fn a_masked_pass_draws_the_masked_pixels_as_the_whole_pass_and_counts_them_exactly() {
        let (w, h) = (41, 29);
        let (verts, tris) = random_triangles(w as f32, h as f32, 4000, 11);
        let fx: Vec<[i32; 2]> = verts.iter().map(fixed).collect();
        let wanted = |i: usize| (i * 2654435761).is_multiple_of(23) || (i / w) == 3;
        let rect = [5, 2, 33, 26];
        let mask = PixelMask::new(w, rect, wanted);
        let inside = |c: usize, r: usize| c >= rect[0] && c < rect[2] && r >= rect[1] && r < rect[3];
        // The table against counting.
        for (cx0, cy0, cx1, cy1) in
            [(0, 0, 41, 29), (6, 3, 7, 4), (30, 20, 36, 28), (-5, -5, 2, 2), (10, 10, 10, 20)]
        {
            let brute = (cy0.max(0)..cy1.min(h as i32))
                .flat_map(|r| (cx0.max(0)..cx1.min(w as i32)).map(move |c| (c as usize, r as usize)))
                .any(|(c, r)| inside(c, r) && wanted(r * w + c));
            assert_eq!(mask.any(cx0, cy0, cx1, cy1), brute, "{:?}", (cx0, cy0, cx1, cy1));
        }
        let (mut all, mut some) = (ZBuffer::new(w, h), ZBuffer::new(w, h));
        raster_triangles(&mut all, &verts, &fx, &tris, 0, 64.0, None);
        raster_triangles(&mut some, &verts, &fx, &tris, 0, 64.0, Some(&mask));
        let mut masked = 0;
        for r in 0..h {
            for c in 0..w {
                let i = r * w + c;
                if inside(c, r) && wanted(i) {
                    assert_eq!(
                        (some.inv_depth[i], some.winner[i]),
                        (all.inv_depth[i], all.winner[i]),
                        "{c},{r}"
                    );
                    masked += usize::from(all.winner[i].0 != NO_TRIANGLE);
                }
            }
        }
        assert!(masked > 50, "{masked}");
        // Triangles that hold no masked pixel were skipped: other pixels differ.
        assert!(some.inv_depth != all.inv_depth);
    }

    #[test]
    fn nearer_surfaces_win_and_behind_is_not_drawn() {
        let mut m = square(10, 0.1);
        let far = square(10, 0.1);
        let n = m.points.len() as u32;
        // A second square 1 m behind, painted black, meshed on its own.
        m.points.extend(far.points.iter().map(|p| [p[0], p[1], 1.0]));
        m.colours.extend(far.colours.iter().map(|_| [0, 0, 0]));
        m.footprints_m.extend(far.footprints_m.iter().copied());
        m.triangles.extend(far.triangles.iter().map(|t| t.map(|i| i + n)));
        let img = render_object(&m, &camera(100, 100), &at_depth(10.0), &RasterParams::default()).unwrap();
        assert!(img.covered(100).all(|(_, d, c)| c != [0, 0, 0] && d < 10.5));
        assert!(render_object(&m, &camera(100, 100), &at_depth(-5.0), &RasterParams::default()).is_none());
    }
}
