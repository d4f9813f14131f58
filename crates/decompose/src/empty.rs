//! Empty scenes: the objects removed from each camera's image and depth.
//!
//! * Depth: what a removed object hid lies behind it, so no estimate may be nearer than where
//!   the pixel's ray leaves the object's box ([`box_exits`]). Inside the mask the estimate is the
//!   nearer of two candidates that respect that bound (paper eq. 3–4, bounded): the depth of the
//!   first pixel above the removed run that lies behind the boxes (so a silhouette's depth bleed
//!   or a nearer thing in front is skipped, never copied down; beyond 40 m only with a LiDAR
//!   return beside it), and the ground plane's depth; where neither does, the depth is left
//!   unknown (0), never guessed nearer.
//! * Image: each masked pixel is the weighted mean of the nearest known pixels in six
//!   directions: both ways along the street's image line through it, and left, right, up and
//!   down; by inverse distance and by how well the known pixel's depth agrees with the removed
//!   pixel's background depth (the road continues as road, a facade as facade); or taken from an
//!   imported inpainted image.

use crate::grid::Grid;
use image::RgbImage;
use ringaug_core::CameraRgbd;
use ringaug_geometry::{Box3, PinholeCamera, Pixel, Point3, Vehicle, slab_interval};

/// A removed object's box is shrunk by this much on every side before its exit bounds the
/// background (m): labels carry slack, and the ground under a box is its bottom face.
pub const EXIT_BOX_SHRINK_M: f64 = 0.1;

/// A box counts for a pixel when its ray enters it no farther than the surface the camera saw
/// there (by this share, plus [`EXIT_ENTRY_SLACK_M`]): the object is in front, not hidden.
const EXIT_ENTRY_SHARE: f64 = 0.05;
const EXIT_ENTRY_SLACK_M: f64 = 0.5;

/// Weight of the known pixels along the street line against those along the row and column.
const STREET_WEIGHT: f64 = 8.0;

/// Depth agreement of the inpainting's weights: a known pixel whose depth differs from the
/// removed pixel's background depth by this share weighs half.
const INPAINT_DEPTH_SHARE: f64 = 0.2;
/// Weight of a known pixel when exactly one of it and the removed pixel has a depth (sky next to
/// road, say).
const INPAINT_DEPTH_MISMATCH: f64 = 0.05;

/// Per pixel of `removed`, the depth (along the optical axis, m) at which its ray leaves the
/// last of the `boxes` (shrunk by [`EXIT_BOX_SHRINK_M`]) that it meets in front of the surface
/// `depth` saw there; 0 where it meets none. What the removed objects hid lies beyond it.
pub fn box_exits(cam: &PinholeCamera, boxes: &[Box3], depth: &Grid<f32>, removed: &Grid<u8>) -> Grid<f32> {
    let (w, h) = (depth.width, depth.height);
    let mut out = Grid::new(w, h);
    let origin = Point3::<Vehicle>::from_coords(cam.vehicle_from_camera.translation());
    let rot = cam.vehicle_from_camera.rotation();
    for b in boxes {
        let b = b.grown(-EXIT_BOX_SHRINK_M);
        let Some((u0, v0, u1, v1)) = crate::masks::projected_rect(cam, &b) else { continue };
        // The camera's centre and its rays in the box's frame (one transform per box).
        let box_from_vehicle = b.frame_from_box().inverse();
        let o = (box_from_vehicle * origin).coords;
        let half = [b.length / 2.0, b.width / 2.0, b.height / 2.0];
        for r in v0..v1.min(h) {
            for c in u0..u1.min(w) {
                if removed.get(c, r) == 0 {
                    continue;
                }
                let ray = rot * cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), 1.0).coords;
                let Some((enter, exit)) = slab_interval(o, box_from_vehicle.rotation() * ray, half) else {
                    continue;
                };
                let seen = f64::from(depth.get(c, r));
                if seen > 0.0 && enter > seen * (1.0 + EXIT_ENTRY_SHARE) + EXIT_ENTRY_SLACK_M {
                    continue;
                }
                if exit as f32 > out.get(c, r) {
                    out.set(c, r, exit as f32);
                }
            }
        }
    }
    out
}

