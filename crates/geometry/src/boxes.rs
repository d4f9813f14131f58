//! 3D boxes in Waymo's convention and conversions to mmdet3d's and nuScenes'.

use crate::frame::{BoxFrame, Frame, Vehicle};
use crate::point::Point3;
use crate::polygon::{convex_intersection_area, polygon_area};
use crate::transform::Rigid3;
use glam::{DVec2, DVec3};
use std::f64::consts::PI;

/// Wrap an angle to [−π, π).
pub fn normalize_angle(a: f64) -> f64 {
    let r = (a + PI).rem_euclid(2.0 * PI) - PI;
    if r >= PI { r - 2.0 * PI } else { r }
}

/// Waymo's 3D box: geometric centre, `length` along the heading (box x), `width` along box y,
/// `height` along z, `heading` = counter-clockwise yaw about +z (rad). Zero pitch and roll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Box3<F: Frame = Vehicle> {
    /// Geometric centre (not the bottom).
    pub center: Point3<F>,
    /// Extent along the heading axis (m).
    pub length: f64,
    /// Extent along the box's left axis (m).
    pub width: f64,
    /// Extent along z (m).
    pub height: f64,
    /// Yaw of the box's forward axis (rad).
    pub heading: f64,
}

/// Where the ray `o + t·d` (box-frame coordinates) is inside the centred box of half extents
/// `half`: [t_enter, t_exit], or `None` when it misses the box or leaves it before t = 0 (the
/// slab test).
pub fn slab_interval(o: DVec3, d: DVec3, half: [f64; 3]) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let (ok, dk) = (o[k], d[k]);
        if dk.abs() < 1e-12 {
            if ok.abs() > half[k] {
                return None;
            }
            continue;
        }
        let (a, b) = ((-half[k] - ok) / dk, (half[k] - ok) / dk);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1 && t1 > 0.0).then_some((t0, t1))
}

/// The 12 edges of a box as pairs of indices into [`Box3::corners`].
pub const BOX_EDGES: [(usize, usize); 12] =
    [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7)];

impl<F: Frame> Box3<F> {
    /// The box moved into frame `G`: centre transformed, heading from the rotated heading axis
    /// (the box stays upright in `G`; a tilt of `g_from_f` is dropped).
    pub fn transformed<G: Frame>(&self, g_from_f: &Rigid3<G, F>) -> Box3<G> {
        let axis = g_from_f.rotation() * glam::DVec3::new(self.heading.cos(), self.heading.sin(), 0.0);
        Box3 {
            center: *g_from_f * self.center,
            length: self.length,
            width: self.width,
            height: self.height,
            heading: axis.y.atan2(axis.x),
        }
    }

    /// Reinterpret the frame tag (same numbers): an explicit escape hatch for frames that
    /// coincide by construction, as [`Rigid3::cast_frames`].
    pub fn cast_frame<G: Frame>(&self) -> Box3<G> {
        Box3 {
            center: Point3::from_coords(self.center.coords),
            length: self.length,
            width: self.width,
            height: self.height,
            heading: self.heading,
        }
    }

    /// The box pose: maps box-frame coordinates to `F`.
    pub fn frame_from_box(&self) -> Rigid3<F, BoxFrame> {
        Rigid3::from_yaw_translation(self.heading, self.center.coords)
    }

    /// The 12 edges as index pairs into [`Self::corners`].
    pub fn edges() -> &'static [(usize, usize); 12] {
        &BOX_EDGES
    }

    /// The 8 corners. Indices 0–3 are the bottom face, 4–7 the top face, each counter-clockwise
    /// seen from above starting at front-right: (+l/2, −w/2), (+l/2, +w/2), (−l/2, +w/2),
    /// (−l/2, −w/2) in the box frame.
    pub fn corners(&self) -> [Point3<F>; 8] {
        let pose = self.frame_from_box();
        let (hl, hw, hh) = (self.length / 2.0, self.width / 2.0, self.height / 2.0);
        let xy = [(hl, -hw), (hl, hw), (-hl, hw), (-hl, -hw)];
        std::array::from_fn(|i| {
            let (x, y) = xy[i % 4];
            let z = if i < 4 { -hh } else { hh };
            pose * Point3::<BoxFrame>::new(x, y, z)
        })
    }

    /// The BEV footprint (x, y), counter-clockwise from front-right.
    pub fn bev_corners(&self) -> [DVec2; 4] {
        let (s, c) = self.heading.sin_cos();
        let (hl, hw) = (self.length / 2.0, self.width / 2.0);
        let centre = self.center.coords.truncate();
        [(hl, -hw), (hl, hw), (-hl, hw), (-hl, -hw)]
            .map(|(x, y)| centre + DVec2::new(c * x - s * y, s * x + c * y))
    }

    /// Whether `p` lies inside or on the box.
    pub fn contains(&self, p: Point3<F>) -> bool {
        self.contains_local(self.frame_from_box().inverse() * p)
    }

    /// Whether `local` (box-frame coordinates) lies inside or on the box: [`Box3::contains`] for a
    /// caller that moved many points into the box frame with one transform.
    pub fn contains_local(&self, local: Point3<BoxFrame>) -> bool {
        local.x().abs() <= self.length / 2.0
            && local.y().abs() <= self.width / 2.0
            && local.z().abs() <= self.height / 2.0
    }

    /// The box grown by `margin_m` on every side (length, width and height by twice that).
    pub fn grown(&self, margin_m: f64) -> Self {
        Self {
            length: self.length + 2.0 * margin_m,
            width: self.width + 2.0 * margin_m,
            height: self.height + 2.0 * margin_m,
            ..*self
        }
    }

    /// Area of the BEV footprint overlap with `other` (m²), exact for rotated boxes.
    pub fn bev_intersection(&self, other: &Self) -> f64 {
        convex_intersection_area(&self.bev_corners(), &other.bev_corners())
    }

    /// Rotated BEV intersection over union.
    pub fn bev_iou(&self, other: &Self) -> f64 {
        let inter = self.bev_intersection(other);
        let union = polygon_area(&self.bev_corners()) + polygon_area(&other.bev_corners()) - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// 3D intersection over union (boxes are upright, so the overlap is BEV area × z overlap).
    pub fn iou_3d(&self, other: &Self) -> f64 {
        let z_lo = (self.center.z() - self.height / 2.0).max(other.center.z() - other.height / 2.0);
        let z_hi = (self.center.z() + self.height / 2.0).min(other.center.z() + other.height / 2.0);
        let inter = self.bev_intersection(other) * (z_hi - z_lo).max(0.0);
        let union = self.volume() + other.volume() - inter;
        if union > 0.0 { inter / union } else { 0.0 }
    }

    /// Waymo's seven numbers [center x, y, z, length, width, height, heading].
    pub fn to_waymo_array(&self) -> [f64; 7] {
        let c = self.center.coords;
        [c.x, c.y, c.z, self.length, self.width, self.height, self.heading]
    }

    /// The box of Waymo's seven numbers, the inverse of [`Self::to_waymo_array`].
    pub fn from_waymo_array(v: [f64; 7]) -> Self {
        let [x, y, z, length, width, height, heading] = v;
        Self { center: Point3::new(x, y, z), length, width, height, heading }
    }

    /// Volume (m³).
    pub fn volume(&self) -> f64 {
        self.length * self.width * self.height
    }

    /// Whether every field is finite and every size non-negative.
    pub fn is_valid(&self) -> bool {
        self.center.is_finite()
            && [self.length, self.width, self.height, self.heading].iter().all(|v| v.is_finite())
            && self.length >= 0.0
            && self.width >= 0.0
            && self.height >= 0.0
    }
}

