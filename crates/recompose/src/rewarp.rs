//! Rig perturbation, the pixels: every camera of the moved rig re-rendered from the RGB-D of all
//! five cameras of the sample, then of the static scenes of neighbouring frames
//! (docs/design.md#rig-re-render; the study behind it: docs/rig.md#method-study).
//!
//! Per target camera, in stages:
//! 1. **Mesh**: each source camera that can reach the target is a grid mesh of its pixels (two
//!    triangles per 2×2 quad, cut where the inverse depths of a triangle span more than
//!    `max_inv_depth_step` and its depths more than `max_depth_ratio`), z-buffered on 1/z with
//!    perspective-correct colour. Pixels without
//!    depth (sky, beyond the LiDAR) stand at `far_m`: they move by the rotation only and lose
//!    every depth test.
//! 2. **Points**: every source pixel as a 1-px point, z-buffered among points, into the pixels
//!    the mesh left empty (the sub-pixel gaps along depth edges).
//!
//!    (2b.) **Neighbouring frames**: stages 1 and 2 again from the cameras of other frames of
//!    the segment (posed into this frame by the poses, their movable objects cut out), into the
//!    holes the sample's own cameras left only: the sample's frame wins wherever it saw a
//!    surface. They give colour and depth, never an object id.
//! 3. **Ground plane**: a hole whose ray meets the frame's ground plane (fixed in the nominal
//!    vehicle frame, so it moves with the rig relative to the cameras) within
//!    `plane_max_range_m` takes the colour of a source pixel that sees that road point (its depth
//!    agrees within `plane_depth_tolerance`), the target's own camera first.
//! 4. **Propagation**: until no hole is left, a hole with filled 8-neighbours takes the mean of
//!    those within `fill_depth_band` of the farthest (background-biased), in fronts. What it
//!    makes up carries no object id.
//!
//! Stages 1–3 are what some source pixel explains: the `observed` mask. The paper's recipe (1-px
//! splat with no z-buffer from the camera's own image, one 5×5 max-pool fill, a 3×3 Gaussian
//! into the holes) is [`rewarp_camera_reference`], for comparison only.

use crate::raster::{
    ChunkBounds, GridPoints, HIDDEN, NO_TRIANGLE, PixelMask, Vertex, ZBuffer, box_pixel_range, centres_in,
    chunk_bounds, fixed, mix_colours, perspective_weights, project_into, raster_quads, round_i,
};
use crate::rig::RigMotion;
use crate::scratch;
use rayon::prelude::*;
use ringaug_db::model::{full_grid_quad_codes_into, quad_triangle};
use ringaug_freespace::GroundPlane;
use ringaug_geometry::{Box3, BoxFrame, DVec3, OpenCvCamera, PinholeCamera, Pixel, Point3, Rigid3, Vehicle};
use serde::Serialize;
use std::ops::Range;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// Re-render settings (the study's values).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewarpParams {
    /// A mesh triangle is cut when its vertices' inverse depths span more than this (1/m) ...
    pub max_inv_depth_step: f32,
    /// ... and their depths more than this share (near slanted surfaces step by more than the
    /// inverse-depth bound from pixel to pixel yet stay one surface).
    pub max_depth_ratio: f32,
    /// Triangles whose screen bounding box is larger than this are skipped (px).
    pub max_triangle_px: f32,
    /// Depth given to pixels without depth (m): "at infinity" for any rig shift.
    pub far_m: f32,
    /// The ground-plane fill reaches this far from the vehicle origin (m, BEV).
    pub plane_max_range_m: f64,
    /// A source pixel sees a road point when its depth agrees within this share.
    pub plane_depth_tolerance: f64,
    /// The propagation fill averages the neighbours within this share of the farthest one.
    pub fill_depth_band: f32,
}

impl Default for RewarpParams {
    fn default() -> Self {
        Self {
            max_inv_depth_step: 0.005,
            max_depth_ratio: 0.03,
            max_triangle_px: 64.0,
            far_m: 1.0e5,
            plane_max_range_m: 80.0,
            plane_depth_tolerance: 0.05,
            fill_depth_band: 0.10,
        }
    }
}

pub use ringaug_core::RgbdView;

/// What each stage gave, in pixels of one re-rendered camera.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RewarpStats {
    /// Covered by a source mesh.
    pub meshed: usize,
    /// Covered by the point pass.
    pub points: usize,
    /// Covered by the neighbouring frames' static scenes (mesh and points).
    pub neighbours: usize,
    /// Filled from the ground plane.
    pub plane: usize,
    /// Filled by propagation.
    pub propagated: usize,
    /// Still empty (only when no pixel at all was covered).
    pub unfilled: usize,
}

/// One camera re-rendered from the moved rig.
#[derive(Clone, Debug, PartialEq)]
pub struct Rewarped {
    /// sRGB8, row-major.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis (m), 0 where unknown (sky, far) or unfilled.
    pub depth: Vec<f32>,
    /// Object ids (of the sample's source pixel that explains the pixel; 0 where a neighbouring
    /// frame, the ground plane or the propagation gave it).
    pub ids: Vec<u16>,
    /// Pixels some source pixel explains (stages 1–3); the rest was filled.
    pub observed: Vec<bool>,
    /// Pixel counts per stage.
    pub stats: RewarpStats,
}

/// Inputs a re-render cannot take.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum RewarpError {
    /// A view whose buffers do not match its camera, or too large for the re-render's tags.
    #[error("view {view} ({width}x{height} px): {what}")]
    BadView {
        /// Index of the view.
        view: usize,
        /// Its camera's width (px).
        width: u32,
        /// Its camera's height (px).
        height: u32,
        /// What is wrong.
        what: String,
    },
    /// More views than the tags can name.
    #[error("{0} views: at most {MAX_VIEWS} can be re-rendered together")]
    TooManyViews(usize),
    /// Rows to render that a view does not have.
    #[error("view {view}: {what}")]
    Rows {
        /// Index of the view.
        view: usize,
        /// What is wrong.
        what: String,
    },
}

/// Views one re-render takes at most (the source part of a tag).
pub const MAX_VIEWS: usize = 1 << (32 - SOURCE_SHIFT - 1);

pub(crate) fn check_views(views: &[RgbdView]) -> Result<(), RewarpError> {
    if views.len() > MAX_VIEWS {
        return Err(RewarpError::TooManyViews(views.len()));
    }
    for (k, v) in views.iter().enumerate() {
        let (width, height) = (v.cam.width_px, v.cam.height_px);
        let n = width as usize * height as usize;
        let bad = |what: String| Err(RewarpError::BadView { view: k, width, height, what });
        if n == 0 {
            return bad("empty image".into());
        }
        // Two triangles per pixel must fit the triangle part of a tag.
        if 2 * n > TRIANGLE_MASK as usize {
            return bad(format!("more than {} pixels", TRIANGLE_MASK / 2));
        }
        if v.rgb.len() != 3 * n || v.depth.len() != n || v.ids.len() != n {
            return bad(format!(
                "buffers of {} colour bytes, {} depths and {} ids (expected {}, {n}, {n})",
                v.rgb.len(),
                v.depth.len(),
                v.ids.len(),
                3 * n
            ));
        }
    }
    Ok(())
}

/// A source camera as a mesh in its own (OpenCV) camera frame: one vertex per pixel.
struct SourceMesh {
    /// Image width (px): vertex k is pixel (k mod width, k div width).
    width: usize,
    /// The pixels' rays ([`rays`]) and depths ([`grid_depth`]): vertex k is
    /// [`GridPoints`]`{ xs, ys, zs }` point k.
    xs: Vec<f32>,
    ys: Vec<f32>,
    zs: Vec<f32>,
    /// Per vertex, the code of the quad whose top-left vertex it is
    /// ([`full_grid_quad_codes_into`]): which of its two triangles are kept. Triangle j of the
    /// quad at vertex k is tagged 2·k + j.
    codes: Vec<u8>,
    /// The points' [`chunk_bounds`], the sky apart: the same for every target.
    bounds: ChunkBounds,
}

/// Source pixels (every `PROBE_STEP` px and the last row and column) projected to decide whether
/// a source can reach a target at all.
const PROBE_STEP: usize = 16;

