//! Object point models: masked pixels back-projected with their depth, edge depths rectified
//! with LiDAR anchors (paper eq. 1–2), fused across every camera that sees the object, stored in
//! the object's box frame (x along its length, z up, origin at the box centre) with a colour per
//! point.
//!
//! Rectification: pixels whose back-projected point falls outside the labelled box are outliers;
//! the outlier mask is dilated (the distorted band is wider than what leaves the box); each
//! outlier pixel takes the nearest (in the image) LiDAR point of the object as its anchor and the
//! depth `z_rect = (2 / (1 + e^(−z)) − 1) · s_anchor + z_anchor`, where `s_anchor` is the mean
//! |z_anchor − z_i| over the anchor's `n_nb` nearest LiDAR neighbours in 3D.
//!
//! What a renderer needs is kept with the points: each point's **footprint** (the side of its
//! source pixel in metres at its depth, `z / f`), and the **source-pixel grid connectivity** as
//! triangles (two per 2×2 quad of kept pixels of one camera, the diagonal chosen so that more
//! survive; a triangle whose vertices' depths differ by more than `max_depth_step` relative to
//! the nearest is a depth discontinuity and is dropped).

use crate::grid::{Grid, dilate_mask, rgb_at};
use crate::hash::IntMap;
use ringaug_core::CameraRgbd;
use ringaug_db::model::{ModelParams, ObjectModel, mesh_from_pixels};
use ringaug_geometry::{Box3, BoxFrame, Pixel, Point3, Vehicle};

/// For every pixel of a `w`-wide grid of `inside` flags, the index of the pixel it takes its
/// values from: itself, except inside pixels within `ring_px` of the outside (or of the grid's
/// border), which take the nearest interior pixel by 4-connected steps through the inside
/// (the first reached in scan order on ties). Ring pixels no interior pixel reaches, and
/// regions without an interior, keep themselves.
pub fn nearest_interior(inside: &Grid<u8>, ring_px: usize) -> Vec<u32> {
    let (w, h) = (inside.width, inside.height);
    let mut from: Vec<u32> = (0..(w * h) as u32).collect();
    if ring_px == 0 || w == 0 || h == 0 {
        return from;
    }
    let outside = Grid { width: w, height: h, data: inside.data.iter().map(|v| 1 - v).collect() };
    let near_edge = dilate_mask(&outside, ring_px);
    let mut queue = std::collections::VecDeque::new();
    let mut done = vec![false; w * h];
    for r in 0..h {
        for c in 0..w {
            let border = r < ring_px || c < ring_px || r + ring_px >= h || c + ring_px >= w;
            if inside.get(c, r) != 0 && near_edge.get(c, r) == 0 && !border {
                done[r * w + c] = true;
                queue.push_back((c, r));
            }
        }
    }
    while let Some((c, r)) = queue.pop_front() {
        let src = from[r * w + c];
        for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            let (nc, nr) = (c as i64 + dc, r as i64 + dr);
            if nc < 0 || nr < 0 || nc >= w as i64 || nr >= h as i64 {
                continue;
            }
            let k = nr as usize * w + nc as usize;
            if !done[k] && inside.data[k] != 0 {
                done[k] = true;
                from[k] = src;
                queue.push_back((nc as usize, nr as usize));
            }
        }
    }
    from
}

/// The pixels of object `id` with a known depth over `rect`, as a grid of flags.
fn inside_of(mask: &Grid<u16>, depth: &Grid<f32>, id: u16, rect: (usize, usize, usize, usize)) -> Grid<u8> {
    let (x0, y0, x1, y1) = rect;
    let (w, h) = (x1 - x0, y1 - y0);
    let mut inside = Grid::<u8>::new(w, h);
    for r in 0..h {
        for c in 0..w {
            let (i, d) = ((y0 + r) * mask.width + x0 + c, depth.data[(y0 + r) * depth.width + x0 + c]);
            inside.set(c, r, u8::from(mask.data[i] == id && d > 0.0));
        }
    }
    inside
}