/// mmdet3d's LiDAR-box convention (mmdet3d ≥ 1.0), in the Waymo vehicle frame:
/// `[x, y, z_bottom, l, w, h, yaw]`, origin at the bottom centre, yaw = Waymo heading.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MmdetBox {
    /// Bottom-centre x (m).
    pub x: f64,
    /// Bottom-centre y (m).
    pub y: f64,
    /// Bottom z: centre z − h/2 (m).
    pub z_bottom: f64,
    /// Length along yaw (m).
    pub l: f64,
    /// Width (m).
    pub w: f64,
    /// Height (m).
    pub h: f64,
    /// Yaw (rad), counter-clockwise from +x.
    pub yaw: f64,
}

impl MmdetBox {
    /// The 7 values in mmdet3d's order.
    pub fn to_array(&self) -> [f64; 7] {
        [self.x, self.y, self.z_bottom, self.l, self.w, self.h, self.yaw]
    }
}

impl From<&Box3<Vehicle>> for MmdetBox {
    fn from(b: &Box3<Vehicle>) -> Self {
        Self {
            x: b.center.x(),
            y: b.center.y(),
            z_bottom: b.center.z() - b.height / 2.0,
            l: b.length,
            w: b.width,
            h: b.height,
            yaw: b.heading,
        }
    }
}

impl From<&MmdetBox> for Box3<Vehicle> {
    fn from(b: &MmdetBox) -> Self {
        Self {
            center: Point3::new(b.x, b.y, b.z_bottom + b.h / 2.0),
            length: b.l,
            width: b.w,
            height: b.h,
            heading: normalize_angle(b.yaw),
        }
    }
}

/// nuScenes' box convention: centre `translation`, `size` = [w, l, h], `rotation` = unit
/// quaternion [w, x, y, z] (scalar first) rotating box axes into the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NuScenesBox {
    /// Centre [x, y, z] (m).
    pub translation: [f64; 3],
    /// [width, length, height] (m).
    pub size: [f64; 3],
    /// Quaternion [w, x, y, z].
    pub rotation: [f64; 4],
}

impl NuScenesBox {
    /// The yaw of the box's x axis: the devkit's `quaternion_yaw` (rotate +x, take atan2).
    pub fn yaw(&self) -> f64 {
        let [w, x, y, z] = self.rotation;
        let rx = DVec3::new(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y));
        rx.y.atan2(rx.x)
    }
}

impl From<&Box3<Vehicle>> for NuScenesBox {
    fn from(b: &Box3<Vehicle>) -> Self {
        let (s, c) = (b.heading / 2.0).sin_cos();
        Self {
            translation: b.center.coords.to_array(),
            size: [b.width, b.length, b.height],
            rotation: [c, 0.0, 0.0, s],
        }
    }
}

impl From<&NuScenesBox> for Box3<Vehicle> {
    fn from(b: &NuScenesBox) -> Self {
        let [x, y, z] = b.translation;
        Self {
            center: Point3::new(x, y, z),
            length: b.size[1],
            width: b.size[0],
            height: b.size[2],
            heading: normalize_angle(b.yaw()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn waymo_arrays_round_trip() {
        let v = [1.0, -2.0, 0.5, 4.5, 1.9, 1.6, 0.3];
        assert_eq!(Box3::<Vehicle>::from_waymo_array(v).to_waymo_array(), v);
    }
}