/// Fill the pixels where `mask != 0` from their surroundings: each takes the weighted mean of
/// the nearest known pixels in six directions: both ways along the image line of the street
/// axis through it (the vehicle's x axis, through `cam`'s vanishing point: kerbs, lane lines,
/// sidewalk bands and facade rows run along it, in every camera of the ring), weighted
/// [`STREET_WEIGHT`], and left, right, up and down, weighted 1; by inverse distance and by the agreement of the known pixel's depth with the removed
/// pixel's (`depth`: known pixels' depth, removed pixels' background estimate; 0 unknown), so a
/// surface continues as itself.
pub fn inpaint(image: &RgbImage, mask: &Grid<u8>, depth: &Grid<f32>, cam: &PinholeCamera) -> RgbImage {
    let (w, h) = (image.width(), image.height());
    let out = inpaint_raw(image.as_raw(), mask, depth, cam);
    RgbImage::from_raw(w, h, out).unwrap_or_else(|| image.clone())
}

/// [`inpaint`] of a camera's own pixels: its image where `mask != 0` filled, guided by its depth.
pub fn inpaint_rgb(view: &CameraRgbd, mask: &Grid<u8>) -> Vec<u8> {
    inpaint_raw(&view.rgb, mask, &view.depth, &view.cam)
}

/// [`inpaint`] over a row-major sRGB8 buffer of `mask`'s size.
fn inpaint_raw(image: &[u8], mask: &Grid<u8>, depth: &Grid<f32>, cam: &PinholeCamera) -> Vec<u8> {
    let (w, h) = (mask.width, mask.height);
    let mut out = image.to_vec();
    if w == 0 || h == 0 || image.len() != w * h * 3 || depth.width != w || depth.height != h {
        return out;
    }
    let m = &mask.data;
    // The tables cover the removed pixels' rectangle grown by 2 px: the nearest known pixel of
    // a removed one in any direction lies within it (its border rows and columns are known, or
    // are the image's), so they are the whole image's answers. Row-major over the rectangle.
    let Some(rect) = masked_rect(mask) else { return out };
    let (x0, y0, x1, y1) = rect;
    let rw = x1 - x0;
    let local = |c: usize, r: usize| (r - y0) * rw + (c - x0);
    // Nearest known pixel above and below, from one pass each way.
    let none = u32::MAX;
    let n = rw * (y1 - y0);
    let (mut up, mut down) = (vec![none; n], vec![none; n]);
    let mut last = vec![none; rw];
    for r in y0..y1 {
        for c in x0..x1 {
            if m[r * w + c] == 0 {
                last[c - x0] = r as u32;
            } else {
                up[local(c, r)] = last[c - x0];
            }
        }
    }
    last.fill(none);
    for r in (y0..y1).rev() {
        for c in x0..x1 {
            if m[r * w + c] == 0 {
                last[c - x0] = r as u32;
            } else {
                down[local(c, r)] = last[c - x0];
            }
        }
    }
    // Nearest known pixel to the left and right.
    let (mut left, mut right) = (vec![none; n], vec![none; n]);
    for r in y0..y1 {
        let mut seen = none;
        for c in x0..x1 {
            if m[r * w + c] == 0 {
                seen = c as u32;
            } else {
                left[local(c, r)] = seen;
            }
        }
        seen = none;
        for c in (x0..x1).rev() {
            if m[r * w + c] == 0 {
                seen = c as u32;
            } else {
                right[local(c, r)] = seen;
            }
        }
    }
    let street = street_line(cam);
    let (toward, away) = street.nearest_known(mask, rect);
    let src = image;
    let dst: &mut [u8] = &mut out;
    for r in y0..y1 {
        for c in (x0..x1).filter(|&c| m[r * w + c] != 0) {
            let (i, l) = (r * w + c, local(c, r));
            let along = |j: u32| {
                (j != none).then(|| {
                    let (jc, jr) = ((j as usize % w) as f64, (j as usize / w) as f64);
                    (j as usize, (jc - c as f64).hypot(jr - r as f64), STREET_WEIGHT)
                })
            };
            let at_col =
                |k: u32| (k != none).then(|| (r * w + k as usize, c.abs_diff(k as usize) as f64, 1.0));
            let at_row =
                |k: u32| (k != none).then(|| (k as usize * w + c, r.abs_diff(k as usize) as f64, 1.0));
            let candidates = [
                along(toward[l]),
                along(away[l]),
                at_col(left[l]),
                at_col(right[l]),
                at_row(up[l]),
                at_row(down[l]),
            ];
            let mut sum = [0f64; 3];
            let mut wsum = 0.0;
            let dp = depth.data[i];
            for (k, (j, d, weight)) in candidates.into_iter().enumerate().filter_map(|(k, x)| Some((k, x?))) {
                // Along the street the surface recedes: a known pixel there agrees when it lies
                // on the street line through the removed pixel's background point.
                let expected =
                    if k < 2 && dp > 0.0 { street.depth_on_line(cam, (c, r), dp, j % w, j / w) } else { dp };
                let wgt = weight / d * depth_agreement(expected, depth.data[j]);
                for ch in 0..3 {
                    sum[ch] += wgt * f64::from(src[3 * j + ch]);
                }
                wsum += wgt;
            }
            if wsum > 0.0 {
                for ch in 0..3 {
                    dst[3 * i + ch] = (sum[ch] / wsum + 0.5).clamp(0.0, 255.0) as u8;
                }
            }
        }
    }
    out
}