/// The depth a source pixel of depth `d` stands at: `d`; `far_m` without depth; NaN for a pixel
/// that is no source (negative depth).
fn grid_depth(d: f32, p: &RewarpParams) -> f32 {
    if d > 0.0 {
        d
    } else if d < 0.0 {
        f32::NAN
    } else {
        p.far_m
    }
}

/// Pixel (c, r) of `view` as a point of its camera frame ([`grid_depth`]), through the pixel
/// rays `xs` (per column) and `ys` (per row) of [`rays`].
fn point_at(view: &RgbdView, xs: &[f32], ys: &[f32], c: usize, r: usize, p: &RewarpParams) -> [f32; 3] {
    let z = grid_depth(view.depth[r * xs.len() + c], p);
    [xs[c] * z, ys[r] * z, z]
}

/// The ray of pixel (c, r) at unit depth, ((c + ½ − c_x) / f_x, (r + ½ − c_y) / f_y, 1), as its
/// x per column and y per row.
fn rays(cam: &PinholeCamera) -> (Vec<f32>, Vec<f32>) {
    let i = &cam.intrinsics;
    let xs = (0..cam.width_px).map(|c| ((f64::from(c) + 0.5 - i.c_x_px) / i.f_x_px) as f32).collect();
    let ys = (0..cam.height_px).map(|r| ((f64::from(r) + 0.5 - i.c_y_px) / i.f_y_px) as f32).collect();
    (xs, ys)
}

/// The probes of [`reaches`]: every `PROBE_STEP`-th pixel of every `PROBE_STEP`-th row, and the
/// last row and column, as points of the source camera's frame.
pub(crate) fn probes(view: &RgbdView, p: &RewarpParams) -> Vec<[f32; 3]> {
    let (xs, ys) = rays(view.cam);
    let (w, h) = (xs.len(), ys.len());
    let rows = (0..h).step_by(PROBE_STEP).chain([h - 1]);
    rows.flat_map(|r| (0..w).step_by(PROBE_STEP).chain([w - 1]).map(move |c| (c, r)))
        .map(|(c, r)| point_at(view, &xs, &ys, c, r, p))
        .collect()
}

fn source_mesh(view: &RgbdView, p: &RewarpParams) -> SourceMesh {
    let w = view.cam.width_px as usize;
    let (xs, ys) = rays(view.cam);
    let mut zs: Vec<f32> = scratch::take_empty(view.depth.len());
    zs.extend(view.depth.iter().map(|&d| grid_depth(d, p)));
    let mut inv: Vec<f32> = scratch::take_empty(zs.len());
    inv.extend(zs.iter().map(|z| 1.0 / z));
    let (step, ratio) = (p.max_inv_depth_step, p.max_depth_ratio);
    // On inverse depths: a span of s over a lowest value lo is a depth ratio of s / lo. A vertex
    // that is no source pixel (NaN) cuts every triangle it is part of.
    let mut codes = scratch::take_empty(inv.len());
    // `&` and `|`, not `&&` and `||`: no branch, so that the quads' codes vectorise.
    full_grid_quad_codes_into(&mut codes, &inv, w, |z| {
        let (lo, hi) = (z[0].min(z[1]).min(z[2]), z[0].max(z[1]).max(z[2]));
        !(z[0].is_nan() | z[1].is_nan() | z[2].is_nan()) & ((hi - lo <= step) | (hi - lo <= ratio * lo))
    });
    scratch::give(inv);
    let bounds = chunk_bounds(&GridPoints { xs: &xs, ys: &ys, zs: &zs }, p.far_m);
    SourceMesh { width: w, xs, ys, zs, codes, bounds }
}

impl Drop for SourceMesh {
    fn drop(&mut self) {
        scratch::give(std::mem::take(&mut self.zs));
        scratch::give(std::mem::take(&mut self.codes));
    }
}

/// Whether any of a source's `probes` lands in `target` (grown by a probe step). (The GPU path's
/// test; the CPU path runs the same probes inline.)
#[cfg_attr(not(feature = "gpu"), allow(dead_code))]
pub(crate) fn reaches(
    probes: &[[f32; 3]],
    target: &PinholeCamera,
    target_from_source: &Rigid3<OpenCvCamera, OpenCvCamera>,
) -> bool {
    let whole = Rect { x0: 0, y0: 0, x1: target.width_px as usize, y1: target.height_px as usize };
    reaches_rect(probes, target, target_from_source, whole)
}

/// Whether any of a source's `probes` lands in `rect` of `target` (grown by a probe step).
fn reaches_rect(
    probes: &[[f32; 3]],
    target: &PinholeCamera,
    target_from_source: &Rigid3<OpenCvCamera, OpenCvCamera>,
    rect: Rect,
) -> bool {
    let grow = PROBE_STEP as f64;
    let (x0, y0) = (rect.x0 as f64 - grow, rect.y0 as f64 - grow);
    let (x1, y1) = (rect.x1 as f64 + grow, rect.y1 as f64 + grow);
    probes.iter().any(|q| {
        let p = *target_from_source * Point3::new(f64::from(q[0]), f64::from(q[1]), f64::from(q[2]));
        target.project_camera_point(p).is_some_and(|px| px.u > x0 && px.v > y0 && px.u < x1 && px.v < y1)
    })
}

/// The static scenes of neighbouring frames as further sources of a re-render.
#[derive(Clone, Copy, Debug, Default)]
pub struct Neighbours<'a> {
    /// Their cameras, posed in the sample's (nominal) vehicle frame, nearest first; pixels that
    /// must not be used (their movable objects) at negative depth.
    pub views: &'a [RgbdView<'a>],
    /// The sample's objects (boxes in its nominal vehicle frame, originals and inserted): a
    /// neighbour's static surface, or the ground plane, never shows through one of them.
    pub objects: &'a [Box3],
    /// The views keep every n-th pixel of every n-th row of the working resolution (0 or 1: all):
    /// their meshes' cut thresholds, which are per pixel step, grow with it.
    pub decimation: usize,
}

impl Neighbours<'_> {
    /// Their sources, the cut thresholds scaled to their pixel step.
    pub(crate) fn sources(&self, p: &RewarpParams) -> Sources<'_> {
        let k = self.decimation.max(1) as f32;
        let scaled = RewarpParams {
            max_inv_depth_step: p.max_inv_depth_step * k,
            max_depth_ratio: p.max_depth_ratio * k,
            ..*p
        };
        Sources::new(self.views, &scaled).behind(self.objects)
    }
}

/// The views a re-render takes its pixels from, each with its probes and its mesh (built on
/// first use: a neighbouring frame's camera that reaches no hole is never meshed).
pub struct Sources<'a> {
    views: &'a [RgbdView<'a>],
    probes: Vec<Vec<[f32; 3]>>,
    meshes: Vec<OnceLock<SourceMesh>>,
    p: RewarpParams,
    /// Boxes (nominal vehicle frame) that no pixel of these sources, nor the ground plane, may
    /// show through.
    objects: &'a [Box3],
}

impl<'a> Sources<'a> {
    /// `views` as sources; nothing is meshed yet.
    pub(crate) fn new(views: &'a [RgbdView<'a>], p: &RewarpParams) -> Self {
        let probes = views.par_iter().map(|v| probes(v, p)).collect();
        let meshes = views.iter().map(|_| OnceLock::new()).collect();
        Self { views, probes, meshes, p: *p, objects: &[] }
    }

    /// The same sources, kept from showing through `objects`.
    pub(crate) fn behind(self, objects: &'a [Box3]) -> Self {
        Self { objects, ..self }
    }

    /// `views` as sources, every mesh built now (in parallel).
    fn meshed(views: &'a [RgbdView<'a>], p: &RewarpParams) -> Self {
        let s = Self::new(views, p);
        s.meshes.par_iter().zip(views).for_each(|(m, v)| {
            m.get_or_init(|| source_mesh(v, p));
        });
        s
    }

    fn mesh(&self, s: usize) -> &SourceMesh {
        self.meshes[s].get_or_init(|| source_mesh(&self.views[s], &self.p))
    }
}

/// Every camera of `views` re-rendered from the rig moved by `motion`, from all of `views`.
pub fn rewarp_ring(
    views: &[RgbdView],
    motion: &RigMotion,
    ground: &GroundPlane,
    p: &RewarpParams,
) -> Result<Vec<Rewarped>, RewarpError> {
    rewarp_ring_with(views, &Neighbours::default(), motion, ground, p)
}

