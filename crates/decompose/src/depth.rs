//! Dense depth per camera from all LiDAR points: an IP-Basic-style classical completion adapted
//! to Waymo's beam spacing, then the ground plane below the horizon.
//!
//! 1. Project every LiDAR point into the rectified camera; keep the nearest per pixel.
//! 2. Invert (`max_depth − d`) so that grey dilation prefers the nearest surface at edges.
//! 3. Drop see-through returns (nearer returns on both sides: the LiDAR saw past an edge the
//!    camera sees), then fill the gaps between beams guided by the image: interpolate when the
//!    returns above and below (or left and right) agree, else take the one of closest colour.
//! 4. What is still empty takes, within a diamond sized to the beam spacing at the working
//!    resolution (TOP's rows land ≈ 4–5 px apart at 800 px wide), the known value of closest
//!    colour; then IP-Basic's nearest-surface fills, a 7×7 square and a square of
//!    `hole_fill_radius_px`. (Nearest-surface in the diamond too carried object depth a few
//!    pixels onto the background around every silhouette, and the masks with it.)
//! 5. No extrapolation to the top: above each column's first LiDAR pixel nothing is invented.
//! 6. Masked 3×3 median to remove outliers; re-invert.
//! 7. Pixels still empty whose ray meets the ground plane in front of the camera take the plane's
//!    depth (the road surface LiDAR did not reach).
//!
//! Depth is the OpenCV z (along the optical axis), in metres; 0 means unknown.

use crate::grid::{
    Grid, dilate_diamond, dilate_square, erode_diamond, fold_into, masked_median, min_f32, rgb_at, rgb_dist2,
};
use ringaug_decode::PointColumns;
use ringaug_freespace::GroundPlane;
use ringaug_geometry::{PinholeCamera, Pixel};

/// Sparse depth: the nearest LiDAR return per pixel (0 where none), for returns at least 0.5 m
/// in front of the camera.
pub fn sparse_depth(points: &PointColumns, cam: &PinholeCamera) -> Grid<f32> {
    const CHUNK: usize = 1024;
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let mut g = Grid::new(w, h);
    let t = cam.camera_from_vehicle();
    let (m, o) = (t.rotation(), t.translation());
    let row = |k: usize| [m.row(k).x as f32, m.row(k).y as f32, m.row(k).z as f32, o[k] as f32];
    let (rx, ry, rz) = (row(0), row(1), row(2));
    let i = &cam.intrinsics;
    let (fx, fy, cx, cy) = (i.f_x_px as f32, i.f_y_px as f32, i.c_x_px as f32, i.c_y_px as f32);
    let (wf, hf) = (w as f32, h as f32);
    // Per chunk: a vectorisable pass to pixel and depth, then the scalar nearest-per-pixel merge.
    let (mut cell, mut depth) = ([u32::MAX; CHUNK], [0f32; CHUNK]);
    let n = points.len();
    for start in (0..n).step_by(CHUNK) {
        let end = (start + CHUNK).min(n);
        let (xs, ys, zs) = (&points.x[start..end], &points.y[start..end], &points.z[start..end]);
        for (k, ((x, y), z)) in xs.iter().zip(ys).zip(zs).enumerate() {
            let qx = rx[0] * x + rx[1] * y + rx[2] * z + rx[3];
            let qy = ry[0] * x + ry[1] * y + ry[2] * z + ry[3];
            let qz = rz[0] * x + rz[1] * y + rz[2] * z + rz[3];
            let (u, v) = (fx * qx / qz + cx, fy * qy / qz + cy);
            let inside = qz >= 0.5 && u >= 0.0 && v >= 0.0 && u < wf && v < hf;
            cell[k] = if inside { v as u32 * w as u32 + u as u32 } else { u32::MAX };
            depth[k] = qz;
        }
        for (c, d) in cell[..end - start].iter().zip(&depth) {
            if *c != u32::MAX {
                let cur = &mut g.data[*c as usize];
                if *cur == 0.0 || *d < *cur {
                    *cur = *d;
                }
            }
        }
    }
    g
}

