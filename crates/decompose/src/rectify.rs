//! Rectification: each camera resampled once to an ideal pinhole at the working resolution.
//!
//! The target keeps the camera's pose, focal lengths and principal point, scaled to the working
//! width. Every target pixel is a ray of the pinhole; the ray goes through Waymo's distortion model
//! into the stored image, which is sampled bilinearly. The JPEG is decoded straight to the smallest
//! DCT scale that still covers the target, and the map is computed once per calibration.

use image::RgbImage;
use ringaug_decode::{CameraView, jpeg};
use ringaug_geometry::{PinholeCamera, Pixel, Point3, Projection, WaymoCameraModel};

/// Why an image could not be rectified.
#[derive(Debug, thiserror::Error)]
#[error("camera {camera}: {message}")]
pub struct RectifyError {
    /// Camera name.
    pub camera: String,
    /// What went wrong.
    pub message: String,
}

/// The ideal pinhole of `model` at `width_px` (height from the aspect ratio).
pub fn working_camera(model: &WaymoCameraModel, width_px: u32) -> PinholeCamera {
    let scale = f64::from(width_px) / f64::from(model.width_px);
    let height = (f64::from(model.height_px) * scale).round().max(1.0) as u32;
    PinholeCamera::from_waymo(model).resized_cropped(scale, 0.0, 0.0, width_px, height)
}

/// Source-pixel coordinates for every target pixel (NaN where the ray leaves the model).
#[derive(Clone, Debug)]
pub struct RectifyMap {
    /// The target camera.
    pub target: PinholeCamera,
    /// The source model the map was made for (at the resolution it samples).
    pub source: WaymoCameraModel,
    coords: Vec<(f32, f32)>,
}

impl RectifyMap {
    /// Build the map from `source` (at the resolution it will be sampled at) to `target`.
    pub fn new(source: &WaymoCameraModel, target: &PinholeCamera) -> Self {
        let camera_from_target = source.camera_from_vehicle() * target.vehicle_from_camera;
        let (w, h) = (target.width_px, target.height_px);
        let mut coords = Vec::with_capacity((w * h) as usize);
        for r in 0..h {
            for c in 0..w {
                let p = target.unproject(Pixel::new(f64::from(c) + 0.5, f64::from(r) + 0.5), 1.0);
                let q = camera_from_target * Point3::from_coords(p.coords);
                coords.push(match source.project_camera_point(q) {
                    Projection::Pixel(px) => (px.u as f32, px.v as f32),
                    _ => (f32::NAN, f32::NAN),
                });
            }
        }
        Self { target: *target, source: *source, coords }
    }

    /// Resample a label image (nearest neighbour, no blending of ids) given at `scale` times the
    /// source model's resolution: e.g. Waymo's panoptic PNG at full size while the map was made
    /// for a reduced decode.
    pub fn apply_nearest_u16(&self, src: &[u16], src_w: usize, src_h: usize, scale: f64) -> Vec<u16> {
        self.coords
            .iter()
            .map(|&(u, v)| {
                if !u.is_finite() {
                    return 0;
                }
                let (x, y) = ((f64::from(u) * scale).floor(), (f64::from(v) * scale).floor());
                if x < 0.0 || y < 0.0 || x >= src_w as f64 || y >= src_h as f64 {
                    return 0;
                }
                src[y as usize * src_w + x as usize]
            })
            .collect()
    }

    /// Resample `src` (which must have the source model's size) into the target camera.
    pub fn apply(&self, src: &RgbImage) -> RgbImage {
        let (w, h) = (self.target.width_px, self.target.height_px);
        let mut out = RgbImage::new(w, h);
        let (sw, sh) = (src.width() as i64, src.height() as i64);
        let raw = src.as_raw();
        for (i, px) in out.pixels_mut().enumerate() {
            let (u, v) = self.coords[i];
            if !u.is_finite() {
                continue;
            }
            // Pixel centres are at i + 0.5.
            let (x, y) = (f64::from(u) - 0.5, f64::from(v) - 0.5);
            let (x0, y0) = (x.floor() as i64, y.floor() as i64);
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let mut acc = [0.0f64; 3];
            for (dx, dy, wgt) in [
                (0, 0, (1.0 - fx) * (1.0 - fy)),
                (1, 0, fx * (1.0 - fy)),
                (0, 1, (1.0 - fx) * fy),
                (1, 1, fx * fy),
            ] {
                let xx = (x0 + dx).clamp(0, sw - 1);
                let yy = (y0 + dy).clamp(0, sh - 1);
                let k = ((yy * sw + xx) * 3) as usize;
                for ch in 0..3 {
                    acc[ch] += wgt * f64::from(raw[k + ch]);
                }
            }
            px.0 = acc.map(|a| (a + 0.5).clamp(0.0, 255.0) as u8);
        }
        out
    }
}

/// Decode a camera's JPEG at the smallest DCT scale covering `target`, with the matching model.
pub fn decode_for(
    view: &CameraView,
    target: &PinholeCamera,
) -> Result<(RgbImage, WaymoCameraModel), RectifyError> {
    let err = |message: String| RectifyError { camera: view.name.to_string(), message };
    let img = jpeg::decode_reduced(&view.jpeg, target.width_px, target.height_px)
        .map_err(|e| err(e.to_string()))?;
    if img.width() == 0 || img.height() == 0 {
        return Err(err("empty image".into()));
    }
    let scale = f64::from(img.width()) / f64::from(view.model.width_px);
    let model = view.model.scaled(scale);
    if (model.width_px, model.height_px) != img.dimensions() {
        return Err(err(format!(
            "JPEG is {}x{}, calibration says {}x{}",
            img.width(),
            img.height(),
            view.model.width_px,
            view.model.height_px
        )));
    }
    Ok((img, model))
}
