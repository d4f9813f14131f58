//! Object masks per camera: the LiDAR points inside each labelled box say the object is seen;
//! the mask is every pixel inside the box's projection whose dense-depth point lies inside the
//! (slightly grown) box and above its ground clearance. A pixel claimed by two boxes goes to the
//! nearer one.

use crate::grid::Grid;
use ringaug_geometry::{Box3, PinholeCamera, Pixel, Point3, Vehicle};

/// The image rectangle [u0, u1) × [v0, v1) covered by a box's projection, or `None` when the box
/// is entirely behind the camera or outside the image.
pub fn projected_rect(cam: &PinholeCamera, b: &Box3) -> Option<(usize, usize, usize, usize)> {
    let cfv = cam.camera_from_vehicle();
    let corners: Vec<_> = b.corners().iter().map(|c| cfv * *c).collect();
    if corners.iter().all(|c| c.z() <= 0.1) {
        return None;
    }
    // Corners behind the camera make the projection unbounded: use the whole width/height.
    let (w, h) = (f64::from(cam.width_px), f64::from(cam.height_px));
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in &corners {
        if c.z() <= 0.1 {
            (u0, v0, u1, v1) = (0.0, 0.0, w, h);
            break;
        }
        let Some(p) = cam.project_camera_point(*c) else { continue };
        (u0, v0, u1, v1) = (u0.min(p.u), v0.min(p.v), u1.max(p.u), v1.max(p.v));
    }
    let (u0, u1) = (u0.clamp(0.0, w), u1.clamp(0.0, w));
    let (v0, v1) = (v0.clamp(0.0, h), v1.clamp(0.0, h));
    (u1 > u0 && v1 > v0).then(|| (u0 as usize, v0 as usize, u1.ceil() as usize, v1.ceil() as usize))
}

/// Area (px²) of the projected box's bounding rectangle, unclipped and clipped to the image:
/// (A_box, A'_box). `None` if any corner is behind the camera.
pub fn projected_areas(cam: &PinholeCamera, b: &Box3) -> Option<(f64, f64)> {
    let cfv = cam.camera_from_vehicle();
    let (mut u0, mut v0, mut u1, mut v1) = (f64::MAX, f64::MAX, f64::MIN, f64::MIN);
    for c in b.corners() {
        let q = cfv * c;
        if q.z() <= 0.1 {
            return None;
        }
        let p = cam.project_camera_point(q)?;
        (u0, v0, u1, v1) = (u0.min(p.u), v0.min(p.v), u1.max(p.u), v1.max(p.v));
    }
    let full = (u1 - u0) * (v1 - v0);
    let (w, h) = (f64::from(cam.width_px), f64::from(cam.height_px));
    let clipped = (u1.min(w) - u0.max(0.0)).max(0.0) * (v1.min(h) - v0.max(0.0)).max(0.0);
    Some((full, clipped))
}

/// Instance masks of one camera: 0 = background, k = labels[k − 1]. `seeds[k]` is the number of
/// LiDAR points inside box k (objects without a LiDAR point get no mask).
pub fn object_masks(
    cam: &PinholeCamera,
    depth: &Grid<f32>,
    boxes: &[Box3],
    seeds: &[usize],
    margin_m: f64,
    ground_clearance_m: f64,
) -> Grid<u16> {
    let (w, h) = (depth.width, depth.height);
    let mut mask = Grid::<u16>::new(w, h);
    let mut best = Grid::<f32>::new(w, h);
    let vfc = cam.vehicle_from_camera;
    for (k, b) in boxes.iter().enumerate() {
        if seeds[k] == 0 {
            continue;
        }
        let Some((u0, v0, u1, v1)) = projected_rect(cam, b) else { continue };
        let box_from_vehicle = b.frame_from_box().inverse();
        let (hl, hw, hh) = (b.length / 2.0 + margin_m, b.width / 2.0 + margin_m, b.height / 2.0);
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        for r in v0..v1.min(h) {
            for c in u0..u1.min(w) {
                let d = depth.get(c, r);
                if d <= 0.0 {
                    continue;
                }
                let p_cam = cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), f64::from(d));
                let p: Point3<Vehicle> = vfc * p_cam;
                let q = box_from_vehicle * p;
                let inside = q.x().abs() <= hl
                    && q.y().abs() <= hw
                    && q.z() <= hh + margin_m
                    && q.z() >= -hh + ground_clearance_m;
                if !inside {
                    continue;
                }
                let dist = (p - b.center).norm() as f32;
                let cur = mask.get(c, r);
                if cur == 0 || dist < best.get(c, r) {
                    mask.set(c, r, id);
                    best.set(c, r, dist);
                }
            }
        }
    }
    mask
}