/// Left and right neighbours of a see-through return are looked for within this many rows (about
/// one beam row at the working resolution): a far return just above a near object's top edge
/// has nearer returns left and right *below* it, and is not see-through.
const SEE_THROUGH_SIDE_ROWS: usize = 2;

/// Remove see-through returns: a LiDAR point whose pixel has clearly nearer returns on both sides
/// (left and right within ±2 rows, or above and below, within the window) saw the background
/// through a gap the camera does not have (the sensors sit in different places), so it is
/// dropped.
pub fn remove_see_through(sparse: &Grid<f32>, radius_h: usize, radius_v: usize) -> Grid<f32> {
    let (w, h) = (sparse.width, sparse.height);
    let mut out = sparse.clone();
    if w == 0 || h == 0 {
        return out;
    }
    // "A nearer return in a part of the window" is "the smallest return there is below
    // 0.9·d − 0.3": minima over the four half-windows, from separable passes (unknown = ∞).
    let inf = f32::INFINITY;
    let pm: Vec<f32> = sparse.data.iter().map(|v| if *v > 0.0 { *v } else { inf }).collect();
    let (mut hl, mut hr) = (vec![inf; w * h], vec![inf; w * h]);
    for ((row, l), rr) in pm.chunks_exact(w).zip(hl.chunks_exact_mut(w)).zip(hr.chunks_exact_mut(w)) {
        for d in 1..=radius_h.min(w - 1) {
            fold_into(&mut l[d..], &row[..w - d], min_f32);
            fold_into(&mut rr[..w - d], &row[d..], min_f32);
        }
    }
    let full: Vec<f32> = pm.iter().zip(&hl).zip(&hr).map(|((p, l), r)| p.min(*l).min(*r)).collect();
    let (mut left, mut right, mut up, mut down) = (vec![inf; w], vec![inf; w], vec![inf; w], vec![inf; w]);
    for r in 0..h {
        let (r0, r1) = (r.saturating_sub(radius_v), (r + radius_v).min(h - 1));
        for v in [&mut left, &mut right, &mut up, &mut down] {
            v.fill(inf);
        }
        for rr in r0..=r1 {
            let span = rr * w..(rr + 1) * w;
            if rr.abs_diff(r) <= SEE_THROUGH_SIDE_ROWS {
                fold_into(&mut left, &hl[span.clone()], min_f32);
                fold_into(&mut right, &hr[span.clone()], min_f32);
            }
            if rr < r {
                fold_into(&mut up, &full[span], min_f32);
            } else if rr > r {
                fold_into(&mut down, &full[span], min_f32);
            }
        }
        for c in 0..w {
            let d = sparse.data[r * w + c];
            if d <= 0.0 {
                continue;
            }
            let t = 0.9 * d - 0.3;
            if (left[c] < t && right[c] < t) || (up[c] < t && down[c] < t) {
                out.data[r * w + c] = 0.0;
            }
        }
    }
    out
}

/// Settings of the completion.
#[derive(Clone, Copy, Debug)]
pub struct CompletionParams {
    /// Inversion depth (m).
    pub max_depth_m: f32,
    /// Diamond radius of the first dilation (px).
    pub dilation_radius_px: i32,
    /// Square radius of the large-hole fill (px).
    pub hole_fill_radius_px: usize,
}