/// [`rewarp_ring`] with the static scenes of neighbouring frames as further sources: they fill
/// only what `views` leave as holes, never through one of the sample's objects, and carry no
/// object ids.
pub fn rewarp_ring_with(
    views: &[RgbdView],
    neighbours: &Neighbours,
    motion: &RigMotion,
    ground: &GroundPlane,
    p: &RewarpParams,
) -> Result<Vec<Rewarped>, RewarpError> {
    let rows: Vec<Range<usize>> = views.iter().map(|v| 0..v.cam.height_px as usize).collect();
    rewarp_ring_rows(views, neighbours, motion, ground, p, &rows)
}

/// [`rewarp_ring_with`] for rows `rows[j]` of camera j alone: the other rows stay black, with
/// no depth and unobserved. A consumer that reads only some rows of each camera (an export at a
/// smaller size, `ringaug epochs`) pays for those alone.
pub fn rewarp_ring_rows(
    views: &[RgbdView],
    neighbours: &Neighbours,
    motion: &RigMotion,
    ground: &GroundPlane,
    p: &RewarpParams,
    rows: &[Range<usize>],
) -> Result<Vec<Rewarped>, RewarpError> {
    Ok(rewarp_ring_within(views, neighbours, motion, ground, p, rows, f64::INFINITY)?.unwrap_or_default())
}

/// [`rewarp_ring_rows`] for a caller that refuses a motion leaving more than `max_unobserved` of
/// any camera's rows unobserved ([`Rewarped::unobserved_share`]): `None` then. The ring is given
/// up as soon as one camera shows it: that camera's propagation fill and the cameras not yet
/// started are skipped. A ring that comes back is the one [`rewarp_ring_rows`] renders.
pub fn rewarp_ring_within(
    views: &[RgbdView],
    neighbours: &Neighbours,
    motion: &RigMotion,
    ground: &GroundPlane,
    p: &RewarpParams,
    rows: &[Range<usize>],
    max_unobserved: f64,
) -> Result<Option<Vec<Rewarped>>, RewarpError> {
    check_views(views)?;
    check_views(neighbours.views)?;
    check_rows(views, rows)?;
    let own = Sources::meshed(views, p);
    let others = neighbours.sources(p);
    let refusal = Refusal { max_share: max_unobserved, refused: AtomicBool::new(false) };
    Ok((0..views.len())
        .into_par_iter()
        .map(|j| {
            let target = motion.moved_camera(views[j].cam);
            render_target(&own, &others, j, &target, ground, p, rows[j].clone(), &refusal)
        })
        .collect())
}

/// A ring given up once one of its cameras leaves more than `max_share` of its rows unobserved.
struct Refusal {
    max_share: f64,
    refused: AtomicBool,
}

impl Refusal {
    /// Whether some camera of the ring has already refused it.
    fn given_up(&self) -> bool {
        self.refused.load(Ordering::Relaxed)
    }

    /// Whether `out` (rows `rows` of a `width`-wide camera, its observed mask final) refuses the
    /// ring; it is then given up.
    fn refuses(&self, out: &Rewarped, width: usize, rows: Range<usize>) -> bool {
        let refused = out.unobserved_share(width, rows) > self.max_share;
        if refused {
            self.refused.store(true, Ordering::Relaxed);
        }
        refused
    }
}

/// One non-empty row range within its camera per view.
pub(crate) fn check_rows(views: &[RgbdView], rows: &[Range<usize>]) -> Result<(), RewarpError> {
    if rows.len() != views.len() {
        return Err(RewarpError::Rows {
            view: rows.len().min(views.len()),
            what: format!("{} row ranges for {} views", rows.len(), views.len()),
        });
    }
    for (k, (v, r)) in views.iter().zip(rows).enumerate() {
        if r.start >= r.end || r.end > v.cam.height_px as usize {
            return Err(RewarpError::Rows {
                view: k,
                what: format!("rows {r:?} of a {}-row camera", v.cam.height_px),
            });
        }
    }
    Ok(())
}

/// A pixel's winner after the mesh and point passes: which source, which vertex weights.
enum Explained {
    Mesh { source: usize, triangle: [u32; 3], weights: [f32; 3] },
    Point { source: usize, vertex: usize },
    Hole,
}

/// A rectangle of target pixels, [x0, x1) × [y0, y1).
#[derive(Clone, Copy, Debug)]
struct Rect {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Rect {
    fn contains(&self, c: usize, r: usize) -> bool {
        c >= self.x0 && c < self.x1 && r >= self.y0 && r < self.y1
    }
}

/// The mesh and point passes of some sources into one target: the z-buffer of the meshes, the
/// nearest point per pixel the meshes left empty, and each source's projected vertices.
struct Pass {
    zb: ZBuffer,
    /// Per pixel: 1/z and the tag (source, vertex) of the nearest point.
    point: Vec<(f32, u32)>,
    verts: Vec<Option<Reaching>>,
}

/// Stages 1 and 2 of `src` into `target`, for the pixels of `rect`. With `own`, that source
/// keeps a pixel unless another is nearer by more than `OWN_CAMERA_MARGIN` (where both see a
/// surface, the own camera sees it head-on and the neighbour obliquely).
fn raster_pass(
    src: &Sources,
    own: Option<usize>,
    target: &PinholeCamera,
    rect: Rect,
    only: Option<&PixelMask>,
    p: &RewarpParams,
) -> Pass {
    let (w, h) = (target.width_px as usize, target.height_px as usize);
    let n = w * h;
    let mut verts: Vec<Option<Reaching>> = vec![None; src.views.len()];
    let mut own_zb = ZBuffer::new(w, h);
    let mut zb = ZBuffer::new(w, h);
    for (s, view) in src.views.iter().enumerate() {
        let target_from_source = target.camera_from_vehicle().then_from(&view.cam.vehicle_from_camera);
        if !reaches_rect(&src.probes[s], target, &target_from_source, rect) {
            continue;
        }
        let mesh = src.mesh(s);
        let mut v = scratch::take_empty(mesh.zs.len());
        let points = GridPoints { xs: &mesh.xs, ys: &mesh.ys, zs: &mesh.zs };
        project_into(&mut v, &points, &mesh.bounds, target, &target_from_source, 0.1, 1.0);
        for q in v.iter_mut() {
            q.u -= 0.5;
            q.v -= 0.5;
        }
        let into = if Some(s) == own { &mut own_zb } else { &mut zb };
        // Only the quads that can touch the rectangle: a triangle no larger than max_triangle_px
        // that reaches it has every vertex within that distance of it.
        let cols = reaching_columns(&v, mesh.width, rect, p.max_triangle_px);
        let spans = row_spans(&v, mesh.width);
        let mut fx: Vec<[i32; 2]> = scratch::take_empty(v.len());
        fx.extend(v.iter().map(fixed));
        let quads = SourceQuads { codes: &mesh.codes, width: mesh.width, tag: (s as u32) << SOURCE_SHIFT };
        for r in 0..cols.len().saturating_sub(1) {
            let (c0, c1) = (cols[r].0.min(cols[r + 1].0), cols[r].1.max(cols[r + 1].1));
            // A quad row's triangles lie within its two vertex rows' span: one that ends above
            // the rectangle's first pixel centre, or starts below its last, covers none of them
            // (half a pixel spares the fixed-point rounding).
            let (v0, v1) = (spans[r].0.min(spans[r + 1].0), spans[r].1.max(spans[r + 1].1));
            if c0 >= c1 || v1 < rect.y0 as f32 - 0.5 || v0 > rect.y1 as f32 - 0.5 {
                continue;
            }
            // Quads c0 − 1 ..= c1 − 1 hold every vertex in [c0, c1) (the last column starts
            // none). A triangle of another quad touches no pixel of the rectangle, the only ones
            // read.
            let first = r * mesh.width;
            let run = first + c0.saturating_sub(1)..first + c1.min(mesh.width - 1);
            quads.draw(into, &v, &fx, run, p.max_triangle_px, only);
        }
        scratch::give(fx);
        verts[s] = Some((v, cols));
    }
    if own.is_some() {
        // Only the rectangle's rows are read from here on.
        for i in rect.y0 * w..rect.y1 * w {
            if own_zb.winner[i].0 != NO_TRIANGLE
                && zb.inv_depth[i] <= own_zb.inv_depth[i] * (1.0 + OWN_CAMERA_MARGIN)
            {
                zb.inv_depth[i] = own_zb.inv_depth[i];
                zb.winner[i] = own_zb.winner[i];
            }
        }
    }
    drop(own_zb);
    // 2. 1-px points into what the meshes left empty.
    let mut point = scratch::take(n, (0f32, NO_TRIANGLE));
    let own_tag = own.map(|o| (o as u32) << SOURCE_SHIFT);
    let order = own.into_iter().chain((0..src.views.len()).filter(|s| Some(*s) != own));
    for s in order {
        let Some((v, cols)) = &verts[s] else { continue };
        let base = (s as u32) << SOURCE_SHIFT;
        let sw = src.mesh(s).width;
        let reaching = cols.iter().enumerate().flat_map(|(r, &(c0, c1))| r * sw + c0..r * sw + c1);
        for k in reaching {
            let q = &v[k];
            // Off-image points are rejected before rounding (|u|, |v| may be huge).
            if q.iz <= 0.0 || !(q.u > -0.5 && q.v > -0.5 && q.u < w as f32 - 0.5 && q.v < h as f32 - 0.5) {
                continue;
            }
            let (c, r) = (round_i(q.u) as usize, round_i(q.v) as usize);
            if c >= w || r >= h || !rect.contains(c, r) {
                continue;
            }
            let i = r * w + c;
            if zb.winner[i].0 != NO_TRIANGLE {
                continue;
            }
            let (iz, tag) = point[i];
            let from_own = tag != NO_TRIANGLE && Some(tag & !TRIANGLE_MASK) == own_tag;
            let margin = if from_own && Some(s) != own { 1.0 + OWN_CAMERA_MARGIN } else { 1.0 };
            if q.iz > iz * margin {
                point[i] = (q.iz, base | k as u32);
            }
        }
    }
    Pass { zb, point, verts }
}

impl Drop for Pass {
    fn drop(&mut self) {
        scratch::give(std::mem::take(&mut self.point));
        for (v, _) in self.verts.drain(..).flatten() {
            scratch::give(v);
        }
    }
}

impl Pass {
    fn explained(&self, src: &Sources, i: usize) -> Explained {
        let (tag, wts) = self.zb.winner[i];
        if tag != NO_TRIANGLE {
            let (s, ti) = ((tag >> SOURCE_SHIFT) as usize, (tag & TRIANGLE_MASK) as usize);
            let Some((v, _)) = &self.verts[s] else { return Explained::Hole };
            let mesh = src.mesh(s);
            let k = ti / 2;
            let t = quad_triangle(mesh.codes[k], ti % 2, k as u32, mesh.width as u32);
            let vz = [v[t[0] as usize].iz, v[t[1] as usize].iz, v[t[2] as usize].iz];
            return Explained::Mesh {
                source: s,
                triangle: t,
                weights: perspective_weights(wts, vz, self.zb.inv_depth[i]),
            };
        }
        match self.point[i] {
            (iz, tag) if iz > 0.0 => Explained::Point {
                source: (tag >> SOURCE_SHIFT) as usize,
                vertex: (tag & TRIANGLE_MASK) as usize,
            },
            _ => Explained::Hole,
        }
    }

