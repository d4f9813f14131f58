//! Empty scenes from other frames: the pixels behind a removed object taken from a nearby frame
//! of the segment that saw the background there, inpainted only where none did.
//!
//! A segment is one street seen from ~200 poses: what a parked car hides now, the cameras saw a
//! second ago from farther back, or will see from beside it; what a moving car covers now it
//! uncovered a frame ago. For each removed pixel `p` of a target camera the fill looks for a
//! source pixel `q` in the static scene of a nearby frame (its own movable objects removed, so
//! nothing that moves is copied) that sees the same surface point:
//!
//! 1. take a depth hypothesis `z` along `p`'s ray (the empty-scene estimate: the background
//!    column fill or the ground plane);
//! 2. move the point into a source camera (`camera_k ← vehicle_s ← global ← vehicle_t ← camera`)
//!    and read the source's depth at the pixel `q` it lands in;
//! 3. move the source's surface point at `q` back into the target camera: if it lands within
//!    `max_reprojection_px` of `p`, that surface is what `p` sees behind the object (colour and
//!    depth from it), else its depth becomes the next hypothesis (a few rounds walk along `p`'s
//!    ray to the surface), then the next camera, then the next frame.
//!
//! A source point nearer than the target's own surface at `p` (the removed object) is rejected:
//! the background lies behind the object. Frames are tried nearest first (the earlier one first
//! at equal distance); within one, the target camera's own name first.

use crate::config::BuildConfig;
use crate::grid::Grid;
use crate::products::{CameraProducts, FrameProducts};
use rayon::prelude::*;
use ringaug_core::CameraRgbd;
use ringaug_decode::CameraName;
use ringaug_decode::RingFrame;
use ringaug_geometry::{Global, OpenCvCamera, PinholeCamera, Pixel, Point3, Rigid3, Vehicle};
use std::collections::VecDeque;
use std::sync::Arc;

/// Per pixel of an empty scene, where its colour and depth came from (stored with each empty
/// patch, see `docs/formats.md`).
pub mod source {
    /// The pixel was not removed: the frame's own.
    pub const ORIGINAL: u8 = 0;
    /// Taken from another frame that saw the background there.
    pub const OTHER_FRAME: u8 = 1;
    /// Inpainted (no other frame saw it).
    pub const INPAINTED: u8 = 2;
}

/// One camera of another frame: its static scene (image and depth where its own movable
/// objects are not), shared with the frame's products, not copied.
#[derive(Clone, Debug)]
pub struct StaticView {
    /// The camera as recorded (rectified image, dense depth in m along the optical axis, 0
    /// unknown).
    pub raw: Arc<CameraRgbd>,
    /// Its removed pixels (its movable objects' masks, grown): never a source.
    pub removed: Arc<Grid<u8>>,
}

/// Another frame: its pose and its cameras' static scenes.
#[derive(Clone, Debug)]
pub struct StaticFrame {
    /// Position of the frame in the segment.
    pub index: usize,
    /// Its pose.
    pub global_from_vehicle: Rigid3<Global, Vehicle>,
    /// Its cameras.
    pub views: Vec<StaticView>,
}

impl StaticFrame {
    /// The static scene of a processed frame (its buffers shared).
    pub fn of(
        index: usize,
        global_from_vehicle: Rigid3<Global, Vehicle>,
        cameras: &[CameraProducts],
    ) -> Self {
        let views = cameras
            .iter()
            .map(|c| StaticView { raw: Arc::clone(&c.raw), removed: Arc::clone(&c.removed) })
            .collect();
        Self { index, global_from_vehicle, views }
    }
}

/// The static scenes of the frames around the ones being filled, in segment order.
#[derive(Clone, Debug, Default)]
pub struct FrameWindow {
    frames: VecDeque<StaticFrame>,
}

impl FrameWindow {
    /// Add the next frame's static scene.
    pub fn push(&mut self, frame: StaticFrame) {
        self.frames.push_back(frame);
    }

    /// Drop the frames before `index`.
    pub fn drop_before(&mut self, index: usize) {
        while self.frames.front().is_some_and(|s| s.index < index) {
            self.frames.pop_front();
        }
    }

    /// The sources of the frame at `index`, nearest first and the earlier one first at equal
    /// distance: `index − stride`, `index + stride`, `index − 2·stride`, ... up to `frames` away.
    pub fn sources(&self, index: usize, cfg: &BuildConfig) -> Vec<&StaticFrame> {
        let stride = cfg.fill_history_stride.max(1);
        (1..=cfg.fill_history_frames / stride)
            .flat_map(|m| [index.checked_sub(m * stride), Some(index + m * stride)])
            .flatten()
            .filter_map(|j| self.frames.iter().find(|s| s.index == j))
            .collect()
    }
}