/// Colour-guided refinement of mask edges. Depth from LiDAR puts object boundaries only to within
/// a few pixels; inside each object's projected rectangle, pixels within `band` px of the mask
/// edge are re-decided by colour: each votes for the side (object or background) whose nearest
/// confident pixels, looking left, right, up and down beyond the band, are closer in colour.
pub fn refine_with_colour(
    mask: &mut Grid<u16>,
    image: &image::RgbImage,
    cam: &PinholeCamera,
    boxes: &[Box3],
    band: usize,
) {
    let (w, h) = (mask.width, mask.height);
    let snapshot = mask.clone();
    let colour = |c: usize, r: usize| image.get_pixel(c as u32, r as u32).0;
    let dist2 =
        |a: [u8; 3], b: [u8; 3]| (0..3).map(|k| (i32::from(a[k]) - i32::from(b[k])).pow(2)).sum::<i32>();
    let near_edge = |c: usize, r: usize, id: u16| {
        let inside = snapshot.get(c, r) == id;
        let (r0, r1) = (r.saturating_sub(band), (r + band).min(h - 1));
        let (c0, c1) = (c.saturating_sub(band), (c + band).min(w - 1));
        (r0..=r1).any(|rr| (c0..=c1).any(|cc| (snapshot.get(cc, rr) == id) != inside))
    };
    for (k, b) in boxes.iter().enumerate() {
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        if !snapshot.data.contains(&id) {
            continue;
        }
        let Some((u0, v0, u1, v1)) = projected_rect(cam, b) else { continue };
        let (u1, v1) = (u1.min(w), v1.min(h));
        for r in v0..v1 {
            for c in u0..u1 {
                let cur = snapshot.get(c, r);
                if (cur != 0 && cur != id) || !near_edge(c, r, id) {
                    continue;
                }
                let own = colour(c, r);
                let (mut best_obj, mut best_bg) = (i32::MAX, i32::MAX);
                for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                    let (mut cc, mut rr) = (c as i64, r as i64);
                    for step in 1..=(3 * band as i64) {
                        cc += dc;
                        rr += dr;
                        if cc < u0 as i64 || rr < v0 as i64 || cc >= u1 as i64 || rr >= v1 as i64 {
                            break;
                        }
                        let (ccu, rru) = (cc as usize, rr as usize);
                        if step <= band as i64 && near_edge(ccu, rru, id) {
                            continue;
                        }
                        let d = dist2(colour(ccu, rru), own);
                        if snapshot.get(ccu, rru) == id {
                            best_obj = best_obj.min(d);
                        } else if snapshot.get(ccu, rru) == 0 {
                            best_bg = best_bg.min(d);
                        }
                        break;
                    }
                }
                if best_obj == i32::MAX || best_bg == i32::MAX {
                    continue;
                }
                mask.set(c, r, if best_obj < best_bg { id } else { 0 });
            }
        }
    }
}

/// Waymo's camera segmentation classes that belong to each movable label class.
fn semantic_matches(class: ringaug_decode::ObjectClass, semantic: u16) -> bool {
    use ringaug_decode::ObjectClass::{Cyclist, Pedestrian, Vehicle};
    match class {
        // CAR, TRUCK, BUS, OTHER_LARGE_VEHICLE, TRAILER.
        Vehicle => matches!(semantic, 2..=5 | 8),
        // PEDESTRIAN.
        Pedestrian => semantic == 9,
        // BICYCLE, MOTORCYCLE, CYCLIST, MOTORCYCLIST: the labelled box holds rider and bike.
        Cyclist => matches!(semantic, 6 | 7 | 10 | 11),
        _ => false,
    }
}

/// Masks from Waymo's panoptic labels (rectified to the working camera; value = semantic ×
/// divisor + instance). Each box takes the instance segments of a matching semantic class that
/// lie mostly inside its projected rectangle; a segment shared by two boxes goes to the one that
/// covers more of it. Boxes without a segment keep `fallback`'s pixels.
pub fn panoptic_masks(
    cam: &PinholeCamera,
    panoptic: &[u16],
    divisor: u16,
    boxes: &[Box3],
    classes: &[ringaug_decode::ObjectClass],
    fallback: &Grid<u16>,
) -> Grid<u16> {
    let (w, h) = (fallback.width, fallback.height);
    let divisor = divisor.max(1);
    let mut totals: std::collections::BTreeMap<u16, usize> = std::collections::BTreeMap::new();
    for v in panoptic {
        if !v.is_multiple_of(divisor) {
            *totals.entry(*v).or_default() += 1;
        }
    }
    // For every segment, the box that covers most of it (and at least half of it).
    let mut owner: std::collections::BTreeMap<u16, (usize, usize)> = std::collections::BTreeMap::new();
    for (k, b) in boxes.iter().enumerate() {
        let Some((u0, v0, u1, v1)) = projected_rect(cam, b) else { continue };
        let mut inside: std::collections::BTreeMap<u16, usize> = std::collections::BTreeMap::new();
        for r in v0..v1.min(h) {
            for c in u0..u1.min(w) {
                let v = panoptic[r * w + c];
                if !v.is_multiple_of(divisor) && semantic_matches(classes[k], v / divisor) {
                    *inside.entry(v).or_default() += 1;
                }
            }
        }
        for (seg, n) in inside {
            if 2 * n >= totals[&seg] && owner.get(&seg).is_none_or(|(_, m)| n > *m) {
                owner.insert(seg, (k, n));
            }
        }
    }
    let mut mask = Grid::<u16>::new(w, h);
    let mut has_segment = vec![false; boxes.len()];
    for (i, v) in panoptic.iter().enumerate() {
        if let Some((k, _)) = owner.get(v) {
            mask.data[i] = u16::try_from(k + 1).unwrap_or(u16::MAX);
            has_segment[*k] = true;
        }
    }
    for (i, f) in fallback.data.iter().enumerate() {
        if *f != 0 && mask.data[i] == 0 && !has_segment[usize::from(*f) - 1] {
            mask.data[i] = *f;
        }
    }
    mask
}
