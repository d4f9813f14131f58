//! Object masks per camera: the LiDAR points inside each labelled box say the object is seen;
//! the mask is every pixel inside the box's projection whose dense-depth point lies inside the
//! (slightly grown) box and above its ground clearance. A pixel claimed by two boxes goes to the
//! nearer one.

use crate::grid::{Grid, morph_square, rgb_at, rgb_dist2};
use ringaug_geometry::{Box3, PinholeCamera, Pixel};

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

/// The convex hull (counter-clockwise in image coordinates) of the box's projected corners, or
/// `None` when a corner is at or behind the camera plane.
pub fn projected_hull(cam: &PinholeCamera, b: &Box3) -> Option<Vec<(f64, f64)>> {
    let cfv = cam.camera_from_vehicle();
    let mut pts = Vec::with_capacity(8);
    for c in b.corners() {
        let p = cam.project_camera_point(cfv * c).filter(|_| (cfv * c).z() > 0.1)?;
        pts.push(ringaug_geometry::DVec2::new(p.u, p.v));
    }
    Some(ringaug_geometry::convex_hull(&pts).into_iter().map(|p| (p.x, p.y)).collect())
}

/// Whether (x, y) lies in the counter-clockwise convex polygon `hull` (or on its edge).
pub fn in_hull(hull: &[(f64, f64)], x: f64, y: f64) -> bool {
    hull_edges(hull).all(|(a, c)| (c.0 - a.0) * (y - a.1) - (c.1 - a.1) * (x - a.0) >= 0.0)
}

/// The edges (a, c) of a polygon, the last closing it.
fn hull_edges(hull: &[(f64, f64)]) -> impl Iterator<Item = (&(f64, f64), &(f64, f64))> {
    hull.iter().zip(hull.iter().cycle().skip(1))
}

/// [`in_hull`] along one image row: each edge's product that depends on the row only is made
/// once per row. The arithmetic is the same, so are the answers.
struct HullRow {
    /// Per edge (a, c): ((c.x − a.x)·(y − a.y), c.y − a.y, a.x).
    edges: Vec<(f64, f64, f64)>,
}

impl HullRow {
    fn new(hull: &[(f64, f64)], y: f64) -> Self {
        Self { edges: hull_edges(hull).map(|(a, c)| ((c.0 - a.0) * (y - a.1), c.1 - a.1, a.0)).collect() }
    }

    fn contains(&self, x: f64) -> bool {
        self.edges.iter().all(|&(along, rise, ax)| along - rise * (x - ax) >= 0.0)
    }
}

/// How much of an object nearer surfaces hide in one camera: over the pixels whose centre lies
/// in the convex hull of the box's projection (clipped to the image), the number whose depth is
/// nearer than the box's nearest corner by more than 0.3 m (and not the object's own), and the
/// number of pixels. `None` when a corner is behind the camera or nothing lands in the image.
pub fn hidden_pixels(
    cam: &PinholeCamera,
    depth: &Grid<f32>,
    mask: &Grid<u16>,
    id: u16,
    b: &Box3,
) -> Option<(usize, usize)> {
    let hull = projected_hull(cam, b)?;
    let cfv = cam.camera_from_vehicle();
    let near = b.corners().iter().map(|c| (cfv * *c).z()).fold(f64::INFINITY, f64::min);
    let (u0, v0, u1, v1) = projected_rect(cam, b)?;
    let (mut hidden, mut total) = (0usize, 0usize);
    for r in v0..v1.min(depth.height) {
        let row = HullRow::new(&hull, r as f64 + 0.5);
        for c in u0..u1.min(depth.width) {
            if !row.contains(c as f64 + 0.5) {
                continue;
            }
            total += 1;
            let d = f64::from(depth.get(c, r));
            if d > 0.0 && d < near - 0.3 && mask.get(c, r) != id {
                hidden += 1;
            }
        }
    }
    (total > 0).then_some((hidden, total))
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

/// The share of a box's surface that some camera sees in its image: 8 × 8 samples on each of
/// its six faces, each seen when it lies in front of a camera and projects inside its image. A
/// box across a seam is not truncated; one cut by the bottom of every image is.
pub fn ring_truncation(cams: &[&PinholeCamera], b: &Box3) -> f64 {
    const N: usize = 8;
    let pose = b.frame_from_box();
    let half = [b.length / 2.0, b.width / 2.0, b.height / 2.0];
    let cfv: Vec<_> = cams.iter().map(|c| c.camera_from_vehicle()).collect();
    let (mut seen, mut total) = (0usize, 0usize);
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            for i in 0..N {
                for j in 0..N {
                    let (a, c) =
                        ((i as f64 + 0.5) / N as f64 * 2.0 - 1.0, (j as f64 + 0.5) / N as f64 * 2.0 - 1.0);
                    let mut local = [0.0; 3];
                    local[axis] = sign * half[axis];
                    local[(axis + 1) % 3] = a * half[(axis + 1) % 3];
                    local[(axis + 2) % 3] = c * half[(axis + 2) % 3];
                    let p = pose
                        * ringaug_geometry::Point3::<ringaug_geometry::BoxFrame>::new(
                            local[0], local[1], local[2],
                        );
                    total += 1;
                    let visible = cams.iter().zip(&cfv).any(|(cam, t)| {
                        let q = *t * p;
                        q.z() > 0.1 && cam.project_camera_point(q).is_some_and(|px| cam.contains(px))
                    });
                    seen += usize::from(visible);
                }
            }
        }
    }
    seen as f64 / total as f64
}