/// The fill's settings from `[build]`.
pub fn params_of(cfg: &BuildConfig) -> FillParams {
    FillParams {
        max_reprojection_px: cfg.fill_max_reprojection_px,
        inpaint_rest: cfg.import.inpainted.is_none(),
        ..FillParams::default()
    }
}

/// Fill every camera of one frame from `sources`, in parallel over the cameras.
pub fn fill_frame(
    p: &mut FrameProducts,
    global_from_vehicle: &Rigid3<Global, Vehicle>,
    sources: &[&StaticFrame],
    params: &FillParams,
) -> FillCounts {
    if sources.is_empty() {
        p.cameras.par_iter_mut().filter(|c| !c.empty_inpainted).for_each(|c| inpaint_left(c, params));
        let inpainted = p.cameras.iter().map(|c| c.removed.data.iter().filter(|m| **m != 0).count()).sum();
        return FillCounts { from_frames: 0, inpainted };
    }
    p.cameras.par_iter_mut().map(|c| fill_from_frames(c, global_from_vehicle, sources, params)).reduce(
        FillCounts::default,
        |a, b| FillCounts {
            from_frames: a.from_frames + b.from_frames,
            inpainted: a.inpainted + b.inpainted,
        },
    )
}

/// Fill every frame of a segment held in memory (`products[i]` of `frames[i]`), each from the
/// frames up to `fill_history_frames` before and after it; what `ringaug build` does while it
/// streams the segment.
pub fn fill_segment(
    products: &mut [FrameProducts],
    frames: &[RingFrame],
    cfg: &BuildConfig,
) -> Vec<FillCounts> {
    let mut window = FrameWindow::default();
    for (i, (f, p)) in frames.iter().zip(products.iter()).enumerate() {
        window.push(StaticFrame::of(i, f.global_from_vehicle, &p.cameras));
    }
    let params = params_of(cfg);
    products
        .par_iter_mut()
        .zip(frames)
        .enumerate()
        .map(|(i, (p, f))| fill_frame(p, &f.global_from_vehicle, &window.sources(i, cfg), &params))
        .collect()
}

/// Settings of the fill.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FillParams {
    /// A source surface point must land this close to the target pixel (px).
    pub max_reprojection_px: f64,
    /// Rounds along the target ray per source camera.
    pub rounds: usize,
    /// A source point may be nearer than the target's own surface by at most this share.
    pub depth_slack: f64,
    /// Inpaint what no frame saw again, from the pixels other frames gave too (off when the
    /// inpainted images are imported).
    pub inpaint_rest: bool,
}

impl Default for FillParams {
    fn default() -> Self {
        Self { max_reprojection_px: 1.0, rounds: 2, depth_slack: 0.05, inpaint_rest: true }
    }
}

/// What a fill did to one camera.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FillCounts {
    /// Removed pixels taken from another frame.
    pub from_frames: usize,
    /// Removed pixels left inpainted.
    pub inpainted: usize,
}

/// One source camera as seen from the target camera.
struct Link<'a> {
    view: &'a StaticView,
    /// `source_camera_from_target_camera`.
    src_from_dst: Rigid3<OpenCvCamera, OpenCvCamera>,
    dst_from_src: Rigid3<OpenCvCamera, OpenCvCamera>,
}

/// Fill camera `c` of the frame at `global_from_vehicle` from `sources` (nearest first): every
/// removed pixel another frame saw takes that frame's colour and depth, and
/// `c.empty_source` records which pixels did.
pub fn fill_from_frames(
    c: &mut CameraProducts,
    global_from_vehicle: &Rigid3<Global, Vehicle>,
    sources: &[&StaticFrame],
    params: &FillParams,
) -> FillCounts {
    let cam = *c.cam();
    let links = links_for(&cam, c.name(), global_from_vehicle, sources);
    let (w, h) = (c.removed.width, c.removed.height);
    let mut counts = FillCounts::default();
    let mut alive = vec![true; links.len()];
    for (r0, c0) in (0..h).step_by(BLOCK_PX).flat_map(|r| (0..w).step_by(BLOCK_PX).map(move |c| (r, c))) {
        let (r1, c1) = ((r0 + BLOCK_PX).min(h), (c0 + BLOCK_PX).min(w));
        // The removed pixels of the block, with their own depth and first guess.
        let mut todo = Vec::new();
        for r in r0..r1 {
            for col in c0..c1 {
                if c.removed.get(col, r) == 0 {
                    continue;
                }
                let own = f64::from(c.raw.depth.get(col, r)).max(f64::from(c.exit_depth.get(col, r)));
                let hypothesis = f64::from(c.empty.depth.get(col, r));
                todo.push((col, r, own, hypothesis));
            }
        }
        if todo.is_empty() {
            continue;
        }
        let (lo, hi) = todo.iter().fold((f64::INFINITY, 0f64), |(lo, hi), &(_, _, own, hyp)| {
            let z = first_guess(own, hyp);
            (lo.min(z), hi.max(z))
        });
        let block = [c0 as f64 + 0.5, r0 as f64 + 0.5, (c1 - 1) as f64 + 0.5, (r1 - 1) as f64 + 0.5];
        for (a, link) in alive.iter_mut().zip(&links) {
            *a = !misses(&cam, &link.view.raw.cam, &link.src_from_dst, block, lo, hi);
        }
        for (col, r, own, hypothesis) in todo {
            let p = Pixel::new(col as f64 + 0.5, r as f64 + 0.5);
            match find_source(&cam, &links, &alive, p, own, hypothesis, params) {
                Some((rgb, z)) => {
                    let i = (r * w + col) * 3;
                    c.empty.rgb[i..i + 3].copy_from_slice(&rgb);
                    c.empty.depth.set(col, r, z as f32);
                    c.empty_source.set(col, r, source::OTHER_FRAME);
                    counts.from_frames += 1;
                }
                None => counts.inpainted += 1,
            }
        }
    }
    // What no frame saw is inpainted (again, where the frame was inpainted before the fill), now
    // also from the pixels other frames gave.
    if counts.from_frames > 0 || !c.empty_inpainted {
        inpaint_left(c, params);
    }
    counts
}