    /// Pixel `i`'s colour, object id and 1/z, and whether a mesh explains it; `None` for a hole.
    fn resolve(&self, src: &Sources, i: usize) -> Option<([u8; 3], u16, f32, bool)> {
        let views = src.views;
        let rgb_at = |s: usize, k: usize| -> [u8; 3] {
            let c = &views[s].rgb[k * 3..k * 3 + 3];
            [c[0], c[1], c[2]]
        };
        match self.explained(src, i) {
            Explained::Mesh { source, triangle, weights } => {
                let cols = triangle.map(|k| rgb_at(source, k as usize));
                let nearest = if weights[0] >= weights[1] && weights[0] >= weights[2] {
                    0
                } else if weights[1] >= weights[2] {
                    1
                } else {
                    2
                };
                let id = views[source].ids[triangle[nearest] as usize];
                Some((mix_colours(weights, cols), id, self.zb.inv_depth[i], true))
            }
            Explained::Point { source, vertex } => {
                Some((rgb_at(source, vertex), views[source].ids[vertex], self.point[i].0, false))
            }
            Explained::Hole => None,
        }
    }
}

/// Camera `own` re-rendered into `target`; `None` when the ring is given up (by this camera or
/// another).
#[allow(clippy::too_many_arguments)]
fn render_target(
    own_views: &Sources,
    neighbours: &Sources,
    own: usize,
    target: &PinholeCamera,
    ground: &GroundPlane,
    p: &RewarpParams,
    rows: Range<usize>,
    refusal: &Refusal,
) -> Option<Rewarped> {
    if refusal.given_up() {
        return None;
    }
    let (w, h) = (target.width_px as usize, target.height_px as usize);
    let n = w * h;
    let region = Rect { x0: 0, y0: rows.start, x1: w, y1: rows.end };
    let pass = raster_pass(own_views, Some(own), target, region, None, p);
    let (mut out, mut z) = Rewarped::blank(n);
    for (i, zi) in z.iter_mut().enumerate().take(rows.end * w).skip(rows.start * w) {
        let Some((rgb, id, iz, meshed)) = pass.resolve(own_views, i) else { continue };
        if meshed {
            out.stats.meshed += 1;
        } else {
            out.stats.points += 1;
        }
        out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
        out.ids[i] = id;
        out.observed[i] = true;
        *zi = depth_of(iz, p);
    }
    drop(pass);
    if refusal.given_up() {
        scratch::give(z);
        return None;
    }
    let (out, z) = observe_rest(out, z, own_views.views, neighbours, own, target, ground, p, rows.clone());
    if refusal.refuses(&out, w, rows.clone()) {
        scratch::give(z);
        return None;
    }
    Some(make_up_rest(out, z, w, rows, p))
}

impl Rewarped {
    /// The share of the pixels of rows `rows` of this `width`-wide camera that no source
    /// explains (that the fill made up, or left black).
    pub fn unobserved_share(&self, width: usize, rows: Range<usize>) -> f64 {
        let seen = &self.observed[rows.start * width..rows.end * width];
        seen.iter().filter(|o| !**o).count() as f64 / seen.len().max(1) as f64
    }