/// A line across an image: origin (px), unit direction, and the span [t_in, t_out] (px along it)
/// inside a rectangle.
type ImageLine = ((f64, f64), (f64, f64), f64, f64);

/// The image of the street axis (the vehicle's x axis) in a camera: its vanishing point, or its
/// image direction when the axis is parallel to the image plane.
struct StreetLine {
    vanishing: Option<(f64, f64)>,
    parallel: (f64, f64),
    /// The street axis in the camera frame.
    axis: ringaug_geometry::DVec3,
}

impl StreetLine {
    /// Per pixel of `mask`'s rectangle `rect` of removed pixels ([`masked_rect`], row-major
    /// over it), for a removed one, the index (in the image) of the nearest pixel with
    /// `mask == 0` along its street line toward the vanishing point, and away from it;
    /// `u32::MAX` where the line leaves the image first. The street lines through the rectangle
    /// are marched once each within it, half a pixel at a step, a pencil of them spaced ≤ 0.7 px
    /// apart, so every pixel lies on one; a pixel takes the answer of the first line that
    /// reaches it.
    fn nearest_known(&self, mask: &Grid<u8>, rect: (usize, usize, usize, usize)) -> (Vec<u32>, Vec<u32>) {
        const UNSET: u32 = u32::MAX - 1;
        let w = mask.width;
        let (x0, y0, x1, y1) = rect;
        let rw = x1 - x0;
        let (mut forward, mut backward) = (vec![UNSET; rw * (y1 - y0)], vec![UNSET; rw * (y1 - y0)]);
        // The pixels a line passes, in order, each once (a step of half a pixel often stays in
        // the same pixel), as (index in the image, index in the rectangle); marched forward and
        // then backward over the same list. A line clipped to the rectangle can end on its
        // edge, in the column or row just outside (its right or bottom edge, or any edge by a
        // rounding of the clip): such a pixel is known, and the line passes two known columns
        // or rows of the border before any removed pixel, so leaving it out changes no answer.
        let mut passed: Vec<(usize, usize)> = Vec::new();
        let bounds = (x0 as f64, y0 as f64, x1 as f64, y1 as f64);
        for (o, d, t0, t1) in self.lines(bounds) {
            let steps = ((t1 - t0) / 0.5).ceil().max(0.0) as usize;
            passed.clear();
            for k in 0..=steps {
                let t = t0 + 0.5 * k as f64;
                let (u, v) = (o.0 + t * d.0, o.1 + t * d.1);
                // In the rectangle (so in the image): its bounds are whole pixels.
                if u >= bounds.0 && v >= bounds.1 && u < bounds.2 && v < bounds.3 {
                    let (uc, vr) = (u as usize, v as usize);
                    let j = vr * w + uc;
                    if passed.last().is_none_or(|p| p.0 != j) {
                        passed.push((j, (vr - y0) * rw + (uc - x0)));
                    }
                }
            }
            let mut last = u32::MAX;
            for &(j, l) in &passed {
                if mask.data[j] == 0 {
                    last = j as u32;
                } else if forward[l] == UNSET {
                    forward[l] = last;
                }
            }
            last = u32::MAX;
            for &(j, l) in passed.iter().rev() {
                if mask.data[j] == 0 {
                    last = j as u32;
                } else if backward[l] == UNSET {
                    backward[l] = last;
                }
            }
        }
        for v in forward.iter_mut().chain(backward.iter_mut()) {
            if *v == UNSET {
                *v = u32::MAX;
            }
        }
        // Lines from a vanishing point run away from it; parallel lines run along the axis's
        // image direction (toward its far end).
        if self.vanishing.is_some() { (forward, backward) } else { (backward, forward) }
    }