/// Inpaint the removed pixels of `c` that no other frame gave (unless the inpainted images are
/// imported, or there are none).
fn inpaint_left(c: &mut CameraProducts, params: &FillParams) {
    c.empty_inpainted = true;
    if !params.inpaint_rest || !c.empty_source.contains(&source::INPAINTED) {
        return;
    }
    let left = Grid {
        width: c.empty_source.width,
        height: c.empty_source.height,
        data: c.empty_source.data.iter().map(|s| u8::from(*s == source::INPAINTED)).collect(),
    };
    c.empty.rgb = crate::empty::inpaint_rgb(&c.empty, &left);
}

/// The source cameras in the order they are tried: frames as given, the target camera's own
/// name first within each.
fn links_for<'a>(
    cam: &PinholeCamera,
    name: CameraName,
    global_from_vehicle: &Rigid3<Global, Vehicle>,
    sources: &[&'a StaticFrame],
) -> Vec<Link<'a>> {
    let mut links = Vec::new();
    for s in sources {
        let then_from_now: Rigid3<Vehicle, Vehicle> = s.global_from_vehicle.inverse() * *global_from_vehicle;
        let mut views: Vec<&StaticView> = s.views.iter().collect();
        views.sort_by_key(|v| v.raw.name != name);
        for v in views {
            let src_from_dst = v.raw.cam.camera_from_vehicle() * then_from_now * cam.vehicle_from_camera;
            links.push(Link { view: v, src_from_dst, dst_from_src: src_from_dst.inverse() });
        }
    }
    links
}