/// Each empty pixel where `allowed` is set takes, of the values known before this pass within
/// a diamond of `radius` (|dx| + |dy| ≤ radius), the one whose pixel is closest in colour: the
/// squared RGB distance plus 4 per pixel of distance, the weighing of [`guided_fill`]. IP-Basic's
/// nearest-surface rule here would carry foreground depth across silhouettes onto the
/// background (which then joins the foreground object's mask).
///
/// `g` holds inverted depth (`max_depth − d`, 0 = unknown). Where the known values of the window
/// agree (depths within 2%) there is no edge to get wrong and the nearest surface is taken
/// directly; only pixels at depth edges search by colour.
fn guided_window_fill(
    g: &mut Grid<f32>,
    allowed: &Grid<u8>,
    image: &image::RgbImage,
    radius: usize,
    max_depth: f32,
) {
    let (w, h) = (g.width, g.height);
    let before = g.data.clone();
    let nearest = dilate_diamond(g, radius);
    let known = Grid {
        width: w,
        height: h,
        data: g.data.iter().map(|v| if *v > 0.0 { *v } else { f32::INFINITY }).collect(),
    };
    let farthest = erode_diamond(&known, radius);
    let rgb = image.as_raw();
    let r = radius as i64;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if before[i] != 0.0 || allowed.data[i] == 0 || nearest.data[i] <= 0.0 {
                continue;
            }
            // Inverted: the window's depths run from max_depth − nearest to max_depth − farthest.
            let (hi, lo) = (nearest.data[i], farthest.data[i]);
            if hi - lo < 0.02 * (max_depth - hi) {
                g.data[i] = hi;
                continue;
            }
            let own = rgb_at(rgb, i);
            let mut best = (i32::MAX, 0.0f32);
            for dy in -r..=r {
                let yy = y as i64 + dy;
                if yy < 0 || yy >= h as i64 {
                    continue;
                }
                let span = r - dy.abs();
                let (x0, x1) = ((x as i64 - span).max(0), (x as i64 + span).min(w as i64 - 1));
                for xx in x0..=x1 {
                    let j = yy as usize * w + xx as usize;
                    let v = before[j];
                    if v <= 0.0 {
                        continue;
                    }
                    let steps = (dy.abs() + (xx - x as i64).abs()) as i32;
                    let cost = rgb_dist2(rgb_at(rgb, j), own) + 4 * steps;
                    if cost < best.0 {
                        best = (cost, v);
                    }
                }
            }
            if best.0 < i32::MAX {
                g.data[i] = best.1;
            }
        }
    }
}

fn fill_empty(g: &mut Grid<f32>, from: &Grid<f32>, allowed: Option<&Grid<u8>>) {
    for i in 0..g.data.len() {
        if g.data[i] == 0.0 && allowed.is_none_or(|m| m.data[i] != 0) {
            g.data[i] = from.data[i];
        }
    }
}

/// Fill the gaps between LiDAR returns, guided by the image. For an empty pixel, the nearest
/// return above, below, left and right (within `radius` px) are candidates. When the two
/// vertical (or horizontal) neighbours agree within 10%, the pixel interpolates them linearly;
/// otherwise it is at an edge and takes the candidate whose colour is closest to its own. Only
/// pixels where `allowed` is set (all when `None`) are filled.
pub fn guided_fill(
    sparse: &Grid<f32>,
    image: &image::RgbImage,
    radius: usize,
    allowed: Option<&Grid<u8>>,
) -> Grid<f32> {
    let (w, h) = (sparse.width, sparse.height);
    let mut out = sparse.clone();
    if w == 0 || h == 0 {
        return out;
    }
    let radius = radius.min(usize::from(u16::MAX) - 1);
    let s = &sparse.data;
    let rgb = image.as_raw();
    let colour = |i: usize| rgb_at(rgb, i);
    // Distance (px, ≤ radius; 0 = none) to the nearest return below each pixel, bottom-up; the
    // one above is carried row by row, left and right are scanned per row.
    let step = |next_valid: bool, next: u16| {
        if next_valid {
            1
        } else if next > 0 && usize::from(next) < radius {
            next + 1
        } else {
            0
        }
    };
    let mut down = vec![0u16; w * h];
    for r in (0..h - 1).rev() {
        for c in 0..w {
            down[r * w + c] = step(s[(r + 1) * w + c] > 0.0, down[(r + 1) * w + c]);
        }
    }
    let mut up = vec![0u16; w];
    let (mut left, mut right) = (vec![0u16; w], vec![0u16; w]);
    for r in 0..h {
        if r > 0 {
            for (c, u) in up.iter_mut().enumerate() {
                *u = step(s[(r - 1) * w + c] > 0.0, *u);
            }
        }
        let row = &s[r * w..(r + 1) * w];
        left[0] = 0;
        for c in 1..w {
            left[c] = step(row[c - 1] > 0.0, left[c - 1]);
        }
        right[w - 1] = 0;
        for c in (0..w - 1).rev() {
            right[c] = step(row[c + 1] > 0.0, right[c + 1]);
        }
        for c in 0..w {
            let i = r * w + c;
            if s[i] > 0.0 || allowed.is_some_and(|a| a.data[i] == 0) {
                continue;
            }
            let at = |k: u16, di: isize| (k > 0).then(|| (i.wrapping_add_signed(di * k as isize), k));
            let (wi, k_up, k_dn) = (w as isize, up[c], down[i]);
            let cand = [at(k_up, -wi), at(k_dn, wi), at(left[c], -1), at(right[c], 1)];
            let interp = |a: Option<(usize, u16)>, b: Option<(usize, u16)>| {
                let ((ai, ak), (bi, bk)) = (a?, b?);
                let (da, db) = (s[ai], s[bi]);
                ((da - db).abs() < 0.1 * da.min(db))
                    .then(|| (da * f32::from(bk) + db * f32::from(ak)) / f32::from(ak + bk))
            };
            if let Some(v) = interp(cand[0], cand[1]).or_else(|| interp(cand[2], cand[3])) {
                out.data[i] = v;
                continue;
            }
            let own = colour(i);
            let best = cand
                .into_iter()
                .flatten()
                .min_by_key(|(j, k)| rgb_dist2(colour(*j), own) + i32::from(*k) * 4);
            if let Some((j, _)) = best {
                out.data[i] = s[j];
            }
        }
    }
    out
}