    /// The street lines across the rectangle `(x0, y0, x1, y1)` (px) as (origin, unit direction,
    /// t_in, t_out): from the vanishing point, a pencil spaced ≤ 0.7 px at the rectangle's
    /// farthest corner; parallel lines 0.7 px apart otherwise.
    fn lines(&self, (x0, y0, x1, y1): (f64, f64, f64, f64)) -> Vec<ImageLine> {
        let corners = [(x0, y0), (x1, y0), (x0, y1), (x1, y1)];
        let clip = |o: (f64, f64), d: (f64, f64)| {
            let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
            for (ok, dk, lo, hi) in [(o.0, d.0, x0, x1), (o.1, d.1, y0, y1)] {
                if dk.abs() < 1e-12 {
                    if ok < lo || ok > hi {
                        return None;
                    }
                    continue;
                }
                let (a, b) = ((lo - ok) / dk, (hi - ok) / dk);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
            (t0 < t1).then_some((t0, t1))
        };
        let mut out = Vec::new();
        match self.vanishing {
            Some(vp) => {
                let far = corners.iter().map(|c| (c.0 - vp.0).hypot(c.1 - vp.1)).fold(1.0, f64::max);
                let inside = vp.0 >= x0 && vp.1 >= y0 && vp.0 <= x1 && vp.1 <= y1;
                // The angles the rectangle spans around the vanishing point, relative to the
                // direction to its centre.
                let base = ((y0 + y1) / 2.0 - vp.1).atan2((x0 + x1) / 2.0 - vp.0);
                let (lo, hi) = if inside {
                    (-std::f64::consts::PI, std::f64::consts::PI)
                } else {
                    corners.iter().fold((0f64, 0f64), |(lo, hi), c| {
                        let a = ringaug_geometry::normalize_angle((c.1 - vp.1).atan2(c.0 - vp.0) - base);
                        (lo.min(a), hi.max(a))
                    })
                };
                let step = 0.7 / far;
                let n = ((hi - lo) / step).ceil() as usize;
                for k in 0..=n {
                    let a = base + lo + step * k as f64;
                    let d = (a.cos(), a.sin());
                    if let Some((t0, t1)) = clip(vp, d) {
                        out.push((vp, d, t0.max(0.0), t1));
                    }
                }
            }
            None => {
                let n = self.parallel.0.hypot(self.parallel.1).max(1e-12);
                let d = (self.parallel.0 / n, self.parallel.1 / n);
                let normal = (-d.1, d.0);
                let (lo, hi) = corners.iter().fold((f64::MAX, f64::MIN), |(lo, hi), c| {
                    let s = c.0 * normal.0 + c.1 * normal.1;
                    (lo.min(s), hi.max(s))
                });
                let count = ((hi - lo) / 0.7).ceil() as usize;
                for k in 0..=count {
                    let s = lo + 0.7 * k as f64;
                    let o = (s * normal.0, s * normal.1);
                    if let Some((t0, t1)) = clip(o, d) {
                        out.push((o, d, t0, t1));
                    }
                }
            }
        }
        out
    }

    /// The depth at pixel `q` of the street line through the point at depth `z` of pixel `p`
    /// (the point of `q`'s ray nearest that 3D line).
    fn depth_on_line(&self, cam: &PinholeCamera, p: (usize, usize), z: f32, qc: usize, qr: usize) -> f32 {
        let centre =
            |c: usize, r: usize| cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), 1.0).coords;
        let (x, ray, e) = (centre(p.0, p.1) * f64::from(z), centre(qc, qr), self.axis);
        // Minimise |s·ray − t·e − x|² over (s, t).
        let (a, b, cc) = (ray.dot(ray), ray.dot(e), e.dot(e));
        let det = a * cc - b * b;
        if det.abs() < 1e-12 {
            return z;
        }
        let s = (cc * ray.dot(x) - b * e.dot(x)) / det;
        if s > 0.0 { s as f32 } else { 0.0 }
    }
}