/// Depths of object `id` over `rect` (row-major, 0 where not the object) with the outer
/// `ring_px` pixels of its mask replaced by the depth of the nearest interior pixel
/// ([`nearest_interior`]).
pub fn clean_edge_depth(
    mask: &Grid<u16>,
    depth: &Grid<f32>,
    id: u16,
    rect: (usize, usize, usize, usize),
    ring_px: usize,
) -> Vec<f32> {
    let (x0, y0, x1, _) = rect;
    let w = x1 - x0;
    let inside = inside_of(mask, depth, id, rect);
    nearest_interior(&inside, ring_px)
        .iter()
        .enumerate()
        .map(|(k, &src)| {
            if inside.data[k] == 0 {
                return 0.0;
            }
            let s = src as usize;
            depth.data[(y0 + s / w) * depth.width + x0 + s % w]
        })
        .collect()
}

/// One camera's contribution to an object.
pub struct CameraContribution<'a> {
    /// Index of the camera in Waymo's order (0 = FRONT).
    pub camera: u8,
    /// The rectified camera's image, dense depth and instance mask (its ids).
    pub view: &'a CameraRgbd,
    /// The rectangle [x0, x1) × [y0, y1) holding this object's mask pixels.
    pub rect: (usize, usize, usize, usize),
}

/// `s_anchor` of one LiDAR point: mean |z − z_i| over its `n_nb` nearest neighbours in 3D,
/// found through a voxel hash of the object's points.
struct AnchorScales<'a> {
    points: &'a [(Pixel, f64, Point3<Vehicle>)],
    voxels: IntMap<(i64, i64, i64), Vec<usize>>,
    voxel_m: f64,
    n_nb: usize,
    memo: Vec<Option<f64>>,
    /// (squared distance, z) of the candidates of the last [`Self::scale`], kept for the next.
    found: Vec<(f64, f64)>,
}

impl<'a> AnchorScales<'a> {
    fn new(points: &'a [(Pixel, f64, Point3<Vehicle>)], n_nb: usize) -> Self {
        let voxel_m = 0.25;
        let mut voxels: IntMap<(i64, i64, i64), Vec<usize>> = IntMap::default();
        for (i, (_, _, p)) in points.iter().enumerate() {
            voxels.entry(Self::key(p, voxel_m)).or_default().push(i);
        }
        Self { points, voxels, voxel_m, n_nb, memo: vec![None; points.len()], found: Vec::new() }
    }

    fn key(p: &Point3<Vehicle>, v: f64) -> (i64, i64, i64) {
        ((p.x() / v).floor() as i64, (p.y() / v).floor() as i64, (p.z() / v).floor() as i64)
    }

    fn scale(&mut self, i: usize) -> f64 {
        if let Some(s) = self.memo[i] {
            return s;
        }
        let (_, z, p) = self.points[i];
        let (kx, ky, kz) = Self::key(&p, self.voxel_m);
        // (squared distance, z) of the points in the cube of `reach` voxels around p, grown one
        // shell at a time until it holds enough neighbours (or covers 2 m).
        let found = &mut self.found;
        found.clear();
        for reach in 0..=8i64 {
            for dx in -reach..=reach {
                for dy in -reach..=reach {
                    for dz in -reach..=reach {
                        // Only the voxels of this shell: the inner ones were visited before.
                        if dx.abs().max(dy.abs()).max(dz.abs()) != reach {
                            continue;
                        }
                        if let Some(ids) = self.voxels.get(&(kx + dx, ky + dy, kz + dz)) {
                            for &j in ids {
                                if j != i {
                                    let (_, zj, q) = self.points[j];
                                    found.push(((q - p).norm_squared(), zj));
                                }
                            }
                        }
                    }
                }
            }
            if reach >= 1 && found.len() >= self.n_nb {
                break;
            }
        }
        let k = self.n_nb.min(found.len());
        if k > 0 && k < found.len() {
            found.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        }
        let s = if k == 0 {
            0.0
        } else {
            found[..k].iter().map(|(_, zj)| (z - zj).abs()).sum::<f64>() / k as f64
        };
        self.memo[i] = Some(s);
        s
    }
}