/// The colour and depth (z in the target camera) of the surface `p` sees behind the object,
/// from the first source that saw it; `own` is the nearest the background may be (the target's
/// own surface at `p`, the removed object, or where `p`'s ray leaves the removed objects' boxes,
/// whichever is farther), `hypothesis` the empty-scene estimate.
fn find_source(
    cam: &PinholeCamera,
    links: &[Link<'_>],
    alive: &[bool],
    p: Pixel,
    own: f64,
    hypothesis: f64,
    params: &FillParams,
) -> Option<([u8; 3], f64)> {
    let start = first_guess(own, hypothesis);
    let floor = if own > 0.0 { own * (1.0 - params.depth_slack) } else { 0.0 };
    for (link, _) in links.iter().zip(alive).filter(|(_, a)| **a) {
        let v = link.view;
        let mut z = start;
        for _ in 0..params.rounds {
            let Some((q, d)) = source_pixel(v, &link.src_from_dst, cam.unproject(p, z)) else { break };
            let back = link.dst_from_src * v.raw.cam.unproject(q, d);
            if back.z() <= floor {
                break;
            }
            let Some(pp) = cam.project_camera_point(back) else { break };
            if (pp.u - p.u).abs() <= params.max_reprojection_px
                && (pp.v - p.v).abs() <= params.max_reprojection_px
            {
                let i = v.raw.index(q.u as usize, q.v as usize) * 3;
                let rgb = &v.raw.rgb;
                return Some(([rgb[i], rgb[i + 1], rgb[i + 2]], back.z()));
            }
            z = back.z();
        }
    }
    None
}

/// The depth along a removed pixel's ray that the search starts from: the empty-scene estimate,
/// else twice the nearest the background may be (at least 2 m).
fn first_guess(own: f64, hypothesis: f64) -> f64 {
    if hypothesis > 0.0 { hypothesis } else { own.max(1.0) * 2.0 }
}

/// The fill's pixels are searched in blocks of this many pixels a side, each block skipping the
/// sources its first step cannot reach ([`misses`]).
const BLOCK_PX: usize = 16;

/// Whether no point of `cam` seen at a pixel position within `block` ([u0, v0, u1, v1]: the
/// outermost pixel centres) at a depth in [`lo`, `hi`] lands inside the image of `src` (posed by
/// `src_from_dst`): then [`find_source`]'s first step fails for every pixel of the block whose
/// first guess lies in that range, and the source can be skipped without changing what the search
/// finds. Those points fill a convex frustum slice; when all eight of its corners lie in front of
/// `src`, every point of it projects inside the box around the corners' projections, which must
/// miss the image by a pixel.
fn misses(
    cam: &PinholeCamera,
    src: &PinholeCamera,
    src_from_dst: &Rigid3<OpenCvCamera, OpenCvCamera>,
    block: [f64; 4],
    lo: f64,
    hi: f64,
) -> bool {
    let (w, h) = (f64::from(src.width_px), f64::from(src.height_px));
    let (mut u0, mut v0, mut u1, mut v1) =
        (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for (u, v, z) in [(block[0], block[1]), (block[2], block[1]), (block[0], block[3]), (block[2], block[3])]
        .into_iter()
        .flat_map(|(u, v)| [(u, v, lo), (u, v, hi)])
    {
        let Some(q) = src.project_camera_point(*src_from_dst * cam.unproject(Pixel::new(u, v), z)) else {
            return false;
        };
        (u0, v0, u1, v1) = (u0.min(q.u), v0.min(q.v), u1.max(q.u), v1.max(q.v));
    }
    let margin = 1.0;
    let finite = u0.is_finite() && v0.is_finite() && u1.is_finite() && v1.is_finite();
    finite && (u1 < -margin || v1 < -margin || u0 > w + margin || v0 > h + margin)
}

/// The source pixel centre (with its depth) that the target-camera point `x` lands in, when it
/// lands inside the image, on a static pixel with depth.
fn source_pixel(
    v: &StaticView,
    src_from_dst: &Rigid3<OpenCvCamera, OpenCvCamera>,
    x: Point3<OpenCvCamera>,
) -> Option<(Pixel, f64)> {
    let cam = &v.raw.cam;
    let q = cam.project_camera_point(*src_from_dst * x).filter(|q| cam.contains(*q))?;
    let (qc, qr) = (q.u as usize, q.v as usize);
    let depth = &v.raw.depth;
    if qc >= depth.width || qr >= depth.height || v.removed.get(qc, qr) != 0 {
        return None;
    }
    let d = f64::from(depth.get(qc, qr));
    (d > 0.0).then(|| (Pixel::new(qc as f64 + 0.5, qr as f64 + 0.5), d))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ringaug_geometry::{DMat3, DVec3, PinholeIntrinsics};

    fn camera(yaw: f64, at: DVec3) -> PinholeCamera {
        // OpenCV axes (x right, y down, z forward) turned about the vehicle z axis.
        let base = DMat3::from_cols(
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, 0.0),
        );
        PinholeCamera {
            intrinsics: PinholeIntrinsics { f_x_px: 400.0, f_y_px: 400.0, c_x_px: 320.0, c_y_px: 200.0 },
            width_px: 640,
            height_px: 400,
            vehicle_from_camera: Rigid3::from_parts(DMat3::from_rotation_z(yaw) * base, at),
        }
    }

    #[test]
    fn a_source_is_skipped_only_where_no_point_of_the_block_reaches_it() {
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let cam = camera(0.0, DVec3::new(1.5, 0.0, 2.0));
        let (mut skipped, mut kept) = (0, 0);
        for _ in 0..400 {
            let src = camera(
                (next() * 2.0 - 1.0) * std::f64::consts::PI,
                DVec3::new(next() * 6.0 - 3.0, next() * 2.0 - 1.0, 2.0),
            );
            let src_from_dst = src.camera_from_vehicle() * cam.vehicle_from_camera;
            let (u0, v0) = (next() * 620.0, next() * 380.0);
            let block = [u0, v0, u0 + 15.0, v0 + 15.0];
            let lo = 0.5 + next() * 30.0;
            let hi = lo + next() * 60.0;
            if !misses(&cam, &src, &src_from_dst, block, lo, hi) {
                kept += 1;
                continue;
            }
            skipped += 1;
            for _ in 0..300 {
                let p = Pixel::new(block[0] + next() * 15.0, block[1] + next() * 15.0);
                let z = lo + (hi - lo) * next();
                let q = src.project_camera_point(src_from_dst * cam.unproject(p, z));
                assert!(q.is_none_or(|q| !src.contains(q)), "a skipped source sees {p:?} at {z} m: {q:?}");
            }
        }
        assert!(skipped > 50 && kept > 50, "{skipped} skipped, {kept} kept");
    }
}