fn street_line(cam: &PinholeCamera) -> StreetLine {
    let d = cam.camera_from_vehicle().rotation() * ringaug_geometry::DVec3::X;
    let i = &cam.intrinsics;
    let (a, b) = (i.f_x_px * d.x + i.c_x_px * d.z, i.f_y_px * d.y + i.c_y_px * d.z);
    let vanishing = (d.z.abs() > 1e-6).then(|| (a / d.z, b / d.z));
    StreetLine { vanishing, parallel: (i.f_x_px * d.x, i.f_y_px * d.y), axis: d }
}

/// The rectangle [x0, x1) × [y0, y1) (px) holding the non-zero pixels of `mask`, grown by
/// 2 px and clamped to the image; `None` when there are none.
fn masked_rect(mask: &Grid<u8>) -> Option<(usize, usize, usize, usize)> {
    let (w, h) = (mask.width, mask.height);
    let (mut x0, mut y0, mut x1, mut y1) = (usize::MAX, usize::MAX, 0, 0);
    for r in 0..h {
        let row = &mask.data[r * w..(r + 1) * w];
        let (Some(a), Some(b)) = (row.iter().position(|v| *v != 0), row.iter().rposition(|v| *v != 0)) else {
            continue;
        };
        (x0, x1, y0, y1) = (x0.min(a), x1.max(b + 1), y0.min(r), y1.max(r + 1));
    }
    (x1 > x0).then(|| (x0.saturating_sub(2), y0.saturating_sub(2), (x1 + 2).min(w), (y1 + 2).min(h)))
}

/// How much a known pixel at depth `known` speaks for a removed pixel whose background lies at
/// `removed` (1 when they agree or neither is known).
fn depth_agreement(removed: f32, known: f32) -> f64 {
    match (removed > 0.0, known > 0.0) {
        (true, true) => {
            let rel = f64::from((known - removed).abs() / removed) / INPAINT_DEPTH_SHARE;
            1.0 / (1.0 + rel * rel)
        }
        (false, false) => 1.0,
        _ => INPAINT_DEPTH_MISMATCH,
    }
}

/// An estimate must lie beyond the box exit less this share (the exit is a bound, not a surface).
const EXIT_SLACK: f32 = 0.02;

/// Empty-scene depth: outside the mask the raw depth; inside, the nearer of the depth above the
/// removed run (eq. 3) and the ground plane's depth (eq. 4), each only where it lies beyond the
/// pixel's box exit (`exits`, [`box_exits`]); 0 (unknown) where neither does.
pub fn empty_depth(
    depth: &Grid<f32>,
    mask: &Grid<u8>,
    ground: &Grid<f32>,
    exits: &Grid<f32>,
    lidar: &Grid<f32>,
) -> Grid<f32> {
    let (w, h) = (depth.width, depth.height);
    let bound = |c: usize, r: usize| exits.get(c, r) * (1.0 - EXIT_SLACK);
    let mut out = depth.clone();
    for c in 0..w {
        let mut r = 0;
        while r < h {
            if mask.get(c, r) == 0 {
                r += 1;
                continue;
            }
            // A run of removed pixels in this column: its background is the first pixel above
            // it that lies behind the boxes at the run's top.
            let above =
                confirmed(background_above(depth, mask, c, r, bound(c, r)), lidar, mask, c, bound(c, r));
            while r < h && mask.get(c, r) != 0 {
                let b = bound(c, r);
                let valid = |v: f32| v > 0.0 && v >= b;
                let g = ground.get(c, r);
                let v = [above, g].into_iter().filter(|v| valid(*v)).fold(f32::INFINITY, f32::min);
                out.set(c, r, if v.is_finite() { v } else { 0.0 });
                r += 1;
            }
        }
    }
    out
}