/// Build the model of object `id` (1-based mask value) with box `b` from every camera.
/// `lidar` holds the object's LiDAR points (inside its box) in the vehicle frame.
pub fn build_model(
    id: u16,
    b: &Box3,
    contributions: &[CameraContribution<'_>],
    lidar: &[Point3<Vehicle>],
    n_nb: usize,
    outlier_dilation_px: usize,
    mesh: &ModelParams,
) -> ObjectModel {
    let box_from_vehicle = b.frame_from_box().inverse();
    let (hl, hw, hh) = (b.length / 2.0, b.width / 2.0, b.height / 2.0);
    let inside = |q: &Point3<BoxFrame>| q.x().abs() <= hl && q.y().abs() <= hw && q.z().abs() <= hh;
    let mut model = ObjectModel::default();
    for cc in contributions {
        let cfv = cc.view.cam.camera_from_vehicle();
        let vfc = cc.view.cam.vehicle_from_camera;
        // The object's LiDAR points seen by this camera: anchors.
        let anchors: Vec<(Pixel, f64, Point3<Vehicle>)> = lidar
            .iter()
            .filter_map(|p| {
                let q = cfv * *p;
                let px = cc.view.cam.project_camera_point(q)?;
                cc.view.cam.contains(px).then_some((px, q.z(), *p))
            })
            .collect();
        let mut scales = AnchorScales::new(&anchors, n_nb);
        // Anchors bucketed by 8-px image cells for the nearest-anchor search.
        let mut buckets: IntMap<(i64, i64), Vec<usize>> = IntMap::default();
        for (i, (px, _, _)) in anchors.iter().enumerate() {
            buckets.entry(((px.u / 8.0) as i64, (px.v / 8.0) as i64)).or_default().push(i);
        }
        let nearest_anchor = |px: Pixel| -> Option<usize> {
            if anchors.is_empty() {
                return None;
            }
            let (bx, by) = ((px.u / 8.0) as i64, (px.v / 8.0) as i64);
            for reach in 0..64i64 {
                let mut best: Option<(f64, usize)> = None;
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        if dx.abs() != reach && dy.abs() != reach {
                            continue;
                        }
                        for &i in buckets.get(&(bx + dx, by + dy)).map(Vec::as_slice).unwrap_or(&[]) {
                            let a = anchors[i].0;
                            let d = (a.u - px.u).powi(2) + (a.v - px.v).powi(2);
                            if best.is_none_or(|(bd, _)| d < bd) {
                                best = Some((d, i));
                            }
                        }
                    }
                }
                // The first ring of 8-px cells holding an anchor gives the (near-)nearest one.
                if let Some((_, i)) = best {
                    return Some(i);
                }
            }
            None
        };
        // Outliers: masked pixels whose point leaves the box, dilated within the mask. The
        // outlier grid covers only the object's rectangle; each masked pixel's point in the box
        // frame is kept for the second pass.
        let box_from_camera = box_from_vehicle * vfc;
        let (x0, y0, x1, y1) = cc.rect;
        let (rw, rh) = (x1 - x0, y1 - y0);
        let mut outlier = Grid::<u8>::new(rw, rh);
        let mut masked: Vec<(usize, usize, f64, Point3<BoxFrame>)> = Vec::with_capacity(rw * rh);
        let mut any = false;
        let cleaned = clean_edge_depth(&cc.view.ids, &cc.view.depth, id, cc.rect, mesh.edge_clean_px);
        // Silhouette colours mix in the source's background: they take the colour of the
        // nearest interior pixel.
        let colour_from =
            nearest_interior(&inside_of(&cc.view.ids, &cc.view.depth, id, cc.rect), mesh.edge_colour_px);
        for r in y0..y1 {
            for c in x0..x1 {
                let d = f64::from(cleaned[(r - y0) * rw + (c - x0)]);
                if d <= 0.0 {
                    // Not this object, or unknown depth: no point for this pixel.
                    continue;
                }
                let q =
                    box_from_camera * cc.view.cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), d);
                if !inside(&q) {
                    outlier.set(c - x0, r - y0, 1);
                    any = true;
                }
                masked.push((c, r, d, q));
            }
        }
        if any && outlier_dilation_px > 0 {
            outlier = dilate_mask(&outlier, outlier_dilation_px);
        }
        let rgb = &cc.view.rgb;
        let width = cc.view.size().0;
        let f_px = cc.view.cam.intrinsics.f_x_px;
        for (c, r, z, mut q) in masked {
            let mut z_final = z;
            if any && outlier.get(c - x0, r - y0) != 0 {
                let px = Pixel::new(c as f64 + 0.5, r as f64 + 0.5);
                let nearest = nearest_anchor(px).map(|i| (anchors[i].1, scales.scale(i)));
                if let Some((z_anchor, s_anchor)) = nearest {
                    let z = (2.0 / (1.0 + (-z).exp()) - 1.0) * s_anchor + z_anchor;
                    model.rectified_pixels += 1;
                    q = box_from_camera * cc.view.cam.unproject(px, z);
                    z_final = z;
                }
            }
            // Points still far outside the box are noise, not object.
            if q.x().abs() > hl * 1.1 || q.y().abs() > hw * 1.1 || q.z().abs() > hh * 1.1 {
                continue;
            }
            model.pixels.push([u16::from(cc.camera), c.min(65535) as u16, r.min(65535) as u16]);
            model.points.push([q.x() as f32, q.y() as f32, q.z() as f32]);
            let src = colour_from[(r - y0) * rw + (c - x0)] as usize;
            model.colours.push(rgb_at(rgb, (y0 + src / rw) * width + x0 + src % rw));
            model.footprints_m.push((z_final / f_px) as f32);
        }
    }
    drop_flying_points(&mut model, mesh);
    model.triangles = mesh_from_pixels(&model.pixels, &model.footprints_m, mesh);
    model
}

