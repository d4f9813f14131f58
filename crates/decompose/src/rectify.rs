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
    /// The bilinear taps of every target pixel in an image of the source model's size.
    taps: Vec<Taps>,
}

/// Bilinear taps: the byte offset of the top-left source pixel, the offsets to its right and
/// lower neighbours (0 where clamped at the border), and the fractions in 1/256.
#[derive(Clone, Copy, Debug)]
struct Taps {
    base: u32,
    right: u32,
    down: u32,
    fx: u16,
    fy: u16,
}

impl Taps {
    /// No source pixel (the ray leaves the model): the target pixel stays black.
    const NONE: Self = Self { base: u32::MAX, right: 0, down: 0, fx: 0, fy: 0 };

    /// The taps of source coordinates (u, v) (pixel centres at i + 0.5) in a `sw × sh` RGB image.
    fn new(u: f32, v: f32, sw: u32, sh: u32) -> Self {
        if !(u.is_finite() && v.is_finite()) || sw == 0 || sh == 0 {
            return Self::NONE;
        }
        let (x, y) = (f64::from(u) - 0.5, f64::from(v) - 0.5);
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (((x - x0) * 256.0).round() as u16, ((y - y0) * 256.0).round() as u16);
        let clamp = |a: f64, n: u32| a.clamp(0.0, f64::from(n - 1)) as u32;
        let (xa, xb) = (clamp(x0, sw), clamp(x0 + 1.0, sw));
        let (ya, yb) = (clamp(y0, sh), clamp(y0 + 1.0, sh));
        Self { base: (ya * sw + xa) * 3, right: (xb - xa) * 3, down: (yb - ya) * sw * 3, fx, fy }
    }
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
        let taps = coords.iter().map(|&(u, v)| Taps::new(u, v, source.width_px, source.height_px)).collect();
        Self { target: *target, source: *source, coords, taps }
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

    /// Resample `src` into the target camera: bilinear, in fixed point (fractions of 1/256).
    /// `src` should have the source model's size; another size is sampled clamped at its own
    /// borders (with taps made for it on the spot).
    pub fn apply(&self, src: &RgbImage) -> RgbImage {
        let (sw, sh) = src.dimensions();
        if (sw, sh) == (self.source.width_px, self.source.height_px) {
            return self.resample(src, &self.taps);
        }
        let taps: Vec<Taps> = self.coords.iter().map(|&(u, v)| Taps::new(u, v, sw, sh)).collect();
        self.resample(src, &taps)
    }

    fn resample(&self, src: &RgbImage, taps: &[Taps]) -> RgbImage {
        let (w, h) = (self.target.width_px, self.target.height_px);
        let raw = src.as_raw();
        let mut out = vec![0u8; (w * h * 3) as usize];
        for (px, t) in out.chunks_exact_mut(3).zip(taps) {
            if t.base == u32::MAX {
                continue;
            }
            let (k00, fx, fy) = (t.base as usize, u32::from(t.fx), u32::from(t.fy));
            let (k10, k01) = (k00 + t.right as usize, k00 + t.down as usize);
            let k11 = k01 + t.right as usize;
            let weights = [(256 - fx) * (256 - fy), fx * (256 - fy), (256 - fx) * fy, fx * fy];
            // The four taps' colours, one bounds check each.
            let tap = |k: usize| -> [u8; 3] {
                let c = &raw[k..k + 3];
                [c[0], c[1], c[2]]
            };
            let (c00, c10, c01, c11) = (tap(k00), tap(k10), tap(k01), tap(k11));
            for ch in 0..3 {
                let acc = weights[0] * u32::from(c00[ch])
                    + weights[1] * u32::from(c10[ch])
                    + weights[2] * u32::from(c01[ch])
                    + weights[3] * u32::from(c11[ch]);
                px[ch] = ((acc + (1 << 15)) >> 16) as u8;
            }
        }
        RgbImage::from_raw(w, h, out).unwrap_or_else(|| RgbImage::new(w, h))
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