/// Half width of the column window that finds the top of the LiDAR coverage.
const TOP_MASK_HALF_WIDTH_PX: usize = 6;

/// Complete a sparse depth map (see the module docs). `image` guides the gap fill; `ground`
/// (the plane's depth per pixel, [`ground_depth`]) fills the road below the horizon.
pub fn complete(
    sparse: &Grid<f32>,
    image: &image::RgbImage,
    ground: Option<&Grid<f32>>,
    p: &CompletionParams,
) -> Grid<f32> {
    let (w, h) = (sparse.width, sparse.height);
    // Top mask: rows above the first return near each column (±TOP_MASK_HALF_WIDTH_PX, since
    // beams land a few pixels apart) stay unknown.
    let first: Vec<Option<usize>> = (0..w).map(|c| (0..h).find(|&r| sparse.get(c, r) > 0.0)).collect();
    let mut below_top = Grid::<u8>::new(w, h);
    for c in 0..w {
        let (c0, c1) = (c.saturating_sub(TOP_MASK_HALF_WIDTH_PX), (c + TOP_MASK_HALF_WIDTH_PX).min(w - 1));
        if let Some(top) = first[c0..=c1].iter().flatten().min() {
            for r in *top..h {
                below_top.set(c, r, 1);
            }
        }
    }
    let sparse = &remove_see_through(sparse, 3, 6);
    let filled = guided_fill(sparse, image, 2 * p.dilation_radius_px as usize + 2, Some(&below_top));
    let mut g = filled;
    for v in &mut g.data {
        if *v > 0.1 {
            *v = (p.max_depth_m - *v).max(0.01);
        } else {
            *v = 0.0;
        }
    }
    // What is left: the diamond (beam spacing) guided by colour, then IP-Basic's nearest-surface
    // fills (max of the inverted depth), 7×7, then the large square. They visit only the still-empty pixels below
    // the top of the coverage, and never overwrite a measured or guided value.
    let mut d = g;
    guided_window_fill(&mut d, &below_top, image, p.dilation_radius_px.max(0) as usize, p.max_depth_m);
    let square = dilate_square(&d, 3);
    fill_empty(&mut d, &square, Some(&below_top));
    let large = dilate_square(&d, p.hole_fill_radius_px);
    fill_empty(&mut d, &large, Some(&below_top));
    for i in 0..d.data.len() {
        if below_top.data[i] == 0 {
            d.data[i] = 0.0;
        }
    }
    let mut d = masked_median(&d, 1);
    for v in &mut d.data {
        if *v > 0.0 {
            *v = p.max_depth_m - *v;
        }
    }
    if let Some(ground) = ground {
        // Only inside the LiDAR coverage: above it the ray may meet a wall before the ground.
        fill_empty(&mut d, ground, Some(&below_top));
    }
    d
}