    /// `n` pixels, none explained yet, and the internal depth of each (all holes).
    pub(crate) fn blank(n: usize) -> (Self, Vec<f32>) {
        let out = Self {
            rgb: vec![0; n * 3],
            depth: vec![0.0; n],
            ids: vec![0; n],
            observed: vec![false; n],
            stats: RewarpStats::default(),
        };
        (out, scratch::take(n, 0f32))
    }
}

/// The internal depth of a pixel whose winner has inverse depth `iz`: +∞ for "far" (sky, at
/// `far_m`), 0 is kept for holes.
pub(crate) fn depth_of(iz: f32, p: &RewarpParams) -> f32 {
    if iz < 2.0 / p.far_m { f32::INFINITY } else { 1.0 / iz }
}

/// The stages after a target's own mesh and point passes, whose results are in `out` (colour,
/// ids, observed, their pixel counts) and `z` (depth: +∞ far, 0 hole): the neighbouring frames'
/// static scenes into the holes, the ground plane, the propagation; then the depth written out.
#[allow(clippy::too_many_arguments)]
#[cfg_attr(not(feature = "gpu"), allow(dead_code))]
pub(crate) fn finish_target(
    out: Rewarped,
    z: Vec<f32>,
    views: &[RgbdView],
    neighbours: &Sources,
    own: usize,
    target: &PinholeCamera,
    ground: &GroundPlane,
    p: &RewarpParams,
    rows: Range<usize>,
) -> Rewarped {
    let (out, z) = observe_rest(out, z, views, neighbours, own, target, ground, p, rows.clone());
    make_up_rest(out, z, target.width_px as usize, rows, p)
}

/// Stages 2b and 3 of [`finish_target`]: after them the observed mask is final.
#[allow(clippy::too_many_arguments)]
fn observe_rest(
    mut out: Rewarped,
    mut z: Vec<f32>,
    views: &[RgbdView],
    neighbours: &Sources,
    own: usize,
    target: &PinholeCamera,
    ground: &GroundPlane,
    p: &RewarpParams,
    rows: Range<usize>,
) -> (Rewarped, Vec<f32>) {
    let w = target.width_px as usize;
    let objects = ObjectRays::new(neighbours.objects, target);
    let px = rows.start * w..rows.end * w;
    // 2b. What the sample's own frame left as holes, from the neighbouring frames.
    out.stats.neighbours = neighbour_fill(&mut out, &mut z, neighbours, &objects, target, &rows, p);
    // 3. Holes that see the road (the sample's own cameras first, then the neighbours').
    out.stats.plane =
        plane_fill(&mut out, &mut z, views, neighbours.views, &objects, own, target, ground, px, p);
    (out, z)
}

/// Stage 4 of [`finish_target`] on rows `rows` of a `w`-wide target, and the depth written out.
fn make_up_rest(
    mut out: Rewarped,
    mut z: Vec<f32>,
    w: usize,
    rows: Range<usize>,
    p: &RewarpParams,
) -> Rewarped {
    let (px, bytes) = (rows.start * w..rows.end * w, rows.start * w * 3..rows.end * w * 3);
    // 4. Whatever is left: made up, so it carries no object id.
    let band = p.fill_depth_band;
    out.stats.propagated = propagate(&mut out.rgb[bytes], &mut z[px.clone()], w, rows.len(), band);
    out.stats.unfilled = z[px].iter().filter(|v| **v == 0.0).count();
    for (d, v) in out.depth.iter_mut().zip(&z) {
        *d = if v.is_finite() { *v } else { 0.0 };
    }
    scratch::give(z);
    out
}

/// The bounding rectangle of the holes (`z` = 0) of a `w`-wide target, if any.
fn hole_rect(z: &[f32], w: usize) -> Option<Rect> {
    let mut r: Option<Rect> = None;
    for (i, _) in z.iter().enumerate().filter(|(_, v)| **v == 0.0) {
        let (c, y) = (i % w, i / w);
        let b = r.get_or_insert(Rect { x0: c, y0: y, x1: c + 1, y1: y + 1 });
        (b.x0, b.x1, b.y1) = (b.x0.min(c), b.x1.max(c + 1), y + 1);
    }
    r
}

/// Stage 2b: the neighbouring frames' mesh and point passes, over the holes' rectangle, into the
/// holes only (no object id: a neighbour's pixels are its static scene). Returns how many pixels
/// it filled.
fn neighbour_fill(
    out: &mut Rewarped,
    z: &mut [f32],
    neighbours: &Sources,
    objects: &ObjectRays,
    target: &PinholeCamera,
    rows: &Range<usize>,
    p: &RewarpParams,
) -> usize {
    let w = target.width_px as usize;
    if neighbours.views.is_empty() {
        return 0;
    }
    let Some(mut rect) = hole_rect(&z[rows.start * w..rows.end * w], w) else { return 0 };
    (rect.y0, rect.y1) = (rect.y0 + rows.start, rect.y1 + rows.start);
    // Only the holes are resolved: triangles that cover none are not drawn.
    let holes = PixelMask::new(w, [rect.x0, rect.y0, rect.x1, rect.y1], |i| z[i] == 0.0);
    let pass = raster_pass(neighbours, None, target, rect, Some(&holes), p);
    let mut filled = 0;
    for r in rect.y0..rect.y1 {
        let row = r * w..(r + 1) * w;
        for (c, zi) in z[row].iter_mut().enumerate().take(rect.x1).skip(rect.x0) {
            let i = r * w + c;
            if *zi != 0.0 {
                continue;
            }
            let Some((rgb, _, iz, _)) = pass.resolve(neighbours, i) else { continue };
            let depth = depth_of(iz, p);
            if depth >= objects.entry_depth(c, r) {
                continue;
            }
            out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
            out.observed[i] = true;
            *zi = depth;
            filled += 1;
        }
    }
    filled
}

/// The sample's objects as seen from one target: per box, the pixel rectangle of its hull and
/// the target camera in the box's frame, to find where a pixel's ray enters it.
pub(crate) struct ObjectRays {
    boxes: Vec<(Rect, Rigid3<BoxFrame, OpenCvCamera>, [f64; 3])>,
    rays: (Vec<f32>, Vec<f32>),
}

/// The sample's boxes are grown by this much on every side before they block a source (m).
const OBJECT_MARGIN_M: f64 = 0.1;

impl ObjectRays {
    fn new(objects: &[Box3], target: &PinholeCamera) -> Self {
        let boxes = objects
            .iter()
            .filter_map(|b| {
                let g = b.grown(OBJECT_MARGIN_M);
                let [x0, y0, x1, y1] = box_pixel_range(&g, target, 0.01)?;
                let box_from_camera = g.frame_from_box().inverse().then_from(&target.vehicle_from_camera);
                let half = [g.length / 2.0, g.width / 2.0, g.height / 2.0];
                Some((Rect { x0, y0, x1, y1 }, box_from_camera, half))
            })
            .collect();
        Self { boxes, rays: rays(target) }
    }

    /// The depth (along the optical axis) at which the ray of pixel (c, r) enters the nearest of
    /// the boxes (0 when the camera is inside one); +∞ when it meets none.
    pub(crate) fn entry_depth(&self, c: usize, r: usize) -> f32 {
        let mut nearest = f32::INFINITY;
        for (rect, box_from_camera, half) in &self.boxes {
            if !rect.contains(c, r) {
                continue;
            }
            let d = DVec3::new(f64::from(self.rays.0[c]), f64::from(self.rays.1[r]), 1.0);
            let o = box_from_camera.translation();
            let d = box_from_camera.rotation() * d;
            if let Some((t0, _)) = ringaug_geometry::slab_interval(o, d, *half) {
                nearest = nearest.min(t0.max(0.0) as f32);
            }
        }
        nearest
    }
}

/// Another camera's surface replaces the target's own camera's only when nearer by more than
/// this share of the depth.
pub(crate) const OWN_CAMERA_MARGIN: f32 = 0.02;

/// A source that reaches a target: its vertices projected there and, per source row, the columns
/// that can reach it ([`reaching_columns`]).
type Reaching = (Vec<Vertex>, Vec<(usize, usize)>);

/// Per source row (of a `width`-wide source), the columns [c0, c1) between the first and the last
/// vertex that lands within `grow` px of `rect` of the target; (0, 0) where none does.
fn reaching_columns(v: &[Vertex], width: usize, rect: Rect, grow: f32) -> Vec<(usize, usize)> {
    let (x0, y0) = (rect.x0 as f32 - grow, rect.y0 as f32 - grow);
    let (x1, y1) = (rect.x1 as f32 + grow, rect.y1 as f32 + grow);
    let near = |q: &Vertex| q.iz > 0.0 && q.u > x0 && q.v > y0 && q.u < x1 && q.v < y1;
    v.chunks(width)
        .map(|row| match row.iter().position(near) {
            Some(c0) => (c0, width - row.iter().rev().position(near).unwrap_or(0)),
            None => (0, 0),
        })
        .collect()
}

/// The quads of a `width`-wide source mesh, their codes in `codes` (indexed by their top-left
/// vertex), drawn a run of one quad row at a time.
struct SourceQuads<'a> {
    codes: &'a [u8],
    width: usize,
    tag: u32,
}

/// Quads per block of a [`SourceQuads::draw`] for a few pixels only.
const BLOCK: usize = 16;

impl SourceQuads<'_> {
    /// Quads `quads` (their top-left vertices) z-buffered into `zb`. With `only`, in blocks of
    /// [`BLOCK`] quads: a block whose vertices' bounding box holds none of its pixels is not
    /// drawn (the quads of columns c .. c + BLOCK have their vertices in columns
    /// c ..= c + BLOCK of the two rows).
    fn draw(
        &self,
        zb: &mut ZBuffer,
        v: &[Vertex],
        fx: &[[i32; 2]],
        quads: Range<usize>,
        max_px: f32,
        only: Option<&PixelMask>,
    ) {
        let Some(mask) = only else {
            return raster_quads(zb, v, fx, self.codes, quads, self.width, self.tag, max_px, None);
        };
        let mut a = quads.start;
        while a < quads.end {
            let b = (a + BLOCK).min(quads.end);
            let (top, below) = (a..b + 1, a + self.width..b + 1 + self.width);
            let corners = fx[top].iter().chain(&fx[below]);
            if fixed_box(corners).is_some_and(|[cx0, cy0, cx1, cy1]| mask.any(cx0, cy0, cx1, cy1)) {
                raster_quads(zb, v, fx, self.codes, a..b, self.width, self.tag, max_px, Some(mask));
            }
            a = b;
        }
    }
}

