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

use crate::grid::{Grid, dilate_mask, rgb_at};
use crate::hash::IntMap;
use image::RgbImage;
use ringaug_geometry::{Box3, BoxFrame, PinholeCamera, Pixel, Point3, Vehicle};

/// A fused, textured object model.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObjectModel {
    /// Points in the box frame (m).
    pub points: Vec<[f32; 3]>,
    /// sRGB colour per point.
    pub colours: Vec<[u8; 3]>,
    /// Pixels rectified by eq. 1–2.
    pub rectified_pixels: usize,
}

/// One camera's contribution to an object.
pub struct CameraContribution<'a> {
    /// The rectified camera.
    pub cam: &'a PinholeCamera,
    /// Its image.
    pub image: &'a RgbImage,
    /// Its dense depth.
    pub depth: &'a Grid<f32>,
    /// Its instance mask.
    pub mask: &'a Grid<u16>,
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
}

impl<'a> AnchorScales<'a> {
    fn new(points: &'a [(Pixel, f64, Point3<Vehicle>)], n_nb: usize) -> Self {
        let voxel_m = 0.25;
        let mut voxels: IntMap<(i64, i64, i64), Vec<usize>> = IntMap::default();
        for (i, (_, _, p)) in points.iter().enumerate() {
            voxels.entry(Self::key(p, voxel_m)).or_default().push(i);
        }
        Self { points, voxels, voxel_m, n_nb, memo: vec![None; points.len()] }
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
        let mut found: Vec<(f64, f64)> = Vec::new();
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
        let nb: Vec<f64> = found.iter().take(k).map(|(_, zj)| (z - zj).abs()).collect();
        let s = if nb.is_empty() { 0.0 } else { nb.iter().sum::<f64>() / nb.len() as f64 };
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
) -> ObjectModel {
    let box_from_vehicle = b.frame_from_box().inverse();
    let (hl, hw, hh) = (b.length / 2.0, b.width / 2.0, b.height / 2.0);
    let inside = |q: &Point3<BoxFrame>| q.x().abs() <= hl && q.y().abs() <= hw && q.z().abs() <= hh;
    let mut model = ObjectModel::default();
    for cc in contributions {
        let cfv = cc.cam.camera_from_vehicle();
        let vfc = cc.cam.vehicle_from_camera;
        // The object's LiDAR points seen by this camera: anchors.
        let anchors: Vec<(Pixel, f64, Point3<Vehicle>)> = lidar
            .iter()
            .filter_map(|p| {
                let q = cfv * *p;
                let px = cc.cam.project_camera_point(q)?;
                cc.cam.contains(px).then_some((px, q.z(), *p))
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
        let mut masked: Vec<(usize, usize, f64, Point3<BoxFrame>)> = Vec::new();
        let mut any = false;
        for r in y0..y1 {
            let (mask_row, depth_row) =
                (&cc.mask.data[r * cc.mask.width..][..x1], &cc.depth.data[r * cc.depth.width..][..x1]);
            for c in x0..x1 {
                let d = f64::from(depth_row[c]);
                if mask_row[c] != id || d <= 0.0 {
                    // Not this object, or unknown depth: no point for this pixel.
                    continue;
                }
                let q = box_from_camera * cc.cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), d);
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
        let rgb = cc.image.as_raw();
        let width = cc.image.width() as usize;
        for (c, r, z, mut q) in masked {
            if any && outlier.get(c - x0, r - y0) != 0 {
                let px = Pixel::new(c as f64 + 0.5, r as f64 + 0.5);
                let nearest = nearest_anchor(px).map(|i| (anchors[i].1, scales.scale(i)));
                if let Some((z_anchor, s_anchor)) = nearest {
                    let z = (2.0 / (1.0 + (-z).exp()) - 1.0) * s_anchor + z_anchor;
                    model.rectified_pixels += 1;
                    q = box_from_camera * cc.cam.unproject(px, z);
                }
            }
            // Points still far outside the box are noise, not object.
            if q.x().abs() > hl * 1.1 || q.y().abs() > hw * 1.1 || q.z().abs() > hh * 1.1 {
                continue;
            }
            model.points.push([q.x() as f32, q.y() as f32, q.z() as f32]);
            model.colours.push(rgb_at(rgb, r * width + c));
        }
    }
    model
}