/// Depth of the ground plane seen through every pixel (0 where the ray does not meet it in front
/// of the camera or meets it beyond `max_depth`).
pub fn ground_depth(cam: &PinholeCamera, plane: &GroundPlane, max_depth: f32) -> Grid<f32> {
    let (w, h) = (cam.width_px as usize, cam.height_px as usize);
    let mut g = Grid::new(w, h);
    let [a, b, c, dd] = plane.to_array();
    let n = glam::DVec3::new(a, b, c);
    let vehicle_from_camera = cam.vehicle_from_camera;
    let o = vehicle_from_camera.translation();
    let rot = vehicle_from_camera.rotation();
    for r in 0..h {
        for col in 0..w {
            let ray_cam = cam.unproject(Pixel::new(col as f64 + 0.5, r as f64 + 0.5), 1.0).coords;
            let dir = rot * ray_cam;
            let denom = n.dot(dir);
            if denom.abs() < 1e-9 {
                continue;
            }
            let t = -(n.dot(o) + dd) / denom;
            if t > 0.0 && (t as f32) < max_depth {
                g.set(col, r, t as f32);
            }
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{lcg, random_image};

    /// The direct definition of [`remove_see_through`].
    fn naive_see_through(sparse: &Grid<f32>, radius_h: usize, radius_v: usize) -> Grid<f32> {
        let (w, h) = (sparse.width, sparse.height);
        let mut out = sparse.clone();
        let nearer = |d: f32, v: f32| v > 0.0 && v < 0.9 * d - 0.3;
        for r in 0..h {
            for c in 0..w {
                let d = sparse.get(c, r);
                if d <= 0.0 {
                    continue;
                }
                let (r0, r1) = (r.saturating_sub(radius_v), (r + radius_v).min(h - 1));
                let (c0, c1) = (c.saturating_sub(radius_h), (c + radius_h).min(w - 1));
                let (mut left, mut right, mut up, mut down) = (false, false, false, false);
                for rr in r0..=r1 {
                    for cc in c0..=c1 {
                        if nearer(d, sparse.get(cc, rr)) {
                            let side = rr.abs_diff(r) <= SEE_THROUGH_SIDE_ROWS;
                            left |= side && cc < c;
                            right |= side && cc > c;
                            up |= rr < r;
                            down |= rr > r;
                        }
                    }
                }
                if (left && right) || (up && down) {
                    out.set(c, r, 0.0);
                }
            }
        }
        out
    }

    #[test]
    fn see_through_equals_its_definition() {
        let mut next = lcg(5);
        for (w, h) in [(61, 47), (1, 30), (30, 1), (7, 7)] {
            let data = (0..w * h)
                .map(|_| if next().is_multiple_of(4) { 1.0 + (next() % 400) as f32 * 0.1 } else { 0.0 })
                .collect();
            let sparse = Grid { width: w, height: h, data };
            for (rh, rv) in [(3, 6), (1, 1), (0, 2), (4, 0)] {
                assert_eq!(
                    remove_see_through(&sparse, rh, rv),
                    naive_see_through(&sparse, rh, rv),
                    "{w}×{h}"
                );
            }
        }
    }

    /// The direct definition of [`guided_fill`]: search each direction pixel by pixel.
    fn naive_guided_fill(sparse: &Grid<f32>, image: &image::RgbImage, radius: usize) -> Grid<f32> {
        let (w, h) = (sparse.width, sparse.height);
        let mut out = sparse.clone();
        let colour = |c: usize, r: usize| image.get_pixel(c as u32, r as u32).0;
        let dist2 =
            |a: [u8; 3], b: [u8; 3]| (0..3).map(|k| (i32::from(a[k]) - i32::from(b[k])).pow(2)).sum::<i32>();
        for r in 0..h {
            for c in 0..w {
                if sparse.get(c, r) > 0.0 {
                    continue;
                }
                let up = (1..=radius.min(r)).find(|k| sparse.get(c, r - k) > 0.0).map(|k| (c, r - k, k));
                let down =
                    (1..=radius.min(h - 1 - r)).find(|k| sparse.get(c, r + k) > 0.0).map(|k| (c, r + k, k));
                let left = (1..=radius.min(c)).find(|k| sparse.get(c - k, r) > 0.0).map(|k| (c - k, r, k));
                let right =
                    (1..=radius.min(w - 1 - c)).find(|k| sparse.get(c + k, r) > 0.0).map(|k| (c + k, r, k));
                let interp = |a: Option<(usize, usize, usize)>, b: Option<(usize, usize, usize)>| {
                    let ((ac, ar, ak), (bc, br, bk)) = (a?, b?);
                    let (da, db) = (sparse.get(ac, ar), sparse.get(bc, br));
                    ((da - db).abs() < 0.1 * da.min(db))
                        .then(|| (da * bk as f32 + db * ak as f32) / (ak + bk) as f32)
                };
                if let Some(v) = interp(up, down).or_else(|| interp(left, right)) {
                    out.set(c, r, v);
                    continue;
                }
                let own = colour(c, r);
                let best = [up, down, left, right]
                    .into_iter()
                    .flatten()
                    .min_by_key(|(cc, rr, k)| dist2(colour(*cc, *rr), own) + (*k as i32) * 4);
                if let Some((cc, rr, _)) = best {
                    out.set(c, r, sparse.get(cc, rr));
                }
            }
        }
        out
    }

    #[test]
    fn window_fill_follows_colour_not_nearness() {
        // Left: a near red surface (inverted depth 40), right: a far blue one (10), an empty
        // band between whose colours say which side each pixel belongs to.
        let (w, h) = (12, 5);
        let image = image::RgbImage::from_fn(w as u32, h as u32, |x, _| {
            image::Rgb(if x < 6 { [200, 30, 30] } else { [30, 30, 200] })
        });
        let data = (0..w * h)
            .map(|i| match i % w {
                0..=3 => 40.0,
                8.. => 10.0,
                _ => 0.0,
            })
            .collect();
        let mut g = Grid { width: w, height: h, data };
        let allowed = Grid { width: w, height: h, data: vec![1u8; w * h] };
        guided_window_fill(&mut g, &allowed, &image, 3, 80.0);
        for r in 0..h {
            assert_eq!([g.get(4, r), g.get(5, r), g.get(6, r), g.get(7, r)], [40.0, 40.0, 10.0, 10.0]);
        }
        // Not allowed: left empty.
        let mut g2 = Grid { width: w, height: h, data: vec![0.0; w * h] };
        g2.set(0, 0, 5.0);
        guided_window_fill(&mut g2, &Grid { width: w, height: h, data: vec![0u8; w * h] }, &image, 3, 80.0);
        assert_eq!(g2.data.iter().filter(|v| **v > 0.0).count(), 1);
    }

    #[test]
    fn guided_fill_equals_its_definition() {
        let mut next = lcg(99);
        for (w, h) in [(53, 31), (1, 12), (9, 1), (20, 20)] {
            let data = (0..w * h)
                .map(|_| if next().is_multiple_of(7) { 5.0 + (next() % 100) as f32 * 0.1 } else { 0.0 })
                .collect();
            let sparse = Grid { width: w, height: h, data };
            let image = random_image(w, h, &mut next);
            for radius in [1, 3, 8] {
                assert_eq!(
                    guided_fill(&sparse, &image, radius, None),
                    naive_guided_fill(&sparse, &image, radius),
                    "{w}×{h} radius {radius}"
                );
            }
        }
    }
}