/// The pixel centres [cx0, cx1) × [cy0, cy1) within the bounding box of the drawn ones of some
/// fixed-point vertices ([`fixed`]); `None` when none is drawn.
fn fixed_box<'a>(vertices: impl Iterator<Item = &'a [i32; 2]>) -> Option<[i32; 4]> {
    let (mut lo, mut hi) = ([i32::MAX; 2], [i32::MIN; 2]);
    for p in vertices.filter(|p| p[0] != HIDDEN[0]) {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    (lo[0] <= hi[0]).then(|| {
        let (x, y) = (centres_in(lo[0], hi[0]), centres_in(lo[1], hi[1]));
        [x.start, y.start, x.end, y.end]
    })
}

/// Per row of a `width`-wide source, the lowest and highest row coordinate of its vertices in
/// front of the target ((+∞, −∞) where none is).
fn row_spans(v: &[Vertex], width: usize) -> Vec<(f32, f32)> {
    v.chunks(width)
        .map(|row| {
            row.iter()
                .filter(|q| q.iz > 0.0)
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), q| (lo.min(q.v), hi.max(q.v)))
        })
        .collect()
}

/// Mesh-winner and point tags: source camera in the top bits, triangle or vertex index below.
const SOURCE_SHIFT: u32 = 24;
const TRIANGLE_MASK: u32 = (1 << SOURCE_SHIFT) - 1;

/// Stage 3: re-sample holes that see the ground plane from a source that sees the same road
/// point. Returns how many pixels it filled.
#[allow(clippy::too_many_arguments)]
fn plane_fill(
    out: &mut Rewarped,
    z: &mut [f32],
    views: &[RgbdView],
    neighbours: &[RgbdView],
    objects: &ObjectRays,
    own: usize,
    target: &PinholeCamera,
    ground: &GroundPlane,
    pixels: Range<usize>,
    p: &RewarpParams,
) -> usize {
    let w = target.width_px as usize;
    let origin = target.vehicle_from_camera.translation();
    let rot = target.vehicle_from_camera.rotation();
    let normal = ground.normal();
    // The target's own camera first, the neighbouring frames' last; each source's
    // camera_from_vehicle once.
    let sources: Vec<(&RgbdView, Rigid3<OpenCvCamera, Vehicle>)> = std::iter::once(own)
        .chain((0..views.len()).filter(|s| *s != own))
        .map(|s| &views[s])
        .chain(neighbours)
        .map(|v| (v, v.cam.camera_from_vehicle()))
        .collect();
    let mut filled = 0;
    for (i, zi) in z.iter_mut().enumerate().take(pixels.end).skip(pixels.start) {
        if *zi != 0.0 {
            continue;
        }
        let ray = target.unproject(Pixel::new((i % w) as f64 + 0.5, (i / w) as f64 + 0.5), 1.0);
        let d = rot * ray.coords;
        let denom = normal.dot(d);
        let t = -(normal.dot(origin) + ground.d) / denom;
        if !(denom < 0.0 && t > 0.0) {
            continue;
        }
        let g = origin + d * t;
        if g.x.hypot(g.y) > p.plane_max_range_m || t as f32 >= objects.entry_depth(i % w, i / w) {
            continue;
        }
        let Some(rgb) = sources.iter().find_map(|(view, cfv)| sample_road(view, cfv, g, p)) else { continue };
        out.rgb[i * 3..i * 3 + 3].copy_from_slice(&rgb);
        out.observed[i] = true;
        // The ray's depth along the target's optical axis is t (the ray has unit z there).
        *zi = t as f32;
        filled += 1;
    }
    filled
}

/// The colour (bilinear) at which `view` (`camera_from_vehicle`: its pose) sees the road point
/// `g` of the vehicle frame, if its depth there agrees.
fn sample_road(
    view: &RgbdView,
    camera_from_vehicle: &Rigid3<OpenCvCamera, Vehicle>,
    g: DVec3,
    p: &RewarpParams,
) -> Option<[u8; 3]> {
    let cam = view.cam;
    let q = *camera_from_vehicle * Point3::<Vehicle>::from_coords(g);
    let px = cam.project_camera_point(q)?;
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let (x, y) = (px.u - 0.5, px.v - 0.5);
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let nearest = y.round() as usize * w + x.round() as usize;
    let d = f64::from(view.depth[nearest]);
    if !(d > 0.0 && (d - q.z()).abs() <= p.plane_depth_tolerance * q.z()) {
        return None;
    }
    let (x0, y0) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let at = |c: usize, r: usize, ch: usize| f64::from(view.rgb[(r * w + c) * 3 + ch]);
    let rgb = std::array::from_fn(|ch| {
        let top = at(x0, y0, ch) * (1.0 - fx) + at(x1, y0, ch) * fx;
        let bottom = at(x0, y1, ch) * (1.0 - fx) + at(x1, y1, ch) * fx;
        (top * (1.0 - fy) + bottom * fy).round().clamp(0.0, 255.0) as u8
    });
    Some(rgb)
}

const NEIGHBOURS: [(i64, i64); 8] = [(-1, -1), (0, -1), (1, -1), (-1, 0), (1, 0), (-1, 1), (0, 1), (1, 1)];

/// Stage 4: background-biased propagation in fronts until no hole is left (or none can be
/// reached). `z`: +∞ far, 0 hole. Returns how many pixels it filled.
fn propagate(rgb: &mut [u8], z: &mut [f32], w: usize, h: usize, band: f32) -> usize {
    let neighbours = |i: usize| {
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        NEIGHBOURS.iter().filter_map(move |(dc, dr)| {
            let (x, y) = (c + dc, r + dr);
            (x >= 0 && y >= 0 && x < w as i64 && y < h as i64).then(|| y as usize * w + x as usize)
        })
    };
    let mut queued = vec![false; z.len()];
    let mut front: Vec<usize> = Vec::new();
    for i in 0..z.len() {
        if z[i] == 0.0 && neighbours(i).any(|j| z[j] != 0.0) {
            queued[i] = true;
            front.push(i);
        }
    }
    let mut filled = 0;
    while !front.is_empty() {
        // Every value of one front is computed from the image before the front.
        let updates: Vec<(usize, [u8; 3], f32)> = front
            .iter()
            .filter_map(|&i| {
                let far = neighbours(i).map(|j| z[j]).fold(0f32, f32::max);
                if far == 0.0 {
                    return None;
                }
                let chosen = || neighbours(i).filter(|&j| z[j] != 0.0 && z[j] >= far * (1.0 - band));
                let (mut sum, mut count, mut depth) = ([0u32; 3], 0u32, 0f32);
                for j in chosen() {
                    for (s, v) in sum.iter_mut().zip(&rgb[j * 3..j * 3 + 3]) {
                        *s += u32::from(*v);
                    }
                    count += 1;
                    depth += if z[j].is_finite() { z[j] } else { 0.0 };
                }
                let depth = if far.is_finite() { depth / count as f32 } else { f32::INFINITY };
                Some((i, std::array::from_fn(|ch| ((sum[ch] + count / 2) / count) as u8), depth))
            })
            .collect();
        let mut next = Vec::new();
        for &(i, c, d) in &updates {
            rgb[i * 3..i * 3 + 3].copy_from_slice(&c);
            z[i] = d;
            filled += 1;
        }
        for &(i, ..) in &updates {
            for j in neighbours(i) {
                if z[j] == 0.0 && !queued[j] {
                    queued[j] = true;
                    next.push(j);
                }
            }
        }
        next.sort_unstable();
        front = next;
    }
    filled
}