/// Beyond this depth (m) the dense depth between LiDAR beams does not stand for a background
/// without a LiDAR return beside it (at range, completion spreads nearer surfaces over farther
/// ones that no beam reached).
const TRUSTED_COMPLETION_M: f32 = 40.0;
/// Half size of the window (px) around a far background in which LiDAR returns stand for it.
const LIDAR_CONFIRM_PX: usize = 3;

/// Beyond this depth (m) a background found above a removed object does not stand: the pixel
/// takes the ground plane's depth where that lies behind the boxes, else it is unknown, which
/// the sampler's occlusion test and the rig re-render take as at infinity. Behind an object the
/// street often goes on farther than the facade or crown the column above shows at 60–75 m, and
/// objects are placed within the freespace map (51.2 m): a background beyond this has nothing
/// to give them and can only be too near.
const FAR_BACKGROUND_M: f32 = 50.0;

/// The background `found` above column `c` (the row and dense depth found there, see
/// [`background_above`]), checked against the LiDAR: the farthest of it and the returns near it
/// that lie at `bound` or beyond (the dense depth spreads thin near things, trunks and poles,
/// over their sides), unknown beyond [`FAR_BACKGROUND_M`]; without such a return it stands only
/// within [`TRUSTED_COMPLETION_M`].
fn confirmed(found: Option<(usize, f32)>, lidar: &Grid<f32>, mask: &Grid<u8>, c: usize, bound: f32) -> f32 {
    let Some((k, d)) = found else { return 0.0 };
    let (w, h) = (lidar.width, lidar.height);
    let mut far = 0f32;
    for rr in k.saturating_sub(LIDAR_CONFIRM_PX)..(k + LIDAR_CONFIRM_PX + 1).min(h) {
        for cc in c.saturating_sub(LIDAR_CONFIRM_PX)..(c + LIDAR_CONFIRM_PX + 1).min(w) {
            let l = lidar.get(cc, rr);
            if mask.get(cc, rr) == 0 && l >= bound && l > far {
                far = l;
            }
        }
    }
    if far > 0.0 {
        let v = far.max(d);
        if v <= FAR_BACKGROUND_M { v } else { 0.0 }
    } else if d <= TRUSTED_COMPLETION_M {
        d
    } else {
        0.0
    }
}

/// Rows over which a depth is still climbing from an object's to its background's across a
/// silhouette (the dense depth's bleed): the background above a removed run is the farthest of
/// these above the first pixel behind the boxes.
const BLEED_ROWS: usize = 4;

