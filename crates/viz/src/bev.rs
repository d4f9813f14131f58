//! Bird's-eye view of the vehicle frame: LiDAR points by height, boxes with their heading,
//! range rings, and each camera's field of view.

use crate::canvas::{label, line, put};
use crate::class_colour;
use image::{Rgb, RgbImage};
use ringaug_decode::{LidarPoint, RingFrame};
use ringaug_geometry::DVec2;

/// Extent and resolution of a bird's-eye view.
#[derive(Clone, Copy, Debug)]
pub struct BevView {
    /// Half the side of the square shown (m); the ego is at the centre.
    pub half_extent_m: f64,
    /// Resolution (px per m).
    pub px_per_m: f64,
}

impl Default for BevView {
    fn default() -> Self {
        Self { half_extent_m: 60.0, px_per_m: 8.0 }
    }
}

impl BevView {
    fn size_px(&self) -> u32 {
        (2.0 * self.half_extent_m * self.px_per_m).round().max(1.0) as u32
    }

    /// Vehicle (x forward, y left) to image pixels: forward is up, left is left.
    pub fn to_px(&self, p: DVec2) -> (f64, f64) {
        let c = self.half_extent_m * self.px_per_m;
        (c - p.y * self.px_per_m, c - p.x * self.px_per_m)
    }
}

fn height_colour(z: f64) -> Rgb<u8> {
    let t = ((z + 1.0) / 5.0).clamp(0.0, 1.0);
    Rgb([(60.0 + 195.0 * t) as u8, (120.0 + 100.0 * (1.0 - t)) as u8, (255.0 * (1.0 - t)) as u8])
}

/// Draw the frame from above.
pub fn bird_eye_view(frame: &RingFrame, points: &[LidarPoint], view: &BevView) -> RgbImage {
    let size = view.size_px();
    let mut img = RgbImage::from_pixel(size, size, Rgb([12, 12, 16]));
    let centre = DVec2::ZERO;
    // Range rings every 10 m.
    let mut r = 10.0;
    while r < view.half_extent_m * 1.5 {
        let n = (r * 8.0) as usize;
        for i in 0..n {
            let a0 = i as f64 / n as f64 * std::f64::consts::TAU;
            let a1 = (i + 1) as f64 / n as f64 * std::f64::consts::TAU;
            let p0 = view.to_px(centre + DVec2::from_angle(a0) * r);
            let p1 = view.to_px(centre + DVec2::from_angle(a1) * r);
            line(&mut img, p0, p1, 1, Rgb([45, 45, 55]));
        }
        r += 10.0;
    }
    // Camera fields of view (pinhole half-angle along u).
    for cam in frame.cameras.values() {
        let i = &cam.model.intrinsics;
        let half = (f64::from(cam.model.width_px) / 2.0 / i.f_u_px).atan();
        let o = cam.model.vehicle_from_camera.translation().truncate();
        for a in [cam.model.yaw() - half, cam.model.yaw() + half] {
            line(
                &mut img,
                view.to_px(o),
                view.to_px(o + DVec2::from_angle(a) * view.half_extent_m * 1.5),
                1,
                Rgb([70, 70, 90]),
            );
        }
    }
    for p in points {
        let (u, v) = view.to_px(p.position.coords.truncate());
        put(&mut img, u as i64, v as i64, height_colour(p.position.z()));
    }
    for l in &frame.labels {
        let c = l.box3.bev_corners();
        let colour = class_colour(l.class);
        for k in 0..4 {
            line(&mut img, view.to_px(c[k]), view.to_px(c[(k + 1) % 4]), 2, colour);
        }
        // Heading tick from the centre to the middle of the front face.
        let front = (c[0] + c[1]) / 2.0;
        line(&mut img, view.to_px(l.box3.center.coords.truncate()), view.to_px(front), 1, colour);
    }
    // The ego vehicle: a 4.8 m × 2.1 m outline around x ∈ [−1, 3.8].
    let ego =
        [DVec2::new(3.8, -1.05), DVec2::new(3.8, 1.05), DVec2::new(-1.0, 1.05), DVec2::new(-1.0, -1.05)];
    for k in 0..4 {
        line(&mut img, view.to_px(ego[k]), view.to_px(ego[(k + 1) % 4]), 2, Rgb([255, 255, 255]));
    }
    label(
        &mut img,
        8,
        8,
        &format!("BEV {} POINTS {} BOXES", points.len(), frame.labels.len()),
        2,
        Rgb([230, 230, 230]),
    );
    img
}