/// Drop the points with no neighbour on their surface: of the 8 source-pixel neighbours in the
/// same camera, none is in the model at a depth within `max_depth_step`. Such a point sat on a
/// depth error (a silhouette pixel given the background's or a neighbour's depth) and would fly
/// off the object once it is seen from another place. Thin one-pixel structures keep their
/// points: their neighbours along the line are on the same surface.
pub fn drop_flying_points(model: &mut ObjectModel, params: &ModelParams) {
    let n = model.points.len();
    let index = ringaug_db::model::PixelIndex::new(&model.pixels);
    let keep: Vec<bool> = (0..n)
        .map(|i| {
            let [k, c, r] = model.pixels[i];
            let z = model.footprints_m[i];
            (-1i32..=1).any(|dr| {
                (-1i32..=1).any(|dc| {
                    if dr == 0 && dc == 0 {
                        return false;
                    }
                    let (nc, nr) = (i32::from(c) + dc, i32::from(r) + dr);
                    if nc < 0 || nr < 0 {
                        return false;
                    }
                    index.at(k, i32::from(nc as u16), i32::from(nr as u16)).is_some_and(|j| {
                        let zj = model.footprints_m[j];
                        (z - zj).abs() <= params.max_depth_step * z.min(zj)
                    })
                })
            })
        })
        .collect();
    let mut it = keep.iter();
    model.points.retain(|_| *it.next().unwrap_or(&true));
    let mut it = keep.iter();
    model.colours.retain(|_| *it.next().unwrap_or(&true));
    let mut it = keep.iter();
    model.footprints_m.retain(|_| *it.next().unwrap_or(&true));
    let mut it = keep.iter();
    model.pixels.retain(|_| *it.next().unwrap_or(&true));
}