/// Whether the point seen at a pixel with a given depth lies in a box grown by `margin_m` (on
/// its sides and top) and at least `ground_clearance_m` above its bottom: the membership test of
/// the masks.
struct InBox {
    box_from_camera: ringaug_geometry::Rigid3<ringaug_geometry::BoxFrame, ringaug_geometry::OpenCvCamera>,
    half: (f64, f64, f64),
    margin_m: f64,
    ground_clearance_m: f64,
}

impl InBox {
    fn new(cam: &PinholeCamera, b: &Box3, margin_m: f64, ground_clearance_m: f64) -> Self {
        Self {
            box_from_camera: b.frame_from_box().inverse() * cam.vehicle_from_camera,
            half: (b.length / 2.0 + margin_m, b.width / 2.0 + margin_m, b.height / 2.0),
            margin_m,
            ground_clearance_m,
        }
    }

    /// The test for pixel (c, r) at depth `d`, and the point in the box frame.
    fn test(
        &self,
        cam: &PinholeCamera,
        c: usize,
        r: usize,
        d: f32,
    ) -> (bool, ringaug_geometry::Point3<ringaug_geometry::BoxFrame>) {
        let q =
            self.box_from_camera * cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), f64::from(d));
        let (hl, hw, hh) = self.half;
        let inside = q.x().abs() <= hl
            && q.y().abs() <= hw
            && q.z() <= hh + self.margin_m
            && q.z() >= -hh + self.ground_clearance_m;
        (inside, q)
    }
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
    for (k, b) in boxes.iter().enumerate() {
        if seeds[k] == 0 {
            continue;
        }
        let Some((u0, v0, u1, v1)) = projected_rect(cam, b) else { continue };
        let in_box = InBox::new(cam, b, margin_m, ground_clearance_m);
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        for r in v0..v1.min(h) {
            let (u1, row) = (u1.min(w), r * w);
            for c in u0..u1 {
                let d = depth.data[row + c];
                if d <= 0.0 {
                    continue;
                }
                let (inside, q) = in_box.test(cam, c, r, d);
                if !inside {
                    continue;
                }
                // The distance to the box centre is the norm in the box frame.
                let dist = q.coords.length() as f32;
                if mask.data[row + c] == 0 || dist < best.data[row + c] {
                    mask.data[row + c] = id;
                    best.data[row + c] = dist;
                }
            }
        }
    }
    mask
}