/// The background depth above row `r` of column `c` (a removed pixel): from the first pixel
/// above that is not removed and lies at `bound` or beyond (passing over removed pixels and
/// nearer ones: a silhouette's bleed, a pole in front), the farthest of it and the
/// [`BLEED_ROWS`] pixels above it, with the row it was found at; `None` when the column reaches
/// the top or a pixel without depth (the sky) first.
fn background_above(
    depth: &Grid<f32>,
    mask: &Grid<u8>,
    c: usize,
    r: usize,
    bound: f32,
) -> Option<(usize, f32)> {
    for k in (0..r).rev() {
        if mask.get(c, k) != 0 {
            continue;
        }
        let d = depth.get(c, k);
        if d <= 0.0 {
            return None;
        }
        if d >= bound {
            let far = (k.saturating_sub(BLEED_ROWS)..k)
                .rev()
                .take_while(|&j| mask.get(c, j) == 0 && depth.get(c, j) > 0.0)
                .map(|j| depth.get(c, j))
                .fold(d, f32::max);
            return Some((k, far));
        }
    }
    None
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use ringaug_geometry::{DMat3, DVec3, OpenCvCamera, PinholeIntrinsics, Rigid3};

    /// A 200×120 pinhole at 2 m height looking along the vehicle's `yaw` (rad), level.
    fn camera(yaw: f64) -> PinholeCamera {
        let (s, c) = yaw.sin_cos();
        // Columns: the OpenCV axes (right, down, forward) in the vehicle frame.
        let rot = DMat3::from_cols(DVec3::new(s, -c, 0.0), DVec3::new(0.0, 0.0, -1.0), DVec3::new(c, s, 0.0));
        PinholeCamera {
            intrinsics: PinholeIntrinsics { f_x_px: 100.0, f_y_px: 100.0, c_x_px: 100.0, c_y_px: 60.0 },
            width_px: 200,
            height_px: 120,
            vehicle_from_camera: Rigid3::<Vehicle, OpenCvCamera>::from_parts(rot, DVec3::new(0.0, 0.0, 2.0)),
        }
    }

    fn boxed(x: f64, y: f64, l: f64, w: f64, h: f64) -> Box3 {
        Box3 { center: Point3::new(x, y, h / 2.0), length: l, width: w, height: h, heading: 0.0 }
    }

    #[test]
    fn box_exits_lie_at_the_far_side_of_boxes_in_front_only() {
        let cam = camera(0.0);
        let (w, h) = (200, 120);
        // A car 10 m ahead (its front at 8 m), and a box behind a wall at 20 m that the camera
        // does not see: everything removed, the depth the front face and the wall.
        let near = boxed(10.0, 0.0, 4.0, 2.0, 2.0);
        let hidden = boxed(30.0, 8.0, 4.0, 2.0, 2.0);
        let mut depth = Grid::new(w, h);
        let removed = Grid { width: w, height: h, data: vec![1u8; w * h] };
        for r in 0..h {
            for c in 0..w {
                depth.set(c, r, 20.0);
            }
        }
        let (u0, v0, u1, v1) = crate::masks::projected_rect(&cam, &near).unwrap();
        for r in v0..v1 {
            for c in u0..u1 {
                depth.set(c, r, 8.0);
            }
        }
        let exits = box_exits(&cam, &[near, hidden], &depth, &removed);
        // The centre pixel looks through the car's back face, 12 m less the shrink.
        let centre = exits.get(100, 62);
        assert!((f64::from(centre) - (12.0 - EXIT_BOX_SHRINK_M)).abs() < 0.05, "{centre}");
        // Beside the car, toward the hidden box only: no exit (the wall hides it).
        let (hu0, hv0, hu1, hv1) = crate::masks::projected_rect(&cam, &hidden).unwrap();
        assert!(hu1 <= u0 || hu0 >= u1, "the hidden box lies beside the car in the image");
        assert_eq!(exits.get((hu0 + hu1) / 2, (hv0 + hv1) / 2), 0.0);
        // Not removed: no exit.
        let kept = Grid { width: w, height: h, data: vec![0u8; w * h] };
        assert!(box_exits(&cam, &[near], &depth, &kept).data.iter().all(|v| *v == 0.0));
    }

    /// One column: `depth` top to bottom, the mask, the ground depth, the exits and the LiDAR.
    fn column(depth: &[f32], mask: &[u8], ground: &[f32], exits: &[f32], lidar: &[f32]) -> Vec<f32> {
        let g = |v: &[f32]| Grid { width: 1, height: v.len(), data: v.to_vec() };
        let m = Grid { width: 1, height: mask.len(), data: mask.to_vec() };
        empty_depth(&g(depth), &m, &g(ground), &g(exits), &g(lidar)).data
    }

    #[test]
    fn empty_depth_is_never_nearer_than_the_box_exit() {
        // Sky, a wall at 20 m, the object's bleed (9 m) just above the mask, the object (8 m).
        let depth = [0.0, 20.0, 20.0, 20.0, 20.0, 20.0, 9.0, 8.0, 8.0, 8.0, 8.0];
        let mask = [0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1];
        let ground = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 30.0, 15.0];
        let exits = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 12.0, 12.0, 12.0, 12.0];
        let lidar = [0.0, 0.0, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let out = column(&depth, &mask, &ground, &exits, &lidar);
        // The bleed is passed over; the wall above, or the ground where nearer.
        assert_eq!(&out[7..], &[20.0, 20.0, 20.0, 15.0]);
        assert_eq!(&out[..7], &depth[..7]);
        // Only the bleed between the mask and the sky: unknown where no ground is valid, never
        // the bleed; the ground where it lies beyond the exit.
        let depth = [0.0, 0.0, 9.0, 8.0, 8.0, 8.0];
        let mask = [0, 0, 0, 1, 1, 1];
        let ground = [0.0, 0.0, 0.0, 0.0, 10.0, 15.0];
        let exits = [0.0, 0.0, 0.0, 12.0, 12.0, 12.0];
        let out = column(&depth, &mask, &ground, &exits, &[0.0; 6]);
        assert_eq!(&out[3..], &[0.0, 0.0, 15.0]);
        for (v, e) in out.iter().zip(exits) {
            assert!(*v == 0.0 || *v >= e * (1.0 - EXIT_SLACK));
        }
    }

    #[test]
    fn a_far_background_stands_only_with_a_lidar_return_beside_it_and_within_fifty_metres() {
        // A facade at 45 m above the object: beyond the trusted completion range.
        let depth = [45.0, 45.0, 45.0, 45.0, 45.0, 45.0, 30.0, 30.0];
        let mask = [0, 0, 0, 0, 0, 0, 1, 1];
        let exits = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 32.0, 32.0];
        let none = [0.0; 8];
        assert_eq!(&column(&depth, &mask, &none, &exits, &none)[6..], &[0.0, 0.0]);
        // A return at 48 m near it: the farther stands.
        let lidar = [0.0, 0.0, 0.0, 48.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(&column(&depth, &mask, &none, &exits, &lidar)[6..], &[48.0, 48.0]);
        // One at 70 m: beyond FAR_BACKGROUND_M, unknown.
        let lidar = [0.0, 0.0, 0.0, 70.0, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(&column(&depth, &mask, &none, &exits, &lidar)[6..], &[0.0, 0.0]);
    }

    /// A level road seen by `cam`: the ground's depth per pixel, and a colour per band of 1.5 m
    /// across the street (bands run along the vehicle's x axis); sky above the horizon.
    fn striped_road(cam: &PinholeCamera) -> (RgbImage, Grid<f32>) {
        let (w, h) = (cam.width_px as usize, cam.height_px as usize);
        let mut image = RgbImage::new(w as u32, h as u32);
        let mut depth = Grid::new(w, h);
        let o = cam.vehicle_from_camera.translation();
        for r in 0..h {
            for c in 0..w {
                let ray = cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), 1.0).coords;
                let d = cam.vehicle_from_camera.rotation() * ray;
                let colour = if d.z < -1e-3 && -o.z / d.z < 80.0 {
                    let t = -o.z / d.z;
                    depth.set(c, r, t as f32);
                    let band = ((o.y + t * d.y) / 1.5).floor() as i64;
                    [[90, 90, 95], [200, 200, 190], [60, 120, 60]][band.rem_euclid(3) as usize]
                } else {
                    [150, 180, 220]
                };
                image.put_pixel(c as u32, r as u32, image::Rgb(colour));
            }
        }
        (image, depth)
    }

    #[test]
    fn inpainting_continues_the_bands_along_the_street_in_an_oblique_camera() {
        // A front-right camera: the street's bands cross its image at a slant.
        let cam = camera(-std::f64::consts::FRAC_PI_4);
        let (truth, depth) = striped_road(&cam);
        let (w, h) = (200, 120);
        let mut mask = Grid::new(w, h);
        for r in 75..105 {
            for c in 70..130 {
                mask.set(c, r, 1u8);
            }
        }
        let out = inpaint(&truth, &mask, &depth, &cam);
        let hole_mae = |img: &RgbImage| {
            let mut sum = 0.0;
            for r in 75..105 {
                for c in 70..130 {
                    let (a, b) = (img.get_pixel(c, r).0, truth.get_pixel(c, r).0);
                    sum += (0..3).map(|k| f64::from(a[k].abs_diff(b[k]))).sum::<f64>() / 3.0;
                }
            }
            sum / (30.0 * 60.0)
        };
        // The same hole filled as if the street ran along the image rows (a side camera's
        // street line): rows and columns only.
        let rows_only = inpaint(&truth, &mask, &depth, &camera(-std::f64::consts::FRAC_PI_2));
        let (ours, rows) = (hole_mae(&out), hole_mae(&rows_only));
        assert!(
            ours <= 0.5 * rows && ours <= 15.0,
            "colour MAE {ours:.1} along the street, {rows:.1} along the rows"
        );
        // Outside the mask nothing changes.
        for r in 0..h as u32 {
            for c in 0..w as u32 {
                if mask.get(c as usize, r as usize) == 0 {
                    assert_eq!(out.get_pixel(c, r), truth.get_pixel(c, r));
                }
            }
        }
    }
}