/// The paper's re-render of one camera (docs/design.md#paper-reference-renderers), for comparison
/// only: the camera's own pixels with depth splatted to their nearest pixel with no z-buffer
/// (the last write wins), then one 5×5 max-pool per channel into the holes and a 3×3 Gaussian
/// (σ = 1) of the result written back into the holes. Pixels more than 2 px from any splat stay
/// black (depth 0, not observed). Points that land behind the camera are dropped (the paper's
/// code does not test, but its motions never put any there).
pub fn rewarp_camera_reference(view: &RgbdView, motion: &RigMotion) -> Result<Rewarped, RewarpError> {
    check_views(std::slice::from_ref(view))?;
    let target = motion.moved_camera(view.cam);
    let (w, h) = (target.width_px as usize, target.height_px as usize);
    let n = w * h;
    let target_from_source = target.camera_from_vehicle().then_from(&view.cam.vehicle_from_camera);
    let mut rgb = vec![0u8; n * 3];
    let mut depth = vec![0f32; n];
    let mut ids = vec![0u16; n];
    for k in 0..view.depth.len() {
        let d = f64::from(view.depth[k]);
        if d <= 0.0 {
            continue;
        }
        let px = Pixel::new((k % w) as f64 + 0.5, (k / w) as f64 + 0.5);
        let q = target_from_source * view.cam.unproject(px, d);
        let Some(t) = target.project_camera_point(q) else { continue };
        let (c, r) = (t.u.floor(), t.v.floor());
        if c >= 0.0 && r >= 0.0 && c < w as f64 && r < h as f64 {
            let i = r as usize * w + c as usize;
            rgb[i * 3..i * 3 + 3].copy_from_slice(&view.rgb[k * 3..k * 3 + 3]);
            depth[i] = q.z() as f32;
            ids[i] = view.ids[k];
        }
    }
    let observed: Vec<bool> = depth.iter().map(|d| *d > 0.0).collect();
    // One 5×5 max-pool per channel (RGB and depth) into the holes.
    let pooled = |i: usize, ch: usize, read: &dyn Fn(usize, usize) -> f32| -> f32 {
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        let mut m = 0f32;
        for y in (r - 2).max(0)..=(r + 2).min(h as i64 - 1) {
            for x in (c - 2).max(0)..=(c + 2).min(w as i64 - 1) {
                m = m.max(read(y as usize * w + x as usize, ch));
            }
        }
        m
    };
    let mut rgbd: Vec<[f32; 4]> = (0..n)
        .map(|i| [f32::from(rgb[i * 3]), f32::from(rgb[i * 3 + 1]), f32::from(rgb[i * 3 + 2]), depth[i]])
        .collect();
    let splat = rgbd.clone();
    let read = |i: usize, ch: usize| splat[i][ch];
    for i in 0..n {
        if !observed[i] {
            rgbd[i] = std::array::from_fn(|ch| pooled(i, ch, &read));
        }
    }
    // The 3×3 Gaussian (σ = 1) of the whole RGB-D, written into the holes only.
    let g = [(-1.0f32 / 2.0).exp(), 1.0, (-1.0f32 / 2.0).exp()];
    let norm: f32 = g.iter().sum::<f32>().powi(2);
    let pooled_img = rgbd.clone();
    for i in 0..n {
        if observed[i] {
            continue;
        }
        let (c, r) = ((i % w) as i64, (i / w) as i64);
        let mut acc = [0f32; 4];
        for (dy, gy) in (-1i64..=1).zip(g) {
            for (dx, gx) in (-1i64..=1).zip(g) {
                // Borders replicate the edge pixel.
                let (x, y) = ((c + dx).clamp(0, w as i64 - 1), (r + dy).clamp(0, h as i64 - 1));
                let v = pooled_img[y as usize * w + x as usize];
                for ch in 0..4 {
                    acc[ch] += gx * gy * v[ch];
                }
            }
        }
        rgbd[i] = acc.map(|a| a / norm);
    }
    for i in 0..n {
        if !observed[i] {
            for ch in 0..3 {
                rgb[i * 3 + ch] = rgbd[i][ch].round().clamp(0.0, 255.0) as u8;
            }
            depth[i] = rgbd[i][3];
        }
    }
    let unfilled = depth.iter().filter(|d| **d <= 0.0).count();
    let splatted = observed.iter().filter(|o| **o).count();
    Ok(Rewarped {
        rgb,
        depth,
        ids,
        observed,
        stats: RewarpStats {
            points: splatted,
            propagated: n - splatted - unfilled,
            unfilled,
            ..RewarpStats::default()
        },
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::{DMat3, PinholeIntrinsics};

    /// A forward-looking 40×30 camera 1.5 m above the vehicle origin.
    fn camera() -> PinholeCamera {
        // OpenCV camera (x right, y down, z forward) in the vehicle frame (x forward, y left, z up).
        let r = DMat3::from_cols(
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, 0.0),
        );
        PinholeCamera {
            intrinsics: PinholeIntrinsics { f_x_px: 30.0, f_y_px: 30.0, c_x_px: 20.0, c_y_px: 15.0 },
            width_px: 40,
            height_px: 30,
            vehicle_from_camera: Rigid3::from_parts(r, DVec3::new(0.0, 0.0, 1.5)),
        }
    }

    /// Per pixel of [`camera`], the depth of the ground plane 1.5 m below it for the rows more
    /// than `min_v` px below the horizon, `above` elsewhere.
    fn ground_below(min_v: f64, above: f32) -> Vec<f32> {
        (0..40 * 30)
            .map(|i| {
                let v = (i / 40) as f64 + 0.5 - 15.0;
                if v > min_v { (1.5 * 30.0 / v) as f32 } else { above }
            })
            .collect()
    }

    #[test]
    fn the_nominal_rig_reproduces_its_input_and_bad_buffers_are_refused() {
        let cam = camera();
        let n = 40 * 30;
        let rgb: Vec<u8> = (0..n * 3).map(|i| (i * 7 % 251) as u8).collect();
        // A wall 10 m ahead, the top rows without depth (sky).
        let depth: Vec<f32> = (0..n).map(|i| if i < 40 * 5 { 0.0 } else { 10.0 }).collect();
        let ids = vec![0u16; n];
        let view = RgbdView { cam: &cam, rgb: &rgb, depth: &depth, ids: &ids };
        let out = rewarp_ring(&[view], &RigMotion::default(), &GroundPlane::flat(), &RewarpParams::default())
            .unwrap();
        assert_eq!(out[0].rgb, rgb);
        assert!(out[0].observed.iter().all(|o| *o));
        assert_eq!(&out[0].depth[40 * 5..], &depth[40 * 5..]);
        let short = RgbdView { depth: &depth[1..], ..view };
        let err =
            rewarp_ring(&[short], &RigMotion::default(), &GroundPlane::flat(), &RewarpParams::default());
        assert!(matches!(err, Err(RewarpError::BadView { view: 0, .. })), "{err:?}");
        assert!(rewarp_camera_reference(&short, &RigMotion::default()).is_err());
    }

    #[test]
    fn rows_alone_are_the_whole_re_render_there_and_bad_rows_are_refused() {
        let cam = camera();
        let n = 40 * 30;
        let rgb: Vec<u8> = (0..n * 3).map(|i| (i * 7 % 251) as u8).collect();
        // The ground plane below the horizon, a wall 8 m ahead above it.
        let depth = ground_below(5.6, 8.0);
        let ids: Vec<u16> = (0..n).map(|i| u16::from(i % 40 > 20)).collect();
        let view = RgbdView { cam: &cam, rgb: &rgb, depth: &depth, ids: &ids };
        let (p, ground) = (RewarpParams::default(), GroundPlane::flat());
        let motion = RigMotion { pitch_deg: 1.5, roll_deg: -1.0, forward_m: -1.0, ..RigMotion::default() };
        let all = rewarp_ring(&[view], &motion, &ground, &p).unwrap().remove(0);
        let render_rows = |rows: &Range<usize>| {
            rewarp_ring_rows(
                &[view],
                &Neighbours::default(),
                &motion,
                &ground,
                &p,
                std::slice::from_ref(rows),
            )
        };
        let rows = 8..22;
        let part = render_rows(&rows).unwrap().remove(0);
        assert!(all.observed.iter().any(|o| !o), "the motion must leave something to fill");
        for i in 0..n {
            if rows.contains(&(i / 40)) {
                assert_eq!(part.observed[i], all.observed[i], "pixel {i}");
                if all.observed[i] {
                    assert_eq!(part.rgb[i * 3..i * 3 + 3], all.rgb[i * 3..i * 3 + 3], "pixel {i}");
                    assert_eq!((part.depth[i], part.ids[i]), (all.depth[i], all.ids[i]), "pixel {i}");
                } else {
                    assert_eq!(part.ids[i], 0, "made up, no id: pixel {i}");
                }
            } else {
                assert!(!part.observed[i] && part.depth[i] == 0.0 && part.ids[i] == 0, "pixel {i}");
                assert_eq!(part.rgb[i * 3..i * 3 + 3], [0, 0, 0], "pixel {i}");
            }
        }
        assert_eq!(part.stats.unfilled, 0);
        let filled = |r: &Rewarped| r.stats.meshed + r.stats.points + r.stats.plane + r.stats.propagated;
        assert_eq!(filled(&part), rows.len() * 40);
        for bad in [0..0, 20..31, Range { start: 5, end: 3 }] {
            let err = render_rows(&bad);
            assert!(matches!(err, Err(RewarpError::Rows { view: 0, .. })), "{bad:?}: {err:?}");
        }
        let err = rewarp_ring_rows(&[view], &Neighbours::default(), &motion, &ground, &p, &[]);
        assert!(matches!(err, Err(RewarpError::Rows { .. })), "{err:?}");
    }

    #[test]
    fn a_pass_for_some_pixels_gives_them_what_the_whole_pass_gives() {
        // A coarse source (a neighbouring frame's decimated camera: 2-px triangles and larger)
        // with depth steps and sky, seen from a finer target that has moved.
        let fine = camera();
        let coarse = PinholeCamera {
            intrinsics: PinholeIntrinsics { f_x_px: 15.0, f_y_px: 15.0, c_x_px: 10.0, c_y_px: 7.5 },
            width_px: 20,
            height_px: 15,
            ..fine
        };
        let n = 20 * 15;
        let rgb: Vec<u8> = (0..n * 3).map(|i| (i * 13 % 251) as u8).collect();
        let depth: Vec<f32> =
            (0..n).map(|i| [0.0, 6.0, 6.5, 14.0][((i % 20) / 6 + usize::from(i / 20 > 9)).min(3)]).collect();
        let ids = vec![0u16; n];
        let view = RgbdView { cam: &coarse, rgb: &rgb, depth: &depth, ids: &ids };
        let p = RewarpParams::default();
        let views = [view];
        let src = Sources::new(&views, &p);
        let motion = RigMotion { yaw_deg: 3.0, pitch_deg: 1.0, forward_m: 0.7, ..RigMotion::default() };
        let target = motion.moved_camera(&fine);
        let (w, h) = (40, 30);
        let rect = Rect { x0: 3, y0: 2, x1: 37, y1: 27 };
        let all = raster_pass(&src, None, &target, rect, None, &p);
        // Each pixel of the rectangle alone: a block or triangle culled one pixel too many
        // loses it.
        let mut meshed = 0;
        for i in (0..w * h).filter(|i| rect.contains(i % w, i / w)) {
            let mask = PixelMask::new(w, [rect.x0, rect.y0, rect.x1, rect.y1], |k| k == i);
            let some = raster_pass(&src, None, &target, rect, Some(&mask), &p);
            assert_eq!(some.zb.inv_depth[i], all.zb.inv_depth[i], "pixel {i}");
            assert_eq!(some.zb.winner[i], all.zb.winner[i], "pixel {i}");
            assert_eq!(some.point[i], all.point[i], "pixel {i}");
            assert!(some.zb.inv_depth != all.zb.inv_depth, "the other pixels' triangles are skipped");
            meshed += usize::from(all.zb.winner[i].0 != NO_TRIANGLE);
        }
        assert!(meshed > 300, "{meshed}");
        // The own camera's pass for some rows gives them what the pass for every row gives.
        let n = w * h;
        let (rgb, ids) = (vec![9u8; n * 3], vec![0u16; n]);
        let depth: Vec<f32> =
            (0..n).map(|i| if i / w < 12 { 8.0 } else { 45.0 / ((i / w) as f32 - 14.5) }).collect();
        let views = [RgbdView { cam: &fine, rgb: &rgb, depth: &depth, ids: &ids }];
        let own = Sources::meshed(&views, &p);
        for k in 0..12 {
            let pitch = RigMotion { pitch_deg: f64::from(k) * 0.37 - 2.0, roll_deg: 0.5, ..motion };
            let target = pitch.moved_camera(&fine);
            let whole = raster_pass(&own, Some(0), &target, Rect { x0: 0, y0: 0, x1: w, y1: h }, None, &p);
            for (y0, y1) in [(0, 1), (0, 7), (5, 6), (11, 14), (13, 20), (22, 30), (29, 30)] {
                let part = raster_pass(&own, Some(0), &target, Rect { x0: 0, y0, x1: w, y1 }, None, &p);
                for i in y0 * w..y1 * w {
                    let at = format!("pitch {k}, rows {y0}..{y1}: pixel {i}");
                    assert_eq!(part.zb.inv_depth[i], whole.zb.inv_depth[i], "{at}");
                    assert_eq!(part.zb.winner[i], whole.zb.winner[i], "{at}");
                }
            }
        }
    }

    #[test]
    fn a_backward_move_leaves_an_unobserved_band_that_the_fill_closes() {
        let cam = camera();
        let n = 40 * 30;
        let rgb = vec![128u8; n * 3];
        // The ground plane z = 0 below the horizon, sky above.
        let depth = ground_below(0.5, 0.0);
        let ids = vec![0u16; n];
        let view = RgbdView { cam: &cam, rgb: &rgb, depth: &depth, ids: &ids };
        let back = RigMotion { forward_m: -2.0, ..RigMotion::default() };
        let out = rewarp_ring(&[view], &back, &GroundPlane::flat(), &RewarpParams::default()).unwrap();
        let unobserved = out[0].observed.iter().filter(|o| !**o).count();
        assert!(unobserved > 0, "moving back must expose ground no source saw");
        assert_eq!(out[0].stats.unfilled, 0);
        assert!(out[0].rgb.iter().all(|v| *v == 128), "a uniform scene stays uniform through the fills");
    }

    #[test]
    fn a_ring_one_camera_refuses_is_given_up_and_one_within_the_bound_is_the_whole_ring() {
        let cam = camera();
        let n = 40 * 30;
        let rgb: Vec<u8> = (0..n * 3).map(|i| (i * 5 % 241) as u8).collect();
        // Camera 0 sees the ground (sky above the horizon), camera 1 a wall 6 m away: moving
        // back uncovers a different share of each.
        let ground = ground_below(0.5, 0.0);
        let wall = vec![6.0f32; n];
        let ids = vec![0u16; n];
        // The second camera looks left: the two share no pixel.
        let turn = DMat3::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let left = PinholeCamera {
            vehicle_from_camera: Rigid3::from_parts(
                turn * cam.vehicle_from_camera.rotation(),
                DVec3::new(0.0, 0.0, 1.5),
            ),
            ..cam
        };
        let views = [
            RgbdView { cam: &cam, rgb: &rgb, depth: &ground, ids: &ids },
            RgbdView { cam: &left, rgb: &rgb, depth: &wall, ids: &ids },
        ];
        let back = RigMotion { forward_m: -1.5, ..RigMotion::default() };
        let (plane, p, none) = (GroundPlane::flat(), RewarpParams::default(), Neighbours::default());
        let rows = [4..26, 4..26];
        let full = rewarp_ring_rows(&views, &none, &back, &plane, &p, &rows).unwrap();
        // The share counted by hand over the rows read.
        let shares: Vec<f64> = full
            .iter()
            .map(|w| (4 * 40..26 * 40).filter(|i| !w.observed[*i]).count() as f64 / (22.0 * 40.0))
            .collect();
        for (w, s) in full.iter().zip(&shares) {
            assert_eq!(w.unobserved_share(40, 4..26), *s);
        }
        let worst = shares[0].max(shares[1]);
        assert!(worst > 0.0 && shares[0] != shares[1], "{shares:?}");
        let within = |bound| rewarp_ring_within(&views, &none, &back, &plane, &p, &rows, bound).unwrap();
        assert_eq!(within(worst), Some(full.clone()), "at the bound: the whole ring, the same");
        assert_eq!(within(f64::INFINITY), Some(full));
        assert_eq!(within(worst * 0.999), None, "one camera beyond the bound gives the ring up");
        assert_eq!(within(0.0), None);
    }
}