/// The boxes (mask id k + 1 for `boxes[k]`) that own pixels of `mask`, with their projected
/// rectangles clipped to the image; boxes without pixels or off the image are skipped.
fn masked_boxes<'a>(
    mask: &'a Grid<u16>,
    cam: &'a PinholeCamera,
    boxes: &'a [Box3],
) -> impl Iterator<Item = (u16, &'a Box3, (usize, usize, usize, usize))> + 'a {
    let mut present = vec![false; usize::from(u16::MAX) + 1];
    for v in &mask.data {
        present[usize::from(*v)] = true;
    }
    boxes.iter().enumerate().filter_map(move |(k, b)| {
        let id = u16::try_from(k + 1).unwrap_or(u16::MAX);
        if !present[usize::from(id)] {
            return None;
        }
        let (u0, v0, u1, v1) = projected_rect(cam, b)?;
        let (u1, v1) = (u1.min(mask.width), v1.min(mask.height));
        (u1 > u0 && v1 > v0).then_some((id, b, (u0, v0, u1, v1)))
    })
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
    let w = mask.width;
    let snapshot = mask.clone();
    let rgb = image.as_raw();
    let colour = |c: usize, r: usize| rgb_at(rgb, r * w + c);
    for (id, _, (u0, v0, u1, v1)) in masked_boxes(&snapshot, cam, boxes) {
        let edge_band = EdgeBand::new(&snapshot, id, (u0, v0, u1, v1), band);
        for r in v0..v1 {
            for c in u0..u1 {
                let cur = snapshot.get(c, r);
                if (cur != 0 && cur != id) || !edge_band.contains(c, r) {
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
                        if step <= band as i64 && edge_band.contains(ccu, rru) {
                            continue;
                        }
                        let d = rgb_dist2(colour(ccu, rru), own);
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

/// A LiDAR return seen by the mask refinement: pixel column, row, the image colour there, and
/// whether it lies in the object's box.
type LidarSample = (i64, i64, [u8; 3], bool);

/// LiDAR-guided refinement of mask edges. Completed depth bleeds an object's depth a few
/// pixels onto the background (and the ground's onto its feet), so membership by depth alone is
/// wrong near silhouettes. The LiDAR returns themselves are not: each return near the object
/// is labelled *object* (it lies in the box) or *not* (it does not). Every pixel within `band`
/// px of the mask edge, inside the box's projected rectangle, goes to the side whose returns
/// within `radius` px look most like it: the smallest squared colour distance plus
/// `spatial_weight` × squared pixel distance. Pixels without returns of both sides nearby keep
/// their label; other objects' pixels are never taken.
#[allow(clippy::too_many_arguments)]
pub fn refine_with_lidar(
    mask: &mut Grid<u16>,
    image: &image::RgbImage,
    sparse: &Grid<f32>,
    cam: &PinholeCamera,
    boxes: &[Box3],
    band: usize,
    radius: usize,
    margin_m: f64,
    ground_clearance_m: f64,
) {
    const SPATIAL_WEIGHT: i64 = 6;
    let snapshot = mask.clone();
    let rgb = image.as_raw();
    for (id, b, (u0, v0, u1, v1)) in masked_boxes(&snapshot, cam, boxes) {
        let in_box = InBox::new(cam, b, margin_m, ground_clearance_m);
        let box_from_camera = in_box.box_from_camera;
        let (hl, hw, hh) = in_box.half;
        let returns = LabelledReturns::new(sparse, rgb, cam, &in_box, (u0, v0, u1, v1), radius);
        if returns.n_obj == 0 || returns.n_bg == 0 {
            continue;
        }
        let edge_band = EdgeBand::new(&snapshot, id, (u0, v0, u1, v1), band);
        // Rays that enter the box within its lowest FOOT_BAND_M see the object's feet or wheels,
        // or the ground under it; completed depth often gives them the ground's depth, so they
        // are candidates too.
        const FOOT_BAND_M: f64 = 0.5;
        let origin = box_from_camera.translation();
        // The foot band as a centred box: the camera moved to its centre.
        let foot_origin = origin - glam::DVec3::new(0.0, 0.0, -hh + FOOT_BAND_M / 2.0);
        let foot_half = [hl, hw, FOOT_BAND_M / 2.0];
        let low_ray = |c: usize, r: usize| -> bool {
            let d = box_from_camera.rotation()
                * cam.unproject(Pixel::new(c as f64 + 0.5, r as f64 + 0.5), 1.0).coords;
            ringaug_geometry::slab_interval(foot_origin, d, foot_half).is_some()
        };
        for r in v0..v1 {
            for c in u0..u1 {
                let cur = snapshot.get(c, r);
                if (cur != 0 && cur != id) || !(edge_band.contains(c, r) || (cur == 0 && low_ray(c, r))) {
                    continue;
                }
                let own = rgb_at(rgb, r * mask.width + c);
                let (best_obj, best_bg) = returns.nearest(c, r, own, SPATIAL_WEIGHT);
                if best_obj == i64::MAX || best_bg == i64::MAX {
                    continue;
                }
                mask.set(c, r, if best_obj < best_bg { id } else { 0 });
            }
        }
    }
}

/// The pixels of a rectangle within `band` px (Chebyshev, clipped to the image) of both a pixel
/// of the object and a pixel that is not: min and max filters of the object's indicator over
/// the rectangle grown by the band.
struct EdgeBand {
    x0: usize,
    y0: usize,
    width: usize,
    near: Vec<bool>,
}

impl EdgeBand {
    fn new(mask: &Grid<u16>, id: u16, rect: (usize, usize, usize, usize), band: usize) -> Self {
        let (u0, v0, u1, v1) = rect;
        let (x0, y0) = (u0.saturating_sub(band), v0.saturating_sub(band));
        let (x1, y1) = ((u1 + band).min(mask.width), (v1 + band).min(mask.height));
        let (gw, gh) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
        let mut is_id = Grid::<u8>::new(gw, gh);
        for r in 0..gh {
            let row = &mask.data[(y0 + r) * mask.width + x0..][..gw];
            for (o, v) in is_id.data[r * gw..(r + 1) * gw].iter_mut().zip(row) {
                *o = u8::from(*v == id);
            }
        }
        let any = morph_square(&is_id, band, |a: u8, b: u8| a | b);
        let all = morph_square(&is_id, band, |a: u8, b: u8| a & b);
        let near = any.data.iter().zip(&all.data).map(|(a, b)| *a != 0 && *b == 0).collect();
        Self { x0, y0, width: gw, near }
    }

    /// Whether (c, r), inside the rectangle, is in the band.
    fn contains(&self, c: usize, r: usize) -> bool {
        self.near[(r - self.y0) * self.width + (c - self.x0)]
    }
}

/// Waymo's camera segmentation classes that belong to each movable label class.
pub fn semantic_matches(class: ringaug_decode::ObjectClass, semantic: u16) -> bool {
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
/// divisor + instance). Boxes and instance segments of a matching semantic class are paired one
/// to one: a pair needs at least half of the segment inside the box's projected hull, and the
/// pairs with the highest IoU of segment and hull are taken first. Boxes without a segment keep
/// `fallback`'s pixels.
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
    // Candidate pairs: a segment of a matching class with at least half of its pixels inside
    // the box's projected hull, scored by the IoU of the segment and the hull. Assigned one to
    // one, best score first, so that two overlapping labels (two pedestrians side by side) each
    // get their own segment instead of one taking both.
    let mut candidates: Vec<(f64, usize, u16)> = Vec::new();
    for (k, b) in boxes.iter().enumerate() {
        let Some(hull) = projected_hull(cam, b) else { continue };
        let Some((u0, v0, u1, v1)) = projected_rect(cam, b) else { continue };
        let mut inside: std::collections::BTreeMap<u16, usize> = std::collections::BTreeMap::new();
        let mut hull_area = 0usize;
        for r in v0..v1.min(h) {
            let row = HullRow::new(&hull, r as f64 + 0.5);
            for c in u0..u1.min(w) {
                if !row.contains(c as f64 + 0.5) {
                    continue;
                }
                hull_area += 1;
                let v = panoptic[r * w + c];
                if !v.is_multiple_of(divisor) && semantic_matches(classes[k], v / divisor) {
                    *inside.entry(v).or_default() += 1;
                }
            }
        }
        for (seg, n) in inside {
            let total = totals[&seg];
            if 2 * n >= total {
                candidates.push((n as f64 / (total + hull_area - n) as f64, k, seg));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
    let mut owner: std::collections::BTreeMap<u16, (usize, usize)> = std::collections::BTreeMap::new();
    let mut taken = vec![false; boxes.len()];
    for &(_, k, seg) in &candidates {
        if taken[k] || owner.contains_key(&seg) {
            continue;
        }
        taken[k] = true;
        owner.insert(seg, (k, 0));
    }
    // A cyclist's box holds two segments (rider and bicycle): it also takes the segments no
    // other box took.
    for &(_, k, seg) in &candidates {
        if classes[k] == ringaug_decode::ObjectClass::Cyclist && !owner.contains_key(&seg) {
            owner.insert(seg, (k, 0));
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

/// The LiDAR returns around one object's rectangle, each labelled object (in the box) or not,
/// bucketed in square cells of `radius` px for the nearest-sample queries.
struct LabelledReturns {
    x0: usize,
    y0: usize,
    cell: usize,
    nx: usize,
    ny: usize,
    buckets: Vec<Vec<LidarSample>>,
    /// The query radius (px), also the bucket size.
    radius: usize,
    n_obj: usize,
    n_bg: usize,
}

impl LabelledReturns {
    fn new(
        sparse: &Grid<f32>,
        rgb: &[u8],
        cam: &PinholeCamera,
        in_box: &InBox,
        rect: (usize, usize, usize, usize),
        radius: usize,
    ) -> Self {
        let (w, h) = (sparse.width, sparse.height);
        let (u0, v0, u1, v1) = rect;
        let (x0, y0) = (u0.saturating_sub(radius), v0.saturating_sub(radius));
        let (x1, y1) = ((u1 + radius).min(w), (v1 + radius).min(h));
        let cell = radius.max(1);
        let (nx, ny) = ((x1 - x0).div_ceil(cell), (y1 - y0).div_ceil(cell));
        let mut buckets: Vec<Vec<LidarSample>> = vec![Vec::new(); nx * ny];
        let (mut n_obj, mut n_bg) = (0, 0);
        for r in y0..y1 {
            for c in x0..x1 {
                let d = sparse.data[r * w + c];
                if d <= 0.0 {
                    continue;
                }
                let (inside, _) = in_box.test(cam, c, r, d);
                n_obj += usize::from(inside);
                n_bg += usize::from(!inside);
                buckets[((r - y0) / cell) * nx + (c - x0) / cell].push((
                    c as i64,
                    r as i64,
                    rgb_at(rgb, r * w + c),
                    inside,
                ));
            }
        }
        Self { x0, y0, cell, nx, ny, buckets, radius, n_obj, n_bg }
    }

    /// The label of the return at pixel (c, r), inside the rectangle: `Some(true)` in the box,
    /// `Some(false)` not, `None` where the pixel has no return.
    fn label_at(&self, c: usize, r: usize) -> Option<bool> {
        let bucket = &self.buckets[((r - self.y0) / self.cell) * self.nx + (c - self.x0) / self.cell];
        bucket.iter().find(|s| s.0 == c as i64 && s.1 == r as i64).map(|s| s.3)
    }

    /// The smallest squared colour distance plus `spatial_weight` × squared pixel distance to
    /// the returns of each side within the radius of (c, r): (object, not), `i64::MAX` where a
    /// side has none.
    fn nearest(&self, c: usize, r: usize, own: [u8; 3], spatial_weight: i64) -> (i64, i64) {
        let r2 = (self.radius * self.radius) as i64;
        let (bx, by) = ((c - self.x0) / self.cell, (r - self.y0) / self.cell);
        let (mut best_obj, mut best_bg) = (i64::MAX, i64::MAX);
        for yy in by.saturating_sub(1)..(by + 2).min(self.ny) {
            for xx in bx.saturating_sub(1)..(bx + 2).min(self.nx) {
                for &(sc, sr, col, is_obj) in &self.buckets[yy * self.nx + xx] {
                    let d2 = (sc - c as i64).pow(2) + (sr - r as i64).pow(2);
                    if d2 > r2 {
                        continue;
                    }
                    let score = i64::from(rgb_dist2(col, own)) + spatial_weight * d2;
                    if is_obj {
                        best_obj = best_obj.min(score);
                    } else {
                        best_bg = best_bg.min(score);
                    }
                }
            }
        }
        (best_obj, best_bg)
    }
}

/// Tuning of [`segment_with_cut`] (measured on the synthetic truth: `docs/empty-scenes.md`).
#[derive(Clone, Copy, Debug)]
pub struct CutParams {
    /// Pixels within this many px of the mask's edge are re-decided.
    pub band_px: usize,
    /// LiDAR returns within this radius (px) vote.
    pub radius_px: usize,
    /// Weight of the squared pixel distance against the squared colour distance.
    pub spatial_weight: i64,
    /// Cap on a side's distance cost (what a side without a return nearby pays; squared colour
    /// units).
    pub missing_cost: i64,
    /// Cost of going against the mask the round starts from.
    pub prior_cost: i64,
    /// Cost of going against a LiDAR return at the pixel itself.
    pub lidar_cost: i64,
    /// Weight of a nat of the colour models' negative log-likelihood.
    pub colour_model_weight: f64,
    /// Cost of cutting between two neighbours of equal colour (it falls off with their colour
    /// difference).
    pub smoothness: i64,
    /// Rounds: each starts from the previous round's mask and refits the colour models to it.
    pub rounds: usize,
}

impl Default for CutParams {
    fn default() -> Self {
        Self {
            band_px: 4,
            radius_px: 8,
            spatial_weight: 6,
            missing_cost: 12_000,
            prior_cost: 1_500,
            lidar_cost: 20_000,
            colour_model_weight: 800.0,
            smoothness: 3_000,
            rounds: 2,
        }
    }
}

/// Where a pixel of an object's rectangle stands in a round of the cut.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Seat {
    /// Re-decided by the cut (node index).
    Free(usize),
    /// Kept: the object's.
    Object,
    /// Kept: not the object's (background, outside its hull, or another object's).
    Other,
}

/// Segmentation of each object's pixels as a minimum cut (GrabCut's energy, with the LiDAR
/// returns as the user's strokes). Completed depth puts silhouettes only to within a few pixels
/// and misses thin parts (limbs, the slivers of a person seen between parked cars); colour and
/// the LiDAR returns do better, and neighbours of equal colour belong together. Each pixel
/// within `band_px` of the mask's edge pays, for each label, its distance in colour and
/// position to the nearest LiDAR return of that side (a return in the grown box or not), the
/// negative log-likelihood of its colour under that side's colour histogram (fitted to the
/// object's pixels and to the rest of its rectangle), and a cost of going against the mask
/// and against a return at the pixel itself; neighbours pay for differing labels by a weight
/// that falls off with their colour difference (GrabCut's contrast term), within the box's
/// projected rectangle. Pixels outside the grown box's projected hull (where it has one: no
/// corner behind the camera) and other objects' pixels are never taken; where two objects claim
/// a pixel, the first keeps it. An object without a LiDAR return in its box keeps its mask.
#[allow(clippy::too_many_arguments)]
pub fn segment_with_cut(
    mask: &mut Grid<u16>,
    image: &image::RgbImage,
    sparse: &Grid<f32>,
    cam: &PinholeCamera,
    boxes: &[Box3],
    margin_m: f64,
    ground_clearance_m: f64,
    p: &CutParams,
) {
    debug_assert!(sparse.width == mask.width && image.width() as usize == mask.width);
    // What does not depend on the mask, once per box over the rounds.
    let mut fixed: Vec<Option<BoxCut>> = (0..boxes.len()).map(|_| None).collect();
    for _ in 0..p.rounds {
        let snapshot = mask.clone();
        for (id, b, rect) in masked_boxes(&snapshot, cam, boxes) {
            let k = usize::from(id) - 1;
            let fixed = fixed[k].get_or_insert_with(|| {
                let in_box = InBox::new(cam, b, margin_m, ground_clearance_m);
                BoxCut {
                    returns: LabelledReturns::new(sparse, image.as_raw(), cam, &in_box, rect, p.radius_px),
                    hull: projected_hull(cam, &b.grown(margin_m)),
                    beta: contrast_beta(image.as_raw(), mask.width, rect),
                }
            });
            if fixed.returns.n_obj == 0 {
                continue;
            }
            let (seats, nodes) = cut_seats(&snapshot, id, rect, fixed.hull.as_deref(), p.band_px);
            let object = cut_object(&snapshot, image, fixed, id, rect, &seats, nodes, p);
            apply_cut(mask, id, rect, &seats, &object);
        }
    }
}

/// The parts of one box's cut that do not depend on the mask.
struct BoxCut {
    returns: LabelledReturns,
    hull: Option<Vec<(f64, f64)>>,
    /// GrabCut's contrast scale over the box's rectangle ([`contrast_beta`]).
    beta: f64,
}

/// Which pixels of an object's rectangle the cut re-decides: those within `band` px of the
/// mask's edge, inside the grown box's hull, and not another object's.
fn cut_seats(
    mask: &Grid<u16>,
    id: u16,
    rect: (usize, usize, usize, usize),
    hull: Option<&[(f64, f64)]>,
    band: usize,
) -> (Vec<Seat>, usize) {
    let (u0, v0, u1, v1) = rect;
    let edge_band = EdgeBand::new(mask, id, rect, band);
    let mut seats = Vec::with_capacity((u1 - u0) * (v1 - v0));
    let mut nodes = 0;
    for r in v0..v1 {
        let row = hull.map(|h| HullRow::new(h, r as f64 + 0.5));
        for c in u0..u1 {
            let cur = mask.get(c, r);
            let in_hull = || row.as_ref().is_none_or(|h| h.contains(c as f64 + 0.5));
            seats.push(if (cur != 0 && cur != id) || !in_hull() {
                Seat::Other
            } else if edge_band.contains(c, r) {
                nodes += 1;
                Seat::Free(nodes - 1)
            } else if cur == id {
                Seat::Object
            } else {
                Seat::Other
            });
        }
    }
    (seats, nodes)
}

/// GrabCut's contrast scale over a rectangle: 1 / (2 × mean squared colour difference of
/// 4-neighbours).
fn contrast_beta(rgb: &[u8], w: usize, rect: (usize, usize, usize, usize)) -> f64 {
    let (u0, v0, u1, v1) = rect;
    let (mut sum, mut n) = (0i64, 0i64);
    for r in v0..v1 {
        for c in u0..u1 {
            let own = rgb_at(rgb, r * w + c);
            if c + 1 < u1 {
                sum += i64::from(rgb_dist2(own, rgb_at(rgb, r * w + c + 1)));
                n += 1;
            }
            if r + 1 < v1 {
                sum += i64::from(rgb_dist2(own, rgb_at(rgb, (r + 1) * w + c)));
                n += 1;
            }
        }
    }
    1.0 / (2.0 * (sum as f64 / n.max(1) as f64).max(1.0))
}

/// One object's cut: for each free seat, whether it ends as the object's.
#[allow(clippy::too_many_arguments)]
fn cut_object(
    mask: &Grid<u16>,
    image: &image::RgbImage,
    fixed: &BoxCut,
    id: u16,
    rect: (usize, usize, usize, usize),
    seats: &[Seat],
    nodes: usize,
    p: &CutParams,
) -> Vec<bool> {
    let (w, rgb) = (mask.width, image.as_raw());
    let (u0, v0, u1, v1) = rect;
    let rw = u1 - u0;
    let (returns, beta) = (&fixed.returns, fixed.beta);
    let pair_weight = |a: [u8; 3], b: [u8; 3]| {
        (p.smoothness as f64 * (-beta * f64::from(rgb_dist2(a, b))).exp()).round() as i64
    };
    let models = ColourModels::new(mask, rgb, id, rect);
    let mut graph = crate::cut::CutGraph::new(nodes);
    // Per node: (cost if background, cost if object).
    let mut costs = vec![(0i64, 0i64); nodes];
    for r in v0..v1 {
        for c in u0..u1 {
            let k = (r - v0) * rw + (c - u0);
            let own = rgb_at(rgb, r * w + c);
            if let Seat::Free(v) = seats[k] {
                let (d_obj, d_bg) = returns.nearest(c, r, own, p.spatial_weight);
                let (nl_obj, nl_bg) = models.neg_log(own);
                let (mut if_bg, mut if_obj) = (
                    d_bg.min(p.missing_cost) + (p.colour_model_weight * nl_bg).round() as i64,
                    d_obj.min(p.missing_cost) + (p.colour_model_weight * nl_obj).round() as i64,
                );
                if mask.data[r * w + c] == id {
                    if_bg += p.prior_cost;
                } else {
                    if_obj += p.prior_cost;
                }
                match returns.label_at(c, r) {
                    Some(true) => if_bg += p.lidar_cost,
                    Some(false) => if_obj += p.lidar_cost,
                    None => {}
                }
                costs[v].0 += if_bg;
                costs[v].1 += if_obj;
            }
            // Pairs with the right and lower neighbours; a kept neighbour is a cost on the node.
            for (cc, rr) in [(c + 1, r), (c, r + 1)] {
                if cc >= u1 || rr >= v1 {
                    continue;
                }
                let pair = (seats[k], seats[(rr - v0) * rw + (cc - u0)]);
                if !matches!(pair, (Seat::Free(_), _) | (_, Seat::Free(_))) {
                    continue;
                }
                let wgt = pair_weight(own, rgb_at(rgb, rr * w + cc));
                match pair {
                    (Seat::Free(a), Seat::Free(b)) => graph.add_pair(a, b, wgt),
                    (Seat::Free(a), Seat::Object) | (Seat::Object, Seat::Free(a)) => costs[a].0 += wgt,
                    (Seat::Free(a), Seat::Other) | (Seat::Other, Seat::Free(a)) => costs[a].1 += wgt,
                    _ => {}
                }
            }
        }
    }
    for (v, (if_bg, if_obj)) in costs.into_iter().enumerate() {
        graph.add_costs(v, if_bg, if_obj);
    }
    graph.solve()
}

/// Writes one object's cut into the mask; a pixel another object has taken meanwhile stays
/// that object's.
fn apply_cut(
    mask: &mut Grid<u16>,
    id: u16,
    rect: (usize, usize, usize, usize),
    seats: &[Seat],
    object: &[bool],
) {
    let (u0, v0, u1, v1) = rect;
    let w = mask.width;
    for r in v0..v1 {
        for c in u0..u1 {
            let cur = &mut mask.data[r * w + c];
            match seats[(r - v0) * (u1 - u0) + (c - u0)] {
                Seat::Free(v) if object[v] && (*cur == 0 || *cur == id) => *cur = id,
                Seat::Free(v) if !object[v] && *cur == id => *cur = 0,
                // The object's pixel outside its grown box's hull (left by an earlier
                // refinement's rectangle) is released.
                Seat::Other if *cur == id => *cur = 0,
                _ => {}
            }
        }
    }
}

/// Colour histograms (8 levels a channel, Laplace-smoothed) of an object's pixels and of the
/// pixels of its rectangle no object has, as negative log-likelihoods.
struct ColourModels {
    obj: Vec<f64>,
    bg: Vec<f64>,
}

impl ColourModels {
    fn bin(c: [u8; 3]) -> usize {
        (usize::from(c[0] >> 5) << 6) | (usize::from(c[1] >> 5) << 3) | usize::from(c[2] >> 5)
    }

    fn new(mask: &Grid<u16>, rgb: &[u8], id: u16, rect: (usize, usize, usize, usize)) -> Self {
        let (u0, v0, u1, v1) = rect;
        let w = mask.width;
        let (mut obj, mut bg) = (vec![1.0f64; 512], vec![1.0f64; 512]);
        for r in v0..v1 {
            for c in u0..u1 {
                let v = mask.data[r * w + c];
                let b = Self::bin(rgb_at(rgb, r * w + c));
                if v == id {
                    obj[b] += 1.0;
                } else if v == 0 {
                    bg[b] += 1.0;
                }
            }
        }
        for hist in [&mut obj, &mut bg] {
            let total: f64 = hist.iter().sum();
            hist.iter_mut().for_each(|x| *x = -(*x / total).ln());
        }
        Self { obj, bg }
    }

    /// -ln p(colour | object), -ln p(colour | background).
    fn neg_log(&self, c: [u8; 3]) -> (f64, f64) {
        let b = Self::bin(c);
        (self.obj[b], self.bg[b])
    }
}
